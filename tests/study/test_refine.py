"""Adaptive refinement of two-axis maps and the fidelity ladder."""

from __future__ import annotations

import numpy as np
import pytest
from study_helpers import comparable, write_study

import slenderflight as sf
from slenderflight.case import CaseError
from slenderflight.study import Plan, load_study, open_study, study, study_from_toml
from slenderflight.study.ladder import boundary_mask, refly
from slenderflight.study.refine import FILLED_NUMERIC, Outcome, Refinement, disagree, fill
from slenderflight.study.store import SUMMARY_COLUMNS

# ---------------------------------------------------------------- synthetic maps


def _synthetic(refinement: Refinement, truth, x, y):
    """Refine a map whose outcome at lattice point (i, j) is ``truth(x[i], y[j])``: the
    outcomes evaluated and the evaluation count."""
    a, b = refinement.dims
    known: dict[int, Outcome] = {}
    calls = []

    def where(index):
        grid = np.unravel_index(index, refinement.shape)
        return grid[a], grid[b]

    def evaluate(indices):
        for index in indices:
            if index not in known:
                i, j = where(index)
                known[index] = truth(x[i], y[j])
                calls.append(index)

    refinement.run(evaluate, known.__getitem__)
    return known, calls


def _region_line(xv, yv):
    return Outcome("impact", "upper" if yv > 0.3 + 0.45 * xv else "lower", 1000.0 + xv)


def test_refinement_finds_a_known_boundary_within_one_finest_cell_with_fewer_flights():
    """Reference: a synthetic map on [0, 1]^2 whose region changes across the line
    y = 0.3 + 0.45 x. A cell the line crosses has corners on both sides, so every cell
    holding the boundary is split to the finest level; a point the fill gets wrong must
    lie within one finest cell (both axes) of the line, and the refinement must take
    fewer evaluations than the uniform lattice."""
    depth, n0 = 4, 5
    n = (n0 - 1) * 2**depth + 1
    x = y = np.linspace(0.0, 1.0, n)
    refinement = Refinement((1, n, n), (1, 2), depth)
    known, calls = _synthetic(refinement, _region_line, x, y)
    assert len(calls) == len(set(calls))  # no point evaluated twice
    assert len(calls) < 0.3 * n * n
    region = np.full((1, n, n), None, dtype=object)
    flown = np.zeros((1, n, n), dtype=bool)
    for index, outcome in known.items():
        region.flat[index] = outcome.region
        flown.flat[index] = True
    fill(refinement, {"final_joint_region": region}, flown, known.__getitem__)
    step = x[1] - x[0]
    xx, yy = np.meshgrid(x, y, indexing="ij")
    truth = np.where(yy > 0.3 + 0.45 * xx, "upper", "lower")
    wrong = region[0] != truth
    # distance (in y) of each wrong point from the line, at most one finest cell
    gap = np.abs(yy - (0.3 + 0.45 * xx))
    assert (gap[wrong] <= step * (1 + 0.45) + 1e-12).all()
    assert (region[0] != None).all()  # noqa: E711 -- every point filled
    # the points next to the boundary are all flown (the finest cells there are split)
    assert flown[0][gap < 0.5 * step].all()


def test_fill_is_exact_for_a_bilinear_range_and_keeps_flown_points():
    """Reference: the bilinear interpolant of a cell reproduces any function a + b x + c y
    + d x y exactly, so a map whose corners all agree in region (nothing split) filled from
    its level-0 corners equals the function at every lattice point."""
    depth = 3
    n = 2 * 2**depth + 1
    x = np.linspace(-1.0, 1.0, n)
    y = np.linspace(10.0, 60.0, n)

    def truth(xv, yv):
        return Outcome("impact", "upper", 3.0 + 2.0 * xv - 0.5 * yv + 0.25 * xv * yv)

    refinement = Refinement((n, n), (0, 1), depth)
    known, calls = _synthetic(refinement, truth, x, y)
    assert len(calls) == 9  # nothing split: the 3 x 3 corners only
    values = np.full((n, n), np.nan)
    flown = np.zeros((n, n), dtype=bool)
    for index, outcome in known.items():
        values.flat[index] = outcome.range_m
        flown.flat[index] = True
    fill(refinement, {"range_m": values}, flown, known.__getitem__)
    xx, yy = np.meshgrid(x, y, indexing="ij")
    np.testing.assert_allclose(values, 3.0 + 2.0 * xx - 0.5 * yy + 0.25 * xx * yy, rtol=1e-13)


def test_a_curved_boundary_that_crosses_a_coarse_cells_edge_is_followed():
    """Reference: a region B that enters the unsplit level-0 cell (0..4, 0..4) through its
    edge without touching its corners (all A): once the finer neighbour's corner at (4, 2)
    is flown and disagrees, the cell is split, and the fill is right everywhere (worked by
    hand: every point of this 9 x 5 lattice ends up flown or filled correctly)."""
    refinement = Refinement((9, 5), (0, 1), 2)

    def region(i, j):
        return "B" if (i >= 1 and 1 <= j <= 3) or i >= 7 else "A"

    x = np.arange(9)
    y = np.arange(5)
    known, _ = _synthetic(refinement, lambda i, j: Outcome("impact", region(i, j), 0.0), x, y)
    labels = np.full((9, 5), None, dtype=object)
    flown = np.zeros((9, 5), dtype=bool)
    for index, outcome in known.items():
        labels.flat[index] = outcome.region
        flown.flat[index] = True
    fill(refinement, {"final_joint_region": labels}, flown, known.__getitem__)
    truth = np.array([[region(i, j) for j in range(5)] for i in range(9)], dtype=object)
    np.testing.assert_array_equal(labels, truth)


def test_a_circular_basin_is_found_within_one_finest_cell():
    """Reference: a disc of radius 0.3 about (0.55, 0.45) on [0, 1]^2, larger than a
    level-0 cell: every point the refined map gets wrong lies within one finest cell
    (diagonal) of the circle, with fewer evaluations than the lattice."""
    depth, n0 = 4, 5
    n = (n0 - 1) * 2**depth + 1
    x = y = np.linspace(0.0, 1.0, n)

    def inside(xv, yv):
        return np.hypot(xv - 0.55, yv - 0.45) < 0.3

    refinement = Refinement((n, n), (0, 1), depth)
    truth_of = lambda xv, yv: Outcome("impact", "upper" if inside(xv, yv) else "lower", 0.0)  # noqa: E731
    known, calls = _synthetic(refinement, truth_of, x, y)
    assert len(calls) < 0.3 * n * n
    labels = np.full((n, n), None, dtype=object)
    flown = np.zeros((n, n), dtype=bool)
    for index, outcome in known.items():
        labels.flat[index] = outcome.region
        flown.flat[index] = True
    fill(refinement, {"final_joint_region": labels}, flown, known.__getitem__)
    xx, yy = np.meshgrid(x, y, indexing="ij")
    truth = np.where(inside(xx, yy), "upper", "lower")
    wrong = labels != truth
    gap = np.abs(np.hypot(xx - 0.55, yy - 0.45) - 0.3)
    assert (gap[wrong] <= np.sqrt(2) * (x[1] - x[0]) + 1e-12).all()


def test_the_ladder_boundary_ignores_the_sample_axis():
    """Reference: Monte Carlo samples of one grid point are not neighbours (docs: "along
    some grid dimension"); along the grid axis they are."""
    labels = np.array([["U", "L", "L", "U", "U", "U"]], dtype=object)
    assert not boundary_mask(labels, axes=1).any()
    two = np.array([[["U"], ["L"]]], dtype=object)  # (1, 2, 1): a grid axis of two points
    assert boundary_mask(two, axes=2).all()


def test_a_range_threshold_splits_cells_whose_ranges_differ():
    """Reference: the rule of the module docstring, case by case."""
    same = [Outcome("impact", "upper", r) for r in (1.0, 2.0, 3.0, 4.0)]
    assert not disagree(same, None) and not disagree(same, 3.0)
    assert disagree(same, 2.9)
    assert disagree(same[:3] + [Outcome("impact", "lower", 4.0)], None)
    assert disagree(same[:3] + [Outcome("max_time", "upper", 4.0)], None)
    assert disagree(same[:3] + [Outcome("impact", "upper", None)], 10.0)


def test_boundary_mask_marks_both_sides_of_every_change():
    """Reference: worked by hand on a 3 x 4 array."""
    labels = np.array(
        [["a", "a", "b", "b"], ["a", "a", "a", "b"], ["a", "a", "a", "a"]], dtype=object
    )
    want = np.array([[0, 1, 1, 0], [0, 0, 1, 1], [0, 0, 0, 1]], dtype=bool)
    np.testing.assert_array_equal(boundary_mask(labels), want)


# ---------------------------------------------------------------- the study file

REFINED = """\
study_version = 1
name = "refined"
base = "paper"
base_modes = 0

[[axes]]
field = "thrust.force"
values = [3000.0]

[[axes]]
field = "initial.joint_angle_deg"
values = [-0.8, 0.0, 0.8]

[[axes]]
field = "initial.launch_angle_deg"
values = [15.0, 30.0, 45.0]

[refine]
axes = ["initial.joint_angle_deg", "initial.launch_angle_deg"]
depth = 2
"""


def test_the_plan_of_a_refined_study_is_its_lattice():
    """Reference: the lattice a + (b - a) k / 2**depth of the module docstring, and the
    refinement's flat index against the plan's own index of the same grid point."""
    plan = Plan.of(study_from_toml(REFINED).spec)
    assert plan.shape == (1, 9, 9)
    joint = plan.dims[1].coords["initial.joint_angle_deg"]
    assert joint == [-0.8, -0.6, -0.4, -0.2, 0.0, 0.2, 0.4, 0.6, 0.8]
    assert plan.dims[2].coords["initial.launch_angle_deg"][:3] == [15.0, 18.75, 22.5]
    refinement = plan.refinement
    assert refinement.dims == (1, 2) and refinement.stride == 4
    for i in range(9):
        for j in range(9):
            index = refinement.index((0, 0, 0), i, j)
            assert plan.flight(index).grid == (0, i, j)


@pytest.mark.parametrize(
    ("change", "field", "words"),
    [
        ({"axes": '["initial.joint_angle_deg", "gravity"]'}, "refine.axes.1", "not an axis"),
        ({"axes": '["thrust.force", "initial.joint_angle_deg"]'}, "refine.axes.0", "two num"),
        ({"axes": '["initial.joint_angle_deg", "initial.joint_angle_deg"]'}, "refine.axes", "two"),
        ({"axes": '["initial.joint_angle_deg"]'}, "refine.axes", "at least 2"),
        ({"depth": "0"}, "refine.depth", "greater than or equal to 1"),
        ({"depth": "13"}, "refine.depth", "less than or equal to 12"),
        ({"depth": "2.0"}, "refine.depth", "integer"),
        ({"range_threshold_m": "-1.0"}, "refine.range_threshold_m", "greater than 0"),
        ({"stride": "2"}, "refine.stride", "not part of the study schema"),
    ],
)
def test_refine_errors_name_the_field(change, field, words):
    """Reference: the schema of :class:`slenderflight.study.spec.Refine`."""
    keys = {"axes": '["initial.joint_angle_deg", "initial.launch_angle_deg"]', "depth": "2"}
    keys.update(change)
    head = REFINED[: REFINED.index("[refine]")]
    text = head + "[refine]\n" + "".join(f"{k} = {v}\n" for k, v in keys.items())
    with pytest.raises(CaseError) as err:
        study_from_toml(text, source="s.toml")
    assert field in str(err.value) and words in str(err.value), str(err.value)
    assert "s.toml:" in str(err.value)


def test_refinement_refuses_monte_carlo_and_unsorted_axes():
    """Reference: refinement maps a grid of increasing numeric values."""
    draws = REFINED + (
        '[[draws]]\nfield = "joint.stiffness"\ndistribution = "normal"\nmean = 6e5\nstd = 1e4\n'
    )
    with pytest.raises(CaseError, match="no Monte Carlo"):
        study_from_toml(draws)
    unsorted = REFINED.replace("values = [15.0, 30.0, 45.0]", "values = [15.0, 45.0, 30.0]")
    with pytest.raises(CaseError, match="increasing order"):
        study_from_toml(unsorted)
    no_summary = REFINED + "[outputs]\nsummary = false\n"
    with pytest.raises(CaseError, match="outputs.summary"):
        study_from_toml(no_summary)


def test_refining_an_integer_field_is_an_error_naming_it():
    """Reference: a refined axis also takes the values between the given ones; an integer
    field (n_elements) cannot, so the study is refused at load, not flown as errors."""
    text = REFINED.replace(
        'field = "thrust.force"\nvalues = [3000.0]',
        'field = "sections.0.n_elements"\nvalues = [20, 40]',
    )
    text = text.replace(
        'axes = ["initial.joint_angle_deg", "initial.launch_angle_deg"]',
        'axes = ["sections.0.n_elements", "initial.launch_angle_deg"]',
    )
    with pytest.raises(CaseError, match="refine.axes.0.*sections.0.n_elements = 30.0"):
        study_from_toml(text)


def test_a_ctrl_c_during_the_last_flight_of_a_level_stops_the_study(tmp_path, monkeypatch):
    """Reference: the contract of docs/studies.md (an interrupted flight is not stored and
    the study ends with KeyboardInterrupt): a SIGINT that lands while the last flight of the
    first level flies stops the serial executor, not a KeyError later."""
    import os
    import signal

    from slenderflight.study import run as run_module

    fly = run_module.Work.fly
    plan = Plan.of(study_from_toml(REFINED).spec)
    last = max(plan.refinement.points(plan.refinement.initial_cells()))

    def interrupting(self, task, cancel=None):
        if task[0].index == last:
            os.kill(os.getpid(), signal.SIGINT)
        return fly(self, task, cancel)

    monkeypatch.setattr(run_module.Work, "fly", interrupting)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    with pytest.raises(KeyboardInterrupt):
        study(study_from_toml(REFINED), tmp_path / "s", executor="serial")
    assert last not in set(open_study(tmp_path / "s").table["index"])

    """Reference: a ladder screens with fewer modes; it cannot screen a base case that
    already has them, nor a study that varies the mode count itself."""
    with pytest.raises(CaseError, match="ladder.screen_modes.*fewer modes"):
        study_from_toml(REFINED + "[ladder]\nscreen_modes = 0\n")
    with pytest.raises(CaseError, match="ladder.screen_modes.*fewer modes"):  # a finer screen
        study_from_toml(
            REFINED.replace("base_modes = 0", "base_modes = 1") + "[ladder]\nscreen_modes = 2\n"
        )
    varied = REFINED.replace(
        '[[axes]]\nfield = "thrust.force"',
        '[[axes]]\nfield = "sections.0.n_modes"\nvalues = [1]\n[[axes]]\nfield = "thrust.force"',
    ).replace("base_modes = 0", "base_modes = 1")
    with pytest.raises(CaseError, match="ladder.*sections.0.n_modes"):
        study_from_toml(varied + "[ladder]\nscreen_modes = 0\n")
    with pytest.raises(CaseError, match="ladder.sample_fraction"):
        study_from_toml(
            REFINED.replace("base_modes = 0", "base_modes = 1")
            + "[ladder]\nsample_fraction = 1.5\n"
        )


# ---------------------------------------------------------------- real refined studies


@pytest.fixture(scope="module")
def refined(tmp_path_factory):
    """The refined study (rigid, 4 s flights) flown serially."""
    root = tmp_path_factory.mktemp("refined")
    st = load_study(write_study(root, REFINED))
    return st, study(st, root / "serial", executor="serial"), root


def test_a_refined_study_flies_its_level_zero_and_splits_where_corners_disagree(refined):
    """Reference: the refinement replayed from the stored outcomes asks for exactly the
    points the study flew, no more and no fewer; every row equals the individual flight."""
    st, result, _ = refined
    plan = result.plan
    table = result.table
    flown = set(table["index"])
    corners = {plan.refinement.index((0, 0, 0), i, j) for i in (0, 4, 8) for j in (0, 4, 8)}
    assert corners <= flown
    known = {
        int(r["index"]): Outcome(r["status"], r["final_joint_region"], r["range_m"])
        for r in table.to_dict("records")
    }
    needed: set[int] = set()
    plan.refinement.run(needed.update, known.__getitem__)
    assert needed == flown
    assert len(flown) < len(plan)
    row = table.iloc[-1]
    values = {f: row[f] for f in st.spec.fields}
    s = sf.simulate(sf.assemble(st.base.with_changes(**values))).summary()
    for key in SUMMARY_COLUMNS:
        assert row[key] == s[key] or (s[key] is None and np.isnan(row[key])), key


def test_the_map_of_a_refined_study_is_filled_and_marks_what_was_flown(refined):
    """Reference: :func:`fill` - flown points keep their rows, every point has a region."""
    _, result, _ = refined
    ds = result.map_dataset().squeeze()
    assert ds["flown"].sum() == len(result.table)
    assert all(v is not None for v in ds["final_joint_region"].values.ravel())
    raw = result.to_xarray().squeeze()
    flown = ds["flown"].values
    np.testing.assert_array_equal(ds["range_m"].values[flown], raw["range_m"].values[flown])
    assert np.isfinite(ds["range_m"].values).all()
    for name in FILLED_NUMERIC:
        assert name in ds


def test_a_refined_study_resumed_after_an_interruption_equals_the_uninterrupted_one(refined):
    """Reference: the refinement decides from stored outcomes only, so stopping after a few
    rows (Ctrl-C, a KeyboardInterrupt from the progress callback) and resuming on another
    executor gives the uninterrupted table, row for row."""
    st, result, root = refined
    out = root / "interrupted"

    def stop_after_five(done, failed, total):
        if done >= 5:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        study(st, out, executor="serial", progress=stop_after_five, part_seconds=0.0)
    assert 5 <= len(open_study(out).table) < len(result.table)
    resumed = study(st, out, executor="threads", workers=2, resume=True)
    assert comparable(resumed.table).equals(comparable(result.table))


LADDER = (
    REFINED.replace("base_modes = 0", "base_modes = 1")
    .replace("[-0.8, 0.0, 0.8]", "[-0.8, 0.8]")
    .replace("[15.0, 30.0, 45.0]", "[15.0, 45.0]")
    .replace("depth = 2", "depth = 1")
) + "[ladder]\nscreen_modes = 0\nsample_fraction = 0.5\n"


def test_the_ladder_screens_then_reflies_near_boundaries_and_a_seeded_sample(tmp_path):
    """Reference: the ladder's rule (module docstring of ``slenderflight.study.ladder``):
    the full-fidelity flights are exactly the boundary points of the screened map plus
    round(fraction x the others) sampled; the report's differences are recomputed here
    from the rows; each full row equals the one-mode flight, each screen row the rigid one."""
    st = load_study(write_study(tmp_path, LADDER))
    result = study(st, tmp_path / "out", executor="threads", workers=2)
    table = result.table
    screen = table[table["fidelity"] == "screen"]
    full = table[table["fidelity"] == "full"]
    near, sampled = refly(result.plan, table)
    assert sorted(full["index"]) == sorted(near + sampled)
    assert not set(near) & set(sampled)
    report = result.ladder()
    assert report["screen_flights"] == len(screen) and report["full_flights"] == len(full)
    s_region = dict(zip(screen["index"], screen["final_joint_region"], strict=True))
    f_region = dict(zip(full["index"], full["final_joint_region"], strict=True))
    differ = sorted(i for i in f_region if f_region[i] != s_region[i])
    assert report["all"]["differing_indices"] == differ
    assert report["all"]["flown"] == len(full)
    # the fidelities are what they say
    for frame, modes in ((screen, 0), (full, 1)):
        row = frame.iloc[0]
        values = {f: row[f] for f in st.spec.fields}
        case = st.base.with_changes(**values)
        case = case.with_changes(**{"sections.0.n_modes": modes, "sections.1.n_modes": modes})
        assert sf.simulate(sf.assemble(case)).summary()["range_m"] == row["range_m"]
    # the map: full rows where flown at full fidelity, the screen elsewhere
    ds = result.map_dataset().squeeze()
    fid = ds["fidelity"].values.ravel()
    assert sorted(np.flatnonzero(fid == "full")) == sorted(full["index"])
