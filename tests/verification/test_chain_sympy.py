"""The chain's equations of motion against an independent SymPy derivation.

Reference: ``chain_reference.py`` (docs/design/chains.md §2.3), the Lagrangian of N
Euler-Bernoulli sections differentiated by SymPy from the material points' positions
``r_j(x) = P_j + s_j x e_j + u_j(x) n_j`` with ``P_1 = P_2 = R`` and ``P_j = P_{j-1} +
w_{j-1}``, its integrals a Gauss quadrature of its own; nothing from the package but the mode
shapes of the tapered variant and of the sections that carry the next one at their tip
(``modes.tip_loaded_modes``, checked in ``test_tip_loaded_modes.py``); the reference's own
closed-form cantilever modes otherwise.
Its self-check is ``test_chain_reference_selfcheck.py``.

The package's chain is assembled with ``assemble_chain`` (the case schema holds two
sections; the chain schema comes with per-joint events). Checked at random states, vacuum,
gravity on, each joint inside its dead band or on either stop, thrust on and off:

* ``M`` and ``f`` of ``mass_matrix_and_forces`` to 1e-9 relative (max norm);
* the mechanical energy to 1e-9 relative;
* ``rhs`` with a joint held (the fold with the inner section's tip slopes) against the
  reference's equations with the constraint ``c_k . q_ddot = 0`` by a Lagrange multiplier.

N = 1, 3 and 4, rigid and with 1 and 2 modes per section.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from chain_reference import ChainJoint, ChainSection, chain_equations

import slenderflight as sf
from slenderflight.assembly import assemble_chain, joint_direction
from slenderflight.case import Section
from slenderflight.dynamics import mass_matrix_and_forces, mechanical_energy, rhs
from slenderflight.joints import registry
from slenderflight.joints.law import compose

from conftest import case_dict

pytestmark = pytest.mark.numerics

TOL = 1e-9
#: (length, mass per length, EI) of the sections, tail to nose
SECTIONS = [(1.3, 9.0, 3.0e5), (0.9, 6.0, 2.0e5), (1.1, 4.0, 1.5e5), (0.7, 3.0, 1.0e5)]
#: (stiffness, total freeplay [deg], offset [deg]) of the joints
JOINTS = [(6.0e4, 2.0, 0.7), (4.0e4, 1.5, -0.4), (5.0e4, 1.0, 0.3)]


@functools.cache
def chain(n_sec: int, n_modes: int, tapered: bool = False, thrust: bool = True):
    """The package's chain of the first ``n_sec`` sections and the reference (with the
    case's follower thrust, 30 kN, or without)."""
    d = case_dict(n_modes, aerodynamics={"enabled": False})
    case = sf.case_from_dict(d)
    sections = []
    for j, (length, m, ei) in enumerate(SECTIONS[:n_sec]):
        mass, stiff = m, ei
        if tapered:  # tables: the package's finite-element modes, given to the reference
            mass = {"x": [0.0, length], "value": [m, 0.6 * m]}
            stiff = {"x": [0.0, 0.5 * length, length], "value": [ei, 0.8 * ei, 0.5 * ei]}
        sections.append(
            Section.model_validate(
                {
                    "name": f"s{j}",
                    "length": length,
                    "mass_per_length": mass,
                    "bending_stiffness": stiff,
                    "n_modes": n_modes,
                    "lift_slope": {"x": [0.0, length], "value": [0.0, 0.0]},
                }
            )
        )
    law = registry.law_named("freeplay").fields
    joints = [
        law(stiffness=k, freeplay_total_deg=fp, offset_deg=off)
        for k, fp, off in JOINTS[: n_sec - 1]
    ]
    model = assemble_chain(case, tuple(sections), tuple(joints))
    ref_sections = [
        ChainSection(
            s.length,
            s.mass_at,
            s.stiffness_at,
            n_modes=n_modes,
            modes=model.modes[j] if tapered or 1 <= j < n_sec - 1 else None,
            breakpoints=() if s.is_uniform else tuple(np.linspace(0, s.length, s.n_elements + 1)),
        )
        for j, s in enumerate(sections)
    ]
    ref_joints = [ChainJoint(j.stiffness, j.half_width_rad, j.offset_rad) for j in joints]
    force = case.thrust.force if thrust else 0.0
    assert not thrust or force > 0.0
    return model, chain_equations(ref_sections, ref_joints, case.gravity, thrust=force)


def states(ref, n_sec: int, seed: int, count: int = 4):
    """Random states, each joint inside its band, above or below it (by turns)."""
    rng = np.random.default_rng(seed)
    n = ref.n_dof
    for c in range(count):
        q = np.zeros(n)
        q[:2] = rng.normal(0.0, 1e2, 2)
        q[2 : 2 + n_sec] = rng.uniform(-0.6, 0.6) + rng.normal(0.0, 0.02, n_sec)
        q[2 + n_sec :] = rng.normal(0.0, 3e-3, n - 2 - n_sec)
        for k, joint in enumerate(ref.joints):
            where = (c + k) % 3
            h = joint.half_width
            target = (0.5 * h, h + 0.004, -h - 0.004)[where] * rng.uniform(0.5, 1.0)
            q[3 + k] += target - ref.joint_deflections(q)[k]
        qd = rng.normal(0.0, 1.0, n)
        qd[:2] = (250.0, 40.0) + rng.normal(0.0, 10.0, 2)
        yield q, qd


def _rel(a, b) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


CONFIGS = [(1, 0), (1, 2), (3, 0), (3, 1), (3, 2), (4, 1)]


@pytest.mark.parametrize("thrust", [0.0, 1.0], ids=["coast", "thrust"])
@pytest.mark.parametrize(("n_sec", "n_modes"), CONFIGS)
def test_mass_force_and_energy_match_the_sympy_chain(n_sec, n_modes, thrust):
    """``M``, ``f`` and the energy of N sections equal the SymPy chain's (1e-9)."""
    model, ref = chain(n_sec, n_modes, thrust=bool(thrust))
    assert ref.n_dof == model.layout.n_dof
    worst = [0.0, 0.0, 0.0]
    for q, qd in states(ref, n_sec, seed=10 * n_sec + n_modes):
        y = np.concatenate([q, qd])
        mass, f = mass_matrix_and_forces(0.25, y, thrust, model.arrays)
        mass_ref, f_ref = ref.mass_and_force(q, qd)
        worst[0] = max(worst[0], _rel(mass, mass_ref))
        worst[1] = max(worst[1], _rel(f, f_ref))
        e_ref = ref.energy(q, qd)
        worst[2] = max(worst[2], abs(mechanical_energy(y, model.arrays) - e_ref) / abs(e_ref))
    assert max(worst) < TOL, worst


def test_tapered_sections_match_the_sympy_chain():
    """Three tapered (tabulated) sections with 2 finite-element modes each: ``M`` and ``f``
    equal the reference's given the same mode shapes and distributions (1e-9)."""
    model, ref = chain(3, 2, tapered=True)
    for q, qd in states(ref, 3, seed=5):
        mass, f = mass_matrix_and_forces(0.25, np.concatenate([q, qd]), 1.0, model.arrays)
        mass_ref, f_ref = ref.mass_and_force(q, qd)
        assert _rel(mass, mass_ref) < TOL and _rel(f, f_ref) < TOL


@pytest.mark.parametrize("held", [(0,), (1,), (0, 1), (1, 2), (0, 1, 2)])
def test_held_joints_fold_as_the_constrained_reference(held):
    """Joints held by their law (friction stuck; here the rigid law's ``held`` in the
    kernel's fold) give the accelerations of the reference with the constraints
    ``c_k . q_ddot = 0`` imposed by Lagrange multipliers:
    ``[[M, C'], [C, 0]] [q_ddot, lambda] = [f, 0]`` (rows C of the held joints). Four
    sections with 1 mode each, so that joints 2 and 3 carry the tip slopes."""
    model, ref = chain(4, 1, thrust=False)
    held = tuple(k for k in held if k < 3)
    # the rigid law holds its joint; its moment is zero, as the constraint's reference has
    # the freeplay law's: compare at states inside every band (no joint moment)
    kinds = model.arrays.joint_kinds.copy()
    kinds[list(held)] = registry.HELD
    arrays = model.arrays._replace(joint_kinds=kinds)
    for q, qd in states(ref, 4, seed=3, count=3):
        for k in range(3):
            q[3 + k] += 0.2 * ref.joints[k].half_width - ref.joint_deflections(q)[k]
        c = np.array([joint_direction(arrays, k) for k in held])
        assert np.allclose(c, ref.joint_gradients(q)[list(held)], rtol=0, atol=1e-12)
        qd = qd - np.linalg.lstsq(c, c @ qd, rcond=None)[0]  # the held joints at rest
        y = np.concatenate([q, qd])
        got = rhs(0.25, y, 0.0, arrays, compose(0, 0))[ref.n_dof :]
        mass, f = ref.mass_and_force(q, qd)
        n = ref.n_dof
        big = np.zeros((n + len(held), n + len(held)))
        big[:n, :n], big[:n, n:], big[n:, :n] = mass, c.T, c
        want = np.linalg.solve(big, np.concatenate([f, np.zeros(len(held))]))[:n]
        assert _rel(got, want) < TOL, (held, _rel(got, want))
        assert np.max(np.abs(c @ got)) <= 1e-9 * np.max(np.abs(got))


def test_two_sections_are_the_case_model():
    """``assemble_chain`` of the case's own two sections and joint is ``assemble``."""
    case = sf.case_from_dict(case_dict(2))
    a = sf.assemble(case).arrays
    b = assemble_chain(case, tuple(case.sections), (case.joint,)).arrays
    for name, value in a._asdict().items():
        other = getattr(b, name)
        if isinstance(value, np.ndarray):
            assert np.array_equal(value, other), name
        else:
            assert value == other or (math.isnan(value) and math.isnan(other)), name
