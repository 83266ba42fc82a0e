"""Edge cases of the flight loop and inputs that must fail early and clearly."""

from __future__ import annotations

import numpy as np
import pytest

import slenderflight as sf
from slenderflight.cli import main
from slenderflight.joints import region_of, regions_of
from slenderflight.joints.piecewise import PiecewiseLinear, freeplay
from slenderflight.paper_case import paper_case_dict

from conftest import make_model


@pytest.mark.parametrize(
    ("backend", "method"), [("compiled", "DOP853"), ("compiled", "Radau"), ("scipy", "DOP853")]
)
def test_downward_launch_from_ground_is_an_immediate_impact(backend, method):
    """Launched downwards from altitude 0: impact at t = 0, not a flight underground."""
    model = make_model(
        0, thrust={"force": 0.0}, initial={"speed": 100.0, "launch_angle_deg": -10.0}
    )
    traj = sf.simulate(model, backend=backend, method=method, max_time=2.0)
    assert traj.status is sf.Status.IMPACT
    assert traj.t[-1] == pytest.approx(0.0, abs=1e-9)
    assert traj.y[:, 1].min() > -1e-6


def test_state_beyond_limits_at_start_stops_at_once():
    """An initial joint angle beyond max_joint_angle_deg: status 'limit' at t = 0."""
    model = make_model(
        0, initial={"speed": 100.0, "launch_angle_deg": 30.0, "joint_angle_deg": 40.0}
    )
    traj = sf.simulate(model, max_time=1.0)
    assert traj.status is sf.Status.LIMIT
    assert "initial state" in traj.message  # joint angle and alpha2 are both 40 deg here
    assert traj.t[-1] == 0.0


def test_end_state_kept_when_max_time_is_off_the_sample_grid():
    """max_time = 1.0025 s with 100 Hz output: the summary reports the state at 1.0025 s."""
    model = make_model(0, thrust={"force": 0.0})
    traj = sf.simulate(model, max_time=1.0025)
    assert traj.summary()["flight_time_s"] == pytest.approx(1.0025)
    short = sf.simulate(model, max_time=0.003)
    assert short.summary()["flight_time_s"] == pytest.approx(0.003)
    assert short.summary()["range_m"] > 0.0


def test_joint_limit_measured_from_the_offset():
    """With a 40 deg offset and the joint sitting on it, the joint-angle limit does not fire."""
    model = make_model(
        0,
        joint={"offset_deg": 40.0, "freeplay_total_deg": 0.0},
        thrust={"force": 0.0},
        initial={"speed": 100.0, "launch_angle_deg": 30.0, "joint_angle_deg": 40.0},
        aerodynamics={"enabled": False},
    )
    traj = sf.simulate(model, max_time=0.2)
    assert traj.status is sf.Status.MAX_TIME


def test_tabulated_section_needs_enough_elements():
    """n_modes beyond what n_elements resolves is a case error, not a traceback."""
    d = paper_case_dict(2)
    d["sections"][0]["mass_per_length"] = {"x": [0.0, 2.5], "value": [12.0, 8.0]}
    d["sections"][0]["n_elements"] = 4
    d["sections"][0]["n_modes"] = 6
    with pytest.raises(sf.CaseError, match="needs n_elements"):
        sf.case_from_dict(d)


def test_output_size_is_bounded():
    """max_time x sample_rate is bounded with a message naming both."""
    d = paper_case_dict(2)
    d["solver"].update(max_time=1e9, sample_rate=1000.0)
    with pytest.raises(sf.CaseError, match="max_time \\* sample_rate"):
        sf.case_from_dict(d)


def test_speed_and_mode_count_types():
    """Absurd speeds and non-integer mode counts are rejected."""
    d = paper_case_dict(2)
    d["initial"]["speed"] = 1e155
    with pytest.raises(sf.CaseError, match="initial.speed"):
        sf.case_from_dict(d)
    d = paper_case_dict(2)
    d["sections"][1]["n_modes"] = True
    with pytest.raises(sf.CaseError, match="sections.1.n_modes"):
        sf.case_from_dict(d)


def test_example_with_bad_mode_count_exits_2(tmp_path, capsys):
    """`slenderflight example --modes 9` is a clear error (exit 2)."""
    assert main(["example", "--modes", "9", "-o", str(tmp_path / "x.toml")]) == 2
    assert "n_modes" in capsys.readouterr().err


@pytest.mark.parametrize(
    "law",
    [
        freeplay(6e5, 0.0),
        freeplay(6e5, 1e-3),
        PiecewiseLinear((-2e-3, -1e-3, 5e-4, 2e-3), (9e5, 3e5, 0.0, 1e5, 7e5), preload=5.0),
    ],
    ids=["linear", "freeplay", "four-breakpoints"],
)
def test_regions_of_arrays_decide_like_one_state(law):
    """The vectorised region classification makes the scalar one's decisions, on the
    breakpoints (where the rate decides) and off them."""
    rng = np.random.default_rng(7)
    table = law.table()
    on = [b for b in law.breakpoints for _ in range(3)] + [0.0]
    delta = np.concatenate([rng.uniform(-3e-3, 3e-3, 200), on])
    rate = np.concatenate([rng.normal(size=200), [1.0, -1.0, 0.0] * len(law.breakpoints), [0.0]])
    expected = [region_of(d, r, table) for d, r in zip(delta, rate, strict=True)]
    np.testing.assert_array_equal(regions_of(delta, rate, table), expected)
    assert set(expected) <= set(law.codes())


@pytest.mark.parametrize(
    ("option", "value", "field"),
    [
        ("rtol", 0.5, "solver.rtol"),
        ("atol", 0.0, "solver.atol"),
        ("max_time", -1.0, "solver.max_time"),
        ("method", "LSODA", "solver"),
    ],
)
def test_simulate_options_are_validated_like_the_case(option, value, field):
    """Keyword options of simulate() get the [solver] block's ranges and messages, not a
    ZeroDivisionError or a NaN trajectory from deep inside an integrator."""
    model = make_model(0)
    with pytest.raises(sf.CaseError, match=field):
        sf.simulate(model, **{option: value})
