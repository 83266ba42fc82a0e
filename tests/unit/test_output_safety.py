"""Output sets delete only their own files, and keep the previous set when a write fails
before the swap (issue 20: a planted manifest; ENOSPC or Ctrl-C while staging)."""

from __future__ import annotations

import errno
import hashlib
import json
import os

import pytest
from output_helpers import NEW, OLD
from output_helpers import contents as _contents
from output_helpers import write_set as _write

from slenderflight import output
from slenderflight.cli import main
from slenderflight.output import (
    MANIFEST,
    OutputSet,
    OutputWarning,
    WriteError,
    read_manifest,
    read_set,
)

from conftest import tmpfs


def _record(data: bytes) -> dict:
    return {"size": len(data), "sha256": hashlib.sha256(data).hexdigest()}


def _plant(directory, entry: dict, command: str = "run") -> None:
    """A manifest in slenderflight's format that the user (or a copy) put there."""
    directory.mkdir(parents=True, exist_ok=True)
    manifest = {"format": output.FORMAT, "slenderflight_version": "0.1.0", "sets": {}}
    manifest["sets"][command] = entry
    (directory / MANIFEST).write_text(json.dumps(manifest))


# ---------------------------------------------------------------- (a) only its own files


@pytest.mark.parametrize(
    "entry",
    [
        pytest.param(
            {"state": "complete", "files": {"notes.txt": _record(b"not the notes")}},
            id="complete-other-content",
        ),
        pytest.param(
            {"state": "complete", "files": {"notes.txt": {"size": 5}}}, id="complete-no-digest"
        ),
        pytest.param({"state": "writing", "replacing": ["notes.txt"]}, id="writing-names-only"),
        pytest.param(
            {"state": "writing", "replacing": {"notes.txt": [_record(b"x"), "junk"]}},
            id="writing-other-content",
        ),
        pytest.param({"state": "failed", "files": {}, "replacing": {"notes.txt": []}}, id="failed"),
    ],
)
def test_a_planted_manifest_never_deletes_a_users_file(tmp_path, entry):
    """A manifest listing the user's notes.txt (in slenderflight's format, but not the file
    it records): the next set is written, notes.txt is kept byte for byte, and one warning
    line names it. Reference: the user's file as written before the run."""
    d = tmp_path / "o"
    _plant(d, entry)
    (d / "notes.txt").write_bytes(b"my notes")
    with pytest.warns(OutputWarning, match=r"^kept notes\.txt in .*: manifest\.json lists it") as w:
        _write(d, NEW)
    assert len(w) == 1 and "\n" not in str(w[0].message)
    assert (d / "notes.txt").read_bytes() == b"my notes"
    assert set(read_set(d)["files"]) == set(NEW)
    assert "notes.txt" not in json.dumps(read_manifest(d)["sets"]["run"])  # not listed again


def test_a_changed_output_file_is_kept(tmp_path):
    """A file of the previous set that the user changed since (same name, other content) is
    not removed by a smaller new set; the unchanged ones are. Reference: the manifest's
    records of the previous set."""
    d = tmp_path / "o"
    _write(d, OLD)
    (d / "trajectory.png").write_bytes(b"edited by hand")
    with pytest.warns(OutputWarning, match=r"kept trajectory\.png in "):
        _write(d, NEW)
    assert _contents(d) == {**NEW, "trajectory.png": b"edited by hand"}


def test_a_file_identical_to_the_record_is_the_sets(tmp_path):
    """The rule is by content: a listed file byte for byte the one the manifest records is
    removed, whoever wrote it (nothing is lost that the record does not describe), and with
    no warning (pytest turns warnings into errors)."""
    d = tmp_path / "o"
    _plant(d, {"state": "complete", "files": {"copy.txt": _record(b"same bytes")}})
    (d / "copy.txt").write_bytes(b"same bytes")
    _write(d, NEW)
    assert _contents(d) == NEW


def test_a_failed_swap_also_keeps_what_is_not_its_own(tmp_path, monkeypatch):
    """A rename failing inside the swap marks the set failed and removes both sets' files,
    but not a listed file that does not match its record."""
    d = tmp_path / "o"
    records = {name: _record(data) for name, data in OLD.items()}
    _plant(d, {"state": "complete", "files": {"notes.txt": _record(b"other"), **records}})
    for name, data in OLD.items():
        (d / name).write_bytes(data)
    (d / "notes.txt").write_bytes(b"my notes")
    real_replace = os.replace

    def flaky(src, dst):
        if str(dst).endswith("summary.json"):
            raise OSError(errno.EIO, "Input/output error")
        return real_replace(src, dst)

    out = OutputSet(d, "run")
    for name, data in NEW.items():
        out.write_bytes(name, data)
    monkeypatch.setattr(os, "replace", flaky)
    with pytest.raises(WriteError, match="Input/output error"):
        out.commit()
    monkeypatch.setattr(os, "replace", real_replace)
    with pytest.warns(OutputWarning, match="kept notes.txt"):
        assert out.fail("I/O error") is False
    out.close()
    assert read_manifest(d)["sets"]["run"]["state"] == "failed"
    assert _contents(d) == {"notes.txt": b"my notes"}


# ---------------------------------------------------------------- (b) fail before the swap


def _staging_fails(monkeypatch, exc: BaseException, at: str) -> None:
    """Make the staged write of ``at`` (a file name, or MANIFEST) raise ``exc``."""
    real = output._write_new_file

    def write(path, data):
        if path.name == at or (at == MANIFEST and path.name.endswith(MANIFEST)):
            raise exc
        real(path, data)

    monkeypatch.setattr(output, "_write_new_file", write)


@pytest.mark.parametrize(
    "exc",
    [OSError(errno.ENOSPC, "No space left on device"), KeyboardInterrupt()],
    ids=["ENOSPC", "ctrl-c"],
)
@pytest.mark.parametrize("at", ["summary.json", MANIFEST])
def test_failure_before_the_swap_keeps_the_previous_set(tmp_path, monkeypatch, exc, at):
    """Disk full or Ctrl-C while staging a file, or while writing the 'writing' manifest:
    fail() returns True and the directory is as it was: the manifest byte for byte, the
    previous set complete and verified. Reference: the directory before the write (a
    SIGKILL at the same moment keeps it too: test_output.test_sigkill_mid_write)."""
    d = tmp_path / "o"
    _write(d, OLD, status="impact")
    before = (d / MANIFEST).read_bytes()
    out = OutputSet(d, "run")
    _staging_fails(monkeypatch, exc, at)

    def write() -> None:
        for name, data in NEW.items():
            out.write_bytes(name, data)
        out.commit(status="max_time")

    with pytest.raises((WriteError, KeyboardInterrupt)):
        write()
    monkeypatch.undo()
    assert out.fail("disk full") is True
    out.close()
    assert (d / MANIFEST).read_bytes() == before
    assert set(read_set(d)["files"]) == set(OLD) and read_set(d)["status"] == "impact"
    assert _contents(d) == OLD
    assert not [p for p in d.iterdir() if p.name.startswith(output.TMP_PREFIX)]


def test_ctrl_c_after_the_writing_manifest_puts_the_previous_one_back(tmp_path, monkeypatch):
    """Ctrl-C just after the 'writing' manifest is renamed in, before any file is touched:
    fail() puts the previous manifest back; the previous set is complete again."""
    d = tmp_path / "o"
    _write(d, OLD)
    before = (d / MANIFEST).read_bytes()
    real_fsync_dir = output._fsync_dir

    def interrupted(path):
        real_fsync_dir(path)
        if path == d and read_manifest(d)["sets"]["run"]["state"] == "writing":
            raise KeyboardInterrupt

    out = OutputSet(d, "run")
    for name, data in NEW.items():
        out.write_bytes(name, data)
    monkeypatch.setattr(output, "_fsync_dir", interrupted)
    with pytest.raises(KeyboardInterrupt):
        out.commit()
    monkeypatch.undo()
    assert read_manifest(d)["sets"]["run"]["state"] == "writing"
    assert out.fail("interrupted") is True
    out.close()
    assert (d / MANIFEST).read_bytes() == before
    assert _contents(d) == OLD and set(read_set(d)["files"]) == set(OLD)


def test_real_disk_full_keeps_the_previous_set(tmp_path):
    """A 200 kB tmpfs (root only) holding a small complete set: a new set too large for it
    fails with ENOSPC while staging, and the small set stays complete and verified."""
    with tmpfs(tmp_path / "mnt", "200k") as mnt:
        d = mnt / "o"
        _write(d, OLD)
        with OutputSet(d, "run") as out:
            with pytest.raises(WriteError, match="no space left") as err:
                out.write_bytes("trajectory.nc", os.urandom(400_000))
            assert out.fail(str(err.value)) is True
        assert _contents(d) == OLD and set(read_set(d)["files"]) == set(OLD)


@pytest.fixture
def case(tmp_path):
    """A 0.05 s flight, one mode per section (as tests/cli/test_cli_outputs.py)."""
    import tomllib

    import tomli_w

    path = tmp_path / "short.toml"
    assert main(["example", "-o", str(path), "--modes", "1"]) == 0
    data = tomllib.loads(path.read_text())
    data["name"], data["solver"]["max_time"] = "short", 0.05
    path.write_text(tomli_w.dumps(data))
    return str(path)


@pytest.mark.parametrize(
    ("exc", "code"),
    [(OSError(errno.ENOSPC, "No space left on device"), 4), (KeyboardInterrupt(), 130)],
    ids=["ENOSPC", "ctrl-c"],
)
def test_run_failing_while_staging_keeps_the_previous_result(
    tmp_path, case, capsys, monkeypatch, exc, code
):
    """`slenderflight run` over a previous result, failing while it stages summary.json
    (disk full: exit 4; Ctrl-C: exit 130): one error line, and the previous result is still
    there, complete and verified, byte for byte. Reference: the directory before."""
    out = tmp_path / "out"
    assert main(["run", case, "-o", str(out), "--no-plots"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    capsys.readouterr()
    _staging_fails(monkeypatch, exc, "summary.json")
    assert main(["run", case, "-o", str(out), "--no-plots"]) == code
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1, lines  # its wording is the command line's (cli._write_set)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert set(read_set(out)["files"]) == {"trajectory.nc", "summary.json"}
