"""Independent SymPy check of the equations of motion ``M(q) q_ddot = f(t, q, q_dot)``.

What is independent of ``slenderflight.dynamics`` / ``slenderflight.assembly``:

* the kinematics ``r_j(x) = R + s_j x e_j + u_j(x) n_j`` are written down here, and the
  kinetic energy density, its derivatives (mass matrix, Coriolis/centrifugal terms), the
  elastic, gravity and joint potentials, the aerodynamic and thrust virtual works and the
  Rayleigh dissipation functions are all differentiated by SymPy from scratch;
* the integrals over the section length are done here by a separate composite
  Gauss-Legendre quadrature of the lambdified SymPy integrands (split at every kink of the
  inputs), not with the package's precomputed modal integrals.

Only the *inputs* are taken from the package: the mode shapes ``phi, phi', phi''`` and
frequencies (``model.modes``) and the distributions ``m(x)``, ``EI(x)``, ``L_alpha(x)``
(``case.sections[j]``). Everything is compared at random states to round-off.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
import sympy as sp

import slenderflight as sf
from slenderflight.dynamics import mass_matrix_and_forces, mechanical_energy
from slenderflight.paper_case import paper_case_dict

SIDE = (-1, 1)  # aft section points backwards from the joint, forward section forwards
GAUSS_POINTS = 24  # per quadrature sub-interval (each one is free of kinks)
N_STATES = 3


# --------------------------------------------------------------------------------------
# Symbolic derivation
# --------------------------------------------------------------------------------------
@functools.cache
def derivation(n0: int, n1: int) -> dict:
    """Lagrangian densities of both sections and the lumped terms, lambdified.

    Returns callables of flat numeric argument lists (see ``_section_args``).
    """
    counts = (n0, n1)
    n_dof = 4 + n0 + n1
    q = sp.symbols(f"q0:{n_dof}", real=True)
    qd = sp.symbols(f"qd0:{n_dof}", real=True)
    x, m, ei, lift = sp.symbols("x m EI L_alpha", real=True)
    g, half_rho_s = sp.symbols("g half_rho_S", real=True)
    big_x, big_y = q[0], q[1]
    xd, yd = qd[0], qd[1]
    r_joint = sp.Matrix([big_x, big_y])

    sections = []
    for j in range(2):
        n = counts[j]
        s = SIDE[j]
        start = 4 + sum(counts[:j])
        eta = q[start : start + n]
        eta_d = qd[start : start + n]
        phi = [sp.Symbol(f"phi_{i}", real=True) for i in range(n)]
        dphi = [sp.Symbol(f"dphi_{i}", real=True) for i in range(n)]
        ddphi = [sp.Symbol(f"ddphi_{i}", real=True) for i in range(n)]
        th, th_d = q[2 + j], qd[2 + j]
        e = sp.Matrix([sp.cos(th), sp.sin(th)])
        nv = sp.Matrix([-sp.sin(th), sp.cos(th)])
        u = sum((p * a for p, a in zip(phi, eta, strict=True)), sp.Integer(0))
        u_x = sum((p * a for p, a in zip(dphi, eta, strict=True)), sp.Integer(0))
        u_xx = sum((p * a for p, a in zip(ddphi, eta, strict=True)), sp.Integer(0))
        u_t = sum((p * a for p, a in zip(phi, eta_d, strict=True)), sp.Integer(0))

        r = r_joint + s * x * e + u * nv
        jac = r.jacobian(q)  # d r / d q_k
        vel = jac * sp.Matrix(qd)  # chain rule: r depends on t only through q
        tau = m * (vel.dot(vel)) / 2  # kinetic energy per unit length

        mass_density = sp.hessian(tau, qd)
        dtau_dqd = [sp.diff(tau, a) for a in qd]
        # d/dt(dT/dqd_k) - dT/dq_k minus the part that multiplies q_ddot
        inertial = [
            sum((sp.diff(dtau_dqd[k], q[i]) * qd[i] for i in range(n_dof)), sp.Integer(0))
            - sp.diff(tau, q[k])
            for k in range(n_dof)
        ]
        pot = ei * u_xx**2 / 2 + g * m * r[1]
        dpot = [sp.diff(pot, a) for a in q]

        big_u = xd * sp.cos(th) + yd * sp.sin(th)
        big_v = -xd * sp.sin(th) + yd * sp.cos(th)
        f_aero = half_rho_s * lift * (big_u**2 * s * u_x - big_u * (big_v + s * x * th_d + u_t))
        q_aero = [f_aero * nv.dot(jac[:, k]) for k in range(n_dof)]

        args = [x, *phi, *dphi, *ddphi, m, ei, lift, *q, *qd, g, half_rho_s]
        out = [*mass_density, *inertial, *dpot, *q_aero, tau, pot, *[m * p**2 for p in phi]]
        sections.append(sp.lambdify(args, out, modules="numpy", cse=True))

        if j == 0:  # thrust at the tail point r_0(L_0) along the deflected tangent + wobble
            t, force, amp, omega = sp.symbols("t F A w", real=True)
            th3 = th + s * u_x + amp * sp.sin(omega * t)
            direction = sp.Matrix([sp.cos(th3), sp.sin(th3)])
            q_thrust = [force * direction.dot(jac[:, k]) for k in range(n_dof)]
            thrust = sp.lambdify(
                [t, force, amp, omega, x, *phi, *dphi, *q], q_thrust, modules="numpy", cse=True
            )

    # joint: dead-band spring, viscous damper (Rayleigh function), zero-lift drag at R
    k_j, h_j, off, c_j, cd = sp.symbols("K h offset c C_D", real=True)
    delta = q[3] - q[2] - off
    v_joint = sp.Piecewise(
        (k_j * (delta - h_j) ** 2 / 2, delta > h_j),
        (k_j * (delta + h_j) ** 2 / 2, delta < -h_j),
        (0, True),
    )
    rayleigh = c_j * (qd[3] - qd[2]) ** 2 / 2
    drag = -half_rho_s * cd * sp.sqrt(xd**2 + yd**2) * sp.Matrix([xd, yd])
    q_lumped = [
        -sp.diff(v_joint, q[k]) - sp.diff(rayleigh, qd[k]) + drag.dot(r_joint.diff(q[k]))
        for k in range(n_dof)
    ]
    lumped_args = [*q, *qd, k_j, h_j, off, c_j, cd, half_rho_s]
    return {
        "n_dof": n_dof,
        "sections": sections,
        "thrust": thrust,
        "lumped": sp.lambdify(lumped_args, q_lumped, modules="numpy"),
        "joint_energy": sp.lambdify(lumped_args, v_joint, modules="numpy"),
    }


# --------------------------------------------------------------------------------------
# Numerical evaluation of the derived equations
# --------------------------------------------------------------------------------------
def _breakpoints(section) -> np.ndarray:
    """Stations where an input (table or finite-element mode) may have a kink."""
    points = [0.0, section.length, *section.lift_slope.x]
    for dist in (section.mass_per_length, section.bending_stiffness):
        if isinstance(dist, sf.case.Table):
            points += list(dist.x)
    if not section.is_uniform:  # finite-element modes: piecewise cubic per element
        points += list(np.linspace(0.0, section.length, section.n_elements + 1))
    points = np.unique(np.clip(points, 0.0, section.length))
    keep = np.concatenate([[True], np.diff(points) > 1e-12 * section.length])
    return points[keep]


@functools.cache
def _gauss(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.polynomial.legendre.leggauss(n)


def quadrature(section) -> tuple[np.ndarray, np.ndarray]:
    """Composite Gauss-Legendre nodes and weights over ``[0, length]``."""
    xg, wg = _gauss(GAUSS_POINTS)
    edges = _breakpoints(section)
    a, b = edges[:-1, None], edges[1:, None]
    nodes = (a + b) / 2 + (b - a) / 2 * xg
    weights = (b - a) / 2 * wg
    return nodes.ravel(), weights.ravel()


class Reference:
    """The SymPy-derived equations of motion of one model, integrated numerically."""

    def __init__(self, model):
        case = model.case
        self.case = case
        self.counts = tuple(s.n_modes for s in case.sections)
        self.der = derivation(*self.counts)
        self.n_dof = self.der["n_dof"]
        aero = case.aerodynamics
        assert aero.atmosphere == "constant"
        rho = aero.density if aero.enabled else 0.0
        self.half_rho_s = 0.5 * rho * aero.reference_area
        self.inputs = []
        for j, section in enumerate(case.sections):
            xq, wq = quadrature(section)
            modes = model.modes[j]
            self.inputs.append(
                (
                    xq,
                    wq,
                    [
                        xq,
                        *modes.shape(xq),
                        *modes.slope(xq),
                        *modes.curvature(xq),
                        section.mass_at(xq),
                        section.stiffness_at(xq),
                        section.lift_slope.evaluate(xq),
                    ],
                )
            )
        tail = np.array([case.sections[0].length])
        self.tail = [tail[0], *model.modes[0].shape(tail)[:, 0], *model.modes[0].slope(tail)[:, 0]]
        self.omega = [np.asarray(m.frequencies, float) for m in model.modes]

    def _integrals(self, q, qd) -> list[np.ndarray]:
        n = self.n_dof
        out = []
        for j in range(2):
            xq, wq, local = self.inputs[j]
            values = self.der["sections"][j](*local, *q, *qd, self.case.gravity, self.half_rho_s)
            values = np.array([np.broadcast_to(v, xq.shape) for v in values], float)
            integ = values @ wq
            nm = self.counts[j]
            out.append(
                {
                    "M": integ[: n * n].reshape(n, n),
                    "h": integ[n * n : n * n + n],
                    "dV": integ[n * n + n : n * n + 2 * n],
                    "Qa": integ[n * n + 2 * n : n * n + 3 * n],
                    "T": integ[n * n + 3 * n],
                    "V": integ[n * n + 3 * n + 1],
                    "modal_mass": integ[n * n + 3 * n + 2 : n * n + 3 * n + 2 + nm],
                }
            )
        return out

    def _lumped_args(self, q, qd) -> list:
        joint = self.case.joint
        return [
            *q,
            *qd,
            joint.stiffness,
            joint.half_width_rad,
            joint.offset_rad,
            joint.damping,
            self.case.aerodynamics.drag_coefficient,
            self.half_rho_s,
        ]

    def mass_and_force(self, t: float, y: np.ndarray, thrust_on: float):
        n = self.n_dof
        q, qd = y[:n], y[n:]
        parts = self._integrals(q, qd)
        mass = parts[0]["M"] + parts[1]["M"]
        force = sum(p["Qa"] - p["h"] - p["dV"] for p in parts)
        force = force + np.array(self.der["lumped"](*self._lumped_args(q, qd)), float)
        for j in range(2):  # modal viscous damping, C = diag(2 zeta Omega_i M_ii)
            zeta = self.case.sections[j].modal_damping_ratio
            start = 4 + sum(self.counts[:j])
            sl = slice(start, start + self.counts[j])
            force[sl] -= 2.0 * zeta * self.omega[j] * parts[j]["modal_mass"] * qd[sl]
        if thrust_on:
            th = self.case.thrust
            q_thrust = self.der["thrust"](
                t,
                th.force * thrust_on,
                math.radians(th.misalignment_amplitude_deg),
                th.misalignment_frequency,
                *self.tail,
                *q,
            )
            force = force + np.array([np.broadcast_to(v, ()) for v in q_thrust], float)
        return mass, force

    def energy(self, y: np.ndarray) -> float:
        n = self.n_dof
        q, qd = y[:n], y[n:]
        parts = self._integrals(q, qd)
        joint = float(self.der["joint_energy"](*self._lumped_args(q, qd)))
        return sum(p["T"] + p["V"] for p in parts) + joint


# --------------------------------------------------------------------------------------
# Cases and states
# --------------------------------------------------------------------------------------
FREEPLAY_DEG = 2.0
OFFSET_DEG = 0.7


def make_case(counts, tabulated=False, **changes):
    d = paper_case_dict(2)
    for j, n in enumerate(counts):
        d["sections"][j]["n_modes"] = n
    d["joint"].update(freeplay_total_deg=FREEPLAY_DEG, offset_deg=OFFSET_DEG)
    if tabulated:  # linear tapers; the EI kink sits on a finite-element node
        length = d["sections"][0]["length"]
        d["sections"][0]["mass_per_length"] = {"x": [0.0, length], "value": [14.0, 6.0]}
        d["sections"][0]["bending_stiffness"] = {
            "x": [0.0, length / 2, length],
            "value": [4.0e5, 3.4e5, 2.2e5],
        }
        d["sections"][1]["mass_per_length"] = {"x": [0.0, length], "value": [38.0, 22.0]}
        d["sections"][1]["bending_stiffness"] = {"x": [0.0, length], "value": [4.5e5, 2.5e5]}
    case = sf.case_from_dict(d)
    return case.with_changes(**changes) if changes else case


MODE_SETS = {
    "modes00": dict(counts=(0, 0)),
    "modes12": dict(counts=(1, 2)),
    "modes22": dict(counts=(2, 2)),
    "tabulated32": dict(counts=(3, 2), tabulated=True),
}


@functools.cache
def model_and_reference(mode_set: str, config: str):
    changes = dict(CONFIGS[config]["changes"])
    case = make_case(**MODE_SETS[mode_set], **changes)
    model = sf.assemble(case)
    return model, Reference(model)


def random_states(case, joint: str, seed: int) -> list[np.ndarray]:
    """Random states with the joint angle in the requested region of the dead band."""
    rng = np.random.default_rng(seed)
    counts = [s.n_modes for s in case.sections]
    n_dof = 4 + sum(counts)
    h = case.joint.half_width_rad
    off = case.joint.offset_rad
    states = []
    for _ in range(N_STATES):
        q = np.zeros(n_dof)
        qd = np.zeros(n_dof)
        q[0], q[1] = rng.normal(0.0, 1e3, 2)
        q[2] = rng.uniform(-1.0, 1.0)
        if joint == "above":
            delta = h + rng.uniform(0.05, 0.5)
        elif joint == "below":
            delta = -h - rng.uniform(0.05, 0.5)
        elif joint == "inside":
            delta = rng.uniform(-0.9, 0.9) * h
        else:  # "any": theta_1 independent of theta_0
            delta = rng.uniform(-1.0, 1.0) - q[2] - off
        q[3] = q[2] + off + delta
        q[4:] = rng.normal(0.0, 1e-2, n_dof - 4)
        qd[0] = 300.0 * (1.0 + 0.2 * rng.normal())
        qd[1] = rng.normal(0.0, 100.0)
        qd[2:4] = rng.normal(0.0, 1.0, 2)
        qd[4:] = rng.normal(0.0, 0.5, n_dof - 4)
        states.append(np.concatenate([q, qd]))
    return states


# config: case changes, joint region, thrust on/off, time
CONFIGS = {
    "inertia_gravity": dict(
        changes={"aerodynamics.enabled": False}, joint="inside", thrust=0.0, t=0.0
    ),
    "no_gravity_no_aero": dict(
        changes={"aerodynamics.enabled": False, "gravity": 0.0},
        joint="inside",
        thrust=0.0,
        t=0.0,
    ),
    "aero": dict(changes={}, joint="inside", thrust=0.0, t=0.0),
    "aero_drag": dict(
        changes={"aerodynamics.drag_coefficient": 0.35}, joint="inside", thrust=0.0, t=0.0
    ),
    "joint_above": dict(changes={"aerodynamics.enabled": False}, joint="above", thrust=0.0, t=0.0),
    "joint_below": dict(changes={"aerodynamics.enabled": False}, joint="below", thrust=0.0, t=0.0),
    "damping": dict(
        changes={
            "aerodynamics.enabled": False,
            "joint.damping": 2.0e3,
            "sections.0.modal_damping_ratio": 0.05,
            "sections.1.modal_damping_ratio": 0.08,
        },
        joint="inside",
        thrust=0.0,
        t=0.0,
    ),
    "thrust": dict(
        changes={
            "aerodynamics.enabled": False,
            "thrust.misalignment_amplitude_deg": 1.5,
            "thrust.misalignment_frequency": 7.0,
        },
        joint="inside",
        thrust=1.0,
        t=0.37,
    ),
    "thrust_off": dict(
        changes={
            "aerodynamics.enabled": False,
            "thrust.misalignment_amplitude_deg": 1.5,
            "thrust.misalignment_frequency": 7.0,
        },
        joint="inside",
        thrust=0.0,
        t=0.37,
    ),
    "everything": dict(
        changes={
            "aerodynamics.drag_coefficient": 0.35,
            "joint.damping": 2.0e3,
            "sections.0.modal_damping_ratio": 0.05,
            "sections.1.modal_damping_ratio": 0.08,
            "thrust.misalignment_amplitude_deg": -2.0,
            "thrust.misalignment_frequency": 3.0,
        },
        joint="any",
        thrust=1.0,
        t=1.9,
    ),
}

M_TOL = 1e-12
F_TOL = 1e-11
E_TOL = 1e-12


def _rel_err(a, b) -> float:
    scale = max(np.linalg.norm(b), 1e-300)
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / scale)


# --------------------------------------------------------------------------------------
# Tests
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("mode_set", list(MODE_SETS))
def test_mass_matrix(mode_set):
    """M(q) equals the SymPy Hessian of the kinetic energy in q_dot, integrated by Gauss.

    Random pitch angles, modal displacements and velocities; relative Frobenius error.
    Independent: M comes from differentiating T = 1/2 int m |dr/dt|^2 symbolically.
    """
    model, ref = model_and_reference(mode_set, "everything")
    for seed in range(4):
        for y in random_states(model.case, "any", seed):
            mass, _ = mass_matrix_and_forces(0.0, y, 0.0, model.arrays)
            mass_ref, _ = ref.mass_and_force(0.0, y, 0.0)
            assert mass.shape == mass_ref.shape
            assert _rel_err(mass, mass_ref) < M_TOL, (mass, mass_ref)


@pytest.mark.parametrize("config", list(CONFIGS))
@pytest.mark.parametrize("mode_set", list(MODE_SETS))
def test_force_vector(mode_set, config):
    """f = Q - h - dV/dq equals the SymPy Lagrange equations at random states.

    Each configuration switches on a subset of the physics (gravity, linear strip
    aerodynamics, zero-lift drag, the dead-band joint above / inside / below its band,
    joint and modal damping, thrust with misalignment, thrust off) so that no term hides
    behind a larger one. Independent: inertial terms from SymPy differentiation of T, forces
    from SymPy virtual work / potentials / Rayleigh functions, integrals by Gauss quadrature.
    """
    cfg = CONFIGS[config]
    model, ref = model_and_reference(mode_set, config)
    for seed in range(2):
        for y in random_states(model.case, cfg["joint"], 100 + seed):
            _, force = mass_matrix_and_forces(cfg["t"], y, cfg["thrust"], model.arrays)
            _, force_ref = ref.mass_and_force(cfg["t"], y, cfg["thrust"])
            err = np.max(np.abs(force - force_ref)) / np.max(np.abs(force_ref))
            assert err < F_TOL, (config, force, force_ref)


@pytest.mark.parametrize("mode_set", list(MODE_SETS))
@pytest.mark.parametrize("joint", ["above", "inside", "below"])
def test_mechanical_energy(mode_set, joint):
    """mechanical_energy equals T + V_elastic + V_gravity + V_joint derived here.

    Independent: T and V are the SymPy integrands above, integrated by Gauss quadrature,
    with the joint potential written as a SymPy Piecewise over the three regions. Besides the
    full energy (dominated by the kinetic part), the potential is checked on its own at rest
    near Y = 0, and without gravity (elastic + joint only), so no part hides behind another.
    """
    for config in ("everything", "no_gravity_no_aero"):
        model, ref = model_and_reference(mode_set, config)
        for y in random_states(model.case, joint, 7):
            energy = mechanical_energy(y, model.arrays)
            energy_ref = ref.energy(y)
            assert abs(energy - energy_ref) <= E_TOL * abs(energy_ref), (energy, energy_ref)
            y_static = y.copy()
            y_static[1] = 0.25
            y_static[ref.n_dof :] = 0.0
            pot, pot_ref = mechanical_energy(y_static, model.arrays), ref.energy(y_static)
            assert abs(pot - pot_ref) <= E_TOL * max(abs(pot_ref), 1e-3), (pot, pot_ref)
