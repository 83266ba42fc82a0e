"""The command line's outputs and errors: sets replaced whole, one-line errors, exit codes."""

from __future__ import annotations

import dataclasses
import errno
import json
import os
import signal
import subprocess
import sys
import tempfile
import textwrap
import tomllib

import pytest
import tomli_w
import xarray as xr

import slenderflight.simulation
from slenderflight import output
from slenderflight.cli import kernels_compiled, main
from slenderflight.io import load_case
from slenderflight.output import OutputSet, read_manifest, read_set
from slenderflight.results import Status

from conftest import tmpfs

RUN_FILES = {"trajectory.nc", "summary.json"}
PLOTS = {"trajectory.png", "joint_angle.png", "joint_phase.png", "modal_coordinates.png"}


@pytest.fixture
def case(tmp_path):
    """A 0.05 s flight, one mode per section."""
    return _case(tmp_path)


def _case(tmp_path, name="short", **changes) -> str:
    path = tmp_path / f"{name.replace('$', 'd').replace(' ', '_')}.toml"
    assert main(["example", "-o", str(path), "--modes", "1"]) == 0
    data = tomllib.loads(path.read_text())
    data["name"] = name
    data["solver"]["max_time"] = 0.05
    for block, values in changes.items():
        data[block].update(values)
    path.write_text(tomli_w.dumps(data))
    return str(path)


def _err_lines(capsys) -> list[str]:
    return capsys.readouterr().err.splitlines()


def _no_flight(monkeypatch):
    def fail(*a, **k):
        raise AssertionError("the flight must not start")

    monkeypatch.setattr(slenderflight.simulation, "simulate", fail)


def test_outputs_carry_version_and_case(tmp_path, case, capsys):
    """summary.json, the NetCDF attributes, the PNGs and the manifest name the version and
    hold the resolved case; impact_speed_m_s is None for a max_time stop."""
    from PIL import Image

    out = tmp_path / "out"
    assert main(["run", case, "-o", str(out)]) == 0
    entry = read_set(out)
    assert set(entry["files"]) == RUN_FILES | PLOTS
    assert entry["status"] == "max_time" and entry["slenderflight_version"]
    assert "[joint]" in entry["case_toml"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["slenderflight_version"] == entry["slenderflight_version"]
    assert summary["case_file"] == entry["case_toml"]
    assert summary["impact_speed_m_s"] is None and summary["status"] == "max_time"
    with xr.open_dataset(out / "trajectory.nc", engine="h5netcdf") as ds:
        assert ds.attrs["slenderflight_version"] == entry["slenderflight_version"]
        assert ds.attrs["case_toml"] == entry["case_toml"]
        assert "impact_speed_m_s" not in ds.attrs
    with Image.open(out / "trajectory.png") as image:
        info = dict(image.info)
    assert info["Software"].startswith("slenderflight ")
    assert info["Description"] == entry["case_toml"]


def test_run_with_file_and_example_is_an_error(case, capsys, monkeypatch):
    """`run case.toml --example` does not silently fly the example."""
    _no_flight(monkeypatch)
    for command in ("run", "modes", "stability"):
        assert main([command, case, "--example"]) == 2
        lines = _err_lines(capsys)
        assert len(lines) == 1 and lines[0].startswith("error: give a case file or --example")


def test_json_without_output_writes_nothing(tmp_path, case, capsys, monkeypatch):
    """`run CASE --json` without -o prints the summary and writes no file at all."""
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    assert main(["run", case, "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["status"] == "max_time" and "case_file" in summary
    assert list(cwd.iterdir()) == []


def test_no_plots_over_an_old_directory(tmp_path, case):
    """The new set replaces the old one: no PNGs of the earlier run stay behind."""
    out = tmp_path / "out"
    assert main(["run", case, "-o", str(out)]) == 0
    (out / "notes.txt").write_text("mine")
    assert main(["run", case, "-o", str(out), "--no-plots"]) == 0
    assert not list(out.glob("*.png"))
    assert set(read_set(out)["files"]) == RUN_FILES
    assert (out / "notes.txt").read_text() == "mine"


def test_modes_and_run_share_a_directory(tmp_path, case):
    """Each command replaces its own set only."""
    out = tmp_path / "out"
    assert main(["run", case, "-o", str(out), "--no-plots"]) == 0
    assert main(["modes", case, "-o", str(out)]) == 0
    assert set(read_set(out, "modes")["files"]) == {"mode_shapes.png"}
    assert set(read_set(out, "run")["files"]) == RUN_FILES


def test_dollar_in_case_name(tmp_path):
    """A `$` (matplotlib mathtext) in the name is drawn as written, not parsed."""
    case = _case(tmp_path, name="cost $5 or $x^{ and $")
    out = tmp_path / "out"
    assert main(["run", case, "-o", str(out)]) == 0
    assert set(read_set(out)["files"]) == RUN_FILES | PLOTS
    assert json.loads((out / "summary.json").read_text())["case"] == "cost $5 or $x^{ and $"


@pytest.mark.parametrize(
    "speeds", ["0:inf:1", "1,nan", "-10:100:10", "", "0:100:0", "0:1e9:0.001", "3,2", "0:1"]
)
def test_bad_speeds(speeds, capsys, monkeypatch, tmp_path):
    """Non-finite, negative, empty, zero-step or oversized grids: one line naming --speeds,
    exit 2, before any work or output."""
    out = tmp_path / "out"
    assert main(["stability", "--example", f"--speeds={speeds}", "-o", str(out)]) == 2
    lines = _err_lines(capsys)
    assert len(lines) == 1 and lines[0].startswith("error: --speeds "), lines
    assert not out.exists()


def test_ctrl_c_before_the_flight_ends(tmp_path, case, capsys, monkeypatch):
    """KeyboardInterrupt out of simulate: exit 130, one line, the previous set untouched."""
    out = tmp_path / "out"
    assert main(["run", case, "-o", str(out), "--no-plots"]) == 0
    before = read_set(out)
    capsys.readouterr()

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(slenderflight.simulation, "simulate", interrupted)
    assert main(["run", case, "-o", str(out)]) == 130
    assert capsys.readouterr().err == "interrupted; nothing written\n"
    assert read_set(out)["files"] == before["files"]
    assert not [p for p in out.iterdir() if p.name.startswith(output.TMP_PREFIX)]


def test_ctrl_c_inside_compiled_code(case, capsys, monkeypatch):
    """Ctrl-C in Numba code surfaces as a SystemError chained to it: no traceback."""

    def interrupted(*a, **k):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as err:
            raise SystemError(
                "<built-in function> returned a result with an exception set"
            ) from err

    monkeypatch.setattr(slenderflight.simulation, "simulate", interrupted)
    assert main(["run", case, "--json"]) == 130
    assert _err_lines(capsys) == ["interrupted; nothing written"]


def test_interrupted_flight_is_written_and_marked(tmp_path, case, capsys, monkeypatch):
    """simulate returns a partial flight (Status.INTERRUPTED): written, marked, exit 130."""
    real = slenderflight.simulation.simulate

    def partial(*a, **k):
        traj = real(*a, **k)
        return dataclasses.replace(traj, status=Status.INTERRUPTED, message="interrupted")

    monkeypatch.setattr(slenderflight.simulation, "simulate", partial)
    out = tmp_path / "out"
    assert main(["run", case, "-o", str(out), "--no-plots"]) == 130
    lines = _err_lines(capsys)
    assert len(lines) == 1 and "(status interrupted)" in lines[0] and str(out) in lines[0]
    entry = read_set(out)
    assert entry["state"] == "complete" and entry["status"] == "interrupted"
    assert json.loads((out / "summary.json").read_text())["status"] == "interrupted"


def test_write_failure_is_exit_4_and_keeps_the_previous_set(tmp_path, case, capsys, monkeypatch):
    """Disk full while staging the new set: one line, exit 4, and the previous set as it
    was, complete and verified (no file of it was touched: nothing to mix)."""
    out = tmp_path / "out"
    assert main(["run", case, "-o", str(out)]) == 0
    capsys.readouterr()
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    real = output._write_new_file

    def full(path, data):
        if path.name == "summary.json":
            raise OSError(errno.ENOSPC, "No space left on device")
        real(path, data)

    monkeypatch.setattr(output, "_write_new_file", full)
    assert main(["run", case, "-o", str(out)]) == 4
    lines = _err_lines(capsys)
    assert len(lines) == 1 and "no space left on the device" in lines[0]
    assert lines[0].startswith("error: ")
    assert "marked failed" not in lines[0] and "kept as it was" in lines[0]
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert read_set(out)["files"].keys() == RUN_FILES | PLOTS


def test_second_writer_is_refused_before_the_flight(tmp_path, case, capsys, monkeypatch):
    """Another process holding the directory: one line, exit 2, no flight."""
    _no_flight(monkeypatch)
    out = tmp_path / "out"
    with OutputSet(out, "modes"):  # flock: another open file description, as another process
        assert main(["run", case, "-o", str(out)]) == 2
    assert _err_lines(capsys) == [
        f"error: output directory {out} is in use by another slenderflight process"
    ]


def test_two_real_processes(tmp_path, case):
    """Two `slenderflight run` processes on one directory: one writes, the other is refused
    with exit 2 (whichever comes second), never a lost or mixed result."""
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "slenderflight.cli", "run", case, "-o", str(out), "--no-plots"]
    procs = [subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)]
    procs.append(
        subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    )
    errs = [p.communicate()[1] for p in procs]
    results = [(p.returncode, err) for p, err in zip(procs, errs, strict=True)]
    codes = sorted(code for code, _ in results)
    assert codes in ([0, 0], [0, 2]), results
    for code, err in results:
        if code == 2:
            assert (
                err.strip()
                == f"error: output directory {out} is in use by another slenderflight process"
            )
    assert set(read_set(out)["files"]) == RUN_FILES


def test_output_problems_found_before_the_flight(tmp_path, case, capsys, monkeypatch):
    """A file as -o, or a read-only directory: one line, exit 2, the flight never starts."""
    _no_flight(monkeypatch)
    assert main(["run", case, "-o", case]) == 2
    assert _err_lines(capsys) == [f"error: output directory {case} is not a directory"]

    def read_only(*a, **k):
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(tempfile, "mkdtemp", read_only)
    for command in (["run", case], ["modes", case], ["stability", case, "--speeds", "0:10:5"]):
        assert main([*command, "-o", str(tmp_path / "ro")]) == 2
        lines = _err_lines(capsys)
        assert len(lines) == 1 and "read-only file system" in lines[0], lines


def test_example_output_checks(tmp_path, capsys, monkeypatch):
    """`example -o`: missing parent or read-only target, one line, exit 2; a symlink at the
    target is refused without --force, and with it replaced, not written through."""
    assert main(["example", "-o", str(tmp_path / "missing" / "case.toml")]) == 2
    assert _err_lines(capsys) == [
        f"error: cannot write {tmp_path / 'missing' / 'case.toml'}: directory "
        f"{tmp_path / 'missing'} does not exist"
    ]
    target = tmp_path / "elsewhere.toml"
    target.write_text("keep")
    (tmp_path / "case.toml").symlink_to(target)
    assert main(["example", "-o", str(tmp_path / "case.toml")]) == 2  # exists: --force
    assert "--force" in capsys.readouterr().err
    assert main(["example", "-o", str(tmp_path / "case.toml"), "--force"]) == 0
    assert target.read_text() == "keep"
    text = (tmp_path / "case.toml").read_text()
    assert text.startswith("# written by slenderflight ") and "[joint]" in text
    load_case(tmp_path / "case.toml")

    def read_only(*a, **k):
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(tempfile, "mkstemp", read_only)
    assert main(["example", "-o", str(tmp_path / "x.toml")]) == 2
    assert _err_lines(capsys) == [
        f"error: cannot write {tmp_path / 'x.toml'}: read-only file system"
    ]


def test_limit_stop(tmp_path, capsys):
    """A flight stopped by a validity limit: exit 3, data written, no impact speed."""
    case = _case(tmp_path, initial={"joint_angle_deg": 5.0}, solver={"max_joint_angle_deg": 1.0})
    out = tmp_path / "out"
    assert main(["run", case, "-o", str(out), "--no-plots"]) == 3
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "limit" and summary["impact_speed_m_s"] is None
    assert read_set(out)["status"] == "limit"


def test_errors_are_one_line(tmp_path, capsys):
    """A single bad field, an unknown option: one `error: ...` line each."""
    path = tmp_path / "bad.toml"
    assert main(["example", "-o", str(path), "--modes", "1"]) == 0
    path.write_text(path.read_text().replace("stiffness = 600000.0", "stiffness = -1.0"))
    capsys.readouterr()
    assert main(["run", str(path), "--json"]) == 2
    lines = _err_lines(capsys)
    assert len(lines) == 1 and lines[0].startswith("error: ") and "joint.stiffness" in lines[0]
    assert main(["run", "--bogus"]) == 2
    lines = _err_lines(capsys)
    assert len(lines) == 1 and lines[0].startswith("error: unrecognized arguments: --bogus")
    assert main(["frobnicate"]) == 2
    assert len(_err_lines(capsys)) == 1


def test_compile_notice(case, capsys, monkeypatch):
    """One stderr line when the kernels' Numba cache is absent; none once it is there."""
    assert main(["run", case, "--json"]) == 0
    assert kernels_compiled(load_case(case))
    assert "compiling" not in capsys.readouterr().err
    monkeypatch.setattr("slenderflight.cli.kernels_compiled", lambda case: False)
    assert main(["run", case, "--json"]) == 0
    err = capsys.readouterr().err
    assert err.count("compiling the flight kernels (first run only, about a minute)\n") == 1


_KILLED_RUN = textwrap.dedent(
    """
    import os, signal, sys
    from slenderflight import output
    from slenderflight.cli import main
    real = output._write_new_file

    def write(path, data):
        real(path, data)
        if path.name == "summary.json":  # inside the set's write, after the NetCDF
            os.kill(os.getpid(), signal.SIGKILL)

    output._write_new_file = write
    main(sys.argv[1:])
    """
)


def test_sigkill_during_a_real_run_keeps_the_previous_result(tmp_path, case):
    """`slenderflight run` SIGKILLed while writing over a previous result: the directory
    still holds the previous complete set (verified against its manifest), nothing of the
    killed run is visible; the next run replaces it cleanly."""
    out = tmp_path / "out"
    assert main(["run", case, "-o", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir() if not p.name.startswith(".")}
    other = _case(tmp_path, name="other", solver={"max_time": 0.1})
    proc = subprocess.run(
        [sys.executable, "-c", _KILLED_RUN, "run", other, "-o", str(out), "--no-plots"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    assert read_set(out)["files"].keys() == RUN_FILES | PLOTS
    after = {p.name: p.read_bytes() for p in out.iterdir() if not p.name.startswith(".")}
    assert after == before
    assert any(p.name.startswith(output.TMP_PREFIX) for p in out.iterdir())  # hidden, stale
    assert main(["run", other, "-o", str(out), "--no-plots"]) == 0
    assert set(read_set(out)["files"]) == RUN_FILES
    assert json.loads((out / "summary.json").read_text())["flight_time_s"] == 0.1
    assert not [p for p in out.iterdir() if p.name.startswith(output.TMP_PREFIX)]
    assert os.listdir(out)  # lock, manifest and the set


def test_real_disk_full(tmp_path, case, capsys):
    """`run` onto a 120 kB tmpfs (root only): one line, exit 4, no crash, nothing left but
    the lock (there was no previous set); a run without plots then fits."""
    with tmpfs(tmp_path / "mnt", "120k") as mnt:
        out = mnt / "out"
        assert main(["run", case, "-o", str(out)]) == 4
        lines = _err_lines(capsys)
        assert len(lines) == 1 and "no space left on the device" in lines[0], lines
        assert read_manifest(out) == {}
        assert {p.name for p in out.iterdir()} == {output.LOCK}
        assert main(["run", case, "-o", str(out), "--no-plots"]) == 0
        assert set(read_set(out)["files"]) == RUN_FILES
