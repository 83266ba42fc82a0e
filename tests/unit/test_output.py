"""Crash-safe output sets: atomic swap, manifest, lock, symlinks, disk full, read-only, kill."""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest
from output_helpers import NEW, OLD
from output_helpers import contents as _contents
from output_helpers import write_set as _write

from slenderflight import output
from slenderflight.output import (
    MANIFEST,
    OutputError,
    OutputSet,
    WriteError,
    read_manifest,
    read_set,
    write_file_atomic,
)

from conftest import tmpfs


def test_commit_writes_set_and_manifest_last(tmp_path):
    """The files land under their names; the manifest lists each with size and SHA-256."""
    paths = _write(tmp_path / "o", OLD, status="impact")
    assert [p.name for p in paths] == list(OLD)
    entry = read_set(tmp_path / "o")
    assert entry["state"] == "complete" and entry["status"] == "impact"
    assert entry["files"]["summary.json"]["size"] == len(OLD["summary.json"])
    assert read_manifest(tmp_path / "o")["slenderflight_version"]
    assert not [p for p in (tmp_path / "o").iterdir() if p.name.startswith(output.TMP_PREFIX)]


def test_new_set_replaces_previous_set_and_keeps_user_files(tmp_path):
    """A smaller new set leaves none of the previous set's files (e.g. --no-plots)."""
    d = tmp_path / "o"
    _write(d, OLD)
    (d / "notes.txt").write_bytes(b"mine")
    _write(d, NEW)
    assert _contents(d) == {**NEW, "notes.txt": b"mine"}
    assert set(read_set(d)["files"]) == set(NEW)


def test_sets_of_other_commands_are_kept(tmp_path):
    """run and modes share a directory: each replaces only its own set."""
    d = tmp_path / "o"
    _write(d, OLD)
    _write(d, {"mode_shapes.png": b"modes"}, command="modes")
    _write(d, NEW)
    assert read_set(d, "modes")["files"].keys() == {"mode_shapes.png"}
    assert _contents(d) == {**NEW, "mode_shapes.png": b"modes"}


def test_directory_without_manifest_counts_known_names_as_previous(tmp_path):
    """A directory from before manifests: its known output files are the previous set."""
    d = tmp_path / "o"
    d.mkdir()
    for name, data in OLD.items():
        (d / name).write_bytes(data)
    (d / "mine.png").write_bytes(b"user")
    _write(d, NEW)
    assert _contents(d) == {**NEW, "mine.png": b"user"}


def test_symlinks_are_never_followed(tmp_path):
    """A symlink at an output name is replaced (its target untouched); a symlink at an old
    name is left alone; a symlinked manifest is ignored; a symlinked lock is refused."""
    d, outside = tmp_path / "o", tmp_path / "outside"
    outside.mkdir()
    _write(d, OLD)
    victim = outside / "victim"
    victim.write_bytes(b"precious")
    (d / "trajectory.nc").unlink()
    (d / "trajectory.nc").symlink_to(victim)
    (d / "trajectory.png").unlink()
    (d / "trajectory.png").symlink_to(outside / "picture")
    (outside / "picture").write_bytes(b"user picture")
    with pytest.warns(output.OutputWarning, match=r"kept trajectory\.png in .*: manifest"):
        _write(d, NEW)
    assert victim.read_bytes() == b"precious"
    assert not (d / "trajectory.nc").is_symlink()
    assert (d / "trajectory.nc").read_bytes() == NEW["trajectory.nc"]
    assert (d / "trajectory.png").is_symlink()  # not ours any more: not touched
    assert (outside / "picture").read_bytes() == b"user picture"

    # a symlinked manifest is not read nor written through
    fake = outside / "fake.json"
    fake.write_text(json.dumps({"format": output.FORMAT, "sets": {"run": {"files": {}}}}))
    (d / MANIFEST).unlink()
    (d / MANIFEST).symlink_to(fake)
    assert read_manifest(d) == {}
    _write(d, NEW)
    assert not (d / MANIFEST).is_symlink() and read_set(d)["state"] == "complete"
    assert json.loads(fake.read_text())["sets"]["run"] == {"files": {}}

    # a symlinked lock file
    other = tmp_path / "p"
    other.mkdir()
    (other / output.LOCK).symlink_to(outside / "lock")
    with pytest.raises(OutputError, match="is a symlink"):
        OutputSet(other, "run")
    assert not (outside / "lock").exists()


def test_second_writer_is_refused(tmp_path):
    """While one process holds the directory, another gets one clear error."""
    d = tmp_path / "o"
    with OutputSet(d, "run"):
        code = (
            "import sys\nfrom slenderflight.output import OutputSet, OutputError\n"
            f"try:\n    OutputSet({str(d)!r}, 'modes')\n"
            "except OutputError as e:\n    print(e); sys.exit(2)\n"
        )
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
        assert proc.returncode == 2, proc.stderr
        assert proc.stdout.strip() == (
            f"output directory {d} is in use by another slenderflight process"
        )
    OutputSet(d, "modes").close()  # free again once released


def test_output_path_problems_before_any_work(tmp_path):
    """A file in the way or a directory in place of an output file: OutputError at open."""
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match="not a directory"):
        OutputSet(tmp_path / "file", "run")
    with pytest.raises(OutputError, match="cannot create"):
        OutputSet(tmp_path / "file" / "sub", "run")
    (tmp_path / "d" / "trajectory.nc").mkdir(parents=True)
    with pytest.raises(OutputError, match="a directory is in the way"):
        OutputSet(tmp_path / "d", "run")


def test_read_only_directory(tmp_path, monkeypatch):
    """EROFS (root ignores chmod, so the OS call is patched): refused at open."""
    real_open = os.open

    def refusing_open(path, flags, *args, **kw):
        if flags & os.O_CREAT:
            raise OSError(errno.EROFS, "Read-only file system", str(path))
        return real_open(path, flags, *args, **kw)

    monkeypatch.setattr(os, "open", refusing_open)
    with pytest.raises(OutputError, match="not writable: read-only file system"):
        OutputSet(tmp_path, "run")


def test_disk_full_while_staging_keeps_the_previous_set(tmp_path, monkeypatch):
    """ENOSPC while staging: WriteError; fail() leaves the directory as it was, the previous
    set complete and verified (no file of it was touched yet; the reference is the set as
    written before)."""
    d = tmp_path / "o"
    _write(d, OLD)
    (d / "notes.txt").write_bytes(b"mine")
    manifest = (d / MANIFEST).read_bytes()
    out = OutputSet(d, "run")
    out.write_bytes("trajectory.nc", b"new")
    real_write = os.write

    def full(fd, data):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "write", full)
    with pytest.raises(WriteError, match="no space left on the device"):
        out.write_bytes("summary.json", b"x" * 100)
    monkeypatch.setattr(os, "write", real_write)
    assert out.fail("disk full") is True
    out.close()
    assert (d / MANIFEST).read_bytes() == manifest
    assert set(read_set(d)["files"]) == set(OLD)
    assert _contents(d) == {**OLD, "notes.txt": b"mine"}


def test_failure_during_swap_is_never_complete(tmp_path, monkeypatch):
    """A rename that fails half-way: WriteError, and the set is not claimed complete."""
    d = tmp_path / "o"
    _write(d, OLD)
    real_replace = os.replace
    calls = []

    def flaky(src, dst):
        calls.append(dst)
        if str(dst).endswith("summary.json"):
            raise OSError(errno.EIO, "Input/output error")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", flaky)
    out = OutputSet(d, "run")
    for name, data in NEW.items():
        out.write_bytes(name, data)
    with pytest.raises(WriteError, match="Input/output error"):
        out.commit()
    assert read_manifest(d)["sets"]["run"]["state"] == "writing"
    monkeypatch.setattr(os, "replace", real_replace)
    out.fail("I/O error")
    out.close()
    assert read_manifest(d)["sets"]["run"]["state"] == "failed"
    assert _contents(d) == {}


def test_real_disk_full(tmp_path):
    """A 200 kB tmpfs (root only): WriteError, no crash; nothing is left but the lock."""
    with tmpfs(tmp_path / "mnt", "200k") as mnt:
        with OutputSet(mnt / "o", "run") as out:
            with pytest.raises(WriteError, match="no space left") as err:
                out.write_bytes("trajectory.nc", os.urandom(400_000))
            assert out.fail(str(err.value)) is True  # nothing was there before
        assert read_manifest(mnt / "o") == {}
        assert {p.name for p in (mnt / "o").iterdir()} == {output.LOCK}


def test_stale_staging_directory_is_removed(tmp_path):
    """A killed writer's temporary directory goes at the next open (under the lock)."""
    d = tmp_path / "o"
    stale = d / f"{output.TMP_PREFIX}dead"
    stale.mkdir(parents=True)
    (stale / "trajectory.nc").write_bytes(b"half")
    with OutputSet(d, "run") as out:
        assert not stale.exists()
        assert out.staging.parent == d


def test_write_file_atomic(tmp_path):
    """One file: missing parent and directory targets refused; a symlink replaced."""
    with pytest.raises(OutputError, match="does not exist"):
        write_file_atomic(tmp_path / "no" / "x.toml", "a")
    with pytest.raises(OutputError, match="is a directory"):
        write_file_atomic(tmp_path, "a")
    target = tmp_path / "elsewhere"
    target.write_text("keep")
    (tmp_path / "x.toml").symlink_to(target)
    write_file_atomic(tmp_path / "x.toml", "new")
    assert target.read_text() == "keep" and (tmp_path / "x.toml").read_text() == "new"
    assert not (tmp_path / "x.toml").is_symlink()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["elsewhere", "x.toml"]


_KILLER = textwrap.dedent(
    """
    import os, signal, sys
    from slenderflight import output
    directory, kill_at = sys.argv[1], sys.argv[2]
    real_write, real_replace, real_unlink = output._write_new_file, os.replace, os.unlink

    def write(path, data):
        real_write(path, data)
        if kill_at == "staging" and path.name == "summary.json":
            os.kill(os.getpid(), signal.SIGKILL)

    def replace(src, dst):
        real_replace(src, dst)
        if kill_at == "swap" and str(dst).endswith("trajectory.nc"):
            os.kill(os.getpid(), signal.SIGKILL)

    def unlink(path, *a, **k):
        real_unlink(path, *a, **k)
        if kill_at == "unlink" and str(path).endswith(".png"):  # one old plot of two gone
            os.kill(os.getpid(), signal.SIGKILL)

    output._write_new_file = write
    os.replace = replace
    os.unlink = unlink
    with output.OutputSet(directory, "run") as out:
        out.write_bytes("trajectory.nc", b"new nc" * 1000)
        out.write_bytes("summary.json", b"new json")
        out.commit()
    """
)


@pytest.mark.parametrize("kill_at", ["staging", "unlink", "swap"])
def test_sigkill_mid_write(tmp_path, kill_at):
    """A writer SIGKILLed inside a write: while staging, the old set stays complete and
    verified; inside the swap (removing the old files or renaming the new ones in), the
    manifest says 'writing' (never 'complete' on a mix), and the next writer leaves no
    file of either behind."""
    d = tmp_path / "o"
    _write(d, OLD)
    proc = subprocess.run([sys.executable, "-c", _KILLER, str(d), kill_at], capture_output=True)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    if kill_at == "staging":
        assert set(read_set(d)["files"]) == set(OLD)
        assert _contents(d) == OLD
    else:
        assert read_manifest(d)["sets"]["run"]["state"] == "writing"
        with pytest.raises(ValueError, match="writing"):
            read_set(d)
    _write(d, NEW)  # the next writer cleans up and completes
    assert _contents(d) == NEW and read_set(d)["state"] == "complete"


_LOOP = textwrap.dedent(
    """
    import sys
    from slenderflight.output import OutputSet
    directory = sys.argv[1]
    i = 0
    while True:
        i += 1
        tag = str(i).encode()
        with OutputSet(directory, "run") as out:
            out.write_bytes("trajectory.nc", tag * 50_000)
            out.write_bytes("summary.json", tag)
            if i % 2:
                out.write_bytes("trajectory.png", tag * 1000)
            out.commit(status=str(i))
    """
)


def test_sigkill_at_random_times_never_leaves_a_mix(tmp_path):
    """A writer replacing its set in a loop, SIGKILLed at arbitrary moments: each time the
    directory holds one complete verified set (all files from one iteration) or a set
    marked 'writing', never a complete-looking mixture."""
    d = tmp_path / "o"
    _write(d, OLD, status="0")
    outcomes = set()
    for k in range(6):
        proc = subprocess.Popen([sys.executable, "-c", _LOOP, str(d)])
        time.sleep(1.0 + 0.137 * k)  # start-up is about 0.5-1 s
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        state = read_manifest(d)["sets"]["run"]["state"]
        outcomes.add(state)
        if state == "complete":
            entry = read_set(d)
            files = _contents(d)
            tag = entry["status"].encode()
            assert set(files) == set(entry["files"])
            if tag != b"0":
                assert files["summary.json"] == tag
                assert files["trajectory.nc"] == tag * 50_000
        else:
            assert state == "writing"
    assert "complete" in outcomes
