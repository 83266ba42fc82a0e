"""The piecewise-linear joint laws and Hunt-Crossley contact (docs/model.md, section 4).

References: the paper's freeplay and linear springs as today's special cases (round-off);
``dE/d delta = M`` for the law's energy; conservation of energy for every conservative
law; and the closed form of one Hunt-Crossley impact (Hunt & Crossley 1975, with
``n = 1``): ``I p'' = -K p - lambda p p'`` gives ``v dv/dp = -p (k + a v)`` with
``k = K/I``, ``a = lambda/I``, whose first integral ``F(v) = v/a - (k/a^2) ln(k + a v)``
takes equal values at the contact's start and end (``p = 0``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate
import scipy.optimize

import slenderflight as sf
from slenderflight.assembly import joint_inertia
from slenderflight.dynamics import mechanical_energy
from slenderflight.joints import contact_moment, joint_energy, joint_moment
from slenderflight.joints.piecewise import PiecewiseLinear, law_of

from conftest import case_dict, kicked, make_model

pytestmark = pytest.mark.numerics

K = 6.0e5
ASYMMETRIC = {
    "law": "piecewise-linear",
    "breakpoints_deg": [-0.15, 0.05],
    "stiffnesses": [8.0e5, 2.0e4, 4.0e5],
    "preload": 50.0,
}


def _vehicle(n_modes, joint, aero=False, speed=100.0):
    d = case_dict(
        n_modes,
        gravity=9.80665 if aero else 0.0,
        initial={"speed": speed, "launch_angle_deg": 30.0, "altitude": 1000.0},
        aerodynamics={"enabled": aero},
    )
    d["thrust"] = {"force": 0.0}
    d["joint"] = joint
    return sf.assemble(sf.case_from_dict(d))


@pytest.mark.parametrize(
    ("general", "special"),
    [
        (
            {"law": "piecewise-linear", "breakpoints_deg": [-0.1, 0.1], "stiffnesses": [K, 0, K]},
            {"stiffness": K, "freeplay_total_deg": 0.2},
        ),
        ({"law": "piecewise-linear", "stiffnesses": [K]}, {"stiffness": K}),
    ],
)
def test_piecewise_special_cases_are_the_freeplay_and_linear_springs(general, special):
    """The piecewise-linear law with breakpoints +-h and slopes K, 0, K is the freeplay
    spring, and with one slope the linear spring: the same flight (2 modes, air, rattling)
    to round-off (observed: bit for bit)."""
    a, b = (kicked(_vehicle(2, j, aero=True, speed=300.0), 0.4, 0.2) for j in (general, special))
    assert a.n_switches == b.n_switches
    np.testing.assert_allclose(a.y, b.y, rtol=1e-12, atol=1e-15)


def test_the_energy_is_the_integral_of_the_moment():
    """``dE/d delta = M`` in every region of an asymmetric preloaded law and a bilinear
    one (central differences, 1e-7 of the moment scale), and ``E(0) = 0``."""
    laws = [
        law_of(sf.case_from_dict({**case_dict(0), "joint": ASYMMETRIC}).joint),
        PiecewiseLinear((-1e-3, 2e-3, 4e-3), (3e5, 1e4, 6e5, 9e5), preload=-20.0),
    ]
    for law in laws:
        table = law.table()
        assert joint_energy(0.0, table) == 0.0
        scale = max(abs(joint_moment(d, table)) for d in (-0.01, 0.01))
        for d in np.linspace(-0.01, 0.01, 37):
            h = 1e-7
            slope = (joint_energy(d + h, table) - joint_energy(d - h, table)) / (2 * h)
            assert abs(slope - joint_moment(d, table)) < 1e-7 * scale


@pytest.mark.parametrize(
    "joint",
    [
        {"stiffness": K, "freeplay_total_deg": 0.2, "inner_stiffness": 5.0e4},
        ASYMMETRIC,
    ],
    ids=["bilinear", "asymmetric-preload"],
)
def test_conservative_laws_conserve_energy(joint):
    """An elastic vehicle (2 modes, undamped) in vacuum, its joint rattling through every
    region of a bilinear or an asymmetric preloaded law: the mechanical energy (kinetic,
    bending, the law's strain energy) is constant. Observed 6.2e-13 and 1.2e-12 of its
    scale (17 and 37 switches); bound 1e-8."""
    d = case_dict(2, gravity=0.0, aerodynamics={"enabled": False})
    for s in d["sections"]:
        s["modal_damping_ratio"] = 0.0
    d["thrust"] = {"force": 0.0}
    d["initial"] = {"speed": 0.0, "launch_angle_deg": 30.0, "altitude": 1000.0}
    d["joint"] = joint
    model = sf.assemble(sf.case_from_dict(d))
    traj = kicked(model, 0.5, 0.2, sample_rate=2000.0)
    assert len({r for r in traj.region}) == 3
    energy = np.array([mechanical_energy(y, model.arrays) for y in traj.y])
    scale = np.abs(energy).max()
    assert np.abs(energy - energy[0]).max() < 1e-8 * scale


def _hunt_crossley_exit(v_in, k, a):
    """The exit rate of one Hunt-Crossley impact from the first integral (module doc)."""

    def first_integral(v):
        return v / a - (k / a**2) * math.log(k + a * v)

    target = first_integral(v_in)
    lowest = -k / a * (1.0 - 1e-15)
    return scipy.optimize.brentq(lambda v: first_integral(v) - target, lowest, 0.0, xtol=1e-15)


@pytest.mark.parametrize("hunt", [1.0e6, 2.0e6])
def test_a_single_hunt_crossley_impact_follows_its_closed_form(hunt):
    """Rigid sections in vacuum hit a stop at 0.5 rad/s with Hunt-Crossley damping: the
    exit rate is the closed form's (module doc) with ``I`` the vehicle's inertia about the
    joint (restitution 0.64 and 0.46). Observed |error| 4.1e-7 and 3.9e-7 of the approach
    rate (the two bodies' kinematics at 0.1 deg and the inertia taken at rest, as for the
    dashpot's restitution); bound 1e-5."""
    model = _vehicle(
        0,
        {
            "stiffness": K,
            "freeplay_total_deg": 0.2,
            "contact": "hunt-crossley",
            "contact_damping": hunt,
        },
    )
    traj = kicked(model, 0.5, 0.05)
    nd = model.layout.n_dof
    rate = traj.y[:, nd + 3] - traj.y[:, nd + 2]
    region = np.asarray(traj.region)
    start = int(np.flatnonzero(region != 0)[0])
    end = start + int(np.flatnonzero(region[start:] == 0)[0])
    inertia = joint_inertia(model.arrays)
    v_in = rate[start]
    v_out = _hunt_crossley_exit(v_in, K / inertia, hunt / inertia)
    assert 0.3 < -v_out / v_in < 0.98  # a real loss, not a vanishing one
    assert rate[end] == pytest.approx(v_out, abs=1e-5 * v_in)


def test_hunt_crossley_starts_from_zero_and_dissipates_its_work():
    """The Hunt-Crossley moment is zero at the stop's edge whatever the rate (a dashpot's
    jumps to ``c rate``), and on an elastic vehicle (2 modes) in vacuum rattling between the
    stops the energy lost is ``int lambda p rate^2 dt`` (Simpson on 100 kHz samples, contact
    by contact). Observed |balance| 5.9e-7 of the energy lost, 8.5e-5 on 20 kHz samples: the
    quadrature's error; bound 3e-6."""
    joint = {
        "stiffness": K,
        "freeplay_total_deg": 0.2,
        "contact": "hunt-crossley",
        "contact_damping": 5.0e6,
    }
    model = _vehicle(2, joint, speed=0.0)
    table = model.arrays.joint_tables[0]
    h = math.radians(0.1)
    for region, edge in ((1, h), (-1, -h)):
        assert contact_moment(edge, 3.0, table, region) == 0.0
    dashpot = _vehicle(0, {"stiffness": K, "freeplay_total_deg": 0.2, "contact_damping": 40.0})
    assert contact_moment(h, 3.0, dashpot.arrays.joint_tables[0], 1) == 120.0
    traj = kicked(model, 0.5, 0.3, sample_rate=1e5)
    nd = model.layout.n_dof
    delta = traj.y[:, 3] - traj.y[:, 2]
    rate = traj.y[:, nd + 3] - traj.y[:, nd + 2]
    region = np.asarray(traj.region)
    assert np.count_nonzero(np.diff(region)) >= 6
    power = np.array(
        [
            contact_moment(d, r, table, int(g)) * r
            for d, r, g in zip(delta, rate, region, strict=True)
        ]
    )
    # each contact on its own, from its start to its end (both events are samples, where
    # the penetration and the power are 0): the power is smooth in between
    work = 0.0
    edges = np.flatnonzero(np.diff(region)) + 1
    for lo, hi in zip(np.r_[0, edges], np.r_[edges, region.size - 1], strict=True):
        if region[lo] != 0:
            work += scipy.integrate.simpson(power[lo : hi + 1], x=traj.t[lo : hi + 1])
    energy = np.array([mechanical_energy(y, model.arrays) for y in traj.y])
    lost = energy[0] - energy[-1]
    assert lost > 0.0
    assert abs(lost - work) < 3e-6 * lost, (lost, work)


@pytest.mark.parametrize(
    ("joint", "field"),
    [
        ({"law": "piecewise-linear", "stiffnesses": [K, K]}, "joint.stiffnesses"),
        (
            {"law": "piecewise-linear", "breakpoints_deg": [0.1, -0.1], "stiffnesses": [K, 0, K]},
            "joint.breakpoints_deg",
        ),
        (
            {"law": "piecewise-linear", "stiffness": K, "stiffnesses": [K]},
            "joint.stiffness",
        ),
        ({"law": "piecewise-linear", "stiffnesses": [0.0]}, "joint.stiffnesses"),
        ({"stiffness": K, "stiffnesses": [K]}, "joint.stiffnesses"),
        ({"stiffness": K, "inner_stiffness": 1e4}, "joint.inner_stiffness"),
        ({"stiffness": K, "contact": "hunt-crossley"}, "joint.contact"),
        (
            {
                "stiffness": K,
                "freeplay_total_deg": 0.2,
                "contact": "hunt-crossley",
                "restitution": 0.8,
            },
            "joint.restitution",
        ),
        ({"law": "coulomb", "stiffness": K}, "joint.law"),
        (
            {
                "law": "piecewise-linear",
                "breakpoints_deg": [0.0, 0.1],
                "stiffnesses": [K, 0.0, K],
                "contact_damping": 10.0,
            },
            "joint.breakpoints_deg",
        ),
        (
            {
                "law": "piecewise-linear",
                "breakpoints_deg": [0.05, 0.1],
                "stiffnesses": [K, 0.0, K],
                "restitution": 0.8,
            },
            "joint.stiffnesses",
        ),
        ({"stiffness": K, "static_friction_moment": 0.0}, "joint.static_friction_moment"),
        ({"rigid": True, "law": "piecewise-linear"}, "joint.law"),
    ],
)
def test_joint_law_errors(joint, field):
    """Bad joint-law inputs name their field."""
    d = case_dict(0)
    d["joint"] = joint
    with pytest.raises(sf.CaseError) as err:
        sf.case_from_dict(d)
    assert field in str(err.value)


def test_stability_reports_each_laws_bounds():
    """The stability's joint states are the law's distinct linear laws: slack and contact
    for a dead band, both stiffnesses of a bilinear spring, each region of an asymmetric
    law; the linearised stiffness is the region's slope."""
    from slenderflight.linearize import linearize

    cases = {
        "freeplay": ({"stiffness": K, "freeplay_total_deg": 0.2}, {"contact": K, "slack": 0.0}),
        "bilinear": (
            {"stiffness": K, "freeplay_total_deg": 0.2, "inner_stiffness": 5e4},
            {"contact": K, "band": 5e4},
        ),
        "asymmetric": (ASYMMETRIC, {"lower": 8e5, "upper": 4e5, "band": 2e4}),
        "linear": ({"stiffness": K}, {"contact": K}),
    }
    for joint, expected in cases.values():
        model = _vehicle(1, joint, aero=True)
        states = law_of(model.case.joint).tangent_states()
        assert set(states) == set(expected)
        for name, region in states.items():
            assert linearize(model, 500.0, joint_region=region).joint_stiffness == expected[name]


def test_a_start_at_rest_on_a_breakpoint_flies():
    """A breakpoint at zero deflection, the flight starting there at rest (the paper case:
    both sections at the launch angle, no rate): the start is on the boundary from both
    sides, and the first step decides the region; the flight runs to its end."""
    model = make_model(
        2,
        joint={
            "law": "piecewise-linear",
            "stiffness": None,
            "freeplay_total_deg": 0.0,
            "breakpoints_deg": [0.0],
            "stiffnesses": [6e5, 3e5],
        },
        solver={"max_time": 2.0},
    )
    traj = sf.simulate(model)
    assert traj.status is sf.Status.MAX_TIME
    assert sum(1 for e in traj.events if e.kind == "contact" and e.t == 0.0) <= 1
    assert traj.n_switches < 50


def test_the_default_linearisation_takes_a_stop():
    """By default the linearisation takes the region above the home one, or, for a law
    with a stop below only, the one below."""
    from slenderflight.joints.piecewise import default_region

    assert default_region(PiecewiseLinear((-1e-3, 1e-3), (K, 0.0, K)).table()) == 1
    assert default_region(PiecewiseLinear((-1e-3,), (K, 0.0)).table()) == -1
    assert default_region(PiecewiseLinear((), (K,)).table()) == 0
