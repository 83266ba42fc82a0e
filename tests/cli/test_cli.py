"""The command line as a user runs it: example -> run -> outputs; modes; clear errors."""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib

import tomli_w
import xarray as xr

from slenderflight.cli import main


def _short_case(tmp_path, **solver) -> str:
    path = tmp_path / "paper.toml"
    assert main(["example", "-o", str(path), "--modes", "1"]) == 0
    data = tomllib.loads(path.read_text())
    data["solver"].update({"max_time": 0.3, **solver})
    path.write_text(tomli_w.dumps(data))
    return str(path)


def test_example_then_run_writes_everything(tmp_path, capsys):
    """run prints the summary table and writes NetCDF, JSON and four plots."""
    case = _short_case(tmp_path)
    out = tmp_path / "out"
    code = main(["run", case, "-o", str(out)])
    printed = capsys.readouterr().out
    assert code == 0
    assert "range_m" in printed and "joint_switches" in printed and "status" in printed
    for name in (
        "trajectory.nc",
        "summary.json",
        "trajectory.png",
        "joint_angle.png",
        "joint_phase.png",
        "modal_coordinates.png",
    ):
        assert (out / name).stat().st_size > 0, name
    ds = xr.open_dataset(out / "trajectory.nc", engine="h5netcdf")
    for var in (
        "X",
        "Y",
        "theta1",
        "theta2",
        "eta1_1",
        "eta2_1",
        "joint_angle",
        "joint_rate",
        "joint_moment",
        "angle_of_attack1",
        "angle_of_attack2",
        "tip_deflection1",
        "tip_deflection2",
        "speed",
        "altitude",
        "contact_region",
    ):
        assert var in ds, var
    assert float(ds.time[-1]) == 0.3
    assert ds.attrs["status"] == "max_time"
    ds.close()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["flight_time_s"] == 0.3


def test_run_json_for_scripts(tmp_path, capsys):
    """--json prints only the summary as JSON on stdout."""
    case = _short_case(tmp_path)
    capsys.readouterr()
    assert main(["run", case, "-o", str(tmp_path / "o"), "--json", "--no-plots"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["status"] == "max_time" and summary["range_m"] > 0


def test_modes_prints_frequencies(tmp_path, capsys):
    """modes prints the cantilever frequencies of both sections and plots the shapes."""
    case = _short_case(tmp_path)
    assert main(["modes", case, "-o", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    assert "section 1" in printed and "section 2" in printed and "rad/s" in printed
    assert (tmp_path / "mode_shapes.png").stat().st_size > 0


def test_bad_case_is_a_clear_error(tmp_path, capsys):
    """An invalid case exits 2 with a message naming the field, no traceback."""
    path = tmp_path / "bad.toml"
    path.write_text('name = "x"\n[joint]\nstiffness = -1\n')
    assert main(["run", str(path)]) == 2
    err = capsys.readouterr().err
    assert "joint.stiffness" in err and "Traceback" not in err


def test_installed_entry_point(tmp_path):
    """The console script exists and writes the example."""
    out = tmp_path / "ex.toml"
    proc = subprocess.run(
        [sys.executable, "-m", "slenderflight.cli", "example", "-o", str(out)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert "[joint]" in out.read_text()


def test_stability_command(tmp_path, capsys):
    """stability prints both joint bounds, the divergence speed and writes data and plots."""
    out = tmp_path / "stab"
    assert main(["stability", "--example", "--speeds", "0:3000:50", "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "joint contact" in printed and "joint slack" in printed
    assert "divergence  2475.00 m/s" in printed
    assert "none in range" in printed  # flutter
    assert "unstable already at 50 m/s" in printed  # the slack joint
    for name in (
        "stability_contact.nc",
        "stability_slack.nc",
        "stability.csv",
        "frequency_vs_speed.png",
        "damping_vs_speed.png",
        "root_locus.png",
    ):
        assert (out / name).stat().st_size > 0, name


def test_reproduce_rejects_bad_workers(capsys):
    """`slenderflight reproduce --workers 0` is an input error (exit 2), before any flight."""
    from slenderflight.cli import main

    assert main(["reproduce", "--workers", "0", "-o", "unused"]) == 2
    assert "--workers must be >= 1" in capsys.readouterr().err


def test_reproduce_keeps_its_flights_and_resumes_them(tmp_path, monkeypatch, capsys):
    """`reproduce` on a reduced plan (Plan.full replaced): the report holds the flights'
    study store as flights/; an unfinished run's store beside the report (here: a complete
    one, as a run killed after its flights leaves it) is continued by --resume without
    flying anything again, and removed (with a note) without it."""
    from slenderflight import reproduce
    from slenderflight.study import open_study

    plan = reproduce.Plan(
        readings=(reproduce.THRUST_3KN,),
        convention_readings=(),
        launch_angles_deg=(10.0,),
        joint_angles_deg=(0.4,),
        fig5_modes=(0,),
        n_modes=0,
        max_time=2.0,
        phase_sample_rate=50.0,
        stability_speeds=(0.0, 1000.0),
        divergence_modes=(0,),
    )
    monkeypatch.setattr(reproduce.Plan, "full", classmethod(lambda cls: plan))
    n = len(reproduce.distinct_flights(plan.jobs())[0])
    out = tmp_path / "report"
    assert main(["reproduce", "-o", str(out), "--workers", "1", "--executor", "serial"]) == 0
    first = open_study(out / "flights").table
    assert len(first) == n and (out / "report.md").exists()
    # a store left beside the report by an unfinished run
    beside = tmp_path / ".report.flights"
    reproduce.run(plan, workers=1, store=beside)
    capsys.readouterr()
    assert main(["reproduce", "-o", str(out), "--resume"]) == 0
    again = open_study(out / "flights").table
    assert not beside.exists()
    assert again.drop(columns="wall_time_s").equals(first.drop(columns="wall_time_s"))
    assert (again["wall_time_s"] != first["wall_time_s"]).all()  # the resumed store's rows
    reproduce.run(plan, workers=1, store=beside)
    assert main(["reproduce", "-o", str(out)]) == 0
    assert "removing the flights of an unfinished run" in capsys.readouterr().err
