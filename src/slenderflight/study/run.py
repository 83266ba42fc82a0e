"""study(spec, out_dir) -> StudyResult: fly a study's flights on an executor into a store.

Executors (every one gives the same rows, bit for bit, but ``wall_time_s``):

* ``serial``: in this process, one flight after the other;
* ``threads`` (the default): a thread pool in this process (the compiled flight releases
  the GIL, so the threads share the cores; nothing is pickled);
* ``processes``: a ``spawn`` process pool; the base case is sent once per worker (its
  initializer), each flight as its index and values;
* ``dask``: a ``distributed.Client`` on ``scheduler`` (an address) or on a
  ``LocalCluster`` of ``dask_local`` single-threaded worker processes; the base case is
  scattered once to every worker.

Every flight is wrapped: a case the draws make invalid or any exception is a row with
status ``error`` and the message; a flight that stops at a limit, fails or runs out of
its wall-time budget is a row with that status. Rows go to the store as flights finish;
``resume`` flies only the indices the store lacks.
"""

from __future__ import annotations

import multiprocessing
import os
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, ThreadPoolExecutor
from concurrent.futures import wait as futures_wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from slenderflight.assembly import assemble
from slenderflight.case import Case
from slenderflight.io import case_to_toml
from slenderflight.output import package_version
from slenderflight.results import Status
from slenderflight.simulation import interrupt_flag, simulate
from slenderflight.study.plan import Flight, Plan
from slenderflight.study.spec import Outputs, Study, StudySpec, base_case, load_study
from slenderflight.study.store import SUMMARY_COLUMNS, Store, columns, read_table, study_meta
from slenderflight.sweep import default_workers

EXECUTORS = ("serial", "threads", "processes", "dask")
#: Statuses of a flight that went as planned; any other row counts as failed.
OK_STATUSES = ("impact", "max_time")

__all__ = ["EXECUTORS", "StudyResult", "fly_row", "histories", "study"]


def fly_row(
    base: Case,
    flight: Flight,
    outputs: Outputs,
    cancel: Callable[[], bool] | None = None,
) -> dict:
    """Fly one flight of a study: its row (never raises for a bad flight)."""
    start = time.perf_counter()
    row: dict[str, Any] = {"index": flight.index, **flight.values}
    try:
        traj = simulate(assemble(base.with_changes(**flight.values)), cancel=cancel)
        s = traj.summary()
        row["status"], row["message"] = s["status"], s["message"]
        if outputs.summary:
            row.update({k: s[k] for k in SUMMARY_COLUMNS})
        if outputs.region_times:
            row.update({f"time_{k}_s": v for k, v in traj.region_times().items()})
        if outputs.history_rate is not None:
            row.update(histories(traj, outputs.history_rate))
        row["rhs_evaluations"] = s["rhs_evaluations"]
    except Exception as err:  # a bad flight is a row, never the end of the study
        text = " ".join(str(err).split()) or type(err).__name__
        row["status"], row["message"] = "error", f"{type(err).__name__}: {text}"
    row["wall_time_s"] = time.perf_counter() - start
    row["slenderflight_version"] = package_version()
    return row


def histories(traj, rate: float) -> dict[str, list[float]]:
    """t, X, Y and the joint angle at ``rate`` [Hz] from t = 0 to the flight's end,
    linearly interpolated between the flight's samples."""
    end = float(traj.t[-1])
    t = np.minimum(np.arange(int(np.floor(end * rate + 1e-9)) + 1) / rate, end)
    y = traj.y
    return {
        "history_t_s": t.tolist(),
        "history_x_m": np.interp(t, traj.t, y[:, 0]).tolist(),
        "history_y_m": np.interp(t, traj.t, y[:, 1]).tolist(),
        "history_joint_angle_rad": np.interp(t, traj.t, y[:, 3] - y[:, 2]).tolist(),
    }


# ---------------------------------------------------------------- process-pool workers
_WORKER_BASE: Case | None = None


def _init_worker(base: Case) -> None:
    global _WORKER_BASE
    _WORKER_BASE = base


def _fly_in_worker(flight: Flight, outputs: Outputs) -> dict:
    return fly_row(_WORKER_BASE, flight, outputs)


def _fly_task(flight: Flight, base: Case, outputs: Outputs) -> dict:
    """A Dask task (``base`` is the scattered base case, the same object per worker)."""
    return fly_row(base, flight, outputs)


@dataclass
class StudyResult:
    """The rows of a study (one per finished flight) and its plan."""

    table: Any  # pandas.DataFrame, sorted by index
    plan: Plan
    directory: Path

    @property
    def complete(self) -> bool:
        """Whether every flight of the plan has a row."""
        return len(self.table) == len(self.plan)

    @property
    def failed(self) -> Any:
        """The rows whose status is not ``impact`` or ``max_time``."""
        return self.table[~self.table["status"].isin(OK_STATUSES)]

    def to_xarray(self):
        """The rows as an ``xarray.Dataset`` whose dimensions are the grid's (named by the
        dotted field, a zip group by its first field) and ``sample`` for Monte Carlo; the
        zipped fields are coordinates along their dimension; missing flights are NaN/None."""
        import xarray as xr

        plan = self.plan
        shape = plan.shape + ((plan.samples,) if plan.samples > 1 else ())
        dims = tuple(d.name for d in plan.dims) + (("sample",) if plan.samples > 1 else ())
        axis_fields = {f for d in plan.dims for f in d.coords}
        coords: dict[str, Any] = {}
        for d in plan.dims:
            for field, values in d.coords.items():
                coords[field] = (d.name, np.asarray(values))
        if plan.samples > 1:
            coords["sample"] = ("sample", np.arange(plan.samples))
        where = self.table["index"].to_numpy(dtype=np.int64)
        data = {}
        for name in self.table.columns:
            if name == "index" or name in axis_fields or name.startswith("history_"):
                continue  # the histories (lists of varying length) stay in the table
            column = self.table[name]
            if column.dtype.kind in "fiu" or str(column.dtype) == "Int64":
                values = np.full(len(plan), np.nan)
                values[where] = column.to_numpy(dtype=float, na_value=np.nan)
            else:
                values = np.full(len(plan), None, dtype=object)
                values[where] = column.to_numpy(dtype=object)
            data[name] = (dims, values.reshape(shape))
        ds = xr.Dataset(data, coords=coords)
        ds.attrs["study"] = plan.spec.name
        return ds


def _check_workers(workers: int | None) -> int:
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"workers must be >= 1; got {workers}")
    return workers


def study(
    spec_or_path: Study | StudySpec | str | os.PathLike,
    out_dir: str | os.PathLike,
    *,
    workers: int | None = None,
    executor: str = "threads",
    scheduler: str | None = None,
    dask_local: int | None = None,
    resume: bool = False,
    progress: Callable[[int, int, int], None] | None = None,
    part_seconds: float = 1.0,
) -> StudyResult:
    """Fly every flight of a study (a :class:`Study`, or a study file) into ``out_dir``.

    ``executor`` is one of :data:`EXECUTORS`; ``scheduler`` (an address) or ``dask_local``
    (a LocalCluster of that many workers) imply ``dask``. ``workers`` threads or processes
    (default: one per core). ``resume`` continues a study already in ``out_dir``, flying
    only the missing indices. ``progress(done, failed, total)`` is called in this process
    as rows arrive (``done`` counts the rows from before a resume). Rows are committed to
    the store at least every ``part_seconds``. Returns the whole table (earlier rows too).
    """
    if isinstance(spec_or_path, StudySpec):
        spec_or_path = Study(spec_or_path, base_case(spec_or_path))
    the_study = spec_or_path if isinstance(spec_or_path, Study) else load_study(spec_or_path)
    if scheduler is not None and dask_local is not None:
        raise ValueError("give scheduler or dask_local, not both")
    if scheduler is not None or dask_local is not None:
        executor = "dask"
    if executor not in EXECUTORS:
        raise ValueError(f"executor must be one of {', '.join(EXECUTORS)}; got {executor!r}")
    workers = _check_workers(workers)
    if dask_local is not None and int(dask_local) < 1:
        raise ValueError(f"dask_local must be >= 1; got {dask_local}")
    spec, base = the_study.spec, the_study.base
    plan = Plan.of(spec)
    fields = {f: list(v) for d in plan.dims for f, v in d.coords.items()}
    fields.update({d.field: [0.0] for d in spec.draws})
    schema = columns(
        fields,
        summary=spec.outputs.summary,
        region_times=spec.outputs.region_times,
        histories=spec.outputs.history_rate is not None,
    )
    meta = study_meta(spec.model_dump(mode="json"), case_to_toml(base), len(plan))
    with Store(out_dir, meta, schema, resume=resume, part_seconds=part_seconds) as store:
        finished = store.finished_statuses()
        todo = plan.flights(skip=finished.keys())
        total = len(plan)
        done = len(finished)
        failed = sum(status not in OK_STATUSES for status in finished.values())
        if progress is not None:
            progress(done, failed, total)
        runner = {"serial": _serial, "threads": _threads, "processes": _processes}.get(
            executor, _dask
        )
        options = {"workers": workers, "scheduler": scheduler, "dask_local": dask_local}
        for row in runner(base, todo, spec.outputs, tick=part_seconds, **options):
            if row is None:  # nothing finished for a while: commit what is buffered
                store.tick()
                continue
            if row["status"] == Status.INTERRUPTED.name.lower():
                continue  # flown again on resume
            store.append(row)
            done += 1
            failed += row["status"] not in OK_STATUSES
            if progress is not None:
                progress(done, failed, total)
    return StudyResult(read_table(out_dir), plan, Path(out_dir))


# ---------------------------------------------------------------- executors
# each yields rows as flights finish, and None when none finished within ``tick`` seconds


def _serial(base, flights: Iterable[Flight], outputs, *, tick, **_) -> Iterator[dict | None]:
    with interrupt_flag() as interrupted:
        for flight in flights:
            if interrupted():
                raise KeyboardInterrupt
            yield fly_row(base, flight, outputs, cancel=interrupted)


def _windowed(
    submit: Callable,
    flights: Iterable[Flight],
    window: int,
    tick: float,
    stop: Callable[[], bool] = lambda: False,
) -> Iterator[dict | None]:
    """Keep ``window`` flights submitted (none more once ``stop()``); yield rows as they
    finish."""
    pending = set()
    flights = iter(flights)
    try:
        while True:
            while len(pending) < window and not stop():
                flight = next(flights, None)
                if flight is None:
                    break
                pending.add(submit(flight))
            if not pending:
                return
            done, pending = futures_wait(pending, timeout=tick, return_when=FIRST_COMPLETED)
            if not done:
                yield None
            for future in done:
                yield future.result()
    finally:
        for future in pending:
            future.cancel()


def _threads(base, flights, outputs, *, workers, tick, **_) -> Iterator[dict | None]:
    with interrupt_flag() as interrupted, ThreadPoolExecutor(max_workers=workers) as pool:

        def submit(flight: Flight):
            return pool.submit(fly_row, base, flight, outputs, interrupted)

        yield from _windowed(submit, flights, 4 * workers, tick, stop=interrupted)
        if interrupted():
            raise KeyboardInterrupt


def _processes(base, flights, outputs, *, workers, tick, **_) -> Iterator[dict | None]:
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(
        max_workers=workers, mp_context=context, initializer=_init_worker, initargs=(base,)
    ) as pool:

        def submit(flight: Flight):
            return pool.submit(_fly_in_worker, flight, outputs)

        try:
            yield from _windowed(submit, flights, 4 * workers, tick)
        except BrokenProcessPool as err:
            raise RuntimeError(
                f"a worker process died ({err}). Out of memory, or a script that calls "
                "study(executor='processes') without an `if __name__ == '__main__':` guard "
                "(workers are spawned and re-import the main module); the finished rows "
                "are kept, --resume continues"
            ) from err


def _dask(
    base, flights, outputs, *, workers, scheduler, dask_local, tick, **_
) -> Iterator[dict | None]:
    from distributed import Client, LocalCluster
    from distributed import wait as dask_wait

    cluster = None
    if scheduler is not None:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(
            n_workers=int(dask_local or workers),
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
        )
        client = Client(cluster)
    try:
        base_future = client.scatter(base, broadcast=True)
        window = 4 * max(1, len(client.scheduler_info().get("workers", {})) or workers)
        pending: set = set()
        flights = iter(flights)
        try:
            while True:
                while len(pending) < window:
                    flight = next(flights, None)
                    if flight is None:
                        break
                    pending.add(client.submit(_fly_task, flight, base_future, outputs, pure=False))
                if not pending:
                    return
                try:
                    done, pending = dask_wait(pending, timeout=tick, return_when="FIRST_COMPLETED")
                except TimeoutError:
                    yield None
                    continue
                pending = set(pending)
                for future in done:
                    yield future.result()
        finally:
            for future in pending:
                future.cancel()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
