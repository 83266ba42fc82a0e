"""The study store: one Parquet row per finished flight, appended in atomic part files.

A study directory holds::

    study.json               the spec, the base case (TOML), the flight count, the columns,
                             the package version and "part_checksums": "sha256"; written
                             once, atomically
    part-000000.parquet      rows finished since the previous part (any order of index;
                             a row is keyed by its index and fidelity, "full" or "screen")
    part-000000.json         the part's size, SHA-256 and row count
    part-000001.parquet      ...
    .slenderflight.lock      flock while a study runs there (a second one is refused)

Each part and its checksum file are written to hidden temporary names in the directory and
fsynced; the checksum file is renamed to its name and the directory fsynced, then the part
is renamed to its ``part-000001.parquet`` name (a six-digit part number, the commit point)
and the directory fsynced again. A killed run leaves complete parts, each with its checksum
file, and at most a temporary part (with, perhaps, its checksum file), which the next run
removes. Every reader verifies every part against its checksum file: a part that is
missing, empty, truncated, altered or unreadable is a :class:`StoreError` naming the file,
and ``--resume`` (``Store(..., resume=True)``) moves such a part aside
(``damaged-part-000001.parquet``, with a :class:`DamagedPartWarning`) so that its rows fly
again. A store written before the checksums (no ``part_checksums`` in ``study.json``) is
read unverified (each part need only be readable Parquet with the study's columns); a resume
writes the checksum files of its readable parts.

:meth:`Store.finished_statuses` gives the indices ``--resume`` skips; :func:`read_table`
concatenates the parts, sorted by index and deduplicated by index (the first row of an
index kept). No study logic lives here: the rows come in as dictionaries of the columns of
:func:`columns`.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import re
import stat
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from slenderflight.case import CaseError
from slenderflight.io import case_from_toml
from slenderflight.output import (
    LOCK,
    OutputError,
    WriteError,
    _fsync_dir,
    _take_lock,
    _write_new_file,
    describe_os_error,
    package_version,
    write_file_atomic,
)

FORMAT = "slenderflight-study/1"
STUDY_JSON = "study.json"
PART_RE = re.compile(r"^part-(\d{6,})\.parquet$")
SUM_RE = re.compile(r"^part-(\d{6,})\.json$")
TMP_PREFIX = ".part-tmp-"
#: The key of ``study.json`` that says every part has a checksum file (absent in a store
#: written before them: its parts are read unverified).
CHECKSUMS = "part_checksums"
DAMAGED_PREFIX = "damaged-"
#: What study.json must hold (besides "format"), and of what JSON type.
META_KEYS: dict[str, type | tuple[type, ...]] = {
    "spec": dict,
    "base_case_toml": str,
    "n_flights": int,
    "columns": list,
}

SUMMARY_COLUMNS: dict[str, pa.DataType] = {
    "range_m": pa.float64(),
    "max_height_m": pa.float64(),
    "flight_time_s": pa.float64(),
    "impact_speed_m_s": pa.float64(),
    "final_joint_region": pa.string(),
    "final_pitch_deg": pa.float64(),
    "final_pitch_forward_deg": pa.float64(),
    "final_joint_angle_deg": pa.float64(),
    "joint_switches": pa.int64(),
    "burnout_time_s": pa.float64(),
    "burnout_speed_m_s": pa.float64(),
    "apogee_time_s": pa.float64(),
    "max_mach": pa.float64(),
    "max_mach_time_s": pa.float64(),
    "max_dynamic_pressure_pa": pa.float64(),
    "max_dynamic_pressure_time_s": pa.float64(),
    "max_angle_of_attack1_deg": pa.float64(),
    "max_angle_of_attack1_time_s": pa.float64(),
    "max_angle_of_attack2_deg": pa.float64(),
    "max_angle_of_attack2_time_s": pa.float64(),
    "max_joint_moment_n_m": pa.float64(),
    "max_joint_moment_time_s": pa.float64(),
}
#: Seconds on each joint region over the flight, and after burn-out (the coast).
REGION_COLUMNS: dict[str, pa.DataType] = {
    "time_lower_s": pa.float64(),
    "time_slack_s": pa.float64(),
    "time_upper_s": pa.float64(),
    "coast_time_lower_s": pa.float64(),
    "coast_time_slack_s": pa.float64(),
    "coast_time_upper_s": pa.float64(),
}
HISTORY_COLUMNS: dict[str, pa.DataType] = {
    "history_t_s": pa.list_(pa.float64()),
    "history_x_m": pa.list_(pa.float64()),
    "history_y_m": pa.list_(pa.float64()),
    "history_joint_angle_rad": pa.list_(pa.float64()),
}
#: The flight's own samples (at its solver.sample_rate), SI and radians.
SAMPLE_COLUMNS: dict[str, pa.DataType] = {
    "sample_t_s": pa.list_(pa.float64()),
    "sample_x_m": pa.list_(pa.float64()),
    "sample_y_m": pa.list_(pa.float64()),
    "sample_theta1_rad": pa.list_(pa.float64()),
    "sample_theta2_rad": pa.list_(pa.float64()),
    "sample_joint_angle_rad": pa.list_(pa.float64()),
    "sample_joint_rate_rad_s": pa.list_(pa.float64()),
    "sample_region": pa.list_(pa.int64()),
}
TAIL_COLUMNS: dict[str, pa.DataType] = {
    "wall_time_s": pa.float64(),
    "rhs_evaluations": pa.int64(),
    "slenderflight_version": pa.string(),
}

__all__ = [
    "FORMAT",
    "DamagedPartWarning",
    "Store",
    "StoreError",
    "columns",
    "read_meta",
    "read_table",
]


class StoreError(OutputError, ValueError):
    """A study directory that cannot be read as a study: an invalid ``study.json``, or a
    part that is missing, damaged or unreadable (one line naming the file; exit status 2
    on the command line, as an :class:`OutputError`)."""


class DamagedPartWarning(UserWarning):
    """A damaged or missing part that ``--resume`` moved aside: its rows fly again."""


def _value_type(values: list) -> pa.DataType:
    kinds = {type(v) for v in values}
    if kinds == {bool}:
        return pa.bool_()
    if kinds == {int}:
        return pa.int64()
    if kinds <= {int, float}:
        return pa.float64()
    return pa.string()


def columns(
    fields: dict[str, list],
    *,
    summary: bool = True,
    region_times: bool = True,
    histories: bool = False,
    samples: bool = False,
) -> pa.Schema:
    """The row schema: index, fidelity, each varied field (by its values' type), status,
    message, the outputs asked for, wall time, right-hand-side evaluations and package
    version."""
    cols: list[tuple[str, pa.DataType]] = [("index", pa.int64()), ("fidelity", pa.string())]
    cols += [(name, _value_type(values)) for name, values in fields.items()]
    cols += [("status", pa.string()), ("message", pa.string())]
    if summary:
        cols += list(SUMMARY_COLUMNS.items())
    if region_times:
        cols += list(REGION_COLUMNS.items())
    if histories:
        cols += list(HISTORY_COLUMNS.items())
    if samples:
        cols += list(SAMPLE_COLUMNS.items())
    cols += list(TAIL_COLUMNS.items())
    return pa.schema(cols)


def _part_name(n: int) -> str:
    return f"part-{n:06d}.parquet"


def _sum_name(n: int) -> str:
    return f"part-{n:06d}.json"


def _numbers(directory: Path) -> set[int]:
    """The part numbers that a part or a checksum file in ``directory`` is named by."""
    found = set()
    for entry in os.scandir(directory):
        m = PART_RE.match(entry.name) or SUM_RE.match(entry.name)
        if m:
            found.add(int(m.group(1)))
    return found


def _parts(directory: Path) -> list[tuple[int, Path]]:
    found = []
    for entry in os.scandir(directory):
        m = PART_RE.match(entry.name)
        if m and entry.is_file(follow_symlinks=False):
            found.append((int(m.group(1)), Path(entry.path)))
    return sorted(found)


class _NotRegular(OSError):
    pass


def _read_regular(path: Path, limit: int | None = None) -> bytes:
    """The bytes of the regular file ``path`` (never through a symlink, never blocking on a
    FIFO); FileNotFoundError when absent, _NotRegular when not a regular file."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
    except OSError as err:
        if err.errno == errno.ELOOP:
            raise _NotRegular(errno.ELOOP, "a symlink") from None
        raise
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise _NotRegular(errno.EINVAL, "not a regular file")
        chunks = []
        size = 0
        while chunk := os.read(fd, 1 << 20):
            chunks.append(chunk)
            size += len(chunk)
            if limit is not None and size > limit:
                raise _NotRegular(errno.EFBIG, f"larger than {limit} bytes")
        return b"".join(chunks)
    finally:
        os.close(fd)


def _first_line(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    return text[0] if text else type(err).__name__


def read_meta(directory: str | Path) -> dict:
    """The ``study.json`` of ``directory``, checked: a JSON object of this format with the
    spec, the base case, the flight count and the columns (with known Arrow types);
    :class:`StoreError` naming the file and what is wrong otherwise."""
    path = Path(directory) / STUDY_JSON
    what = f"{path} is not a valid study description"
    try:
        data = _read_regular(path, limit=256 << 20)
    except FileNotFoundError:
        raise StoreError(f"{Path(directory)} holds no study (no {STUDY_JSON})") from None
    except OSError as err:
        raise StoreError(f"cannot read {path}: {describe_os_error(err)}") from None
    try:
        meta = json.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise StoreError(f"{what}: not UTF-8 text") from None
    except ValueError as err:
        raise StoreError(f"{what}: not JSON ({_first_line(err)})") from None
    if not isinstance(meta, dict):
        raise StoreError(f"{what}: a JSON {type(meta).__name__}, not an object")
    if meta.get("format") != FORMAT:
        raise StoreError(f"{what}: its format is {meta.get('format')!r}, not {FORMAT!r}")
    for key, kind in META_KEYS.items():
        if key not in meta:
            raise StoreError(f"{what}: it has no {key!r}")
        if not isinstance(meta[key], kind) or isinstance(meta[key], bool):
            raise StoreError(f"{what}: its {key!r} is not a JSON {kind.__name__}")
    try:
        _schema_of(meta)
    except (TypeError, ValueError, KeyError, IndexError):
        raise StoreError(
            f"{what}: its 'columns' is not a list of [name, type] pairs of known types"
        ) from None
    if meta.get(CHECKSUMS, "sha256") != "sha256":
        raise StoreError(f"{what}: its {CHECKSUMS!r} is {meta[CHECKSUMS]!r}, not 'sha256'")
    return meta


def _schema_of(meta: dict) -> pa.Schema:
    fields = []
    for name, kind in meta["columns"]:
        if not isinstance(name, str) or not isinstance(kind, str):
            raise TypeError(name)
        fields.append((name, _type_of(kind)))
    return pa.schema(fields)


@dataclass(frozen=True)
class _Damage:
    """What is wrong with one part: ``path`` the file named (the part or its checksum
    file), ``what`` the reason, ``rows`` its row count if its checksum file gives it."""

    number: int
    path: Path
    what: str
    rows: int | None = None

    def line(self) -> str:
        return f"{self.path} {self.what}"


def _read_sum(path: Path) -> dict:
    """A part's checksum file: {"part", "size", "sha256", "rows"}; ValueError if invalid."""
    try:
        data = json.loads(_read_regular(path, limit=1 << 16).decode("utf-8"))
    except FileNotFoundError:
        raise
    except (OSError, ValueError) as err:
        raise ValueError(_first_line(err)) from None
    if not (
        isinstance(data, dict)
        and isinstance(data.get("size"), int)
        and isinstance(data.get("rows"), int)
        and isinstance(data.get("sha256"), str)
        and re.fullmatch(r"[0-9a-f]{64}", data["sha256"])
    ):
        raise ValueError("not a checksum record (size, sha256, rows)")
    return data


def _check_bytes(data: bytes, want: dict) -> str | None:
    """What is wrong with a part's bytes against its checksum record (None: nothing)."""
    size, expected = len(data), want["size"]
    if size == 0 and expected > 0:
        return f"is empty (0 of its {expected} bytes)"
    if size < expected:
        return f"is truncated ({size} of its {expected} bytes)"
    if size > expected:
        return f"has {size} bytes, more than its {expected}"
    if hashlib.sha256(data).hexdigest() != want["sha256"]:
        return "is corrupt (its bytes do not match the SHA-256 of its checksum file)"
    return None


def _scan(
    directory: Path, meta: dict, schema: pa.Schema
) -> tuple[list[tuple[int, pa.Table, dict]], list[_Damage]]:
    """Every committed part of ``directory``, verified and read: (number, table, checksum
    record) for the good ones (the record computed for an unverified part), and the
    damaged ones. A checksum file whose part is still a temporary file (a part being
    committed, or left by a kill) is neither."""
    checked = meta.get(CHECKSUMS) == "sha256"
    good: list[tuple[int, pa.Table, dict]] = []
    bad: list[_Damage] = []
    for n in sorted(_numbers(directory)):
        part, sum_path = directory / _part_name(n), directory / _sum_name(n)
        tmp = directory / f"{TMP_PREFIX}{_part_name(n)}"
        # the writer renames the checksum file in before the part: look at the part first,
        # then its checksum file, so that a part seen has its checksum file seen too
        try:
            data = _read_regular(part)
        except FileNotFoundError:
            data = None
        except _NotRegular as err:
            bad.append(_Damage(n, part, f"is {err.strerror}"))
            continue
        except OSError as err:
            bad.append(_Damage(n, part, f"cannot be read: {describe_os_error(err)}"))
            continue
        try:
            want = _read_sum(sum_path)
        except FileNotFoundError:
            want = None
        except ValueError as err:
            if data is None and not os.path.lexists(tmp):
                bad.append(_Damage(n, sum_path, f"is not a valid checksum file ({err})"))
            elif data is not None:
                bad.append(
                    _Damage(n, part, f"has an invalid checksum file {sum_path.name} ({err})")
                )
            continue
        if data is None:
            if want is None or os.path.lexists(tmp):
                continue  # in flight (or left by a kill): not committed
            try:  # committed since we looked (the temporary file is gone)
                data = _read_regular(part)
            except FileNotFoundError:
                bad.append(
                    _Damage(
                        n,
                        part,
                        f"is missing (its checksum file {sum_path.name} lists {want['rows']} rows)",
                        want["rows"],
                    )
                )
                continue
            except OSError as err:
                bad.append(_Damage(n, part, f"cannot be read: {describe_os_error(err)}"))
                continue
        if want is not None:
            problem = _check_bytes(data, want)
            if problem is not None:
                bad.append(_Damage(n, part, problem, want["rows"]))
                continue
        elif checked:
            bad.append(_Damage(n, part, f"has no checksum file ({sum_path.name} is missing)"))
            continue
        elif not data:
            bad.append(_Damage(n, part, "is empty (0 bytes)"))
            continue
        try:
            table = pq.read_table(pa.BufferReader(data), schema=schema)
        except (pa.ArrowException, OSError, ValueError, TypeError) as err:
            bad.append(
                _Damage(
                    n,
                    part,
                    f"is not a Parquet file of the study's columns ({_first_line(err)})",
                    None if want is None else want["rows"],
                )
            )
            continue
        if want is None:
            want = _record(part.name, data, table.num_rows)
        good.append((n, table, want))
    return good, bad


def _record(name: str, data: bytes, rows: int) -> dict:
    return {
        "part": name,
        "size": len(data),
        "sha256": hashlib.sha256(data).hexdigest(),
        "rows": rows,
    }


def _damage_error(bad: list[_Damage]) -> StoreError:
    """One line: the first damaged part and what is wrong, and how many more there are."""
    more = ""
    if len(bad) > 1:
        names = ", ".join(b.path.name for b in bad[1:4]) + (", ..." if len(bad) > 4 else "")
        more = f" (and {len(bad) - 1} more: {names})"
    return StoreError(
        f"damaged study store: {bad[0].line()}{more}; a --resume of the study moves the "
        "damaged parts aside and flies their rows again"
    )


def _to_pandas(table: pa.Table):
    import pandas as pd

    # integers stay integers where a failed flight left them null
    return table.to_pandas(types_mapper={pa.int64(): pd.Int64Dtype()}.get)


def read_table(directory: str | Path):
    """Every finished row of the study in ``directory`` as a pandas DataFrame: the parts
    concatenated, sorted by ``index`` (then ``fidelity``), one row per index and fidelity.

    Every part is verified against its checksum file first: an invalid ``study.json`` or a
    part that is missing, empty, truncated, altered or unreadable is a :class:`StoreError`
    naming the file (``--resume`` mends the store)."""
    directory = Path(directory)
    meta = read_meta(directory)
    schema = _schema_of(meta)
    try:
        good, bad = _scan(directory, meta, schema)
    except OSError as err:
        raise StoreError(f"cannot read {directory}: {describe_os_error(err)}") from None
    if bad:
        raise _damage_error(bad)
    tables = [table for _, table, _ in good]
    table = pa.concat_tables(tables) if tables else schema.empty_table()
    frame = _to_pandas(table)
    key = ["index", "fidelity"]
    frame = frame.sort_values(key, kind="stable").drop_duplicates(key, keep="first")
    return frame.reset_index(drop=True)


_TYPES = {"int64": pa.int64(), "double": pa.float64(), "string": pa.string(), "bool": pa.bool_()}


def _type_of(name: str) -> pa.DataType:
    if name.startswith("list<"):  # "list<item: double>"
        return pa.list_(_TYPES[name.split(":", 1)[1].strip(" >")])
    return _TYPES[name]


def _aside(directory: Path, name: str) -> Path:
    """A free name for a damaged part moved aside: damaged-NAME, damaged-2-NAME, ..."""
    target = directory / f"{DAMAGED_PREFIX}{name}"
    k = 2
    while os.path.lexists(target):
        target = directory / f"{DAMAGED_PREFIX}{k}-{name}"
        k += 1
    return target


class Store:
    """The rows of one study directory, appended as flights finish.

    Opening it creates the directory if needed, takes its lock and writes ``study.json``
    (or, with ``resume``, checks that the one there describes the same study, and moves
    each damaged or missing part aside with a :class:`DamagedPartWarning`, so that its rows
    count as not flown); a directory that already holds a study is refused without
    ``resume`` (:class:`OutputError`; an invalid ``study.json``: :class:`StoreError`).
    Rows are buffered and written as one part when ``part_seconds`` have passed since the
    last part (checked at each :meth:`append` and :meth:`tick`) or ``part_rows`` are
    buffered, and by :meth:`flush` / :meth:`close`.
    """

    def __init__(
        self,
        directory: str | Path,
        meta: dict[str, Any],
        schema: pa.Schema,
        *,
        resume: bool = False,
        part_rows: int = 1000,
        part_seconds: float = 1.0,
    ) -> None:
        self.directory = Path(directory)
        self.schema = schema
        self.part_rows = int(part_rows)
        self.part_seconds = float(part_seconds)
        self._buffer: list[dict] = []
        self._last = time.monotonic()
        self._fd: int | None = None
        d = self.directory
        if d.is_symlink() or (d.exists() and not d.is_dir()):
            raise OutputError(f"cannot use {d} as a study directory: not a directory")
        try:
            d.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise OutputError(f"cannot create {d}: {describe_os_error(err)}") from None
        self._fd = _take_lock(
            d / LOCK,
            in_use=f"study directory {d} is in use by another slenderflight process",
            unwritable=f"cannot write into {d}",
            symlink=f"{d / LOCK} is a symlink; remove it",
        )
        try:
            self._open(meta, schema, resume)
        except BaseException:
            self.close()
            raise

    def _open(self, meta: dict, schema: pa.Schema, resume: bool) -> None:
        d = self.directory
        meta = {
            "format": FORMAT,
            **meta,
            "columns": [[f.name, str(f.type)] for f in schema],
            CHECKSUMS: "sha256",
        }
        path = d / STUDY_JSON
        if os.path.lexists(path):
            old = read_meta(d)
            if not resume:
                raise OutputError(
                    f"{d} already holds a study ({len(_parts(d))} parts); give --resume to "
                    "continue it, or another directory"
                )
            for key in ("format", "spec", "base_case_toml", "n_flights", "columns"):
                if key == "base_case_toml" and same_case(old.get(key), meta.get(key)):
                    continue
                if old.get(key) != meta.get(key):
                    raise OutputError(
                        f"cannot resume in {d}: its study.json has a different {key} "
                        "(another study was run there)"
                    )
            self._mend(old, schema)
        else:
            self._remove_temporaries()
            if _numbers(d):
                raise OutputError(f"{d} holds part files but no {STUDY_JSON}; not a study")
            write_file_atomic(path, json.dumps(meta, indent=2) + "\n")
        numbers = _numbers(d)
        self._next = max(numbers) + 1 if numbers else 0

    def _remove_temporaries(self) -> None:
        """Remove what a killed run left: temporary files, and the checksum file of a part
        it had not yet renamed in (the part's temporary file is still there)."""
        d = self.directory
        for n in _numbers(d):
            if os.path.lexists(d / f"{TMP_PREFIX}{_part_name(n)}") and not os.path.lexists(
                d / _part_name(n)
            ):
                with contextlib.suppress(OSError):
                    os.unlink(d / _sum_name(n))
        for entry in os.scandir(d):
            if entry.name.startswith(TMP_PREFIX):
                with contextlib.suppress(OSError):
                    os.unlink(entry.path)

    def _mend(self, meta: dict, schema: pa.Schema) -> None:
        """On resume: move each damaged or missing part aside (a DamagedPartWarning each;
        its rows count as not flown), and in a store from before the checksums write the
        checksum file of each readable part and mark study.json."""
        d = self.directory
        self._remove_temporaries()
        try:
            good, bad = _scan(d, meta, schema)
        except OSError as err:
            raise OutputError(f"cannot read {d}: {describe_os_error(err)}") from None
        try:
            for damage in bad:
                n = damage.number
                part, sum_path = d / _part_name(n), d / _sum_name(n)
                rows = "its rows" if damage.rows is None else f"its {damage.rows} rows"
                if os.path.lexists(part):
                    aside = _aside(d, part.name)
                    os.rename(part, aside)
                    said = f"moved aside to {aside.name}; {rows} fly again"
                else:
                    said = f"{rows} fly again"
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(sum_path)
                _fsync_dir(d)
                warnings.warn(f"{damage.line()}: {said}", DamagedPartWarning, stacklevel=4)
            if meta.get(CHECKSUMS) != "sha256":
                for n, _, record in good:
                    if not os.path.lexists(d / _sum_name(n)):
                        self._write_sum(n, record)
                _fsync_dir(d)
                write_file_atomic(
                    d / STUDY_JSON, json.dumps({**meta, CHECKSUMS: "sha256"}, indent=2) + "\n"
                )
        except OSError as err:
            raise WriteError(f"cannot mend the study store {d}: {describe_os_error(err)}") from None

    def _write_sum(self, n: int, record: dict) -> None:
        """Write part ``n``'s checksum file (temporary name, fsync, rename; no dir fsync)."""
        name = _sum_name(n)
        tmp = self.directory / f"{TMP_PREFIX}{name}"
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        _write_new_file(tmp, (json.dumps(record) + "\n").encode())
        os.replace(tmp, self.directory / name)

    def finished_statuses(self) -> dict[tuple[int, str], str]:
        """The status of each (index, fidelity) with a row in a committed part."""
        done: dict[tuple[int, str], str] = {}
        frame = read_table(self.directory)
        for index, fidelity, status in zip(
            frame["index"], frame["fidelity"], frame["status"], strict=True
        ):
            done.setdefault((int(index), fidelity), status)
        return done

    def append(self, row: dict) -> None:
        """Buffer one finished flight's row; write a part when one is due."""
        self._buffer.append(row)
        self.tick()

    def tick(self) -> None:
        """Write the buffered rows as a part if ``part_seconds`` or ``part_rows`` are due."""
        if self._buffer and (
            len(self._buffer) >= self.part_rows
            or time.monotonic() - self._last >= self.part_seconds
        ):
            self.flush()

    def flush(self) -> None:
        """Write the buffered rows as one part: the part and its checksum file to temporary
        names (fsynced), the checksum file renamed in, then the part (the commit point)."""
        if not self._buffer:
            return
        table = pa.Table.from_pylist(self._buffer, schema=self.schema)
        sink = pa.BufferOutputStream()
        pq.write_table(table, sink)
        data = sink.getvalue().to_pybytes()
        d = self.directory
        name = _part_name(self._next)
        tmp = d / f"{TMP_PREFIX}{name}"
        committed = False
        try:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
            _write_new_file(tmp, data)
            self._write_sum(self._next, _record(name, data, table.num_rows))
            _fsync_dir(d)
            os.replace(tmp, d / name)
            committed = True
            _fsync_dir(d)
        except OSError as err:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            if not committed:
                with contextlib.suppress(OSError):
                    os.unlink(d / _sum_name(self._next))
                with contextlib.suppress(OSError):
                    os.unlink(d / f"{TMP_PREFIX}{_sum_name(self._next)}")
            raise WriteError(f"cannot write {d / name}: {describe_os_error(err)}") from None
        self._next += 1
        self._buffer.clear()
        self._last = time.monotonic()

    def close(self) -> None:
        """Write what is buffered and release the lock."""
        try:
            if self._fd is not None:
                self.flush()
        finally:
            if self._fd is not None:
                os.close(self._fd)
                self._fd = None

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def same_case(old: object, new: object) -> bool:
    """Whether two case dumps are the same case: the same text, or texts that validate to
    equal cases (a dump written by an earlier version, whose keys or their order differ)."""
    if old == new:
        return True
    if not isinstance(old, str) or not isinstance(new, str):
        return False
    try:
        return case_from_toml(old) == case_from_toml(new)
    except CaseError:
        return False


def study_meta(spec_dict: dict, base_case_toml: str, n_flights: int) -> dict:
    """What ``study.json`` holds besides the format and the columns."""
    return {
        "slenderflight_version": package_version(),
        "spec": spec_dict,
        "base_case_toml": base_case_toml,
        "n_flights": n_flights,
    }
