"""study(spec, out_dir) -> StudyResult: fly a study's flights on an executor into a store.

Executors (every one gives the same rows, bit for bit, but ``wall_time_s``):

* ``serial``: in this process, one flight after the other;
* ``threads`` (the default): a thread pool in this process (the compiled flight releases
  the GIL, so the threads share the cores; nothing is pickled);
* ``processes``: a ``spawn`` process pool; the base case is sent once per worker (its
  initializer, which also makes the worker exit when this process dies, SIGKILL included:
  :func:`watch_parent`), each flight as its index and values;
* ``dask``: a ``distributed.Client`` on ``scheduler`` (an address, checked within
  ``scheduler_timeout``: :func:`check_scheduler`) or on a ``LocalCluster`` of
  ``dask_local`` single-threaded worker processes (no fixed port; its workers exit with
  their nanny, in this process); the base case is scattered once to every worker.

Every flight is wrapped: a case the draws make invalid or any exception is a row with
status ``error`` and the message; a flight that stops at a limit, fails or runs out of
its wall-time budget is a row with that status. Rows go to the store as flights finish;
``resume`` flies only the indices the store lacks.
"""

from __future__ import annotations

import math
import multiprocessing
import multiprocessing.connection
import os
import socket
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, ThreadPoolExecutor
from concurrent.futures import wait as futures_wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from slenderflight.assembly import assemble
from slenderflight.case import Case
from slenderflight.io import case_to_toml
from slenderflight.output import package_version
from slenderflight.results import Status
from slenderflight.simulation import interrupt_flag, simulate
from slenderflight.study.ladder import ladder_report, refly
from slenderflight.study.maps import FIDELITIES, FULL, SCREEN, map_dataset, outcomes, to_dataset
from slenderflight.study.plan import Flight, Plan
from slenderflight.study.refine import Outcome
from slenderflight.study.spec import (
    Outputs,
    Study,
    StudySpec,
    base_case,
    load_study,
    screen_case,
)
from slenderflight.study.store import SUMMARY_COLUMNS, Store, columns, read_table, study_meta
from slenderflight.sweep import default_workers
from slenderflight.workers import watch_parent

EXECUTORS = ("serial", "threads", "processes", "dask")
#: Statuses of a flight that went as planned; any other row counts as failed.
OK_STATUSES = ("impact", "max_time")

__all__ = [
    "EXECUTORS",
    "SchedulerError",
    "StudyResult",
    "check_scheduler",
    "fly_row",
    "histories",
    "open_study",
    "samples",
    "study",
    "watch_parent",
]


def fly_row(
    base: Case,
    flight: Flight,
    outputs: Outputs,
    cancel: Callable[[], bool] | None = None,
    *,
    fidelity: str = FULL,
    sections: dict | None = None,
) -> dict:
    """Fly one flight of a study: its row (never raises for a bad flight). ``sections``
    caches the assembled sections across the flights of one worker
    (:func:`~slenderflight.assembly.assemble`)."""
    start = time.perf_counter()
    row: dict[str, Any] = {"index": flight.index, "fidelity": fidelity, **flight.values}
    try:
        model = assemble(base.with_changes(**flight.values), sections)
        traj = simulate(model, cancel=cancel)
        s = traj.summary()
        row["status"], row["message"] = s["status"], s["message"]
        if outputs.summary:
            row.update({k: s[k] for k in SUMMARY_COLUMNS})
        if outputs.region_times:
            row.update({f"time_{k}_s": v for k, v in traj.region_times().items()})
            coast = traj.region_times(model.burn_time)
            row.update({f"coast_time_{k}_s": v for k, v in coast.items()})
        if outputs.history_rate is not None:
            row.update(histories(traj, outputs.history_rate))
        if outputs.samples:
            row.update(samples(traj))
        row["rhs_evaluations"] = s["rhs_evaluations"]
    except Exception as err:  # a bad flight is a row, never the end of the study
        text = " ".join(str(err).split()) or type(err).__name__
        row["status"], row["message"] = "error", f"{type(err).__name__}: {text}"
    row["wall_time_s"] = time.perf_counter() - start
    row["slenderflight_version"] = package_version()
    return row


class SectionCache(OrderedDict):
    """A worker's assembled sections (:func:`~slenderflight.assembly.assemble`), the
    ``maxsize`` used last kept: a study over a section field keeps memory bounded."""

    def __init__(self, maxsize: int = 64) -> None:
        super().__init__()
        self.maxsize = maxsize

    def __getitem__(self, key):
        value = super().__getitem__(key)
        self.move_to_end(key)
        return value

    def __setitem__(self, key, value) -> None:
        super().__setitem__(key, value)
        self.move_to_end(key)
        while len(self) > self.maxsize:
            self.popitem(last=False)

    def __reduce__(self):  # sent to workers empty: each worker fills its own
        return (SectionCache, (self.maxsize,))


@dataclass
class Work:
    """What every worker holds once: the base case of each fidelity, the outputs, and the
    worker's cache of assembled sections (filled as it flies)."""

    bases: dict[str, Case]
    outputs: Outputs
    sections: SectionCache = field(default_factory=SectionCache)

    def fly(self, task: tuple[Flight, str], cancel: Callable[[], bool] | None = None) -> dict:
        """The row of ``task`` = (flight, fidelity)."""
        flight, fidelity = task
        return fly_row(
            self.bases[fidelity],
            flight,
            self.outputs,
            cancel,
            fidelity=fidelity,
            sections=self.sections,
        )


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


def samples(traj) -> dict[str, list]:
    """Every sample of the flight: t, X, Y, both pitch angles, joint angle and rate, and
    the contact region (-1 lower, 0 slack, +1 upper)."""
    y, d = traj.y, traj.derived()
    return {
        "sample_t_s": traj.t.tolist(),
        "sample_x_m": y[:, 0].tolist(),
        "sample_y_m": y[:, 1].tolist(),
        "sample_theta1_rad": y[:, 2].tolist(),
        "sample_theta2_rad": y[:, 3].tolist(),
        "sample_joint_angle_rad": d["joint_angle"].tolist(),
        "sample_joint_rate_rad_s": d["joint_rate"].tolist(),
        "sample_region": traj.region.astype(int).tolist(),
    }


# ---------------------------------------------------------------- process-pool workers
_WORKER: Work | None = None  # this worker process's Work (set by the pool's initializer)


def _init_worker(work: Work) -> None:
    global _WORKER
    watch_parent()
    _WORKER = work


def _fly_in_worker(task: tuple[Flight, str]) -> dict:
    return _WORKER.fly(task)


def _fly_task(task: tuple[Flight, str], work: Work) -> dict:
    """A Dask task (``work`` is scattered: the same object, and cache, per worker)."""
    return work.fly(task)


@dataclass
class StudyResult:
    """The rows of a study (one per finished flight) and its plan."""

    table: Any  # pandas.DataFrame, sorted by index
    plan: Plan
    directory: Path

    @property
    def complete(self) -> bool:
        """Whether every flight the study asks for has a row: every point of a plain grid;
        for a refined study every point its refinement asks for (replayed from the rows);
        with a ladder, the full-fidelity flights it chooses too."""
        plan, table = self.plan, self.table
        first = SCREEN if plan.spec.ladder is not None else FULL
        have = set(table.loc[table["fidelity"] == first, "index"])
        if plan.refinement is None:
            if len(have) != len(plan):
                return False
        else:
            try:
                plan.refinement.requested(outcomes(table, first).__getitem__)
            except KeyError:
                return False
        if plan.spec.ladder is None:
            return True
        near, sampled = refly(plan, table)
        return set(near + sampled) <= set(table.loc[table["fidelity"] == FULL, "index"])

    @property
    def failed(self) -> Any:
        """The rows whose status is not ``impact`` or ``max_time``."""
        return self.table[~self.table["status"].isin(OK_STATUSES)]

    def to_xarray(self, fidelity: str = FULL):
        """The rows of ``fidelity`` ("full", or "screen" with a ladder) as an
        ``xarray.Dataset`` whose dimensions are the grid's (named by the dotted field, a zip
        group by its first field) and ``sample`` for Monte Carlo; the zipped fields are
        coordinates along their dimension; points without a row are NaN / None. A refined
        study's dimensions are its lattice (:func:`~slenderflight.study.maps.to_dataset`)."""
        return to_dataset(self.plan, self.table, fidelity)

    def map_dataset(self):
        """The outcome map: the points a refined study did not fly filled from their cell,
        the screened points replaced by full-fidelity flights where a ladder flew them,
        ``flown`` and ``fidelity`` per point (:func:`~slenderflight.study.maps.map_dataset`)."""
        return map_dataset(self.plan, self.table)

    def ladder(self) -> dict | None:
        """How the ladder's two fidelities compare (None without ``[ladder]``;
        :func:`~slenderflight.study.ladder.ladder_report`)."""
        if self.plan.spec.ladder is None:
            return None
        return ladder_report(self.plan, self.table)


def open_study(directory: str | os.PathLike) -> StudyResult:
    """The study in ``directory`` (its ``study.json`` and every committed row), as
    :func:`study` returned it; a study still running or killed gives the rows so far."""
    from slenderflight.study.store import STUDY_JSON, StoreError, read_meta

    directory = Path(directory)
    meta = read_meta(directory)
    try:
        plan = Plan.of(StudySpec.model_validate(meta["spec"]))
    except ValueError as err:  # pydantic's ValidationError is a ValueError
        problems = getattr(err, "errors", lambda: [])()
        if problems:
            where = ".".join(str(p) for p in problems[0]["loc"]) or "spec"
            reason = f"{where}: {problems[0]['msg']}"
        else:
            reason = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise StoreError(
            f"{directory / STUDY_JSON} is not a valid study description: its 'spec' is "
            f"not a valid study ({reason})"
        ) from None
    return StudyResult(read_table(directory), plan, directory)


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
    scheduler_timeout: float = 10.0,
) -> StudyResult:
    """Fly every flight of a study (a :class:`Study`, or a study file) into ``out_dir``.

    ``executor`` is one of :data:`EXECUTORS`; ``scheduler`` (an address) or ``dask_local``
    (a LocalCluster of that many workers) imply ``dask``. ``workers`` threads or processes
    (default: one per core). ``resume`` continues a study already in ``out_dir``, flying
    only the missing indices. ``progress(done, failed, total)`` is called in this process
    as rows arrive (``done`` counts the rows from before a resume). Rows are committed to
    the store at least every ``part_seconds``. Returns the whole table (earlier rows too).

    The executor is opened before the store: a scheduler that cannot be used within about
    ``scheduler_timeout`` seconds (refused, silent, not Dask, no worker: :class:`SchedulerError`,
    one line naming the address and the timeout) leaves nothing in ``out_dir``. Workers
    that this process starts exit with it, even when it is killed (:func:`watch_parent`;
    Dask's own workers watch their nanny).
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
    scheduler_timeout = _scheduler_timeout(scheduler_timeout)
    spec, base = the_study.spec, the_study.base
    plan = Plan.of(spec)
    fields = {f: list(v) for d in plan.dims for f, v in d.coords.items()}
    fields.update({d.field: [0.0] for d in spec.draws})
    schema = columns(
        fields,
        summary=spec.outputs.summary,
        region_times=spec.outputs.region_times,
        histories=spec.outputs.history_rate is not None,
        samples=spec.outputs.samples,
    )
    bases = {FULL: base}
    if spec.ladder is not None:
        bases[SCREEN] = screen_case(spec, base)
    work = Work(bases, spec.outputs)
    meta = study_meta(spec.model_dump(mode="json"), case_to_toml(base), len(plan))
    open_executor = {
        "serial": _serial,
        "threads": _threads,
        "processes": _processes,
        "dask": _dask,
    }[executor]
    options = {
        "workers": workers,
        "scheduler": scheduler,
        "dask_local": dask_local,
        "timeout": scheduler_timeout,
    }
    # the executor first: one that cannot start leaves no store behind (a plain retry works)
    with (
        open_executor(work, tick=part_seconds, **options) as run,
        Store(out_dir, meta, schema, resume=resume, part_seconds=part_seconds) as store,
    ):
        flights = _Flights(plan, store, run, progress)
        first = SCREEN if spec.ladder is not None else FULL
        if plan.refinement is None:
            flights.fly(range(len(plan)), first)
        else:
            outcome = flights.outcome(first)
            plan.refinement.run(lambda indices: flights.fly(indices, first), outcome)
        if spec.ladder is not None:
            store.flush()
            near, sampled = refly(plan, read_table(out_dir))
            flights.fly(sorted(near + sampled), FULL)
    return StudyResult(read_table(out_dir), plan, Path(out_dir))


class _Flights:
    """Flies lists of (index, fidelity) through an executor into the store, skipping what
    the store holds, and keeps each finished flight's outcome for the refinement."""

    def __init__(self, plan: Plan, store: Store, run, progress) -> None:
        self.plan, self.store, self.run, self.progress = plan, store, run, progress
        self.outcomes: dict[tuple[int, str], Outcome] = {}
        self._reported: tuple | None = None
        table = read_table(store.directory)
        for fidelity in FIDELITIES:
            for index, found in outcomes(table, fidelity).items():
                self.outcomes[(index, fidelity)] = found
        self.done = len(self.outcomes)
        self.failed = sum(o.status not in OK_STATUSES for o in self.outcomes.values())
        self.total = len(plan) if plan.refinement is None and plan.spec.ladder is None else 0
        self.total = max(self.total, self.done)
        self._report()

    def _report(self) -> None:
        state = (self.done, self.failed, self.total)
        if self.progress is not None and state != self._reported:
            self.progress(*state)
        self._reported = state

    def outcome(self, fidelity: str) -> Callable[[int], Outcome]:
        """The outcome of index at ``fidelity`` (KeyError if not flown)."""
        return lambda index: self.outcomes[(index, fidelity)]

    def fly(self, indices: Iterable[int], fidelity: str) -> None:
        """Fly those of ``indices`` at ``fidelity`` that have no row yet."""
        todo = [i for i in indices if (i, fidelity) not in self.outcomes]
        self.total = max(self.total, self.done + len(todo))
        self._report()
        tasks = ((self.plan.flight(i), fidelity) for i in todo)
        interrupted = False
        for row in self.run(tasks):
            if row is None:  # nothing finished for a while: commit what is buffered
                self.store.tick()
                continue
            if row["status"] == Status.INTERRUPTED.name.lower():
                interrupted = True  # flown again on resume
                continue
            self.store.append(row)
            summary = row.get("range_m")
            self.outcomes[(row["index"], fidelity)] = Outcome(
                row["status"],
                row.get("final_joint_region"),
                None if summary is None else float(summary),
            )
            self.done += 1
            self.failed += row["status"] not in OK_STATUSES
            self._report()
        if interrupted:  # whichever executor: a level is never left with a flight missing
            raise KeyboardInterrupt


# ---------------------------------------------------------------- executors
# each is a context manager giving run(tasks): an iterator of the rows of the tasks as they
# finish, and of None when none finished within ``tick`` seconds.


@contextmanager
def _serial(work: Work, *, tick, **_):
    with interrupt_flag() as interrupted:

        def run(tasks) -> Iterator[dict | None]:
            for task in tasks:
                if interrupted():
                    raise KeyboardInterrupt
                yield work.fly(task, cancel=interrupted)
            if interrupted():  # during the last flight
                raise KeyboardInterrupt

        yield run


def _windowed(
    submit: Callable,
    tasks: Iterable,
    window: int,
    tick: float,
    stop: Callable[[], bool] = lambda: False,
) -> Iterator[dict | None]:
    """Keep ``window`` tasks submitted (none more once ``stop()``); yield rows as they
    finish."""
    pending = set()
    tasks = iter(tasks)
    try:
        while True:
            while len(pending) < window and not stop():
                task = next(tasks, None)
                if task is None:
                    break
                pending.add(submit(task))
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


@contextmanager
def _threads(work: Work, *, workers, tick, **_):
    with interrupt_flag() as interrupted, ThreadPoolExecutor(max_workers=workers) as pool:

        def run(tasks) -> Iterator[dict | None]:
            yield from _windowed(
                lambda task: pool.submit(work.fly, task, interrupted),
                tasks,
                4 * workers,
                tick,
                stop=interrupted,
            )
            if interrupted():
                raise KeyboardInterrupt

        yield run


@contextmanager
def _processes(work: Work, *, workers, tick, **_):
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(
        max_workers=workers, mp_context=context, initializer=_init_worker, initargs=(work,)
    ) as pool:

        def run(tasks) -> Iterator[dict | None]:
            try:
                yield from _windowed(
                    lambda task: pool.submit(_fly_in_worker, task), tasks, 4 * workers, tick
                )
            except BrokenProcessPool as err:
                raise RuntimeError(
                    f"a worker process died ({err}). Out of memory, or a script that calls "
                    "study(executor='processes') without an `if __name__ == '__main__':` "
                    "guard (workers are spawned and re-import the main module); the "
                    "finished rows are kept, --resume continues"
                ) from err

        yield run


@contextmanager
def _dask(work: Work, *, workers, scheduler, dask_local, tick, timeout=10.0, **_):
    from distributed import Client, LocalCluster
    from distributed import wait as dask_wait

    cluster = None
    if scheduler is not None:
        client = _client(scheduler, timeout)
    else:
        # no fixed port: the scheduler's HTTP server (its routes even without a dashboard)
        # would take 8787, or warn that it is in use beside a user's running Dask
        cluster = LocalCluster(
            n_workers=int(dask_local or workers),
            threads_per_worker=1,
            processes=True,
            dashboard_address="127.0.0.1:0",
            scheduler_kwargs={"dashboard": False},
        )
        client = Client(cluster)
    try:
        try:
            work_future = client.scatter(work, broadcast=True)
        except TimeoutError:
            if scheduler is None:
                raise
            raise SchedulerError(
                f"the Dask scheduler at {scheduler} has no worker (none joined within the "
                f"scheduler timeout, {timeout:g} s)"
            ) from None
        window = 4 * max(1, len(client.scheduler_info().get("workers", {})) or workers)

        def run(tasks) -> Iterator[dict | None]:
            pending: set = set()
            tasks = iter(tasks)
            try:
                while True:
                    while len(pending) < window:
                        task = next(tasks, None)
                        if task is None:
                            break
                        pending.add(client.submit(_fly_task, task, work_future, pure=False))
                    if not pending:
                        return
                    try:
                        done, pending = dask_wait(
                            pending, timeout=tick, return_when="FIRST_COMPLETED"
                        )
                    except TimeoutError:
                        yield None
                        continue
                    pending = set(pending)
                    for future in done:
                        yield future.result()
            finally:
                for future in pending:
                    future.cancel()

        yield run
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# ---------------------------------------------------------------- Dask
#: Seconds that the check of a scheduler may run past its timeout (for the handshake that
#: follows a connection made just before the timeout).
_GRACE = 0.5


class SchedulerError(ConnectionError, ValueError):
    """No Dask scheduler to run a study on at the address given: an invalid address, none
    reachable, one that refuses, never answers or does not speak Dask's protocol, not a
    scheduler, or one that no worker joins within the timeout. One line naming the address
    and the timeout; a ``ValueError`` too, so the command line makes it a usage error
    (exit status 2)."""


def _scheduler_timeout(timeout) -> float:
    try:
        seconds = float(timeout)
    except (TypeError, ValueError):
        seconds = math.nan
    if not (math.isfinite(seconds) and seconds > 0):
        raise ValueError(f"scheduler_timeout must be a number of seconds > 0; got {timeout!r}")
    return seconds


def _line(err: BaseException) -> str:
    return " ".join(str(err).split()) or type(err).__name__


async def _why_unreachable(scheme: str, loc: str) -> str:
    """Why no connection to ``loc`` could be made: one plain TCP attempt of at most
    ``_GRACE`` seconds (Dask's connect retries until its timeout and keeps no reason)."""
    import asyncio

    from distributed.comm.addressing import parse_host_port

    if scheme not in ("tcp", "tls", "ws", "wss"):
        return "no connection"
    host, port = parse_host_port(loc)
    try:
        _, writer = await asyncio.wait_for(asyncio.open_connection(host, port), _GRACE)
    except ConnectionRefusedError:
        return "connection refused"
    except socket.gaierror:
        return f"unknown host {host!r}"
    except TimeoutError:
        return "no answer"
    except OSError as err:
        return err.strerror or _line(err)
    writer.close()
    return "it was not listening in time"


def check_scheduler(address: str, timeout: float = 10.0) -> dict:
    """The identity of the Dask scheduler at ``address`` (Dask's ``identity`` reply),
    connected to and asked within about ``timeout`` seconds (a silent listener, whose
    handshake Dask's own connect would wait on for ever, included), in a thread of its own;
    :class:`SchedulerError` naming the address, the timeout and what went wrong
    otherwise."""
    import asyncio

    from distributed.comm import connect, parse_address
    from distributed.comm.addressing import parse_host_port
    from distributed.comm.registry import get_backend
    from distributed.security import Security

    timeout = _scheduler_timeout(timeout)
    address = str(address)

    def fail(what: str) -> SchedulerError:
        return SchedulerError(
            f"no Dask scheduler to use at {address} (scheduler timeout {timeout:g} s): {what}"
        )

    try:
        scheme, loc = parse_address(address)
        get_backend(scheme)
        if scheme in ("tcp", "tls", "ws", "wss"):
            parse_host_port(loc)
    except (ValueError, TypeError) as err:
        raise SchedulerError(f"invalid Dask scheduler address {address!r}: {_line(err)}") from None
    connection_args = Security().get_connection_args("client")
    stage = ["connect"]

    async def identity() -> dict:
        try:
            comm = await connect(address, timeout=timeout, **connection_args)
        except OSError as err:
            if not str(err).startswith("Timed out trying to connect"):
                raise
            stage[0] = "unreachable"
            raise _Unreachable(await _why_unreachable(scheme, loc)) from None
        stage[0] = "identity"
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    async def bounded() -> dict:
        return await asyncio.wait_for(identity(), timeout + 2 * _GRACE)

    box: dict[str, Any] = {}

    def probe() -> None:
        try:
            box["reply"] = asyncio.run(bounded())
        except BaseException as err:  # handed to the caller's thread
            box["error"] = err

    # a thread of its own: an event loop whatever runs in the caller's thread, and a name
    # lookup that outlives the timeout does not hold the caller (a daemon, never joined)
    thread = threading.Thread(target=probe, name="slenderflight-check-scheduler", daemon=True)
    thread.start()
    thread.join(timeout + 4 * _GRACE)
    err = box.get("error")
    if isinstance(err, _Unreachable):
        raise fail(f"cannot connect ({err})") from None
    if thread.is_alive() or isinstance(err, TimeoutError):
        if stage[0] == "unreachable":
            raise fail("cannot connect (no answer)") from None
        if stage[0] == "connect":
            raise fail("it accepted the connection but sent no Dask handshake") from None
        raise fail("it did not answer Dask's identity request") from None
    if isinstance(err, MemoryError):
        raise fail(
            "it does not speak Dask's protocol (it announced an impossible message size)"
        ) from None
    if isinstance(err, OSError):
        raise fail(f"the connection failed or was closed ({_line(err)[:200]})") from None
    if err is not None:
        raise fail(
            f"the Dask handshake failed ({type(err).__name__}: {_line(err)[:200]})"
        ) from None
    reply = box.get("reply")
    if isinstance(reply, dict) and isinstance(reply.get("workers"), dict):
        return reply  # a scheduler's identity lists its workers (a subclass's "type" too)
    kind = reply.get("type") if isinstance(reply, dict) else None
    if isinstance(kind, str):
        raise fail(f"it is a Dask {kind}, not a scheduler")
    raise fail("it does not speak Dask's protocol (its reply is not Dask's)")


class _Unreachable(Exception):
    """No connection within the timeout; the message says why."""


def _client(address: str, timeout: float):
    """A ``distributed.Client`` on the scheduler at ``address`` (checked first:
    :func:`check_scheduler`)."""
    from distributed import Client

    check_scheduler(address, timeout)
    try:
        return Client(address, timeout=timeout)
    except Exception as err:
        raise SchedulerError(
            f"no Dask scheduler to use at {address} (scheduler timeout {timeout:g} s): "
            f"the client could not start ({_line(err)})"
        ) from None
