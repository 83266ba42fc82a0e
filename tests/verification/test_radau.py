"""The compiled Radau IIA kernel: its linear algebra, its Jacobian, and its flights against
the compiled DOP853 loop, which shares no stepping code with it (only the event functions).

References: Hairer & Wanner (1996), *Solving ODEs II*, Sec. IV.8 (Radau IIA of order 5,
L-stable); Martins, Sturdza & Alonso (2003), ACM TOMS 29(3) (the complex-step derivative).
"""

from __future__ import annotations

import numpy as np
import pytest

import slenderflight as sf
from slenderflight.dynamics import rhs
from slenderflight.integrate.compiled import run_segment
from slenderflight.integrate.radau import jacobian, lu_factor, lu_solve
from slenderflight.paper_case import paper_case_dict
from slenderflight.simulation import initial_state

from conftest import make_model, states_on_grid


@pytest.mark.parametrize("dtype", [float, complex])
def test_lu_solves_like_numpy(dtype):
    """Partial pivoting: a zero leading entry and a badly scaled row are solved to round-off."""
    rng = np.random.default_rng(3)
    n = 9
    a = rng.normal(size=(n, n)).astype(dtype)
    if dtype is complex:
        a += 1j * rng.normal(size=(n, n))
    a[0, 0] = 0.0  # needs a row swap
    a[4] *= 1e6
    b = rng.normal(size=n).astype(dtype)
    lu, piv = lu_factor(a)
    x = lu_solve(lu, piv, b)
    np.testing.assert_allclose(x, np.linalg.solve(a, b), rtol=1e-10, atol=1e-13)
    assert np.abs(a @ x - b).max() < 1e-8


def test_jacobian_matches_central_differences():
    """The complex-step Jacobian of the right-hand side against central differences, at a
    deformed, rotating, thrusting state inside the joint's stiff region."""
    model = make_model(2, joint={"freeplay_total_deg": 0.2})
    y = initial_state(model)
    n = y.size
    y[3] += 0.01  # beyond the dead band: the spring acts
    y[4:8] = [2e-3, -1e-3, 3e-3, 1e-3]
    y[n // 2 + 2 : n // 2 + 4] = [0.3, -0.2]
    y[n // 2 + 4 :] = [0.05, -0.02, 0.04, 0.01]
    p = model.arrays
    jac = jacobian(0.3, y, 1.0, p)
    fd = np.empty((n, n))
    for k in range(n):
        step = 1e-6 * max(1.0, abs(y[k]))
        yp, ym = y.copy(), y.copy()
        yp[k] += step
        ym[k] -= step
        fd[:, k] = (rhs(0.3, yp, 1.0, p) - rhs(0.3, ym, 1.0, p)) / (2 * step)
    scale = np.abs(fd).max(axis=1, keepdims=True) + 1e-6
    assert (np.abs(jac - fd) / scale).max() < 1e-6


def test_radau_matches_dop853_through_contacts():
    """Freeplay, aerodynamics, thrust and burn-out: the same switch sequence and samples as
    the explicit loop at a tighter tolerance.

    The flight switches 228 times in 0.8 s and each kink amplifies the global error: DOP853
    itself at rtol 1e-11 ends 2e-5 (relative) from DOP853 at 1e-13; Radau at 1e-11 ends 2e-6
    from it.

    Observed: switch times 6.8e-11 s and states 5.9e-8 apart with the newest versions,
    3.3e-10 s and 3.5e-7 with the oldest allowed (numpy 2.0.0 / scipy 1.13.0 / numba 0.60.0):
    margins of 30 and 29 at least. Both stay far inside what rtol 1e-11 asks for on this
    amplifying flight (``conftest.error_growth``: up to 1.6e-5 s and, in the first 0.1 s,
    1.3e-5), so the fixed bounds are the sharper test and hold on both configurations."""
    model = make_model(
        1,
        joint={"freeplay_total_deg": 1.0},
        thrust={"burn_time": 0.4},
        initial={"speed": 400.0, "launch_angle_deg": 45.0, "joint_angle_deg": -0.8},
    )
    a = sf.simulate(model, method="Radau", rtol=1e-11, atol=1e-13, max_time=0.8)
    b = sf.simulate(model, method="DOP853", rtol=1e-13, atol=1e-15, max_time=0.8)
    assert a.n_switches == b.n_switches >= 2
    ta = np.array([e.t for e in a.events if e.kind == "contact"])
    tb = np.array([e.t for e in b.events if e.kind == "contact"])
    np.testing.assert_allclose(ta, tb, atol=1e-8)
    grid = np.round(np.arange(0.0, 0.8 + 1e-9, 0.01), 9)
    ya = states_on_grid(a, grid)
    yb = states_on_grid(b, grid)
    assert ya.shape == yb.shape == (grid.size, model.layout.n_state)
    scale = np.abs(yb).max(axis=0) + 1e-6
    assert (np.abs(ya - yb) / scale).max() < 1e-5
    assert a.solver["method"] == "Radau"


def test_radau_steps_over_damped_stiff_modes():
    """Where the implicit method belongs: 8 modes per section (top structural frequency
    ~5e4 rad/s), 5 % modal damping, a linear joint. At the same tolerance the explicit loop is
    held at its stability limit and Radau IIA needs under a twentieth of its evaluations;
    against a tight reference, Radau's rigid-body states are accurate to 50 rtol = 5e-6 of
    their range and its tip deflections to 100 rtol = 1e-5 of theirs. (The top modes'
    velocities, about 1e-9 and below atol, are resolved by neither method at rtol 1e-7.)

    Observed (numpy 2.4.6 / numba 0.68.1 and the oldest allowed versions): rigid-body
    states 4.5e-7 (4.5 rtol: the global error of a few hundred steps, each held to rtol),
    tips 1.3e-7 (newest) and 6.5e-7 (oldest); Radau needs 1/116 of DOP853's evaluations.
    The bounds leave a margin of 11 and 15 for a different step sequence (a step rejected
    or accepted on round-off)."""
    model = make_model(
        8,
        joint={"freeplay_total_deg": 0.0},
        sections=[{**s, "modal_damping_ratio": 0.05} for s in paper_case_dict(8)["sections"]],
    )
    kw = {"max_time": 0.15, "rtol": 1e-7, "atol": 1e-9}
    a = sf.simulate(model, method="Radau", **kw)
    b = sf.simulate(model, method="DOP853", **kw)
    ref = sf.simulate(model, method="DOP853", max_time=0.15, rtol=1e-11, atol=1e-13)
    assert a.n_rhs * 20 < b.n_rhs, (a.n_rhs, b.n_rhs)
    assert np.array_equal(a.t, ref.t)
    nd = model.layout.n_dof
    rigid = [0, 1, 2, 3, nd, nd + 1, nd + 2, nd + 3]
    scale = np.abs(ref.y[:, rigid]).max(axis=0)
    assert (np.abs(a.y[:, rigid] - ref.y[:, rigid]) / scale).max() < 5e-6
    p = model.arrays
    for j in range(2):
        eta = model.layout.eta(j)
        tip_a, tip_ref = a.y[:, eta] @ p.tip_phi[j, :8], ref.y[:, eta] @ p.tip_phi[j, :8]
        assert np.abs(tip_a - tip_ref).max() < 1e-5 * np.abs(tip_ref).max()


def test_singular_iteration_matrix_gives_a_non_finite_solve():
    """A zero pivot is left for the step control to reject: the solve returns non-finite
    numbers instead of raising (the kernel then shrinks the step)."""
    for dtype in (float, complex):
        lu, piv = lu_factor(np.array([[1.0, 2.0], [2.0, 4.0]], dtype=dtype))
        x = lu_solve(lu, piv, np.array([1.0, 1.0], dtype=dtype))
        assert not np.all(np.isfinite(x))


@pytest.mark.parametrize("method", ["DOP853", "Radau"])
def test_kernels_stop_on_a_non_finite_start(method):
    """A non-finite state makes the first step size NaN; both kernels must stop with the
    round-off failure rather than loop on comparisons that NaN never satisfies. An empty
    span returns at once."""
    model = make_model(1)
    y0 = initial_state(model)
    samples = np.array([0.01])
    limits = np.array([1.0, 1.0, 1.0])
    kw = {"rtol": 1e-7, "atol": 1e-9, "samples": samples, "limits": limits, "watch": []}
    bad = y0.copy()
    bad[5] = np.nan
    seg = run_segment(model, 0.0, bad, 0.01, 1.0, first_step=None, method=method, **kw)
    assert seg.failed and seg.t.size == 0
    empty = run_segment(model, 0.3, y0, 0.3, 1.0, first_step=None, method=method, **kw)
    assert empty.event == -1 and empty.t_end == 0.3 and not empty.failed
    np.testing.assert_array_equal(empty.y_end, y0)
