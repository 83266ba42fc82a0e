"""Checks of the N-section SymPy reference (``chain_reference.py``) itself.

* N = 2 is exactly today's model: the reference's ``M`` and ``f`` agree with
  ``slenderflight.dynamics.mass_matrix_and_forces`` at random states (gravity on, vacuum, the
  joint inside its dead band and on either stop, follower thrust on and off), 0 and 2 modes
  per section: uniform sections with the package's closed-form mode shapes and with the
  reference's own, and tapered (tabulated) sections with the package's finite-element modes.
* N = 3, rigid sections, freeplay joints, vacuum, no gravity: the reference's energy is
  conserved along a fixed-step RK4 integration of its own equations through joint contacts.
* N = 3, flexible, joints inside the dead band, no gravity: the linear momentum's rate
  ``dp/dt = d/dt (M[:2] q_dot)`` is zero, and equals the thrust vector with a follower thrust.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from chain_reference import (
    ChainJoint,
    ChainSection,
    chain_equations,
    kink_fraction,
    rk4_step,
    stop_gaps,
    uniform_cantilever_modes,
)

import slenderflight as sf
from slenderflight.dynamics import mass_matrix_and_forces

from conftest import case_dict

pytestmark = pytest.mark.numerics

FREEPLAY_DEG = 2.0
OFFSET_DEG = 0.7
TOL = 1e-9


# --------------------------------------------------------------------------------------
# N = 2 against the package
# --------------------------------------------------------------------------------------
TAPERS = (  # tabulated sections (finite-element modes): linear tapers, an EI kink at L/2
    {"mass_per_length": [14.0, 6.0], "bending_stiffness": [4.0e5, 3.4e5, 2.2e5]},
    {"mass_per_length": [38.0, 22.0], "bending_stiffness": [4.5e5, 2.5e5]},
)


@functools.cache
def two_section(n_modes: int, variant: str, thrust: bool):
    """The package's model (paper sections, vacuum, gravity on) and the reference.

    ``variant``: ``"package_modes"`` (uniform sections, the reference given the package's
    closed-form modes), ``"own_modes"`` (uniform sections, the reference's own modes) or
    ``"tabulated"`` (tapered sections as tables, the reference given the package's
    finite-element modes and ``m(x)``, ``EI(x)`` as callables)."""
    d = case_dict(
        n_modes,
        aerodynamics={"enabled": False},
        joint={"freeplay_total_deg": FREEPLAY_DEG, "offset_deg": OFFSET_DEG},
    )
    if variant == "tabulated":
        for section, taper in zip(d["sections"], TAPERS, strict=True):
            for name, values in taper.items():
                x = np.linspace(0.0, section["length"], len(values)).tolist()
                section[name] = {"x": x, "value": values}
    model = sf.assemble(sf.case_from_dict(d))
    case = model.case
    sections = []
    for j, s in enumerate(case.sections):
        kinks = [] if s.is_uniform else np.linspace(0.0, s.length, s.n_elements + 1)
        sections.append(
            ChainSection(
                s.length,
                s.mass_at,
                s.stiffness_at,
                n_modes=n_modes,
                modes=None if variant == "own_modes" else model.modes[j],
                breakpoints=tuple(kinks),
            )
        )
    joints = [ChainJoint(case.joint.stiffness, case.joint.half_width_rad, case.joint.offset_rad)]
    force = case.thrust.force if thrust else 0.0
    return model, chain_equations(sections, joints, case.gravity, thrust=force)


def random_states(ref, joint: str, seed: int, count: int = 3):
    """States with the joint inside its dead band or on a stop."""
    rng = np.random.default_rng(seed)
    h = ref.joints[0].half_width
    off = ref.joints[0].offset
    n = ref.n_dof
    for _ in range(count):
        q = np.zeros(n)
        qd = np.zeros(n)
        q[:2] = rng.normal(0.0, 1e3, 2)
        q[2] = rng.uniform(-1.0, 1.0)
        delta = {
            "inside": rng.uniform(-0.9, 0.9) * h,
            "above": h + rng.uniform(0.05, 0.5),
            "below": -h - rng.uniform(0.05, 0.5),
        }[joint]
        q[3] = q[2] + off + delta
        q[4:] = rng.normal(0.0, 1e-2, n - 4)
        qd[0] = 300.0 * (1.0 + 0.2 * rng.normal())
        qd[1] = rng.normal(0.0, 100.0)
        qd[2:4] = rng.normal(0.0, 1.0, 2)
        qd[4:] = rng.normal(0.0, 0.5, n - 4)
        yield q, qd


def _package(model, q, qd, thrust_on):
    mass, f = mass_matrix_and_forces(0.37, np.concatenate([q, qd]), thrust_on, model.arrays)
    low = np.tril(mass)
    return low + np.tril(low, -1).T, f


def _rel(a, b) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


@pytest.mark.parametrize("thrust", [False, True], ids=["coast", "thrust"])
@pytest.mark.parametrize("variant", ["package_modes", "own_modes", "tabulated"])
@pytest.mark.parametrize("n_modes", [0, 2])
def test_two_sections_match_package(n_modes, variant, thrust):
    """M and f of the reference equal the package's for N = 2 (1e-9 relative, max norm;
    1e-15 seen), the joint inside its dead band and on either stop."""
    model, ref = two_section(n_modes, variant, thrust)
    assert ref.n_dof == model.layout.n_dof
    worst_m = worst_f = 0.0
    for joint in ("inside", "above", "below"):
        for q, qd in random_states(ref, joint, seed=11):
            d = ref.joint_deflections(q)[0]
            assert (abs(d) > ref.joints[0].half_width) == (joint != "inside")
            mass, f = _package(model, q, qd, 1.0 if thrust else 0.0)
            mass_ref, f_ref = ref.mass_and_force(q, qd)
            worst_m = max(worst_m, _rel(mass_ref, mass))
            worst_f = max(worst_f, _rel(f_ref, f))
    assert worst_m < TOL and worst_f < TOL, (worst_m, worst_f)


@pytest.mark.parametrize("n_modes", [2, 4])
def test_own_modes_match_package(n_modes):
    """The reference's closed-form cantilever modes equal the package's uniform ones."""
    model, _ = two_section(2, "own_modes", False)
    length = model.case.sections[0].length
    own = uniform_cantilever_modes(length, n_modes)
    pkg = sf.modes.uniform_cantilever_modes(length, 10.0, 3.33e5, n_modes)
    x = np.linspace(0.0, length, 41)
    for name in ("shape", "slope", "curvature"):
        a, b = getattr(own, name)(x), getattr(pkg, name)(x)
        assert np.max(np.abs(a - b)) <= 1e-11 * np.max(np.abs(b)), name


# --------------------------------------------------------------------------------------
# N = 3 self-consistency
# --------------------------------------------------------------------------------------
RIGID3 = [
    ChainSection(1.0, 3.0),
    ChainSection(1.2, 2.0),
    ChainSection(0.8, 1.5),
]
FREEPLAY3 = [ChainJoint(200.0, 0.02, 0.01), ChainJoint(300.0, 0.015, -0.005)]


def rk4(ref, y, dt, steps):
    """Fixed-step RK4 whose steps are split where a joint reaches or leaves a stop (located
    by the Illinois method to 1e-12 of a step), so that no step straddles a kink of the
    joint law and the method keeps its fourth order."""
    out = [y]
    for _ in range(steps):
        left = dt
        while left > 0.0:
            new = rk4_step(ref, y, left)
            g0, g1 = stop_gaps(ref, y), stop_gaps(ref, new)
            crossed = np.nonzero(np.sign(g0) != np.sign(g1))[0]
            if crossed.size == 0:
                y, left = new, 0.0
                continue
            k = crossed[0] if crossed.size == 1 else crossed[np.argmin(g0[crossed])]
            b = kink_fraction(ref, y, left, k, g0[k], g1[k], 1e-12)
            y, left = rk4_step(ref, y, b * left), (1.0 - b) * left  # just past the kink
        out.append(y)
    return np.array(out)


def test_energy_conserved_rigid_three_sections():
    """RK4 of the reference's own equations: N = 3 rigid sections rattling in their freeplay
    joints in vacuum without gravity keep their energy (relative drift < 1e-8; 3e-10 seen).

    The steps are split at the stops, where the force has a kink; without that RK4 drops
    to about second order there and the drift is 1.6e-6 at this step. An error of 10 % in the
    velocity terms gives 6e-3."""
    ref = chain_equations(RIGID3, FREEPLAY3, gravity=0.0)
    n = ref.n_dof
    y0 = np.zeros(2 * n)
    y0[2:5] = [0.1, 0.11, 0.09]
    y0[n : n + 5] = [1.0, -0.5, 0.8, -0.6, 1.1]  # the rotations carry most of T
    traj = rk4(ref, y0, dt=5e-4, steps=800)
    energy = np.array([ref.energy(y[:n], y[n:]) for y in traj])
    deltas = np.array([ref.joint_deflections(y[:n]) for y in traj])
    half = np.array([j.half_width for j in FREEPLAY3])
    # both joints hit a stop, and at least twice (contacts and the slack in between)
    on_stop = np.abs(deltas) > half
    assert on_stop.any(axis=0).all() and (~on_stop).any(axis=0).all()
    assert (np.abs(np.diff(on_stop.astype(int), axis=0)).sum(axis=0) >= 2).all()
    drift = np.max(np.abs(energy - energy[0])) / energy[0]
    assert drift < 1e-8, drift


def _momentum_rate(ref, q, qd, eps=1e-6):
    """``dp/dt = (dM[:2]/dq . q_dot) q_dot + M[:2] q_ddot`` with the derivative along
    ``q_dot`` by central differences."""
    mass, f = ref.mass_and_force(q, qd)
    qdd = np.linalg.solve(mass, f)
    dm = (ref.mass(q + eps * qd)[:2] - ref.mass(q - eps * qd)[:2]) / (2 * eps)
    return dm @ qd + mass[:2] @ qdd, f[:2]


@pytest.mark.parametrize("thrust", [0.0, 500.0])
def test_momentum_rate_three_sections(thrust):
    """N = 3 with one mode per section, joints far inside the dead band, no gravity: the
    linear momentum's rate is zero (no external load) or the thrust vector, although ``f``'s
    X, Y rows (centripetal and Coriolis terms) are not."""
    sections = [
        ChainSection(1.0, 3.0, 2.0e3, n_modes=1),
        ChainSection(1.2, 2.0, 3.0e3, n_modes=1),
        ChainSection(0.8, 1.5, 1.0e3, n_modes=1),
    ]
    joints = [ChainJoint(1e4, 1.0), ChainJoint(1e4, 1.0)]
    ref = chain_equations(sections, joints, gravity=0.0, thrust=thrust)
    rng = np.random.default_rng(5)
    n = ref.n_dof
    largest_f = worst = 0.0
    for _ in range(4):
        q = np.zeros(n)
        q[:2] = rng.normal(0.0, 10.0, 2)
        q[2:5] = rng.uniform(-0.2, 0.2) + rng.uniform(-0.1, 0.1, 3)
        q[5:] = rng.normal(0.0, 1e-2, 3)
        qd = rng.normal(0.0, 4.0, n)
        assert np.all(np.abs(ref.joint_deflections(q)) < 0.5)
        assert np.all(ref.joint_forces(q) == 0.0)
        rate, f_r = _momentum_rate(ref, q, qd)
        tip = q[2] - ref.tip_dphi[0] * q[5]  # tangent angle at the tail (s_1 = -1)
        expected = thrust * np.array([np.cos(tip), np.sin(tip)])
        largest_f = max(largest_f, np.max(np.abs(f_r - expected)))
        worst = max(worst, np.max(np.abs(rate - expected)) / (np.max(np.abs(f_r)) + thrust))
    assert largest_f > 10.0  # the centripetal and Coriolis terms in f's X, Y rows are not small
    assert worst < 1e-8, worst
