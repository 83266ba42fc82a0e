"""Property: a valid case written as TOML reads back exactly (every float bit for bit)."""

from __future__ import annotations

import tomllib

from hypothesis import given, settings

import slenderflight as sf
from slenderflight.io import case_from_toml, case_to_toml

from .conftest import examples
from .strategies import case_dicts


def _exact(case: sf.Case) -> str:
    # repr tells -0.0 from 0.0 and 1 from 1.0, where == would not
    return repr(case.model_dump())


@settings(max_examples=examples("round_trip"))
@given(case_dicts())
def test_case_to_toml_and_back_is_exact(data):
    """case -> case_to_toml -> (case_from_toml | tomllib + case_from_dict) -> the same case,
    and writing it again gives the same text."""
    case = sf.case_from_dict(data)
    text = case_to_toml(case)
    again = case_from_toml(text, source="round-trip.toml")
    assert again == case
    assert _exact(again) == _exact(case)
    assert _exact(sf.case_from_dict(tomllib.loads(text))) == _exact(case)
    assert case_to_toml(again) == text


def test_round_trip_through_a_file(tmp_path):
    """The same through write_case and load_case, with a name outside ASCII (UTF-8 both
    ways, whatever the locale)."""
    case = sf.paper_case().with_changes(name="Ωmega — flight ✈")
    path = sf.write_case(case, tmp_path / "case.toml")
    assert path.read_bytes().decode("utf-8").count("Ωmega") == 1
    assert _exact(sf.load_case(path)) == _exact(case)
