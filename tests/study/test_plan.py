"""Plan expansion: cross and zip axes, ranges, and Monte Carlo draws per index."""

from __future__ import annotations

import numpy as np
import pytest

from slenderflight.study import Plan, draw_values, study_from_dict

BASE = {"base": "paper", "base_modes": 0}


def plan_of(**data) -> Plan:
    return Plan.of(study_from_dict({**BASE, **data}).spec)


def test_cross_axes_are_row_major_in_file_order():
    plan = plan_of(
        axes=[
            {"field": "initial.joint_angle_deg", "values": [-0.5, 0.5]},
            {"field": "initial.launch_angle_deg", "range": "10:30:10"},
        ]
    )
    assert plan.shape == (2, 3) and len(plan) == 6
    got = [tuple(f.values.values()) for f in plan.flights()]
    assert got == [(a, b) for a in (-0.5, 0.5) for b in (10.0, 20.0, 30.0)]
    assert [f.index for f in plan.flights()] == list(range(6))
    assert plan.flight(4).grid == (1, 1)


def test_zip_axes_move_together_in_one_dimension():
    plan = plan_of(
        axes=[
            {"field": "initial.speed", "values": [300.0, 400.0], "mode": "zip"},
            {"field": "initial.launch_angle_deg", "values": [10.0, 20.0, 30.0]},
            {"field": "thrust.force", "values": [1000.0, 2000.0], "mode": "zip"},
        ]
    )
    assert [d.name for d in plan.dims] == ["initial.speed", "initial.launch_angle_deg"]
    assert plan.shape == (2, 3)
    pairs = {(f.values["initial.speed"], f.values["thrust.force"]) for f in plan.flights()}
    assert pairs == {(300.0, 1000.0), (400.0, 2000.0)}


DRAWS = [
    {"field": "joint.stiffness", "distribution": "normal", "mean": 6e5, "std": 1e4},
    {"field": "initial.speed", "distribution": "uniform", "low": 350.0, "high": 450.0},
    {
        "field": "initial.joint_angle_deg",
        "distribution": "truncnormal",
        "mean": 0.0,
        "std": 1.0,
        "low": -0.5,
        "high": 2.0,
    },
]


def test_draws_depend_on_seed_and_index_only():
    small = plan_of(seed=11, samples=4, draws=DRAWS)
    large = plan_of(
        seed=11,
        samples=4,
        draws=DRAWS,
        axes=[{"field": "thrust.force", "values": [0.0, 1.0, 2.0]}],
    )
    assert len(small) == 4 and len(large) == 12
    for index in range(4):
        assert small.flight(index).values == {
            k: v for k, v in large.flight(index).values.items() if k != "thrust.force"
        }
    # the same as spawning children from the master seed
    children = np.random.SeedSequence(11).spawn(12)
    rng = np.random.default_rng(children[9])
    assert large.flight(9).values["joint.stiffness"] == rng.normal(6e5, 1e4)
    # a different seed, different draws
    assert plan_of(seed=12, samples=4, draws=DRAWS).flight(0).values != small.flight(0).values


def test_draws_follow_their_distributions():
    spec = study_from_dict({**BASE, "seed": 3, "samples": 4000, "draws": DRAWS}).spec
    values = np.array([list(draw_values(spec, i).values()) for i in range(4000)])
    k, speed, joint = values.T
    # 4000 samples: the mean within 4 standard errors
    assert abs(k.mean() - 6e5) < 4 * 1e4 / np.sqrt(4000)
    assert abs(k.std() / 1e4 - 1.0) < 0.05
    assert speed.min() >= 350.0 and speed.max() < 450.0
    assert abs(speed.mean() - 400.0) < 4 * (100 / np.sqrt(12)) / np.sqrt(4000)
    assert joint.min() >= -0.5 and joint.max() <= 2.0
    # truncated standard normal on [-0.5, 2]: mean (phi(a) - phi(b)) / (Phi(b) - Phi(a))
    from scipy.stats import truncnorm

    assert abs(joint.mean() - truncnorm.mean(-0.5, 2.0)) < 4 * truncnorm.std(-0.5, 2.0) / 63


def test_a_flight_index_out_of_range():
    with pytest.raises(IndexError, match="out of range"):
        plan_of().flight(1)
