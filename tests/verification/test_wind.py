"""A steady horizontal wind by altitude: the air the aerodynamic loads see moves."""

from __future__ import annotations

import math

import numpy as np
import pytest

import slenderflight as sf
from slenderflight.case import CaseError
from slenderflight.dynamics import rhs

pytestmark = pytest.mark.numerics


def _flight(case):
    traj = sf.simulate(sf.assemble(case))
    assert traj.status.name == "MAX_TIME"
    return traj


def test_a_uniform_wind_is_the_same_flight_in_moving_air():
    """Reference (Galilean invariance): in a uniform wind W the flight whose ground
    velocity starts at V0 is the still-air flight that starts at V0 - W, carried along:
    X(t) = X_still(t) + W t, every other coordinate the same (gravity, thrust and the
    joint do not see the wind). The elastic example at 3 kN with a linear joint spring and
    a 25 m/s head wind, 15 s through the burn (a freeplay flight at 3 kN is chaotic:
    docs/performance.md); both at rtol 1e-10. Observed: 7e-15 and 1.1e-14 of the range
    scale in X and Y, 5e-12 in the angles and modal coordinates; bound 1e-9 (the flights
    can take different steps on another machine: X and its rate differ)."""
    wind = -25.0
    speed, angle = 400.0, math.radians(45.0)
    common = {
        "thrust.force": 3000.0,
        "solver.max_time": 15.0,
        "solver.rtol": 1e-10,
        "solver.sample_rate": 20.0,
        "initial.pitch_deg": 45.0,
        "joint.freeplay_total_deg": 0.0,  # a linear spring: no chaotic rattle to amplify
    }
    windy = sf.paper_case(2).with_changes(
        **common,
        **{
            "wind": {"altitude": [0.0], "speed": [wind]},
            "initial.speed": speed,
            "initial.launch_angle_deg": 45.0,
        },
    )
    vx, vy = speed * math.cos(angle) - wind, speed * math.sin(angle)
    still = sf.paper_case(2).with_changes(
        **common,
        **{
            "initial.speed": math.hypot(vx, vy),
            "initial.launch_angle_deg": math.degrees(math.atan2(vy, vx)),
        },
    )
    a, b = _flight(windy), _flight(still)
    np.testing.assert_array_equal(a.t, b.t)
    nd = sf.assemble(still).layout.n_dof
    scale = np.abs(b.y[:, :2]).max()
    np.testing.assert_allclose(a.y[:, 0] - wind * a.t, b.y[:, 0], atol=1e-9 * scale)
    np.testing.assert_allclose(a.y[:, 1], b.y[:, 1], atol=1e-9 * scale)
    np.testing.assert_allclose(a.y[:, 2:nd], b.y[:, 2:nd], atol=1e-9)
    np.testing.assert_allclose(a.y[:, nd] - wind, b.y[:, nd], atol=1e-9 * speed)
    assert np.abs(a.y[:, 3] - a.y[:, 2]).max() > 1e-4  # the joint did bend
    # the angle of attack reported (and limited) is the one through the air
    for j in (1, 2):
        name = f"angle_of_attack{j}"
        np.testing.assert_allclose(a.derived()[name], b.derived()[name], atol=1e-9)


def test_the_wind_at_the_joints_altitude_enters_the_loads():
    """Reference: the still-air right-hand side at the state whose ground velocity is less
    the wind interpolated by hand at the joint's altitude: the accelerations agree to
    round-off (between table points, at 2.6 km on a profile 0 / 10 / 30 m/s at 0 / 1 / 5
    km, where the wind is 10 + 20 (1.6 / 4) = 18 m/s)."""
    case = sf.paper_case(2)
    windy = sf.assemble(
        case.with_changes(**{"wind": {"altitude": [0.0, 1e3, 5e3], "speed": [0.0, 10.0, 30.0]}})
    )
    still = sf.assemble(case)
    nd = still.layout.n_dof
    y = np.zeros(2 * nd)
    y[1], y[2], y[3] = 2600.0, 0.30, 0.32
    y[nd], y[nd + 1], y[nd + 2] = 380.0, 260.0, 0.01
    y[4:nd] = 1e-3
    moved = y.copy()
    moved[nd] -= 18.0
    got = rhs(0.0, y, 1.0, windy.arrays)[nd:]
    want = rhs(0.0, moved, 1.0, still.arrays)[nd:]
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
    assert not np.allclose(rhs(0.0, y, 1.0, still.arrays)[nd:], want, rtol=1e-6, atol=0.0)


def test_no_wind_is_todays_flight_and_stability_is_in_still_air():
    """Reference: today's flight; a wind of 0 everywhere gives it bit for bit, and the
    linearisation (about straight flight through still air) ignores a case's wind."""
    from slenderflight.linearize import linearize

    case = sf.paper_case(1).with_changes(**{"solver.max_time": 5.0})
    calm = case.with_changes(**{"wind": {"altitude": [0.0, 1e4], "speed": [0.0, 0.0]}})
    one, two = sf.simulate(sf.assemble(case)), sf.simulate(sf.assemble(calm))
    np.testing.assert_array_equal(one.y, two.y)
    gusty = case.with_changes(**{"wind": {"altitude": [0.0], "speed": [30.0]}})
    np.testing.assert_array_equal(
        linearize(sf.assemble(gusty), 1000.0).matrix, linearize(sf.assemble(case), 1000.0).matrix
    )


@pytest.mark.parametrize(
    ("wind", "field", "words"),
    [
        ({"altitude": [0.0, 1.0], "speed": [1.0]}, "wind.speed", "same length"),
        ({"altitude": [1.0, 0.0], "speed": [1.0, 2.0]}, "wind.altitude.1", "increasing"),
        ({"altitude": [0.0], "speed": [2e3]}, "wind.speed.0", "less than or equal"),
        ({"altitude": [0.0], "speed": [1.0], "gust": 1.0}, "wind.gust", "unknown key"),
    ],
)
def test_wind_inputs_are_checked_with_named_errors(wind, field, words):
    """Reference: the schema of ``case.Wind``."""
    with pytest.raises(CaseError) as err:
        sf.paper_case(1).with_changes(wind=wind)
    assert field in str(err.value) and words in str(err.value), str(err.value)
