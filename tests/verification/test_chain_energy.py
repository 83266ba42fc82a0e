"""Energy of a rattling chain (test (d) of docs/design/chains.md).

References: conservation of the mechanical energy (vacuum, no damping, no thrust: the
Lagrangian has no explicit time and every joint law is conservative), and for damped joints
the energy balance ``E(0) - E(t) = sum_k int c_k delta_k_dot^2 dt`` (each joint's viscous
damper over the whole flight, its contact dashpot over its contacts), the integrals by
Simpson's rule on 100-300 kHz samples between the located switches; friction's work is
``M_c int |delta_dot| dt`` while it slips.

Three sections with 2 modes each, two freeplay joints rattling between their stops, flown
by the compiled flight kernel (``chain_flight.fly_chain``), the energy by
``dynamics.mechanical_energy`` (checked against the SymPy chain in ``test_chain_sympy.py``).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.integrate
from chain_flight import fly_chain, uniform_sections, vacuum_case

from slenderflight.assembly import assemble_chain
from slenderflight.dynamics import joint_rate, mechanical_energy
from slenderflight.joints import registry
from slenderflight.joints.law import mode_of

pytestmark = pytest.mark.numerics

SECTIONS = [(1.3, 9.0, 3.0e5), (0.9, 6.0, 2.0e5), (1.1, 4.0, 1.5e5)]


def _chain(joints, laws=(None, None)):
    case = vacuum_case(2)
    sections = uniform_sections(SECTIONS, 2)
    freeplay = registry.law_named("freeplay").fields
    fields = tuple((law or freeplay)(**j) for law, j in zip(laws, joints, strict=True))
    return assemble_chain(case, sections, fields)


def _kicked(model):
    """At rest but for the joints turning: joint 1 at 3 rad/s, joint 2 at -1.5 rad/s."""
    nd = model.layout.n_dof
    y0 = np.zeros(2 * nd)
    y0[1] = 1000.0  # [m] above the ground
    y0[nd + 3] = 3.0
    y0[nd + 4] = 3.0 - 1.5
    return y0


def _work(flown, power) -> float:
    """``int power dt`` by Simpson's rule on each piece between switches (both ends: the
    state is continuous at a switch), where the integrand is smooth; ``power(a, piece)`` is
    the integrand over the sample rows ``piece`` of the piece starting at row ``a``."""
    cuts = [0, *flown.switch_rows, flown.t.size - 1]
    work = 0.0
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        if b > a:
            piece = slice(a, b + 1)
            work += scipy.integrate.simpson(power(a, piece), x=flown.t[piece])
    return work


def _assert_lost_is_work(energy, flown, power) -> None:
    """The energy lost over the flight is the work of ``power`` (:func:`_work`), to 1e-6."""
    work = _work(flown, power)
    lost = energy[0] - energy[-1]
    assert lost > 0.0
    assert abs(lost - work) < 1e-6 * lost, (lost, work)


JOINTS = [
    {"stiffness": 6.0e5, "freeplay_total_deg": 2.0},
    {"stiffness": 4.0e5, "freeplay_total_deg": 1.5, "offset_deg": 0.3},
]


def test_a_rattling_chain_conserves_its_energy():
    """No damping: over 0.2 s and more than 40 switches of the two joints the energy drifts
    by less than 1e-9 of itself at rtol 1e-11 (122 switches, 1.1e-12 seen)."""
    model = _chain(JOINTS)
    flown = fly_chain(model, _kicked(model), 0.2, rate=2e3, rtol=1e-11, atol=1e-13)
    assert len(flown.switches) > 40
    assert {k for _, k, _ in flown.switches} == {0, 1}
    energy = np.array([mechanical_energy(y, model.arrays) for y in flown.y])
    drift = np.max(np.abs(energy - energy[0])) / energy[0]
    assert drift < 1e-9, drift


def test_damped_joints_lose_their_dampers_work():
    """Joint 1 with a viscous damper (20 N m s/rad, everywhere), joint 2 with a contact
    dashpot (40 N m s/rad, on its stops only), both joints switching: the energy lost over
    0.1 s is their work to 1e-6 of it (18 switches, 2.6e-8 seen). The work is Simpson's rule
    on the samples, 300 kHz: section 2's tip-loaded basis has a 7.8e3 rad/s shape that the
    joint-2 dashpot excites (at 100 kHz the quadrature alone was 2.9e-6 off)."""
    joints = [{**JOINTS[0], "damping": 20.0}, {**JOINTS[1], "contact_damping": 40.0}]
    model = _chain(joints)
    flown = fly_chain(model, _kicked(model), 0.1, rate=3e5, rtol=1e-11, atol=1e-13)
    assert all(sum(k == j for _, k, _ in flown.switches) >= 3 for j in (0, 1))
    p = model.arrays
    energy = np.array([mechanical_energy(y, p) for y in flown.y])
    rates = np.array([[joint_rate(y, p, k) for k in range(2)] for y in flown.y])

    def power(a, piece):
        out = 20.0 * rates[piece, 0] ** 2
        if flown.regions[a, 1] != 0:  # joint 2 on a stop over this piece
            out = out + 40.0 * rates[piece, 1] ** 2
        return out

    _assert_lost_is_work(energy, flown, power)


FRICTION_1 = {"law": "friction", "friction_moment": 40.0, "static_friction_moment": 60.0}
FRICTION_2 = {"law": "friction", "friction_moment": 30.0, "static_friction_moment": 35.0}


@pytest.mark.parametrize(
    ("second", "seen"),
    [({"contact_damping": 40.0}, "95 switches, 2.2e-8"), (FRICTION_2, "166 switches, 2.6e-9")],
    ids=["friction+dashpot", "two-frictions"],
)
def test_friction_loses_its_work(second, seen):
    """Joint 1 with Coulomb friction (M_c = 40, M_s = 60 N m: it sticks and slips in both
    directions, held by the kernel's constraint while stuck); joint 2 with a contact
    dashpot (40 N m s/rad) or friction too (M_c = 30, M_s = 35 N m: the two joints are
    then stuck together for long spans, each one's holding moment and catching impulse
    taken with the other held). The energy lost over 0.1 s is the work of the frictions,
    ``M_c int |delta_dot| dt`` while slipping, and of the dashpot, to 1e-6 of it (seen
    with 300 kHz samples: ``seen``)."""
    friction = registry.law_named("friction").fields
    laws = (friction, friction if second.get("law") == "friction" else None)
    model = _chain([{**JOINTS[0], **FRICTION_1}, {**JOINTS[1], **second}], laws)
    flown = fly_chain(model, _kicked(model), 0.1, rate=3e5, rtol=1e-11, atol=1e-13)
    p = model.arrays
    modes = np.array([[mode_of(int(r)) for r in row] for row in flown.regions])
    assert set(modes[:, 0]) == {-1, 0, 1}  # stuck, and slipping both ways
    assert all(sum(k == j for _, k, _ in flown.switches) >= 3 for j in (0, 1))
    if laws[1] is not None:
        assert np.sum((modes[:, 0] == 0) & (modes[:, 1] == 0)) > 1000  # stuck together
    energy = np.array([mechanical_energy(y, p) for y in flown.y])
    rates = np.array([[joint_rate(y, p, k) for k in range(2)] for y in flown.y])

    def power(a, piece):
        out = np.zeros(rates[piece].shape[0])
        if modes[a, 0] != 0:
            out = out + 40.0 * np.abs(rates[piece, 0])
        if laws[1] is not None and modes[a, 1] != 0:
            out = out + 30.0 * np.abs(rates[piece, 1])
        if laws[1] is None and flown.regions[a, 1] != 0:
            out = out + 40.0 * rates[piece, 1] ** 2
        return out

    _assert_lost_is_work(energy, flown, power)
