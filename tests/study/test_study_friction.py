"""Study friction (issue 20, finding 5): a misspelt key gets a "did you mean", a one-value
axis is a fixed setting (a scalar coordinate, in the titles as ``name = value``), and the
progress on a stream that is not a terminal shows each state at most once."""

from __future__ import annotations

import io
import re

import numpy as np
import pytest
from PIL import Image
from study_helpers import SMALL, synthetic_result, write_study

from slenderflight.case import CaseError
from slenderflight.cli import PROGRESS_LINES, _ProgressBar, main
from slenderflight.study import study_from_toml
from slenderflight.study.figures import plot_study

JOINT, LAUNCH = "initial.joint_angle_deg", "initial.launch_angle_deg"


# ---------------------------------------------------------------- did you mean
def _problem(text: str) -> str:
    """The one problem line of the study ``text`` (it must have exactly one)."""
    with pytest.raises(CaseError) as err:
        study_from_toml(text, source="s.toml")
    lines = str(err.value).splitlines()
    assert lines[0] == "invalid study file s.toml (1 problem):", str(err.value)
    return lines[1]


@pytest.mark.parametrize(
    ("old", "new", "where", "meant"),
    [
        ("study_version = 1", "study_verison = 1", "study_verison", "study_version"),
        ("seed = 7", "sede = 7", "sede", "seed"),
        ('field = "thrust.force"', 'feild = "thrust.force"', "axes.1.feild", "field"),
        ("seed = 7", "seed = 7\n[output]\nsummary = true", "output", "outputs"),
        ("seed = 7", "seed = 7\n[outputs]\nsumary = true", "outputs.sumary", "summary"),
        (
            "seed = 7",
            f'seed = 7\n[refine]\naxes = ["{JOINT}", "{LAUNCH}"]\ndept = 2',
            "refine.dept",
            "depth",
        ),
        ("seed = 7", "seed = 7\n[ladder]\nscreen_mode = 0", "ladder.screen_mode", "screen_modes"),
        (
            "seed = 7",
            'seed = 7\n[[draws]]\nfield = "joint.stiffness"\ndistribution = "normal"\n'
            "mean = 6e5\nstdev = 3e4\nstd = 3e4",
            "draws.0.stdev",
            "std",
        ),
    ],
)
def test_a_misspelt_key_gets_one_line_with_did_you_mean(old, new, where, meant):
    """Reference: the schema's keys (StudySpec and its blocks); difflib's closest match is
    the key meant. The "Field required" of the key meant is not a second problem."""
    line = _problem(SMALL.replace(old, new, 1))
    assert f": {where}: unknown key" in line
    assert line.endswith(f"did you mean {meant!r}?)") or f"did you mean {meant!r}?) (got" in line


def test_a_misspelt_field_path_gets_the_path_meant_once():
    """Reference: the case schema's fields (initial.joint_angle_deg, joint.stiffness): an
    unknown field is one problem (not one per value), with the dotted path meant."""
    line = _problem(SMALL.replace(JOINT, "initial.joint_angel_deg", 1))
    assert "axes.2.values.0: initial.joint_angel_deg" in line
    assert line.endswith("did you mean 'initial.joint_angle_deg'?")
    draw = 'seed = 7\n[[draws]]\nfield = "joint.stifness"\ndistribution = "normal"\n'
    draw += "mean = 1.0\nstd = 1.0"
    line = _problem(SMALL.replace("seed = 7", draw, 1))
    assert "draws.0.field" in line and line.endswith("did you mean 'joint.stiffness'?")


def test_no_suggestion_when_nothing_is_close():
    assert "did you mean" not in _problem(SMALL.replace("seed = 7", "seed = 7\nxyzzy = 1", 1))
    line = _problem(SMALL.replace("thrust.force", "thrust.xyzzy", 1))
    assert "unknown field 'xyzzy'" in line and "did you mean" not in line


def test_the_cli_prints_the_suggestion_on_its_one_error_line(tmp_path, capsys):
    bad = write_study(tmp_path, SMALL.replace("range =", "rnage =", 1))
    assert main(["study", str(bad), "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: invalid study file")
    assert "axes.3.rnage: unknown key" in err[0] and "did you mean 'range'?" in err[0]


# ---------------------------------------------------------------- one-value axes
def _axis(field: str, values: list, mode: str = "cross") -> dict:
    return {"field": field, "values": values, "mode": mode}


GRID = [
    _axis("thrust.force", [3000.0]),
    _axis(JOINT, [-0.5, 0.0, 0.5]),
    _axis("thrust.burn_time", [5.0], "zip"),
    _axis("solver.max_time", [60.0], "zip"),
    _axis(LAUNCH, [20.0, 40.0]),
]


def test_one_value_axes_are_scalar_coordinates_not_dimensions(tmp_path):
    """Reference: the plan (3 x 2 points of more than one value; the one-value cross axis
    and both fields of the one-point zip group are fixed settings)."""
    result = synthetic_result({"axes": GRID}, tmp_path)
    for ds in (result.to_xarray(), result.map_dataset()):
        assert tuple(ds.sizes.items()) == ((JOINT, 3), (LAUNCH, 2))
        assert ds["range_m"].dims == (JOINT, LAUNCH)
        for field, value in (("thrust.force", 3000.0), ("thrust.burn_time", 5.0)):
            assert ds[field].ndim == 0 and float(ds[field]) == value
        assert float(ds["solver.max_time"]) == 60.0
        table = result.table.set_index("index")
        np.testing.assert_array_equal(ds["range_m"].values.ravel(), table["range_m"].to_numpy())
    mc = synthetic_result(
        {
            "axes": [_axis(JOINT, [0.0]), _axis(LAUNCH, [32.0])],
            "samples": 4,
            "draws": [
                {"field": "joint.stiffness", "distribution": "normal", "mean": 6e5, "std": 1.0}
            ],
        },
        tmp_path,
    )
    ds = mc.to_xarray()
    assert ds["status"].dims == ("sample",) and ds.sizes["sample"] == 4
    assert float(ds[JOINT]) == 0.0 and float(ds[LAUNCH]) == 32.0


def _titles(paths) -> dict[str, str]:
    out = {}
    for path in paths:
        with Image.open(path) as image:
            out[path.name] = image.text["Title"]
    return out


def test_plot_titles_show_each_fixed_setting_as_name_equals_value(tmp_path):
    """Reference: the plan's one-value axes: ``thrust.force = 3000`` and both fields of
    the one-point zip group, on the map and the histograms; a map per value of a third
    axis names that axis once ("at ..."), not again among the fixed settings."""
    result = synthetic_result({"axes": GRID}, tmp_path)
    titles = _titles(plot_study(result, tmp_path))
    fixed = "thrust.force = 3000, thrust.burn_time = 5, solver.max_time = 60"
    assert titles["outcome_map.png"].endswith(f"\n{fixed}")
    assert titles["histograms.png"] == f"study: 6 flights\n{fixed}"
    wide = [*GRID[:3], _axis(LAUNCH, [20.0, 40.0]), _axis("initial.speed", [20.0, 30.0])]
    out = tmp_path / "wide"
    out.mkdir()
    titles = _titles(plot_study(synthetic_result({"axes": wide}, tmp_path), out))
    first = titles["outcome_map-0.png"]
    assert first.startswith("study: outcome map at initial.speed = 20\n")
    assert first.count("initial.speed") == 1 and first.endswith("thrust.burn_time = 5")


# ---------------------------------------------------------------- progress off a terminal
STATE = re.compile(r"(\d+)(?: of |/)(\d+)")


def _states(text: str) -> list[tuple[str, str]]:
    """The (done, total) of every progress line or tqdm redraw in ``text``."""
    return [m.groups() for seg in re.split(r"[\r\n]", text) if (m := STATE.search(seg))]


def test_progress_off_a_terminal_prints_each_state_once_and_sparsely():
    """Reference: the states fed in; at most one line per tenth of the flights, the
    first and the last, none twice (a refined study's total grows as it goes)."""
    out = io.StringIO()
    bar = _ProgressBar(out)
    bar(0, 0, 0)  # a refined study: its total is not known yet
    for done in range(0, 1001):
        bar(done, done // 100, 1000)
        bar(done, done // 100, 1000)  # a repeated report
    bar(1000, 10, 1500)
    for done in range(1001, 1201):
        bar(done, 10, 1500)
    bar.close()
    lines = out.getvalue().splitlines()
    states = _states(out.getvalue())
    assert len(states) == len(set(states)) == len(lines)
    assert states[0] == ("0", "1000") and ("1000", "1000") in states
    assert states[-1] == ("1200", "1500")  # where it stopped, written by close()
    assert len(lines) <= 2 * (PROGRESS_LINES + 1)
    assert "\r" not in out.getvalue() and "failed" in lines[-1]


def test_the_study_command_off_a_terminal_prints_each_state_at_most_once(tmp_path, capsys):
    """Reference: the 9 flights of SMALL; stderr under capsys is not a terminal."""
    study_file = write_study(tmp_path)
    assert main(["study", str(study_file), "-o", str(tmp_path / "o"), "--executor", "serial"]) == 0
    states = _states(capsys.readouterr().err)
    assert states and len(states) == len(set(states)), states
    assert states[-1] == ("9", "9")
