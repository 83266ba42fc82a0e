"""The flight summary's burn-out, apogee, peak loads and region times, and the same histories
in the NetCDF export, each against a quantity known independently of the code under test."""

from __future__ import annotations

import io
import json
import math

import numpy as np
import pytest
import xarray as xr
from ambiance import Atmosphere

import slenderflight as sf
from slenderflight.atmosphere import density_at

from conftest import make_model

#: the summary keys this module is about, all added to the existing ones
NEW_KEYS = (
    "burnout_time_s",
    "burnout_speed_m_s",
    "apogee_time_s",
    "max_mach",
    "max_mach_time_s",
    "max_dynamic_pressure_pa",
    "max_dynamic_pressure_time_s",
    "max_angle_of_attack1_deg",
    "max_angle_of_attack1_time_s",
    "max_angle_of_attack2_deg",
    "max_angle_of_attack2_time_s",
    "max_joint_moment_n_m",
    "max_joint_moment_time_s",
    "time_lower_s",
    "time_slack_s",
    "time_upper_s",
)
NEW_VARIABLES = (
    "air_speed",
    "mach",
    "dynamic_pressure",
    "aero_angle_of_attack1",
    "aero_angle_of_attack2",
)


def _fly(n_modes: int = 0, **changes) -> sf.Trajectory:
    return sf.simulate(make_model(n_modes, **changes))


def _straight(**changes) -> dict:
    """A straight flight: no gravity, pitch on the launch angle, a rigid vehicle."""
    base = {
        "gravity": 0.0,
        "thrust": {"force": 0.0, "burn_time": 0.0},
        "initial": {"speed": 400.0, "launch_angle_deg": 30.0},
        "solver": {"max_time": 1.0, "rtol": 1e-10, "atol": 1e-12, "sample_rate": 50.0},
    }
    for key, value in changes.items():
        base[key] = {**base.get(key, {}), **value} if isinstance(value, dict) else value
    return base


def test_a_straight_thrust_and_drag_flight_against_its_closed_form():
    """Reference: a rigid vehicle with no gravity, launched along its axis, stays on a
    straight line at zero angle of attack, where ``m V' = F - c V^2`` (``c = rho S C_D /
    2``, the drag at the joint, the thrust along the axis) has the closed form ``V(t) = w
    tanh(atanh(V0 / w) + c w t / m)``, ``w = sqrt(F / c)``, during the burn and ``V(t) =
    V_b / (1 + c V_b (t - T) / m)`` after it. Then the dynamic pressure is 1/2 rho V^2
    and the Mach number V / a at every sample, their maxima and the burn-out speed are
    V(T)'s, at the burn-out event (exact: T), and the angle of attack is 0."""
    rho, area, cd, a = 0.8, 0.0314, 0.3, 320.0
    force, burn, v0 = 3000.0, 1.0, 400.0
    traj = _fly(
        **_straight(
            aerodynamics={
                "density": rho,
                "reference_area": area,
                "drag_coefficient": cd,
                "speed_of_sound": a,
            },
            thrust={"force": force, "burn_time": burn},
            solver={"max_time": 1.6},
        )
    )
    assert traj.status is sf.Status.MAX_TIME
    mass = 25.0 + 75.0  # paper Table 4
    c = 0.5 * rho * area * cd
    w = math.sqrt(force / c)
    t = traj.t
    v_burn = w * math.tanh(math.atanh(v0 / w) + c * w * burn / mass)
    speed = np.where(
        t <= burn,
        w * np.tanh(np.arctanh(v0 / w) + c * w * np.minimum(t, burn) / mass),
        v_burn / (1.0 + c * v_burn * np.maximum(t - burn, 0.0) / mass),
    )
    d = traj.derived()
    np.testing.assert_allclose(d["air_speed"], speed, rtol=1e-9)
    np.testing.assert_allclose(d["dynamic_pressure"], 0.5 * rho * speed**2, rtol=2e-9)
    np.testing.assert_allclose(d["mach"], speed / a, rtol=1e-9)
    s = traj.summary()
    assert burn in t  # the burn-out event is a sample
    assert s["burnout_time_s"] == burn
    assert s["burnout_speed_m_s"] == pytest.approx(v_burn, rel=1e-9)
    assert s["max_dynamic_pressure_pa"] == pytest.approx(0.5 * rho * v_burn**2, rel=2e-9)
    assert s["max_dynamic_pressure_time_s"] == burn
    assert s["max_mach"] == pytest.approx(v_burn / a, rel=1e-9)
    assert s["max_mach_time_s"] == burn
    # the pitch and the flight path are each integrated to rtol (1e-10) of their 30 deg: the
    # angle of attack between them is zero to that, with a margin of 10 (seen: 1.6e-9 deg
    # on the oldest allowed versions, 0 on the newest)
    zero = 10 * 1e-10 * 30.0
    for j in (1, 2):
        assert s[f"max_angle_of_attack{j}_deg"] == pytest.approx(0.0, abs=zero)
    assert s["apogee_time_s"] is None  # no gravity: it never comes down


def test_mach_and_dynamic_pressure_use_the_speed_through_the_air():
    """Reference: flying level at 400 m/s (ground) in a uniform tail wind of 50 m/s, the air
    passes at 350 m/s along the axis (no lift, no drag, no gravity: a constant state), so
    the Mach number is 350 / a and the dynamic pressure 1/2 rho 350^2, not 400's; a head
    wind of 50 m/s gives 450 m/s. The ground speed stays 400 m/s."""
    rho, a = 1.1, 330.0
    for wind, air in ((50.0, 350.0), (-50.0, 450.0)):
        traj = _fly(
            **_straight(
                aerodynamics={"density": rho, "speed_of_sound": a},
                initial={"speed": 400.0, "launch_angle_deg": 0.0, "altitude": 100.0},
                wind={"altitude": [0.0], "speed": [wind]},
            )
        )
        d = traj.derived()
        np.testing.assert_allclose(d["speed"], 400.0, rtol=1e-12)
        np.testing.assert_allclose(d["air_speed"], air, rtol=1e-12)
        s = traj.summary()
        assert s["max_mach"] == pytest.approx(air / a, rel=1e-12)
        assert s["max_dynamic_pressure_pa"] == pytest.approx(0.5 * rho * air**2, rel=1e-12)


def test_the_angle_of_attack_in_a_cross_wind_is_the_velocity_triangles():
    """Reference: a vertical flight at 100 m/s through a horizontal wind of 20 m/s meets
    the air at atan(20 / 100) = 11.31 deg on both sections (the air is so thin, 1e-13
    kg/m^3, that the loads leave the flight straight; no gravity)."""
    traj = _fly(
        **_straight(
            aerodynamics={"density": 1e-13},
            initial={"speed": 100.0, "launch_angle_deg": 90.0},
            wind={"altitude": [0.0], "speed": [20.0]},
        )
    )
    s = traj.summary()
    expected = math.degrees(math.atan(20.0 / 100.0))
    for j in (1, 2):
        assert s[f"max_angle_of_attack{j}_deg"] == pytest.approx(expected, rel=1e-9)
        assert traj.t[0] <= s[f"max_angle_of_attack{j}_time_s"] <= traj.t[-1]
        alpha = traj.derived()[f"aero_angle_of_attack{j}"]
        np.testing.assert_allclose(np.abs(alpha), math.radians(expected), rtol=1e-9)


def test_no_angle_of_attack_without_air_or_below_one_metre_per_second():
    """Reference: the convention of the validity limit. With aerodynamics off (vacuum) the
    angle of attack is never reported (None in the summary, NaN in the histories) and the
    dynamic pressure is 0; at 0.5 m/s through the air (aerodynamics on) it is not reported
    either; the Mach number is still the speed over the speed of sound."""
    vacuum = _fly(
        **_straight(
            aerodynamics={"enabled": False},
            initial={"speed": 100.0, "launch_angle_deg": 20.0, "pitch_deg": 25.0},
        )
    )
    slow = _fly(**_straight(initial={"speed": 0.5, "launch_angle_deg": 20.0, "pitch_deg": 25.0}))
    # (the thin loads at 0.5 m/s change the speed by 1e-6 of it in the second)
    for traj, speed, rel in ((vacuum, 100.0, 1e-12), (slow, 0.5, 1e-5)):
        s = traj.summary()
        d = traj.derived()
        for j in (1, 2):
            assert s[f"max_angle_of_attack{j}_deg"] is None
            assert s[f"max_angle_of_attack{j}_time_s"] is None
            assert np.isnan(d[f"aero_angle_of_attack{j}"]).all()
            # the kinematic angle is still there: 5 deg between the axis and the velocity
            assert np.degrees(np.abs(d[f"angle_of_attack{j}"][0])) == pytest.approx(5.0)
        assert s["max_mach"] == pytest.approx(speed / 340.294, rel=rel)
        json.dumps(s, allow_nan=False)  # JSON as it is
    assert vacuum.summary()["max_dynamic_pressure_pa"] == 0.0
    ds = vacuum.to_xarray()
    assert "max_angle_of_attack1_deg" not in ds.attrs  # None: absent
    assert np.isnan(ds["aero_angle_of_attack1"].values).all()


def test_isa_density_and_speed_of_sound_at_the_joints_altitude():
    """Reference: the ``ambiance`` package's ISA at each sample's altitude (the model
    tabulates it every 100 m: agreement to the table's interpolation error) and the
    right-hand side's own look-up, :func:`density_at` (the same to round-off)."""
    traj = _fly(
        **_straight(
            aerodynamics={"atmosphere": "isa"},
            initial={"speed": 300.0, "launch_angle_deg": 60.0, "altitude": 5000.0},
            solver={"max_time": 4.0},
        )
    )
    d = traj.derived()
    alt = traj.y[:, 1]
    isa = Atmosphere(alt)
    rho = 2.0 * d["dynamic_pressure"] / d["air_speed"] ** 2
    np.testing.assert_allclose(rho, isa.density, rtol=2e-5)
    np.testing.assert_allclose(d["air_speed"] / d["mach"], isa.speed_of_sound, rtol=1e-6)
    p = traj.model.arrays
    table = [
        density_at(h, p.atmosphere_altitude, p.atmosphere_density, p.atmosphere_scale_height)
        for h in alt
    ]
    np.testing.assert_allclose(rho, table, rtol=1e-14)


def test_apogee_time_of_a_vacuum_parabola():
    """Reference: launched at 50 m/s and 45 deg with no air and no thrust, the joint climbs
    for V0 sin(gamma) / g = 3.605 s; the apogee is a located event, so the time is exact
    to the solver's tolerance (not to the 20 ms sample spacing), and is one of the samples.
    Still climbing at the end, or with no thrust: None for the apogee and the burn-out."""
    g, v0, gamma = 9.80665, 50.0, math.radians(45.0)
    traj = _fly(
        gravity=g,
        thrust={"force": 0.0, "burn_time": 0.0},
        aerodynamics={"enabled": False},
        initial={"speed": v0, "launch_angle_deg": 45.0},
        solver={"max_time": 10.0, "sample_rate": 50.0, "rtol": 1e-10, "atol": 1e-12},
    )
    assert traj.status is sf.Status.IMPACT
    s = traj.summary()
    t_apogee = v0 * math.sin(gamma) / g
    assert s["apogee_time_s"] == pytest.approx(t_apogee, abs=1e-8)
    assert s["apogee_time_s"] in traj.t
    assert s["max_height_m"] == pytest.approx((v0 * math.sin(gamma)) ** 2 / (2 * g), rel=1e-9)
    assert s["burnout_time_s"] is None and s["burnout_speed_m_s"] is None
    climbing = _fly(
        thrust={"force": 0.0, "burn_time": 0.0},
        initial={"speed": v0, "launch_angle_deg": 45.0},
        solver={"max_time": 1.0},
    )
    assert climbing.summary()["apogee_time_s"] is None


def test_no_burn_out_speed_when_the_flight_ends_during_the_burn():
    """Reference: the case's burn time. A flight stopped at 0.5 s of a 5 s burn has no
    burn-out; one stopped at 5.2 s reports 5 s and the speed at the burn-out event."""
    during = _fly(thrust={"force": 3000.0, "burn_time": 5.0}, solver={"max_time": 0.5})
    s = during.summary()
    assert s["burnout_time_s"] is None and s["burnout_speed_m_s"] is None
    after = _fly(thrust={"force": 3000.0, "burn_time": 5.0}, solver={"max_time": 5.2})
    s = after.summary()
    assert s["burnout_time_s"] == 5.0
    (event,) = [e for e in after.events if e.kind == "burnout"]
    row = int(np.flatnonzero(after.t == event.t)[0])
    nd = after.model.layout.n_dof
    assert s["burnout_speed_m_s"] == math.hypot(after.y[row, nd], after.y[row, nd + 1])


def _hand_law(delta: float, h: float, k: float) -> float:
    """The dead-band spring of the paper's Fig. 4, by hand."""
    if delta > h:
        return k * (delta - h)
    if delta < -h:
        return k * (delta + h)
    return 0.0


@pytest.mark.parametrize("damping", [0.0, 40.0])
def test_max_joint_moment_against_the_law_by_hand(damping):
    """Reference: the dead-band law and the damper evaluated by hand at every sample of a
    rattling flight (3 kN, 0.6 s, elastic, many contacts). Without damping the largest
    moment is the law's at the sample of largest deflection, K (|delta| - h)."""
    traj = _fly(
        2,
        thrust={"force": 3000.0},
        joint={"damping": damping},
        solver={"max_time": 0.6},
    )
    assert traj.n_switches > 4
    p = traj.model.arrays
    nd = traj.model.layout.n_dof
    h, k = traj.model.case.joint.half_width_rad, traj.model.case.joint.stiffness
    assert h == pytest.approx(math.radians(0.1))
    delta = traj.y[:, 3] - traj.y[:, 2] - p.joint_offsets[0]
    rate = traj.y[:, nd + 3] - traj.y[:, nd + 2]
    moments = [
        abs(_hand_law(float(x), h, k) + damping * float(r))
        for x, r in zip(delta, rate, strict=True)
    ]
    s = traj.summary()
    i = int(np.argmax(moments))
    assert s["max_joint_moment_n_m"] == pytest.approx(moments[i], rel=1e-12)
    assert s["max_joint_moment_time_s"] == traj.t[i]
    if damping == 0.0:
        widest = int(np.argmax(np.abs(delta)))
        by_hand = k * (abs(delta[widest]) - h)
        assert s["max_joint_moment_n_m"] == pytest.approx(by_hand, rel=1e-12)
        assert s["max_joint_moment_time_s"] == traj.t[widest]


def test_region_times_add_up_to_the_flight_time():
    """Reference: the flight's duration; the three regions share it (8 s at 3 kN: on the
    upper stop during the burn, on the lower one after it). A linear spring is slack
    throughout (region 0)."""
    traj = _fly(0, thrust={"force": 3000.0}, solver={"max_time": 8.0})
    s = traj.summary()
    total = s["time_lower_s"] + s["time_slack_s"] + s["time_upper_s"]
    assert total == pytest.approx(s["flight_time_s"], rel=1e-12)
    assert min(s["time_lower_s"], s["time_slack_s"], s["time_upper_s"]) > 0.0
    assert {f"time_{k}_s": v for k, v in traj.region_times().items()}.items() <= s.items()
    linear = _fly(0, joint={"freeplay_total_deg": 0.0}, solver={"max_time": 0.3})
    s = linear.summary()
    assert s["time_slack_s"] == s["flight_time_s"]
    assert s["time_lower_s"] == s["time_upper_s"] == 0.0


def test_the_summary_keeps_its_keys_and_the_netcdf_carries_the_new_histories():
    """Reference: the keys the study store, the reports and the regression baselines read,
    in their order, then the new ones; every value JSON-safe; the NetCDF file holds the new
    histories with units and long names, the summary scalars as attributes."""
    traj = _fly(2, thrust={"force": 3000.0}, solver={"max_time": 0.3})
    s = traj.summary()
    old = [
        "case",
        "status",
        "message",
        "range_m",
        "max_height_m",
        "flight_time_s",
        "final_pitch_deg",
        "final_pitch_forward_deg",
        "final_joint_angle_deg",
        "final_joint_region",
        "impact_speed_m_s",
        "joint_switches",
        "rhs_evaluations",
        "wall_time_s",
    ]
    assert list(s) == old + list(NEW_KEYS)
    json.dumps(traj.summary_file(), allow_nan=False)
    ds = xr.open_dataset(io.BytesIO(traj.netcdf_bytes()), engine="h5netcdf")
    units = {
        "air_speed": "m/s",
        "mach": "1",
        "dynamic_pressure": "Pa",
        "aero_angle_of_attack1": "rad",
        "aero_angle_of_attack2": "rad",
        "joint_moment": "N m",
    }
    for name, unit in units.items():
        assert ds[name].attrs["units"] == unit, name
        assert ds[name].attrs["long_name"], name
        assert ds[name].dims == ("time",)
    for name in ds.data_vars:
        assert "long_name" in ds[name].attrs, name
    d = traj.derived()
    for name in NEW_VARIABLES:
        np.testing.assert_array_equal(ds[name].values, d[name])
    for key in NEW_KEYS:
        if s[key] is not None:
            assert ds.attrs[key] == s[key], key
    ds.close()
