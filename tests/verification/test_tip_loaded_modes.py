"""The basis of a section that carries the next section of a chain at its free tip.

References:

* the static deflection of a cantilever under an end force ``F``, ``u = F x^2 (3L - x) /
  (6 EI)``, and under an end couple ``C``, ``u = C x^2 / (2 EI)`` (Timoshenko and Gere,
  *Mechanics of Materials*, table of cantilever deflections); for a tapered ``EI(x)`` the
  same loads by direct integration of ``u'' = M(x) / EI(x)`` (bending moment ``M = F (L -
  x)`` or ``C``), independent of the finite elements;
* Rayleigh-Ritz: a trial space that holds the ``k`` lowest eigenvectors has them among its
  Ritz vectors, so the ``k`` lowest Ritz frequencies are the cantilever's own, and every
  other is an upper bound above them (Cauchy interlacing; Meirovitch, *Fundamentals of
  Vibrations*, 2001, sec. 8.12).

The convergence this buys in a chain is ``test_chain_free_free.py``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid

from slenderflight.assembly import section_integrals
from slenderflight.case import Section
from slenderflight.modes import (
    section_modes,
    static_tip_shapes,
    tip_loaded_modes,
    uniform_cantilever_modes,
)

LENGTH, MASS, EI = 1.2, 8.0, 2.0e5


def _section(n_modes: int, tapered: bool = False, tables: bool = False) -> Section:
    mass, stiff = MASS, EI
    if tapered:
        mass = {"x": [0.0, LENGTH], "value": [MASS, 0.6 * MASS]}
        stiff = {"x": [0.0, 0.5 * LENGTH, LENGTH], "value": [EI, 0.8 * EI, 0.5 * EI]}
    elif tables:  # uniform values given as tables: the finite-element path
        mass = {"x": [0.0, LENGTH], "value": [MASS, MASS]}
        stiff = {"x": [0.0, LENGTH], "value": [EI, EI]}
    return Section.model_validate(
        {
            "name": "s",
            "length": LENGTH,
            "mass_per_length": mass,
            "bending_stiffness": stiff,
            "n_modes": n_modes,
            "n_elements": 40,
            "lift_slope": {"x": [0.0, LENGTH], "value": [0.0, 0.0]},
        }
    )


X = np.linspace(0.0, LENGTH, 97)


def test_uniform_static_shapes_are_the_closed_forms():
    """Uniform: the end-force and end-couple deflections, unit tip deflection, and their
    slopes and curvatures; the finite-element path (the same section as tables) agrees to
    3e-10 of each derivative's scale (Hermite cubics hold both polynomials exactly; 6e-12,
    1.5e-11 and 3.3e-11 seen: the element solve's round-off)."""
    big_l = LENGTH
    force = X**2 * (3 * big_l - X) / (2 * big_l**3)  # F = 3 EI / L^3 gives u(L) = 1
    couple = X**2 / big_l**2  # C = 2 EI / L^2 gives u(L) = 1
    shapes = static_tip_shapes(_section(2))
    np.testing.assert_allclose(shapes(X, 0), [force, couple], atol=1e-15)
    slopes = [(6 * big_l * X - 3 * X**2) / (2 * big_l**3), 2 * X / big_l**2]
    np.testing.assert_allclose(shapes(X, 1), slopes, atol=1e-15)
    # EI u'' is the bending moment: F (L - x) and C
    moment = EI * shapes(X, 2)
    np.testing.assert_allclose(moment[0], 3 * EI / big_l**3 * (big_l - X), rtol=1e-14)
    np.testing.assert_allclose(moment[1], 2 * EI / big_l**2, rtol=1e-14)
    fe = static_tip_shapes(_section(2, tables=True))
    for d in range(3):
        scale = np.max(np.abs(shapes(X, d)))
        np.testing.assert_allclose(fe(X, d), shapes(X, d), atol=3e-10 * scale)


def test_tapered_static_shapes_against_direct_integration():
    """Tapered ``EI(x)``: the finite-element shapes against ``u'' = M / EI`` integrated
    twice (trapezoid on 20001 points, error ~1e-9), to 1e-6 of the tip deflection (the
    elements' own error with 40 elements; 1.3e-8 seen)."""
    section = _section(2, tapered=True)
    x = np.linspace(0.0, LENGTH, 20001)
    ei = section.stiffness_at(x)
    for row, moment in enumerate((LENGTH - x, np.ones_like(x))):
        slope = cumulative_trapezoid(moment / ei, x, initial=0.0)
        u = cumulative_trapezoid(slope, x, initial=0.0)
        u /= u[-1]
        got = static_tip_shapes(section)(x, 0)[row]
        assert np.max(np.abs(got - u)) < 1e-6


@pytest.mark.parametrize("tapered", [False, True], ids=["uniform", "tapered"])
@pytest.mark.parametrize("n_modes", [1, 2, 3, 5])
def test_ritz_basis(n_modes, tapered):
    """Mass-orthogonal (1e-11 of the diagonal; 5.4e-13 seen), stiffness ``diag(Omega^2 M)``
    (1e-9; 2.8e-14 seen), unit tip deflection; the ``n - 2`` lowest frequencies are the
    cantilever's (1e-9 relative; 8.7e-15 uniform, 5.1e-11 tapered: its elements),
    the others upper bounds above the ``(n - 1)``-th cantilever frequency."""
    section = _section(n_modes, tapered=tapered)
    modes = tip_loaded_modes(section)
    assert modes.n_modes == n_modes
    ints = section_integrals(section, modes)
    mass = ints.modal_mass
    diag = np.diag(mass)
    assert np.all(diag > 0.0)
    off = mass - np.diag(diag)
    assert np.max(np.abs(off)) < 1e-11 * np.max(diag)
    expect = np.diag(modes.frequencies**2 * diag)
    np.testing.assert_allclose(ints.modal_stiff, expect, atol=1e-9 * np.max(np.abs(expect)))
    np.testing.assert_allclose(modes.shape(np.array([LENGTH]))[:, 0], 1.0, rtol=1e-12)
    cantilever = section_modes(section.model_copy(update={"n_modes": n_modes}))
    k = max(n_modes - 2, 0)
    np.testing.assert_allclose(modes.frequencies[:k], cantilever.frequencies[:k], rtol=1e-9)
    assert np.all(np.diff(modes.frequencies) > 0.0)
    assert np.all(modes.frequencies[k:] >= cantilever.frequencies[k] * (1 - 1e-12))


def test_one_mode_is_the_end_force_shape():
    """n = 1: the single shape is the end-force deflection, and its Ritz frequency the
    Rayleigh quotient ``sqrt(3 EI / L^3 / (33/140 m L))`` (the classic tip-load estimate,
    1.5 % above the exact 1.8751^2 sqrt(EI / m L^4))."""
    modes = tip_loaded_modes(_section(1))
    np.testing.assert_allclose(
        modes.shape(X)[0], X**2 * (3 * LENGTH - X) / (2 * LENGTH**3), atol=1e-15
    )
    rayleigh = math.sqrt(3 * EI / LENGTH**3 / (33 / 140 * MASS * LENGTH))
    np.testing.assert_allclose(modes.frequencies[0], rayleigh, rtol=1e-12)
    exact = uniform_cantilever_modes(LENGTH, MASS, EI, 1).frequencies[0]
    assert 1.01 < modes.frequencies[0] / exact < 1.02
