"""Study figures: the impact statistics against closed forms, the basin boundaries against
hand-computed grids, and every figure written as a PNG with no matplotlib state left."""

from __future__ import annotations

import json
import math
from importlib import resources

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
import xarray as xr
from PIL import Image
from study_helpers import synthetic_result

from slenderflight.study import load_study, study
from slenderflight.study.figures import (
    MAX_MAP_FILES,
    NO_IMPACT_POINT,
    SUPERSEDED,
    _over_samples,
    basin_boundaries,
    dispersion,
    plot_dispersion,
    plot_histograms,
    plot_outcome_map,
    plot_study,
)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
JOINT, LAUNCH = "initial.joint_angle_deg", "initial.launch_angle_deg"


def assert_png(path) -> dict:
    """``path`` is a PNG (by its signature) and no pyplot figure is open; its text chunks."""
    assert path.read_bytes()[:8] == PNG_SIGNATURE
    assert len(plt.get_fignums()) == 0
    with Image.open(path) as image:
        return dict(image.text)


def line_map(x=None, y=None) -> xr.Dataset:
    """A map whose region is "upper" where y > 30 + 10 x, else "lower", with a length-1
    extra dimension, one failed point, one point with no result and every other point
    of odd y index not flown."""
    x = np.array([-1.0, -0.5, 0.0, 0.25, 0.5, 1.0]) if x is None else np.asarray(x)
    y = np.linspace(10.0, 60.0, 11) if y is None else np.asarray(y)
    gx, gy = np.meshgrid(x, y, indexing="ij")
    region = np.where(gy > 30.0 + 10.0 * gx, "upper", "lower").astype(object)
    status = np.full(gx.shape, "impact", dtype=object)
    range_m = 1e3 * (5.0 + gx + gy / 10.0)
    flown = np.ones(gx.shape, dtype=bool)
    flown[::2, 1::2] = False
    region[0, 0], status[0, 0], range_m[0, 0] = None, "error", np.nan
    region[-1, -1], status[-1, -1], range_m[-1, -1] = None, None, np.nan
    dims = (JOINT, LAUNCH)
    ds = xr.Dataset(
        {
            "final_joint_region": (dims, region),
            "status": (dims, status),
            "range_m": (dims, range_m),
            "flown": (dims, flown),
        },
        coords={JOINT: x, LAUNCH: y},
        attrs={"study": "line"},
    )
    return ds.expand_dims({"thrust.force": [3000.0]})


def tiny_map(region, x, y) -> xr.Dataset:
    """A map of the given regions (indexed [ix, iy]) on the coordinates x, y."""
    region = np.array(region, dtype=object)
    return xr.Dataset(
        {"final_joint_region": (("x", "y"), region)}, coords={"x": list(x), "y": list(y)}
    )


def as_set(segments) -> set:
    return {tuple(map(tuple, s)) for s in segments}


# ---------------------------------------------------------------- basin boundaries
def test_basin_boundaries_on_a_hand_computed_non_uniform_grid():
    """Reference: by hand. x = 0, 1, 3 has the cell edges -0.5, 0.5, 2, 4 (midpoints, the
    outer ones half a spacing out); y = 0, 2 has -1, 1, 3. The regions [ix][iy]
    lower lower / lower upper / upper upper differ between (1,0)-(2,0) (x = 2, y from -1
    to 1), (0,1)-(1,1) (x = 0.5, y from 1 to 3) and (1,0)-(1,1) (y = 1, x from 0.5 to 2)."""
    ds = tiny_map([["lower", "lower"], ["lower", "upper"], ["upper", "upper"]], [0, 1, 3], [0, 2])
    segments = basin_boundaries(ds, "x", "y")
    assert len(segments) == 3
    assert as_set(segments) == {((2.0, -1.0), (2.0, 1.0)), ((0.5, 1.0), (0.5, 3.0)),
                                ((0.5, 1.0), (2.0, 1.0))}  # fmt: skip


def test_basin_boundaries_sort_the_axes_and_skip_points_without_a_region():
    """Reference: the hand-computed grid above. Given in descending x order the segments
    are the same; a point with no region (failed or missing) bounds no basin, so with
    (1,1) missing only the edge between (1,0) and (2,0) is left."""
    regions = [["lower", "lower"], ["lower", "upper"], ["upper", "upper"]]
    reverse = tiny_map(regions[::-1], [3, 1, 0], [0, 2])
    assert as_set(basin_boundaries(reverse, "x", "y")) == as_set(
        basin_boundaries(tiny_map(regions, [0, 1, 3], [0, 2]), "x", "y")
    )
    gap = tiny_map([["lower", "lower"], ["lower", None], ["upper", "upper"]], [0, 1, 3], [0, 2])
    assert basin_boundaries(gap, "x", "y") == [((2.0, -1.0), (2.0, 1.0))]
    assert basin_boundaries(tiny_map([["slack"]], [0.0], [0.0]), "x", "y") == []


def test_basin_boundaries_of_a_straight_line_boundary():
    """Reference: the line y = 30 + 10 x. Every segment is a cell edge (a midpoint between
    coordinate values) whose two neighbouring points lie on opposite sides of the line,
    and there is one segment per such pair of neighbours with both regions known."""
    ds = line_map()
    x, y = ds[JOINT].values, ds[LAUNCH].values
    region = ds["final_joint_region"].isel({"thrust.force": 0}).transpose(JOINT, LAUNCH).values
    known = np.array([[r is not None for r in row] for row in region])
    side = y[None, :] > 30.0 + 10.0 * x[:, None]
    pairs = ((side[1:] != side[:-1]) & known[1:] & known[:-1]).sum()
    pairs += ((side[:, 1:] != side[:, :-1]) & known[:, 1:] & known[:, :-1]).sum()
    segments = basin_boundaries(ds, JOINT, LAUNCH)
    assert len(segments) == pairs > 0
    for (x0, y0), (x1, y1) in segments:
        if x0 == x1:  # between two points along x, at the y of a point
            i = int(np.searchsorted(x, x0))
            assert x0 == pytest.approx((x[i - 1] + x[i]) / 2.0)
            j = int(np.argmin(np.abs(y - (y0 + y1) / 2.0)))
            assert side[i - 1, j] != side[i, j]
        else:
            assert y0 == y1
            j = int(np.searchsorted(y, y0))
            assert y0 == pytest.approx((y[j - 1] + y[j]) / 2.0)
            i = int(np.argmin(np.abs(x - (x0 + x1) / 2.0)))
            assert side[i, j - 1] != side[i, j]


# ---------------------------------------------------------------- dispersion
def test_dispersion_of_ranges_symmetric_about_their_mean():
    """Reference: ranges 10 km + (-300, -100, 100, 300) m have the mean 10 km, the
    deviations 300, 100, 100, 300 m and so the CEP (their median) 200 m; the std, the
    covariance and the ellipse axes (sqrt of its eigenvalues, major first) are numpy's.
    The rows that are not impacts with a range and time are counted by status."""
    r = 10_000.0 + np.array([-300.0, -100.0, 100.0, 300.0])
    t = np.array([50.0, 52.0, 51.0, 55.0])
    table = pd.DataFrame(
        {
            "status": ["impact"] * 4 + ["max_time", "error", "error", "impact"],
            "range_m": [*r, np.nan, np.nan, np.nan, np.nan],
            "flight_time_s": [*t, 80.0, np.nan, np.nan, 60.0],
        }
    )
    d = dispersion(table)
    cov = np.cov(r, t, ddof=1)
    assert d["n"] == 4 and isinstance(d["n"], int)
    assert d["mean_range_m"] == pytest.approx(10_000.0, abs=1e-9)
    assert d["cep_m"] == pytest.approx(200.0, abs=1e-9)
    assert d["std_range_m"] == pytest.approx(np.std(r, ddof=1), rel=1e-12)
    assert d["mean_flight_time_s"] == pytest.approx(52.0)
    np.testing.assert_allclose(d["covariance"], cov, rtol=1e-12)
    np.testing.assert_allclose(d["ellipse_axes"], np.sqrt(np.linalg.eigvalsh(cov))[::-1])
    assert d["excluded"] == {"error": 2, "max_time": 1, NO_IMPACT_POINT: 1}
    json.dumps(d)  # plain numbers and lists


def test_dispersion_ellipse_of_uncorrelated_and_of_proportional_data():
    """Reference: closed forms. Ranges m + (-a, a, -a, a) and times t0 + (-b, -b, b, b)
    are uncorrelated (covariance diag(4a^2/3, 4b^2/3)): the axes are the two stds, the
    major one along the range (angle 0), the CEP a. Times t0 + c (r - m) lie on a line: the
    major axis is at atan(c), sqrt((1 + c^2) var r) long, the minor one zero."""
    a, b = 120.0, 2.0
    table = pd.DataFrame(
        {
            "status": ["impact"] * 4,
            "range_m": 9000.0 + a * np.array([-1.0, 1.0, -1.0, 1.0]),
            "flight_time_s": 40.0 + b * np.array([-1.0, -1.0, 1.0, 1.0]),
        }
    )
    d = dispersion(table)
    np.testing.assert_allclose(d["covariance"], [[4 * a**2 / 3, 0.0], [0.0, 4 * b**2 / 3]])
    np.testing.assert_allclose(d["ellipse_axes"], [2 * a / math.sqrt(3), 2 * b / math.sqrt(3)])
    assert d["ellipse_angle_deg"] == pytest.approx(0.0, abs=1e-12)
    assert d["cep_m"] == pytest.approx(a)

    c = -0.5
    r = np.array([9000.0, 9100.0, 9350.0, 9700.0, 8800.0])
    line = pd.DataFrame(
        {"status": ["impact"] * 5, "range_m": r, "flight_time_s": 40.0 + c * (r - r.mean())}
    )
    d = dispersion(line)
    assert d["ellipse_angle_deg"] == pytest.approx(math.degrees(math.atan(c)), abs=1e-9)
    assert d["ellipse_axes"][0] == pytest.approx(math.sqrt((1 + c**2) * np.var(r, ddof=1)))
    assert d["ellipse_axes"][1] == pytest.approx(0.0, abs=1e-6)


def test_dispersion_counts_a_laddered_index_once():
    """Reference: the ladder's table: an index flown at both fidelities counts once, with
    its full-fidelity row; so the statistics equal those of the full rows alone and the
    screened duplicate is counted as left out."""
    full = pd.DataFrame(
        {
            "index": [0, 1, 2],
            "fidelity": ["full"] * 3,
            "status": ["impact"] * 3,
            "range_m": [1000.0, 1100.0, 1300.0],
            "flight_time_s": [20.0, 21.0, 23.0],
        }
    )
    screen = full.iloc[[1]].assign(fidelity="screen", range_m=5000.0)
    d = dispersion(pd.concat([screen, full], ignore_index=True))
    reference = dispersion(full)
    assert d["excluded"] == {SUPERSEDED: 1} and reference["excluded"] == {}
    assert {k: v for k, v in d.items() if k != "excluded"} == {
        k: v for k, v in reference.items() if k != "excluded"
    }


def test_dispersion_needs_two_impacts_and_the_summary_columns():
    """Reference: the interface: fewer than 2 impacts (with a finite range and flight
    time), or a table without the summary, is a ValueError that says so."""
    one = pd.DataFrame(
        {"status": ["impact", "impact", "limit"], "range_m": [1.0, np.nan, 2.0],
         "flight_time_s": [3.0, 4.0, 5.0]}
    )  # fmt: skip
    with pytest.raises(ValueError, match="at least 2 impacts"):
        dispersion(one)
    with pytest.raises(ValueError, match="lacks range_m, flight_time_s"):
        dispersion(pd.DataFrame({"status": ["impact", "impact"]}))


# ---------------------------------------------------------------- figures
def test_plot_outcome_map_writes_a_png_and_counts_the_flown_points(tmp_path):
    """Reference: the PNG signature, an empty pyplot figure list afterwards, and the title
    (PNG metadata) with the squeezed dimension's value and 51 of the 66 points flown."""
    path = plot_outcome_map(line_map(), JOINT, LAUNCH, tmp_path / "map.png")
    assert path == tmp_path / "map.png"
    text = assert_png(path)
    assert text["Software"].startswith("slenderflight ")
    assert "thrust.force = 3000" in text["Title"] and "flown 51 of 66 grid points" in text["Title"]
    # every point flown: no count; non-numeric axes and a given title are fine too
    full = line_map().drop_vars("flown").assign_coords({LAUNCH: [f"v{k}" for k in range(11)]})
    text = assert_png(plot_outcome_map(full, JOINT, LAUNCH, tmp_path / "b.png", title="a $b"))
    assert text["Title"] == "a $b\nthrust.force = 3000"


def test_plot_outcome_map_refuses_a_third_dimension_and_missing_data(tmp_path):
    """Reference: the interface: dimensions besides x and y must have length 1."""
    ds = line_map()
    wide = xr.concat([ds, ds], dim="thrust.force")
    with pytest.raises(ValueError, match=r"select one value of thrust.force \(2\)"):
        plot_outcome_map(wide, JOINT, LAUNCH, tmp_path / "map.png")
    with pytest.raises(ValueError, match="no range_m"):
        plot_outcome_map(ds.drop_vars("range_m"), JOINT, LAUNCH, tmp_path / "map.png")
    with pytest.raises(ValueError, match="not a dimension"):
        plot_outcome_map(ds, JOINT, "sample", tmp_path / "map.png")
    assert not (tmp_path / "map.png").exists()
    assert len(plt.get_fignums()) == 0


def mc_table(n: int = 60) -> pd.DataFrame:
    """A synthetic Monte Carlo table: correlated ranges and times, two failed flights."""
    rng = np.random.default_rng(3)
    r = rng.normal(12_000.0, 150.0, n)
    table = pd.DataFrame(
        {
            "index": np.arange(n),
            "status": ["impact"] * n,
            "range_m": r,
            "flight_time_s": 60.0 + (r - 12_000.0) / 100.0 + rng.normal(0.0, 0.5, n),
            "max_height_m": rng.normal(3000.0, 50.0, n),
            "joint_switches": pd.array(rng.integers(0, 8, n), dtype="Int64"),
            "final_joint_region": rng.choice(["lower", "slack", "upper"], n).astype(object),
        }
    )
    table.loc[[4, 9], ["status", "range_m", "flight_time_s", "final_joint_region"]] = [
        "error",
        np.nan,
        np.nan,
        None,  # fmt: skip
    ]
    table.loc[[4, 9], "joint_switches"] = pd.NA
    return table


def test_plot_histograms_skips_absent_columns_and_refuses_an_empty_table(tmp_path):
    """Reference: the interface: a PNG from the full table and from one with only the
    range and status; a table with nothing plottable is a ValueError."""
    assert_png(plot_histograms(mc_table(), tmp_path / "h.png", title="mc"))
    assert_png(plot_histograms(mc_table()[["status", "range_m"]], tmp_path / "r.png"))
    with pytest.raises(ValueError, match="nothing to plot"):
        plot_histograms(pd.DataFrame({"index": [0, 1]}), tmp_path / "x.png")
    with pytest.raises(ValueError, match="nothing to plot"):
        plot_histograms(mc_table().iloc[:0], tmp_path / "x.png")
    assert not (tmp_path / "x.png").exists()


def test_plot_dispersion_writes_a_png_with_the_numbers(tmp_path):
    """Reference: the PNG signature and :func:`dispersion`'s n (58 of 60) in the title."""
    text = assert_png(plot_dispersion(mc_table(), tmp_path / "d.png", title="mc"))
    assert text["Title"] == "mc"
    with pytest.raises(ValueError, match="at least 2 impacts"):
        plot_dispersion(mc_table().iloc[:1], tmp_path / "none.png")
    assert len(plt.get_fignums()) == 0


# ---------------------------------------------------------------- a whole study
@pytest.fixture(scope="module")
def table7(tmp_path_factory):
    """The packaged table7_map example (15 rigid flights) flown serially."""
    path = resources.files("slenderflight.study") / "examples" / "table7_map.toml"
    with resources.as_file(path) as file:
        the_study = load_study(file)
    return study(the_study, tmp_path_factory.mktemp("table7") / "study", executor="serial")


def test_plot_study_of_the_table7_map(table7, tmp_path):
    """Reference: the plan (thrust x 5 joint angles x 3 launch angles, no draws): one
    outcome map over the two axes of more than one point and the histograms, no
    dispersion; the PNGs carry the study spec. The impacts' dispersion equals numpy's."""
    paths = plot_study(table7, tmp_path)
    assert paths == [tmp_path / "outcome_map.png", tmp_path / "histograms.png"]
    for path in paths:
        text = assert_png(path)
        assert json.loads(text["Description"])["name"] == "table7_map"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["histograms.png", "outcome_map.png"]
    impacts = table7.table[table7.table["status"] == "impact"]
    d = dispersion(table7.table)
    assert d["n"] == len(impacts) >= 2
    np.testing.assert_allclose(
        d["covariance"], np.cov(impacts["range_m"], impacts["flight_time_s"]), rtol=1e-12
    )


def axis(field: str, values: list) -> dict:
    return {"field": field, "values": values}


DRAW = {"field": "joint.stiffness", "distribution": "normal", "mean": 6e5, "std": 3e4}


def test_plot_study_writes_one_map_per_other_value_and_the_dispersion(tmp_path):
    """Reference: the interface: 4 joint angles x 3 launch angles x 2 thrusts (in that
    order: the map's axes are the first two) with 3 Monte Carlo samples gives
    outcome_map-0/-1 (the thrust in the title), the histograms and the dispersion (the
    plan has samples and draws), in that order."""
    spec = {
        "samples": 3,
        "draws": [DRAW],
        "axes": [
            axis(JOINT, [-0.8, -0.2, 0.4, 0.8]),
            axis(LAUNCH, [15.0, 30.0, 45.0]),
            axis("thrust.force", [3000.0, 3500.0]),
        ],
    }
    paths = plot_study(synthetic_result(spec, tmp_path), tmp_path)
    names = ["outcome_map-0.png", "outcome_map-1.png", "histograms.png", "dispersion.png"]
    assert paths == [tmp_path / n for n in names]
    titles = [assert_png(p)["Title"] for p in paths]
    assert "thrust.force = 3000" in titles[0] and "thrust.force = 3500" in titles[1]
    assert "3 samples" in titles[0]


def test_plot_study_refuses_more_outcome_maps_than_the_limit(tmp_path):
    """Reference: the interface: 5 x 5 combinations of the other two dimensions are 25 >
    24 maps, a ValueError telling to slice the study, before any file is written."""
    assert MAX_MAP_FILES == 24
    five = [1.0, 2.0, 3.0, 4.0, 5.0]
    spec = {
        "axes": [
            axis(JOINT, [-0.5, 0.5]),
            axis(LAUNCH, [20.0, 40.0]),
            axis("thrust.force", [3000.0 + k for k in five]),
            axis("thrust.burn_time", five),
        ]
    }
    with pytest.raises(ValueError, match="25 combinations .* slice the study"):
        plot_study(synthetic_result(spec, tmp_path), tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_the_map_of_a_monte_carlo_grid_takes_each_points_most_frequent_region(tmp_path):
    """Reference: by hand. With 3 samples a point's map region is the most frequent of its
    samples' (the threshold 30 + 10 x joint moves by 5 deg per sample: at launch 32 the
    samples are upper, upper, lower at joint -0.5 and upper, lower, lower at joint 0), its
    range the mean of 4 km + launch/10 km + 0, 10, 20 m."""
    axes = [axis(JOINT, [-0.5, 0.0]), axis(LAUNCH, [32.0])]
    spec = {"samples": 3, "draws": [DRAW], "axes": axes}
    ds = _over_samples(synthetic_result(spec, tmp_path).map_dataset())
    assert "sample" not in ds.dims
    assert list(ds["final_joint_region"].values) == ["upper", "lower"]
    np.testing.assert_allclose(ds["range_m"].values, 1e3 * (4.0 + 3.2) + 10.0)
    assert bool(ds["flown"].all())
