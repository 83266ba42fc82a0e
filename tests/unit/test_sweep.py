"""Parallel flights (``sweep.run_flights``) and the exact joint-region time budget."""

from __future__ import annotations

import pytest

import slenderflight as sf
from slenderflight.sweep import FlightJob, fly, run_flights


def _case(n_modes=1, **changes):
    base = {"solver.max_time": 2.0, "solver.sample_rate": 50.0, "thrust.force": 3000.0}
    return sf.paper_case(n_modes).with_changes(**(base | changes))


def test_pool_matches_in_process_and_keeps_job_order():
    """Two worker processes give bit-identical flights to the in-process run, in job order
    (the workers run the same compiled code on the same inputs)."""
    jobs = [
        FlightJob("slow", _case(2, **{"joint.freeplay_total_deg": 1.0}), history=True),
        FlightJob("fast", _case(0)),
        FlightJob("mid", _case(1, **{"initial.joint_angle_deg": -0.5})),
    ]
    seen = []
    pooled = run_flights(jobs, workers=2, progress=lambda d, n, r: seen.append((d, n, r.key)))
    local = [fly(job) for job in jobs]
    assert [r.key for r in pooled] == ["slow", "fast", "mid"]
    assert sorted(k for _, _, k in seen) == ["fast", "mid", "slow"]
    assert [d for d, _, _ in seen] == [1, 2, 3] and {n for _, n, _ in seen} == {3}
    for a, b in zip(pooled, local, strict=True):
        assert a.summary["range_m"] == b.summary["range_m"]
        assert a.summary["joint_switches"] == b.summary["joint_switches"]
    assert pooled[0].history is not None and pooled[1].history is None
    assert (pooled[0].history["t"] == local[0].history["t"]).all()


def test_bad_sweep_arguments():
    job = FlightJob("a", _case(0))
    with pytest.raises(ValueError, match="workers must be >= 1"):
        run_flights([job], workers=0)
    with pytest.raises(ValueError, match="distinct key"):
        run_flights([job, job], workers=1)


def test_region_times_are_exact_and_add_up():
    """The region budget comes from the located contact events: it sums to the flight time,
    agrees with a sample count at a fine sample rate, and a linear spring is all 'slack'."""
    case = _case(1, **{"joint.freeplay_total_deg": 1.0, "solver.sample_rate": 20000.0})
    traj = sf.simulate(sf.assemble(case))
    times = traj.region_times()
    assert traj.n_switches > 10
    assert sum(times.values()) == pytest.approx(traj.t[-1], rel=1e-12)
    dt = 1.0 / 20000.0
    for region, name in ((-1, "lower"), (0, "slack"), (1, "upper")):
        counted = (traj.region[1:] == region).sum() * dt
        assert counted == pytest.approx(times[name], abs=traj.n_switches * dt + 1e-9)
    after = traj.region_times(1.0)
    assert sum(after.values()) == pytest.approx(traj.t[-1] - 1.0, rel=1e-12)
    linear = sf.simulate(sf.assemble(_case(1, **{"joint.freeplay_total_deg": 0.0})))
    assert linear.region_times() == {"lower": 0.0, "slack": 2.0, "upper": 0.0}
    rec = fly(FlightJob("lin", linear.model.case))
    assert rec.coast_limit == "slack"
