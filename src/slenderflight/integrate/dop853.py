"""DOP853 with dense output, events and sampling in one Numba-compiled loop.

The step is the Dormand-Prince 8(5,3) pair with the error estimate and step-size control of
Hairer, Norsett & Wanner (1993), Sec. II.10 (the same rules as SciPy's ``DOP853``:
safety 0.9, factor limits 0.2 and 10, exponent -1/8). The 7th-order dense output costs three
extra right-hand-side evaluations and is built only for steps that hold a sample time or an
event sign change. Events and samples are handled by :mod:`slenderflight.integrate.common`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from slenderflight.dynamics import rhs, rhs_into
from slenderflight.integrate.common import (
    DOP853_DENSE,
    after_step,
    any_crossed,
    apogee_buffers,
    event_directions,
    event_values,
    initial_step,
    may_graze,
    smallest_step,
    state_at,
)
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
#: Hairer's stiffness test (HNW II, Sec. IV.2; the DOP853 code's): h * lambda estimated from
#: the last two stages; the step is stability-limited when it exceeds 6.1
STIFF_H_LAMBDA = 6.1
#: consecutive non-stiff tests that reset the count, as in the DOP853 code
NON_STIFF_RESET = 6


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
def _step(t, y, f, h, thrust_on, p, k, work, region, memory):
    """One DOP853 step; fills stages ``k[0..12]``; returns ``y_new`` (``k[12]`` = f_new).

    ``work`` (size n) holds each stage's input state."""
    n = y.size
    k[0] = f
    for s in range(1, N_STAGES):
        rhs_into(
            t + C[s] * h, _stage_state(y, h, k, A[s], s, work), thrust_on, p, k[s], region, memory
        )
    dy = np.zeros(n)
    for j in range(N_STAGES):
        b = B[j]
        if b != 0.0:
            for i in range(n):
                dy[i] += b * k[j, i]
    y_new = np.empty(n)
    for i in range(n):
        y_new[i] = y[i] + h * dy[i]
    rhs_into(t + h, y_new, thrust_on, p, k[N_STAGES], region, memory)
    return y_new


@njit(cache=True)
def _error_norm(k, h, y, y_new, rtol, atol):
    """HNW's combined 5th/3rd-order error norm of the step, weights from ``y`` and ``y_new``
    (element loops: no temporaries)."""
    n = y.size
    e5 = 0.0
    e3 = 0.0
    for i in range(n):
        err5 = 0.0
        err3 = 0.0
        for j in range(N_STAGES + 1):
            err5 += E5[j] * k[j, i]
            err3 += E3[j] * k[j, i]
        scale = atol + max(abs(y[i]), abs(y_new[i])) * rtol
        e5 += (err5 / scale) ** 2
        e3 += (err3 / scale) ** 2
    if e5 == 0.0 and e3 == 0.0:
        return 0.0
    return abs(h) * e5 / math.sqrt((e5 + 0.01 * e3) * n)


@njit(cache=True)
def _dense(t, y_old, y_new, h, thrust_on, p, k, work, region, memory):
    """Coefficients ``F`` (7, n) of the continuous extension on the step just taken."""
    n = y_old.size
    for s in range(3):
        stage = _stage_state(y_old, h, k, A_EXTRA[s], N_STAGES + 1 + s, work)
        rhs_into(t + C_EXTRA[s] * h, stage, thrust_on, p, k[N_STAGES + 1 + s], region, memory)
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
    k_sample,
    out_y,
    limits,
    levels,
    directions,
    max_steps,
    region,
    memory,
    stiff_after=0,
):
    """Integrate from ``t0`` to ``t_bound`` or the first terminal event, each joint held in
    its ``region``'s law (:func:`slenderflight.joints.joint_moment`) with its law's
    ``memory`` (arrays, one per joint, or one value for all). ``levels`` (row 0 the levels,
    row 1 the kinds, row 2 the joints) and ``directions`` are the joint laws' watched events
    (:func:`slenderflight.joints.law.watch_into`).

    With ``stiff_after > 0`` Hairer's stiffness test runs after every accepted step
    (``h * |lambda| ~ h |f(y_new) - f(y_12)| / |y_new - y_12|`` above 6.1, the stability
    limit of the method); after ``stiff_after`` stiff tests in a row (six non-stiff ones
    reset the count) the kernel returns with code 3 at the end of that step: the step is
    held by stability, not accuracy, and an implicit method will do better.

    ``samples`` is the flight's sample grid and ``out_y`` its preallocated rows; the samples
    after ``t0`` are written from row ``k_sample`` on (the first grid time after ``t0``).
    Returns ``(k_sample, n_apogee, apo_t, apo_y, event, t_end, y_end, n_rhs, code, last_h)``,
    ``k_sample`` being the first grid row not yet written; ``code`` is 0 on success, 1 when
    the step size fell below round-off, 2 after
    ``max_steps`` steps (a pause: calling again from ``t_end``, ``y_end`` with
    ``first_step = last_h`` continues the same step sequence).
    """
    n = y0.size
    direction = event_directions(directions)
    ctx = (thrust_on, region, memory)
    apo_t, apo_y = apogee_buffers(n)
    n_apo = 0
    ks = np.empty((N_STAGES + 4, n))
    work = np.empty(n)  # stage input state, reused
    no_dense = np.empty((0, 0))  # steps without a sample or a sign change build no extension
    t = t0
    y = y0.copy()
    f = rhs(t, y, thrust_on, p, region, memory)
    n_rhs = 1
    span = t_bound - t0
    if first_step > 0.0:
        h = first_step
    else:
        h = initial_step(t, y, f, thrust_on, p, rtol, atol, span, 7, region, memory)
        n_rhs += 1
    g_old = event_values(t, y, ctx, p, limits, levels)
    steps = 0
    stiff_count = 0
    non_stiff = 0
    while t < t_bound:
        steps += 1
        if steps > max_steps:
            return k_sample, n_apo, apo_t, apo_y, -1, t, y, n_rhs, 2, h
        rejected = False
        while True:
            min_step = smallest_step(t, span)
            if not h >= min_step:  # also a NaN step (a non-finite start)
                return k_sample, n_apo, apo_t, apo_y, -1, t, y, n_rhs, 1, h
            t_new = t + h
            if t_new > t_bound:
                t_new = t_bound
            h_step = t_new - t
            y_new = _step(t, y, f, h_step, thrust_on, p, ks, work, region, memory)
            n_rhs += N_STAGES
            err = _error_norm(ks, h_step, y, y_new, rtol, atol)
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
        if stiff_after > 0:  # work still holds the last stage's state (y_12)
            num = 0.0
            den = 0.0
            for i in range(n):
                num += (ks[N_STAGES, i] - ks[N_STAGES - 1, i]) ** 2
                den += (y_new[i] - work[i]) ** 2
            if den > 0.0 and h_step * math.sqrt(num / den) > STIFF_H_LAMBDA:
                stiff_count += 1
                non_stiff = 0
            else:
                non_stiff += 1
                if non_stiff == NON_STIFF_RESET:
                    stiff_count = 0
        g_new = event_values(t_new, y_new, ctx, p, limits, levels)
        has_sample = k_sample < samples.size and samples[k_sample] <= t_new
        crossing = any_crossed(g_old, g_new, direction) or may_graze(
            y, y_new, direction, levels, p, g_old, g_new
        )
        big_f = no_dense
        if has_sample or crossing:
            big_f = _dense(t, y, y_new, h_step, thrust_on, p, ks, work, region, memory)
            n_rhs += 3
        k_sample, n_apo, hit, t_hit, x_hit = after_step(
            DOP853_DENSE,
            big_f,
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
        )
        if hit >= 0:
            y_hit = state_at(DOP853_DENSE, big_f, y, x_hit)
            return k_sample, n_apo, apo_t, apo_y, hit, t_hit, y_hit, n_rhs, 0, h
        t = t_new
        y = y_new
        f = ks[N_STAGES].copy()
        g_old = g_new
        if stiff_after > 0 and stiff_count >= stiff_after and t < t_bound:
            return k_sample, n_apo, apo_t, apo_y, -1, t, y, n_rhs, 3, h
    return k_sample, n_apo, apo_t, apo_y, -1, t, y, n_rhs, 0, h
