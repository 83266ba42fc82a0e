"""simulate_many(models) -> results: many flights in one process, on threads.

The compiled flight (:func:`slenderflight.integrate.flight.fly`) releases the GIL, so
threads of one process fly flights side by side on the cores, sharing one copy of the
compiled code and of whatever the caller has built; nothing is pickled, no process is
started. Python holds the GIL only between a flight's pauses (a few per second of
compute) and to set each flight up and finish it.

Each item is a :class:`~slenderflight.assembly.Model` (flown as it is) or a
:class:`~slenderflight.case.Case` (assembled in the worker thread). ``reduce`` turns each
:class:`~slenderflight.results.Trajectory` into what the caller keeps (e.g. its summary),
inside the worker, so that a batch of thousands of flights does not hold thousands of
sample arrays. Results come back in the order of the items. Ctrl-C in the main thread
stops every flight at its next pause with status ``interrupted`` (their results are
returned); a flight that raises is returned as the exception, so one bad case never ends
the batch (``raise_errors=True`` re-raises the first instead).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor, as_completed
from typing import Any

from slenderflight.assembly import Model, assemble
from slenderflight.case import Case
from slenderflight.results import Trajectory
from slenderflight.simulation import interrupt_flag, simulate
from slenderflight.sweep import default_workers


def simulate_many(
    items: Iterable[Model | Case],
    *,
    threads: int | None = None,
    reduce: Callable[[Trajectory], Any] | None = None,
    progress: Callable[[int, int], None] | None = None,
    raise_errors: bool = False,
    **options: Any,
) -> list[Any]:
    """Fly every item on ``threads`` threads (default: one per core).

    ``options`` are :func:`~slenderflight.simulation.simulate`'s keyword options (``rtol``,
    ``max_time``, ``max_wall_time``, ...), the same for every flight. ``reduce(trajectory)``
    is applied in the worker (default: the trajectory itself). ``progress(done, total)``
    is called in the main thread as flights finish. Returns one result per item, in order;
    a flight that raised is its exception unless ``raise_errors``.
    """
    items = list(items)
    threads = default_workers() if threads is None else int(threads)
    if threads < 1:
        raise ValueError(f"threads must be >= 1; got {threads}")
    for bad in ("progress", "cancel"):
        if bad in options:
            raise TypeError(f"simulate_many sets {bad!r} itself; it is not a flight option")
    threads = min(threads, max(1, len(items)))
    keep = reduce if reduce is not None else _identity

    with interrupt_flag() as interrupted:

        def one(item: Model | Case) -> Any:
            model = assemble(item) if isinstance(item, Case) else item
            return keep(simulate(model, cancel=interrupted, **options))

        results: list[Any] = [None] * len(items)
        with ThreadPoolExecutor(max_workers=threads) as pool:
            futures = {pool.submit(one, item): i for i, item in enumerate(items)}
            for done, future in enumerate(as_completed(futures), start=1):
                i = futures[future]
                err = future.exception()
                if err is not None and (raise_errors or not isinstance(err, Exception)):
                    for other in futures:
                        other.cancel()
                    raise err
                results[i] = err if err is not None else future.result()
                if progress is not None:
                    progress(done, len(items))
    return results


def _identity(traj: Trajectory) -> Trajectory:
    return traj
