"""Flights that stop with a status and keep what they computed; cost linear in samples.

* ``solver.max_wall_time``: the flight stops with ``Status.WALL_TIME`` at the next check and
  its samples up to there are the same as the unbounded flight's (the same step sequence);
* Ctrl-C (SIGINT) during a compiled flight stops it with ``Status.INTERRUPTED`` at the next
  pause, keeps the samples, and restores Python's handler;
* the sample grid: a flight that ends at impact gives bit-identical samples whatever grid
  ``max_time`` allows past impact, and a 1e6 s ``max_time`` does not raise the smallest
  step (it made the first fine contact fail before);
* the slow-flight estimate is a lower bound of the evaluations actually used, and warns
  where the structure or the forcing holds the step.
"""

from __future__ import annotations

import signal
import warnings

import numpy as np
import pytest

import slenderflight as sf
from slenderflight.cost import SlowFlightWarning, estimated_cost, warn_if_slow

from conftest import make_model


def _chattering(n_modes: int = 0):
    """Rigid sections, 1 deg freeplay, a coast at 400 m/s: many contacts in the first second."""
    return make_model(
        n_modes,
        joint={"freeplay_total_deg": 1.0},
        thrust={"force": 0.0},
        initial={"speed": 400.0, "launch_angle_deg": 45.0, "joint_angle_deg": -0.8},
    )


def test_wall_time_budget_stops_with_status_and_keeps_the_samples():
    """A budget far below the flight's cost stops it at the compiled flight's first pause
    (the whole 58 s coast to impact, 1 574 contacts and 0.41 M evaluations, takes several
    calls): status WALL_TIME, the message names the budget, and every sample kept equals
    the unbounded flight's at the same time (the budget changes nothing before it stops)."""
    model = _chattering()
    full = sf.simulate(model, max_time=100.0)
    cut = sf.simulate(model, max_time=100.0, max_wall_time=1e-9)
    assert full.status is sf.Status.IMPACT
    assert cut.status is sf.Status.WALL_TIME
    assert "max_wall_time" in cut.message and "1e-09 s of wall time" in cut.message
    assert not cut.status.ok
    assert cut.t[-1] < full.t[-1] and cut.t.size >= 2
    common = np.isin(cut.t, full.t)
    assert common.sum() >= cut.t.size - 1  # all but the stop state, which is off the grid
    np.testing.assert_array_equal(cut.y[common], full.y[np.isin(full.t, cut.t[common])])
    assert np.all(np.isfinite(cut.y))


def test_wall_time_budget_is_validated_like_the_case():
    model = _chattering()
    with pytest.raises(sf.CaseError, match="solver.max_wall_time"):
        sf.simulate(model, max_time=0.1, max_wall_time=-1.0)


@pytest.mark.parametrize("method", ["DOP853", "Radau"])
def test_ctrl_c_stops_a_compiled_flight_and_keeps_what_it_computed(method):
    """SIGINT raised at the first progress report (a pause of the kernel) stops the flight
    with INTERRUPTED; the samples kept are the uninterrupted flight's; the default SIGINT
    handler is back afterwards. The test installs Python's default handler first: a process
    started in the background by a non-interactive shell (as CI may be) inherits SIGINT
    ignored, and simulate leaves a handler that is not Python's default alone."""
    model = _chattering()
    full = sf.simulate(model, max_time=100.0, method=method)
    calls = []

    def progress(t):
        calls.append(t)
        if len(calls) == 1:
            signal.raise_signal(signal.SIGINT)

    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        cut = sf.simulate(model, max_time=100.0, method=method, progress=progress)
        restored = signal.getsignal(signal.SIGINT)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert restored is signal.default_int_handler
    assert cut.status is sf.Status.INTERRUPTED, cut.message
    assert "kept" in cut.message
    assert cut.t[-1] <= calls[0] + 1e-12 < full.t[-1]
    common = np.isin(cut.t, full.t)
    np.testing.assert_array_equal(cut.y[common], full.y[np.isin(full.t, cut.t[common])])


def test_flight_to_impact_does_not_depend_on_the_grid_past_impact():
    """A rigid flight of about 20 s to impact with about 560 contacts: max_time 100 s and
    1e6 s (a grid of 5e6 rows at 5 Hz) give bit-identical samples, events and status, and the
    smallest step is not raised by the long span (it made such flights fail at a contact
    before)."""
    model = make_model(
        0,
        joint={"freeplay_total_deg": 1.0},
        thrust={"force": 0.0},
        initial={"speed": 300.0, "launch_angle_deg": 20.0, "joint_angle_deg": -0.8},
    )
    short = sf.simulate(model, max_time=100.0, sample_rate=5.0)
    long = sf.simulate(model, max_time=1e6, sample_rate=5.0)
    assert short.status is sf.Status.IMPACT and long.status is sf.Status.IMPACT
    assert short.n_switches >= 100
    np.testing.assert_array_equal(short.t, long.t)
    np.testing.assert_array_equal(short.y, long.y)
    assert short.events == long.events


@pytest.mark.parametrize(
    ("n_modes", "changes", "cause"),
    [
        (3, {"joint.freeplay_total_deg": 0.0}, "structure"),
        (
            0,
            {"thrust.misalignment_amplitude_deg": 0.5, "thrust.misalignment_frequency": 1e5},
            "thrust",
        ),
    ],
)
def test_cost_estimate_is_a_lower_bound_of_the_evaluations(n_modes, changes, cause):
    """0.2 s of flight: DOP853's evaluations are at least the estimate. Three modes, linear
    joint: the top cantilever mode against DOP853's imaginary-axis stability limit (5.96; the
    method is held by accuracy above that floor on these flights). A thrust misalignment of
    1e5 rad/s: two steps per period (Nyquist; DOP853 takes 3-8)."""
    case = sf.paper_case(n_modes).with_changes(**changes)
    model = sf.assemble(case)
    traj = sf.simulate(model, max_time=0.2, method="DOP853")
    cost = estimated_cost(
        model, case.solver.model_copy(update={"max_time": 0.2, "method": "DOP853"})
    )
    assert cost["span_s"] == pytest.approx(0.2) and cost["cause"] == cause
    assert 0 < cost["evaluations"] <= traj.n_rhs, (cost, traj.n_rhs)


def test_slow_flights_warn_before_they_start():
    """No warning for the paper's example; a warning naming the cause for a structure whose
    top mode holds the explicit method (EI 1e12 N m^2, 8 modes) when DOP853 is asked for,
    none for Radau or auto (which goes over to Radau where the step is held by stability);
    and one for a thrust misalignment of 1e6 rad/s over a 100 s burn whatever the method."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warn_if_slow(sf.assemble(sf.paper_case()), sf.paper_case().solver)
    stiff = sf.paper_case(8)
    for j in range(2):
        stiff = stiff.with_changes(**{f"sections.{j}.bending_stiffness": 1e12})
    model = sf.assemble(stiff)
    with pytest.warns(SlowFlightWarning, match="top structural mode.*Radau"):
        warn_if_slow(model, stiff.solver.model_copy(update={"method": "DOP853"}))
    for method in ("Radau", "auto"):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            warn_if_slow(model, stiff.solver.model_copy(update={"method": method}))
    wobble = sf.paper_case(0).with_changes(
        **{
            "thrust.misalignment_amplitude_deg": 0.5,
            "thrust.misalignment_frequency": 1e6,
            "thrust.burn_time": 100.0,
        }
    )
    with pytest.warns(SlowFlightWarning, match="misalignment"):
        warn_if_slow(sf.assemble(wobble), wobble.solver)
