"""Study files are validated like case files: every error names the dotted field."""

from __future__ import annotations

import pytest
from study_helpers import SMALL, write_study

from slenderflight.case import CaseError
from slenderflight.study import load_study, study_from_dict, study_from_toml
from slenderflight.study.spec import parse_range

BASE = {"base": "paper", "base_modes": 0}


def error_of(data: dict) -> str:
    with pytest.raises(CaseError) as info:
        study_from_dict(data)
    return str(info.value)


def test_the_small_study_loads(tmp_path):
    st = load_study(write_study(tmp_path))
    assert st.spec.fields == [
        "solver.max_time",
        "thrust.force",
        "initial.joint_angle_deg",
        "initial.launch_angle_deg",
    ]
    assert st.base.sections[0].n_modes == 0


@pytest.mark.parametrize(
    ("data", "named"),
    [
        ({**BASE, "axes": [{"field": "joint.stiffnes", "values": [1.0]}]}, "axes.0.values.0"),
        ({**BASE, "axes": [{"field": "joint.stiffness", "values": [1, -1.0]}]}, "axes.0.values.1"),
        ({**BASE, "axes": [{"field": "joint.stiffness"}]}, "axes.0.values"),
        ({**BASE, "axes": [{"field": "joint.stiffness", "range": "1:0:1"}]}, "axes.0.range"),
        ({**BASE, "axes": [{"field": "initial.speed", "range": "0:1e9:1"}]}, "axes.0.range"),
        ({**BASE, "axes": [{"field": "joint.stiffness", "values": ["1"]}]}, "axes.0.values.0"),
        (
            {**BASE, "axes": [{"field": "joint.stiffness", "values": [1.0], "mode": "x"}]},
            "axes.0.mode",
        ),
        (
            {
                **BASE,
                "draws": [{"field": "joint.stiffness", "distribution": "normal", "mean": 1.0}],
            },
            "draws.0.std",
        ),
        (
            {
                **BASE,
                "draws": [
                    {"field": "joint.stiffness", "distribution": "uniform", "low": 2.0, "high": 1.0}
                ],
            },
            "draws.0.high",
        ),
        (
            {**BASE, "draws": [{"field": "joint.stiffness", "distribution": "gamma"}]},
            "draws.0.distribution",
        ),
        (
            {
                **BASE,
                "draws": [
                    {"field": "joint.nope", "distribution": "uniform", "low": 1.0, "high": 2.0}
                ],
            },
            "draws.0.field",
        ),
        ({**BASE, "seed": -1}, "seed"),
        ({**BASE, "seed": 1.5}, "seed"),
        ({**BASE, "samples": 3}, "samples"),
        ({**BASE, "outputs": {"summary": "yes"}}, "outputs.summary"),
        ({**BASE, "outputs": {"history_rate": 0.0}}, "outputs.history_rate"),
        ({**BASE, "outputs": {"history_rate": 1e4}}, "outputs.history_rate"),
        ({**BASE, "outputs": {"histories": True}}, "outputs.histories"),
        ({**BASE, "colour": 1}, "colour"),
        ({"base_modes": 0}, "base"),
        ({**BASE, "base_file": "x.toml"}, "base"),
        (
            {
                **BASE,
                "axes": [
                    {"field": "joint.stiffness", "values": [1.0]},
                    {"field": "joint.stiffness", "values": [2.0]},
                ],
            },
            "axes.1.field",
        ),
        (
            {
                **BASE,
                "axes": [
                    {"field": "joint.stiffness", "values": [1.0], "mode": "zip"},
                    {"field": "joint.damping", "values": [1.0, 2.0], "mode": "zip"},
                ],
            },
            "axes.1.mode",
        ),
    ],
)
def test_an_invalid_study_names_the_field(data, named):
    message = error_of(data)
    assert message.startswith("invalid study <dict>")
    assert f"  {named}: " in message, message


def test_fields_that_depend_on_each_other_are_swept_together():
    """A joint law and its parameter, each invalid without the other: the values are valid
    with the other axes at their first values, so the study loads; a parameter that no
    combination makes valid is still refused, with the message it gets alone."""
    axes = [
        {"field": "joint.law", "values": ["friction"]},
        {"field": "joint.friction_moment", "values": [5.0, 50.0]},
    ]
    study = study_from_dict({**BASE, "axes": axes})
    assert [a.field for a in study.spec.axes] == ["joint.law", "joint.friction_moment"]
    bad = [axes[0], {"field": "joint.friction_moment", "values": [5.0, -1.0]}]
    message = error_of({**BASE, "axes": bad})
    assert "  axes.1.values.1: joint.friction_moment = -1.0 is not a valid change" in message
    assert "axes.1.values.0" not in message


def test_a_study_file_error_gives_file_and_line(tmp_path):
    text = SMALL.replace('range = "20:40:10"', 'range = "20:40:-10"')
    with pytest.raises(CaseError) as info:
        load_study(write_study(tmp_path, text))
    line = text.splitlines().index('range = "20:40:-10"') + 1
    assert f"study.toml:{line}: axes.3.range: " in str(info.value)


def test_a_study_file_that_is_not_a_file(tmp_path):
    with pytest.raises(CaseError, match="cannot read study file .*not a regular file"):
        load_study(tmp_path)
    with pytest.raises(CaseError, match="is not valid TOML"):
        study_from_toml("base = ", "s.toml")


def test_base_file_is_relative_to_the_study_file(tmp_path):
    from slenderflight import paper_case, write_case

    (tmp_path / "cases").mkdir()
    write_case(paper_case(0), tmp_path / "cases" / "base.toml")
    text = 'base_file = "cases/base.toml"\n[[axes]]\nfield = "joint.damping"\nvalues = [0.0]\n'
    st = load_study(write_study(tmp_path, text))
    assert st.base == paper_case(0)


def test_parse_range_includes_stop_on_the_grid():
    assert parse_range("0:1:0.25") == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert parse_range("0:1:0.3") == [0.0, 0.3, 0.6, 0.9]
    assert parse_range("15:45:15") == [15.0, 30.0, 45.0]
    for bad in ("1:2", "a:b:c", "0:1:0", "0:nan:1"):
        with pytest.raises(ValueError, match="start:stop:step"):
            parse_range(bad)


def test_every_packaged_example_study_loads():
    """Reference: the examples the README and docs/studies.md name; the refined example is
    the 161 x 161 lattice of the worked map, the ladder example screens with rigid
    sections below the paper's two modes."""
    from importlib import resources

    from slenderflight.study import Plan, load_study

    folder = resources.files("slenderflight.study") / "examples"
    names = sorted(p.name for p in folder.iterdir() if p.name.endswith(".toml"))
    assert names == [
        "hpr_dispersion.toml",
        "table7_friction.toml",
        "table7_ladder.toml",
        "table7_map.toml",
        "table7_refined.toml",
        "table7_restitution.toml",
    ]
    plans = {name: Plan.of(load_study(str(folder / name)).spec) for name in names}
    assert plans["table7_refined.toml"].shape == (1, 1, 161, 161)
    # a joint law and its parameter swept together (each valid only with the other)
    assert plans["table7_friction.toml"].shape == (1, 1, 1, 4, 11)
    ladder = load_study(str(folder / "table7_ladder.toml"))
    assert ladder.spec.ladder.screen_modes == 0
    assert [s.n_modes for s in ladder.base.sections] == [2, 2]
    # the dispersion of the packaged rocket: its base case and motor file found by relative
    # paths from the installed package, 200 Monte Carlo samples over four fields
    hpr = load_study(str(folder / "hpr_dispersion.toml"))
    assert hpr.base.thrust.motor == "9977-M2245-IM-P" and hpr.base.gusts
    assert len(plans["hpr_dispersion.toml"]) == 200 and len(hpr.spec.draws) == 4
