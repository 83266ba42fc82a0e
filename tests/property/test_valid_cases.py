"""Property: every valid case over the whole schema validates, assembles to finite arrays
and flies a short span without an exception (any status; a flight that ends normally has
finite samples)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import event, given, settings

import slenderflight as sf
from slenderflight.dynamics import rhs
from slenderflight.simulation import initial_state

from .conftest import examples
from .strategies import case_dicts

#: The longest span flown [s], and the integration work allowed per flight, in units of
#: the fastest time scale of the model (spectral radius of the Jacobian at t = 0).
SPAN = 0.01
WORK = {"compiled": 1000.0, "scipy": 5.0}
SHORTEST_SPAN = 1e-6  # the schema's smallest solver.max_time


def spectral_radius(model: sf.Model) -> float:
    """Largest |eigenvalue| of the right-hand side's Jacobian at the initial state, and at
    the same state with the joint pushed onto a stop (where the spring acts), by central
    differences; a bound on the stiffness an explicit method must resolve."""
    p = model.arrays
    y0 = initial_state(model)
    contact = y0.copy()
    half_width = model.case.joint.half_width_rad
    contact[3] = contact[2] + p.joint_offsets[0] + 1.01 * half_width + 1e-9
    radius = 0.0
    for y in (y0, contact):
        f0 = rhs(0.0, y, 1.0, p)
        assert np.all(np.isfinite(f0)), "non-finite right-hand side at t = 0"
        jac = np.empty((y.size, y.size))
        for i in range(y.size):
            h = 1e-7 * max(1.0, abs(y[i]))
            yp, ym = y.copy(), y.copy()
            yp[i] += h
            ym[i] -= h
            jac[:, i] = (rhs(0.0, yp, 1.0, p) - rhs(0.0, ym, 1.0, p)) / (2.0 * h)
        if not np.all(np.isfinite(jac)):
            return math.inf
        radius = max(radius, float(np.abs(np.linalg.eigvals(jac)).max()))
    return radius


def assert_finite_model(model: sf.Model) -> None:
    for name, value in model.arrays._asdict().items():
        value = np.asarray(value, dtype=float)
        if name == "atmosphere_scale_height":
            assert value > 0.0, name
        else:
            assert np.all(np.isfinite(value)), name
    for modes in model.modes:
        assert np.all(np.isfinite(modes.frequencies)) and np.all(modes.frequencies > 0.0)


@settings(max_examples=examples("fly"))
@given(case_dicts())
def test_valid_cases_assemble_and_fly(data):
    """Validate, assemble (finite arrays, positive finite frequencies), fly up to 10 ms.

    The span is shortened so that the flight costs at most ``WORK`` of the model's fastest
    time scale; a model stiffer than that in the shortest span is assembled but not flown
    (counted as an event in the statistics)."""
    case = sf.case_from_dict(data)
    model = sf.assemble(case)
    assert_finite_model(model)
    radius = spectral_radius(model)
    span = min(SPAN, WORK[case.solver.backend] / radius) if radius > 0 else SPAN
    if span < SHORTEST_SPAN:
        event("assembled; too stiff to fly within the budget")
        event(f"radius 1e{int(math.log10(radius))}")
        return
    event(f"flown, {case.solver.backend} {case.solver.method}")
    traj = sf.simulate(model, max_time=span)
    assert isinstance(traj.status, sf.Status)
    event(f"status {traj.status.name}")
    assert traj.t.size >= 1 and traj.t[0] == 0.0
    if traj.status.ok:
        assert np.all(np.isfinite(traj.t)) and np.all(np.isfinite(traj.y))
        assert traj.t[-1] <= span * (1 + 1e-12)
        summary = traj.summary()
        assert summary["status"] == traj.status.name.lower()
        assert all(math.isfinite(v) for v in summary.values() if isinstance(v, float))


def test_the_flight_property_flies():
    """The budget above flies the paper case (the property is not vacuous)."""
    model = sf.assemble(sf.paper_case())
    radius = spectral_radius(model)
    assert 1e2 < radius < WORK["compiled"] / SHORTEST_SPAN
    traj = sf.simulate(model, max_time=min(SPAN, WORK["compiled"] / radius))
    assert traj.status is sf.Status.MAX_TIME and np.all(np.isfinite(traj.y))
