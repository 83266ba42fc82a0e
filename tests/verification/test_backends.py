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

from conftest import make_model, states_on_grid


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
    """Freeplay, aerodynamics, thrust and burn-out: same samples, switches and end state."""
    model = make_model(
        n_modes,
        joint={"freeplay_total_deg": 1.0},
        thrust={"burn_time": 0.4},
        initial={"speed": 400.0, "launch_angle_deg": 45.0, "joint_angle_deg": -0.8},
    )
    # this flight switches ~100-230 times in 0.8 s and each kink amplifies the global error
    # (about 1e4 x rtol), so the two are compared at a tight tolerance
    kw = {"rtol": 1e-12, "atol": 1e-14, "max_time": 0.8}
    a = sf.simulate(model, backend="compiled", **kw)
    b = sf.simulate(model, backend="scipy", **kw)
    assert a.n_switches == b.n_switches >= 2
    ta = np.array([e.t for e in a.events if e.kind == "contact"])
    tb = np.array([e.t for e in b.events if e.kind == "contact"])
    np.testing.assert_allclose(ta, tb, atol=1e-8)
    grid = np.round(np.arange(0.0, 0.8 + 1e-9, 0.01), 9)
    ya = states_on_grid(a, grid)
    yb = states_on_grid(b, grid)
    assert ya.shape == yb.shape == (grid.size, model.layout.n_state)
    scale = np.abs(yb).max(axis=0) + 1e-6
    assert (np.abs(ya - yb) / scale).max() < 1e-6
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
