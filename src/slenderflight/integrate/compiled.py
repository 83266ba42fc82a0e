"""DOP853 with dense output, events and sampling in one Numba-compiled loop.

The step is the Dormand-Prince 8(5,3) pair with the error estimate and step-size control of
Hairer, Norsett & Wanner (1993), Sec. II.10 (the same rules as SciPy's ``DOP853``:
safety 0.9, factor limits 0.2 and 10, exponent -1/8). The 7th-order dense output costs three
extra right-hand-side evaluations and is built only for steps that hold a sample time or an
event sign change. Events are located on the dense output by the Illinois variant of
regula falsi to a time tolerance of a few ulps (the bracket end past the crossing); the
restart state is the dense output at that time, within round-off of the boundary (on either
side: the right-hand side applies the exact joint law, and the watched crossing directions
make a restart on the boundary safe).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from slenderflight.dynamics import rhs
from slenderflight.integrate import APOGEE, FIRST_BOUNDARY, GROUND, VALIDITY, Segment
from slenderflight.integrate.dop853_tables import (
    A_EXTRA,
    C_EXTRA,
    E3,
    E5,
    INTERPOLATOR_POWER,
    N_STAGES,
    A,
    B,
    C,
    D,
)

SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0
ERROR_EXPONENT = -1.0 / 8.0
MAX_APOGEES = 64  # per call; a flight has one apogee, a bouncing one a few


@njit(cache=True)
def _norm(v, scale):
    s = 0.0
    for i in range(v.size):
        s += (v[i] / scale[i]) ** 2
    return math.sqrt(s / v.size)


@njit(cache=True)
def _stage_state(y, h, k, coefficients, count, work):
    """``work = y + h * sum_j coefficients[j] k[j]`` over ``j < count``, in place (the stage
    input; one buffer for every stage of every step)."""
    n = y.size
    for i in range(n):
        work[i] = 0.0
    for j in range(count):
        a = coefficients[j]
        if a != 0.0:
            for i in range(n):
                work[i] += a * k[j, i]
    for i in range(n):
        work[i] = y[i] + h * work[i]
    return work


@njit(cache=True)
def _step(t, y, f, h, thrust_on, p, k, work):
    """One DOP853 step; fills stages ``k[0..12]``; returns ``y_new`` (``k[12]`` = f_new).

    ``work`` (size n) holds each stage's input state."""
    n = y.size
    k[0] = f
    for s in range(1, N_STAGES):
        k[s] = rhs(t + C[s] * h, _stage_state(y, h, k, A[s], s, work), thrust_on, p)
    dy = np.zeros(n)
    for j in range(N_STAGES):
        if B[j] != 0.0:
            dy += B[j] * k[j]
    y_new = y + h * dy
    k[N_STAGES] = rhs(t + h, y_new, thrust_on, p)
    return y_new


@njit(cache=True)
def _error_norm(k, h, scale):
    n = scale.size
    err5 = np.zeros(n)
    err3 = np.zeros(n)
    for j in range(N_STAGES + 1):
        err5 += E5[j] * k[j]
        err3 += E3[j] * k[j]
    e5 = 0.0
    e3 = 0.0
    for i in range(n):
        e5 += (err5[i] / scale[i]) ** 2
        e3 += (err3[i] / scale[i]) ** 2
    if e5 == 0.0 and e3 == 0.0:
        return 0.0
    return abs(h) * e5 / math.sqrt((e5 + 0.01 * e3) * n)


@njit(cache=True)
def _dense(t, y_old, y_new, h, thrust_on, p, k, work):
    """Coefficients ``F`` (7, n) of the continuous extension on the step just taken."""
    n = y_old.size
    for s in range(3):
        stage = _stage_state(y_old, h, k, A_EXTRA[s], N_STAGES + 1 + s, work)
        k[N_STAGES + 1 + s] = rhs(t + C_EXTRA[s] * h, stage, thrust_on, p)
    big_f = np.empty((INTERPOLATOR_POWER, n))
    delta = y_new - y_old
    big_f[0] = delta
    big_f[1] = h * k[0] - delta
    big_f[2] = 2.0 * delta - h * (k[N_STAGES] + k[0])
    for r in range(4):
        acc = np.zeros(n)
        for j in range(N_STAGES + 4):
            if D[r, j] != 0.0:
                acc += D[r, j] * k[j]
        big_f[3 + r] = h * acc
    return big_f


@njit(cache=True)
def _interpolate(big_f, y_old, x):
    """State at fraction ``x`` of the step from the dense-output coefficients."""
    y = np.zeros(y_old.size)
    for i in range(INTERPOLATOR_POWER):
        y += big_f[INTERPOLATOR_POWER - 1 - i]
        if i % 2 == 0:
            y *= x
        else:
            y *= 1.0 - x
    return y + y_old


@njit(cache=True)
def validity_margin(y, p, limits):
    """``1 - max(|delta| / limit, |alpha_j| / limit, |tip_j| / (ratio L_j))``, where
    ``delta`` is the joint deflection from its neutral (offset) angle and ``alpha_j`` is taken
    only while the joint moves faster than 1 m/s.

    Negative outside the limits and -1 for a non-finite state.
    """
    for i in range(y.size):
        if not math.isfinite(y[i]):
            return -1.0
    nd = y.size // 2
    worst = abs(y[3] - y[2] - p.joint_offset) / limits[0]
    vx = y[nd]
    vy = y[nd + 1]
    off = 4
    for j in range(2):
        th = y[2 + j]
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
def _events(y, p, limits, levels, offset):
    nd = y.size // 2
    g = np.empty(FIRST_BOUNDARY + levels.size)
    g[GROUND] = y[1]
    g[VALIDITY] = validity_margin(y, p, limits)
    g[APOGEE] = y[nd + 1]
    delta = y[3] - y[2] - offset
    for b in range(levels.size):
        g[FIRST_BOUNDARY + b] = delta - levels[b]
    return g


@njit(cache=True)
def _crossed(e, g0, g1, direction):
    """Sign change of event ``e`` over a step in its direction. A boundary event that starts
    exactly on zero (a restart) does not count; the ground does (launch from the ground
    downwards is an impact at once)."""
    if e == GROUND:
        return g0 >= 0.0 and g1 < 0.0
    if direction > 0:
        return g0 < 0.0 and g1 >= 0.0
    return g0 > 0.0 and g1 <= 0.0


@njit(cache=True)
def _locate(e, big_f, y_old, g0, g1, h, t, p, limits, levels, offset):
    """Fraction of the step where event ``e`` crosses (Illinois), on the far side.

    The bracket ``[lo, hi]`` keeps ``lo`` strictly on the starting side (the sign of ``g0``)
    and ``hi`` on the far side or on zero, so the returned ``hi`` is never before the crossing.
    """
    if g0 == 0.0:
        return 0.0
    lo, flo = 0.0, g0
    hi, fhi = 1.0, g1
    near_positive = g0 > 0.0
    side = 0
    tol = (4.0 * 2.220446049250313e-16 * max(1.0, abs(t)) + 1e-15) / abs(h)
    for _ in range(200):
        if hi - lo <= tol:
            break
        x = (lo * fhi - hi * flo) / (fhi - flo)
        if not (lo < x < hi):
            x = 0.5 * (lo + hi)
        fx = _events(_interpolate(big_f, y_old, x), p, limits, levels, offset)[e]
        if fx == 0.0 or (fx > 0.0) != near_positive:
            hi, fhi = x, fx
            if side == -1:
                flo *= 0.5
            side = -1
        else:
            lo, flo = x, fx
            if side == 1:
                fhi *= 0.5
            side = 1
    return hi


@njit(cache=True)
def _initial_step(t, y, f, thrust_on, p, rtol, atol, span):
    scale = atol + np.abs(y) * rtol
    d0 = _norm(y, scale)
    d1 = _norm(f, scale)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = min(h0, span)
    f1 = rhs(t + h0, y + h0 * f, thrust_on, p)
    d2 = _norm(f1 - f, scale) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / 8.0)
    return min(100.0 * h0, h1, span)


@njit(cache=True)
def integrate_segment(
    t0,
    y0,
    t_bound,
    thrust_on,
    p,
    rtol,
    atol,
    first_step,
    samples,
    limits,
    levels,
    directions,
    offset,
    max_steps,
):
    """Integrate from ``t0`` to ``t_bound`` or the first terminal event.

    Returns ``(n_samples, out_y, n_apogee, apo_t, apo_y, event, t_end, y_end, n_rhs, code,
    last_h)``; ``code`` is 0 on success, 1 when the step size fell below round-off, 2 after
    ``max_steps`` steps (a pause: calling again from ``t_end``, ``y_end`` with
    ``first_step = last_h`` continues the same step sequence).
    """
    n = y0.size
    n_ev = FIRST_BOUNDARY + levels.size
    direction = np.empty(n_ev)
    direction[GROUND] = -1.0
    direction[VALIDITY] = -1.0
    direction[APOGEE] = -1.0
    for b in range(levels.size):
        direction[FIRST_BOUNDARY + b] = directions[b]
    out_y = np.empty((samples.size, n))
    apo_t = np.empty(MAX_APOGEES)
    apo_y = np.empty((MAX_APOGEES, n))
    n_apo = 0
    ks = np.empty((N_STAGES + 4, n))
    work = np.empty(n)  # stage input state, reused
    t = t0
    y = y0.copy()
    f = rhs(t, y, thrust_on, p)
    n_rhs = 1
    span = t_bound - t0
    h = first_step if first_step > 0.0 else _initial_step(t, y, f, thrust_on, p, rtol, atol, span)
    n_rhs += 0 if first_step > 0.0 else 1
    g_old = _events(y, p, limits, levels, offset)
    k_sample = 0
    while k_sample < samples.size and samples[k_sample] <= t0:
        k_sample += 1
    n_out = 0
    steps = 0
    while t < t_bound:
        steps += 1
        if steps > max_steps:
            return n_out, out_y, n_apo, apo_t, apo_y, -1, t, y, n_rhs, 2, h
        rejected = False
        while True:
            min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
            if h < min_step:
                return n_out, out_y, n_apo, apo_t, apo_y, -1, t, y, n_rhs, 1, h
            t_new = t + h
            if t_new > t_bound:
                t_new = t_bound
            h_step = t_new - t
            y_new = _step(t, y, f, h_step, thrust_on, p, ks, work)
            n_rhs += N_STAGES
            scale = atol + np.maximum(np.abs(y), np.abs(y_new)) * rtol
            err = _error_norm(ks, h_step, scale)
            if not math.isfinite(err):
                h = h_step * MIN_FACTOR
                rejected = True
                continue
            if err < 1.0:
                factor = MAX_FACTOR if err == 0.0 else min(MAX_FACTOR, SAFETY * err**ERROR_EXPONENT)
                if rejected:
                    factor = min(1.0, factor)
                h = h_step * factor
                break
            h = h_step * max(MIN_FACTOR, SAFETY * err**ERROR_EXPONENT)
            rejected = True
        g_new = _events(y_new, p, limits, levels, offset)
        crossing = False
        for e in range(n_ev):
            if _crossed(e, g_old[e], g_new[e], direction[e]):
                crossing = True
        has_sample = k_sample < samples.size and samples[k_sample] <= t_new
        big_f = np.empty((0, 0))
        if crossing or has_sample:
            big_f = _dense(t, y, y_new, h_step, thrust_on, p, ks, work)
            n_rhs += 3
        t_hit = np.inf
        hit = -1
        if crossing:
            for e in range(n_ev):
                if e == APOGEE or not _crossed(e, g_old[e], g_new[e], direction[e]):
                    continue
                x = _locate(e, big_f, y, g_old[e], g_new[e], h_step, t, p, limits, levels, offset)
                t_e = t + x * h_step
                if t_e < t_hit:
                    t_hit, hit = t_e, e
            if _crossed(APOGEE, g_old[APOGEE], g_new[APOGEE], direction[APOGEE]):
                x = _locate(
                    APOGEE,
                    big_f,
                    y,
                    g_old[APOGEE],
                    g_new[APOGEE],
                    h_step,
                    t,
                    p,
                    limits,
                    levels,
                    offset,
                )
                t_e = t + x * h_step
                if t_e <= t_hit and n_apo < MAX_APOGEES:
                    apo_t[n_apo] = t_e
                    apo_y[n_apo] = _interpolate(big_f, y, x)
                    n_apo += 1
        t_stop = min(t_hit, t_new)
        while k_sample < samples.size and samples[k_sample] <= t_stop:
            ts = samples[k_sample]
            if ts == t_new:
                out_y[n_out] = y_new
            else:
                out_y[n_out] = _interpolate(big_f, y, (ts - t) / h_step)
            n_out += 1
            k_sample += 1
        if hit >= 0:
            y_hit = _interpolate(big_f, y, (t_hit - t) / h_step)
            return n_out, out_y, n_apo, apo_t, apo_y, hit, t_hit, y_hit, n_rhs, 0, h
        t = t_new
        y = y_new
        f = ks[N_STAGES].copy()
        g_old = g_new
    return n_out, out_y, n_apo, apo_t, apo_y, -1, t, y, n_rhs, 0, h


def run_segment(
    model,
    t0,
    y0,
    t_bound,
    thrust_on,
    *,
    rtol,
    atol,
    first_step,
    samples,
    limits,
    watch,
    max_steps=20_000,
) -> Segment:
    """Python face of :func:`integrate_segment`; ``watch`` as from ``joint.boundaries``.

    Returns after at most ``max_steps`` steps with ``paused=True`` so that the caller can
    report progress and resume.
    """
    levels = np.array([b[0] for b in watch], dtype=float)
    directions = np.array([float(b[1]) for b in watch])
    res = integrate_segment(
        float(t0),
        np.asarray(y0, float),
        float(t_bound),
        float(thrust_on),
        model.arrays,
        float(rtol),
        float(atol),
        float(first_step or 0.0),
        samples,
        limits,
        levels,
        directions,
        float(model.arrays.joint_offset),
        int(max_steps),
    )
    n_out, out_y, n_apo, apo_t, apo_y, event, t_end, y_end, n_rhs, code, last_h = res
    failed = "step size fell below round-off (stiff or non-finite state)" if code == 1 else ""
    return Segment(
        t=samples[np.searchsorted(samples, t0, side="right") :][:n_out].copy(),
        y=out_y[:n_out].copy(),  # a view would keep the whole buffer alive
        apogee_t=apo_t[:n_apo].copy(),
        apogee_y=apo_y[:n_apo].copy(),
        event=int(event),
        t_end=float(t_end),
        y_end=np.asarray(y_end).copy(),
        n_rhs=int(n_rhs),
        failed=failed,
        last_step=float(last_h),
        paused=code == 2,
    )
