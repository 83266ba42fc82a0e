"""Contact damping: a dashpot on the joint's stops only, or set from a coefficient of
restitution (docs/model.md, section 4).

References: a single impact of a linear spring-dashpot, whose restitution is
``exp(-zeta pi / sqrt(1 - zeta^2))`` (e.g. Stronge, *Impact Mechanics*, 2000, section
7.4), and the energy balance: what the joint loses is the work of its dashpot computed
along the solution.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.integrate

import slenderflight as sf
from slenderflight.assembly import joint_inertia
from slenderflight.dynamics import mechanical_energy
from slenderflight.joints.piecewise import restitution_damping, tangent

from conftest import case_dict, kicked

pytestmark = pytest.mark.numerics


def _free_vehicle(n_modes, joint, speed=100.0):
    d = case_dict(
        n_modes,
        gravity=0.0,
        aerodynamics={"enabled": False},
        initial={"speed": speed, "launch_angle_deg": 30.0, "altitude": 1000.0},
    )
    d["thrust"] = {"force": 0.0}
    d["joint"] = {"stiffness": 6.0e5, "freeplay_total_deg": 0.2, **joint}
    return sf.assemble(sf.case_from_dict(d))


def _contacts(traj):
    """(start, end) sample indices of each contact (the region's runs away from 0)."""
    region = np.asarray(traj.region)
    edges = np.flatnonzero(np.diff((region != 0).astype(int)))
    starts = [i + 1 for i in edges if region[i + 1] != 0]
    ends = [i + 1 for i in edges if region[i + 1] == 0]
    return list(zip(starts, ends, strict=False))


@pytest.mark.parametrize("e", [0.9, 0.7, 0.5])
def test_a_single_impact_returns_e_times_the_approach_rate(e):
    """Rigid sections in vacuum: the joint leaves its stop at ``-e`` times the rate it
    arrived with. Observed |error| 2.2e-7, 5.4e-7, 7.1e-7 at e = 0.9, 0.7, 0.5 (the
    two-body kinematics at 0.1 deg, the inertia taken at rest); bound 1e-5."""
    model = _free_vehicle(0, {"restitution": e})
    traj = kicked(model, 0.5, 0.02)
    nd = model.layout.n_dof
    rate = traj.y[:, nd + 3] - traj.y[:, nd + 2]
    start, end = _contacts(traj)[0]
    assert traj.region[start] == 1
    ratio = -rate[end] / rate[start]
    assert ratio == pytest.approx(e, abs=1e-5)
    # the dashpot is the one a restitution e gives on the vehicle's joint inertia
    inertia = joint_inertia(model.arrays)
    assert tangent(model.arrays.joint_tables[0], 1)[1] == pytest.approx(
        restitution_damping(e, 6.0e5, inertia), rel=1e-15
    )


def test_elastic_stops_return_the_approach_rate():
    """Restitution 1 (no dashpot) is today's elastic stop, bit for bit, and returns the
    approach rate."""
    a = kicked(_free_vehicle(0, {"restitution": 1.0}), 0.5, 0.02)
    b = kicked(_free_vehicle(0, {}), 0.5, 0.02)
    assert np.array_equal(a.y, b.y)
    nd = a.model.layout.n_dof
    rate = a.y[:, nd + 3] - a.y[:, nd + 2]
    start, end = _contacts(a)[0]
    assert -rate[end] / rate[start] == pytest.approx(1.0, abs=1e-6)


def test_energy_lost_is_the_dashpots_work():
    """An elastic vehicle (2 modes) in vacuum, at rest but for its sections turning apart,
    its joint rattling between the stops with a contact dashpot: the mechanical energy falls
    by the dashpot's work ``int c delta_dot^2 dt`` over the contacts (Simpson on 100 kHz
    samples, contact by contact). Observed |balance| 3.7e-9 of the energy lost (6e-6
    with 20 kHz samples: the quadrature's); bound 1e-6."""
    model = _free_vehicle(2, {"contact_damping": 40.0}, speed=0.0)
    traj = kicked(model, 0.5, 0.3, sample_rate=1e5)
    nd = model.layout.n_dof
    contacts = _contacts(traj)
    assert len(contacts) >= 3
    energy = np.array([mechanical_energy(y, model.arrays) for y in traj.y])
    rate = traj.y[:, nd + 3] - traj.y[:, nd + 2]
    work = 0.0
    for start, end in contacts:
        sl = slice(start, end + 1)
        work += scipy.integrate.simpson(40.0 * rate[sl] ** 2, x=traj.t[sl])
    lost = energy[0] - energy[-1]
    assert lost > 0.0
    assert abs(lost - work) < 1e-6 * lost, (lost, work)


@pytest.mark.parametrize(
    ("joint", "field"),
    [
        ({"restitution": 0.0}, "joint.restitution"),
        ({"restitution": 1.5}, "joint.restitution"),
        ({"restitution": 0.8, "contact_damping": 5.0}, "joint.restitution"),
        ({"contact_damping": -1.0}, "joint.contact_damping"),
        ({"restitution": 0.8, "freeplay_total_deg": 0.0}, "joint.restitution"),
    ],
)
def test_contact_damping_errors(joint, field):
    """Bad contact-damping inputs name their field."""
    d = case_dict(0)
    d["joint"] = {"stiffness": 6.0e5, "freeplay_total_deg": 0.2, **joint}
    with pytest.raises(sf.CaseError) as err:
        sf.case_from_dict(d)
    assert field in str(err.value)


def test_the_slack_linearisation_has_no_contact_dashpot():
    """The contact dashpot acts on the stops only: the slack joint's linear system (K = 0)
    is the same with or without one, the contact's (K) differs."""
    from slenderflight.linearize import linearize

    plain = _free_vehicle(1, {})
    damped = _free_vehicle(1, {"contact_damping": 2000.0})
    for speed in (100.0, 800.0):
        slack = [linearize(m, speed, joint_stiffness=0.0).matrix for m in (plain, damped)]
        assert np.array_equal(*slack)
        contact = [linearize(m, speed).matrix for m in (plain, damped)]
        assert not np.allclose(*contact)


@pytest.mark.parametrize("n_joints", [1, 3])
def test_the_inertia_is_taken_with_whole_slack_springs(n_joints):
    """The joints' arrays while the assembly computes a restitution's inertia (the mass
    matrix reads them) are slack linear springs with whole tables: the compiled table law
    reads ``N_ROWS`` rows and ``N_SLIDER`` slider entries without checking the shape (a
    one-entry placeholder was read past its end, a crash in CI's study threads; with
    ``NUMBA_BOUNDSCHECK=1`` an IndexError). Reference: the law's own table layout
    (``joints/law.py``) and a zero moment for a zero stiffness."""
    from slenderflight.assembly import slack_joints
    from slenderflight.joints import registry
    from slenderflight.joints.law import EXACT, N_ROWS, N_SLIDER

    arrays = slack_joints(n_joints)
    assert arrays["joint_tables"].shape[:2] == (n_joints, N_ROWS)
    assert arrays["joint_parameters"].shape == (n_joints, N_SLIDER)
    for k in range(n_joints):
        for delta in (-0.3, 0.0, 0.2):
            for region in (EXACT, 0):  # the deflection's own region; the only one
                moment = registry.law_moment(
                    int(arrays["joint_kinds"][k]),
                    delta,
                    0.5,
                    arrays["joint_tables"][k],
                    arrays["joint_parameters"][k],
                    region,
                    0.0,
                )
                assert np.all(np.asarray(moment) == 0.0)
