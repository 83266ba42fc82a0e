"""The study store: one Parquet row per finished flight, appended in atomic part files.

A study directory holds::

    study.json               the spec, the base case (TOML), the flight count, the columns
                             and the package version; written once, atomically
    part-000000.parquet      rows finished since the previous part (any order of index;
                             a row is keyed by its index and fidelity, "full" or "screen")
    part-000001.parquet      ...
    .slenderflight.lock      flock while a study runs there (a second one is refused)

Each part is written to a hidden temporary name in the directory, fsynced, renamed to its
``part-000001.parquet`` name (a six-digit part number) and the directory fsynced: a killed
run leaves complete parts and at most a temporary file, which the next run removes.
:meth:`Store.finished_statuses` gives the indices ``--resume`` skips; :func:`read_table`
concatenates the parts, sorted by index and deduplicated by index (the first row of an
index kept). No study logic lives here: the rows come in as dictionaries of the columns of
:func:`columns`.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import time
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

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
TMP_PREFIX = ".part-tmp-"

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

__all__ = ["FORMAT", "Store", "columns", "read_table"]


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


def _parts(directory: Path) -> list[tuple[int, Path]]:
    found = []
    for entry in os.scandir(directory):
        m = PART_RE.match(entry.name)
        if m and entry.is_file(follow_symlinks=False):
            found.append((int(m.group(1)), Path(entry.path)))
    return sorted(found)


def _to_pandas(table: pa.Table):
    import pandas as pd

    # integers stay integers where a failed flight left them null
    return table.to_pandas(types_mapper={pa.int64(): pd.Int64Dtype()}.get)


def read_table(directory: str | Path):
    """Every finished row of the study in ``directory`` as a pandas DataFrame: the parts
    concatenated, sorted by ``index`` (then ``fidelity``), one row per index and fidelity."""
    directory = Path(directory)
    meta = json.loads((directory / STUDY_JSON).read_text(encoding="utf-8"))
    schema = pa.schema([(name, _type_of(t)) for name, t in meta["columns"]])
    tables = [pq.read_table(path, schema=schema) for _, path in _parts(directory)]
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


class Store:
    """The rows of one study directory, appended as flights finish.

    Opening it creates the directory if needed, takes its lock and writes ``study.json``
    (or, with ``resume``, checks that the one there describes the same study); a directory
    that already holds a study is refused without ``resume`` (:class:`OutputError`).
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
        for entry in os.scandir(d):
            if entry.name.startswith(TMP_PREFIX):
                with contextlib.suppress(OSError):
                    os.unlink(entry.path)
        meta = {
            "format": FORMAT,
            **meta,
            "columns": [[f.name, str(f.type)] for f in schema],
        }
        path = d / STUDY_JSON
        parts = _parts(d)
        if path.exists():
            try:
                old = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, ValueError) as err:
                raise OutputError(f"{path} is not a study description: {err}") from None
            if not resume:
                raise OutputError(
                    f"{d} already holds a study ({len(parts)} parts); give --resume to "
                    "continue it, or another directory"
                )
            for key in ("format", "spec", "base_case_toml", "n_flights", "columns"):
                if old.get(key) != meta.get(key):
                    raise OutputError(
                        f"cannot resume in {d}: its study.json has a different {key} "
                        "(another study was run there)"
                    )
        else:
            if parts:
                raise OutputError(f"{d} holds part files but no {STUDY_JSON}; not a study")
            write_file_atomic(path, json.dumps(meta, indent=2) + "\n")
        self._next = parts[-1][0] + 1 if parts else 0

    def finished_statuses(self) -> dict[tuple[int, str], str]:
        """The status of each (index, fidelity) with a row in a committed part."""
        done: dict[tuple[int, str], str] = {}
        for _, path in _parts(self.directory):
            table = pq.read_table(path, columns=["index", "fidelity", "status"])
            for key, status in zip(
                zip(
                    table.column("index").to_pylist(),
                    table.column("fidelity").to_pylist(),
                    strict=True,
                ),
                table.column("status").to_pylist(),
                strict=True,
            ):
                done.setdefault(key, status)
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
        """Write the buffered rows as one part (temporary name, fsync, rename)."""
        if not self._buffer:
            return
        table = pa.Table.from_pylist(self._buffer, schema=self.schema)
        sink = pa.BufferOutputStream()
        pq.write_table(table, sink)
        name = f"part-{self._next:06d}.parquet"
        tmp = self.directory / f"{TMP_PREFIX}{name}"
        try:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
            _write_new_file(tmp, sink.getvalue().to_pybytes())
            os.replace(tmp, self.directory / name)
            _fsync_dir(self.directory)
        except OSError as err:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise WriteError(
                f"cannot write {self.directory / name}: {describe_os_error(err)}"
            ) from None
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


def study_meta(spec_dict: dict, base_case_toml: str, n_flights: int) -> dict:
    """What ``study.json`` holds besides the format and the columns."""
    return {
        "slenderflight_version": package_version(),
        "spec": spec_dict,
        "base_case_toml": base_case_toml,
        "n_flights": n_flights,
    }
