"""Cantilever bending modes of one section, clamped at the joint (paper Eqs. 2-5).

Three constructions give the same object, :class:`SectionModes`:

* :func:`uniform_cantilever_modes` - the closed form for uniform ``m`` and ``EI``
  (Blevins, *Formulas for Natural Frequency and Mode Shape*, Table 8-1, clamped-free);
* :func:`fe_cantilever_modes` - Euler-Bernoulli finite elements with Hermite cubic shape
  functions for tabulated ``m(x)``, ``EI(x)``, solved with :func:`scipy.linalg.eigh`;
* :func:`tip_loaded_modes` - for a section of a chain whose free tip carries the next
  section: the lowest cantilever modes and the static tip shapes
  (:func:`static_tip_shapes`), reduced by Rayleigh-Ritz (docs/model.md section 11).

Normalisation (one, everywhere): every mode has unit deflection at the free end,
``phi_i(length) = 1``, so a modal coordinate ``eta_i`` is that mode's tip deflection in metres.
The sign is fixed by that choice as well.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from slenderflight.case import Section
from slenderflight.quadrature import quadrature_grid


@dataclass(frozen=True)
class SectionModes:
    """Mode shapes of one section as callables of the distance ``x`` from the joint.

    Attributes
    ----------
    length:
        Section length [m].
    frequencies:
        Cantilever natural frequencies Omega_i [rad/s], ascending.
    shape, slope, curvature:
        ``f(x) -> array (n_modes, len(x))`` of phi, phi' and phi'' [1, 1/m, 1/m^2].
    """

    length: float
    frequencies: np.ndarray
    _evaluate: object  # callable (x, derivative) -> (n, len(x))

    @property
    def n_modes(self) -> int:
        """Number of modes."""
        return int(self.frequencies.size)

    def shape(self, x: np.ndarray) -> np.ndarray:
        """Mode shapes phi_i(x), shape (n_modes, len(x))."""
        return self._evaluate(np.atleast_1d(np.asarray(x, float)), 0)

    def slope(self, x: np.ndarray) -> np.ndarray:
        """Slopes phi_i'(x) [1/m]."""
        return self._evaluate(np.atleast_1d(np.asarray(x, float)), 1)

    def curvature(self, x: np.ndarray) -> np.ndarray:
        """Curvatures phi_i''(x) [1/m^2]."""
        return self._evaluate(np.atleast_1d(np.asarray(x, float)), 2)


#: The first eight roots of ``1 + cos(bL) cosh(bL) = 0``, from ``solve_beta_l`` (brentq to
#: 1e-15; ``tests/verification/test_modes.py`` recomputes them). Kept as constants so that
#: assembling a uniform case does not import SciPy's optimiser (start-up time).
CANTILEVER_BETA_L = (
    1.8751040687119611,
    4.694091132974175,
    7.854757438237611,
    10.995540734875467,
    14.13716839104647,
    17.278759532088237,
    20.42035225104125,
    23.561944901806445,
)


def solve_beta_l(n_modes: int) -> np.ndarray:
    """Roots beta*L of ``1 + cos(bL) cosh(bL) = 0`` by Brent's method, one per interval
    ``((k-1) pi, k pi)``."""
    from scipy.optimize import brentq

    def char(a: float) -> float:
        return math.cos(a) + 1.0 / math.cosh(a)

    roots = [
        brentq(char, (k - 1) * math.pi, k * math.pi, xtol=1e-15, rtol=4 * np.finfo(float).eps)
        for k in range(1, n_modes + 1)
    ]
    return np.array(roots)


def cantilever_beta_l(n_modes: int) -> np.ndarray:
    """Roots beta*L of ``1 + cos(bL) cosh(bL) = 0`` (1.875104, 4.694091, 7.854757, ...)."""
    if n_modes <= len(CANTILEVER_BETA_L):
        return np.array(CANTILEVER_BETA_L[:n_modes])
    return solve_beta_l(n_modes)


def uniform_cantilever_modes(
    length: float, mass_per_length: float, bending_stiffness: float, n_modes: int
) -> SectionModes:
    """Closed-form clamped-free modes of a uniform Euler-Bernoulli beam.

    ``phi(x) = cosh bx - cos bx - s (sinh bx - sin bx)``, ``s = (cosh bL + cos bL) /
    (sinh bL + sin bL)``, evaluated in an exponentially scaled form that stays accurate
    for high modes, then scaled to ``phi(L) = 1``.
    """
    beta_l = cantilever_beta_l(n_modes)
    beta = beta_l / length
    omega = beta_l**2 * math.sqrt(bending_stiffness / (mass_per_length * length**4))

    def evaluate(x: np.ndarray, derivative: int) -> np.ndarray:
        out = np.empty((n_modes, x.size))
        for i, (a, b) in enumerate(zip(beta_l, beta, strict=True)):
            out[i] = _scaled_cantilever(a, b * x, derivative) * b**derivative
            out[i] /= _scaled_cantilever(a, np.array([a]), 0)[0]
        return out

    return SectionModes(length, omega, evaluate)


def _scaled_cantilever(a: float, z: np.ndarray, derivative: int) -> np.ndarray:
    """d^k/dz^k of ``cosh z - cos z - s (sinh z - sin z)`` for root ``a``, without overflow.

    With ``D = sinh a + sin a`` the hyperbolic part is ``[(1 - s) e^z + (1 + s) e^-z] / 2``
    and ``1 - s = (sin a - cos a - e^-a) / D`` is formed without cancellation.
    """
    big_d = math.sinh(a) + math.sin(a)
    s = (math.cosh(a) + math.cos(a)) / big_d
    one_minus_s = (math.sin(a) - math.cos(a) - math.exp(-a)) / big_d
    one_plus_s = 1.0 + s
    sign = (-1.0) ** derivative
    hyper = 0.5 * (one_minus_s * np.exp(z) + sign * one_plus_s * np.exp(-z))
    # derivatives of -cos z + s sin z
    trig = [
        -np.cos(z) + s * np.sin(z),
        np.sin(z) + s * np.cos(z),
        np.cos(z) - s * np.sin(z),
        -np.sin(z) - s * np.cos(z),
    ][derivative % 4]
    return hyper + trig


# --------------------------------------------------------------------------------------
# Finite elements
# --------------------------------------------------------------------------------------

_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(6)


def _hermite(xi: np.ndarray, h: float, derivative: int) -> np.ndarray:
    """Hermite cubic shape functions on an element of length h, xi in [0, 1].

    Rows: (w1, w1', w2, w2') nodal degrees of freedom; derivatives are with respect to x.
    """
    if derivative == 0:
        n = [
            1 - 3 * xi**2 + 2 * xi**3,
            h * (xi - 2 * xi**2 + xi**3),
            3 * xi**2 - 2 * xi**3,
            h * (-(xi**2) + xi**3),
        ]
    elif derivative == 1:
        n = [
            (-6 * xi + 6 * xi**2) / h,
            1 - 4 * xi + 3 * xi**2,
            (6 * xi - 6 * xi**2) / h,
            -2 * xi + 3 * xi**2,
        ]
    else:
        n = [
            (-6 + 12 * xi) / h**2,
            (-4 + 6 * xi) / h,
            (6 - 12 * xi) / h**2,
            (-2 + 6 * xi) / h,
        ]
    return np.array([np.broadcast_to(row, np.shape(xi)) for row in n], dtype=float)


def _fe_system(section: Section) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The nodes and the assembled consistent stiffness and mass matrices of the section's
    Euler-Bernoulli elements (Hermite cubics, 6-point Gauss quadrature per element on the
    piecewise-linear tables), dofs ``(w, w')`` per node, the clamp not yet removed."""
    n_el = section.n_elements
    nodes = np.linspace(0.0, section.length, n_el + 1)
    ndof = 2 * (n_el + 1)
    big_k = np.zeros((ndof, ndof))
    big_m = np.zeros((ndof, ndof))
    xi = 0.5 * (_GAUSS_X + 1.0)
    wq = 0.5 * _GAUSS_W
    for e in range(n_el):
        x0, h = nodes[e], nodes[e + 1] - nodes[e]
        xq = x0 + xi * h
        n0 = _hermite(xi, h, 0)
        n2 = _hermite(xi, h, 2)
        m_q = section.mass_at(xq) * wq * h
        ei_q = section.stiffness_at(xq) * wq * h
        dofs = slice(2 * e, 2 * e + 4)
        big_m[dofs, dofs] += (n0 * m_q) @ n0.T
        big_k[dofs, dofs] += (n2 * ei_q) @ n2.T
    return nodes, big_k, big_m


def _fe_shapes(nodes: np.ndarray, full: np.ndarray):
    """``evaluate(x, derivative)`` of the shapes whose nodal dofs are the columns of
    ``full`` (Hermite interpolation)."""
    n_el = nodes.size - 1

    def evaluate(x: np.ndarray, derivative: int) -> np.ndarray:
        e = np.clip(np.searchsorted(nodes, x, side="right") - 1, 0, n_el - 1)
        h = nodes[e + 1] - nodes[e]
        xi_x = (x - nodes[e]) / h
        shape_fn = _hermite(xi_x, h, derivative)
        out = np.zeros((full.shape[1], x.size))
        for k in range(4):
            out += full[2 * e + k].T * shape_fn[k]
        return out

    return evaluate


def fe_cantilever_modes(section: Section, n_modes: int | None = None) -> SectionModes:
    """Finite-element clamped-free modes for tabulated (or uniform) ``m(x)``, ``EI(x)``.

    Consistent mass and stiffness matrices are integrated with 6-point Gauss quadrature
    per element using the piecewise-linear tables; the clamped node (x = 0) is removed.
    """
    n_modes = section.n_modes if n_modes is None else n_modes
    n_el = section.n_elements
    if n_modes > n_el:
        raise ValueError(f"n_modes ({n_modes}) exceeds n_elements ({n_el})")
    length = section.length
    if n_modes == 0:
        return SectionModes(length, np.zeros(0), lambda x, d: np.zeros((0, x.size)))
    nodes, big_k, big_m = _fe_system(section)
    ndof = big_k.shape[0]
    free = slice(2, ndof)
    # Solve the inverted problem M v = mu K v, mu = 1/Omega^2: its largest eigenvalues are the
    # lowest modes, so they are accurate to round-off relative to themselves, whereas
    # K v = Omega^2 M v loses digits in the lowest modes as cond(K) ~ n_elements^4 grows.
    # Rotation dofs are scaled by the element length (both dof kinds then carry metres).
    scale = np.where(np.arange(ndof) % 2 == 1, length / n_el, 1.0)[free]
    k_free = big_k[free, free] * np.outer(scale, scale)
    m_free = big_m[free, free] * np.outer(scale, scale)
    n_free = k_free.shape[0]
    from scipy.linalg import eigh  # here, not at import: start-up time of uniform cases

    mu, vecs = eigh(m_free, k_free, subset_by_index=[n_free - n_modes, n_free - 1])
    mu, vecs = mu[::-1], vecs[:, ::-1]
    eigvals = 1.0 / mu
    full = np.zeros((ndof, n_modes))
    full[2:, :] = vecs * scale[:, None]
    full /= full[-2, :]  # unit tip deflection
    return SectionModes(length, np.sqrt(eigvals), _fe_shapes(nodes, full))


# --------------------------------------------------------------------------------------
# Tip-loaded sections: cantilever modes and the static tip shapes (attachment modes)
# --------------------------------------------------------------------------------------


def static_tip_shapes(section: Section):
    """``evaluate(x, derivative) -> (2, len(x))`` of the section's static deflections under a
    force and under a moment at its free tip, each scaled to unit tip deflection.

    Uniform ``EI``: the closed forms ``x^2 (3L - x) / (2 L^3)`` and ``x^2 / L^2`` (Timoshenko
    and Gere, Mechanics of Materials, cantilever with an end load and with an end couple).
    Tabulated: the finite-element solution of ``K u = load`` (the elements of
    :func:`fe_cantilever_modes`).
    """
    length = section.length
    if section.is_uniform:
        big_l = length

        def evaluate(x: np.ndarray, derivative: int) -> np.ndarray:
            if derivative == 0:
                rows = (x**2 * (3 * big_l - x) / (2 * big_l**3), x**2 / big_l**2)
            elif derivative == 1:
                rows = ((6 * big_l * x - 3 * x**2) / (2 * big_l**3), 2 * x / big_l**2)
            else:
                rows = ((6 * big_l - 6 * x) / (2 * big_l**3), np.full_like(x, 2 / big_l**2))
            return np.array(rows, dtype=float)

        return evaluate
    nodes, big_k, _ = _fe_system(section)
    ndof = big_k.shape[0]
    loads = np.zeros((ndof - 2, 2))
    loads[-2, 0] = 1.0  # tip force (on the tip deflection)
    loads[-1, 1] = 1.0  # tip moment (on the tip slope)
    full = np.zeros((ndof, 2))
    full[2:] = np.linalg.solve(big_k[2:, 2:], loads)
    full /= full[-2, :]
    return _fe_shapes(nodes, full)


def tip_loaded_modes(section: Section) -> SectionModes:
    """The modal basis of a section whose free tip carries the next section of a chain.

    Free-tip cantilever modes have no curvature and no shear at the tip, so in any number
    they converge slowly to a deflection that the outboard sections load there with a force
    and a moment (docs/model.md section 11). The basis of ``n = section.n_modes`` shapes is
    therefore the ``n - 2`` lowest cantilever modes and the two static tip shapes of
    :func:`static_tip_shapes` (only the force's for ``n = 1``), reduced by Rayleigh-Ritz:
    ``K_b c = Omega^2 M_b c`` with ``M_b = int m psi psi^T``, ``K_b = int EI psi'' psi''^T``
    over the section (:func:`slenderflight.quadrature.quadrature_grid`). The result is
    mass-orthogonal with Ritz frequencies (upper bounds of the cantilever's) and, like every
    mode here, scaled to unit tip deflection; the sign and scale of a Ritz shape whose tip
    barely moves (``|phi(L)| < 1e-3 max |phi|``) are taken from its largest deflection.
    """
    n = section.n_modes
    length = section.length
    if n == 0:
        return SectionModes(length, np.zeros(0), lambda x, d: np.zeros((0, x.size)))
    n_cantilever = max(n - 2, 0)
    if section.is_uniform:
        cantilever = uniform_cantilever_modes(
            length, float(section.mass_per_length), float(section.bending_stiffness), n_cantilever
        )
    else:
        cantilever = fe_cantilever_modes(section, n_cantilever)
    statics = static_tip_shapes(section)
    n_static = n - n_cantilever

    def basis(x: np.ndarray, derivative: int) -> np.ndarray:
        own = cantilever._evaluate(x, derivative) if n_cantilever else np.zeros((0, x.size))
        return np.vstack([own, statics(x, derivative)[:n_static]])

    x, w = quadrature_grid(section)
    psi, psi2 = basis(x, 0), basis(x, 2)
    # orthonormalise the trial shapes in the mass inner product first (Householder QR of
    # the weighted samples: the static shapes lie close to the low modes, and eigh of the
    # raw Gram matrix would lose their mass-orthogonality as its condition number grows)
    from scipy.linalg import eigh, qr, solve_triangular  # here: start-up time

    _, r = qr((psi * np.sqrt(section.mass_at(x) * w)).T, mode="economic")
    ortho = solve_triangular(r, np.eye(n))
    stiff_b = (ortho.T @ psi2) * (section.stiffness_at(x) * w) @ (ortho.T @ psi2).T
    omega2, vectors = eigh(0.5 * (stiff_b + stiff_b.T))
    coef = ortho @ vectors
    values = coef.T @ psi
    tip = coef.T @ basis(np.array([length]), 0)[:, 0]
    peak = values[np.arange(n), np.argmax(np.abs(values), axis=1)]
    coef = coef / np.where(np.abs(tip) >= 1e-3 * np.abs(peak), tip, peak)

    def evaluate(x: np.ndarray, derivative: int) -> np.ndarray:
        return coef.T @ basis(x, derivative)

    return SectionModes(length, np.sqrt(np.clip(omega2, 0.0, None)), evaluate)


def section_modes(section: Section) -> SectionModes:
    """Modes of a section: closed form when uniform, finite elements otherwise."""
    if section.n_modes == 0:
        return SectionModes(section.length, np.zeros(0), lambda x, d: np.zeros((0, x.size)))
    if section.is_uniform:
        return uniform_cantilever_modes(
            section.length,
            float(section.mass_per_length),
            float(section.bending_stiffness),
            section.n_modes,
        )
    return fe_cantilever_modes(section)
