"""Cantilever modes of one section against closed-form Euler-Bernoulli results.

References: Blevins, *Formulas for Natural Frequency and Mode Shape* (1979), Table 8-1
(clamped-free: beta L = 1.87510407, 4.69409113, 7.85475744, 10.99554073); Meirovitch,
*Fundamentals of Vibrations* (2001), Sec. 8.5 for the mode-shape function.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from slenderflight.assembly import section_integrals
from slenderflight.case import Section
from slenderflight.modes import (
    CANTILEVER_BETA_L,
    cantilever_beta_l,
    fe_cantilever_modes,
    solve_beta_l,
    uniform_cantilever_modes,
)

LENGTH, MASS, EI = 2.5, 30.0, 3.33e5
LIFT = {"x": [0.0, LENGTH], "value": [0.0, 0.0]}


def _closed_form_omega(beta_l: float) -> float:
    return beta_l**2 * math.sqrt(EI / (MASS * LENGTH**4))


def test_characteristic_roots():
    """beta L of 1 + cos cosh = 0 to Blevins' 9 digits (Table 8-1): his values are rounded
    to 8 decimals (<= 5e-9), the roots are solved to round-off (~2e-15), so atol 1e-8.
    (The earlier check against 6 decimals with atol 1e-6 saw 4.4e-7, the rounding.)"""
    np.testing.assert_allclose(
        cantilever_beta_l(4), [1.87510407, 4.69409113, 7.85475744, 10.99554073], atol=1e-8
    )


def test_uniform_frequencies_and_boundary_conditions():
    """Closed-form modes satisfy phi(0) = phi'(0) = 0, phi''(L) = phi'''(L)~0, phi(L) = 1."""
    modes = uniform_cantilever_modes(LENGTH, MASS, EI, 5)
    expected = [_closed_form_omega(b) for b in cantilever_beta_l(5)]
    np.testing.assert_allclose(modes.frequencies, expected, rtol=1e-14)
    np.testing.assert_allclose(modes.shape(np.array([0.0]))[:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(modes.slope(np.array([0.0]))[:, 0], 0.0, atol=1e-11)
    np.testing.assert_allclose(modes.shape(np.array([LENGTH]))[:, 0], 1.0, rtol=1e-13)
    # free end: zero bending moment
    curv_tip = modes.curvature(np.array([LENGTH]))[:, 0]
    curv_max = np.abs(modes.curvature(np.linspace(0, LENGTH, 200))).max(axis=1)
    assert np.all(np.abs(curv_tip) < 1e-9 * curv_max)


def test_uniform_mode_satisfies_beam_equation():
    """EI phi'''' = Omega^2 m phi (paper Eq. 4, sign corrected), by finite differences of phi''."""
    modes = uniform_cantilever_modes(LENGTH, MASS, EI, 3)
    x = np.linspace(0.5, 2.0, 7)
    h = 1e-3
    c = modes.curvature
    fourth = (c(x + h) - 2 * c(x) + c(x - h)) / h**2
    lhs = EI * fourth
    rhs = modes.frequencies[:, None] ** 2 * MASS * modes.shape(x)
    np.testing.assert_allclose(lhs, rhs, rtol=2e-5, atol=1e-6 * np.abs(rhs).max())


@pytest.mark.parametrize("tabulated", [False, True])
def test_finite_elements_match_closed_form(tabulated):
    """Hermite-cubic FE of a uniform section (given as tables) against the closed form.

    The differences are the 60-element mesh's discretisation error, fixed by the mesh:
    2.04e-7 in frequency, 6.6e-7 in shape, 4.6e-5 in slope, the same to 3 digits with the
    newest and the oldest allowed versions. Round-off (~1e-12 here) cannot move them, so the
    bounds (about 2.5x) only have to tell a correct mesh from a wrong one: 30 elements
    would give 16x the frequency error."""
    value = {"x": [0.0, 1.0, LENGTH], "value": [MASS, MASS, MASS]} if tabulated else MASS
    section = Section(
        length=LENGTH,
        mass_per_length=value,
        bending_stiffness=EI,
        lift_slope=LIFT,
        n_modes=3,
        n_elements=60,
    )
    fe = fe_cantilever_modes(section)
    exact = uniform_cantilever_modes(LENGTH, MASS, EI, 3)
    np.testing.assert_allclose(fe.frequencies, exact.frequencies, rtol=5e-7)
    x = np.linspace(0.0, LENGTH, 101)
    np.testing.assert_allclose(fe.shape(x), exact.shape(x), atol=2e-6)
    np.testing.assert_allclose(fe.slope(x), exact.slope(x), atol=1e-4)


def test_fe_convergence_tapered():
    """For a tapered section the FE frequencies converge at the h^4 rate of cubic elements."""
    taper = {"x": [0.0, LENGTH], "value": [40.0, 10.0]}
    stiff = {"x": [0.0, LENGTH], "value": [5e5, 1e5]}

    def omega(n_el: int) -> np.ndarray:
        s = Section(
            length=LENGTH,
            mass_per_length=taper,
            bending_stiffness=stiff,
            lift_slope=LIFT,
            n_modes=3,
            n_elements=n_el,
        )
        return fe_cantilever_modes(s).frequencies

    ref = omega(80)
    e1 = np.abs(omega(10) - ref) / ref
    e2 = np.abs(omega(20) - ref) / ref
    rate = np.log2(e1 / e2)
    assert np.all(rate > 3.5), rate
    assert np.all(e2 < 1e-4)


def test_modal_mass_orthogonal_and_tip_normalised():
    """Quadrature integrals: orthogonality (paper Eq. 5), modal mass m L / 4 for phi(L) = 1."""
    section = Section(
        length=LENGTH, mass_per_length=MASS, bending_stiffness=EI, lift_slope=LIFT, n_modes=4
    )
    modes = uniform_cantilever_modes(LENGTH, MASS, EI, 4)
    ints = section_integrals(section, modes)
    np.testing.assert_allclose(ints.modal_mass, np.eye(4) * MASS * LENGTH / 4.0, atol=1e-10)
    stiff = ints.modal_stiff
    np.testing.assert_allclose(
        np.diag(stiff), modes.frequencies**2 * MASS * LENGTH / 4.0, rtol=1e-10
    )
    assert np.abs(stiff - np.diag(np.diag(stiff))).max() < 1e-9 * stiff.max()
    # rigid integrals of Table 4: G = m L^2 / 2, I_o = m L^3 / 3
    assert ints.first_moment == pytest.approx(MASS * LENGTH**2 / 2, rel=1e-13)
    assert ints.second_moment == pytest.approx(MASS * LENGTH**3 / 3, rel=1e-13)


def test_tabulated_roots_are_the_solved_roots():
    """The tabulated beta L equal Brent's roots of 1 + cos cosh = 0 to round-off, and
    beyond the table the solver takes over (roots tend to (2k - 1) pi / 2)."""
    n = len(CANTILEVER_BETA_L)
    np.testing.assert_allclose(CANTILEVER_BETA_L, solve_beta_l(n), rtol=1e-15, atol=0)
    more = cantilever_beta_l(n + 2)
    np.testing.assert_allclose(more[:n], CANTILEVER_BETA_L, rtol=0, atol=0)
    np.testing.assert_allclose(
        more[n:], [(2 * k - 1) * np.pi / 2 for k in (n + 1, n + 2)], rtol=1e-9
    )
