"""A study's rows as arrays over its grid: the xarray Dataset and the filled outcome map.

:func:`grid_arrays` places the rows of one fidelity on the plan's grid (NaN / None where
no row is); :func:`to_dataset` makes it an ``xarray.Dataset`` with the grid axes of more
than one value as dimensions (a one-value axis is a scalar coordinate); :func:`map_dataset`
is the outcome map a user plots: for a refined study the points not flown are filled from
their leaf cell (:func:`slenderflight.study.refine.fill`), and with a fidelity ladder the
full-fidelity rows replace the screened ones where flown.
"""

from __future__ import annotations

import contextlib
from typing import Any

import numpy as np

from slenderflight.study.plan import Plan
from slenderflight.study.refine import FILLED_CATEGORICAL, FILLED_NUMERIC, Outcome, fill

FULL, SCREEN = "full", "screen"
FIDELITIES = (FULL, SCREEN)

__all__ = [
    "FIDELITIES",
    "FULL",
    "SCREEN",
    "filled_arrays",
    "grid_arrays",
    "map_dataset",
    "outcomes",
    "to_dataset",
]


def _shape(plan: Plan) -> tuple[int, ...]:
    return plan.shape + ((plan.samples,) if plan.samples > 1 else ())


def _rows(table, fidelity: str):
    return table[table["fidelity"] == fidelity]


def outcomes(table, fidelity: str) -> dict[int, Outcome]:
    """The refinement's view of each row of ``fidelity``: index -> :class:`Outcome`."""
    rows = _rows(table, fidelity)
    regions = rows["final_joint_region"] if "final_joint_region" in rows else [None] * len(rows)
    ranges = rows["range_m"] if "range_m" in rows else [None] * len(rows)
    out = {}
    for index, status, region, range_m in zip(
        rows["index"], rows["status"], regions, ranges, strict=True
    ):
        region = None if region is None or region is np.nan or region != region else region
        value = None if range_m is None or range_m != range_m else float(range_m)
        out[int(index)] = Outcome(status, region, value)
    return out


def grid_arrays(plan: Plan, table, fidelity: str) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The columns of the rows of ``fidelity`` as flat arrays over the plan (numeric ones
    float with NaN, others object with None where no row is), and the flown mask."""
    rows = _rows(table, fidelity)
    where = rows["index"].to_numpy(dtype=np.int64)
    n = len(plan)
    data: dict[str, np.ndarray] = {}
    axis_fields = {f for d in plan.dims for f in d.coords}
    for name in rows.columns:
        if (
            name in ("index", "fidelity")
            or name in axis_fields
            or name.startswith(("history_", "sample_"))
        ):
            continue  # the histories (lists of varying length) stay in the table
        column = rows[name]
        if column.dtype.kind in "fiu" or str(column.dtype) == "Int64":
            values = np.full(n, np.nan)
            values[where] = column.to_numpy(dtype=float, na_value=np.nan)
        else:
            values = np.full(n, None, dtype=object)
            found = column.to_numpy(dtype=object)
            found[column.isna().to_numpy()] = None  # pandas may give NaN for a missing str
            values[where] = found
        data[name] = values
    flown = np.zeros(n, dtype=bool)
    flown[where] = True
    return data, flown


def _dataset(plan: Plan, data: dict[str, np.ndarray], extra: dict[str, np.ndarray]):
    """The flat arrays over the plan as a Dataset: a dimension per grid dimension of more
    than one point (and ``sample``); a one-value axis is a fixed setting, a scalar
    coordinate (each field of a one-point zip group too)."""
    import xarray as xr

    wide = [d for d in plan.dims if len(d) > 1]
    shape = tuple(len(d) for d in wide) + ((plan.samples,) if plan.samples > 1 else ())
    dims = tuple(d.name for d in wide) + (("sample",) if plan.samples > 1 else ())
    coords: dict[str, Any] = {}
    for d in plan.dims:
        for field, values in d.coords.items():
            coords[field] = (d.name, np.asarray(values)) if len(d) > 1 else np.asarray(values[0])
    if plan.samples > 1:
        coords["sample"] = ("sample", np.arange(plan.samples))
    # dropping the one-point dimensions keeps the row-major order of the flat arrays
    variables = {name: (dims, v.reshape(shape)) for name, v in {**data, **extra}.items()}
    ds = xr.Dataset(variables, coords=coords)
    ds.attrs["study"] = plan.spec.name
    return ds


def to_dataset(plan: Plan, table, fidelity: str = FULL):
    """The rows of ``fidelity`` as an ``xarray.Dataset`` whose dimensions are the grid's
    of more than one point (named by the dotted field, a zip group by its first field) and
    ``sample`` for Monte Carlo; the zipped fields are coordinates along their dimension; a
    one-value axis (a fixed setting) is a scalar coordinate, not a dimension of length 1;
    missing flights are NaN / None."""
    data, _ = grid_arrays(plan, table, fidelity)
    return _dataset(plan, data, {})


def filled_arrays(plan: Plan, table, fidelity: str) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """:func:`grid_arrays` of ``fidelity`` with, for a refined study, the points not flown
    filled from their leaf cell (:data:`FILLED_NUMERIC` bilinearly,
    :data:`FILLED_CATEGORICAL` from the corners). A refinement that has not finished (its
    store lacks a point it needs) is left unfilled."""
    data, flown = grid_arrays(plan, table, fidelity)
    refinement = plan.refinement
    if refinement is not None and flown.any():
        shape = _shape(plan)
        lattice = {
            name: data[name].reshape(shape)
            for name in FILLED_NUMERIC + FILLED_CATEGORICAL
            if name in data
        }
        with contextlib.suppress(KeyError):
            fill(refinement, lattice, flown.reshape(shape), outcomes(table, fidelity).__getitem__)
    return data, flown


def map_dataset(plan: Plan, table):
    """The outcome map: every point of the grid with its best-known outcome.

    Variables: the columns of :func:`to_dataset`, ``flown`` (a flight was flown there, at
    either fidelity) and ``fidelity`` ("full", "screen", or None where filled). A refined
    study's points that were not flown are filled (:func:`filled_arrays`); with a ladder the
    map is the screened one, filled from the screen's refinement, overlaid with the
    full-fidelity rows where they were flown."""
    base = SCREEN if plan.spec.ladder is not None else FULL
    data, flown = filled_arrays(plan, table, base)
    fidelity = np.where(flown, base, None).astype(object)
    if base == SCREEN:
        full, full_flown = grid_arrays(plan, table, FULL)
        for name, values in full.items():
            if name in data:
                data[name][full_flown] = values[full_flown]
        fidelity[full_flown] = FULL
        flown = flown | full_flown
    return _dataset(plan, data, {"flown": flown, "fidelity": fidelity})
