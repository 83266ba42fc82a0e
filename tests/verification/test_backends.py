"""The compiled DOP853 loop against SciPy's solve_ivp on the same model.

Both integrate the same right-hand side with the same method, tolerances and event set, so
they must agree to a small multiple of the tolerance; they share no integration code (step
control, dense output and event location are separate implementations).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.integrate._ivp.dop853_coefficients as scipy_tables

import slenderflight as sf
from slenderflight.integrate import dop853_tables as ours

from conftest import contact_times, error_growth, make_model, states_on_grid


def test_tables_are_dop853():
    """Our coefficient tables are the DOP853 tables (as SciPy ships them)."""
    n = ours.N_STAGES
    np.testing.assert_array_equal(ours.A, scipy_tables.A[:n, :n])
    np.testing.assert_array_equal(ours.A_EXTRA, scipy_tables.A[n + 1 :])
    np.testing.assert_array_equal(ours.C_EXTRA, scipy_tables.C[n + 1 :])
    for name in ("B", "E3", "E5", "D"):
        np.testing.assert_array_equal(getattr(ours, name), getattr(scipy_tables, name))
    np.testing.assert_array_equal(ours.C, scipy_tables.C[:n])


@pytest.mark.parametrize("n_modes", [0, 1])
def test_compiled_matches_scipy(n_modes):
    """Freeplay, aerodynamics, thrust and burn-out: same samples, switches and end state, to
    what rtol 1e-12 asks for on this flight.

    The flight switches 50 (rigid) or 228 (one mode) times in 0.8 s, and every impact
    amplifies an error: an initial joint-angle change grows 3e4 (rigid) or 3.7e5 times
    (relative state per radian) by 0.8 s, measured by :func:`conftest.error_growth`. Each
    contact leaves a joint-angle error of order rtol * Theta, so after k contacts the two
    integrations may differ by k * c * rtol * Theta * (amplification); c = 20
    (``conftest.CONTACT_ERROR``), where the worst seen is 1.74 (numpy 2.0.0 / scipy 1.13.0
    / numba 0.60.0, switch times of the one-mode flight; 0.07 with the newest versions).
    Observed differences: switch times 3.5e-9 / 9.1e-9 s and states 5.7e-7 / 8.1e-6 (rigid /
    one mode) with the oldest versions, 5e-11 / 1.8e-11 s and 7.9e-9 / 1.3e-8 with the
    newest; the old fixed bounds (1e-8 s, 1e-6) held only on the newest. None of the crossings
    is grazing (|joint rate| > 0.8 rad/s), so the switch counts agree.
    """
    model = make_model(
        n_modes,
        joint={"freeplay_total_deg": 1.0},
        thrust={"burn_time": 0.4},
        initial={"speed": 400.0, "launch_angle_deg": 45.0, "joint_angle_deg": -0.8},
    )
    kw = {"rtol": 1e-12, "atol": 1e-14, "max_time": 0.8}
    a = sf.simulate(model, backend="compiled", **kw)
    b = sf.simulate(model, backend="scipy", **kw)
    assert a.n_switches == b.n_switches >= 2
    grid = np.round(np.arange(0.0, 0.8 + 1e-9, 0.01), 9)
    growth = error_growth(model, grid, 0.8)
    ta, tb = contact_times(a), contact_times(b)
    assert np.all(np.abs(ta - tb) < growth.time_bound(kw["rtol"])), np.abs(ta - tb).max()
    ya = states_on_grid(a, grid)
    yb = states_on_grid(b, grid)
    assert ya.shape == yb.shape == (grid.size, model.layout.n_state)
    scale = np.abs(yb).max(axis=0) + 1e-6
    diff = (np.abs(ya - yb) / scale).max(axis=1)
    assert np.all(diff < growth.state_bound(kw["rtol"])), diff.max()
    # the bound is still sharp where it matters: a switch 1e-5 s off, or a state 1e-5 off
    # in the first 0.1 s, fails it
    assert growth.time_bound(kw["rtol"]).max() < 1e-5
    assert growth.state_bound(kw["rtol"])[grid <= 0.1].max() < 1e-5
    assert any(e.kind == "burnout" for e in a.events)


def test_compiled_ground_impact_and_apogee():
    """Ballistic flight with the compiled loop: impact and apogee located exactly."""
    model = make_model(
        0,
        aerodynamics={"enabled": False},
        thrust={"force": 0.0},
        initial={"speed": 50.0, "launch_angle_deg": 30.0},
    )
    traj = sf.simulate(model, backend="compiled", rtol=1e-11, atol=1e-11)
    g = model.case.gravity
    s = traj.summary()
    assert s["flight_time_s"] == pytest.approx(2 * 25.0 / g, rel=1e-10)
    assert s["max_height_m"] == pytest.approx(25.0**2 / (2 * g), rel=1e-10)
    assert [e.kind for e in traj.events] == ["apogee", "impact"]


def test_method_needs_scipy_backend():
    """A SciPy-only method with the compiled back-end is a clear error."""
    with pytest.raises(sf.CaseError, match="needs backend = 'scipy'"):
        sf.case_from_dict(
            {
                **make_model(0).case.model_dump(),
                "solver": {"method": "LSODA", "backend": "compiled"},
            }
        )
