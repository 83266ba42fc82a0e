"""Radau IIA of order 5 with dense output, events and sampling in one Numba-compiled loop.

The implicit, L-stable three-stage collocation method of Hairer & Wanner (1996), *Solving
Ordinary Differential Equations II*, Sec. IV.8, organised as their RADAU5 and SciPy's
``Radau``, whose constants and rules this kernel uses:

* the stage equations are solved by simplified Newton iterations in the eigenbasis of the
  Runge-Kutta matrix (one real and one complex linear system of the state's size per
  iteration, at most 6 iterations, convergence judged by the contraction rate);
* the Jacobian is the **complex-step derivative** of the right-hand side (one complex
  evaluation per state, counted in ``n_rhs``; exact to round-off except that the air
  density is read at the real altitude, so its altitude gradient is left out, which slows
  Newton at most). It is reused over steps and recomputed only when Newton converges
  slowly; the step and its factorised iteration matrices are kept while the predicted
  step factor is below 1.2 (as in SciPy: a predicted decrease waits for a rejection);
* the error is the third-order embedded estimate filtered by ``(I - h gamma J)^-1`` (stiff
  components do not inflate it), with Gustafsson's predictive step control;
* the continuous extension is the collocation cubic through the stages.

Differences from SciPy's ``Radau``: the analytic (complex-step) Jacobian instead of finite
differences; the step ratio of the predictive controller is the accepted step (as in
RADAU5); and a non-finite error estimate rejects the step. After a pause or a restart the
Jacobian is recomputed and the controller starts afresh.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from slenderflight.dynamics import rhs
from slenderflight.integrate.common import (
    COLLOCATION,
    after_step,
    any_crossed,
    apogee_buffers,
    collocation_state,
    event_directions,
    event_values,
    initial_step,
    may_graze,
    rms_norm,
    smallest_step,
)
from slenderflight.joints import EXACT

S6 = 6.0**0.5
C = np.array([(4.0 - S6) / 10.0, (4.0 + S6) / 10.0, 1.0])  # collocation nodes
E = np.array([-13.0 - 7.0 * S6, -13.0 + 7.0 * S6, -1.0]) / 3.0  # embedded error weights
# A = T diag(MU_REAL, MU_COMPLEX, conj) T^-1, the inverse Runge-Kutta matrix's eigenvalues
MU_REAL = 3.0 + 3.0 ** (2.0 / 3.0) - 3.0 ** (1.0 / 3.0)
MU_COMPLEX = (3.0 + 0.5 * (3.0 ** (1.0 / 3.0) - 3.0 ** (2.0 / 3.0))) - 0.5j * (
    3.0 ** (5.0 / 6.0) + 3.0 ** (7.0 / 6.0)
)
T = np.array(
    [
        [0.09443876248897524, -0.14125529502095421, 0.03002919410514742],
        [0.25021312296533332, 0.20412935229379994, -0.38294211275726192],
        [1.0, 1.0, 0.0],
    ]
)
TI = np.array(
    [
        [4.17871859155190428, 0.32768282076106237, 0.52337644549944951],
        [-4.17871859155190428, -0.32768282076106237, 0.47662355450055044],
        [0.50287263494578682, -2.57192694985560522, 0.59603920482822492],
    ]
)
TI_REAL = TI[0].copy()
TI_COMPLEX = TI[1] + 1j * TI[2]
P = np.array(  # collocation cubic: stage increments -> coefficients of x, x^2, x^3
    [
        [13.0 / 3.0 + 7.0 * S6 / 3.0, -23.0 / 3.0 - 22.0 * S6 / 3.0, 10.0 / 3.0 + 5.0 * S6],
        [13.0 / 3.0 - 7.0 * S6 / 3.0, -23.0 / 3.0 + 22.0 * S6 / 3.0, 10.0 / 3.0 - 5.0 * S6],
        [1.0 / 3.0, -8.0 / 3.0, 10.0 / 3.0],
    ]
)
NEWTON_MAXITER = 6
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0
COMPLEX_STEP = 1e-30
EPS = 2.220446049250313e-16


@njit(cache=True)
def lu_factor(a):
    """LU factorisation with partial pivoting of a copy of ``a`` (real or complex).

    Returns ``(lu, piv)``: unit lower and upper factors in one array, and the row swapped
    with row ``k`` at step ``k``. A zero pivot is left in place; solving with it gives a
    non-finite result, which the step control rejects.
    """
    n = a.shape[0]
    lu = a.copy()
    piv = np.empty(n, np.int64)
    for k in range(n):
        row = k
        big = abs(lu[k, k])
        for i in range(k + 1, n):
            if abs(lu[i, k]) > big:
                big = abs(lu[i, k])
                row = i
        piv[k] = row
        if row != k:
            for j in range(n):
                tmp = lu[k, j]
                lu[k, j] = lu[row, j]
                lu[row, j] = tmp
        d = lu[k, k]
        if d == 0.0:
            continue
        for i in range(k + 1, n):
            lu[i, k] /= d
            factor = lu[i, k]
            if factor != 0.0:
                for j in range(k + 1, n):
                    lu[i, j] -= factor * lu[k, j]
    return lu, piv


@njit(cache=True)
def lu_solve(lu, piv, b):
    """Solve ``a x = b`` from :func:`lu_factor`'s ``(lu, piv)``; returns a new ``x``.

    A zero pivot gives NaN from there on (not an exception), for the step control to
    reject."""
    n = b.size
    x = b.copy()
    for k in range(n):
        row = piv[k]
        if row != k:
            tmp = x[k]
            x[k] = x[row]
            x[row] = tmp
    for i in range(n):
        for k in range(i):
            x[i] -= lu[i, k] * x[k]
    for i in range(n - 1, -1, -1):
        for k in range(i + 1, n):
            x[i] -= lu[i, k] * x[k]
        if lu[i, i] == 0.0:
            x[i] = np.nan
        else:
            x[i] /= lu[i, i]
    return x


@njit(cache=True)
def jacobian(t, y, thrust_on, p, region=EXACT, memory=0.0):
    """``d rhs / d y`` by the complex step, column by column (exact to round-off)."""
    n = y.size
    jac = np.empty((n, n))
    yc = np.empty(n, np.complex128)
    for k in range(n):
        for i in range(n):
            yc[i] = y[i]
        yc[k] = y[k] + 1j * COMPLEX_STEP
        column = rhs(t, yc, thrust_on, p, region, memory)
        for i in range(n):
            jac[i, k] = column[i].imag / COMPLEX_STEP
    return jac


@njit(cache=True)
def _iteration_matrices(jac, h):
    """LU of ``MU_REAL / h - J`` and of ``MU_COMPLEX / h - J``."""
    n = jac.shape[0]
    real = -jac.copy()
    cplx = np.empty((n, n), np.complex128)
    for i in range(n):
        for j in range(n):
            cplx[i, j] = -jac[i, j]
        real[i, i] += MU_REAL / h
        cplx[i, i] += MU_COMPLEX / h
    lu_r, piv_r = lu_factor(real)
    lu_c, piv_c = lu_factor(cplx)
    return lu_r, piv_r, lu_c, piv_c


@njit(cache=True)
def _solve_collocation(
    t, y, h, z0, scale, tol, lu_r, piv_r, lu_c, piv_c, thrust_on, p, work, region, memory
):
    """Simplified Newton iterations for the stage increments ``Z`` (3, n).

    Returns ``(converged, iterations, Z, rate, evaluations)``; ``rate`` is the last
    contraction ratio (-1 before the second iteration).
    """
    n = y.size
    m_real = MU_REAL / h
    m_complex = MU_COMPLEX / h
    w = TI @ z0
    z = z0.copy()
    f = np.empty((3, n))
    dw = np.empty((3, n))
    f_real = np.empty(n)
    f_complex = np.empty(n, np.complex128)
    dw_norm_old = -1.0
    rate = -1.0
    converged = False
    iterations = 0
    evaluations = 0
    for k in range(NEWTON_MAXITER):
        iterations = k + 1
        finite = True
        for i in range(3):
            for c in range(n):
                work[c] = y[c] + z[i, c]
            f[i] = rhs(t + C[i] * h, work, thrust_on, p, region, memory)
            evaluations += 1
            for c in range(n):
                if not math.isfinite(f[i, c]):
                    finite = False
        if not finite:
            break
        for c in range(n):
            f_real[c] = (
                TI_REAL[0] * f[0, c]
                + TI_REAL[1] * f[1, c]
                + TI_REAL[2] * f[2, c]
                - m_real * w[0, c]
            )
            f_complex[c] = (
                TI_COMPLEX[0] * f[0, c]
                + TI_COMPLEX[1] * f[1, c]
                + TI_COMPLEX[2] * f[2, c]
                - m_complex * (w[1, c] + 1j * w[2, c])
            )
        dw_real = lu_solve(lu_r, piv_r, f_real)
        dw_complex = lu_solve(lu_c, piv_c, f_complex)
        s = 0.0
        for c in range(n):
            dw[0, c] = dw_real[c]
            dw[1, c] = dw_complex[c].real
            dw[2, c] = dw_complex[c].imag
            for r in range(3):
                s += (dw[r, c] / scale[c]) ** 2
        dw_norm = math.sqrt(s / (3 * n))
        if dw_norm_old >= 0.0:
            rate = dw_norm / dw_norm_old
        if rate >= 0.0 and (
            rate >= 1.0 or rate ** (NEWTON_MAXITER - k) / (1.0 - rate) * dw_norm > tol
        ):
            break
        w += dw
        z = T @ w
        if dw_norm == 0.0 or (rate >= 0.0 and rate / (1.0 - rate) * dw_norm < tol):
            converged = True
            break
        dw_norm_old = dw_norm
    return converged, iterations, z, rate, evaluations


@njit(cache=True)
def _predict_factor(h_abs, h_abs_old, err, err_old):
    """Gustafsson's predictive step factor (HNW II, Sec. IV.8, Eq. 8.25)."""
    if err == 0.0:
        return MAX_FACTOR
    multiplier = 1.0
    if err_old > 0.0 and h_abs_old > 0.0:
        multiplier = h_abs / h_abs_old * (err_old / err) ** 0.25
    return min(1.0, multiplier) * err**-0.25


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
):
    """Integrate from ``t0`` to ``t_bound`` or the first terminal event; the signature and
    returns of :func:`slenderflight.integrate.dop853.integrate_segment`."""
    n = y0.size
    direction = event_directions(directions)
    ctx = (thrust_on, region, memory)
    apo_t, apo_y = apogee_buffers(n)
    n_apo = 0
    work = np.empty(n)
    newton_tol = max(10.0 * EPS / rtol, min(0.03, rtol**0.5))
    t = t0
    y = y0.copy()
    f = rhs(t, y, thrust_on, p, region, memory)
    n_rhs = 1
    if first_step > 0.0:
        h_abs = first_step
    else:
        h_abs = initial_step(t, y, f, thrust_on, p, rtol, atol, t_bound - t0, 3, region, memory)
        n_rhs += 1
    h_abs_old = -1.0
    err_old = -1.0
    jac = jacobian(t, y, thrust_on, p, region, memory)
    n_rhs += n
    current_jac = True
    lu_r, piv_r, lu_c, piv_c = _iteration_matrices(jac, 1.0)  # types only; not valid yet
    lu_valid = False
    # the last step's collocation cubic, to extrapolate the next step's starting guess
    dense = np.zeros((3, n))
    have_dense = False
    t_old = t
    y_old = y
    h_old = 1.0
    z0 = np.zeros((3, n))
    g_old = event_values(t, y, ctx, p, limits, levels)
    steps = 0
    while t < t_bound:
        steps += 1
        if steps > max_steps:
            return k_sample, n_apo, apo_t, apo_y, -1, t, y, n_rhs, 2, h_abs
        min_step = smallest_step(t, t_bound - t0)
        if not h_abs >= min_step:  # also a NaN step (a non-finite start)
            h_abs = min_step
            h_abs_old = -1.0
            err_old = -1.0
        rejected = False
        newton_scale = atol + np.abs(y) * rtol  # the same for every retry of this step
        while True:
            if not h_abs >= min_step:
                return k_sample, n_apo, apo_t, apo_y, -1, t, y, n_rhs, 1, h_abs
            t_new = t + h_abs
            if t_new > t_bound:
                t_new = t_bound
            h = t_new - t
            h_abs = h
            for i in range(3):
                if have_dense:
                    guess = collocation_state(dense, y_old, (t + C[i] * h - t_old) / h_old)
                    z0[i] = guess - y
                else:
                    z0[i] = 0.0
            converged = False
            iterations = 0
            rate = -1.0
            z = z0
            while not converged:
                if not lu_valid:
                    lu_r, piv_r, lu_c, piv_c = _iteration_matrices(jac, h)
                    lu_valid = True
                converged, iterations, z, rate, used = _solve_collocation(
                    t,
                    y,
                    h,
                    z0,
                    newton_scale,
                    newton_tol,
                    lu_r,
                    piv_r,
                    lu_c,
                    piv_c,
                    thrust_on,
                    p,
                    work,
                    region,
                    memory,
                )
                n_rhs += used
                if not converged:
                    if current_jac:
                        break
                    jac = jacobian(t, y, thrust_on, p, region, memory)
                    n_rhs += n
                    current_jac = True
                    lu_valid = False
            if not converged:
                h_abs *= 0.5
                lu_valid = False
                continue
            y_new = y + z[2]
            ze = (E[0] * z[0] + E[1] * z[1] + E[2] * z[2]) / h
            error = lu_solve(lu_r, piv_r, f + ze)
            scale = atol + np.maximum(np.abs(y), np.abs(y_new)) * rtol
            err = rms_norm(error, scale)
            safety = 0.9 * (2 * NEWTON_MAXITER + 1) / (2 * NEWTON_MAXITER + iterations)
            if rejected and err > 1.0:
                error = lu_solve(lu_r, piv_r, rhs(t, y + error, thrust_on, p, region, memory) + ze)
                n_rhs += 1
                err = rms_norm(error, scale)
            if not math.isfinite(err):
                h_abs *= MIN_FACTOR
                lu_valid = False
                rejected = True
                continue
            if err > 1.0:
                factor = _predict_factor(h_abs, h_abs_old, err, err_old)
                h_abs *= max(MIN_FACTOR, safety * factor)
                lu_valid = False
                rejected = True
                continue
            break
        recompute_jac = iterations > 2 and rate > 1e-3
        factor = min(MAX_FACTOR, safety * _predict_factor(h_abs, h_abs_old, err, err_old))
        if not recompute_jac and factor < 1.2:
            factor = 1.0
        else:
            lu_valid = False
        f_new = rhs(t_new, y_new, thrust_on, p, region, memory)
        n_rhs += 1
        if recompute_jac:
            jac = jacobian(t_new, y_new, thrust_on, p, region, memory)
            n_rhs += n
            current_jac = True
        else:
            current_jac = False
        h_abs_old = h_abs
        err_old = err
        h_abs = h_abs * factor
        for k in range(3):
            dense[k] = P[0, k] * z[0] + P[1, k] * z[1] + P[2, k] * z[2]
        have_dense = True
        t_old, y_old, h_old = t, y, h
        g_new = event_values(t_new, y_new, ctx, p, limits, levels)
        k_sample, n_apo, hit, t_hit, x_hit = after_step(
            COLLOCATION,
            dense,
            t,
            y,
            y_new,
            t_new,
            h,
            g_old,
            g_new,
            direction,
            any_crossed(g_old, g_new, direction)
            or may_graze(y, y_new, direction, levels, p, g_old, g_new),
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
            y_hit = collocation_state(dense, y, x_hit)
            return k_sample, n_apo, apo_t, apo_y, hit, t_hit, y_hit, n_rhs, 0, h_abs
        t = t_new
        y = y_new
        f = f_new
        g_old = g_new
    return k_sample, n_apo, apo_t, apo_y, -1, t, y, n_rhs, 0, h_abs
