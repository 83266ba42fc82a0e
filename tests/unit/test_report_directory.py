"""``reproduce``'s report tree is replaced whole (output.ReportDirectory).

The scenarios a user meets: a second run over a previous report, a directory that holds a
user's own files, two runs at once, a run killed before or between its renames.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

from slenderflight.output import REPORT_MARK, OutputError, ReportDirectory


def _build(root, text):
    (root / "data").mkdir()
    (root / "data" / "table.csv").write_text(text)
    (root / "report.md").write_text(text)


def test_a_new_report_replaces_the_previous_one_whole(tmp_path):
    target = tmp_path / "rep"
    for text in ("first", "second"):
        with ReportDirectory(target) as out:
            _build(out.staging, text)
            assert out.commit() == target
    assert (target / "report.md").read_text() == "second"
    assert (target / "data" / "table.csv").read_text() == "second"
    assert (target / REPORT_MARK).exists()
    assert oct(target.stat().st_mode & 0o777) == oct(0o755)
    # nothing left beside it but the lock file
    beside = sorted(p.name for p in tmp_path.iterdir())
    assert beside == [".rep.slenderflight-lock", "rep"], beside


def test_a_run_that_fails_before_commit_leaves_the_previous_report(tmp_path):
    target = tmp_path / "rep"
    with ReportDirectory(target) as out:
        _build(out.staging, "old")
        out.commit()

    def failing_run():
        with ReportDirectory(target) as out:
            _build(out.staging, "new")
            raise RuntimeError("the flights failed")

    with pytest.raises(RuntimeError, match="flights failed"):
        failing_run()
    assert (target / "report.md").read_text() == "old"
    assert [p.name for p in tmp_path.iterdir() if "new-" in p.name] == []


def test_user_files_and_files_in_the_way_are_refused_before_any_work(tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    with pytest.raises(OutputError, match="holds other files"):
        ReportDirectory(mine)
    assert (mine / "notes.txt").read_text() == "keep"
    (tmp_path / "afile").write_text("x")
    with pytest.raises(OutputError, match="not a directory"):
        ReportDirectory(tmp_path / "afile")
    (tmp_path / "link").symlink_to(mine)
    with pytest.raises(OutputError, match="not a directory"):
        ReportDirectory(tmp_path / "link")


def test_two_runs_on_one_report_directory(tmp_path):
    target = tmp_path / "rep"
    with ReportDirectory(target), pytest.raises(OutputError, match="in use"):
        ReportDirectory(target)


def test_a_killed_run_leaves_a_complete_report_or_none_and_is_cleaned_up(tmp_path):
    """A real SIGKILL of a process that has staged its tree and renamed the previous
    report aside (the window between the two renames): no mixture is left at the target,
    and the next run removes what the killed one left and writes its report."""
    target = tmp_path / "rep"
    with ReportDirectory(target) as out:
        _build(out.staging, "old")
        out.commit()
    script = textwrap.dedent(
        f"""
        import os, signal
        from pathlib import Path
        import slenderflight.output as o
        real = os.rename
        def rename(a, b):
            real(a, b)
            if Path(b).name == "report":  # the previous report moved aside
                os.kill(os.getpid(), signal.SIGKILL)
        o.os.rename = rename
        with o.ReportDirectory({str(target)!r}) as out:
            (out.staging / "report.md").write_text("new")
            out.commit()
        """
    )
    proc = subprocess.run([sys.executable, "-c", script], check=False)
    assert proc.returncode == -9
    assert not target.exists()  # no report at all, never half of one
    assert any(p.name.startswith(".rep.slenderflight-") for p in tmp_path.iterdir())
    with ReportDirectory(target) as out:
        _build(out.staging, "third")
        out.commit()
    assert (target / "report.md").read_text() == "third"
    left = [p.name for p in tmp_path.iterdir() if p.name != ".rep.slenderflight-lock"]
    assert left == ["rep"], left
    assert os.listdir(target / "data") == ["table.csv"]
