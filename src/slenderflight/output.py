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
   fsynced there; a crash or a failure here (disk full, Ctrl-C) leaves the previous set
   untouched and complete (the temporary directory is removed at once, or by the next
   writer after a kill);
2. ``manifest.json`` is replaced (write + fsync + rename) with the set marked
   ``"state": "writing"`` and, under ``"replacing"``, every name the swap touches with the
   size and SHA-256 of each file that may be found there (the previous set's, the new
   set's): from now on no reader takes the previous set as complete;
3. the previous set's files that are not part of the new set are removed and the new
   files are renamed in (a symlink at one of their names is replaced, its target left
   alone). **A previous file is removed only if it is still the file the manifest
   records**: a regular file (never a symlink, never followed) of the recorded size and
   SHA-256. A listed file that does not match (changed since, or never ours: a planted or
   copied manifest) is kept, with one :class:`OutputWarning` naming it. Without a
   manifest (a directory from before manifests) the command's own output names
   (:data:`KNOWN_FILES`) are its previous set;
4. ``manifest.json`` is replaced with the set marked ``"complete"``, with every file's size
   and SHA-256. This rename is the commit point.

A write that fails before step 3 touches a file (disk full or Ctrl-C while staging or
while the manifest is replaced) leaves the directory as it was: :meth:`OutputSet.fail`
removes the staging directory and puts the previous manifest back. A write that fails
inside the swap removes what it can verify as either set's files and leaves the set marked
``"state": "failed"`` with the reason, so a reader never finds a mixture of two runs. A
reader checks :func:`read_set` (or the manifest by hand): the set is a result only when
its state is ``complete`` and its files have the listed sizes and digests.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import errno
import fcntl
import hashlib
import io
import json
import os
import shutil
import stat
import tempfile
import warnings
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


class OutputWarning(UserWarning):
    """A file the manifest lists that is not the file it records: kept, not removed."""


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


def _digest(path: Path, *, sync: bool = True) -> dict:
    """Size and SHA-256 of a regular file, fsynced (it was written by another library)."""
    h = hashlib.sha256()
    fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    try:
        if sync:
            os.fsync(fd)
        size = 0
        while chunk := os.read(fd, 1 << 20):
            h.update(chunk)
            size += len(chunk)
    finally:
        os.close(fd)
    return {"size": size, "sha256": h.hexdigest()}


def _record(meta: object) -> dict | None:
    """A manifest's record of one file, ``{"size": int, "sha256": hex}``; None if malformed."""
    if not isinstance(meta, dict):
        return None
    size, sha = meta.get("size"), meta.get("sha256")
    if isinstance(size, bool) or not isinstance(size, int) or size < 0:
        return None
    if not isinstance(sha, str) or len(sha) != 64:
        return None
    return {"size": size, "sha256": sha}


def _records(value: object) -> list[dict]:
    """The valid records in a record or a list of records."""
    items = value if isinstance(value, list) else [value]
    return [r for r in map(_record, items) if r is not None]


def _matches(path: Path, records: list[dict]) -> bool:
    """True when ``path`` is a regular file (not through a symlink) of one of the recorded
    sizes and SHA-256s: the file a set wrote there, unchanged."""
    try:
        st = os.lstat(path)
    except OSError:
        return False
    if not stat.S_ISREG(st.st_mode) or st.st_size not in {r["size"] for r in records}:
        return False
    try:
        return _digest(path, sync=False) in records
    except OSError:
        return False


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


class _Sink(io.RawIOBase):
    """The file HDF5 writes a NetCDF file through (h5py's file-object driver), which never
    fails HDF5: the first OSError of a write is kept (``error``) and the writes after it
    are skipped, as they are once ``stop()`` says so (a SIGINT). HDF5 that sees a write
    fail on a full disk can be left broken (a RuntimeError at close, or a crash of the
    whole process), so it never sees one; :func:`write_netcdf` raises the error after."""

    def __init__(self, fd: int, stop) -> None:
        super().__init__()
        self.fd, self.stop = fd, stop
        self.pos = 0
        self.size = os.fstat(fd).st_size
        self.error: OSError | None = None

    def readable(self) -> bool:
        return True

    def writable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return True

    def seek(self, pos: int, whence: int = os.SEEK_SET) -> int:
        base = {os.SEEK_SET: 0, os.SEEK_CUR: self.pos, os.SEEK_END: self.size}[whence]
        self.pos = base + pos
        return self.pos

    def tell(self) -> int:
        return self.pos

    def readinto(self, buffer) -> int:
        view = memoryview(buffer).cast("B")
        data = os.pread(self.fd, len(view), self.pos)
        view[: len(data)] = data
        view[len(data) :] = bytes(len(view) - len(data))  # past the end: zeros
        self.pos += len(view)
        return len(view)

    def write(self, buffer) -> int:
        view = memoryview(buffer).cast("B")
        if self.error is None and self.stop():
            self.error = InterruptedError(errno.EINTR, "interrupted")
        if self.error is None:
            try:
                done = 0
                while done < len(view):
                    done += os.pwrite(self.fd, view[done:], self.pos + done)
            except OSError as err:
                self.error = err
        self.pos += len(view)
        self.size = max(self.size, self.pos)
        return len(view)

    def truncate(self, size: int | None = None) -> int:
        size = self.pos if size is None else size
        if self.error is None:
            try:
                os.ftruncate(self.fd, size)
            except OSError as err:
                self.error = err
        self.size = size
        return size

    def flush(self) -> None:
        pass


@contextlib.contextmanager
def _sigint_deferred():
    """Within the block a SIGINT sets a flag (read by calling the yielded function) instead
    of raising inside HDF5's callbacks; KeyboardInterrupt is raised at the end. Only in the
    main thread and over Python's default handler; otherwise SIGINT is left alone."""
    import signal
    import threading

    flag: list[int] = []
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.getsignal(signal.SIGINT)
        if previous is signal.default_int_handler:
            signal.signal(signal.SIGINT, lambda signum, frame: flag.append(signum))
        else:
            previous = None
    try:
        yield lambda: bool(flag)
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
    if flag:
        raise KeyboardInterrupt


def write_netcdf(dataset, target) -> None:
    """Write an xarray Dataset as NetCDF-4 (engine h5netcdf) to ``target``: a path (a new
    file; none there is replaced and no symlink followed) or a binary file object.

    HDF5 writes through h5py's file-object driver, as ``dataset.to_netcdf(engine=
    "h5netcdf")`` does in memory, so the bytes are those; into a path they go to the file as
    HDF5 produces them, never held in memory whole. Every allowed xarray writes this way
    (before 2025.09 ``to_netcdf`` cannot write h5netcdf to memory or a file object). A
    write that fails raises its OSError (errno kept) once HDF5 is done, and the file is
    removed; a SIGINT meanwhile stops the writing and raises KeyboardInterrupt.
    """
    import h5netcdf
    from xarray.backends import H5NetCDFStore

    if any(v.chunks is not None for v in dataset.variables.values()):
        # dump_to_store queues Dask-backed data for a writer it never syncs: load it here
        dataset = dataset.compute()

    def dump(fileobj) -> None:
        store = H5NetCDFStore(h5netcdf.File(fileobj, mode="w"), mode="w")
        try:
            dataset.dump_to_store(store)
        finally:
            store.close()

    if not isinstance(target, (str, os.PathLike)):
        dump(target)
        return
    path = Path(target)
    fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, 0o666)
    done = False
    try:
        with _sigint_deferred() as interrupted:
            sink = _Sink(fd, interrupted)
            try:
                dump(sink)
            except Exception:
                if sink.error is None:
                    raise  # not a write that failed: the library's own error
        if sink.error is not None:
            raise sink.error
        done = True
    finally:
        os.close(fd)
        if not done:
            with contextlib.suppress(OSError):
                os.unlink(path)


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
    library, then registered with :meth:`add`, or :meth:`write_netcdf`); :meth:`commit`
    swaps them in; :meth:`fail` cleans up after a failure (the previous set stays as it was
    unless the swap had begun: then the set is marked failed); :meth:`discard` leaves the
    previous set as it was.
    """

    def __init__(self, directory: str | Path, command: str) -> None:
        self.directory = Path(directory)
        self.command = command
        self.names: list[str] = []
        self.staging: Path | None = None
        self._lock_fd: int | None = None
        self._owned: dict[str, list[dict]] = {}  # what the swap may remove (commit)
        self._manifest_before: bytes | None = None  # manifest.json before the swap
        self._manifest_changed = False  # commit replaced manifest.json
        self._touched = False  # commit began removing or replacing files
        self._committed = False  # commit passed its commit point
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

    def write_netcdf(self, name: str, dataset) -> Path:
        """Write an xarray Dataset as ``name`` (NetCDF-4, h5netcdf) into the staging
        directory, straight to the file (:func:`write_netcdf`: never whole in memory)."""
        path = self.path(name)
        try:
            write_netcdf(dataset, path)
        except OSError as err:
            raise WriteError(
                f"cannot write {self.directory / name}: {describe_os_error(err)}"
            ) from None
        return path

    # ------------------------------------------------------------------ swap
    def _previous_files(self, manifest: dict) -> dict[str, list[dict]]:
        """What this command's previous set may have left, by name: the records (size and
        SHA-256) a file there must match to be removed as the set's own.

        A complete set's ``files``, and a set being replaced or failed its ``replacing``.
        Without a manifest (a directory from before manifests, or a fresh one) the
        command's own output names (:data:`KNOWN_FILES`) found as regular files are the
        previous set, recorded as they are now.
        """
        owned: dict[str, list[dict]] = {}

        def own(name: object, records: list[dict]) -> None:
            if _plain_name(name):
                have = owned.setdefault(name, [])
                have += [r for r in records if r not in have]

        entry = manifest.get("sets", {}).get(self.command)
        if isinstance(entry, dict):
            files, replacing = entry.get("files", {}), entry.get("replacing", {})
            if isinstance(files, dict):
                for name, meta in files.items():
                    own(name, _records(meta))
            if isinstance(replacing, dict):
                for name, records in replacing.items():
                    own(name, _records(records))
            elif isinstance(replacing, list):  # an older version's: names, no records
                known = KNOWN_FILES.get(self.command, ())
                for name in replacing:
                    own(name, self._as_found(name) if name in known else [])
        elif not manifest:
            for name in KNOWN_FILES.get(self.command, ()):
                if found := self._as_found(name):  # a symlink there is not the set's
                    own(name, found)
        return owned

    def _as_found(self, name: str) -> list[dict]:
        """The record of the regular file at ``name`` as it is now ([] if there is none)."""
        path = self.directory / name
        if not _is_regular(path):
            return []
        try:
            return [_digest(path, sync=False)]
        except OSError:
            return []

    def _remove_owned(self, owned: dict[str, list[dict]], names) -> list[str]:
        """Remove each of ``names`` that is still the file ``owned`` records for it;
        return the names of the files kept because they are not (symlinks included)."""
        kept = []
        for name in names:
            path = self.directory / name
            if not os.path.lexists(path):
                continue
            if _matches(path, owned.get(name, [])):
                os.unlink(path)
            else:
                kept.append(name)
        return kept

    def _warn_kept(self, kept: list[str]) -> None:
        if not kept:
            return
        one = len(kept) == 1
        warnings.warn(
            f"kept {', '.join(kept)} in {self.directory}: {MANIFEST} lists "
            f"{'it' if one else 'them'} in the {self.command} set, but "
            f"{'it is not the file' if one else 'they are not the files'} recorded there "
            "(changed since, or not written by slenderflight)",
            OutputWarning,
            stacklevel=3,
        )

    def _write_manifest(self, manifest: dict | bytes) -> None:
        """Replace ``manifest.json`` (write + fsync + rename) with ``manifest``."""
        if isinstance(manifest, dict):
            manifest = (json.dumps(manifest, indent=2) + "\n").encode()
        tmp = self.directory / f"{TMP_PREFIX}{os.getpid()}-{MANIFEST}"
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        try:
            _write_new_file(tmp, manifest)
            os.replace(tmp, self.directory / MANIFEST)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise
        _fsync_dir(self.directory)

    def _read_manifest_bytes(self) -> bytes | None:
        """``manifest.json`` as it is (None when absent, not a regular file, or larger than
        a manifest can be: :func:`read_manifest` does not take it either)."""
        try:
            fd = os.open(self.directory / MANIFEST, os.O_RDONLY | os.O_NOFOLLOW)
        except OSError:
            return None
        with os.fdopen(fd, "rb") as fh:
            if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
                return None
            data = fh.read((16 << 20) + 1)
        return data if len(data) <= 16 << 20 else None

    def _manifest_with(self, entry: dict) -> dict:
        sets = read_manifest(self.directory).get("sets", {})
        sets[self.command] = entry
        return {"format": FORMAT, "slenderflight_version": package_version(), "sets": sets}

    def commit(self, **meta) -> list[Path]:
        """Swap the staged files in and write the manifest last; return the final paths.

        ``meta`` (status, case_toml, ...) goes into the set's manifest entry. A previous
        file the manifest lists but that is not the file it records is kept, with one
        :class:`OutputWarning`.
        """
        d = self.directory
        try:
            files = {name: _digest(self.staging / name) for name in self.names}
            _fsync_dir(self.staging)
            self._manifest_before = self._read_manifest_bytes()
            owned = self._previous_files(read_manifest(d))
            for name, record in files.items():  # after a kill inside the swap: either file
                owned[name] = [*owned.get(name, []), record]
            self._owned = owned
            base = {"slenderflight_version": package_version(), **meta}
            writing = {**base, "state": "writing", "started": _now(), "replacing": owned}
            self._manifest_changed = True  # from here on the manifest may say 'writing'
            self._write_manifest(self._manifest_with(writing))
            self._touched = True  # from here on files of the previous set may be gone
            kept = self._remove_owned(owned, [n for n in owned if n not in files])
            for name in files:
                os.replace(self.staging / name, d / name)
            _fsync_dir(d)
            entry = {**base, "state": "complete", "written": _now(), "files": files}
            self._write_manifest(self._manifest_with(entry))
            self._committed = True
        except OSError as err:
            raise WriteError(f"cannot write the results to {d}: {describe_os_error(err)}") from None
        self._cleanup_staging()
        self._warn_kept(kept)
        return [d / name for name in files]

    def fail(self, reason: str, **meta) -> bool:
        """The set could not be written: clean up, and return True when the directory is
        left as it was (the failure came before the swap touched any file).

        Before the swap (staging, or while the manifest was being replaced) the staging
        directory is removed and the previous manifest put back: the previous set stays
        complete. Inside the swap the previous set's files and the new ones are removed
        (only files that match their records: see :meth:`commit`) and the set is marked
        ``"state": "failed"`` with ``reason``, so that no reader mixes two runs.
        """
        self._cleanup_staging()
        if self._committed:
            return True
        if not self._touched:
            if not self._manifest_changed:
                return True
            try:  # the 'writing' manifest may or may not have been renamed in
                before = self._manifest_before
                if self._read_manifest_bytes() != before:
                    if before is None:
                        os.unlink(self.directory / MANIFEST)
                        _fsync_dir(self.directory)
                    else:
                        self._write_manifest(before)
            except OSError:  # the manifest says 'writing': the set is failed, below
                pass
            else:
                return True
        self._fail_swap(reason, **meta)
        return False

    def _fail_swap(self, reason: str, **meta) -> None:
        """Remove both sets' files (those that match their records) and mark it failed."""
        d = self.directory
        owned = self._owned
        with contextlib.suppress(OSError):
            for name, records in self._previous_files(read_manifest(d)).items():
                owned.setdefault(name, [])
                owned[name] += [r for r in records if r not in owned[name]]
        entry = {
            "slenderflight_version": package_version(),
            **meta,
            "state": "failed",
            "error": reason,
            "failed": _now(),
            "files": {},
            "replacing": owned,
        }
        try:
            self._write_manifest(self._manifest_with(entry))
        except OSError:  # no room even for the manifest: claim nothing, then free space
            with contextlib.suppress(OSError):
                os.unlink(d / MANIFEST)
        kept = []
        with contextlib.suppress(OSError):
            kept = self._remove_owned(owned, list(owned))
        if not (d / MANIFEST).exists():
            with contextlib.suppress(OSError):
                self._write_manifest(self._manifest_with(entry))
        self._warn_kept(kept)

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
