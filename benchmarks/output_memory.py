"""Peak resident memory and wall time of ``slenderflight run`` on the largest sample grid.

The example case (two modes per section) with ``[solver] sample_rate = 1e5`` and
``max_time = 50``: 5e6 samples, the most the schema allows (``max_time * sample_rate``).
Each ``run`` is a child process of its own (the same interpreter and installed package);
its peak resident set size is the kernel's (``os.wait4``), so nothing of this script is
counted. A short run first loads or compiles the flight kernels outside the measurements.
Prints, for ``run --no-plots`` and ``run``: the peak RSS, the wall time and the size of
trajectory.nc. One measurement at a time: on a machine shared with other work the times
vary, the peaks much less.

    python benchmarks/output_memory.py [--rate 1e5] [--max-time 50] [--keep DIR]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import tomli_w


def _case(directory: Path, rate: float, max_time: float) -> Path:
    path = directory / "case.toml"
    subprocess.run(
        [sys.executable, "-m", "slenderflight.cli", "example", "-o", str(path)],
        check=True,
        capture_output=True,
    )
    data = tomllib.loads(path.read_text())
    data["solver"]["sample_rate"] = rate
    data["solver"]["max_time"] = max_time
    path.write_text(tomli_w.dumps(data))
    return path


def _measure(args: list[str]) -> tuple[int, float, float]:
    """Exit status, peak RSS [bytes] and wall time [s] of one child process."""
    start = time.perf_counter()
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    return proc.returncode, usage.ru_maxrss * 1024.0, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rate", type=float, default=1e5)
    parser.add_argument("--max-time", type=float, default=50.0)
    parser.add_argument("--keep", help="write the cases and outputs here (kept)")
    args = parser.parse_args()
    work = Path(args.keep or tempfile.mkdtemp(prefix="slenderflight-memory-"))
    work.mkdir(parents=True, exist_ok=True)
    try:
        (work / "warm").mkdir(exist_ok=True)
        warm = _case(work / "warm", 1e3, 0.05)
        cli = [sys.executable, "-m", "slenderflight.cli", "run"]
        code, _, seconds = _measure([*cli, str(warm), "-o", str(work / "warm" / "out")])
        print(f"warm-up (kernels loaded or compiled): exit {code}, {seconds:.1f} s")
        case = _case(work, args.rate, args.max_time)
        samples = args.rate * args.max_time
        print(f"case: sample_rate = {args.rate:g} Hz, max_time = {args.max_time:g} s")
        for label, extra in (("run --no-plots", ["--no-plots"]), ("run", [])):
            out = work / ("out-no-plots" if extra else "out")
            shutil.rmtree(out, ignore_errors=True)
            code, peak, seconds = _measure([*cli, str(case), "-o", str(out), *extra])
            size = (out / "trajectory.nc").stat().st_size if code == 0 else 0
            print(
                f"{label:<15} exit {code}: peak RSS {peak / 1e9:.2f} GB "
                f"({peak / samples:.0f} bytes a sample), {seconds:.1f} s, "
                f"trajectory.nc {size / 1e9:.2f} GB"
            )
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
