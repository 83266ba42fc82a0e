"""A chain at rest in vacuum against the free-free beam's closed form.

Reference: a uniform free-free Euler-Bernoulli beam of length ``L``, mass ``m`` per length
and stiffness ``EI`` has the elastic frequencies ``omega_i = (beta_i L)^2 sqrt(EI / (m
L^4))`` with ``beta_i L`` the roots of ``cos(bL) cosh(bL) = 1``: 4.730041, 7.853205,
10.995608, 14.137165 (Blevins, Formulas for Natural Frequency and Mode Shape, 1979, table
8-1). The chain's frequencies come from ``K v = omega^2 M v`` with ``M`` the package's mass
matrix at rest and ``K = -df/dq`` (complex step), the locked joints (the rigid law)
imposed as ``c_k . q = 0`` by ``q = T q_r``. The cantilever modes of each section are a
Rayleigh-Ritz basis that grows with the mode count, so every elastic root is an upper
bound of the exact one and decreases as modes are added.

* N = 1 (test (b) of docs/design/chains.md): one uniform section, clamped for its modes at
  the nose (the reference point); converges fast (order 4.4 in the mode count for the first root);
* N = 3 with both joints locked (test (c)): the same beam cut into three sections; the second
  joint sits at the free tip of section 2, where cantilever modes have no curvature and no
  shear; the static tip shapes in that section's basis carry the moment and the force the
  locked joint transmits (order 7.1; cantilever modes alone gave 1.1; docs/model.md
  section 11).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as sla
from chain_flight import uniform_sections, vacuum_case

from slenderflight.assembly import assemble_chain, joint_direction
from slenderflight.dynamics import mass_matrix_and_forces
from slenderflight.joints import registry

pytestmark = pytest.mark.numerics

M_L, EI = 8.0, 2.0e5
BETA_L = np.array([4.730040745, 7.853204624, 10.99560784, 14.13716549])
H = 1e-30


def _chain(lengths, n_modes):
    case = vacuum_case(0)
    sections = uniform_sections([(length, M_L, EI) for length in lengths], n_modes)
    rigid = registry.law_named("rigid").fields
    return assemble_chain(case, sections, tuple(rigid() for _ in lengths[1:]))


def _frequencies(model) -> np.ndarray:
    """The chain's frequencies at rest [rad/s], ascending (three rigid-body zeros first)."""
    p = model.arrays
    nd = model.layout.n_dof
    y = np.zeros(2 * nd)
    mass, _ = mass_matrix_and_forces(0.0, y, 0.0, p)
    stiff = np.empty((nd, nd))
    for k in range(nd):
        yc = y.astype(complex)
        yc[k] += H * 1j
        stiff[:, k] = -mass_matrix_and_forces(0.0, yc, 0.0, p)[1].imag / H
    # locked joints: theta_(k+2) (state index 3 + k) follows its aft side, c_k . q = 0
    kept = [i for i in range(nd) if not 3 <= i < 2 + p.n_sections]
    t = np.zeros((nd, len(kept)))
    t[kept, range(len(kept))] = 1.0
    for k in range(p.n_joints):
        row = -joint_direction(p, k)
        row[3 + k] = 0.0
        t[3 + k] = row @ t
    w2 = sla.eigh(t.T @ stiff @ t, t.T @ mass @ t, eigvals_only=True)
    return np.sqrt(np.clip(np.sort(w2), 0.0, None))


def _errors(lengths, counts, roots):
    exact = BETA_L**2 * math.sqrt(EI / (M_L * sum(lengths) ** 4))
    out = []
    for n in counts:
        w = _frequencies(_chain(lengths, n))
        assert np.all(w[:3] < 1e-6 * exact[0])  # X, Y and the pitch: rigid-body roots
        out.append(w[3 : 3 + roots] / exact[:roots] - 1.0)
    return np.array(out)


def _order(counts, errors) -> float:
    """The fitted exponent p of error ~ n^-p (least squares in log-log)."""
    return -np.polyfit(np.log(counts), np.log(errors), 1)[0]


def test_one_section_is_the_free_free_beam():
    """N = 1, n = 4..8 modes: the first three elastic roots are upper bounds of the closed
    form, decrease with n, converge with order > 4 (4.4 seen) and are within 3e-5, 2e-4 and
    5e-4 at 8 modes (1.8e-5, 1.1e-4, 3.1e-4 seen)."""
    counts = [4, 5, 6, 7, 8]
    err = _errors([3.0], counts, 3)
    assert np.all(err > -1e-12)
    assert np.all(np.diff(err, axis=0) < 0.0)
    assert _order(counts, err[:, 0]) > 4.0
    assert np.all(err[-1] < [3e-5, 2e-4, 5e-4]), err[-1]


def test_three_locked_sections_are_the_same_beam():
    """N = 3 (1.0, 1.2, 0.8 m), both joints locked, n = 4..8 modes per section: the first
    three elastic roots are upper bounds, decrease with n and converge to the single beam's
    with order > 5 (7.1 seen); at 8 modes within 6e-7, 1e-5 and 2e-6 (1.7e-7, 3.3e-6,
    6.1e-7 seen). Section 2 carries section 3 at its free tip, so its basis holds the static
    tip shapes (``modes.tip_loaded_modes``); with cantilever modes alone the order was 1.1
    and the first root 1.0e-2 high at 8 modes."""
    counts = [4, 5, 6, 7, 8]
    err = _errors([1.0, 1.2, 0.8], counts, 3)
    assert np.all(err > -1e-12)
    assert np.all(np.diff(err, axis=0) < 0.0)
    assert _order(counts, err[:, 0]) > 5.0
    assert np.all(err[-1] < [6e-7, 1e-5, 2e-6]), err[-1]
