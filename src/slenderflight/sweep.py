"""run_flights(jobs) -> records: many independent flights, in parallel on a process pool.

A :class:`FlightJob` is a validated case plus what to keep of its flight. Each flight runs in
a worker process (``spawn`` start method, so workers share nothing with the parent but the
Numba cache on disk) and comes back as a small, picklable :class:`FlightRecord`: the summary,
the exact time spent on each joint region, and, when asked for, the sampled histories that
figures need. Records are returned in job order, whatever order the flights finish in.
"""

from __future__ import annotations

import multiprocessing
import os
import warnings
from collections.abc import Callable, Hashable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass

import numpy as np

from slenderflight.assembly import assemble
from slenderflight.case import Case
from slenderflight.simulation import simulate
from slenderflight.workers import watch_parent


@dataclass(frozen=True)
class FlightJob:
    """One flight to run: ``key`` identifies it in the results."""

    key: Hashable
    case: Case
    history: bool = False


@dataclass(frozen=True)
class FlightRecord:
    """What a sweep keeps of one flight (SI units, radians in the histories).

    ``history``, when the job asked for it: sampled ``t``, ``X``, ``Y``, ``theta1``,
    ``theta2``, ``joint_angle``, ``joint_rate`` and the contact ``region``."""

    key: Hashable
    summary: dict
    region_times: dict[str, float]  # seconds per joint region, whole flight
    coast_region_times: dict[str, float]  # the same after burn-out
    burn_time: float
    history: dict[str, np.ndarray] | None = None

    @property
    def coast_limit(self) -> str:
        """The joint limit ('lower' or 'upper') the joint rides longest after burn-out, or
        'slack' when it touches neither (always so for a linear spring)."""
        times = self.coast_region_times
        if times["lower"] == 0.0 and times["upper"] == 0.0:
            return "slack"
        return "upper" if times["upper"] >= times["lower"] else "lower"


def fly(job: FlightJob) -> FlightRecord:
    """Run one job in this process."""
    model = assemble(job.case)
    traj = simulate(model)
    history = None
    if job.history:
        y = traj.y
        d = traj.derived()
        history = {
            "t": traj.t,
            "X": y[:, 0],
            "Y": y[:, 1],
            "theta1": y[:, 2],
            "theta2": y[:, 3],
            "joint_angle": d["joint_angle"],
            "joint_rate": d["joint_rate"],
            "region": traj.region.astype(np.int8),
        }
    return FlightRecord(
        key=job.key,
        summary=traj.summary(),
        region_times=traj.region_times(),
        coast_region_times=traj.region_times(model.burn_time),
        burn_time=model.burn_time,
        history=history,
    )


def default_workers() -> int:
    """One worker per available CPU core."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def run_flights(
    jobs: Sequence[FlightJob],
    *,
    workers: int | None = None,
    progress: Callable[[int, int, FlightRecord], None] | None = None,
) -> list[FlightRecord]:
    """Fly every job; ``workers`` processes (default: one per core; 1 runs in this process).

    The flights are CPU-bound: more workers than cores only share the cores, so ``workers``
    is capped at :func:`default_workers` (with a :class:`UserWarning`) and at the number of
    jobs.

    Workers are started with the ``spawn`` method: a script that calls this with more than
    one worker must do so under ``if __name__ == "__main__":``.
    ``progress(done, total, record)`` is called as each flight finishes. A flight that raises
    stops the sweep with a ``RuntimeError`` naming its key; flights that end at a validity
    limit are not errors (their record's status says so).
    """
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"workers must be >= 1; got {workers}")
    cores = default_workers()
    if workers > cores:
        warnings.warn(
            f"{workers} workers asked for, {cores} cores available: running {cores}",
            UserWarning,
            stacklevel=2,
        )
        workers = cores
    keys = [job.key for job in jobs]
    if len(set(keys)) != len(keys):
        raise ValueError("every FlightJob needs a distinct key")
    total = len(jobs)
    records: dict[Hashable, FlightRecord] = {}

    def finished(record: FlightRecord) -> None:
        records[record.key] = record
        if progress is not None:
            progress(len(records), total, record)

    if workers == 1 or total <= 1:
        for job in jobs:
            finished(_fly_guarded(job))
        return [records[k] for k in keys]

    context = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(
        max_workers=min(workers, total), mp_context=context, initializer=watch_parent
    )
    with pool:
        pending = {pool.submit(fly, job): job for job in jobs}
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                job = pending.pop(future)
                try:
                    finished(future.result())
                except BrokenProcessPool as err:
                    raise RuntimeError(
                        f"flight {job.key!r}: a worker process died ({err}). Out of memory, "
                        "or a script that calls run_flights without an "
                        "`if __name__ == '__main__':` guard (workers are spawned and "
                        "re-import the main module)"
                    ) from err
                except Exception as err:
                    for other in pending:
                        other.cancel()
                    raise RuntimeError(f"flight {job.key!r} failed: {err}") from err
    return [records[k] for k in keys]


def _fly_guarded(job: FlightJob) -> FlightRecord:
    """:func:`fly` in this process, a failure named by the flight's key as in the pool."""
    try:
        return fly(job)
    except Exception as err:
        raise RuntimeError(f"flight {job.key!r} failed: {err}") from err
