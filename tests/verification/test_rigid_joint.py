"""The rigid joint: the constraint theta2 = theta1 in place of a spring (docs/model.md, §4).

References: the limit of a stiffening spring (the flights converge to it as 1/K), and the
conservation of energy of the constrained elastic vehicle in vacuum.
"""

from __future__ import annotations

import numpy as np
import pytest

import slenderflight as sf
from slenderflight.dynamics import mechanical_energy

from conftest import case_dict

pytestmark = pytest.mark.numerics

RIGID = {"rigid": True}
SHORT = {"max_time": 6.0}


def _fly(n_modes, joint, **changes):
    d = case_dict(n_modes, joint=joint, solver=SHORT, **changes)
    d["joint"] = joint
    d["thrust"] = {"force": 3000.0, "burn_time": 5.0}
    return sf.simulate(sf.assemble(sf.case_from_dict(d)), rtol=1e-11, atol=1e-11)


def test_rigid_joint_is_the_limit_of_a_stiff_spring():
    """Rigid sections on a joint of stiffness K approach the rigid joint as 1/K: the final
    state's distance from it falls tenfold per decade of K (observed 2.7e-5, 2.7e-6 and
    2.7e-7 m at 1e8, 1e9 and 1e10 N m/rad: 10.0x; bound 5x), and the rigid flight holds
    theta2 = theta1 bit for bit at a fraction of the stiff one's cost (1,014 right-hand
    sides against 195,000 to 1.8 million)."""
    rigid = _fly(0, RIGID)
    assert np.array_equal(rigid.y[:, 2], rigid.y[:, 3])
    errors, costs = [], []
    for k in (1e8, 1e9, 1e10):
        stiff = _fly(0, {"stiffness": k})
        errors.append(np.abs(stiff.y[-1, :2] - rigid.y[-1, :2]).max())
        costs.append(stiff.n_rhs)
    assert errors[0] / errors[1] > 5.0 and errors[1] / errors[2] > 5.0, errors
    assert rigid.n_rhs < 0.2 * costs[0], (rigid.n_rhs, costs)


def test_rigid_joint_conserves_energy_of_an_elastic_vehicle():
    """In vacuum with gravity and no thrust an elastic vehicle (2 modes per section) on a
    rigid joint, pitching, keeps its energy: observed 1.0e-14 relative, bound 1e-8."""
    d = case_dict(
        2,
        joint=RIGID,
        aerodynamics={"enabled": False},
        initial={
            "speed": 300.0,
            "launch_angle_deg": 40.0,
            "pitch_rate": 2.0,
            "modal_velocity": [[0.5, -0.2], [0.3, 0.1]],
        },
        solver={"max_time": 2.0},
    )
    d["joint"] = RIGID
    d["thrust"] = {"force": 0.0}
    model = sf.assemble(sf.case_from_dict(d))
    traj = sf.simulate(model, rtol=1e-11, atol=1e-12)
    energy = np.array([mechanical_energy(y, model.arrays) for y in traj.y])
    assert np.array_equal(traj.y[:, 2], traj.y[:, 3])
    drift = np.abs(energy - energy[0]).max() / abs(energy[0])
    assert drift < 1e-8, drift


@pytest.mark.parametrize(
    ("joint", "initial", "field"),
    [
        ({"rigid": True, "stiffness": 1e5}, {}, "joint.stiffness"),
        ({"rigid": True, "freeplay_total_deg": 0.2}, {}, "joint.freeplay_total_deg"),
        ({"rigid": True}, {"joint_angle_deg": 0.1}, "initial.joint_angle_deg"),
        ({"freeplay_total_deg": 0.2}, {}, "joint.stiffness"),
    ],
)
def test_rigid_joint_errors(joint, initial, field):
    """A rigid joint with spring fields, a bent start, or a spring without a stiffness is
    one named error."""
    d = case_dict(0, initial=initial)
    d["joint"] = joint
    with pytest.raises(sf.CaseError) as err:
        sf.case_from_dict(d)
    assert field in str(err.value)


def test_stability_refuses_a_rigid_joint():
    """The eigen-analysis of the jointed vehicle says why it has nothing to analyse."""
    from slenderflight.stability import stability

    d = case_dict(1)
    d["joint"] = RIGID
    with pytest.raises(sf.CaseError, match="joint.rigid"):
        stability(sf.assemble(sf.case_from_dict(d)), np.array([100.0]))
