"""Independent SymPy reference of the planar equations of motion of a chain of N sections.

The chain (``docs/design/chains.md`` sections 2.1-2.4): N slender Euler-Bernoulli beam
sections, numbered 1..N from the tail to the nose, joined by N - 1 rotational joints (joint
k joins sections k and k + 1), with the state

    q = (X, Y, theta_1..theta_N, eta_1..eta_N)

(``eta_j`` the ``n_j`` modal coordinates of section j, blocks in section order). The reference
point ``R = (X, Y)`` is joint 1 (for N = 1 the nose). Section 1 is clamped at its forward end
(``s_1 = -1``, x runs aft), every other section at its aft end (``s_j = +1``). With
``e_j = (cos th_j, sin th_j)``, ``n_j = (-sin th_j, cos th_j)`` and ``u_j(x) = phi_j(x).eta_j``:

* clamp points ``P_1 = P_2 = R``; ``P_j = P_{j-1} + w_{j-1}`` for ``j >= 3``, with the tip
  vector ``w_i = s_i L_i e_i + u_i(L_i) n_i``;
* material points ``r_j(x) = P_j + s_j x e_j + u_j(x) n_j``;
* joint deflections ``delta_1 = theta_2 - theta_1 - offset_1`` and, for ``k >= 2`` (the tip
  of section k carries section k + 1), ``delta_k = theta_{k+1} - (theta_k + s_k phi_k'(L_k).
  eta_k) - offset_k``.

What is derived here, from scratch, by SymPy differentiation of the Lagrangian:

* the kinetic energy density ``tau_j = m_j(x) |dr_j/dt|^2 / 2`` (``dr/dt = (dr/dq) q_dot``),
  its Hessian in ``q_dot`` (the mass matrix density) and the velocity terms
  ``(d^2 tau / dq_dot dq) q_dot - d tau / dq``;
* the potential density ``EI u''^2 / 2 + g m r_y`` and its gradient;
* the joint deflections ``delta_k(q)`` and their gradients ``c_k = d delta_k / dq``; the joint
  law (a freeplay spring: zero inside ``|delta| <= h_k``, ``K_k (|delta| - h_k)^2 / 2``
  outside) is evaluated numerically and enters as the generalised force ``-M_k c_k``;
* optionally a follower thrust ``F`` at the tail of section 1 (``x = L_1``) along its
  deflected forward tangent (angle ``theta_1 + s_1 u_1'(L_1)``), as the virtual work
  ``F d . dr_1(L_1)/dq``.

Then ``M(q) = sum_j int d^2 tau_j / dq_dot^2 dx`` and
``f = -(d^2 T/dq_dot dq) q_dot + dT/dq - dV/dq + Q_joints + Q_thrust``, so that
``M(q) q_ddot = f``. No aerodynamics, no damping.

What is independent of the package: everything above, the closed-form cantilever modes of
:func:`uniform_cantilever_modes`, and the integrals over each section's length, which are a
composite Gauss-Legendre quadrature of the lambdified SymPy integrands (not the package's
modal integrals). Nothing from ``slenderflight`` is imported. Mode shapes may be passed in
(any object with ``shape``, ``slope`` and ``curvature`` methods of ``x`` returning arrays
``(n_modes, len(x))``, such as the package's ``SectionModes``) so that the reference can be
compared with a model built on other (e.g. finite-element) modes.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

GAUSS_POINTS = 24  # per quadrature sub-interval
INTERVALS = 4  # default sub-intervals per section (between any given breakpoints)

#: Roots beta*L of ``1 + cos(bL) cosh(bL) = 0`` (clamped-free beam).
CANTILEVER_BETA_L = (
    1.8751040687119611,
    4.694091132974175,
    7.854757438237611,
    10.995540734875467,
    14.137168391046471,
    17.278759532088237,
)


# --------------------------------------------------------------------------------------
# Inputs
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Modes:
    """Mode shapes of one section as callables of ``x`` (distance from its clamp).

    ``shape``, ``slope``, ``curvature``: ``f(x) -> array (n_modes, len(x))`` of phi, phi',
    phi''.
    """

    shape: Callable[[np.ndarray], np.ndarray]
    slope: Callable[[np.ndarray], np.ndarray]
    curvature: Callable[[np.ndarray], np.ndarray]
    n_modes: int


def _beta_l(n: int) -> np.ndarray:
    """The first ``n`` roots; beyond the table, Newton's method on ``cos a + 1/cosh a``
    from ``(k - 1/2) pi``."""
    roots = list(CANTILEVER_BETA_L[:n])
    for k in range(len(roots) + 1, n + 1):
        a = (k - 0.5) * math.pi
        for _ in range(20):
            a -= (math.cos(a) + 1.0 / math.cosh(a)) / (-math.sin(a) - math.tanh(a) / math.cosh(a))
        roots.append(a)
    return np.array(roots)


def uniform_cantilever_modes(length: float, n: int) -> Modes:
    """Clamped-free modes of a uniform beam, ``phi_i(L) = 1``.

    ``phi(x) = cosh bx - cos bx - k (sinh bx - sin bx)``, ``k = (cosh bL + cos bL) / (sinh bL
    + sin bL)``, evaluated as ``[(1 - k) e^z + (1 + k) e^-z] / 2 - cos z + k sin z``
    (``z = b x``) with ``1 - k`` formed without cancellation.
    """
    beta_l = _beta_l(n)

    def evaluate(x, derivative: int) -> np.ndarray:
        x = np.atleast_1d(np.asarray(x, float))
        out = np.empty((n, x.size))
        for i, a in enumerate(beta_l):
            b = a / length
            den = math.sinh(a) + math.sin(a)
            k = (math.cosh(a) + math.cos(a)) / den
            one_minus_k = (math.sin(a) - math.cos(a) - math.exp(-a)) / den

            def raw(z, d, k=k, one_minus_k=one_minus_k):
                hyper = 0.5 * (one_minus_k * np.exp(z) + (-1.0) ** d * (1.0 + k) * np.exp(-z))
                trig = (
                    -np.cos(z) + k * np.sin(z),
                    np.sin(z) + k * np.cos(z),
                    np.cos(z) - k * np.sin(z),
                )[d]
                return hyper + trig

            out[i] = raw(b * x, derivative) * b**derivative / raw(np.array([a]), 0)[0]
        return out

    return Modes(
        shape=lambda x: evaluate(x, 0),
        slope=lambda x: evaluate(x, 1),
        curvature=lambda x: evaluate(x, 2),
        n_modes=n,
    )


Distribution = float | Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class ChainSection:
    """One section: length, ``m(x)`` [kg/m], ``EI(x)`` [N m^2] (constants or callables of
    the distance ``x`` from the clamp), and either ``n_modes`` (uniform closed-form cantilever
    modes) or ``modes`` (any object with ``shape``/``slope``/``curvature`` methods).
    ``breakpoints``: stations where an input has a kink (the quadrature is split there)."""

    length: float
    mass_per_length: Distribution
    bending_stiffness: Distribution = 0.0
    n_modes: int = 0
    modes: object | None = None
    breakpoints: Sequence[float] = field(default_factory=tuple)

    def mode_set(self):
        if self.modes is not None:
            return self.modes
        return uniform_cantilever_modes(self.length, self.n_modes)


@dataclass(frozen=True)
class ChainJoint:
    """Freeplay joint: zero moment inside ``|delta| <= half_width`` [rad], stiffness
    ``stiffness`` [N m/rad] beyond; ``delta`` measured from ``offset`` [rad]."""

    stiffness: float
    half_width: float = 0.0
    offset: float = 0.0


def _modal_count(modes, length: float) -> int:
    return int(np.atleast_2d(modes.shape(np.array([length]))).shape[0])


def _at(dist: Distribution, x: np.ndarray) -> np.ndarray:
    value = dist(x) if callable(dist) else dist
    return np.broadcast_to(np.asarray(value, float), x.shape)


# --------------------------------------------------------------------------------------
# Symbolic derivation
# --------------------------------------------------------------------------------------
def side(j: int) -> int:
    """``s_j`` of section ``j`` (0-based): -1 for the tail section, +1 for the others."""
    return -1 if j == 0 else 1


@functools.cache
def derivation(counts: tuple[int, ...]) -> dict:
    """The Lagrangian terms of a chain with ``counts[j]`` modes in section ``j``, lambdified.

    Per section ``j`` a callable of
    ``(x, phi_j, dphi_j, ddphi_j, m, EI, lengths, tip_phi, q, q_dot, g)`` (flattened; ``tip_phi``
    the ``phi_i(L_i)`` of every section) returning ``[M density (n*n), velocity terms (n),
    dV density (n), tau, V density]``; the joint deflections and their gradients; the thrust's
    generalised force.
    """
    n_sec = len(counts)
    n_dof = 2 + n_sec + sum(counts)
    q = sp.symbols(f"q0:{n_dof}", real=True)
    qd = sp.symbols(f"qd0:{n_dof}", real=True)
    x, m, ei, g, force = sp.symbols("x m EI g F", real=True)
    lengths = sp.symbols(f"L0:{n_sec}", positive=True)
    tip_phi = [sp.symbols(f"phiL{j}_0:{counts[j]}", real=True) for j in range(n_sec)]
    tip_dphi = [sp.symbols(f"dphiL{j}_0:{counts[j]}", real=True) for j in range(n_sec)]
    offsets = sp.symbols(f"off0:{max(n_sec - 1, 1)}", real=True)
    flat_tip_phi = [a for t in tip_phi for a in t]
    flat_tip_dphi = [a for t in tip_dphi for a in t]

    def eta(j):
        start = 2 + n_sec + sum(counts[:j])
        return q[start : start + counts[j]]

    def frame(j):
        th = q[2 + j]
        return sp.Matrix([sp.cos(th), sp.sin(th)]), sp.Matrix([-sp.sin(th), sp.cos(th)])

    def dot(a, b):
        return sum((ai * bi for ai, bi in zip(a, b, strict=True)), sp.Integer(0))

    def clamp(j):
        """``P_j``: R for sections 1 and 2, else the inner neighbour's tip."""
        if j <= 1:
            return sp.Matrix([q[0], q[1]])
        i = j - 1
        e, nv = frame(i)
        return clamp(i) + side(i) * lengths[i] * e + dot(tip_phi[i], eta(i)) * nv

    def point(j, xs, phi):
        e, nv = frame(j)
        return clamp(j) + side(j) * xs * e + dot(phi, eta(j)) * nv

    sections = []
    for j in range(n_sec):
        n = counts[j]
        phi = sp.symbols(f"phi0:{n}", real=True)
        dphi = sp.symbols(f"dphi0:{n}", real=True)
        ddphi = sp.symbols(f"ddphi0:{n}", real=True)
        r = point(j, x, phi)
        vel = r.jacobian(q) * sp.Matrix(qd)
        tau = m * vel.dot(vel) / 2
        mass_density = sp.hessian(tau, qd)
        dtau_dqd = [sp.diff(tau, a) for a in qd]
        velocity_terms = [
            sum((sp.diff(dtau_dqd[k], q[i]) * qd[i] for i in range(n_dof)), sp.Integer(0))
            - sp.diff(tau, q[k])
            for k in range(n_dof)
        ]
        pot = ei * dot(ddphi, eta(j)) ** 2 / 2 + g * m * r[1]
        dpot = [sp.diff(pot, a) for a in q]
        args = [x, *phi, *dphi, *ddphi, m, ei, *lengths, *flat_tip_phi, *q, *qd, g]
        out = [*mass_density, *velocity_terms, *dpot, tau, pot]
        sections.append(sp.lambdify(args, out, modules="numpy", cse=True))
        if j == 0:  # follower thrust at x = L_1 along the deflected forward tangent
            r_tail = point(0, lengths[0], tip_phi[0])
            angle = q[2] + side(0) * dot(tip_dphi[0], eta(0))
            direction = sp.Matrix([sp.cos(angle), sp.sin(angle)])
            q_thrust = [force * direction.dot(r_tail.diff(a)) for a in q]
            thrust = sp.lambdify(
                [force, *lengths, *flat_tip_phi, *flat_tip_dphi, *q], q_thrust, modules="numpy"
            )

    deltas = []
    for k in range(n_sec - 1):  # joint k+1 (1-based) joins sections k and k+1 (0-based)
        aft = q[2 + k]
        if k >= 1:  # the aft section's free tip is at this joint: it is the inner one
            aft = aft + side(k) * dot(tip_dphi[k], eta(k))
        deltas.append(q[2 + k + 1] - aft - offsets[k])
    grads = [[sp.diff(d, a) for a in q] for d in deltas]
    joint_args = [*q, *flat_tip_dphi, *offsets]
    return {
        "n_dof": n_dof,
        "sections": sections,
        "thrust": thrust,
        "deltas": sp.lambdify(joint_args, deltas, modules="numpy"),
        "grads": sp.lambdify(joint_args, grads, modules="numpy"),
    }


# --------------------------------------------------------------------------------------
# Numerical evaluation
# --------------------------------------------------------------------------------------
@functools.cache
def _gauss(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.polynomial.legendre.leggauss(n)


def quadrature(length: float, breakpoints=(), intervals: int = INTERVALS):
    """Composite Gauss-Legendre nodes and weights over ``[0, length]``, split at
    ``breakpoints`` and into ``intervals`` equal parts."""
    points = [*np.linspace(0.0, length, intervals + 1), *breakpoints]
    points = np.unique(np.clip(points, 0.0, length))
    points = points[np.concatenate([[True], np.diff(points) > 1e-12 * length])]
    xg, wg = _gauss(GAUSS_POINTS)
    a, b = points[:-1, None], points[1:, None]
    return ((a + b) / 2 + (b - a) / 2 * xg).ravel(), ((b - a) / 2 * wg).ravel()


def freeplay(delta: float, joint: ChainJoint) -> tuple[float, float]:
    """Moment and energy of a freeplay spring at deflection ``delta``."""
    excess = abs(delta) - joint.half_width
    if excess <= 0.0:
        return 0.0, 0.0
    return math.copysign(joint.stiffness * excess, delta), 0.5 * joint.stiffness * excess**2


class ChainEquations:
    """``M(q) q_ddot = f(q, q_dot)`` of one chain, from :func:`derivation` by quadrature."""

    def __init__(self, sections, joints=(), gravity: float = 0.0, thrust: float = 0.0):
        sections = list(sections)
        joints = list(joints)
        if len(joints) != len(sections) - 1:
            raise ValueError("a chain of N sections needs N - 1 joints")
        self.sections, self.joints = sections, joints
        self.gravity, self.thrust = float(gravity), float(thrust)
        modes = [s.mode_set() for s in sections]
        self.counts = tuple(
            _modal_count(md, s.length) for md, s in zip(modes, sections, strict=True)
        )
        self.der = derivation(self.counts)
        self.n_dof = self.der["n_dof"]
        self.lengths = [float(s.length) for s in sections]
        tip = [np.array([s.length]) for s in sections]
        self.tip_phi = [
            float(v)
            for md, c, t in zip(modes, self.counts, tip, strict=True)
            if c
            for v in np.asarray(md.shape(t))[:, 0]
        ]
        self.tip_dphi = [
            float(v)
            for md, c, t in zip(modes, self.counts, tip, strict=True)
            if c
            for v in np.asarray(md.slope(t))[:, 0]
        ]
        self.offsets = [j.offset for j in joints] or [0.0]
        self.inputs = []
        for s, md, c in zip(sections, modes, self.counts, strict=True):
            xq, wq = quadrature(s.length, s.breakpoints)
            shapes = (
                [
                    *np.asarray(md.shape(xq)),
                    *np.asarray(md.slope(xq)),
                    *np.asarray(md.curvature(xq)),
                ]
                if c
                else []
            )
            local = [xq, *shapes, _at(s.mass_per_length, xq), _at(s.bending_stiffness, xq)]
            self.inputs.append((xq, wq, local))

    # ---- pieces ---------------------------------------------------------------------
    def _integrals(self, q, qd) -> dict:
        n = self.n_dof
        total = np.zeros(n * n + 2 * n + 2)
        for (xq, wq, local), fn in zip(self.inputs, self.der["sections"], strict=True):
            values = fn(*local, *self.lengths, *self.tip_phi, *q, *qd, self.gravity)
            total += np.array([np.broadcast_to(v, xq.shape) for v in values], float) @ wq
        return {
            "M": total[: n * n].reshape(n, n),
            "h": total[n * n : n * n + n],
            "dV": total[n * n + n : n * n + 2 * n],
            "T": total[-2],
            "V": total[-1],
        }

    def joint_deflections(self, q) -> np.ndarray:
        """``delta_k(q)``, k = 1..N-1."""
        args = [*q, *self.tip_dphi, *self.offsets]
        return np.array(self.der["deltas"](*args), float).reshape(-1)

    def joint_gradients(self, q) -> np.ndarray:
        """``c_k = d delta_k / dq``, shape (N - 1, n_dof)."""
        args = [*q, *self.tip_dphi, *self.offsets]
        rows = self.der["grads"](*args)
        return np.array([[float(v) for v in row] for row in rows]).reshape(-1, self.n_dof)

    def joint_forces(self, q) -> np.ndarray:
        """``-sum_k M_k c_k``."""
        out = np.zeros(self.n_dof)
        for d, c, joint in zip(
            self.joint_deflections(q), self.joint_gradients(q), self.joints, strict=True
        ):
            out -= freeplay(float(d), joint)[0] * c
        return out

    def thrust_force(self, q) -> np.ndarray:
        """Generalised force of the follower thrust."""
        if self.thrust == 0.0:
            return np.zeros(self.n_dof)
        values = self.der["thrust"](self.thrust, *self.lengths, *self.tip_phi, *self.tip_dphi, *q)
        return np.array([np.broadcast_to(v, ()) for v in values], float)

    # ---- public ---------------------------------------------------------------------
    def mass(self, q) -> np.ndarray:
        """``M(q)``."""
        q = np.asarray(q, float)
        return self._integrals(q, np.zeros_like(q))["M"]

    def force(self, q, qd) -> np.ndarray:
        """``f = -(d^2T/dq_dot dq) q_dot + dT/dq - dV/dq + Q_joints + Q_thrust``."""
        parts = self._integrals(np.asarray(q, float), np.asarray(qd, float))
        return -parts["h"] - parts["dV"] + self.joint_forces(q) + self.thrust_force(q)

    def mass_and_force(self, q, qd) -> tuple[np.ndarray, np.ndarray]:
        """Both, from one quadrature pass."""
        parts = self._integrals(np.asarray(q, float), np.asarray(qd, float))
        f = -parts["h"] - parts["dV"] + self.joint_forces(q) + self.thrust_force(q)
        return parts["M"], f

    def acceleration(self, q, qd) -> np.ndarray:
        """``q_ddot = M^-1 f``."""
        mass, f = self.mass_and_force(q, qd)
        return np.linalg.solve(mass, f)

    def rhs(self, y) -> np.ndarray:
        """``d/dt (q, q_dot)``."""
        n = self.n_dof
        return np.concatenate([y[n:], self.acceleration(y[:n], y[n:])])

    def energy(self, q, qd) -> float:
        """``T + V_elastic + V_gravity + V_joints``."""
        parts = self._integrals(np.asarray(q, float), np.asarray(qd, float))
        joint = sum(
            freeplay(float(d), jt)[1]
            for d, jt in zip(self.joint_deflections(q), self.joints, strict=True)
        )
        return float(parts["T"] + parts["V"] + joint)

    def momentum(self, q, qd) -> np.ndarray:
        """Linear momentum ``dT/dV = M[:2] q_dot``."""
        return self.mass(q)[:2] @ np.asarray(qd, float)


def chain_equations(
    sections: Sequence[ChainSection],
    joints: Sequence[ChainJoint] = (),
    gravity: float = 0.0,
    thrust: float = 0.0,
) -> ChainEquations:
    """The equations of motion of the chain ``sections`` (tail first) with ``joints``
    (``len(sections) - 1``), gravity ``g`` [m/s^2] along -Y and a follower thrust ``thrust``
    [N] at the tail."""
    return ChainEquations(sections, joints, gravity, thrust)


# ---------------------------------------------------------------------------------------
# the fixed-step reference integration of these equations, with its own switching
# ---------------------------------------------------------------------------------------
def rk4_step(ref: ChainEquations, y: np.ndarray, dt: float) -> np.ndarray:
    """One classical RK4 step of ``ref``'s first-order equations."""
    k1 = ref.rhs(y)
    k2 = ref.rhs(y + 0.5 * dt * k1)
    k3 = ref.rhs(y + 0.5 * dt * k2)
    k4 = ref.rhs(y + dt * k3)
    return y + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def stop_gaps(ref: ChainEquations, y: np.ndarray) -> np.ndarray:
    """``|delta_k| - half_width_k`` of every joint at state ``y``: negative in the dead
    band, positive on a stop."""
    half = np.array([j.half_width for j in ref.joints])
    return np.abs(ref.joint_deflections(y[: ref.n_dof])) - half


def kink_fraction(
    ref: ChainEquations, y: np.ndarray, h: float, k: int, g0: float, g1: float, xtol: float
) -> float:
    """The fraction of the RK4 step ``h`` from ``y`` at which joint ``k``'s stop gap
    (:func:`stop_gaps`, ``g0`` at its start and ``g1`` at its end, of opposite signs) is 0:
    the Illinois method (regula falsi that halves a stale end's value, each trial kept 1 %
    of the bracket from its ends) on the gap after an RK4 step of that fraction; the
    bracket's far end once it is narrower than ``xtol`` (at most 200 trials)."""
    a, b, ga, gb, last = 0.0, 1.0, g0, g1, 0
    for _ in range(200):
        if b - a <= xtol:
            break
        c = (a * gb - b * ga) / (gb - ga)
        c = min(max(c, a + 0.01 * (b - a)), b - 0.01 * (b - a))
        gc = stop_gaps(ref, rk4_step(ref, y, c * h))[k]
        if np.sign(gc) == np.sign(ga):
            a, ga = c, gc
            gb *= 0.5 if last == -1 else 1.0
            last = -1
        else:
            b, gb = c, gc
            ga *= 0.5 if last == 1 else 1.0
            last = 1
    return b
