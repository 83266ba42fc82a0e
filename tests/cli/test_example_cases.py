"""The packaged example of the vehicle and environment inputs flies from the CLI."""

from __future__ import annotations

import json

import pytest

import slenderflight as sf
from slenderflight.cli import main


def test_hpr_example_flies_from_the_cli(tmp_path, capsys):
    """``example --name hpr-m2245`` writes the case and its motor file beside it; the case
    reads the real motor's curve and propellant, and ``run`` flies it to ground impact
    through its Mach tables, wind and gust (docs: README, "Vehicle and environment")."""
    case = tmp_path / "rocket" / "hpr.toml"
    case.parent.mkdir()
    assert main(["example", "--name", "hpr-m2245", "-o", str(case)]) == 0
    assert (case.parent / "Cesaroni_9977M2245-P.eng").is_file()
    loaded = sf.load_case(case)
    assert loaded.thrust.motor == "9977-M2245-IM-P"
    assert loaded.propellant.mass == 5.309
    assert loaded.thrust.total_impulse == pytest.approx(9977.0, rel=0.01)  # its name says
    assert loaded.aerodynamics.uses_mach and loaded.wind is not None and loaded.gusts
    capsys.readouterr()
    assert main(["run", str(case), "-o", str(tmp_path / "out")]) == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["status"] == "impact"
    assert summary["burnout_time_s"] == 4.371
    assert 1.2 < summary["max_mach"] < 2.0  # supersonic, through the transonic tables
    # the gust at 1500 m was met on the way up
    assert summary["max_height_m"] > 1700.0


def test_example_refuses_modes_for_packaged_cases(tmp_path, capsys):
    """--modes belongs to the paper case; for a packaged example it is a usage error."""
    code = main(["example", "--name", "hpr-m2245", "--modes", "1", "-o", str(tmp_path / "x")])
    assert code == 2
    assert "--modes is for the paper case" in capsys.readouterr().err
