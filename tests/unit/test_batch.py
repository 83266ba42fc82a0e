"""simulate_many: many flights on threads of one process (the compiled flight releases the
GIL). The same flights as one by one, in the items' order; errors kept per flight."""

from __future__ import annotations

import numpy as np
import pytest

import slenderflight as sf
from slenderflight.batch import simulate_many
from slenderflight.integrate import flight


def _cases():
    base = sf.paper_case(0).with_changes(
        **{"joint.freeplay_total_deg": 1.0, "thrust.force": 3000.0, "solver.max_time": 2.0}
    )
    return [
        base.with_changes(**{"initial.launch_angle_deg": a, "initial.joint_angle_deg": j})
        for a, j in ((20.0, -0.8), (45.0, 0.3), (60.0, 0.8), (30.0, 0.0))
    ]


def test_threads_give_the_flights_of_one_by_one_in_order():
    """Two threads over four cases (Models and Cases mixed): every trajectory is bit-identical
    to simulate() of the same model in this process, in the items' order."""
    cases = _cases()
    models = [sf.assemble(c) for c in cases]
    alone = [sf.simulate(m) for m in models]
    items = [models[0], cases[1], models[2], cases[3]]
    done = []
    many = simulate_many(items, threads=2, progress=lambda d, n: done.append((d, n)))
    assert done[-1] == (4, 4) and len(done) == 4
    for a, b in zip(alone, many, strict=True):
        assert b.model.case == a.model.case
        np.testing.assert_array_equal(a.t, b.t)
        np.testing.assert_array_equal(a.y, b.y)
        assert a.events == b.events and a.status is b.status and a.n_rhs == b.n_rhs


def test_reduce_options_and_errors_per_flight():
    """reduce runs in the worker; the flight options apply to every flight; a failing item is
    returned as its exception (or raised with raise_errors) and the others still fly."""
    cases = _cases()[:2]
    out = simulate_many(
        [cases[0], "not a case", cases[1]], threads=2, reduce=lambda tr: tr.summary(), max_time=0.5
    )
    assert out[0]["flight_time_s"] == pytest.approx(0.5)
    assert out[2]["flight_time_s"] == pytest.approx(0.5)
    assert isinstance(out[1], Exception)
    with pytest.raises(AttributeError):  # assembling a string
        simulate_many([cases[0], "not a case"], threads=1, raise_errors=True, max_time=0.1)
    with pytest.raises(TypeError, match="cancel"):
        simulate_many(cases, cancel=lambda: True)
    with pytest.raises(ValueError, match="threads"):
        simulate_many(cases, threads=0)


def test_cancel_stops_a_flight_at_its_first_pause():
    """simulate(cancel=...) polls the function before the compiled flight and at its pauses:
    True stops the flight there with status INTERRUPTED and its samples kept (here the
    initial state: a batch cancelled before a flight starts returns it unflown)."""
    model = sf.assemble(_cases()[0])
    full = sf.simulate(model, max_time=2.0)
    cut = sf.simulate(model, max_time=2.0, cancel=lambda: True)
    assert cut.status is sf.Status.INTERRUPTED
    assert cut.t[-1] == 0.0 and cut.n_rhs == 0
    common = np.isin(cut.t, full.t)
    np.testing.assert_array_equal(cut.y[common], full.y[np.isin(full.t, cut.t[common])])


def test_the_compiled_flight_releases_the_gil():
    """What lets threads share the cores: the flight kernel is compiled with nogil."""
    assert flight.fly.targetoptions.get("nogil") is True
