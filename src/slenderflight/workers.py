"""Worker processes that exit with the process that started them.

A SIGKILL of a parent runs none of its cleanup: a ``spawn`` pool's workers would wait for
tasks for ever, reparented to init (and keep the multiprocessing resource tracker alive).
:func:`watch_parent`, the initializer of every process pool of the package (the study's
``processes`` executor, :func:`slenderflight.sweep.run_flights`), ends a worker as soon as
its parent is gone.
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.connection
import os
import signal
import sys
import threading
import time
from contextlib import suppress

PR_SET_PDEATHSIG = 1  # linux/prctl.h


def _die_with_parent() -> None:
    """Linux: have the kernel SIGKILL this process when the thread that started it exits
    (the study's thread outlives its pool); nothing where ``prctl`` is unavailable."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError, TypeError, ValueError):  # no libc or no prctl
        pass


def watch_parent(poll: float = 1.0) -> None:
    """Make this worker process exit as soon as the process that started it is gone.

    A SIGKILL of the parent runs none of its cleanup: without this, a pool's workers wait
    for tasks for ever, reparented to init (and keep the multiprocessing resource tracker
    alive). A daemon thread waits on the parent's sentinel (a pipe that only the parent
    holds open: end of file when it dies), checking every ``poll`` seconds that the parent
    pid is unchanged too, and calls ``os._exit``; on Linux ``PR_SET_PDEATHSIG`` asks the
    kernel as well. For the initializer of a ``spawn`` pool (any other process falls back
    to the parent pid check alone)."""
    parent_pid = os.getppid()
    _die_with_parent()
    parent = multiprocessing.parent_process()
    sentinel = None
    if parent is not None:
        with suppress(ValueError, AttributeError):
            sentinel = parent.sentinel

    def watch() -> None:
        while True:
            if sentinel is not None:
                gone = bool(multiprocessing.connection.wait([sentinel], timeout=poll))
            else:
                time.sleep(poll)
                gone = False
            if gone or os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="slenderflight-watch-parent", daemon=True).start()
