"""The compiled joint law: a continuous piecewise-linear spring and its contact damping.

With ``delta = theta2 - theta1 - offset`` and breakpoints ``b_0 < b_1 < ... < b_{m-1}`` the
deflection axis falls into ``m + 1`` regions; in region ``i`` (between ``b_{i-1}`` and
``b_i``) the spring's moment is linear::

    M = M_ref[i] + k_i (delta - x_ref[i])

continuous at every breakpoint, its slope jumping there. The region holding ``delta = 0``
is the home region (code 0, "slack" for a dead band); the others are numbered outwards,
``-1, -2, ...`` below it and ``+1, +2, ...`` above. The paper's freeplay spring is the law
with breakpoints ``-h, +h`` and slopes ``K, 0, K`` (codes -1 lower, 0 slack, +1 upper); a
linear spring has no breakpoint; bilinear, preloaded and asymmetric springs are other tables
(:mod:`slenderflight.joints.piecewise` builds them).

``M`` acts ``+M`` on the aft section's pitch equation (``theta1``) and ``-M`` on the forward
one (``theta2``). The
integrator ends a segment at each breakpoint (an event) and restarts there, so every step
sees one linear law: within a segment the right-hand side holds the segment's region
(``joint_moment(..., region)``), continued smoothly past the boundary that ends it.

Outside the home region a contact damping acts, per region: a dashpot ``c_i * rate``, and a
Hunt-Crossley term ``lambda_i * p * rate`` with ``p`` the penetration past the home region's
edge, so that its moment starts from zero at the contact's start. Both are zero in the home
region, except for a linear spring, whose one region is always in contact.

Everything is read from one table (rows ``BREAKS`` ... ``SIZE``, ``m + 1`` columns in use,
any more zero padding) built by :func:`slenderflight.joints.piecewise.PiecewiseLinear.table`;
its last ``BREAKS`` column in use holds the home region's index, ``SIZE`` the number of
columns in use.

**Laws with a slider** (``slip``, the array ``[M_c, M_s, k_h, M_y]``): Coulomb friction in
parallel with the spring (``M_c > 0``: kinetic moment ``M_c``, static ``M_s``), or a
hysteretic element (``k_h > 0``: a spring ``k_h`` in series with a slider of strength
``M_y``, the elastic-perfectly-plastic Jenkins element). Their state is a *mode*: 0 stuck
(friction) or elastic (hysteresis), ``+-1`` slipping in that direction; the hysteretic
element also keeps a *memory*, its slider's position ``s`` (its moment is
``k_h (delta - s)`` while elastic). A region code is ``spring + MODE_STRIDE * mode``
(:func:`compose`); without a slider the mode is always 0 and the code is the spring's.
While stuck the kernel holds ``delta_dot = 0`` as a constraint (the rigid joint's fold);
the watched events are then its break-away (``STICK``: the moment the constraint needs
reaches ``M_s``), and while slipping the rate's zero (``RATE``), besides the breakpoints
and, for the elastic hysteretic element, its yield levels ``s +- M_y / k_h``. This module
is the one place that evaluates the law.
"""

from __future__ import annotations

import numpy as np
from numba import njit

LOWER, SLACK, UPPER = -1, 0, 1
#: the law as a function of the deflection alone (no region held): linearisation, energy
EXACT = 1 << 20
#: rows of the law table; ``SIZE`` holds the number of regions in its first column (a
#: chain's tables are zero-padded to the largest, so nothing reads the table's shape)
BREAKS, SLOPE, X_REF, M_REF, E_REF, DASHPOT, HUNT, SIZE = range(8)
N_ROWS = 8
#: entries of the slider array: friction's kinetic and static moments, the hysteretic
#: element's stiffness and yield moment
KINETIC, STATIC, HYSTERESIS_STIFFNESS, YIELD = range(4)
N_SLIDER = 4
#: a region code is ``spring + MODE_STRIDE * mode`` (|spring| < MODE_STRIDE / 2)
MODE_STRIDE = 64
#: kinds of watched event: a deflection level, a rate level, the stuck joint's break-away
DEFLECTION, RATE, STICK = 0, 1, 2
#: ``nexts`` entry of an event whose next region is decided at the event
DECIDE = -(1 << 30)


@njit(cache=True)
def mode_of(region):
    """The slider's mode of a region code (0 without a slider)."""
    return (region + MODE_STRIDE // 2) // MODE_STRIDE


def modes_of(regions) -> np.ndarray:
    """:func:`mode_of` over an array of region codes."""
    return (np.asarray(regions, dtype=np.int64) + MODE_STRIDE // 2) // MODE_STRIDE


@njit(cache=True)
def spring_of(region):
    """The spring's region of a region code."""
    return region - MODE_STRIDE * mode_of(region)


@njit(cache=True)
def compose(spring, mode):
    """The region code of a spring region and a slider mode."""
    return spring + MODE_STRIDE * mode


@njit(cache=True)
def has_slider(slip):
    """True for a law with friction or a hysteretic element."""
    return slip[KINETIC] > 0.0 or slip[HYSTERESIS_STIFFNESS] > 0.0


@njit(cache=True)
def stuck(region, slip):
    """True when friction holds the joint (the constraint ``delta_dot = 0``)."""
    return region != EXACT and slip[KINETIC] > 0.0 and mode_of(region) == 0


@njit(cache=True)
def slip_moment(delta, rate, slip, region, memory):
    """The slider's moment [N m], acting as the spring's does (``+M`` on the aft
    section): friction ``mode * M_c`` while slipping (0 while stuck: the constraint holds
    the joint), the hysteretic element's ``k_h (delta - s)`` while elastic and
    ``mode * M_y`` while yielding. ``EXACT`` takes friction's direction from the rate and
    clips the hysteretic moment to ``+-M_y`` (no mode held: energy, linearisation)."""
    if slip[KINETIC] > 0.0:
        if region == EXACT:
            if rate.real > 0.0:
                return slip[KINETIC] + 0.0 * rate
            if rate.real < 0.0:
                return -slip[KINETIC] + 0.0 * rate
            return 0.0 * rate
        return mode_of(region) * slip[KINETIC] + 0.0 * rate
    if slip[HYSTERESIS_STIFFNESS] > 0.0:
        elastic = slip[HYSTERESIS_STIFFNESS] * (delta - memory)
        if region == EXACT:
            if elastic.real > slip[YIELD]:
                return slip[YIELD] + 0.0 * delta
            if elastic.real < -slip[YIELD]:
                return -slip[YIELD] + 0.0 * delta
            return elastic
        mode = mode_of(region)
        if mode == 0:
            return elastic
        return mode * slip[YIELD] + 0.0 * delta
    return 0.0 * rate


@njit(cache=True)
def home_index(law):
    """Index of the home region (code 0) among the table's columns."""
    return int(law[BREAKS, n_regions(law) - 1])


@njit(cache=True)
def n_regions(law):
    """The number of regions of the table's law (its columns in use)."""
    return int(law[SIZE, 0])


@njit(cache=True)
def _column(delta, law, region):
    """Column of the region ``region`` holds, or (EXACT) of the region ``delta`` is in; on
    a breakpoint, the region above it."""
    if region != EXACT:
        return region + home_index(law)
    i = 0
    n_breaks = n_regions(law) - 1
    while i < n_breaks and delta.real >= law[BREAKS, i]:
        i += 1
    return i


@njit(cache=True)
def joint_moment(delta, law, region=EXACT):
    """Spring moment ``M`` [N m] for joint deflection ``delta`` [rad] (real or complex; the
    region is decided by the real part).

    ``region`` holds that region's linear law whatever ``delta`` is: the law a segment of
    the flight integrates, continued smoothly past the boundary that ends the segment, so
    that the step that crosses it integrates a smooth right-hand side (its error estimate
    and continuous extension stay valid up to the crossing, where the law changes and the
    moment is continuous). ``EXACT`` (the default) takes the region from ``delta``.
    """
    i = _column(delta, law, region)
    return law[M_REF, i] + law[SLOPE, i] * (delta - law[X_REF, i])


@njit(cache=True)
def contact_moment(delta, rate, law, region=EXACT):
    """The contact damping's moment [N m] (``region`` as in :func:`joint_moment`): the
    region's dashpot ``c * rate`` plus its Hunt-Crossley term ``lambda * p * rate``, ``p``
    the penetration past the home region's edge. Like the spring's, it acts ``+M`` on the
    aft section. It jumps (a dashpot) or bends (Hunt-Crossley) at a contact's start and
    end, where the flight restarts, so every step sees a smooth law."""
    i = _column(delta, law, region)
    out = law[DASHPOT, i] * rate
    hunt = law[HUNT, i]
    if hunt != 0.0:
        home = home_index(law)
        if i > home:
            out = out + hunt * (delta - law[BREAKS, home]) * rate
        elif i < home:
            out = out + hunt * (law[BREAKS, home - 1] - delta) * rate
    return out


@njit(cache=True, inline="always")
def spring_and_contact(delta, rate, law, region):
    """:func:`joint_moment` and :func:`contact_moment` at once, from one look-up of the
    region (the flight kernel's path)."""
    i = _column(delta, law, region)
    spring = law[M_REF, i] + law[SLOPE, i] * (delta - law[X_REF, i])
    contact = law[DASHPOT, i] * rate
    hunt = law[HUNT, i]
    if hunt != 0.0:
        home = home_index(law)
        if i > home:
            contact = contact + hunt * (delta - law[BREAKS, home]) * rate
        elif i < home:
            contact = contact + hunt * (law[BREAKS, home - 1] - delta) * rate
    return spring, contact


@njit(cache=True)
def joint_energy(delta, law):
    """Strain energy of the spring [J], ``int_0^delta M``, 0 at ``delta = 0``."""
    i = _column(delta, law, EXACT)
    d = delta - law[X_REF, i]
    return law[E_REF, i] + law[M_REF, i] * d + 0.5 * law[SLOPE, i] * d * d


@njit(cache=True)
def region_of(delta, delta_rate, law):
    """Region code of a state; on a breakpoint the rate says which side it is entering (at
    rest on it: the side away from the home region, the contact side)."""
    n_breaks = n_regions(law) - 1
    home = home_index(law)
    i = 0
    while i < n_breaks and delta > law[BREAKS, i]:
        i += 1
    if i < n_breaks and delta == law[BREAKS, i]:
        if delta_rate > 0.0 or (delta_rate == 0.0 and i >= home):
            i += 1
    return i - home


def regions_of(delta: np.ndarray, delta_rate: np.ndarray, law: np.ndarray) -> np.ndarray:
    """:func:`region_of` over arrays of states (one NumPy pass; the same decisions)."""
    delta = np.asarray(delta, dtype=float)
    delta_rate = np.asarray(delta_rate, dtype=float)
    n = int(law[SIZE, 0])
    breaks = law[BREAKS, : n - 1]
    home = int(law[BREAKS, n - 1])
    i = np.searchsorted(breaks, delta, side="left")
    on = np.zeros(delta.shape, dtype=bool)
    inside = i < breaks.size
    on[inside] = delta[inside] == breaks[i[inside]]
    up = on & ((delta_rate > 0.0) | ((delta_rate == 0.0) & (i >= home)))
    return (i + up - home).astype(np.int64)


@njit(cache=True)
def watch_into(region, law, slip, memory, levels, directions, kinds, nexts):
    """The events to watch from ``region``, written into ``levels`` (the deflection or rate
    at the event, or the static moment), ``directions`` (+1 when the event's function
    increases through it), ``kinds`` (DEFLECTION, RATE or STICK) and ``nexts`` (the region
    entered, or DECIDE); the spring's upper breakpoint first. Returns how many (up to 4)."""
    spring = spring_of(region)
    mode = mode_of(region)
    if stuck(region, slip):  # held: only its break-away
        levels[0], directions[0], kinds[0], nexts[0] = slip[STATIC], 1.0, STICK, DECIDE
        return 1
    n_breaks = n_regions(law) - 1
    i = spring + home_index(law)
    count = 0
    if i < n_breaks:
        levels[count], directions[count] = law[BREAKS, i], 1.0
        kinds[count], nexts[count] = DEFLECTION, compose(spring + 1, mode)
        count += 1
    if i > 0:
        levels[count], directions[count] = law[BREAKS, i - 1], -1.0
        kinds[count], nexts[count] = DEFLECTION, compose(spring - 1, mode)
        count += 1
    if slip[HYSTERESIS_STIFFNESS] > 0.0 and mode == 0:  # elastic: the yield levels
        reach = slip[YIELD] / slip[HYSTERESIS_STIFFNESS]
        levels[count], directions[count] = memory + reach, 1.0
        kinds[count], nexts[count] = DEFLECTION, compose(spring, 1)
        levels[count + 1], directions[count + 1] = memory - reach, -1.0
        kinds[count + 1], nexts[count + 1] = DEFLECTION, compose(spring, -1)
        count += 2
    elif has_slider(slip):  # slipping: until the rate is zero
        levels[count], directions[count] = 0.0, -float(mode)
        kinds[count], nexts[count] = RATE, DECIDE
        count += 1
    return count


def boundaries(region: int, law: np.ndarray) -> list[tuple[float, int, int]]:
    """The spring's breakpoints to watch from ``region``: ``(delta_at_boundary,
    crossing_direction, next_region)`` (the rule of :func:`watch_into` for a law without a
    slider, as a list; the SciPy reference flies only those).

    ``crossing_direction`` is +1 when ``delta`` increases through the boundary.
    """
    levels, directions = np.empty(4), np.empty(4)
    kinds, nexts = np.empty(4, dtype=np.int64), np.empty(4, dtype=np.int64)
    count = watch_into(int(region), law, np.zeros(4), 0.0, levels, directions, kinds, nexts)
    return [(float(levels[i]), int(directions[i]), int(nexts[i])) for i in range(count)]


def region_name(region: int, friction: bool = False) -> str:
    """Readable name of a region: 'slack' (the home region), 'lower' and 'upper' next to it,
    'lower2', 'upper2' ... beyond; with a slider slipping ', slipping +' or ', slipping -',
    and with friction holding the joint ', stuck'."""
    region = int(region)
    mode = int(mode_of(region))
    spring = region - MODE_STRIDE * mode
    if spring == 0:
        name = "slack"
    else:
        side = "upper" if spring > 0 else "lower"
        name = side if abs(spring) == 1 else f"{side}{abs(spring)}"
    if mode:
        return f"{name}, slipping {'+' if mode > 0 else '-'}"
    return f"{name}, stuck" if friction else name


# ---------------------------------------------------------------------------------------
# The table-and-slider family's functions of the compiled law interface
# (:mod:`slenderflight.joints.interface`): the freeplay, piecewise-linear, friction and
# hysteresis laws are this one compiled law with different tables and slider arrays.
# ---------------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def table_moment(delta, rate, table, params, region, memory):
    """``(spring, contact, slider)`` moments [N m] in ``region``'s law (see the interface)."""
    spring = region
    if region != EXACT and has_slider(params):
        spring = spring_of(region)
    m_spring, m_contact = spring_and_contact(delta, rate, table, spring)
    m_slider = 0.0 * rate
    if has_slider(params):
        m_slider = slip_moment(delta, rate, params, region, memory)
    return m_spring, m_contact, m_slider


@njit(cache=True)
def table_energy(delta, table, params, memory):
    """The spring's strain energy [J] (the slider's is not stored energy: friction has
    none, and the hysteretic element's elastic part is left out, as it always was)."""
    return joint_energy(delta, table)


@njit(cache=True)
def table_held(region, params):
    """Friction holding the joint."""
    return stuck(region, params)


@njit(cache=True)
def table_free_region(region, params):
    """The region whose forces the holding moment is computed from: the spring's, the
    slider stuck (its moment then 0)."""
    return compose(spring_of(region), 0)


@njit(cache=True)
def table_region(delta, rate, table, params, region):
    """The region of a state: the spring's from the deflection and its rate, with
    ``region``'s slider mode (a slider keeps its mode through a restart; a held joint keeps
    its region). ``EXACT``: the spring's region alone."""
    if region != EXACT and stuck(region, params):
        return region
    spring = region_of(delta, rate, table)
    if region == EXACT:
        return spring
    return compose(spring, mode_of(region))


@njit(cache=True)
def table_decide(kind, region, delta, hold, table, params, memory):
    """The region and memory entered at a slider's event of kind ``kind`` from ``region``
    (RATE: the rate reached zero; STICK: the held joint's moment ``hold`` reached the
    static one). Friction holds at a rate's zero if ``|hold| <= M_s``, else slips in the
    direction of ``hold``; told to go on the way it was slipping, it holds (a tangency: a
    slide of zero length). The hysteretic element stops yielding: elastic again from its
    slider's new position (:func:`inside_memory`)."""
    spring = spring_of(region)
    if params[KINETIC] > 0.0:
        if kind == RATE and abs(hold) <= params[STATIC]:
            out = compose(spring, 0)
        else:
            out = compose(spring, 1 if hold > 0.0 else -1)
        if kind == RATE and out == region:
            out = compose(spring, 0)
        return out, memory
    return compose(spring, 0), inside_memory(delta, mode_of(region), params)


@njit(cache=True)
def inside_memory(delta, mode, slip):
    """The slider's position that leaves the hysteretic element at ``delta`` just inside
    its yield level on side ``mode``: ``delta - mode M_y / k_h`` moved by 1e-12 of the reach,
    and by whole floating-point steps until the level ``s + mode M_y / k_h`` (as the watched
    event computes it) lies strictly beyond ``delta`` (so that the restart does not count it
    as crossed at once when the rate is exactly zero there)."""
    reach = slip[YIELD] / slip[HYSTERESIS_STIFFNESS]
    memory = delta - mode * reach * (1.0 - 1e-12)
    if mode > 0:
        while memory + reach <= delta:
            memory = np.nextafter(memory, np.inf)
    else:
        while memory - reach >= delta:
            memory = np.nextafter(memory, -np.inf)
    return memory


@njit(cache=True)
def table_initial(delta, rate, hold, table, params, spring):
    """The region and memory at the flight's start from the spring's region ``spring``:
    friction slips with the joint's rate, or, at rest, holds unless the moment ``hold``
    needed exceeds the static one; a hysteretic element starts elastic, its slider where
    the deflection leaves it within its reach ``M_y / k_h``."""
    if params[KINETIC] > 0.0:
        if rate > 0.0:
            return compose(spring, 1), 0.0
        if rate < 0.0:
            return compose(spring, -1), 0.0
        if abs(hold) <= params[STATIC]:
            return compose(spring, 0), 0.0
        return compose(spring, 1 if hold > 0.0 else -1), 0.0
    memory = 0.0
    if params[HYSTERESIS_STIFFNESS] > 0.0:
        reach = params[YIELD] / params[HYSTERESIS_STIFFNESS]
        if abs(delta) > reach:
            memory = inside_memory(delta, 1 if delta > 0 else -1, params)
    return spring, memory
