"""Quadrature along one section: composite Gauss-Legendre rules broken at the stations where
the section's piecewise-linear tables have kinks, so that every integrand is smooth inside
each interval. Used for the section integrals (:mod:`slenderflight.assembly`) and for the
Rayleigh-Ritz reduction of a tip-loaded section's basis (:mod:`slenderflight.modes`)."""

from __future__ import annotations

import numpy as np

from slenderflight.case import Section

_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(8)


def quadrature_grid(
    section: Section, span: tuple[float, float] | None = None, extra: tuple[float, ...] = ()
) -> tuple[np.ndarray, np.ndarray]:
    """Composite 8-point Gauss-Legendre nodes and weights on [0, length] (or on ``span``;
    ``extra`` stations break the intervals too).

    Intervals break at every table station so that the piecewise-linear tables are smooth
    inside each interval, and at 48 equal subdivisions (plus the finite-element nodes).
    """
    lo, hi = (0.0, section.length) if span is None else span
    breaks = [np.linspace(0.0, section.length, 49), np.array([lo, hi, *extra])]
    breaks.append(np.linspace(0.0, section.length, section.n_elements + 1))
    for dist in (section.mass_per_length, section.bending_stiffness, section.lift_slope):
        if hasattr(dist, "x"):
            breaks.append(np.asarray(dist.x))
    return composite_gauss(breaks, lo, hi, section.length)


def composite_gauss(
    breaks: list, lo: float, hi: float, length: float
) -> tuple[np.ndarray, np.ndarray]:
    """8-point Gauss-Legendre nodes and weights on each interval between the ``breaks``
    that lie in ``[lo, hi]`` (breaks closer than ``1e-12 length`` merged)."""
    edges = np.unique(np.clip(np.concatenate(breaks), lo, hi))
    edges = edges[np.concatenate([[True], np.diff(edges) > 1e-12 * length])]
    a, b = edges[:-1, None], edges[1:, None]
    x = 0.5 * (a + b) + 0.5 * (b - a) * _GAUSS_X
    w = 0.5 * (b - a) * _GAUSS_W
    return x.ravel(), w.ravel()
