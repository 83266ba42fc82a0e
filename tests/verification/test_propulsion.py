"""Thrust curves, motor files and the propellant's burn-off (docs/model.md, section 6).

References: the rocket equation and the vertical burn in closed form; the conservation of
the momentum and angular momentum of vehicle plus exhaust (vacuum, no gravity), which the
variable-mass terms must satisfy whatever the motion; Rayleigh-Ritz bounds against modes
re-solved for each mass state.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
import tomli_w

import slenderflight as sf
from slenderflight.dynamics import mass_matrix_and_forces
from slenderflight.io import case_from_toml, case_to_toml
from slenderflight.modes import section_modes
from slenderflight.propulsion import parse_rasp

from conftest import case_dict

pytestmark = pytest.mark.numerics

#: A motor file as thrustcurve.org writes them: comments, header, no (0, 0) point.
ENG = """\
; a test motor
; designation diameter length delays propellant total manufacturer
T40 150 1200 0 40.0 52.0 Test
0.1 8000.0
1.0 6000.0  ; regressive
1.5 0.0
"""
DRY = 100.0  # kg: the paper case's 25 + 75
GRAIN = {"x_start": 1.0, "x_end": 2.4}


def burn_case(tmp_path, n_modes=0, **changes) -> sf.Case:
    """The paper case with the test motor (from its file) and its 40 kg grain."""
    (tmp_path / "t40.eng").write_text(ENG)
    d = case_dict(n_modes, **changes)
    d["thrust"] = {"motor_file": "t40.eng"}
    d["propellant"] = dict(GRAIN)
    path = tmp_path / "case.toml"
    path.write_text(tomli_w.dumps(d))
    return sf.load_case(path)


def mass_left(t: float) -> float:
    """Vehicle mass at t of the test motor [kg]: 40 kg burnt in proportion to the impulse."""
    motor = parse_rasp(ENG)
    tt, ff = np.array(motor.time), np.array(motor.force)
    burnt = scipy.integrate.quad(lambda s: np.interp(s, tt, ff), 0.0, t, points=tt[1:-1])[0]
    return DRY + 40.0 * (1.0 - burnt / motor.total_impulse)


def test_motor_file_is_read(tmp_path):
    """The file's curve (with the format's implicit (0, 0) point), designation and
    propellant mass reach the case; the case written back is complete without the file."""
    case = burn_case(tmp_path)
    assert case.thrust.curve.time == [0.0, 0.1, 1.0, 1.5]
    assert case.thrust.curve.force == [0.0, 8000.0, 6000.0, 0.0]
    assert case.thrust.motor == "T40" and case.propellant.mass == 40.0
    assert case.thrust.burn_end == 1.5
    assert case.thrust.total_impulse == pytest.approx(400.0 + 6300.0 + 1500.0, rel=1e-15)
    again = case_from_toml(case_to_toml(case))
    assert again == case


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("0.1 10\n", ":1: the header must read"),
        ("M 1 2 0 1 2 X\n0.5 10\n0.4 0\n", ":3: time must increase"),
        ("M 1 2 0 1 2 X\n0.5 ten\n", ":2: time and thrust must be numbers"),
        ("M 1 2 0 3 2 X\n0.5 10\n", "propellant mass 3 kg exceeds the total mass 2 kg"),
        ("M 1 2 0 1 2 X\n0.5 10\n1 0\nN 1 2 0 1 2 X\n", ":4: a second motor"),
        ("M 1 2 0 1 2 X\n", "no thrust points"),
        ("M 1 2 0 1 2 X\n0.5 -1\n", "must be finite and >= 0"),
    ],
)
def test_bad_motor_files(tmp_path, text, expected):
    """Each mistake in a motor file is one CaseError naming the case field, the file and
    its line."""
    (tmp_path / "m.eng").write_text(text)
    d = case_dict(0, thrust={"motor_file": "m.eng"})
    del d["thrust"]["force"], d["thrust"]["burn_time"]
    (tmp_path / "c.toml").write_text(tomli_w.dumps(d))
    with pytest.raises(sf.CaseError) as err:
        sf.load_case(tmp_path / "c.toml")
    assert "thrust.motor_file" in str(err.value) and expected in str(err.value)
    assert "m.eng" in str(err.value)


@pytest.mark.parametrize(
    ("change", "field", "words"),
    [
        ({"thrust": {"motor_file": "t40.eng", "force": 10.0}}, "thrust.motor_file", "not both"),
        ({"thrust": {"motor_file": "absent.eng"}}, "thrust.motor_file", "cannot read"),
        ({"thrust": {"force": 0.0}, "propellant": {"mass": 1.0, **GRAIN}}, "propellant", "thrust"),
        ({"propellant": {"mass": 1.0, "x_start": 1.0, "x_end": 2.6}}, "propellant.x_end", "aft"),
        ({"propellant": {"mass": 1.0, "x_start": 2.0, "x_end": 1.0}}, "propellant.x_end", "beyond"),
        ({"propellant": dict(GRAIN)}, "propellant.mass", "give the propellant mass"),
        (
            {"thrust": {"force": 10.0, "curve": {"time": [0.0, 1.0], "force": [5.0, 5.0]}}},
            "thrust.curve",
            "not both",
        ),
        (
            {
                "thrust": {
                    "force": 0,
                    "burn_time": 0,
                    "curve": {"time": [0.1, 1.0], "force": [5, 5]},
                }
            },
            "thrust.curve.time.0",
            "time 0",
        ),
    ],
)
def test_propulsion_errors(tmp_path, change, field, words):
    """Bad propulsion inputs name their field."""
    (tmp_path / "t40.eng").write_text(ENG)
    d = case_dict(0)
    for key, value in change.items():
        if key == "thrust" and ("motor_file" in value or "curve" in value):
            if "force" not in value:
                d["thrust"].pop("force")
                d["thrust"].pop("burn_time")
            d["thrust"].update(value)
        elif isinstance(d.get(key), dict):
            d[key].update(value)
        else:
            d[key] = value
    (tmp_path / "c.toml").write_text(tomli_w.dumps(d))
    with pytest.raises(sf.CaseError) as err:
        sf.load_case(tmp_path / "c.toml")
    assert field in str(err.value) and words in str(err.value)


def test_curve_of_two_equal_points_is_the_constant_thrust():
    """A curve of two equal points is today's constant thrust, bit for bit (an elastic
    flight with contacts: the paper case)."""
    base = sf.case_from_dict(case_dict(2, solver={"max_time": 8.0}))
    curve = sf.case_from_dict(
        case_dict(
            2,
            thrust={"force": 0.0, "burn_time": 0.0, "curve": {"time": [0, 5], "force": [3e4, 3e4]}},
            solver={"max_time": 8.0},
        )
    )
    a, b = sf.simulate(sf.assemble(base)), sf.simulate(sf.assemble(curve))
    assert np.array_equal(a.t, b.t) and np.array_equal(a.y, b.y)


def _burn_flight(case: sf.Case, **options) -> sf.Trajectory:
    return sf.simulate(sf.assemble(case), rtol=1e-11, atol=1e-11, sample_rate=100.0, **options)


def test_rocket_equation_in_vacuum(tmp_path):
    """Vacuum, no gravity, thrust along the axis: the speed gain at burn-out is the rocket
    equation ``c ln(m0/m1)`` with ``c = I_total / m_p`` (thrust proportional to the mass
    flow), and the distance flown is the integral of that speed over the burn (SciPy
    quadrature of the closed-form speed). Observed relative errors 6.2e-12 (speed) and
    1.6e-12 (distance) at rtol 1e-11; the bound 1e-9."""
    case = burn_case(
        tmp_path,
        gravity=0.0,
        aerodynamics={"enabled": False},
        initial={"speed": 100.0, "launch_angle_deg": 30.0},
        solver={"max_time": 2.0},
    )
    traj = _burn_flight(case)
    nd = traj.model.layout.n_dof
    k = int(np.flatnonzero(traj.t == 1.5)[0])
    c = case.thrust.total_impulse / 40.0
    v_b = np.hypot(*traj.y[k, nd : nd + 2])
    assert v_b == pytest.approx(100.0 + c * math.log(140.0 / 100.0), rel=1e-9)

    def speed(t):
        return 100.0 + c * math.log(140.0 / mass_left(t))

    dist = scipy.integrate.quad(speed, 0.0, 1.5, points=[0.1, 1.0], epsabs=0, epsrel=1e-13)[0]
    assert math.hypot(traj.y[k, 0], traj.y[k, 1]) == pytest.approx(dist, rel=1e-9)
    # after burn-out the vehicle is the dry one and coasts at constant speed
    assert np.hypot(*traj.y[-1, nd : nd + 2]) == pytest.approx(v_b, rel=1e-12)


def test_vertical_burn_with_gravity(tmp_path):
    """A vertical burn in vacuum under gravity: ``v(t_b) = v0 + c ln(m0/m1) - g t_b`` and
    the height is its integral (closed form of the speed, SciPy quadrature)."""
    case = burn_case(
        tmp_path,
        aerodynamics={"enabled": False},
        initial={"speed": 50.0, "launch_angle_deg": 90.0},
        solver={"max_time": 1.5},
    )
    traj = _burn_flight(case)
    nd = traj.model.layout.n_dof
    g, c = case.gravity, case.thrust.total_impulse / 40.0
    assert traj.y[-1, nd + 1] == pytest.approx(50.0 + c * math.log(1.4) - g * 1.5, rel=1e-9)

    def speed(t):
        return 50.0 + c * math.log(140.0 / mass_left(t)) - g * t

    height = scipy.integrate.quad(speed, 0.0, 1.5, points=[0.1, 1.0], epsabs=0, epsrel=1e-13)[0]
    assert traj.y[-1, 1] == pytest.approx(height, rel=1e-9)
    assert abs(traj.y[-1, 0]) < 1e-9 * height


def test_a_burning_vehicle_is_galilean_invariant():
    """In vacuum without gravity, a burning elastic vehicle given an extra uniform velocity
    flies the same attitude, joint and deflections, carried along: the variable-mass terms
    depend on velocities relative to the vehicle only (without the gas's flow to the
    nozzle, a sideways drift pitched the vehicle: ``m_dot (x_nozzle - x_grain) V_n``).
    Observed 2e-10 of each coordinate's scale at rtol 1e-11 (9e-9 at 1e-9, 7e-11 at
    1e-13: the integration's); bound 1e-8."""

    def flight(vx, vy):
        d = case_dict(
            2,
            gravity=0.0,
            aerodynamics={"enabled": False},
            thrust={
                "force": 5000.0,
                "burn_time": 0.5,
                "misalignment_amplitude_deg": 0.5,
                "misalignment_frequency": 30.0,
            },
            initial={
                "speed": math.hypot(vx, vy),
                "launch_angle_deg": math.degrees(math.atan2(vy, vx)),
                "pitch_deg": 20.0,
                "pitch_rate": 0.5,
                "altitude": 1000.0,
            },
            joint={"stiffness": 6.0e4, "freeplay_total_deg": 0.0},
            propellant={"mass": 25.0, **GRAIN},
            solver={"max_time": 0.6},
        )
        return sf.simulate(
            sf.assemble(sf.case_from_dict(d)), rtol=1e-11, atol=1e-12, sample_rate=200.0
        )

    v0 = np.array([80.0 * math.cos(0.35), 80.0 * math.sin(0.35)])
    boost = np.array([30.0, -60.0])
    a, b = flight(*v0), flight(*(v0 + boost))
    nd = a.model.layout.n_dof
    assert np.array_equal(a.t, b.t)
    inner = [*range(2, nd), *range(nd + 2, 2 * nd)]
    scale = np.abs(a.y[:, inner]).max(axis=0)
    err = np.abs(a.y[:, inner] - b.y[:, inner]).max(axis=0) / scale
    assert np.all(err < 1e-8), err
    carried = b.y[:, :2] - a.y[:, :2] - np.outer(a.t, boost)
    assert np.abs(carried).max() < 1e-8 * np.abs(a.y[:, :2]).max()


def _tail(y, p, nd):
    """Tail position, velocity and exhaust direction of the aft section (dynamics.py)."""
    q, qd = y[:nd], y[nd:]
    n0 = int(p.n_modes[0])
    sg, length = p.side[0], p.length[0]
    c, s = math.cos(q[2]), math.sin(q[2])
    u, ud = p.tip_phi[0, :n0] @ q[4 : 4 + n0], p.tip_phi[0, :n0] @ qd[4 : 4 + n0]
    slope = p.tip_slope[0, :n0] @ q[4 : 4 + n0]
    r = np.array([q[0] + sg * length * c - u * s, q[1] + sg * length * s + u * c])
    d = np.array([-sg * length * s - u * c, sg * length * c - u * s])
    v = qd[:2] + qd[2] * d + ud * np.array([-s, c])
    return r, v, q[2] + sg * slope


def gas_momentum(y, p, nd, mdot):
    """The generalised momentum of the gas flowing from the grain to the nozzle,
    ``d/dq_dot (m_dot int w t . r_dot dx)`` (docs/model.md, section 6.1)."""
    q = y[:nd]
    n0 = int(p.n_modes[0])
    sg, c, s = p.side[0], math.cos(q[2]), math.sin(q[2])
    a, b, cc = (p.gas_flow[k, :n0] for k in range(3))
    eta = q[4 : 4 + n0]
    out = np.zeros(nd)
    out[:2] = mdot * (sg * p.gas_flow[3, 0] * np.array([c, s]) + (eta @ b) * np.array([-s, c]))
    out[2] = mdot * sg * (eta @ (cc - a))
    out[4 : 4 + n0] = mdot * (eta @ p.gas_flow_d[:n0, :n0])
    return out


def test_momentum_of_vehicle_and_exhaust_is_conserved():
    """In vacuum without gravity the momentum and angular momentum of vehicle plus exhaust
    are constant, whatever the motion: here an elastic vehicle (2 modes per section),
    pitching, with the joint rattling in its dead band and a misaligned thrust, burning
    25 kg off. The vehicle's are ``M(q, t) q_dot`` (the ``X, Y`` rows; ``R x P`` plus the two
    pitch rows about the origin); the exhaust leaves the tail at ``w = v_e - c t_e`` at the
    rate ``m_dot = m_p F / I``, so it carries ``int m_dot w dt`` and ``int r_e x m_dot w dt``
    (Simpson on 20 kHz samples). Observed drift 3.3e-13, 1.0e-12 and 7.6e-12 of each
    quantity's scale at rtol 1e-11, while the exhaust carries 0.2 %, 11 % and 49 % of it;
    bound 1e-8."""
    d = case_dict(
        2,
        gravity=0.0,
        aerodynamics={"enabled": False},
        thrust={
            "force": 5000.0,
            "burn_time": 0.5,
            "misalignment_amplitude_deg": 1.0,
            "misalignment_frequency": 40.0,
        },
        initial={
            "speed": 80.0,
            "launch_angle_deg": 20.0,
            "pitch_rate": 0.8,
            "joint_angle_deg": 0.05,
        },
        joint={"stiffness": 6.0e4, "freeplay_total_deg": 0.2},
        propellant={"mass": 25.0, **GRAIN},
        solver={"max_time": 0.5},
    )
    model = sf.assemble(sf.case_from_dict(d))
    traj = sf.simulate(model, rtol=1e-11, atol=1e-12, sample_rate=20000.0)
    assert traj.n_switches >= 2  # the joint moved across its dead band
    drift, carried = _momentum_drift(traj, mdot=25.0 * 5000.0 / (5000.0 * 0.5), force=5000.0)
    assert np.all(drift < 1e-8), drift
    assert np.all(carried > 5e-4)  # the exhaust's share is not small


def test_momentum_of_a_single_burning_section_is_conserved():
    """As above for a chain of one rigid section (N = 1: the aft section alone with the
    grain), pitching at 0.8 rad/s under a misaligned thrust: the momentum and angular
    momentum of vehicle plus exhaust are constant (bound 1e-8). The variable-mass terms
    take the grain's mass from its own section; a second section's entry, which one
    section does not have, was read past the end of the array (the grain's first moment
    in its place: a jet damping 2.7 times too large)."""
    from slenderflight.assembly import assemble_chain

    d = case_dict(
        0,
        gravity=0.0,
        aerodynamics={"enabled": False},
        thrust={
            "force": 5000.0,
            "burn_time": 0.5,
            "misalignment_amplitude_deg": 1.0,
            "misalignment_frequency": 40.0,
        },
        propellant={"mass": 25.0, **GRAIN},
        solver={"max_time": 0.5},
    )
    case = sf.case_from_dict(d)
    model = assemble_chain(case, (case.sections[0],), ())
    lay = model.layout
    y0 = np.zeros(lay.n_state)
    y0[2] = math.radians(20.0)
    y0[lay.rate(lay.X)], y0[lay.rate(lay.Y)] = 80.0 * math.cos(y0[2]), 80.0 * math.sin(y0[2])
    y0[lay.rate(2)] = 0.8
    traj = sf.simulate(model, y0=y0, rtol=1e-11, atol=1e-12, sample_rate=20000.0)
    drift, carried = _momentum_drift(traj, mdot=25.0 * 5000.0 / (5000.0 * 0.5), force=5000.0)
    assert np.all(drift < 1e-8), drift
    assert np.all(carried > 5e-4)


def _momentum_drift(traj, mdot: float, force: float) -> tuple[np.ndarray, np.ndarray]:
    """The largest change of the momentum and angular momentum (about the origin) of
    vehicle plus exhaust over the flight, and the exhaust's share at the end, each over
    the quantity's scale. The vehicle's are ``M(q, t) q_dot`` plus the gas's (the ``X, Y``
    rows; ``R x P`` plus the pitch rows); the exhaust leaves the tail at ``w = v_e - c t_e``
    at the rate ``m_dot``, so it carries ``int m_dot w dt`` and ``int r_e x m_dot w dt``
    (Simpson on the samples)."""
    p, nd = traj.model.arrays, traj.model.layout.n_dof
    n_sec = p.n_sections
    moment = np.empty((traj.t.size, 3))
    flux = np.empty((traj.t.size, 3))
    for i, (t, y) in enumerate(zip(traj.t, traj.y, strict=True)):
        mass, _ = mass_matrix_and_forces(t, y, 1.0, p)
        lower = np.tril(mass)
        mom = (lower + np.tril(mass, -1).T) @ y[nd:] + gas_momentum(y, p, nd, mdot)
        pitch = mom[2] + mom[3] if n_sec == 2 else mom[2 : 2 + n_sec].sum()
        moment[i] = mom[0], mom[1], y[0] * mom[1] - y[1] * mom[0] + pitch
        r, v, th3 = _tail(y, p, nd)
        th3 += p.misalignment_amplitude * math.sin(p.misalignment_frequency * t)
        w = mdot * v - force * np.array([math.cos(th3), math.sin(th3)])
        flux[i] = w[0], w[1], r[0] * w[1] - r[1] * w[0]
    keep = np.r_[True, np.diff(traj.t) > 0]  # events repeat a sample time
    t, moment, flux = traj.t[keep], moment[keep], flux[keep]
    carried = scipy.integrate.cumulative_simpson(flux, x=t, axis=0, initial=0.0)
    total = moment + carried
    scale = np.abs(moment).max(axis=0) + np.abs(carried).max(axis=0)
    drift = np.abs(total - total[0]).max(axis=0) / scale
    return drift, np.abs(carried[-1]) / scale


@pytest.mark.parametrize("fraction", [1.0, 0.5, 0.1])
def test_modes_through_the_burn(fraction):
    """The modal basis is the dry section's (exact from burn-out on); during the burn the
    frequencies are the Rayleigh-Ritz values of ``(K, M_dry + mu M_p)`` in it. Against modes
    re-solved for the section with that much propellant (a mass table with steps at the
    grain's ends): every Ritz frequency is an upper bound, and the first three are within
    twice the errors measured (modes 1-3 at fraction 1: 2.2e-6, 2.1e-4, 4.1e-3; at 0.5:
    1.3e-6, 1.1e-4, 1.9e-3; at 0.1: 1.6e-7, 1.1e-5, 1.4e-4; the fourth 2.8e-2, 1.0e-2,
    8.0e-4; docs/model.md, section 6)."""
    grain = 40.0 / (GRAIN["x_end"] - GRAIN["x_start"])
    d = case_dict(4, propellant={"mass": 40.0, **GRAIN})
    model = sf.assemble(sf.case_from_dict(d))
    p = model.arrays
    k = p.modal_stiff[0, :4, :4]
    m = p.modal_mass[0, :4, :4] + fraction * p.prop_modal_mass[0, :4, :4]
    ritz = np.sqrt(scipy.linalg.eigh(k, m, eigvals_only=True))
    section = model.case.sections[0]
    x0, x1 = GRAIN["x_start"], GRAIN["x_end"]
    table = {
        "x": [0.0, x0, x0, x1, x1, section.length],
        "value": [10.0, 10.0, 10.0 + fraction * grain, 10.0 + fraction * grain, 10.0, 10.0],
    }
    loaded = section.model_copy(
        update={"mass_per_length": sf.case.MassTable(**table), "n_elements": 100}
    )
    exact = section_modes(loaded).frequencies[:4]
    error = ritz / exact - 1.0
    assert np.all(error > -1e-6), error
    measured = {1.0: [2.2e-6, 2.1e-4, 4.1e-3], 0.5: [1.3e-6, 1.1e-4, 1.9e-3]}
    measured[0.1] = [1.6e-7, 1.1e-5, 1.4e-4]
    assert np.all(error[:3] < 2.0 * np.array(measured[fraction])), error


def test_gas_flow_integrals_against_quadrature():
    """The integrals of the gas's flow to the nozzle (docs/model.md, section 6.1) against
    adaptive SciPy quadrature of their definitions with the aft section's modes:
    ``W0 = int w``, ``A_i = int w phi_i``, ``B_i = int w phi_i'``, ``C_i = int w x phi_i'``,
    ``D_ik = int w phi_i' phi_k``, ``w`` rising linearly over the grain and 1 behind it.
    Also ``W0 = L - x_grain`` and ``B = phi(L) - mean of phi over the grain`` (the identities
    that make the burn Galilean invariant). Observed <= 4e-11; bound 1e-9."""
    d = case_dict(3, propellant={"mass": 25.0, **GRAIN})
    model = sf.assemble(sf.case_from_dict(d))
    p, modes, length = model.arrays, model.modes[0], model.case.sections[0].length
    a, b = GRAIN["x_start"], GRAIN["x_end"]

    def w(x):
        return min(max((x - a) / (b - a), 0.0), 1.0)

    def quad(f):
        return scipy.integrate.quad(f, a, length, points=[b], epsabs=1e-14, epsrel=1e-13)[0]

    phi = lambda x, i: modes.shape([x])[i, 0]  # noqa: E731
    dphi = lambda x, i: modes.slope([x])[i, 0]  # noqa: E731
    assert p.gas_flow[3, 0] == pytest.approx(quad(w), rel=1e-9)
    assert p.gas_flow[3, 0] == pytest.approx(length - 0.5 * (a + b), rel=1e-9)
    for i in range(3):
        assert p.gas_flow[0, i] == pytest.approx(quad(lambda x, i=i: w(x) * phi(x, i)), rel=1e-9)
        assert p.gas_flow[1, i] == pytest.approx(quad(lambda x, i=i: w(x) * dphi(x, i)), rel=1e-9)
        assert p.gas_flow[2, i] == pytest.approx(
            quad(lambda x, i=i: w(x) * x * dphi(x, i)), rel=1e-9
        )
        mean = p.prop_modal_inertia[0, i] / p.prop_mass[0]
        assert p.gas_flow[1, i] == pytest.approx(p.tip_phi[0, i] - mean, rel=1e-9)
        for k in range(3):
            ref = quad(lambda x, i=i, k=k: w(x) * dphi(x, i) * phi(x, k))
            assert p.gas_flow_d[i, k] == pytest.approx(ref, rel=1e-9, abs=1e-12)


def test_stability_takes_a_curve_at_its_mean_thrust(tmp_path):
    """``stability --thrust`` with a thrust curve linearises with the curve's mean over the
    burn (a motor file's curve starts at 0 N, which would be no thrust at all): the same
    system as the constant thrust ``I_total / t_burn``; and with a propellant, the vehicle
    at ignition without mass flow, so the burn rate does not enter."""
    from slenderflight.linearize import linearize

    case = burn_case(tmp_path, 1)
    curve = sf.assemble(case.model_copy(update={"propellant": None}))
    mean = case.thrust.total_impulse / case.thrust.burn_end
    d = case_dict(1, thrust={"force": mean, "burn_time": case.thrust.burn_end})
    constant = sf.assemble(sf.case_from_dict(d))
    a = linearize(curve, 600.0, thrust=True).matrix
    b = linearize(constant, 600.0, thrust=True).matrix
    assert np.allclose(a, b, rtol=1e-13, atol=1e-12)
    d_twice = case_dict(1, thrust={"force": 2.0 * mean, "burn_time": case.thrust.burn_end})
    twice = linearize(sf.assemble(sf.case_from_dict(d_twice)), 600.0, thrust=True).matrix
    assert not np.allclose(a, twice)  # the thrust is in it
    burning = sf.assemble(case)
    slower = sf.assemble(case.with_changes(**{"thrust.curve.force.1": 4000.0}))
    # at ignition with no mass flow: only the mean thrust changes between the two
    mean_slow = slower.case.thrust.total_impulse / slower.case.thrust.burn_end
    d2 = case_dict(
        1, thrust={"force": mean_slow, "burn_time": 1.5}, propellant=case.propellant.model_dump()
    )
    ref = sf.assemble(sf.case_from_dict(d2))
    assert np.allclose(
        linearize(slower, 600.0, thrust=True).matrix,
        linearize(ref, 600.0, thrust=True).matrix,
        rtol=1e-13,
        atol=1e-12,
    )
    assert linearize(burning, 600.0, thrust=True).matrix.shape == a.shape
