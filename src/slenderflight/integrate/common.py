"""What the two compiled kernels (DOP853 and Radau IIA) share, in Numba.

* the weighted RMS norm and the initial step of Hairer, Norsett & Wanner (1993), Sec. II.4;
* the continuous extension of each method, behind one evaluator :func:`state_at`;
* the event functions, their sign-change test and their location on the continuous
  extension by the Illinois variant of regula falsi;
* the bookkeeping after an accepted step: apogees, samples and the first terminal event.

Event location runs to a time tolerance of a few ulps and returns the bracket end past the
crossing; the restart state is the continuous extension there, within round-off of the
boundary (on either side: the right-hand side applies the exact joint law, and the watched
crossing directions make a restart on the boundary safe).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from slenderflight.atmosphere import wind_at
from slenderflight.dynamics import joint_deflection, joint_rate, rhs
from slenderflight.integrate import APOGEE, FIRST_BOUNDARY, GROUND, VALIDITY
from slenderflight.integrate.dop853_tables import INTERPOLATOR_POWER
from slenderflight.integrate.hold import stuck_moment
from slenderflight.joints.law import DEFLECTION, RATE

DOP853_DENSE = 0  # 7th-order DOP853 extension, coefficients (7, n)
COLLOCATION = 1  # Radau IIA collocation cubic, coefficients (3, n)
MAX_APOGEES = 64  # per call; a flight has one apogee, a bouncing one a few


@njit(cache=True)
def rms_norm(v, scale):
    """``sqrt(mean((v / scale)^2))``."""
    s = 0.0
    for i in range(v.size):
        s += (v[i] / scale[i]) ** 2
    return math.sqrt(s / v.size)


@njit(cache=True)
def initial_step(t, y, f, thrust_on, p, rtol, atol, span, order, region, memory):
    """First step for a method whose local error is ``O(h^(order + 1))`` (HNW I, II.4);
    0 for an empty span (the kernels then take no step)."""
    if span <= 0.0:
        return 0.0
    scale = atol + np.abs(y) * rtol
    d0 = rms_norm(y, scale)
    d1 = rms_norm(f, scale)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = min(h0, span)
    f1 = rhs(t + h0, y + h0 * f, thrust_on, p, region, memory)
    d2 = rms_norm(f1 - f, scale) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / (order + 1.0))
    return min(100.0 * h0, h1, span)


@njit(cache=True)
def smallest_step(t, span):
    """The step below which a kernel gives up: 10 ulps of ``t``, and at least 1e-12 of the
    segment's span up to 1 s (near ``t = 0`` an ulp is a denormal, and ``1 / h`` would
    overflow). The span's share stops at 1e-12 s: a floor growing with the span made a
    flight with ``max_time = 1e6`` fail at its first contact that needed steps below 1e-6 s."""
    return max(10.0 * abs(np.nextafter(t, np.inf) - t), 1e-12 * min(span, 1.0))


@njit(cache=True)
def dop853_state(big_f, y_old, x):
    """DOP853's continuous extension at fraction ``x`` of the step (HNW I, II.6)."""
    y = np.zeros(y_old.size)
    for i in range(INTERPOLATOR_POWER):
        y += big_f[INTERPOLATOR_POWER - 1 - i]
        if i % 2 == 0:
            y *= x
        else:
            y *= 1.0 - x
    return y + y_old


@njit(cache=True)
def collocation_state(q, y_old, x):
    """Radau IIA's collocation polynomial, ``y_old + sum_k q[k] x^(k+1)`` (HNW II, IV.8)."""
    y = y_old.copy()
    power = 1.0
    for k in range(q.shape[0]):
        power *= x
        y += power * q[k]
    return y


@njit(cache=True)
def state_at(kind, dense, y_old, x):
    """The state at fraction ``x`` of the step from either method's dense coefficients."""
    if kind == COLLOCATION:
        return collocation_state(dense, y_old, x)
    return dop853_state(dense, y_old, x)


@njit(cache=True)
def apogee_buffers(n):
    """``(apo_t, apo_y)``: room for up to ``MAX_APOGEES`` apogees of states of size ``n``."""
    return np.empty(MAX_APOGEES), np.empty((MAX_APOGEES, n))


@njit(cache=True)
def validity_margin(y, p, limits):
    """``1 - max(|delta_k| / limit, |alpha_j| / limit, |tip_j| / (ratio L_j))``, where
    ``delta_k`` is joint k's deflection from its neutral (offset) angle and ``alpha_j`` is
    taken (at section j's clamp point, the reference point's air velocity plus the chain's)
    only while it moves faster than 1 m/s.

    Negative outside the limits and -1 for a non-finite state.
    """
    for i in range(y.size):
        if not math.isfinite(y[i]):
            return -1.0
    nd = y.size // 2
    n_sec = p.n_modes.size
    worst = 0.0
    for k in range(n_sec - 1):
        worst = max(worst, abs(joint_deflection(y, p, k)) / limits[0])
    vx = y[nd]  # through the air: the angle of attack is the aerodynamics' own
    if p.wind_on > 0.0:
        vx = y[nd] - wind_at(y[1], p.wind_altitude, p.wind_speed)
    vy = y[nd + 1]
    off = 2 + n_sec
    for j in range(n_sec):
        th = y[2 + j]
        if j >= 2:  # hung on the tip of section j - 1: its rate moves the clamp point
            i = j - 1
            thi = y[2 + i]
            li = p.side[i] * p.length[i]
            u_tip = 0.0
            ud_tip = 0.0
            for m in range(p.n_modes[i]):
                u_tip += p.tip_phi[i, m] * y[off - p.n_modes[i] + m]
                ud_tip += p.tip_phi[i, m] * y[nd + off - p.n_modes[i] + m]
            ci, si = math.cos(thi), math.sin(thi)
            vx += y[nd + 2 + i] * (-li * si - u_tip * ci) - ud_tip * si
            vy += y[nd + 2 + i] * (li * ci - u_tip * si) + ud_tip * ci
        u_ax = vx * math.cos(th) + vy * math.sin(th)
        v_n = -vx * math.sin(th) + vy * math.cos(th)
        if u_ax * u_ax + v_n * v_n > 1.0:
            worst = max(worst, abs(math.atan2(-v_n, u_ax)) / limits[1])
        tip = 0.0
        for i in range(p.n_modes[j]):
            tip += p.tip_phi[j, i] * y[off + i]
        worst = max(worst, abs(tip) / (limits[2] * p.length[j]))
        off += p.n_modes[j]
    return 1.0 - worst


@njit(cache=True)
def event_values(t, y, ctx, p, limits, levels):
    """All event functions at time ``t`` and state ``y`` (indices as in
    :mod:`slenderflight.integrate`). ``levels`` holds the joint laws' watched events
    (:func:`slenderflight.joints.law.watch_into`): row 0 their levels, row 1 their kinds,
    row 2 their joints; ``ctx`` is ``(thrust_on, region, memory)`` (per joint, or one for
    all), which a stuck joint's break-away needs."""
    nd = y.size // 2
    n_watch = levels.shape[1]
    g = np.empty(FIRST_BOUNDARY + n_watch)
    g[GROUND] = y[1]
    g[VALIDITY] = validity_margin(y, p, limits)
    g[APOGEE] = y[nd + 1]
    for b in range(n_watch):
        kind = levels[1, b]
        k = int(levels[2, b])
        if kind == DEFLECTION:
            g[FIRST_BOUNDARY + b] = joint_deflection(y, p, k) - levels[0, b]
        elif kind == RATE:
            g[FIRST_BOUNDARY + b] = joint_rate(y, p, k) - levels[0, b]
        else:  # STICK: the moment holding the stuck joint against the static one
            m_star = stuck_moment(t, y, ctx[0], p, ctx[1], ctx[2], k)
            g[FIRST_BOUNDARY + b] = abs(m_star) - levels[0, b]
    return g


@njit(cache=True)
def event_directions(directions):
    """The crossing direction of every event, the boundaries' from ``directions``."""
    direction = np.empty(FIRST_BOUNDARY + directions.size)
    direction[GROUND] = -1.0
    direction[VALIDITY] = -1.0
    direction[APOGEE] = -1.0
    for b in range(directions.size):
        direction[FIRST_BOUNDARY + b] = directions[b]
    return direction


@njit(cache=True)
def crossed(e, g0, g1, direction):
    """Sign change of event ``e`` over a step in its direction. A boundary event that starts
    exactly on zero (a restart) does not count; the ground does (launch from the ground
    downwards is an impact at once)."""
    if e == GROUND:
        return g0 >= 0.0 and g1 < 0.0
    if direction > 0:
        return g0 < 0.0 and g1 >= 0.0
    return g0 > 0.0 and g1 <= 0.0


@njit(cache=True)
def any_crossed(g_old, g_new, direction):
    for e in range(g_old.size):
        if crossed(e, g_old[e], g_new[e], direction[e]):
            return True
    return False


@njit(cache=True)
def locate(e, kind, dense, y_old, g0, g1, h, t, ctx, p, limits, levels, x_lo=0.0, x_hi=1.0):
    """Fraction of the step where event ``e`` crosses (Illinois) in ``[x_lo, x_hi]``, on the
    far side; ``g0`` and ``g1`` are the event function at ``x_lo`` and ``x_hi``.

    The bracket ``[lo, hi]`` keeps ``lo`` strictly on the starting side (the sign of ``g0``)
    and ``hi`` on the far side or on zero, so the returned ``hi`` is never before the crossing.
    """
    if g0 == 0.0:
        return x_lo
    lo, flo = x_lo, g0
    hi, fhi = x_hi, g1
    near_positive = g0 > 0.0
    side = 0
    tol = _fraction_tolerance(t, h)
    for _ in range(200):
        if hi - lo <= tol:
            break
        x = _secant(lo, flo, hi, fhi)
        y_x = state_at(kind, dense, y_old, x)
        fx = event_values(t + x * h, y_x, ctx, p, limits, levels)[e]
        lo, flo, hi, fhi, side = _narrow(lo, flo, hi, fhi, x, fx, side, near_positive)
    return hi


@njit(cache=True)
def _fraction_tolerance(t, h):
    """The bracket width, as a fraction of the step ``h``, at which a root search stops: a
    few ulps of ``t`` (and 1e-15 s near ``t = 0``)."""
    return (4.0 * 2.220446049250313e-16 * max(1.0, abs(t)) + 1e-15) / abs(h)


@njit(cache=True)
def _secant(lo, flo, hi, fhi):
    """The regula falsi point of the bracket, or its midpoint if that falls outside."""
    x = (lo * fhi - hi * flo) / (fhi - flo)
    if not (lo < x < hi):
        x = 0.5 * (lo + hi)
    return x


@njit(cache=True)
def _narrow(lo, flo, hi, fhi, x, fx, side, start_positive):
    """One Illinois update of the bracket ``[lo, hi]`` with ``f(x) = fx``: ``lo`` stays on
    the starting side (``f > 0`` when ``start_positive``), ``hi`` on the far side or on
    zero; the end kept twice in a row has its value halved. Returns ``(lo, flo, hi, fhi,
    side)``."""
    if fx == 0.0 or (fx > 0.0) != start_positive:
        if side == -1:
            flo *= 0.5
        return lo, flo, x, fx, -1
    if side == 1:
        fhi *= 0.5
    return x, fx, hi, fhi, 1


@njit(cache=True)
def _approach(y, e, direction, levels, p):
    """``(a, a_dot)`` of boundary event ``e`` at state ``y``: ``a = d (delta - level)`` (the
    event's joint's deflection) is negative on the side the boundary is watched from and
    reaches 0 at the crossing."""
    d = direction[e]
    b = e - FIRST_BOUNDARY
    k = int(levels[2, b])
    return d * (joint_deflection(y, p, k) - levels[0, b]), d * joint_rate(y, p, k)


@njit(cache=True)
def may_graze(y, y_new, direction, levels, p, g_old, g_new):
    """True when a watched boundary may have been crossed in the step without the sign
    change that :func:`any_crossed` tests: approached at the start and left at the end while
    both ends stay on the near side (an extremum of the deflection inside the step, which
    may cross the boundary and come back: an excursion shorter than the step), or on or
    beyond it at the start (see :func:`boundary_crossing`)."""
    for e in range(FIRST_BOUNDARY, FIRST_BOUNDARY + levels.shape[1]):
        if levels[1, e - FIRST_BOUNDARY] != DEFLECTION:
            # a rate or a moment: on or past its zero at the start (a restart, or a
            # break-away already due when the thrust stops): seen at once
            b0, b1 = direction[e] * g_old[e], direction[e] * g_new[e]
            if b0 > 0.0 or (b0 == 0.0 and b1 > 0.0):
                return True
            continue
        a0, r0 = _approach(y, e, direction, levels, p)
        a1, r1 = _approach(y_new, e, direction, levels, p)
        if a0 < 0.0 and a1 < 0.0 and r0 > 0.0 and r1 < 0.0:
            return True
        if a0 > 0.0 or (a0 == 0.0 and (r0 > 0.0 or a1 > 0.0)):
            return True
    return False


@njit(cache=True)
def _extremum(e, kind, dense, y_old, h, t, direction, levels, p, r0, r1):
    """Fraction of the step where the rate of boundary event ``e``'s approach function
    changes sign between ``r0`` (at 0) and ``r1`` (at 1), on the continuous extension
    (Illinois), and the approach function there."""
    lo, flo = 0.0, r0
    hi, fhi = 1.0, r1
    rising = r0 > 0.0
    tol = _fraction_tolerance(t, h)
    side = 0
    for _ in range(200):
        if hi - lo <= tol:
            break
        x = _secant(lo, flo, hi, fhi)
        fx = _approach(state_at(kind, dense, y_old, x), e, direction, levels, p)[1]
        lo, flo, hi, fhi, side = _narrow(lo, flo, hi, fhi, x, fx, side, rising)
    a_lo = _approach(state_at(kind, dense, y_old, lo), e, direction, levels, p)[0]
    a_hi = _approach(state_at(kind, dense, y_old, hi), e, direction, levels, p)[0]
    if rising:  # a maximum
        return (lo, a_lo) if a_lo >= a_hi else (hi, a_hi)
    return (lo, a_lo) if a_lo <= a_hi else (hi, a_hi)


@njit(cache=True)
def boundary_crossing(e, kind, dense, y, y_new, h, t, ctx, p, limits, levels, direction, g0, g1):
    """Fraction of the step at which boundary event ``e`` is crossed, or -1.

    With ``a = d (delta - level)`` (negative on the side the boundary is watched from):

    * ``a`` from negative to zero or positive: the crossing, located as any event;
    * negative at both ends, its rate positive at the start and negative at the end: the
      extremum inside the step is located (a root of the rate); if ``a`` reaches zero
      there, the crossing is located between the start and the extremum: an excursion
      shorter than the step is not stepped over;
    * zero or positive at the start (the state is on the boundary or, by round-off of a
      located restart, just past it): crossed at once (fraction 0) if it is past it or moves
      past it, else, if it is past it at the end, between the minimum inside the step and
      the end. So a segment never integrates its region's law on the wrong side of a
      boundary it watches.

    A rate or a moment event (a slider's; ``g0`` and ``g1`` its values at the step's ends)
    is located where its sign changes; from zero at the start (a restart on it) it counts
    only if it is past it at the end, then at once.
    """
    d = direction[e]
    if levels[1, e - FIRST_BOUNDARY] != DEFLECTION:
        b0, b1 = d * g0, d * g1
        if b0 < 0.0:
            if b1 >= 0.0:
                return locate(e, kind, dense, y, g0, g1, h, t, ctx, p, limits, levels)
            return -1.0
        if b0 > 0.0 or b1 > 0.0:
            return 0.0
        return -1.0
    a0, r0 = _approach(y, e, direction, levels, p)
    a1, r1 = _approach(y_new, e, direction, levels, p)
    if a0 < 0.0:
        if a1 >= 0.0:
            return locate(e, kind, dense, y, d * a0, d * a1, h, t, ctx, p, limits, levels)
        if r0 > 0.0 and r1 < 0.0:
            x_peak, a_peak = _extremum(e, kind, dense, y, h, t, direction, levels, p, r0, r1)
            if a_peak >= 0.0:
                return locate(
                    e,
                    kind,
                    dense,
                    y,
                    d * a0,
                    d * a_peak,
                    h,
                    t,
                    ctx,
                    p,
                    limits,
                    levels,
                    0.0,
                    x_peak,
                )
        return -1.0
    if a0 > 0.0 or r0 > 0.0:
        return 0.0
    if r0 == 0.0:  # on it at rest (a start at rest on a breakpoint): the step decides
        return 0.0 if a1 > 0.0 else -1.0
    if a1 <= 0.0:
        return -1.0
    if r1 <= 0.0:  # no single minimum to bracket from: at once
        return 0.0
    x_low, a_low = _extremum(e, kind, dense, y, h, t, direction, levels, p, r0, r1)
    if a_low >= 0.0:
        return 0.0
    return locate(e, kind, dense, y, d * a_low, d * a1, h, t, ctx, p, limits, levels, x_low, 1.0)


@njit(cache=True)
def after_step(
    kind,
    dense,
    t,
    y,
    y_new,
    t_new,
    h_step,
    g_old,
    g_new,
    direction,
    crossing,
    samples,
    k_sample,
    out_y,
    apo_t,
    apo_y,
    n_apo,
    ctx,
    p,
    limits,
    levels,
):
    """Record the apogees and samples of the accepted step ``t -> t_new`` (``h_step = t_new -
    t``) and find its first terminal event.

    ``dense`` is the step's continuous extension (any shape when the step holds no sample and
    no sign change); ``crossing`` is ``any_crossed(g_old, g_new, direction)`` or
    ``may_graze(...)``, which the kernel needs first to decide whether to build ``dense``.
    A boundary whose event function has the same sign at both ends is crossed all the same
    when the extremum of the joint deflection inside the step (a root of its rate on the
    continuous extension) lies beyond it: the crossing is then located between the step's
    start and that extremum, so an excursion shorter than a step is not stepped over.
    ``samples`` is the flight's whole sample grid and ``out_y`` its output rows (row
    ``k`` holds the state at ``samples[k]``); the samples from ``k_sample`` on that fall in
    the step are written there, so a flight's samples cost the same however many segments
    it has. Writes into ``out_y`` and ``apo_t``/``apo_y``; returns ``(k_sample, n_apo,
    hit, t_hit, x_hit)``, with ``hit = -1`` when no terminal event falls in the step;
    ``x_hit`` is the event's fraction of the step, at which the caller evaluates the
    restart state (the fraction the event was located at, so that the state is on the far
    side of the boundary or on it).
    """
    n_ev = g_old.size
    t_hit = np.inf
    x_hit = 1.0
    hit = -1
    if crossing:
        for e in range(n_ev):
            if e == APOGEE:
                continue
            if e >= FIRST_BOUNDARY:
                x = boundary_crossing(
                    e,
                    kind,
                    dense,
                    y,
                    y_new,
                    h_step,
                    t,
                    ctx,
                    p,
                    limits,
                    levels,
                    direction,
                    g_old[e],
                    g_new[e],
                )
                if x < 0.0:
                    continue
            elif crossed(e, g_old[e], g_new[e], direction[e]):
                x = locate(e, kind, dense, y, g_old[e], g_new[e], h_step, t, ctx, p, limits, levels)
            else:
                continue
            t_e = t + x * h_step
            if t_e < t_hit:
                t_hit, hit, x_hit = t_e, e, x
        if crossed(APOGEE, g_old[APOGEE], g_new[APOGEE], direction[APOGEE]):
            x = locate(
                APOGEE,
                kind,
                dense,
                y,
                g_old[APOGEE],
                g_new[APOGEE],
                h_step,
                t,
                ctx,
                p,
                limits,
                levels,
            )
            t_e = t + x * h_step
            if t_e <= t_hit and n_apo < MAX_APOGEES:
                apo_t[n_apo] = t_e
                apo_y[n_apo] = state_at(kind, dense, y, x)
                n_apo += 1
    t_stop = min(t_hit, t_new)
    while k_sample < samples.size and samples[k_sample] <= t_stop:
        ts = samples[k_sample]
        if ts == t_new:
            out_y[k_sample] = y_new
        else:
            out_y[k_sample] = state_at(kind, dense, y, (ts - t) / h_step)
        k_sample += 1
    return k_sample, n_apo, hit, t_hit, x_hit
