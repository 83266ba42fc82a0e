"""Executors that fail or die: no worker outlives a killed study, a Dask scheduler that
cannot be used is one clear error (and no store is left behind), contradictory executor
options are refused, and the package's own LocalCluster takes no fixed port."""

from __future__ import annotations

import math
import signal
import socket
import subprocess
import sys
import threading
import time
import warnings
from contextlib import closing, contextmanager

import psutil
import pytest
from study_helpers import SMALL, write_study

import slenderflight as sf
from slenderflight.cli import main
from slenderflight.study import read_table, study, study_from_toml
from slenderflight.study.run import SchedulerError, check_scheduler

# 224 flights of about 0.2 s each: a study still flying when the parent is killed
LONG = (
    SMALL.replace('field = "solver.max_time"\nvalues = [2.0]\n\n[[axes]]\n', "")
    .replace("values = [-0.8, 0.0, 0.8]", "values = [-0.8, -0.4, 0.0, 0.4]")
    .replace('range = "20:40:10"', 'range = "10:65:1"')
)
HANG = 300.0  # an overall bound that only catches a hang, never a slow machine


def _alive(proc: psutil.Process) -> bool:
    try:
        return proc.is_running() and proc.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def _workers(children: list[psutil.Process]) -> list[psutil.Process]:
    found = []
    for child in children:
        try:
            if "spawn_main" in " ".join(child.cmdline()):
                found.append(child)
        except psutil.Error:
            pass
    return found


@pytest.mark.parametrize(
    ("options", "n_workers"),
    [(["--executor", "processes", "--workers", "2"], 2), (["--dask-local", "2"], 2)],
    ids=["processes", "dask-local"],
)
def test_no_worker_outlives_a_killed_study(tmp_path, options, n_workers):
    """Reference: the issue's orphan check (`kill -KILL` of the study, then no `spawn_main`
    process left). The study runs as the command line, in the same interpreter and
    installed package as this test (so with the same Numba cache); once its workers fly,
    the parent gets SIGKILL and every process it had started (workers, the Dask nannies'
    workers, the multiprocessing resource tracker) must be gone soon after. Before the fix
    the process pool's workers and the resource tracker stayed alive for ever."""
    sf.simulate(sf.assemble(sf.paper_case(0)), max_time=0.1)  # compile / load the cache here
    path = write_study(tmp_path, LONG)
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "slenderflight.cli", "study", str(path), "-o", str(out)]
    proc = subprocess.Popen([*cmd, *options], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    children: list[psutil.Process] = []
    try:
        parent = psutil.Process(proc.pid)
        deadline = time.monotonic() + HANG
        while time.monotonic() < deadline and proc.poll() is None:
            children = parent.children(recursive=True)
            if len(_workers(children)) >= n_workers and list(out.glob("part-*.parquet")):
                break
            time.sleep(0.05)
        assert proc.poll() is None, "the study finished (or failed) before it could be killed"
        assert len(_workers(children)) >= n_workers, [c.cmdline() for c in children]
        children = parent.children(recursive=True)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and any(_alive(c) for c in children):
            time.sleep(0.05)
        left = [c.pid for c in children if _alive(c)]
        assert not left, f"still alive 30 s after the parent's SIGKILL: {left}"
    finally:
        proc.kill()
        proc.wait()
        for child in children:
            if _alive(child):
                child.kill()
    assert 0 < len(read_table(out)) < 224  # the store keeps what was committed


# ---------------------------------------------------------------- schedulers that fail
@contextmanager
def _refusing():
    """An address that refuses connections: a port bound on 127.0.0.1, never listening."""
    with closing(socket.socket()) as sock:
        sock.bind(("127.0.0.1", 0))
        yield f"tcp://127.0.0.1:{sock.getsockname()[1]}"


@contextmanager
def _silent():
    """A listener that completes the TCP handshake (the kernel's backlog) and never says a
    word."""
    with closing(socket.socket()) as sock:
        sock.bind(("127.0.0.1", 0))
        sock.listen(8)
        yield f"tcp://127.0.0.1:{sock.getsockname()[1]}"


@contextmanager
def _garbage():
    """A listener that answers every connection with an HTTP error (not Dask's protocol:
    its first bytes read as a frame count and length of exabytes) and then holds it."""
    held: list[socket.socket] = []
    with closing(socket.socket()) as sock:
        sock.bind(("127.0.0.1", 0))
        sock.listen(8)

        def serve() -> None:
            while True:
                try:
                    conn, _ = sock.accept()
                except OSError:
                    return
                held.append(conn)
                try:
                    conn.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n" * 8)
                except OSError:
                    pass

        thread = threading.Thread(target=serve, daemon=True)
        thread.start()
        try:
            yield f"tcp://127.0.0.1:{sock.getsockname()[1]}"
        finally:
            sock.shutdown(socket.SHUT_RDWR)
            sock.close()
            thread.join(HANG)
            for conn in held:
                conn.close()


@contextmanager
def _unroutable():
    """TEST-NET-1 (RFC 5737): routed nowhere; a connection times out (or is refused)."""
    yield "tcp://192.0.2.1:8786"


@contextmanager
def _quiet_cluster(**kwargs):
    """A LocalCluster in this process on no fixed port (HTTP server on port 0)."""
    from distributed import LocalCluster

    with LocalCluster(
        processes=False,
        threads_per_worker=1,
        dashboard_address="127.0.0.1:0",
        scheduler_kwargs={"dashboard": False},
        **kwargs,
    ) as cluster:
        yield cluster


def _bounded(function, *args, **kwargs):
    """Call ``function`` in a thread; (its exception or result, seconds). A call still
    running after HANG seconds fails the test (it hung) instead of hanging the suite."""
    box: dict = {}

    def target() -> None:
        start = time.monotonic()
        try:
            box["result"] = function(*args, **kwargs)
        except BaseException as err:  # noqa: BLE001 - handed to the test
            box["result"] = err
        box["seconds"] = time.monotonic() - start

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(HANG)
    assert not thread.is_alive(), f"{function.__name__} still running after {HANG} s"
    return box["result"], box["seconds"]


SERVERS = {
    "refused": _refusing,
    "silent": _silent,
    "not-dask": _garbage,
    "unroutable": _unroutable,
}


@pytest.mark.parametrize("server", SERVERS)
def test_an_unusable_scheduler_is_one_error_and_leaves_no_store(tmp_path, server):
    """Reference: the README's promise of one clear error line. A scheduler that refuses,
    never answers, does not speak Dask's protocol or cannot be reached makes study() raise
    one SchedulerError (a ValueError, so a usage error on the command line) naming the
    address and the timeout, after about the timeout (a generous bound only catches the
    hang: before the fix a silent listener hung for ever, a refusal took 30 s, the
    non-Dask listener raised MemoryError), and leaves no study.json behind."""
    with SERVERS[server]() as address:
        err, seconds = _bounded(
            study, study_from_toml(SMALL), tmp_path / "o", scheduler=address, scheduler_timeout=2
        )
    assert isinstance(err, SchedulerError), repr(err)
    assert isinstance(err, ValueError)
    text = str(err)
    assert address in text and "2 s" in text and "\n" not in text, text
    assert seconds < 60.0, seconds
    assert not (tmp_path / "o").exists()


def test_a_failed_scheduler_on_the_command_line_is_exit_2_and_a_plain_retry_works(tmp_path, capsys):
    """Reference: the README's exit codes (2: one `error:` line) and the issue's "a plain
    rerun is refused" (before the fix the failed Dask start left study.json, and the retry
    needed --resume)."""
    path = write_study(tmp_path)
    out = str(tmp_path / "o")
    with _silent() as address:
        args = ["study", str(path), "-o", out, "--scheduler", address]
        (code, _) = _bounded(main, [*args, "--scheduler-timeout", "2"])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and len(err.splitlines()) == 1, err
    assert address in err and "2 s" in err
    assert main(["study", str(path), "-o", out, "--executor", "serial"]) == 0
    assert len(read_table(out)) == 9


def test_reproduce_fails_on_a_refusing_scheduler_before_any_work(tmp_path, capsys):
    """Reference: the same one-line error for `reproduce`: checked before the stability
    sweep, so it comes after the timeout, not minutes later; no flight store is left."""
    with _refusing() as address:
        args = ["reproduce", "-o", str(tmp_path / "rep"), "--scheduler", address]
        (code, _) = _bounded(main, [*args, "--scheduler-timeout", "2"])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("error: ") and address in err[-1] and "2 s" in err[-1], err
    assert not (tmp_path / ".rep.flights").exists()


def test_a_scheduler_without_workers_and_a_worker_address_are_named(tmp_path):
    """Reference: Dask's identity reply ("type"). A scheduler that no worker joins within
    the timeout, and the address of a worker instead of a scheduler, are one error each
    (before: a study that waited on a scheduler with no workers raised a bare TimeoutError;
    a worker's address failed deep inside the client)."""
    with _quiet_cluster(n_workers=0) as cluster:
        assert check_scheduler(cluster.scheduler_address, 2)["type"] == "Scheduler"
        err, _ = _bounded(
            study,
            study_from_toml(SMALL),
            tmp_path / "o",
            scheduler=cluster.scheduler_address,
            scheduler_timeout=2,
        )
        assert isinstance(err, SchedulerError), repr(err)
        assert "no worker" in str(err) and cluster.scheduler_address in str(err)
    with _quiet_cluster(n_workers=1) as cluster:
        worker = next(iter(cluster.scheduler_info["workers"]))
        with pytest.raises(SchedulerError, match="a Dask Worker, not a scheduler"):
            check_scheduler(worker, 2)


@pytest.mark.parametrize("timeout", [0, -1.0, math.nan, math.inf, "soon"])
def test_the_scheduler_timeout_must_be_positive(tmp_path, timeout):
    with pytest.raises(ValueError, match="scheduler_timeout must be"):
        study(study_from_toml(SMALL), tmp_path / "o", scheduler_timeout=timeout)
    assert not (tmp_path / "o").exists()


def test_a_bad_address_is_named():
    with pytest.raises(SchedulerError, match="invalid Dask scheduler address 'nowhere'"):
        check_scheduler("nowhere", 2)


# ---------------------------------------------------------------- the command line
REFUSED_OPTIONS = {  # the options, and what the one error line must name
    "processes-dask-local": ("--executor processes --dask-local 2", "--executor processes"),
    "serial-scheduler": ("--executor serial --scheduler tcp://h:1", "--executor serial"),
    "threads-dask-local": ("--executor threads --dask-local 1", "--executor threads"),
    "timeout-0": ("--scheduler-timeout 0", "--scheduler-timeout"),
    "timeout-nan": ("--scheduler-timeout nan", "--scheduler-timeout"),
    "timeout-negative": ("--scheduler-timeout -3", "--scheduler-timeout"),
}


@pytest.mark.parametrize("case", REFUSED_OPTIONS)
@pytest.mark.parametrize("command", ["study", "reproduce"])
def test_contradictory_executor_options_are_refused(tmp_path, capsys, case, command):
    """Reference: the issue's `--executor processes --dask-local 2` that silently ran Dask:
    a usage error (exit 2, one line) naming both options, before anything is written; a
    scheduler timeout that is not a positive number of seconds likewise."""
    options, named = REFUSED_OPTIONS[case]
    options = options.split()
    out = str(tmp_path / "o")
    if command == "study":
        args = ["study", str(write_study(tmp_path)), "-o", out, *options]
    else:
        args = ["reproduce", "-o", out, *options]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and len(err.splitlines()) == 1, err
    assert named in err, err
    if named.startswith("--executor"):
        assert options[2] in err, err  # the Dask option too
    assert not (tmp_path / "o").exists()


def test_executor_dask_with_a_local_cluster_is_consistent(tmp_path, capsys):
    """`--executor dask --dask-local 1` names Dask twice: allowed (the serial table)."""
    path = write_study(tmp_path)
    serial = study(study_from_toml(SMALL), tmp_path / "serial", executor="serial")
    args = ["study", str(path), "-o", str(tmp_path / "o"), "--executor", "dask"]
    assert main([*args, "--dask-local", "1"]) == 0, capsys.readouterr().err
    table = read_table(tmp_path / "o").drop(columns=["wall_time_s"])
    assert table.equals(serial.table.drop(columns=["wall_time_s"]))


# ---------------------------------------------------------------- the dashboard port
def _port_free(port: int) -> bool:
    with closing(socket.socket()) as sock:
        try:
            sock.bind(("", port))
        except OSError:
            return False
    return True


def test_the_package_cluster_takes_no_fixed_port_beside_a_running_dashboard(tmp_path):
    """Reference: the issue's failure beside another Dask (its dashboard on 8787): the
    package's LocalCluster (``dask_local``) must neither bind 8787 nor warn that it is in
    use (warnings are errors in this suite). Another Dask dashboard is started on 8787
    here when the port is free; when it is not, something holds it already, which is the
    case under test too."""
    from distributed import LocalCluster

    holder = None
    if _port_free(8787):
        with warnings.catch_warnings():  # taken meanwhile by another: held all the same
            warnings.simplefilter("ignore")
            holder = LocalCluster(n_workers=0, processes=False, dashboard_address="127.0.0.1:8787")
    try:
        assert not _port_free(8787)
        result = study(study_from_toml(SMALL), tmp_path / "o", dask_local=1)
        assert len(result.table) == 9
    finally:
        if holder is not None:
            holder.close()
