"""A study's flights: each index, its grid position, its sample and its dotted-field values.

The grid's dimensions are the ``cross`` axes in the study file's order, with every ``zip``
axis moving together in one dimension (named by the first of them, at its place).
Flight indices run row-major over the dimensions, the Monte Carlo sample innermost::

    index = ((i0 * n1 + i1) * n2 + ...) * samples + sample

A flight's draws come from ``np.random.SeedSequence(seed, spawn_key=(index,))`` (the
``index``-th child that ``SeedSequence(seed).spawn`` would give), one value per
``[[draws]]`` entry in the file's order: they depend on the master seed and the index only,
never on the other flights, the worker count or the order flights run in.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Container, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.special import log_ndtr, ndtr, ndtri, ndtri_exp

from slenderflight.study.refine import Refinement
from slenderflight.study.spec import Axis, Draw, StudySpec

__all__ = ["Dimension", "Flight", "Plan", "check_draws", "draw_values"]


@dataclass(frozen=True)
class Dimension:
    """One grid dimension: its name and, per field that moves along it, the values."""

    name: str
    coords: dict[str, list]

    def __len__(self) -> int:
        return len(next(iter(self.coords.values())))


@dataclass(frozen=True)
class Flight:
    """One flight of a study: ``values`` maps each varied dotted field to its value."""

    index: int
    grid: tuple[int, ...]
    sample: int
    values: dict[str, Any]


#: A normal draw's standard-normal factor stays within 13.7 in magnitude (NumPy's ziggurat
#: reaches at most 3.65 + 36.7 / 3.65 from a 53-bit uniform); a normal draw is refused unless
#: ``mean ± NORMAL_REACH * std`` is a finite float, so that every draw of it is finite.
NORMAL_REACH = 20.0
#: The inverse CDF on ``[ndtr(a), ndtr(b)]`` is used while that interval holds a millionth of
#: ``ndtr(b)`` (more than 2**32 distinct uniforms) and ``ndtr(b)`` is a normal float.
_RESOLVED = 1e-6
_TINY = 1e-300


def check_draws(spec: StudySpec) -> None:
    """ValueError unless every draw of ``spec`` gives finite values: a normal draw needs
    ``|mean| + NORMAL_REACH * std`` finite (a uniform or truncated normal one is always
    drawn within its finite bounds)."""
    for i, draw in enumerate(spec.draws):
        if draw.distribution == "normal" and not math.isfinite(
            abs(draw.mean) + NORMAL_REACH * draw.std
        ):
            raise ValueError(
                f"draws.{i}.std ({draw.field}): a normal draw reaches mean ± "
                f"{NORMAL_REACH:g} std, which must be finite (|mean| + {NORMAL_REACH:g} std "
                f"<= {sys.float_info.max:.4g}); got mean={draw.mean!r}, std={draw.std!r}"
            )


def _uniform(rng: np.random.Generator, low: float, high: float) -> float:
    """``rng.uniform(low, high)`` bit for bit (``low + (high - low) * u``), and for bounds
    whose span overflows (``high - low`` beyond the largest float) ``low * (1 - u) + high *
    u``: two terms of opposite signs, finite, in ``[low, high]``."""
    u = float(rng.random())
    span = high - low
    if math.isfinite(span):
        return low + span * u
    return min(max(low * (1.0 - u) + high * u, low), high)


def _truncnormal_z(rng: np.random.Generator, a: float, b: float) -> float | None:
    """A standard normal truncated to ``[a, b]`` (``a <= 0`` or ``b <= 0``: the band's
    end nearest the mode is ``b``); None when the band lies beyond 1e154 standard
    deviations, where its draws are ``b`` to double precision."""
    pa, pb = float(ndtr(a)), float(ndtr(b))
    if pb > _TINY and pb - pa > _RESOLVED * pb:
        return float(ndtri(rng.uniform(pa, pb)))
    # the inverse CDF in logarithms: u = ndtr(b) * (1 - q * w), q the band's share of ndtr(b)
    w = float(rng.random())
    lpa, lpb = float(log_ndtr(a)), float(log_ndtr(b))
    if not math.isfinite(lpb):
        return None
    q = -math.expm1(lpa - lpb)
    if q < _RESOLVED:  # a band so narrow that the density is flat across it (to 1e-6)
        return a + (b - a) * w
    return float(ndtri_exp(lpb + math.log1p(-q * w)))


def _draw(rng: np.random.Generator, draw: Draw) -> float:
    if draw.distribution == "normal":
        return float(rng.normal(draw.mean, draw.std))
    if draw.distribution == "uniform":
        return _uniform(rng, draw.low, draw.high)
    # truncated normal by the inverse CDF, in the lower tail for accuracy
    a, b = (draw.low - draw.mean) / draw.std, (draw.high - draw.mean) / draw.std
    sign = 1.0
    if a > 0.0:
        a, b, sign = -b, -a, -1.0
    z = _truncnormal_z(rng, a, b)
    if z is None:  # the band's end nearest the mean
        return draw.high if sign > 0.0 else draw.low
    z = sign * z
    return min(max(draw.mean + draw.std * z, draw.low), draw.high)


def draw_values(spec: StudySpec, index: int) -> dict[str, float]:
    """The Monte Carlo values of flight ``index`` (from the master seed and the index)."""
    if not spec.draws:
        return {}
    rng = np.random.default_rng(np.random.SeedSequence(spec.seed, spawn_key=(index,)))
    values = {}
    for i, draw in enumerate(spec.draws):
        value = _draw(rng, draw)
        if not math.isfinite(value):  # check_draws rules this out; never a silent inf
            raise ValueError(f"draws.{i} ({draw.field}) drew {value} for flight {index}")
        values[draw.field] = value
    return values


def _lattice(spec: StudySpec, axis: Axis) -> list:
    """The points of a cross axis: its values, or for a refined axis the lattice with
    ``2**depth`` steps between consecutive values (the given values as given, the points
    ``a + (b - a) * k / 2**depth`` between them to 12 significant digits)."""
    points = axis.points
    if spec.refine is None or axis.field not in spec.refine.axes:
        return points
    steps = 2**spec.refine.depth
    out: list = []
    for a, b in zip(points, points[1:], strict=False):
        # the given value, then the points between, to 12 significant digits as ranges
        # are (0.4 reads as 0.4) unless that would merge two of them
        between = [a + (b - a) * (k / steps) for k in range(1, steps)]
        rounded = [float(f"{v:.12g}") for v in between]
        ladder = [a, *rounded, b]
        if not all(q > p for p, q in zip(ladder, ladder[1:], strict=False)):
            rounded = between
        out += [a, *rounded]
    out.append(points[-1])
    return out


@dataclass(frozen=True)
class Plan:
    """The flights of a study, computed per index (nothing is held per flight)."""

    spec: StudySpec
    dims: tuple[Dimension, ...]

    @classmethod
    def of(cls, spec: StudySpec) -> Plan:
        """The plan of ``spec`` (ValueError for draws that would not be finite:
        :func:`check_draws`)."""
        check_draws(spec)
        dims: list[Dimension] = []
        zipped: Dimension | None = None
        for axis in spec.axes:
            if axis.mode == "cross":
                dims.append(Dimension(axis.field, {axis.field: _lattice(spec, axis)}))
            elif zipped is None:
                zipped = Dimension(axis.field, {axis.field: axis.points})
                dims.append(zipped)
            else:
                zipped.coords[axis.field] = axis.points
        return cls(spec, tuple(dims))

    @property
    def refinement(self) -> Refinement | None:
        """The refinement of the map (None unless the study has ``[refine]``)."""
        refine = self.spec.refine
        if refine is None:
            return None
        names = [d.name for d in self.dims]
        dims = sorted(names.index(field) for field in refine.axes)
        return Refinement(self.shape, (dims[0], dims[1]), refine.depth, refine.range_threshold_m)

    @property
    def shape(self) -> tuple[int, ...]:
        """Points along each dimension."""
        return tuple(len(d) for d in self.dims)

    @property
    def samples(self) -> int:
        """Monte Carlo samples per grid point."""
        return self.spec.samples

    def __len__(self) -> int:
        return math.prod(self.shape) * self.samples

    def flight(self, index: int) -> Flight:
        """Flight ``index`` (0 <= index < len(plan))."""
        if not 0 <= index < len(self):
            raise IndexError(f"flight index {index} out of range (the study has {len(self)})")
        point, sample = divmod(index, self.samples)
        grid = []
        for n in reversed(self.shape):
            point, i = divmod(point, n)
            grid.append(i)
        grid = tuple(reversed(grid))
        values: dict[str, Any] = {}
        for dim, i in zip(self.dims, grid, strict=True):
            for field, points in dim.coords.items():
                values[field] = points[i]
        values.update(draw_values(self.spec, index))
        return Flight(index, grid, sample, values)

    def flights(self, skip: Container[int] = frozenset()) -> Iterator[Flight]:
        """Every flight in index order, but those in ``skip``."""
        for index in range(len(self)):
            if index not in skip:
                yield self.flight(index)
