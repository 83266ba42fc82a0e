"""Crash-safe output: a command's files replace its previous files as one set.

An output directory holds, for each command that wrote into it (``run``, ``modes``,
``stability``), one *set* of files, described in ``manifest.json``::

    {"format": "slenderflight-output/1", "slenderflight_version": "0.1.0",
     "sets": {"run": {"state": "complete", "status": "impact", "files": {
         "trajectory.nc": {"size": 123, "sha256": "..."}, ...}, "case_toml": "...", ...}}}

A set is written in four steps, under an exclusive lock (``fcntl.flock`` on
``.slenderflight.lock`` in the directory, held from before the work starts until the
process ends; a second process is refused at once):

1. every file goes into a fresh hidden temporary directory inside the output directory
   (``.slenderflight-tmp-*``: same filesystem, so the renames below are atomic) and is
   fsynced there; a crash here leaves the previous set untouched and complete (the
   temporary directory is removed by the next writer);
2. ``manifest.json`` is replaced (write + fsync + rename) with the set marked
   ``"state": "writing"``: from now on no reader takes the previous set as complete;
3. the previous set's files that are not part of the new set are removed (only names the
   manifest lists, only regular files: a symlink or a user's file is never touched nor
   followed) and the new files are renamed in (a symlink at one of their names is replaced,
   its target left alone);
4. ``manifest.json`` is replaced with the set marked ``"complete"``, with every file's size
   and SHA-256. This rename is the commit point.

A write that fails (disk full, read-only filesystem, I/O error, Ctrl-C while writing)
removes the previous set's files and leaves the set marked ``"state": "failed"`` with the
reason, so a reader never finds a mixture of two runs. A reader checks
:func:`read_set` (or the manifest by hand): the set is a result only when its state is
``complete`` and its files have the listed sizes and digests.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import errno
import fcntl
import hashlib
import json
import os
import shutil
import stat
import tempfile
from pathlib import Path

MANIFEST = "manifest.json"
LOCK = ".slenderflight.lock"
TMP_PREFIX = ".slenderflight-tmp-"
FORMAT = "slenderflight-output/1"

#: The file names each command writes; a directory without a manifest (written by an older
#: version) counts the regular files of these names as that command's previous set.
KNOWN_FILES = {
    "run": (
        "trajectory.nc",
        "summary.json",
        "trajectory.png",
        "joint_angle.png",
        "joint_phase.png",
        "modal_coordinates.png",
    ),
    "modes": ("mode_shapes.png",),
    "stability": (
        "stability_contact.nc",
        "stability_slack.nc",
        "stability.csv",
        "divergence_vs_modes.csv",
        "frequency_vs_speed.png",
        "damping_vs_speed.png",
        "root_locus.png",
    ),
}


class OutputError(Exception):
    """An output path that cannot be used, found before any work (exit status 2)."""


class WriteError(Exception):
    """Writing the outputs failed after the work was done (exit status 4)."""


def package_version() -> str:
    """The installed slenderflight version (the source tree's when not installed)."""
    try:
        from importlib.metadata import PackageNotFoundError, version

        return version("slenderflight")
    except (ImportError, PackageNotFoundError):  # pragma: no cover - a bare source tree
        import slenderflight

        return getattr(slenderflight, "__version__", "unknown")


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def describe_os_error(err: OSError) -> str:
    """A short reason for an OSError: disk full, read-only, permission, or its strerror."""
    reasons = {
        errno.ENOSPC: "no space left on the device",
        errno.EDQUOT: "disk quota exceeded",
        errno.EROFS: "read-only file system",
        errno.EACCES: "permission denied",
        errno.EPERM: "operation not permitted",
    }
    return reasons.get(err.errno, err.strerror or str(err))


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _write_new_file(path: Path, data: bytes) -> None:
    """Create ``path`` (which must not exist: no symlink is followed), write, fsync."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o666)
    try:
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view) :]
        os.fsync(fd)
    finally:
        os.close(fd)


def _digest(path: Path) -> dict:
    """Size and SHA-256 of a regular file, fsynced (it was written by another library)."""
    h = hashlib.sha256()
    fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    try:
        os.fsync(fd)
        size = 0
        while chunk := os.read(fd, 1 << 20):
            h.update(chunk)
            size += len(chunk)
    finally:
        os.close(fd)
    return {"size": size, "sha256": h.hexdigest()}


def _is_regular(path: Path) -> bool:
    try:
        return stat.S_ISREG(os.lstat(path).st_mode)
    except FileNotFoundError:
        return False


def _plain_name(name: object) -> bool:
    return (
        isinstance(name, str)
        and name not in ("", ".", "..", MANIFEST, LOCK)
        and "/" not in name
        and "\0" not in name
        and not name.startswith(".")
    )


def read_manifest(directory: str | Path) -> dict:
    """The manifest of ``directory`` ({} when absent, unreadable, a symlink or not ours)."""
    try:
        fd = os.open(Path(directory) / MANIFEST, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError:
        return {}
    try:
        with os.fdopen(fd, "rb") as fh:
            data = json.loads(fh.read(16 << 20))
    except (OSError, ValueError):
        return {}
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        return {}
    if not isinstance(data.get("sets"), dict):
        data["sets"] = {}
    return data


def read_set(directory: str | Path, command: str = "run") -> dict:
    """The complete, verified set ``command`` wrote into ``directory``, or ValueError.

    Complete means: the manifest lists the set with ``state == "complete"`` and every listed
    file is a regular file of the listed size and SHA-256.
    """
    directory = Path(directory)
    entry = read_manifest(directory).get("sets", {}).get(command)
    if not isinstance(entry, dict):
        raise ValueError(f"{directory}: no {command} result (no manifest entry)")
    if entry.get("state") != "complete":
        reason = entry.get("error", "")
        raise ValueError(
            f"{directory}: the {command} result is {entry.get('state')}"
            + (f" ({reason})" if reason else "")
        )
    for name, meta in entry.get("files", {}).items():
        path = directory / name
        if not _plain_name(name) or not _is_regular(path) or _digest(path) != meta:
            raise ValueError(f"{directory}: {name} does not match the manifest")
    return entry


def check_file_target(path: str | Path) -> Path:
    """Check, before any work, that a single output file can be written at ``path``."""
    path = Path(path)
    parent = path.parent
    if not parent.is_dir():
        raise OutputError(f"cannot write {path}: directory {parent} does not exist")
    if path.is_dir():
        raise OutputError(f"cannot write {path}: it is a directory")
    try:
        fd, probe = tempfile.mkstemp(dir=parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as err:
        raise OutputError(f"cannot write {path}: {describe_os_error(err)}") from None
    os.close(fd)
    os.unlink(probe)
    return path


def write_file_atomic(path: str | Path, data: bytes | str) -> Path:
    """Write one file: a temporary file beside it, fsync, rename over ``path``.

    A symlink at ``path`` is replaced, never followed. OSError becomes :class:`WriteError`.
    """
    path = Path(check_file_target(path))
    if isinstance(data, str):
        data = data.encode()
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        os.close(fd)
        os.unlink(tmp)
        _write_new_file(Path(tmp), data)
        os.replace(tmp, path)
        tmp = None
        _fsync_dir(path.parent)
    except OSError as err:
        raise WriteError(f"cannot write {path}: {describe_os_error(err)}") from None
    finally:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
    return path


def _take_lock(path: Path, *, in_use: str, unwritable: str, symlink: str) -> int:
    """Open ``path`` (never through a symlink) and take an exclusive ``flock`` on it without
    waiting; returns the descriptor, held until closed. OutputError with the given messages
    when another process holds it, it cannot be created, or it is a symlink."""
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
    except OSError as err:
        if err.errno == errno.ELOOP:
            raise OutputError(symlink) from None
        raise OutputError(f"{unwritable}: {describe_os_error(err)}") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        raise OutputError(in_use) from None
    return fd


class OutputSet:
    """The files one command writes into one output directory, replaced as a set.

    Opening it checks the directory and takes its lock (:class:`OutputError`, before any
    work); files are then written into :attr:`staging` with :meth:`write_bytes` (or by a
    library, then registered with :meth:`add`); :meth:`commit` swaps them in,
    :meth:`fail` marks the set failed, :meth:`discard` leaves the previous set as it was.
    """

    def __init__(self, directory: str | Path, command: str) -> None:
        self.directory = Path(directory)
        self.command = command
        self.names: list[str] = []
        self.staging: Path | None = None
        self._lock_fd: int | None = None
        self._open()

    # ------------------------------------------------------------------ pre-flight
    def _open(self) -> None:
        d = self.directory
        if d.exists() and not d.is_dir():
            raise OutputError(f"output directory {d} is not a directory")
        try:
            d.mkdir(parents=True, exist_ok=True)
        except FileExistsError:
            raise OutputError(f"cannot create output directory {d}: a file is in the way") from None
        except OSError as err:
            raise OutputError(
                f"cannot create output directory {d}: {describe_os_error(err)}"
            ) from None
        self._lock_fd = _take_lock(
            d / LOCK,
            in_use=f"output directory {d} is in use by another slenderflight process",
            unwritable=f"output directory {d} is not writable",
            symlink=f"cannot use output directory {d}: {LOCK} is a symlink",
        )
        self._remove_stale_staging()
        for name in KNOWN_FILES.get(self.command, ()):
            target = d / name
            if target.is_dir() and not target.is_symlink():
                self.close()
                raise OutputError(f"cannot write {target}: a directory is in the way")
        try:
            self.staging = Path(tempfile.mkdtemp(dir=d, prefix=TMP_PREFIX))
        except OSError as err:
            self.close()
            raise OutputError(
                f"cannot write into output directory {d}: {describe_os_error(err)}"
            ) from None

    def _remove_stale_staging(self) -> None:
        """Temporary directories and files a killed writer left (ours: we hold the lock)."""
        try:
            entries = list(os.scandir(self.directory))
        except OSError:
            return
        for entry in entries:
            if not entry.name.startswith(TMP_PREFIX):
                continue
            if entry.is_dir(follow_symlinks=False):
                shutil.rmtree(entry.path, ignore_errors=True)
            elif entry.is_file(follow_symlinks=False):  # a manifest being written
                with contextlib.suppress(OSError):
                    os.unlink(entry.path)

    # ------------------------------------------------------------------ writing
    def path(self, name: str) -> Path:
        """Where a library writes ``name`` before the swap (registers the name)."""
        if not _plain_name(name):
            raise ValueError(f"not a plain output file name: {name!r}")
        if name not in self.names:
            self.names.append(name)
        return self.staging / name

    def add(self, path: str | Path) -> Path:
        """Register a file a library wrote into :attr:`staging`."""
        path = Path(path)
        if path.parent != self.staging:
            raise ValueError(f"{path} is not in the staging directory")
        self.path(path.name)
        return path

    def write_bytes(self, name: str, data: bytes | str) -> Path:
        """Write one file of the set into the staging directory (fsynced)."""
        path = self.path(name)
        if isinstance(data, str):
            data = data.encode()
        try:
            _write_new_file(path, data)
        except OSError as err:
            raise WriteError(
                f"cannot write {self.directory / name}: {describe_os_error(err)}"
            ) from None
        return path

    # ------------------------------------------------------------------ swap
    def _previous_names(self, manifest: dict) -> list[str]:
        entry = manifest.get("sets", {}).get(self.command)
        if isinstance(entry, dict):  # a set being replaced also lists the names it touches
            files, replacing = entry.get("files", {}), entry.get("replacing", [])
            names = list(files) if isinstance(files, dict) else []
            names += [n for n in replacing if n not in names] if isinstance(replacing, list) else []
        elif manifest:
            names = []
        else:  # no manifest: a directory from before manifests, or a fresh one
            names = list(KNOWN_FILES.get(self.command, ()))
        return [n for n in names if _plain_name(n)]

    def _write_manifest(self, manifest: dict) -> None:
        tmp = self.directory / f"{TMP_PREFIX}{os.getpid()}-{MANIFEST}"
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        try:
            _write_new_file(tmp, (json.dumps(manifest, indent=2) + "\n").encode())
            os.replace(tmp, self.directory / MANIFEST)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise
        _fsync_dir(self.directory)

    def _manifest_with(self, entry: dict) -> dict:
        sets = read_manifest(self.directory).get("sets", {})
        sets[self.command] = entry
        return {"format": FORMAT, "slenderflight_version": package_version(), "sets": sets}

    def commit(self, **meta) -> list[Path]:
        """Swap the staged files in and write the manifest last; return the final paths.

        ``meta`` (status, case_toml, ...) goes into the set's manifest entry.
        """
        d = self.directory
        try:
            files = {name: _digest(self.staging / name) for name in self.names}
            _fsync_dir(self.staging)
            previous = self._previous_names(read_manifest(d))
            base = {"slenderflight_version": package_version(), **meta}
            touched = previous + [n for n in files if n not in previous]
            self._write_manifest(
                self._manifest_with(
                    {**base, "state": "writing", "started": _now(), "replacing": touched}
                )
            )
            for name in previous:
                if name not in files and _is_regular(d / name):
                    os.unlink(d / name)
            for name in files:
                os.replace(self.staging / name, d / name)
            _fsync_dir(d)
            entry = {**base, "state": "complete", "written": _now(), "files": files}
            self._write_manifest(self._manifest_with(entry))
        except OSError as err:
            raise WriteError(f"cannot write the results to {d}: {describe_os_error(err)}") from None
        self._cleanup_staging()
        return [d / name for name in files]

    def fail(self, reason: str, **meta) -> None:
        """Mark the set failed and remove the previous set's files (best effort)."""
        d = self.directory
        self._cleanup_staging()
        entry = {
            "slenderflight_version": package_version(),
            **meta,
            "state": "failed",
            "error": reason,
            "failed": _now(),
            "files": {},
        }
        previous: list[str] = []
        with contextlib.suppress(OSError):
            previous = self._previous_names(read_manifest(d))
        entry["replacing"] = previous + [n for n in self.names if n not in previous]
        try:
            self._write_manifest(self._manifest_with(entry))
        except OSError:  # no room even for the manifest: claim nothing, then free space
            with contextlib.suppress(OSError):
                os.unlink(d / MANIFEST)
        for name in previous + list(self.names):
            if _is_regular(d / name):
                with contextlib.suppress(OSError):
                    os.unlink(d / name)
        if not (d / MANIFEST).exists():
            with contextlib.suppress(OSError):
                self._write_manifest(self._manifest_with(entry))

    def discard(self) -> None:
        """Nothing of this run is kept: the previous set stays as it was."""
        self._cleanup_staging()

    def _cleanup_staging(self) -> None:
        if self.staging is not None:
            shutil.rmtree(self.staging, ignore_errors=True)
            self.staging = None

    def close(self) -> None:
        """Remove what is left of the staging directory and release the lock."""
        self._cleanup_staging()
        if self._lock_fd is not None:
            os.close(self._lock_fd)
            self._lock_fd = None

    def __enter__(self) -> OutputSet:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


REPORT_MARK = ".slenderflight-report"


class ReportDirectory:
    """A directory tree (``reproduce``'s report with its ``data/`` folder) replaced whole.

    Opening it checks the target before any work (not a file, not a symlink, and either
    absent, empty or a previous report: a directory holding :data:`REPORT_MARK`) and takes
    a lock beside it (``.<name>.slenderflight.lock`` in the parent). The tree is built in
    :attr:`staging`, a hidden sibling on the same filesystem; :meth:`commit` renames the
    previous report aside, renames the new one into place and removes the old one. A reader
    finds the complete previous report, the complete new one, or (after a kill between the
    two renames) none; never a mixture. What a killed run left beside the target is removed
    by the next one.
    """

    def __init__(self, target: str | Path) -> None:
        self.target = Path(target)
        self.parent = self.target.parent
        name = self.target.name
        if not name or name in (".", ".."):
            raise OutputError(f"report directory {target!s}: give a directory name")
        self._prefix = f".{name}.slenderflight-"
        self._lock_fd: int | None = None
        self.staging: Path | None = None
        t = self.target
        if t.is_symlink() or (t.exists() and not t.is_dir()):
            raise OutputError(f"report directory {t} is not a directory")
        if t.is_dir() and any(True for _ in t.iterdir()) and not (t / REPORT_MARK).exists():
            raise OutputError(
                f"report directory {t} holds other files; give a new or empty directory "
                "(a previous report is replaced)"
            )
        try:
            self.parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise OutputError(
                f"cannot write beside report directory {t}: {describe_os_error(err)}"
            ) from None
        beside = f"cannot write beside report directory {t}"
        self._lock_fd = _take_lock(
            self.parent / f"{self._prefix}lock",
            in_use=f"report directory {t} is in use by another slenderflight process",
            unwritable=beside,
            symlink=f"{beside}: its lock file is a symlink",
        )
        for entry in os.scandir(self.parent):  # what a killed run left (we hold the lock)
            if entry.name.startswith(self._prefix) and entry.is_dir(follow_symlinks=False):
                shutil.rmtree(entry.path, ignore_errors=True)
        try:
            self.staging = Path(tempfile.mkdtemp(dir=self.parent, prefix=f"{self._prefix}new-"))
            self.staging.chmod(0o755)  # mkdtemp's 0700 would become the report's mode
        except OSError as err:
            self.close()
            raise OutputError(
                f"cannot write beside report directory {t}: {describe_os_error(err)}"
            ) from None

    def adopt(self, directory: str | Path, name: str) -> Path:
        """Move ``directory`` (on the same filesystem) into the staged tree as ``name``."""
        path = self.staging / name
        os.rename(directory, path)
        return path

    def commit(self) -> Path:
        """Swap the staged tree in; returns the target."""
        try:
            _write_new_file(
                self.staging / REPORT_MARK,
                json.dumps(
                    {"slenderflight_version": package_version(), "written": _now()}
                ).encode(),
            )
            old = None
            if self.target.exists():
                old = Path(tempfile.mkdtemp(dir=self.parent, prefix=f"{self._prefix}old-"))
                os.rename(self.target, old / "report")
            os.rename(self.staging, self.target)
            self.staging = None
            _fsync_dir(self.parent)
        except OSError as err:
            raise WriteError(
                f"cannot write the report to {self.target}: {describe_os_error(err)}"
            ) from None
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        return self.target

    def close(self) -> None:
        """Remove what is left of the staging tree and release the lock."""
        if self.staging is not None:
            shutil.rmtree(self.staging, ignore_errors=True)
            self.staging = None
        if self._lock_fd is not None:
            os.close(self._lock_fd)
            self._lock_fd = None

    def __enter__(self) -> ReportDirectory:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
