"""Adaptive refinement of two-axis maps: fly where the answer changes.

A refined study names two of its cross axes and a depth ``D``. Between two consecutive
values ``a < b`` of a refined axis the plan holds the ``2**D - 1`` points
``a + (b - a) * k / 2**D``: the *lattice*, the uniform grid the map is equivalent to. The
given values are level 0. A cell is a square of ``h x h`` lattice steps (``h = 2**D`` at
level 0); its four corners are flown, and it is split into four cells of ``h / 2`` (five new
points: the edge midpoints and the centre) when its corners *disagree*:

* their statuses differ, or their final joint regions differ, or
* a range threshold is given and the corners' ranges differ by more than it (or a range
  is missing at one corner only).

Cells of one step (``h = 1``) are not split. A cell that was not split is looked at again
after each later round: when a point flown since on one of its edges (a corner of a finer
neighbour) disagrees with its corners, it is split too, so a curved boundary that leaves a
coarse cell's corners on one side but crosses its edge is followed. Every other dimension
of the study (a thrust axis, say) is a separate map, refined on its own. The decisions depend on the
flown outcomes and on which points were asked for in which round, so a resumed or
repeated study refines the same cells, and :meth:`Refinement.leaves` replays them from the
store.

A point inside a leaf cell that was not flown is filled from the cell's corners
(:func:`fill`): bilinear in the lattice (so in the axis values) for the numeric outcomes;
the region and status of the corners, which agree in every leaf that has interior points.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

import numpy as np

__all__ = ["Cell", "Outcome", "Refinement", "disagree", "fill", "FILLED_NUMERIC"]

#: The numeric outcome variables filled bilinearly inside leaf cells.
FILLED_NUMERIC = (
    "range_m",
    "max_height_m",
    "flight_time_s",
    "impact_speed_m_s",
    "time_lower_s",
    "time_slack_s",
    "time_upper_s",
)
#: The categorical outcome variables taken from the (agreeing) corners.
FILLED_CATEGORICAL = ("status", "final_joint_region")


@dataclass(frozen=True)
class Outcome:
    """What refinement compares at a point: status, final joint region, range [m]."""

    status: str
    region: str | None
    range_m: float | None


@dataclass(frozen=True)
class Cell:
    """A cell of one map: ``outer`` is the grid index of the other dimensions (the refined
    positions hold 0), ``(i, j)`` the lattice index of its lower corner, ``h`` its size."""

    outer: tuple[int, ...]
    i: int
    j: int
    h: int


def disagree(corners: Iterable[Outcome], threshold: float | None) -> bool:
    """Whether a cell with these corner outcomes is split (see the module docstring)."""
    corners = list(corners)
    if len({c.status for c in corners}) > 1 or len({c.region for c in corners}) > 1:
        return True
    if threshold is None:
        return False
    ranges = [c.range_m for c in corners]
    finite = [r for r in ranges if r is not None and math.isfinite(r)]
    if not finite:
        return False
    if len(finite) < len(ranges):
        return True
    return max(finite) - min(finite) > threshold


class Refinement:
    """The refinement of the dimensions ``dims = (a, b)`` of a grid of ``shape`` (the
    lattice's shape: every refined dimension has ``(n - 1) * 2**depth + 1`` points)."""

    def __init__(
        self,
        shape: tuple[int, ...],
        dims: tuple[int, int],
        depth: int,
        threshold: float | None = None,
    ) -> None:
        self.shape = tuple(int(n) for n in shape)
        self.dims = (int(dims[0]), int(dims[1]))
        self.depth = int(depth)
        self.threshold = threshold
        self.stride = 2**self.depth
        for d in self.dims:
            if (self.shape[d] - 1) % self.stride or self.shape[d] < 2:
                raise ValueError(
                    f"dimension {d} has {self.shape[d]} points: not (n - 1) * 2**depth + 1"
                )
        self._strides = np.cumprod((1,) + self.shape[::-1])[:-1][::-1]

    # ------------------------------------------------------------------ geometry
    def index(self, outer: tuple[int, ...], i: int, j: int) -> int:
        """The flat (row-major) index of lattice point ``(i, j)`` of map ``outer``."""
        grid = list(outer)
        grid[self.dims[0]], grid[self.dims[1]] = i, j
        return int(np.dot(self._strides, grid))

    def outers(self) -> list[tuple[int, ...]]:
        """The grid index of each map (the other dimensions' combinations)."""
        ranges = [range(1) if d in self.dims else range(n) for d, n in enumerate(self.shape)]
        return list(itertools.product(*ranges))

    def initial_cells(self) -> list[Cell]:
        """Every level-0 cell of every map."""
        s = self.stride
        na, nb = (self.shape[d] - 1 for d in self.dims)
        return [
            Cell(outer, i, j, s)
            for outer in self.outers()
            for i in range(0, na, s)
            for j in range(0, nb, s)
        ]

    def corners(self, cell: Cell) -> tuple[int, int, int, int]:
        """The flat indices of the corners (i, j), (i, j+h), (i+h, j), (i+h, j+h)."""
        i, j, h = cell.i, cell.j, cell.h
        return (
            self.index(cell.outer, i, j),
            self.index(cell.outer, i, j + h),
            self.index(cell.outer, i + h, j),
            self.index(cell.outer, i + h, j + h),
        )

    def points(self, cells: Iterable[Cell]) -> list[int]:
        """The sorted flat indices of the corners of ``cells``."""
        return sorted({p for cell in cells for p in self.corners(cell)})

    @staticmethod
    def children(cell: Cell) -> list[Cell]:
        """The four cells of half the size."""
        k = cell.h // 2
        return [Cell(cell.outer, cell.i + di, cell.j + dj, k) for di in (0, k) for dj in (0, k)]

    # ------------------------------------------------------------------ decisions
    def _edges(self, cell: Cell) -> list[int]:
        """The lattice points on the edges of ``cell``, corners excluded."""
        i, j, h = cell.i, cell.j, cell.h
        points = []
        for k in range(1, h):
            points += [
                self.index(cell.outer, i + k, j),
                self.index(cell.outer, i + k, j + h),
                self.index(cell.outer, i, j + k),
                self.index(cell.outer, i + h, j + k),
            ]
        return points

    def _splits(self, cell: Cell, outcome, requested: set[int]) -> bool:
        """Whether ``cell`` is split: its corners disagree, or a point already asked for on
        one of its edges (a corner of a finer neighbour) disagrees with them."""
        if cell.h == 1:
            return False
        corners = [outcome(p) for p in self.corners(cell)]
        if disagree(corners, self.threshold):
            return True
        return any(
            disagree(corners + [outcome(p)], self.threshold)
            for p in self._edges(cell)
            if p in requested
        )

    def _rounds(
        self,
        outcome: Callable[[int], Outcome],
        evaluate: Callable[[list[int]], None] | None = None,
    ) -> tuple[list[Cell], set[int], int]:
        """Refine round by round: the corners of the round's cells are asked for (and with
        ``evaluate`` flown); then every cell of the round, and every leaf of an earlier
        round, that :meth:`_splits` is replaced by its four children, which make the next
        round. Returns the leaves, the points asked for, and the number of rounds."""
        active, leaves = self.initial_cells(), []
        requested: set[int] = set()
        rounds = 0
        while active:
            points = self.points(active)
            if evaluate is not None:
                evaluate(points)
            requested.update(points)
            rounds += 1
            split, kept = [], []
            for cell in leaves + active:
                (split if self._splits(cell, outcome, requested) else kept).append(cell)
            leaves = kept
            active = [child for cell in split for child in self.children(cell)]
        return leaves, requested, rounds

    def run(
        self,
        evaluate: Callable[[list[int]], None],
        outcome: Callable[[int], Outcome],
    ) -> int:
        """Refine: ``evaluate(indices)`` must make ``outcome(i)`` known for each of them
        (it is given every corner of the round, flown or not). Returns the rounds run."""
        return self._rounds(outcome, evaluate)[2]

    def leaves(self, outcome: Callable[[int], Outcome]) -> list[Cell]:
        """The cells that were not split, replayed from the outcomes (KeyError if a point
        the refinement needed is missing)."""
        return self._rounds(outcome)[0]

    def requested(self, outcome: Callable[[int], Outcome]) -> set[int]:
        """Every point the refinement asks for, replayed (KeyError if one is missing)."""
        return self._rounds(outcome)[1]


def fill(
    refinement: Refinement,
    arrays: Mapping[str, np.ndarray],
    flown: np.ndarray,
    outcome: Callable[[int], Outcome],
) -> None:
    """Fill, in place, the points of every leaf cell that were not flown: ``arrays`` holds
    lattice-shaped arrays (numeric ones from :data:`FILLED_NUMERIC`, object ones from
    :data:`FILLED_CATEGORICAL`); ``flown`` is the boolean lattice of flown points."""
    a, b = refinement.dims
    for cell in refinement.leaves(outcome):
        if cell.h == 1:
            continue  # no point of a one-step cell is left to fill
        where: list = list(cell.outer)
        where[a] = slice(cell.i, cell.i + cell.h + 1)
        where[b] = slice(cell.j, cell.j + cell.h + 1)
        where = tuple(where)
        block_flown = flown[where]  # 2-D: (a, b) in that order since a < b
        if block_flown.all():
            continue
        todo = ~block_flown
        u = np.arange(cell.h + 1) / cell.h
        w00 = np.outer(1 - u, 1 - u)
        w01 = np.outer(1 - u, u)
        w10 = np.outer(u, 1 - u)
        w11 = np.outer(u, u)
        corner = [(0, 0), (0, -1), (-1, 0), (-1, -1)]
        for values in arrays.values():
            block = values[where]
            c = [block[k] for k in corner]
            if values.dtype == object:
                if len({repr(v) for v in c}) == 1:
                    block[todo] = c[0]
            else:
                filled = w00 * c[0] + w01 * c[1] + w10 * c[2] + w11 * c[3]
                block[todo] = filled[todo]
