"""Mach-dependent aerodynamics: zero-lift drag as a table over Mach, a Mach factor on each
section's lift slopes, the speed of sound from the atmosphere."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import slenderflight as sf
from slenderflight.atmosphere import sound_speed_table
from slenderflight.case import CaseError
from slenderflight.dynamics import rhs

pytestmark = pytest.mark.numerics

MACH = [0.0, 0.8, 1.05, 1.3, 3.0]
CD = [0.25, 0.27, 0.55, 0.48, 0.30]


def _coast(**aero):
    """A rigid vehicle coasting straight and level: no gravity, no thrust, zero angle of
    attack (level, so that no round-off in the attitude starts a lateral motion: at 30 deg
    a 1e-13 angle of attack grows, the joint leaves its dead band and the coast is no
    longer a one-dimensional problem)."""
    case = sf.paper_case(0).with_changes(
        **{
            "gravity": 0.0,
            "thrust.force": 0.0,
            "initial.speed": 800.0,
            "initial.launch_angle_deg": 0.0,  # level: v_n and sin(pitch) exactly zero
            "solver.max_time": 20.0,
            "aerodynamics.density": 5.0,
            "solver.sample_rate": 10.0,
            "solver.rtol": 1e-9,
            **{f"aerodynamics.{k}": v for k, v in aero.items()},
        }
    )
    return case


def test_a_mach_drag_coast_matches_an_independent_integration():
    """Reference: with no gravity, no thrust and zero angle of attack the vehicle flies
    straight and only the drag acts: m dV/dt = -rho S CD(V / a) V^2 / 2, integrated here by
    SciPy's DOP853 (rtol 1e-13) with the table interpolated by np.interp. The coast decelerates from
    Mach 2.35 through the table's transonic peak to below Mach 0.8. The table's kinks are
    integrated through, not located: measured against a DOP853 reference at rtol 1e-13, the
    largest relative speed error is 1.3e-6, 1.0e-8 and 1.8e-10 at rtol 1e-7, 1e-9 and
    1e-11, so it converges with the tolerance; bound 1e-7 at rtol 1e-9."""
    case = _coast(drag_mach={"mach": MACH, "cd": CD})
    model = sf.assemble(case)
    traj = sf.simulate(model)
    a = 340.294  # the constant atmosphere's default speed of sound (ISA sea level)
    rho, area = case.aerodynamics.density, case.aerodynamics.reference_area
    mass = float(model.arrays.mass.sum())

    def decel(t, v):
        return [-0.5 * rho * area * np.interp(v[0] / a, MACH, CD) * v[0] ** 2 / mass]

    ref = solve_ivp(
        decel,
        (0.0, traj.t[-1]),
        [800.0],
        method="DOP853",
        rtol=1e-13,
        atol=1e-13,
        dense_output=True,
    )
    nd = model.layout.n_dof
    speed = np.hypot(traj.y[:, nd], traj.y[:, nd + 1])
    want = ref.sol(traj.t)[0]
    assert speed[-1] / a < 0.8 < 1.3 < speed[0] / a  # it crossed the transonic peak
    np.testing.assert_allclose(speed, want, rtol=1e-7)
    # straight: the pitch stays on the flight path, the joint in its dead band
    assert np.abs(traj.y[:, 2:4]).max() == 0.0 and traj.n_switches == 0


def test_tables_that_are_all_equal_reproduce_the_constant_flight_bit_for_bit():
    """Reference: today's constant drag coefficient and unscaled lift slopes; a drag table
    whose CD is the same at every Mach and a lift factor of 1 at every Mach give the same
    flight, every sample bit for bit (the elastic example with the 3 kN thrust, 20 s)."""
    base = sf.paper_case(2).with_changes(
        **{"thrust.force": 3000.0, "solver.max_time": 20.0, "aerodynamics.drag_coefficient": 0.3}
    )
    tables = base.with_changes(
        **{
            "aerodynamics.drag_coefficient": 0.0,
            "aerodynamics.drag_mach": {"mach": [0.0, 0.9, 1.2, 2.0], "cd": [0.3] * 4},
            "aerodynamics.lift_mach_scale": {
                "mach": [0.0, 1.0, 2.0],
                "aft": [1.0] * 3,
                "forward": [1.0] * 3,
            },
        }
    )
    one = sf.simulate(sf.assemble(base))
    two = sf.simulate(sf.assemble(tables))
    assert sf.assemble(tables).arrays.mach_on == 1.0
    np.testing.assert_array_equal(one.t, two.t)
    np.testing.assert_array_equal(one.y, two.y)
    assert one.n_switches == two.n_switches > 0


def _state(model, speed: float) -> np.ndarray:
    """A state with the sections pitched and bent, flying at ``speed`` at 1 km."""
    nd = model.layout.n_dof
    y = np.zeros(2 * nd)
    y[1] = 1000.0
    y[2], y[3] = 0.31, 0.33
    y[nd], y[nd + 1] = speed * math.cos(0.25), speed * math.sin(0.25)
    y[nd + 2], y[nd + 3] = 0.02, -0.01
    y[4:nd] = 1e-3
    y[nd + 4 :] = 1e-2
    return y


def test_the_lift_factor_at_the_flights_mach_scales_each_sections_lift_slopes():
    """Reference: the same case with each section's lift-slope table multiplied by the
    factor that section's table gives at the state's Mach number (interpolated by hand):
    the right-hand sides agree to round-off. Different factors fore and aft, so a factor
    applied to the wrong section fails."""
    case = sf.paper_case(2)
    scale = {"mach": [0.0, 1.0, 2.0], "aft": [1.0, 1.4, 0.9], "forward": [1.0, 0.8, 1.1]}
    model = sf.assemble(case.with_changes(**{"aerodynamics.lift_mach_scale": scale}))
    speed = 1.5 * 340.294
    aft, fwd = 1.4 + 0.5 * (0.9 - 1.4), 0.8 + 0.5 * (1.1 - 0.8)  # at Mach 1.5
    scaled = case.with_changes(
        **{
            "sections.0.lift_slope.value": [v * aft for v in case.sections[0].lift_slope.value],
            "sections.1.lift_slope.value": [v * fwd for v in case.sections[1].lift_slope.value],
        }
    )
    want = rhs(0.0, _state(model, speed), 0.0, sf.assemble(scaled).arrays)
    got = rhs(0.0, _state(model, speed), 0.0, model.arrays)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
    plain = rhs(0.0, _state(model, speed), 0.0, sf.assemble(case).arrays)
    assert not np.allclose(plain, want, rtol=1e-6, atol=0.0)  # the factor matters


def test_the_drag_coefficient_at_the_flights_mach_is_the_tables():
    """Reference: a constant drag coefficient equal to the table's value at the state's
    Mach number (on the ISA atmosphere at 1 km, where a = 336.43 m/s: the ISA's own speed
    of sound, not the sea-level one)."""
    isa = sf.paper_case(1).with_changes(**{"aerodynamics.atmosphere": "isa"})
    model = sf.assemble(isa.with_changes(**{"aerodynamics.drag_mach": {"mach": MACH, "cd": CD}}))
    speed = 400.0
    altitude, sound = sound_speed_table(isa.aerodynamics)
    a = float(np.interp(1000.0, altitude, sound))
    assert a == pytest.approx(336.43, abs=0.01)
    cd = float(np.interp(speed / a, MACH, CD))
    const = sf.assemble(isa.with_changes(**{"aerodynamics.drag_coefficient": cd}))
    want = rhs(0.0, _state(model, speed), 0.0, const.arrays)
    got = rhs(0.0, _state(model, speed), 0.0, model.arrays)
    np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13 * np.abs(want).max())


def test_isa_speed_of_sound_against_the_standard():
    """Reference: a = sqrt(gamma R T) with the ISA temperature T = 288.15 - 0.0065 H below
    11 km and 216.65 K from 11 to 20 km of geopotential height H = r h / (r + h) (r =
    6356766 m, h the geometric altitude the case uses; gamma = 1.4, R = 287.05287 J/(kg K))."""
    aero = sf.paper_case(1).aerodynamics.model_copy(update={"atmosphere": "isa"})
    altitude, sound = sound_speed_table(aero)
    for h in (0.0, 5000.0, 11000.0, 15000.0):
        height = 6356766.0 * h / (6356766.0 + h)
        temperature = 288.15 - 0.0065 * min(height, 11000.0)
        want = math.sqrt(1.4 * 287.05287 * temperature)
        assert float(np.interp(h, altitude, sound)) == pytest.approx(want, abs=1e-3)
    constant = sf.paper_case(1).aerodynamics.model_copy(update={"speed_of_sound": 300.0})
    assert set(sound_speed_table(constant)[1]) == {300.0}


@pytest.mark.parametrize(
    ("changes", "field", "words"),
    [
        (
            {"drag_coefficient": 0.3, "drag_mach": {"mach": [0.0], "cd": [0.3]}},
            "aerodynamics.drag_mach",
            "not both",
        ),
        ({"drag_mach": {"mach": [0.0, 1.0], "cd": [0.3]}}, "aerodynamics.drag_mach.cd", "same"),
        ({"drag_mach": {"mach": [1.0, 0.5], "cd": [0.3, 0.4]}}, "drag_mach.mach.1", "increasing"),
        ({"drag_mach": {"mach": [0.0], "cd": [-0.1]}}, "drag_mach.cd.0", "greater than"),
        (
            {"lift_mach_scale": {"mach": [0.0, 1.0], "aft": [1.0, 1.0], "forward": [1.0]}},
            "lift_mach_scale.forward",
            "same",
        ),
        ({"atmosphere": "isa", "speed_of_sound": 300.0}, "aerodynamics.speed_of_sound", "ISA"),
        ({"speed_of_sound": 0.0}, "aerodynamics.speed_of_sound", "greater than"),
    ],
)
def test_mach_inputs_are_checked_with_named_errors(changes, field, words):
    """Reference: the schema of ``case.Aerodynamics`` and its Mach tables."""
    with pytest.raises(CaseError) as err:
        sf.paper_case(1).with_changes(**{f"aerodynamics.{k}": v for k, v in changes.items()})
    assert field in str(err.value) and words in str(err.value), str(err.value)


def test_stability_with_mach_dependent_lift_slopes():
    """Reference: a factor k on every lift slope is the same load as the density times k,
    so the divergence speed with a constant factor 1.2 equals that of the case with 1.2
    times the density (2259.70 m/s against 2475.0 without). With a table s(M) the
    linearisation about straight flight at U is the one with the constant factor s(U / a)
    (the lift is zero at the reference, so ds/dU multiplies nothing): the matrices agree to
    round-off at three speeds. Drag, which the linearisation leaves out, changes nothing."""
    from slenderflight.linearize import linearize
    from slenderflight.stability import stability

    case = sf.paper_case(2)
    speeds = np.arange(1500.0, 3001.0, 10.0)

    def divergence(changes):
        return stability(sf.assemble(case.with_changes(**changes)), speeds).first("divergence")

    u0 = divergence({}).speed
    assert u0 == pytest.approx(2475.0, abs=0.02)
    flat = {"mach": [0.0], "aft": [1.2], "forward": [1.2]}
    scaled = divergence({"aerodynamics.lift_mach_scale": flat}).speed
    denser = divergence({"aerodynamics.density": 1.2 * case.aerodynamics.density}).speed
    assert scaled == pytest.approx(denser, abs=0.02) and scaled < u0 - 200.0
    drag = divergence({"aerodynamics.drag_mach": {"mach": MACH, "cd": CD}}).speed
    assert drag == pytest.approx(u0, abs=1e-9)
    a = 340.294
    table = {"mach": [2.0, 8.0], "aft": [1.0, 1.3], "forward": [1.2, 0.9]}
    model = sf.assemble(case.with_changes(**{"aerodynamics.lift_mach_scale": table}))
    for u in (1000.0, 2000.0, 2500.0):
        aft, fwd = (float(np.interp(u / a, table["mach"], table[k])) for k in ("aft", "forward"))
        const = {"mach": [0.0], "aft": [aft], "forward": [fwd]}
        same = sf.assemble(case.with_changes(**{"aerodynamics.lift_mach_scale": const}))
        want = linearize(same, u).matrix
        got = linearize(model, u).matrix
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
