"""The joint law: a rotational spring with a symmetric freeplay dead band (paper Fig. 4).

With ``delta = theta2 - theta1 - offset`` and half-width ``h`` the law is piecewise linear::

    lower contact (-1):  M = K (delta + h)      for delta < -h
    slack          (0):  M = 0                  for |delta| <= h
    upper contact (+1):  M = K (delta - h)      for delta > h

``M`` is the elastic moment of the spring: it acts as ``+M`` on the aft section's pitch
equation and ``-M`` on the forward one. ``h = 0`` is a linear spring. The moment is
continuous and its slope jumps at ``delta = +-h``; the integrator ends a segment at each of
those kinks (an event) and restarts there, so that every step sees one linear law.
Within a segment the right-hand side holds the segment's region (``joint_moment(...,
region)``), so no step integrates across the kink. This module is the one place that knows
the law; swapping it changes nothing else.
"""

from __future__ import annotations

import numpy as np
from numba import njit

LOWER, SLACK, UPPER = -1, 0, 1
#: the law as a function of the deflection alone (no region held): linearisation, energy
EXACT = 2


@njit(cache=True)
def joint_moment(delta, half_width, stiffness, region=EXACT):
    """Spring moment ``M`` [N m] for joint deflection ``delta`` [rad] (real or complex; the
    region is decided by the real part).

    ``region`` (LOWER, SLACK or UPPER) holds that region's linear law whatever ``delta`` is:
    the law a segment of the flight integrates, continued smoothly past the boundary that
    ends the segment, so that the step that crosses it integrates a smooth right-hand side
    (its error estimate and continuous extension stay valid up to the crossing, where the
    law changes and the moment is continuous). ``EXACT`` (the default) takes the region
    from ``delta``. A linear spring (``half_width == 0``) has one law.
    """
    if region != EXACT and half_width > 0.0:
        if region == UPPER:
            return stiffness * (delta - half_width)
        if region == LOWER:
            return stiffness * (delta + half_width)
        return 0.0 * delta
    # closed comparisons: on a boundary both sides give 0, and a linear spring (h = 0) keeps
    # its slope K at delta = 0, which the complex-step linearisation differentiates
    if delta.real >= half_width:
        return stiffness * (delta - half_width)
    if delta.real <= -half_width:
        return stiffness * (delta + half_width)
    return 0.0 * delta


@njit(cache=True)
def contact_moment(delta, rate, half_width, damping, region=EXACT):
    """The contact dashpot's moment ``damping * rate`` [N m] while the joint is on a stop
    (``region`` LOWER or UPPER, or with EXACT ``|delta| > half_width``), 0 in the dead
    band; a linear spring (``half_width == 0``) is always in contact. Like the spring's,
    it acts ``+M`` on the aft section and ``-M`` on the forward one. It jumps at a contact's
    start and end, where the flight restarts (the switching events), so every step sees a
    smooth law."""
    if damping == 0.0:
        return 0.0 * rate
    if half_width == 0.0:
        return damping * rate
    if region == EXACT:
        if delta.real > half_width or delta.real < -half_width:
            return damping * rate
        return 0.0 * rate
    if region == SLACK:
        return 0.0 * rate
    return damping * rate


@njit(cache=True)
def joint_energy(delta, half_width, stiffness):
    """Strain energy of the spring [J] (0 without a spring: a rigid joint)."""
    if stiffness == 0.0:
        return 0.0 * delta
    m = joint_moment(delta, half_width, stiffness)
    return 0.5 * m * m / stiffness


@njit(cache=True)
def region_of(delta, delta_rate, half_width):
    """Contact region of a state; on a boundary the rate says which side it is entering.

    A linear spring (``half_width == 0``) is reported as region 0 throughout.
    """
    if half_width == 0.0:
        return SLACK
    if delta == half_width:
        return SLACK if delta_rate < 0.0 else UPPER
    if delta == -half_width:
        return SLACK if delta_rate > 0.0 else LOWER
    if delta > half_width:
        return UPPER
    if delta < -half_width:
        return LOWER
    return SLACK


def regions_of(delta: np.ndarray, delta_rate: np.ndarray, half_width: float) -> np.ndarray:
    """:func:`region_of` over arrays of states (one NumPy pass; the same decisions)."""
    delta = np.asarray(delta, dtype=float)
    delta_rate = np.asarray(delta_rate, dtype=float)
    region = np.full(delta.shape, SLACK, dtype=np.int64)
    if half_width == 0.0:
        return region
    region[delta > half_width] = UPPER
    region[delta < -half_width] = LOWER
    # on a boundary: the contact side unless the rate points into the dead band
    region[(delta == half_width) & ~(delta_rate < 0.0)] = UPPER
    region[(delta == -half_width) & ~(delta_rate > 0.0)] = LOWER
    return region


@njit(cache=True)
def watch_into(region, half_width, levels, directions, nexts):
    """The region boundaries to watch from ``region``, written into ``levels`` (the
    deflection at the boundary), ``directions`` (+1 when ``delta`` increases through it)
    and ``nexts`` (the region entered); returns how many (0, 1 or 2)."""
    if half_width == 0.0:
        return 0
    if region == SLACK:
        levels[0], directions[0], nexts[0] = half_width, 1.0, UPPER
        levels[1], directions[1], nexts[1] = -half_width, -1.0, LOWER
        return 2
    if region == UPPER:
        levels[0], directions[0], nexts[0] = half_width, -1.0, SLACK
    else:
        levels[0], directions[0], nexts[0] = -half_width, 1.0, SLACK
    return 1


def boundaries(region: int, half_width: float) -> list[tuple[float, int, int]]:
    """Region boundaries to watch: ``(delta_at_boundary, crossing_direction, next_region)``
    (the rule of :func:`watch_into`, as a list).

    ``crossing_direction`` is +1 when ``delta`` increases through the boundary.
    """
    levels, directions = np.empty(2), np.empty(2)
    nexts = np.empty(2, dtype=np.int64)
    count = watch_into(region, half_width, levels, directions, nexts)
    return [(float(levels[i]), int(directions[i]), int(nexts[i])) for i in range(count)]


def region_name(region: int) -> str:
    """Readable name of a region."""
    return {LOWER: "lower", SLACK: "slack", UPPER: "upper"}[int(region)]
