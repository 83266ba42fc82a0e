"""Joint laws with a slider: Coulomb friction with event-exact stick-slip, and the
hysteretic (elastic-perfectly-plastic) element (docs/model.md, section 4).

References: the closed form of a mass-spring with Coulomb friction (each half cycle a
half-period ``pi/omega`` long, its extreme ``2 M_c / K`` nearer the centre: ``4 M_c / K``
per cycle; it sticks at the first extreme where ``K |A| <= M_s``); the work of the
slider's moment (friction ``M_c`` and the yield moment ``M_y`` times the slip, which the
located events give exactly); fixed-step references with their own switching (RK4 at a
fixed step, the stick-slip decision and the return mapping of plasticity at each step);
and the stuck joint's linearisation against a very stiff spring.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

import slenderflight as sf
from slenderflight.assembly import joint_inertia
from slenderflight.dynamics import mechanical_energy, rhs
from slenderflight.integrate.hold import held, stuck_moment
from slenderflight.joints.law import compose, mode_of, modes_of, slip_moment
from slenderflight.joints.piecewise import law_states
from slenderflight.simulation import initial_state

from conftest import case_dict, kicked, make_model

pytestmark = pytest.mark.numerics

K = 6.0e5


def _vehicle(n_modes, joint, damped=True):
    d = case_dict(
        n_modes,
        gravity=0.0,
        aerodynamics={"enabled": False},
        initial={"speed": 100.0, "launch_angle_deg": 30.0, "altitude": 1000.0},
    )
    if not damped:
        for s in d["sections"]:
            s["modal_damping_ratio"] = 0.0
    d["thrust"] = {"force": 0.0}
    d["joint"] = joint
    return sf.assemble(sf.case_from_dict(d))


def _changes(traj):
    """(time, region, deflection) at the start and at each change of the joint law's mode
    or region (the events are samples)."""
    out = [(float(traj.t[0]), int(traj.region[0]))]
    out += [(e.t, e.region) for e in traj.events if e.kind == "contact"]
    rows = traj.y[np.searchsorted(traj.t, [c[0] for c in out])]
    return [(t, r, row[3] - row[2]) for (t, r), row in zip(out, rows, strict=True)]


def _with_end(traj):
    """:func:`_changes` and the flight's end."""
    end = traj.y[-1]
    return [*_changes(traj), (float(traj.t[-1]), int(traj.region[-1]), end[3] - end[2])]


def test_coulomb_friction_follows_the_closed_form():
    """Rigid sections in vacuum, a linear spring K with Coulomb friction (M_c = 100,
    M_s = 150 N m), the sections turning apart at 0.5 rad/s: each reversal comes a
    half-period after the one before, each extreme is 2 M_c / K nearer the centre than the
    one before, and the joint sticks at the first extreme with K |A| <= M_s, then stays.
    Observed: extremes within 7.5e-11 rad (of 1.4e-3), half-periods within 5.2e-7
    relative (the two bodies' kinematics: the mass matrix at 0.1 deg is not the one at
    rest); bounds 1e-8 rad and 5e-6."""
    m_c, m_s = 100.0, 150.0
    model = _vehicle(
        0,
        {"law": "friction", "stiffness": K, "friction_moment": m_c, "static_friction_moment": m_s},
    )
    traj = kicked(model, 0.5, 0.2)
    inertia = joint_inertia(model.arrays)
    omega = math.sqrt(K / inertia)
    v0 = 0.5
    extreme = -m_c / K + math.hypot(m_c / K, v0 / omega)  # the first, from the energy
    expected = []
    while True:
        expected.append(extreme)
        if K * abs(extreme) <= m_s:
            break
        extreme = -math.copysign(abs(extreme) - 2 * m_c / K, extreme)
    changes = _changes(traj)[1:]
    assert [mode_of(r) for _, r, _ in changes][-1] == 0  # stuck at the end
    assert len(changes) == len(expected)
    np.testing.assert_allclose([d for _, _, d in changes], expected, rtol=0, atol=1e-8)
    times = np.array([t for t, _, _ in changes])
    np.testing.assert_allclose(np.diff(times), math.pi / omega, rtol=5e-6)
    after = traj.t >= times[-1]
    joint = traj.y[after, 3] - traj.y[after, 2]
    assert np.ptp(joint) < 1e-12  # held


@pytest.mark.parametrize(
    "joint",
    [
        {"law": "friction", "stiffness": K, "freeplay_total_deg": 0.2, "friction_moment": 40.0},
        {
            "law": "hysteresis",
            "stiffness": K,
            "freeplay_total_deg": 0.2,
            "hysteresis_stiffness": 2.0e5,
            "yield_moment": 100.0,
        },
    ],
    ids=["friction", "hysteresis"],
)
def test_the_slider_dissipates_its_work(joint):
    """An elastic vehicle (2 modes, undamped) in vacuum rattling between elastic stops
    with friction in the joint, or with a hysteretic element: the energy lost (mechanical,
    plus the hysteretic element's ``M_h^2 / 2 k_h``) is the slider's moment times its slip,
    summed over the slipping intervals between the located events. Observed |balance|
    1.9e-9 (friction, 85 changes) and 8.9e-10 (hysteresis, 67) of the energy lost; bound
    1e-7."""
    model = _vehicle(2, joint, damped=False)
    traj = kicked(model, 0.5, 0.15, sample_rate=2000.0)
    p = model.arrays
    nd = model.layout.n_dof
    changes = _with_end(traj)
    assert len(changes) > 6
    strength = p.joint_parameters[0][0] if joint["law"] == "friction" else p.joint_parameters[0][3]
    work = 0.0
    for (_, region, d0), (_, _, d1) in zip(changes, changes[1:], strict=False):
        if mode_of(region) != 0:
            work += strength * abs(d1 - d0)
    ends = [0, -1]
    energy = []
    for i in ends:
        y = traj.y[i]
        e = mechanical_energy(y, p)
        if joint["law"] == "hysteresis":
            delta = y[3] - y[2]
            m_h = slip_moment(
                delta,
                y[nd + 3] - y[nd + 2],
                p.joint_parameters[0],
                int(traj.region[i]),
                float(traj.joint_memory[i]),
            )
            e += 0.5 * m_h**2 / p.joint_parameters[0][2]
        energy.append(e)
    lost = energy[0] - energy[1]
    assert lost > 0.0
    assert abs(lost - work) < 1e-7 * lost, (lost, work)


@njit(cache=True)
def _rk4_step(t, y, dt, p, region, memory):
    k1 = rhs(t, y, 0.0, p, region, memory)
    k2 = rhs(t + dt / 2, y + dt / 2 * k1, 0.0, p, region, memory)
    k3 = rhs(t + dt / 2, y + dt / 2 * k2, 0.0, p, region, memory)
    k4 = rhs(t + dt, y + dt * k3, 0.0, p, region, memory)
    return y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


@njit(cache=True)
def _friction_reference(y0, t_end, dt, p, mode, every):
    """Fixed-step RK4 with its own stick-slip switching: a slide ends where the rate's
    zero falls in the step (linear interpolation, the step redone to it), then sticks if
    the moment needed is at most M_s, else reverses; a stuck joint breaks away where
    ``|M*| - M_s`` changes sign (likewise). A linear spring (one spring region)."""
    n_steps = int(round(t_end / dt))
    out = np.empty((n_steps // every + 1, y0.size))
    nd = y0.size // 2
    y = y0.copy()
    out[0] = y
    t = 0.0
    m_s = p.joint_parameters[0][1]
    switches = 0
    for k in range(n_steps):
        remaining = dt
        while remaining > 0.0:
            y1 = _rk4_step(t, y, remaining, p, compose(0, mode), 0.0)
            if mode != 0:
                r0 = y[nd + 3] - y[nd + 2]
                r1 = y1[nd + 3] - y1[nd + 2]
                if mode * r1 > 0.0:
                    y, t, remaining = y1, t + remaining, 0.0
                    continue
                h = remaining * r0 / (r0 - r1)
                y = _rk4_step(t, y, h, p, compose(0, mode), 0.0)
                t += h
                remaining -= h
                m_star = stuck_moment(t, y, 0.0, p, 0, 0.0)
                if abs(m_star) <= m_s:
                    mode = 0
                    y = held(t, y, 0.0, p, 0, 0.0)
                else:
                    mode = 1 if m_star > 0.0 else -1
                switches += 1
            else:
                g0 = abs(stuck_moment(t, y, 0.0, p, 0, 0.0)) - m_s
                g1 = abs(stuck_moment(t + remaining, y1, 0.0, p, 0, 0.0)) - m_s
                if g1 <= 0.0:
                    y, t, remaining = y1, t + remaining, 0.0
                    continue
                h = remaining * g0 / (g0 - g1)
                y = _rk4_step(t, y, h, p, 0, 0.0)
                t += h
                remaining -= h
                m_star = stuck_moment(t, y, 0.0, p, 0, 0.0)
                mode = 1 if m_star > 0.0 else -1
                switches += 1
        if (k + 1) % every == 0:
            out[(k + 1) // every] = y
    return out, switches


def test_stick_slip_matches_a_fine_fixed_step_reference():
    """Rigid sections with aerodynamics at 400 m/s, pitching: a linear spring with Coulomb
    friction (M_c = 30, M_s = 45 N m) that the air loads make stick and slip again and
    again. The joint angle agrees with the fixed-step reference (RK4 at 5 us, its own
    switching) at every 10 ms, with the same 9 switches. Observed 1.5e-12 rad; bound
    1e-9."""
    model = make_model(
        0,
        joint={
            "law": "friction",
            "stiffness": K,
            "freeplay_total_deg": 0.0,
            "friction_moment": 30.0,
            "static_friction_moment": 45.0,
        },
        thrust={"force": 0.0},
        initial={
            "speed": 400.0,
            "launch_angle_deg": 45.0,
            "joint_angle_deg": 0.01,
            "pitch_rate": 0.3,
        },
    )
    t_end, dt, every = 0.6, 5e-6, 2000
    traj = sf.simulate(model, rtol=1e-11, atol=1e-12, max_time=t_end, sample_rate=100.0)
    modes = [mode_of(e.region) for e in traj.events if e.kind == "contact"]
    assert modes.count(0) >= 2 and len(modes) - modes.count(0) >= 2, modes
    y0 = initial_state(model)
    ref, switches = _friction_reference(y0, t_end, dt, model.arrays, mode_of(traj.region[0]), every)
    on_grid = np.isin(np.round(traj.t, 9), np.round(np.arange(ref.shape[0]) * dt * every, 9))
    ours = traj.y[on_grid]
    assert ours.shape == ref.shape
    assert switches == traj.n_switches
    assert np.abs((ours[:, 3] - ours[:, 2]) - (ref[:, 3] - ref[:, 2])).max() < 1e-9


@njit(cache=True)
def _return_mapping_reference(y0, s0, t_end, dt, p, every):
    """Fixed-step RK4 of the hysteretic element by the return mapping of plasticity: each
    step with the element's moment clipped to ``+-M_y`` (the law without a mode held),
    then its slider moved back to within reach ``M_y / k_h`` of the deflection."""
    n_steps = int(round(t_end / dt))
    out = np.empty((n_steps // every + 1, y0.size))
    y = y0.copy()
    s = s0
    out[0] = y
    reach = p.joint_parameters[0][3] / p.joint_parameters[0][2]
    t = 0.0
    for k in range(n_steps):
        y = _rk4_step(t, y, dt, p, 1 << 20, s)  # EXACT: the clipped law
        t += dt
        delta = y[3] - y[2] - p.joint_offsets[0]
        s = delta - min(max(delta - s, -reach), reach)
        if (k + 1) % every == 0:
            out[(k + 1) // every] = y
    return out


def test_hysteresis_matches_the_return_mapping():
    """Rigid sections with aerodynamics, pitching: a linear spring with a hysteretic
    element (k_h = 3e5 N m/rad, M_y = 150 N m) that yields and unloads: the joint angle
    agrees with the return-mapping reference (RK4 at 2 us) at every 10 ms, over 22
    switches. Observed 6.8e-12 rad; bound 1e-9."""
    model = make_model(
        0,
        joint={
            "law": "hysteresis",
            "stiffness": 1.0e5,
            "freeplay_total_deg": 0.0,
            "hysteresis_stiffness": 3.0e5,
            "yield_moment": 150.0,
        },
        thrust={"force": 0.0},
        initial={
            "speed": 400.0,
            "launch_angle_deg": 45.0,
            "joint_angle_deg": 0.05,
            "pitch_rate": 0.3,
        },
    )
    t_end, dt, every = 0.6, 2e-6, 5000
    traj = sf.simulate(model, rtol=1e-11, atol=1e-12, max_time=t_end, sample_rate=100.0)
    modes = [mode_of(e.region) for e in traj.events if e.kind == "contact"]
    assert modes.count(0) >= 2 and len(modes) - modes.count(0) >= 2, modes
    ref = _return_mapping_reference(
        initial_state(model), float(traj.joint_memory[0]), t_end, dt, model.arrays, every
    )
    on_grid = np.isin(np.round(traj.t, 9), np.round(np.arange(ref.shape[0]) * dt * every, 9))
    ours = traj.y[on_grid]
    assert ours.shape == ref.shape
    assert np.abs((ours[:, 3] - ours[:, 2]) - (ref[:, 3] - ref[:, 2])).max() < 1e-9


def test_stability_reports_stuck_and_sliding():
    """A friction joint's stability states are each spring state sliding and the joint
    stuck; the stuck system has no theta2 of its own, and its roots are the limit of a
    very stiff spring's (1e12 N m/rad), less the joint's own mode. A hysteretic joint's
    are elastic (k + k_h) and yielding (k)."""
    from slenderflight.linearize import linearize

    friction = make_model(
        1,
        joint={
            "law": "friction",
            "stiffness": K,
            "freeplay_total_deg": 0.2,
            "friction_moment": 50.0,
        },
    )
    states = law_states(friction.case.joint)
    assert set(states) == {"contact, sliding", "slack, sliding", "stuck"}
    stuck_system = linearize(friction, 600.0, joint_region=states["stuck"])
    assert "theta2_rate" not in stuck_system.state_names
    stiff = make_model(1, joint={"stiffness": 1e12})
    roots = np.linalg.eigvals(linearize(stiff, 600.0).matrix)
    held_roots = np.linalg.eigvals(stuck_system.matrix)
    for r in held_roots:
        assert np.min(np.abs(roots - r)) < 1e-5 * max(abs(r), 1.0)
    assert linearize(friction, 600.0, joint_region=states["slack, sliding"]).joint_stiffness == 0
    hysteresis = make_model(
        1,
        joint={
            "law": "hysteresis",
            "stiffness": K,
            "freeplay_total_deg": 0.0,
            "hysteresis_stiffness": 2e5,
            "yield_moment": 80.0,
        },
    )
    states = law_states(hysteresis.case.joint)
    assert set(states) == {"contact, elastic", "contact, yielding"}
    k = {n: linearize(hysteresis, 600.0, joint_region=c).joint_stiffness for n, c in states.items()}
    assert k == {"contact, elastic": K + 2e5, "contact, yielding": K}


@pytest.mark.parametrize(
    ("joint", "field"),
    [
        ({"law": "friction", "stiffness": K}, "joint.friction_moment"),
        (
            {
                "law": "friction",
                "stiffness": K,
                "friction_moment": 50.0,
                "static_friction_moment": 40.0,
            },
            "joint.static_friction_moment",
        ),
        ({"stiffness": K, "friction_moment": 50.0}, "joint.friction_moment"),
        ({"law": "hysteresis", "stiffness": K, "yield_moment": 10.0}, "joint.hysteresis_stiffness"),
        ({"stiffness": K, "yield_moment": 10.0}, "joint.yield_moment"),
        ({"rigid": True, "friction_moment": 5.0}, "joint.friction_moment"),
    ],
)
def test_slider_errors(joint, field):
    """Bad friction and hysteresis inputs name their field."""
    d = case_dict(0)
    d["joint"] = joint
    with pytest.raises(sf.CaseError) as err:
        sf.case_from_dict(d)
    assert field in str(err.value)


def test_the_scipy_reference_refuses_a_slider():
    """The SciPy back-end flies the piecewise-linear laws only: a slider is a named error."""
    model = _vehicle(0, {"law": "friction", "stiffness": K, "friction_moment": 10.0})
    with pytest.raises(sf.CaseError, match="solver.backend"):
        sf.simulate(model, backend="scipy", max_time=0.01)


def test_a_stuck_joint_breaks_away_when_the_thrust_stops():
    """Rigid sections, 3 kN for 0.05 s, the joint held at 0.5 deg by friction whose static
    moment lies between the largest holding moment during the burn and the one the coast
    needs at once: the joint stays held through the burn and slips at burn-out, at the
    same instant (the break-away is already due when the thrust stops)."""

    def model(static):
        return make_model(
            0,
            joint={
                "law": "friction",
                "stiffness": K,
                "freeplay_total_deg": 0.0,
                "friction_moment": 1.0,
                "static_friction_moment": static,
            },
            thrust={"force": 3000.0, "burn_time": 0.05},
            initial={"joint_angle_deg": 0.5},
            solver={"max_time": 0.2, "sample_rate": 2000.0},
        )

    held_through = sf.simulate(model(1e6))
    p = held_through.model.arrays
    burn = 0.05
    during = max(
        abs(stuck_moment(t, y, 1.0, p, 0, 0.0))
        for t, y in zip(held_through.t, held_through.y, strict=True)
        if t <= burn
    )
    at_burnout = held_through.y[np.searchsorted(held_through.t, burn)]
    coast = abs(stuck_moment(burn, at_burnout, 0.0, p, 0, 0.0))
    assert coast > during  # the case's premise
    traj = sf.simulate(model(0.5 * (during + coast)))
    contacts = [e for e in traj.events if e.kind == "contact"]
    assert contacts[0].t == burn and mode_of(contacts[0].region) != 0
    assert all(mode_of(r) == 0 for t, r in zip(traj.t, traj.region, strict=True) if t < burn)


def test_a_held_joint_in_vacuum_carries_no_moment():
    """Rigid sections in vacuum, the joint stuck after its slides (the closed-form case):
    the friction holds the spring, so the reported joint moment (spring plus the holding
    moment) is zero, to 1e-6 of the spring's."""
    model = _vehicle(
        0,
        {
            "law": "friction",
            "stiffness": K,
            "friction_moment": 100.0,
            "static_friction_moment": 150.0,
        },
    )
    traj = kicked(model, 0.5, 0.2)
    stuck_at = modes_of(traj.region) == 0
    assert stuck_at[-1]
    moment = traj.derived()["joint_moment"][stuck_at]
    spring = K * np.abs(traj.y[stuck_at, 3] - traj.y[stuck_at, 2])
    assert np.all(np.abs(moment) < 1e-6 * spring)


def test_a_stiff_hysteretic_element_yields_and_unloads():
    """A hysteretic element of reach 5e-8 rad (k_h = 1e8 N m/rad, M_y = 5 N m) on a 3 kN
    flight: its yield levels sit within round-off of the deflection after each unloading,
    and the flight still runs to its end, yielding and unloading hundreds of times."""
    model = make_model(
        1,
        joint={
            "law": "hysteresis",
            "stiffness": K,
            "freeplay_total_deg": 0.2,
            "hysteresis_stiffness": 1e8,
            "yield_moment": 5.0,
        },
        thrust={"force": 3000.0, "burn_time": 5.0},
        solver={"max_time": 6.0},
    )
    traj = sf.simulate(model)
    assert traj.status is sf.Status.MAX_TIME
    modes = [mode_of(e.region) for e in traj.events if e.kind == "contact"]
    assert modes.count(0) > 50 and len(modes) - modes.count(0) > 50
    times = [e.t for e in traj.events if e.kind == "contact"]
    assert max(np.unique(times, return_counts=True)[1]) <= 3  # no restart loop
