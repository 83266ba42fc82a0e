"""Invalid case files give one clear CaseError that names the field.

One test per kind of mistake, through the TOML loader as a user meets it.
"""

from __future__ import annotations

import pytest
import tomli_w

import slenderflight as sf
from slenderflight.paper_case import paper_case_dict


def _write(tmp_path, data) -> str:
    path = tmp_path / "case.toml"
    path.write_text(tomli_w.dumps(data))
    return str(path)


def _error(tmp_path, mutate) -> str:
    data = paper_case_dict()
    mutate(data)
    with pytest.raises(sf.CaseError) as info:
        sf.load_case(_write(tmp_path, data))
    return str(info.value)


def test_valid_example_round_trips(tmp_path):
    """The built-in case written as TOML loads back to an equal case."""
    case = sf.paper_case()
    path = sf.write_case(case, tmp_path / "paper.toml")
    assert sf.load_case(path) == case


@pytest.mark.parametrize("value", [-2.5, 0.0])
def test_non_positive_length(tmp_path, value):
    """Section lengths must be >= 1 mm."""
    msg = _error(tmp_path, lambda d: d["sections"][0].update(length=value))
    assert "sections.0.length" in msg and "greater than or equal to 0.001" in msg


@pytest.mark.parametrize("value", [-10.0, 0.0])
def test_non_positive_mass(tmp_path, value):
    """Mass per length must be >= 1e-6 kg/m."""
    msg = _error(tmp_path, lambda d: d["sections"][1].update(mass_per_length=value))
    assert "sections.1.mass_per_length: Input should be greater than or equal to 1e-06" in msg


def test_non_positive_mass_table(tmp_path):
    """A tabulated mass must be >= 1e-6 kg/m at every station; the station is named."""
    table = {"x": [0.0, 2.5], "value": [10.0, -1.0]}
    msg = _error(tmp_path, lambda d: d["sections"][0].update(mass_per_length=table))
    expected = "sections.0.mass_per_length.value.1: Input should be greater than or equal to 1e-06"
    assert expected in msg and "(got -1.0)" in msg


def test_non_monotonic_table(tmp_path):
    """Table stations must be strictly increasing."""
    table = {"x": [0.0, 1.5, 1.0, 2.5], "value": [1.0, 1.0, 1.0, 1.0]}
    msg = _error(tmp_path, lambda d: d["sections"][0].update(lift_slope=table))
    assert "sections.0.lift_slope.x.2" in msg and "strictly increasing" in msg


def test_table_must_span_section(tmp_path):
    """A table must run from the joint (0) to the section length."""
    table = {"x": [0.0, 2.0], "value": [3e5, 3e5]}
    msg = _error(tmp_path, lambda d: d["sections"][1].update(bending_stiffness=table))
    assert "sections.1.bending_stiffness.x.1: x must run from 0" in msg


def test_table_lengths_must_match(tmp_path):
    """x and value of a table have the same length."""
    table = {"x": [0.0, 1.0, 2.5], "value": [1.0, 1.0]}
    msg = _error(tmp_path, lambda d: d["sections"][1].update(lift_slope=table))
    assert "sections.1.lift_slope.value" in msg and "same length" in msg


def test_negative_freeplay(tmp_path):
    """The freeplay width is >= 0."""
    msg = _error(tmp_path, lambda d: d["joint"].update(freeplay_total_deg=-0.2))
    assert "joint.freeplay_total_deg" in msg and "greater than or equal to 0" in msg


def test_unknown_key(tmp_path):
    """Keys outside the schema are errors (a typo must not be ignored)."""
    msg = _error(tmp_path, lambda d: d["joint"].update(freeplay_deg=0.2))
    assert "joint.freeplay_deg" in msg and "unknown key" in msg


def test_unknown_top_level_key(tmp_path):
    """Unknown blocks are errors too."""
    msg = _error(tmp_path, lambda d: d.update(wind={"speed": 3.0}))
    assert "wind" in msg and "unknown key" in msg


def test_wrong_type(tmp_path):
    """A string where a number belongs."""
    msg = _error(tmp_path, lambda d: d["thrust"].update(force="thirty kN"))
    assert "thrust.force" in msg and "valid number" in msg


def test_wrong_type_modes(tmp_path):
    """Mode counts are integers in 0..8."""
    msg = _error(tmp_path, lambda d: d["sections"][0].update(n_modes=9))
    assert "sections.0.n_modes" in msg and "less than or equal to 8" in msg


def test_missing_field(tmp_path):
    """Required fields are named when missing."""
    msg = _error(tmp_path, lambda d: d["joint"].pop("stiffness"))
    assert "joint.stiffness" in msg and "required" in msg


def test_section_count(tmp_path):
    """Exactly two sections."""
    msg = _error(tmp_path, lambda d: d["sections"].pop())
    assert "sections" in msg and "exactly 2 sections" in msg


def test_modal_initial_shape(tmp_path):
    """Initial modal states need one entry per mode and section."""
    msg = _error(tmp_path, lambda d: d["initial"].update(modal_displacement=[[0.0], [0.0, 0.0]]))
    assert "initial.modal_displacement" in msg


def test_nan_rejected(tmp_path):
    """NaN or infinite values never reach the solver."""
    msg = _error(tmp_path, lambda d: d["initial"].update(speed=float("nan")))
    assert "initial.speed" in msg


def test_degrees_only_in_deg_fields():
    """Angles enter only through fields named ..._deg (schema audit)."""
    from slenderflight.case import Initial, Joint, Thrust

    for model in (Joint, Thrust, Initial):
        for name in model.model_fields:
            if "angle" in name or "freeplay" in name or "offset" in name or "pitch" in name:
                assert name.endswith("_deg") or name == "pitch_rate", name


def test_not_toml(tmp_path):
    """A file that is not TOML gives a CaseError, not a parser traceback."""
    path = tmp_path / "bad.toml"
    path.write_text("[joint\nstiffness = 1")
    with pytest.raises(sf.CaseError, match="not valid TOML"):
        sf.load_case(path)


def test_missing_file(tmp_path):
    """A missing file gives a CaseError."""
    with pytest.raises(sf.CaseError, match="cannot read case file"):
        sf.load_case(tmp_path / "nope.toml")
