"""Figures of a study (presentation only, no physics): the outcome map of a two-axis grid,
histograms of the flights' results and the dispersion of a Monte Carlo study's impacts.

Everything is computed in SI units; only the axes show kilometres. The figures are
:class:`matplotlib.figure.Figure` objects drawn by the Agg canvas (never registered with
``pyplot``, so no global figure state is left behind) and saved as PNG with the package
version (and, from :func:`plot_study`, the study spec as JSON) in the PNG text chunks.

* :func:`dispersion`: the impact statistics (mean, std, CEP, covariance ellipse);
* :func:`basin_boundaries`: the cell edges between neighbouring points whose final joint
  region differs;
* :func:`plot_outcome_map`, :func:`plot_histograms`, :func:`plot_dispersion`: one PNG each;
* :func:`plot_study`: the figures that fit a :class:`~slenderflight.study.run.StudyResult`.
"""

from __future__ import annotations

import itertools
import math
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.colors import BoundaryNorm, ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.patheffects import withStroke

from slenderflight.plots import plain_text, png_metadata
from slenderflight.study.maps import FULL
from slenderflight.study.run import OK_STATUSES

__all__ = [
    "MAX_MAP_FILES",
    "REGION_COLORS",
    "basin_boundaries",
    "dispersion",
    "one_row_per_index",
    "plot_dispersion",
    "plot_histograms",
    "plot_outcome_map",
    "plot_study",
]

#: Fixed colours of the final joint regions on the outcome map.
REGION_COLORS = {"lower": "tab:blue", "slack": "tab:orange", "upper": "tab:green"}
#: Colours of a cell whose flight failed, and of one with no result.
FAILED_COLOR, MISSING_COLOR, OTHER_COLOR = "0.6", "white", "tab:purple"
#: The most outcome maps :func:`plot_study` writes for one study (else a ValueError).
MAX_MAP_FILES = 24
#: Keys of :func:`dispersion`'s ``excluded`` for impacts without a range or flight time,
#: and for screened rows of an index that also has a full-fidelity row (a ladder).
NO_IMPACT_POINT = "impact without finite range_m and flight_time_s"
SUPERSEDED = "screened (superseded by the full-fidelity row)"
HISTOGRAM_COLUMNS = {  # column: (axis label, axis unit, scale from SI to the axis unit)
    "range_m": ("range", "km", 1e-3),
    "max_height_m": ("max height", "km", 1e-3),
    "flight_time_s": ("flight time", "s", 1.0),
    "joint_switches": ("joint contact switches", "", 1.0),
}


# ---------------------------------------------------------------- statistics
def _numbers(table, column: str) -> np.ndarray:
    """A table column as float, NaN where missing (pandas nullable types included)."""
    import pandas as pd

    return pd.to_numeric(table[column], errors="coerce").to_numpy(dtype=float, na_value=np.nan)


def _labels(values) -> np.ndarray:
    """An object array of strings, None where not a string (None, NaN, pandas NA)."""
    values = np.asarray(values, dtype=object)
    out = np.full(values.shape, None, dtype=object)
    for i, v in np.ndenumerate(values):
        if isinstance(v, str):
            out[i] = v
    return out


def one_row_per_index(table):
    """``table`` with one row per flight index: where a fidelity ladder left a screened
    and a full-fidelity row of one index, the full one (a table without ``fidelity`` is
    returned as it is); and the number of rows left out."""
    if "fidelity" not in table.columns or "index" not in table.columns or not len(table):
        return table, 0
    full = (table["fidelity"].to_numpy(dtype=object) != FULL).astype(int)
    order = np.lexsort((full, table["index"].to_numpy(dtype=np.int64)))
    rows = table.iloc[order]
    first = ~rows["index"].duplicated(keep="first").to_numpy()
    return rows[first], int((~first).sum())


def dispersion(table) -> dict:
    """Statistics of the impact points of a Monte Carlo study's ``table``.

    Over the rows with ``status == "impact"`` and finite ``range_m`` and
    ``flight_time_s``. The model is planar, so the impact point is the downrange distance
    (one coordinate) and the circular error probable about the mean impact point is the
    median of ``|range - mean range|`` (the radius about the mean holding half the
    impacts). Returns (SI units) ``n``, ``mean_range_m``, ``std_range_m`` (ddof = 1),
    ``cep_m``, ``mean_flight_time_s``, ``covariance`` (2 x 2 nested list, ddof = 1, of
    (range_m, flight_time_s)), ``ellipse_axes`` (the 1-sigma semi-axes [m-s plane], major
    first), ``ellipse_angle_deg`` (the major axis' angle from the range axis in the
    (range_m, flight_time_s) plane, in (-90, 90]; it depends on those units) and
    ``excluded`` (the rows left out, counted by status; impacts without a finite range or
    flight time under :data:`NO_IMPACT_POINT`). A screened row of an index that has a
    full-fidelity row (a ladder) is left out too, counted under :data:`SUPERSEDED`
    (:func:`one_row_per_index`). ValueError with fewer than 2 impacts.
    """
    missing = [c for c in ("status", "range_m", "flight_time_s") if c not in table.columns]
    if missing:
        raise ValueError(
            f"dispersion needs the columns status, range_m and flight_time_s; the table "
            f"lacks {', '.join(missing)} (a study with outputs.summary = false keeps no "
            "impact points)"
        )
    total = len(table)
    table, superseded = one_row_per_index(table)
    rng, t, keep = _impact_points(table)
    status = _labels(table["status"].to_numpy(dtype=object))
    excluded = Counter(
        NO_IMPACT_POINT if s == "impact" else ("missing" if s is None else s) for s in status[~keep]
    )
    if superseded:
        excluded[SUPERSEDED] = superseded
    n = int(keep.sum())
    if n < 2:
        raise ValueError(
            f"dispersion needs at least 2 impacts with a finite range and flight time; the "
            f"table has {n} of {total} rows (left out: {dict(sorted(excluded.items()))})"
        )
    r, t = rng[keep], t[keep]
    mean_r = float(r.mean())
    cov = np.cov(np.vstack([r, t]), ddof=1)
    values, vectors = np.linalg.eigh(cov)  # ascending
    major = vectors[:, -1]
    angle = math.degrees(math.atan2(major[1], major[0]))
    if angle > 90.0:
        angle -= 180.0
    elif angle <= -90.0:
        angle += 180.0
    return {
        "n": n,
        "mean_range_m": mean_r,
        "std_range_m": float(r.std(ddof=1)),
        "cep_m": float(np.median(np.abs(r - mean_r))),
        "mean_flight_time_s": float(t.mean()),
        "covariance": cov.tolist(),
        "ellipse_axes": [float(math.sqrt(max(v, 0.0))) for v in values[::-1]],
        "ellipse_angle_deg": float(angle),
        "excluded": dict(sorted(excluded.items())),
    }


def _impact_points(table) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The range [m], flight time [s] and the mask of the impacts with both finite."""
    status = _labels(table["status"].to_numpy(dtype=object))
    r, t = _numbers(table, "range_m"), _numbers(table, "flight_time_s")
    return r, t, (status == "impact") & np.isfinite(r) & np.isfinite(t)


# ---------------------------------------------------------------- the outcome map's grid
@dataclass
class _Map:
    """A two-axis map, indexed ``[ix, iy]``, coordinates ascending."""

    x: np.ndarray  # point positions (the values, or 0..n-1 for non-numeric axes)
    y: np.ndarray
    x_ticks: list[str] | None  # tick labels of a non-numeric axis
    y_ticks: list[str] | None
    region: np.ndarray  # object: str or None
    status: np.ndarray  # object: str or None
    range_m: np.ndarray | None
    flown: np.ndarray | None
    fixed: dict[str, Any] = field(default_factory=dict)  # the squeezed dimensions' values

    @property
    def x_edges(self) -> np.ndarray:
        return _edges(self.x)

    @property
    def y_edges(self) -> np.ndarray:
        return _edges(self.y)


def _edges(centres: np.ndarray) -> np.ndarray:
    """Cell edges: the midpoints between neighbouring points, the outer ones half a
    spacing beyond the end points (one point: +-0.5 about it)."""
    c = np.asarray(centres, dtype=float)
    if len(c) == 1:
        return np.array([c[0] - 0.5, c[0] + 0.5])
    mid = (c[:-1] + c[1:]) / 2.0
    return np.concatenate([[c[0] - (c[1] - c[0]) / 2.0], mid, [c[-1] + (c[-1] - c[-2]) / 2.0]])


def _scalar(value) -> Any:
    return value.item() if hasattr(value, "item") else value


def _prepare(ds, x: str, y: str) -> _Map:
    """``ds`` reduced to the ``x``-``y`` grid (length-1 dimensions squeezed, numeric axes
    sorted ascending); ``fixed`` holds the scalar coordinates (the one-value axes of a
    study) and the squeezed dimensions' values."""
    if x == y:
        raise ValueError(f"x and y must be two different dimensions; got {x!r} twice")
    for name in (x, y):
        if name not in ds.dims:
            raise ValueError(f"{name!r} is not a dimension of the dataset ({', '.join(ds.dims)})")
    if "final_joint_region" not in ds:
        raise ValueError(
            "the dataset has no final_joint_region (a study with outputs.summary = false "
            "keeps no outcome)"
        )
    others = [d for d in ds.dims if d not in (x, y)]
    wide = [f"{d} ({ds.sizes[d]})" for d in others if ds.sizes[d] > 1]
    if wide:
        raise ValueError(
            f"the outcome map has the two dimensions {x!r} and {y!r}; select one value of "
            f"{', '.join(wide)} first (ds.isel)"
        )
    fixed = {name: _scalar(c.values) for name, c in ds.coords.items() if c.ndim == 0}
    fixed.update({d: _scalar(ds[d].values[0]) for d in others})
    ds = ds.isel({d: 0 for d in others})
    axes = {}
    for name in (x, y):
        values = np.asarray(ds[name].values)
        if values.dtype.kind in "iuf":
            if np.any(np.diff(values) <= 0) and name in ds.coords:
                ds = ds.sortby(name)
                values = np.asarray(ds[name].values)
            axes[name] = (values.astype(float), None)
        else:  # strings or booleans: evenly spaced, labelled
            axes[name] = (np.arange(len(values), dtype=float), [str(v) for v in values])

    def grid(name: str) -> np.ndarray | None:
        if name not in ds:
            return None
        da = ds[name]
        if set(da.dims) != {x, y}:
            raise ValueError(f"{name} has the dimensions {da.dims}; expected {x!r} and {y!r}")
        return da.transpose(x, y).values

    region = _labels(grid("final_joint_region"))
    status = grid("status")
    status = np.full(region.shape, None, dtype=object) if status is None else _labels(status)
    range_m = grid("range_m")
    flown = grid("flown")
    return _Map(
        x=axes[x][0],
        y=axes[y][0],
        x_ticks=axes[x][1],
        y_ticks=axes[y][1],
        region=region,
        status=status,
        range_m=None if range_m is None else np.asarray(range_m, dtype=float),
        flown=None if flown is None else np.asarray(flown, dtype=bool),
        fixed=fixed,
    )


def _segments(region: np.ndarray, xe: np.ndarray, ye: np.ndarray) -> list:
    """The cell edges between neighbours (along x, then along y) that both have a region
    and whose regions differ."""
    out = []
    nx, ny = region.shape
    for i in range(nx - 1):
        for j in range(ny):
            a, b = region[i, j], region[i + 1, j]
            if a is not None and b is not None and a != b:
                out.append(((float(xe[i + 1]), float(ye[j])), (float(xe[i + 1]), float(ye[j + 1]))))
    for i in range(nx):
        for j in range(ny - 1):
            a, b = region[i, j], region[i, j + 1]
            if a is not None and b is not None and a != b:
                out.append(((float(xe[i]), float(ye[j + 1])), (float(xe[i + 1]), float(ye[j + 1]))))
    return out


def basin_boundaries(ds, x: str, y: str) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """The basin boundaries of an outcome map: one segment ``((x0, y0), (x1, y1))`` per
    cell edge between two neighbouring points (along ``x`` or ``y``) whose
    ``final_joint_region`` differs, both having one (a failed or missing point bounds no
    basin). The cell edges are the midpoints between the coordinate values (which may be
    non-uniform; numeric axes are sorted ascending, a non-numeric axis is placed at
    0, 1, 2, ...), the outer edges half a spacing beyond the end points. Dimensions other
    than ``x`` and ``y`` must have length 1."""
    m = _prepare(ds, x, y)
    return _segments(m.region, m.x_edges, m.y_edges)


# ---------------------------------------------------------------- saving
def _new_figure(**kwargs) -> Figure:
    fig = Figure(layout="constrained", **kwargs)
    FigureCanvasAgg(fig)
    return fig


def _metadata(title: str, spec=None) -> dict[str, str]:
    meta = png_metadata()
    meta["Title"] = title
    if spec is not None:
        meta["Description"] = spec.model_dump_json()
    return meta


def _save(fig: Figure, path, title: str, spec=None) -> Path:
    path = Path(path)
    fig.savefig(path, dpi=120, format="png", metadata=_metadata(title, spec))
    return path


def _set_ticks(ax, m: _Map) -> None:
    if m.x_ticks is not None:
        ax.set_xticks(m.x, m.x_ticks)
    if m.y_ticks is not None:
        ax.set_yticks(m.y, m.y_ticks)


def _fmt(value) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)


# ---------------------------------------------------------------- figures
def plot_outcome_map(ds, x: str, y: str, path, title: str | None = None) -> Path:
    """The outcome map of a two-axis grid: the final joint region (left) and the range in
    km (right), with the basin boundaries (:func:`basin_boundaries`) on both.

    ``ds`` has the dimensions ``x`` and ``y`` (any other of length 1) and the variables
    ``final_joint_region``, ``range_m`` [m] and ``status`` (optionally ``flown``: where a
    flight was flown; the other points were filled in). A cell is coloured by its region,
    grey where the flight failed (a status other than impact or max_time) and white where
    there is no result. Where ``flown`` is not all true, the flown points are black dots
    and the title counts them. Saved as a PNG at ``path``, which is returned.
    """
    return _outcome_map(ds, x, y, path, title)


def _outcome_map(ds, x, y, path, title, spec=None) -> Path:
    m = _prepare(ds, x, y)
    if m.range_m is None:
        raise ValueError("the dataset has no range_m")
    categories = list(REGION_COLORS)
    others = sorted({r for r in m.region.ravel() if r is not None and r not in REGION_COLORS})
    codes = np.empty(m.region.shape, dtype=float)
    failed = np.zeros(m.region.shape, dtype=bool)
    for index, region in np.ndenumerate(m.region):
        status = m.status[index]
        if region in REGION_COLORS:
            codes[index] = categories.index(region)
        elif region is not None:
            codes[index] = 3  # a region this figure does not know
        elif status is not None and status not in OK_STATUSES:
            codes[index], failed[index] = 4, True
        else:
            codes[index] = 5
    colors = [*REGION_COLORS.values(), OTHER_COLOR, FAILED_COLOR, MISSING_COLOR]
    cmap = ListedColormap(colors)
    norm = BoundaryNorm(np.arange(len(colors) + 1) - 0.5, len(colors))
    xe, ye = m.x_edges, m.y_edges
    segments = _segments(m.region, xe, ye)

    fig = _new_figure(figsize=(12.5, 5.0))
    ax_region, ax_range = fig.subplots(1, 2)
    ax_region.pcolormesh(xe, ye, codes.T, cmap=cmap, norm=norm, edgecolors="none")
    handles = [Patch(facecolor=c, edgecolor="0.3", label=r) for r, c in REGION_COLORS.items()]
    if others:
        handles.append(Patch(facecolor=OTHER_COLOR, edgecolor="0.3", label=", ".join(others)))
    if failed.any():
        handles.append(Patch(facecolor=FAILED_COLOR, edgecolor="0.3", label="failed"))
    if (codes == 5).any():
        handles.append(Patch(facecolor=MISSING_COLOR, edgecolor="0.3", label="no result"))
    ax_region.set_title("final joint region")

    km = m.range_m / 1e3
    finite = np.isfinite(km)
    mesh = ax_range.pcolormesh(
        xe,
        ye,
        np.ma.masked_invalid(km).T,
        cmap="viridis",
        vmin=float(km[finite].min()) if finite.any() else 0.0,
        vmax=float(km[finite].max()) if finite.any() else 1.0,
        edgecolors="none",
    )
    if failed.any():
        ax_range.pcolormesh(
            xe, ye, np.ma.masked_where(~failed, failed).T, cmap=ListedColormap([FAILED_COLOR])
        )
    fig.colorbar(mesh, ax=ax_range, label="range [km]")
    ax_range.set_title("range" if finite.any() else "range (no flight has one)")

    for ax in (ax_region, ax_range):
        lines = LineCollection(segments, colors="k", linewidths=1.2)
        lines.set_path_effects([withStroke(linewidth=2.6, foreground="white")])
        ax.add_collection(lines)
        ax.set_xlim(xe[0], xe[-1])
        ax.set_ylim(ye[0], ye[-1])
        ax.set_xlabel(plain_text(x))
        ax.set_ylabel(plain_text(y))
        _set_ticks(ax, m)
    if segments:
        handles.append(Line2D([], [], color="k", lw=1.2, label="basin boundary"))

    subtitle = [f"{d} = {_fmt(v)}" for d, v in m.fixed.items()]
    if m.flown is not None and not m.flown.all():
        ix, iy = np.nonzero(m.flown)
        dots = ax_region.scatter(m.x[ix], m.y[iy], s=4, c="k", linewidths=0, label="flown")
        subtitle.append(f"flown {int(m.flown.sum())} of {m.flown.size} grid points")
        handles.append(dots)
    ax_region.legend(
        handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False
    )
    name = ds.attrs.get("study")
    text = title if title is not None else (f"{name}: outcome map" if name else "outcome map")
    if subtitle:
        text = f"{text}\n{', '.join(subtitle)}"
    fig.suptitle(plain_text(text))
    return _save(fig, path, text, spec)


def _histogram_panels(table) -> list[tuple[str, Any]]:
    """The panels :func:`plot_histograms` can draw: (column, values) or ("outcome", counts)."""
    table, _ = one_row_per_index(table)
    panels: list[tuple[str, Any]] = []
    for column in HISTOGRAM_COLUMNS:
        if column in table.columns:
            values = _numbers(table, column)
            values = values[np.isfinite(values)]
            if values.size:
                panels.append((column, values))
    if len(table) and ("final_joint_region" in table.columns or "status" in table.columns):
        n = len(table)
        region = _labels(
            table["final_joint_region"].to_numpy(dtype=object)
            if "final_joint_region" in table.columns
            else np.full(n, None, dtype=object)
        )
        status = _labels(
            table["status"].to_numpy(dtype=object)
            if "status" in table.columns
            else np.full(n, None, dtype=object)
        )
        labels = [
            r if r is not None else (s if s is not None else "no result")
            for r, s in zip(region, status, strict=True)
        ]
        counts = Counter(labels)
        order = [*REGION_COLORS, *OK_STATUSES]
        ordered = {k: counts[k] for k in order if k in counts}
        ordered.update({k: counts[k] for k in sorted(counts) if k not in ordered})
        panels.append(("outcome", ordered))
    return panels


def plot_histograms(table, path, title: str | None = None) -> Path:
    """Histograms of ``range_m`` and ``max_height_m`` (km), ``flight_time_s`` and
    ``joint_switches`` over the rows that have them, and a bar chart of the outcomes (the
    final joint region, or the status of a flight without one), one row per flight index
    (:func:`one_row_per_index`). Columns the table lacks are left out; ValueError if
    nothing is left to plot. Saved as a PNG at ``path``."""
    return _histograms(table, path, title)


def _histograms(table, path, title, spec=None) -> Path:
    panels = _histogram_panels(table)
    if not panels:
        raise ValueError(
            "nothing to plot: the table has no rows with range_m, max_height_m, "
            "flight_time_s, joint_switches, final_joint_region or status"
        )
    ncols = min(3, len(panels))
    nrows = math.ceil(len(panels) / ncols)
    fig = _new_figure(figsize=(4.2 * ncols, 3.4 * nrows))
    axes = np.atleast_1d(fig.subplots(nrows, ncols)).ravel()
    for ax, (column, data) in zip(axes, panels, strict=False):
        if column == "outcome":
            names = list(data)
            colors = [REGION_COLORS.get(k, FAILED_COLOR) for k in names]
            for k in range(len(names)):
                if names[k] in OK_STATUSES:
                    colors[k] = "0.85"
            ax.bar(range(len(names)), list(data.values()), color=colors, edgecolor="0.3")
            ax.set_xticks(range(len(names)), [plain_text(k) for k in names], rotation=30)
            ax.set_ylabel("flights")
            ax.set_title(f"outcome ({sum(data.values())} flights)")
            continue
        label, unit, scale = HISTOGRAM_COLUMNS[column]
        values = data * scale
        if column == "joint_switches" and values.max() - values.min() <= 60:
            bins = np.arange(values.min() - 0.5, values.max() + 1.5)
        else:
            bins = int(min(40, max(5, round(math.sqrt(values.size)))))
        ax.hist(values, bins=bins, color="tab:blue", edgecolor="white", linewidth=0.5)
        ax.set_xlabel(f"{label} [{unit}]" if unit else label)
        ax.set_ylabel("flights")
        ax.set_title(f"n = {values.size}, mean {values.mean():.4g} {unit}".rstrip(), fontsize=9)
        ax.grid(True, alpha=0.3)
    for ax in axes[len(panels) :]:
        ax.set_visible(False)
    text = title if title is not None else "study results"
    fig.suptitle(plain_text(text))
    return _save(fig, path, text, spec)


def _ellipse(d: dict, k: float, points: int = 181) -> tuple[np.ndarray, np.ndarray]:
    """The ``k``-sigma covariance ellipse of :func:`dispersion` [m, s]."""
    a, b = d["ellipse_axes"]
    phi = math.radians(d["ellipse_angle_deg"])
    theta = np.linspace(0.0, 2.0 * math.pi, points)
    u, w = k * a * np.cos(theta), k * b * np.sin(theta)
    r = d["mean_range_m"] + u * math.cos(phi) - w * math.sin(phi)
    t = d["mean_flight_time_s"] + u * math.sin(phi) + w * math.cos(phi)
    return r, t


def plot_dispersion(table, path, title: str | None = None) -> Path:
    """The impact points of a Monte Carlo study: range (km) against flight time (s), the
    mean point, the 1- and 2-sigma covariance ellipses and mean +- CEP (:func:`dispersion`),
    with n, mean, std and CEP in a text box. Saved as a PNG at ``path``."""
    return _dispersion(table, path, title)


def _dispersion(table, path, title, spec=None) -> Path:
    d = dispersion(table)
    r, t, keep = _impact_points(one_row_per_index(table)[0])
    fig = _new_figure(figsize=(7.5, 5.5))
    ax = fig.subplots()
    ax.scatter(r[keep] / 1e3, t[keep], s=8, alpha=0.6, color="tab:blue", label="impacts")
    for k, style in ((1.0, "-"), (2.0, "--")):
        er, et = _ellipse(d, k)
        ax.plot(er / 1e3, et, style, color="tab:red", lw=1.0, label=f"{k:g}-sigma ellipse")
    mean_km = d["mean_range_m"] / 1e3
    ax.plot([mean_km], [d["mean_flight_time_s"]], "k+", ms=12, mew=2, label="mean")
    for sign in (-1.0, 1.0):
        ax.axvline(
            mean_km + sign * d["cep_m"] / 1e3,
            color="k",
            lw=0.8,
            ls=":",
            label="mean +- CEP" if sign < 0 else None,
        )
    lines = [
        f"n = {d['n']}",
        f"mean = {d['mean_range_m'] / 1e3:.4f} km",
        f"std = {d['std_range_m'] / 1e3:.4f} km",
        f"CEP = {d['cep_m'] / 1e3:.4f} km",
        f"mean flight time = {d['mean_flight_time_s']:.3f} s",
    ]
    if d["excluded"]:
        left = ", ".join(f"{k}: {v}" for k, v in d["excluded"].items())
        lines.append(plain_text(f"left out: {left}"))
    ax.text(
        0.02,
        0.98,
        "\n".join(lines),
        transform=ax.transAxes,
        va="top",
        fontsize=8,
        bbox={"boxstyle": "round", "facecolor": "white", "alpha": 0.85},
    )
    ax.set_xlabel("range [km]")
    ax.set_ylabel("flight time [s]")
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(True, alpha=0.3)
    text = title if title is not None else "impact dispersion"
    first, newline, below = text.partition("\n")  # the counts on the title's first line
    fig.suptitle(plain_text(f"{first} (n = {d['n']}, CEP {d['cep_m']:.4g} m){newline}{below}"))
    return _save(fig, path, text, spec)


# ---------------------------------------------------------------- a whole study
def _over_samples(ds):
    """A map dataset without its ``sample`` dimension: per grid point the most frequent
    final region of its samples (ties: lower, slack, upper, then by name), the mean range
    of the samples that have one, a failed status where no sample has a region and one
    failed, and ``flown`` where any sample was flown."""
    if "sample" not in ds.dims:
        return ds
    samples = ds.sizes["sample"]
    region = ds["final_joint_region"].transpose(..., "sample")
    status = ds["status"].transpose(..., "sample") if "status" in ds else None
    regions = _labels(region.values)
    statuses = None if status is None else _labels(status.values)
    out_region = np.full(regions.shape[:-1], None, dtype=object)
    out_status = np.full(regions.shape[:-1], None, dtype=object)
    rank = {r: k for k, r in enumerate(REGION_COLORS)}
    for index in np.ndindex(out_region.shape):
        counts = Counter(r for r in regions[index] if r is not None)
        if counts:
            out_region[index] = min(counts, key=lambda r: (-counts[r], rank.get(r, 3), r))
        if statuses is not None:
            found = [s for s in statuses[index] if s is not None]
            failed = [s for s in found if s not in OK_STATUSES]
            if counts or not failed:
                found = Counter(found).most_common(1)
                out_status[index] = found[0][0] if found else None
            else:
                out_status[index] = failed[0]
    dims = region.dims[:-1]
    reduced = ds.isel(sample=0, drop=True)
    reduced["final_joint_region"] = (dims, out_region)
    reduced["status"] = (dims, out_status)
    if "range_m" in ds:
        values = ds["range_m"].transpose(*dims, "sample").values
        finite = np.isfinite(values)
        count = finite.sum(axis=-1)
        total = np.where(finite, values, 0.0).sum(axis=-1)
        mean = np.full(count.shape, np.nan)
        np.divide(total, count, out=mean, where=count > 0)
        reduced["range_m"] = (dims, mean)
    if "flown" in ds:
        reduced["flown"] = ds["flown"].any("sample")
    reduced.attrs.update(ds.attrs, samples=samples)
    return reduced


def plot_study(result, out_dir) -> list[Path]:
    """The figures of a study (a :class:`~slenderflight.study.run.StudyResult`) into the
    existing directory ``out_dir``, returned in this order:

    * ``outcome_map.png`` when the plan has at least two dimensions of more than one point
      (the first two are the map's axes) and the rows keep the summary; with more such
      dimensions one map per combination of the others' values, ``outcome_map-<k>.png``
      (k = 0, 1, ... in row-major order; the values in the title), at most
      :data:`MAX_MAP_FILES` (else a ValueError, before anything is written). With Monte
      Carlo samples, each grid point shows its samples' most frequent region and mean range;
    * ``histograms.png`` when anything is plottable;
    * ``dispersion.png`` for a Monte Carlo study (samples > 1 or draws) with at least two
      impacts.
    """
    out_dir = Path(out_dir)
    plan, table = result.plan, result.table
    spec = plan.spec
    name = spec.name
    written: list[Path] = []
    wide = [d for d in plan.dims if len(d) > 1]
    if len(wide) >= 2 and "final_joint_region" in table.columns and "range_m" in table.columns:
        x, y, rest = wide[0].name, wide[1].name, wide[2:]
        combos = math.prod(len(d) for d in rest)
        if combos > MAX_MAP_FILES:
            raise ValueError(
                f"the study has {combos} combinations of {', '.join(d.name for d in rest)} "
                f"besides the map's axes {x} and {y}; at most {MAX_MAP_FILES} outcome maps "
                "are drawn: slice the study (ds.isel on StudyResult.map_dataset()) and "
                "call plot_outcome_map per slice"
            )
        ds = _over_samples(result.map_dataset())
        samples = f" (per point: most frequent region, mean range of {plan.samples} samples)"
        note = samples if plan.samples > 1 else ""
        if not rest:
            path = out_dir / "outcome_map.png"
            written.append(_outcome_map(ds, x, y, path, f"{name}: outcome map{note}", spec))
        else:
            ranges = [range(len(d)) for d in rest]
            for k, picks in enumerate(itertools.product(*ranges)):
                at_k = {d.name: i for d, i in zip(rest, picks, strict=True)}
                part = ds.isel(at_k)
                at = ", ".join(f"{d.name} = {_fmt(_scalar(part[d.name].values))}" for d in rest)
                part = ds.isel(at_k, drop=True)  # in the title's "at", not again below it
                path = out_dir / f"outcome_map-{k}.png"
                text = f"{name}: outcome map at {at}{note}"
                written.append(_outcome_map(part, x, y, path, text, spec))
    fixed = _fixed_settings(plan)
    if _histogram_panels(table):
        path = out_dir / "histograms.png"
        flights = len(one_row_per_index(table)[0])
        written.append(_histograms(table, path, f"{name}: {flights} flights{fixed}", spec))
    if (plan.samples > 1 or spec.draws) and _impact_count(table) >= 2:
        path = out_dir / "dispersion.png"
        written.append(_dispersion(table, path, f"{name}: impact dispersion{fixed}", spec))
    return written


def _fixed_settings(plan) -> str:
    """The one-value axes of ``plan`` (fixed settings) as a title's second line,
    ``"\nfield = value, ..."``, or ``""``."""
    shown = [f"{f} = {_fmt(v[0])}" for d in plan.dims if len(d) == 1 for f, v in d.coords.items()]
    return f"\n{', '.join(shown)}" if shown else ""


def _impact_count(table) -> int:
    """The impacts :func:`dispersion` would use (0 without the summary columns)."""
    if not {"status", "range_m", "flight_time_s"} <= set(table.columns):
        return 0
    return int(_impact_points(one_row_per_index(table)[0])[2].sum())
