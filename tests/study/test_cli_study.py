"""``slenderflight study``: a real SIGKILL part-way, then --resume; exit codes and errors."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from study_helpers import SMALL, comparable, write_study

import slenderflight as sf
from slenderflight.cli import STUDY_EXECUTORS, main
from slenderflight.study import read_table, study, study_from_toml
from slenderflight.study.run import EXECUTORS

# 48 whole flights (to impact) of about 0.2 s each: still flying when the first part of rows
# is committed, on any machine (a part is due a second after the store opens)
STOPPED = (
    SMALL.replace('field = "solver.max_time"\nvalues = [2.0]\n\n[[axes]]\n', "")
    .replace("values = [-0.8, 0.0, 0.8]", "values = [-0.8, -0.4, 0.0, 0.4]")
    .replace('range = "20:40:10"', 'range = "10:65:5"')
)


#: An overall bound on the waits below that only catches a hang: a study that is merely slow
#: (a busy machine, a cold Numba cache) is waited for, whatever it takes short of this.
HANG = 3600.0


def _wait_for_first_part(proc, out: Path) -> None:
    """Until the study ``proc`` commits its first part of rows into ``out`` (or ends)."""
    deadline = time.monotonic() + HANG
    while time.monotonic() < deadline and proc.poll() is None:
        if list(out.glob("part-*.parquet")):
            return
        time.sleep(0.02)


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "slenderflight.cli", "study", *args]


def _env() -> dict:
    """The environment of a CLI subprocess that imports the very package this process
    imported (an installed copy or the checkout's ``src``), so that both share one Numba
    cache: the folder that holds the imported package first on its path."""
    env = dict(os.environ)
    here = str(Path(sf.__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join(p for p in (here, env.get("PYTHONPATH")) if p)
    return env


def test_sigkill_then_resume_loses_and_duplicates_nothing(tmp_path):
    # compile (or load) the rigid flight's kernels here first, so that the subprocess finds
    # them in the Numba cache and starts flying at once
    sf.simulate(sf.assemble(sf.paper_case(0)), max_time=0.1)
    path = write_study(tmp_path, STOPPED)
    out = tmp_path / "killed"
    proc = subprocess.Popen(
        _cli(str(path), "-o", str(out), "--executor", "serial"),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=_env(),
    )
    try:
        _wait_for_first_part(proc, out)
        assert proc.poll() is None, "the study finished (or failed) before it could be killed"
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    before = read_table(out)
    assert 0 < len(before) < 48, len(before)
    assert before["index"].is_unique

    resumed = subprocess.run(
        _cli(str(path), "-o", str(out), "--resume", "--workers", "2"),
        capture_output=True,
        text=True,
        env=_env(),
        timeout=HANG,
    )
    assert resumed.returncode == 0, resumed.stderr
    # the progress (plain lines off a terminal) starts at the rows kept
    assert f"flights: {len(before)} of 48 " in resumed.stderr
    after = read_table(out)
    assert list(after["index"]) == list(range(48))
    assert not list(out.glob(".part-tmp-*"))
    # the rows from before the kill are kept as they were, wall time included
    kept = after.set_index("index").loc[before["index"]].reset_index()
    pd.testing.assert_frame_equal(kept, before)
    # and the whole table is the uninterrupted study's
    whole = study(study_from_toml(STOPPED), tmp_path / "whole", executor="threads", workers=2)
    pd.testing.assert_frame_equal(comparable(after), comparable(whole.table))


def test_cli_errors_are_one_line_with_exit_2(tmp_path, capsys):
    bad = write_study(tmp_path, SMALL.replace('range = "20:40:10"', 'range = "20:40"'))
    assert main(["study", str(bad), "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: invalid study file") and "axes.3.range" in err
    assert len(err.strip().splitlines()) == 1
    good = write_study(tmp_path, name="good.toml")
    assert main(["study", str(good), "-o", str(tmp_path / "o"), "--workers", "0"]) == 2
    assert "--workers must be >= 1" in capsys.readouterr().err
    args = ["study", str(good), "-o", str(tmp_path / "o"), "--scheduler", "x", "--dask-local", "2"]
    assert main(args) == 2
    assert "not allowed with argument" in capsys.readouterr().err


def test_cli_flies_a_study_and_refuses_to_overwrite_it(tmp_path, capsys):
    good = write_study(tmp_path)
    out = str(tmp_path / "o")
    assert main(["study", str(good), "-o", out, "--executor", "serial"]) == 0
    text = capsys.readouterr().out
    assert "small: 9 of 9 flights (9 max_time)" in text
    assert main(["study", str(good), "-o", out]) == 2
    assert "already holds a study" in capsys.readouterr().err
    assert main(["study", str(good), "-o", out, "--resume"]) == 0


def test_cli_exit_3_when_flights_failed(tmp_path, capsys):
    text = (
        SMALL.replace('range = "20:40:10"', "values = [20.0]")
        .replace('field = "solver.max_time"', 'field = "solver.max_joint_angle_deg"')
        .replace("values = [2.0]", "values = [0.5]")
    )
    assert main(["study", str(write_study(tmp_path, text)), "-o", str(tmp_path / "o")]) == 3
    assert "(1 impact, 2 limit)" in capsys.readouterr().out


@pytest.mark.parametrize("name", EXECUTORS)
def test_the_command_line_offers_every_executor(name):
    assert name in STUDY_EXECUTORS


def test_ctrl_c_keeps_the_finished_rows_exits_130_and_resume_completes(tmp_path):
    """Reference: the exit codes of the README (130 on Ctrl-C) and the store's contract: a
    SIGINT part-way ends the study with its committed rows intact, none interrupted stored;
    --resume then gives the uninterrupted table."""
    sf.simulate(sf.assemble(sf.paper_case(0)), max_time=0.1)
    path = write_study(tmp_path, STOPPED)
    out = tmp_path / "stopped"
    proc = subprocess.Popen(
        _cli(str(path), "-o", str(out), "--executor", "threads", "--workers", "2"),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env=_env(),
        # a background shell starts children with SIGINT ignored: restore the default
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.default_int_handler),
    )
    try:
        _wait_for_first_part(proc, out)
        assert proc.poll() is None, "the study finished (or failed) before Ctrl-C"
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=HANG)
    finally:
        proc.kill()
        proc.wait()
    assert proc.returncode == 130, err
    assert "interrupted; the finished flights are kept" in err
    before = read_table(out)
    assert 0 < len(before) < 48 and before["index"].is_unique
    assert set(before["status"]) <= {"impact", "max_time"}
    assert main(["study", str(path), "-o", str(out), "--resume"]) == 0
    whole = study(study_from_toml(STOPPED), tmp_path / "whole", executor="threads", workers=2)
    pd.testing.assert_frame_equal(comparable(read_table(out)), comparable(whole.table))


def test_the_cli_on_a_running_dask_scheduler(tmp_path, capsys):
    """Reference: the serial table of the same study; `--scheduler ADDRESS` reaches a
    running Dask scheduler (a LocalCluster of two worker processes started here)."""
    from distributed import LocalCluster

    path = write_study(tmp_path)
    serial = study(study_from_toml(SMALL), tmp_path / "serial", executor="serial")
    # the dashboard on a free port: a user's own Dask may hold 8787
    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=":0") as cluster:
        code = main(
            [
                "study",
                str(path),
                "-o",
                str(tmp_path / "o"),
                "--scheduler",
                cluster.scheduler_address,
            ]
        )
    assert code == 0, capsys.readouterr().err
    pd.testing.assert_frame_equal(comparable(read_table(tmp_path / "o")), comparable(serial.table))


def test_study_plot_draws_the_map_of_a_refined_study(tmp_path, capsys):
    """Reference: the files of docs/studies.md for a refined two-axis study; the printed
    count of flown lattice points equals the rows of the store."""
    text = (
        SMALL.replace("values = [-0.8, 0.0, 0.8]", "values = [-0.8, 0.8]").replace(
            'range = "20:40:10"', "values = [20.0, 40.0]"
        )
        + '[refine]\naxes = ["initial.joint_angle_deg", "initial.launch_angle_deg"]\ndepth = 1\n'
    )
    path = write_study(tmp_path, text)
    out = tmp_path / "o"
    assert main(["study", str(path), "-o", str(out), "--executor", "serial"]) == 0
    rows = len(read_table(out))
    assert f"refined map: {rows} of 9 lattice points flown" in capsys.readouterr().out
    assert main(["study-plot", str(out)]) == 0
    names = {p.name for p in (out / "plots").iterdir()}
    assert {"outcome_map.png", "histograms.png", "manifest.json"} <= names
    assert (out / "plots" / "outcome_map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["study-plot", str(tmp_path / "nothing")]) == 2
    assert "holds no study" in capsys.readouterr().err
