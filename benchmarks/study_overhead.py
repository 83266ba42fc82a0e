"""The study layer's own cost per flight, and its throughput on 1 and 2 workers.

The same N flights (the paper case with rigid sections at 3 kN, initial joint angles spread
over +-0.5 deg, each cut at ``--max-time`` seconds of flight) are flown

* as a plain loop of ``simulate(assemble(case))`` in this process: the flights' own time;
* as a study on each executor: serial, threads (1 and 2), processes (2), Dask LocalCluster(2).

The overhead per flight is the study's wall time times its workers, less the plain loop's,
over N; it is reported in milliseconds and as a share of a 2-second flight (the issue's
yardstick). Each study's table is checked against the plain loop (range of every flight
equal, bit for bit) so that no timing is reported for wrong results.

    python benchmarks/study_overhead.py [--flights 40] [--max-time 6]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from slenderflight.assembly import assemble
from slenderflight.simulation import simulate
from slenderflight.study import Study, StudySpec, study
from slenderflight.study.spec import Axis, base_case


def make_study(n: int, max_time: float) -> Study:
    angles = [float(a) for a in np.linspace(-0.5, 0.5, n)]
    spec = StudySpec(
        name="overhead",
        base="paper",
        base_modes=0,
        axes=[
            Axis(field="thrust.force", values=[3000.0]),
            Axis(field="solver.max_time", values=[max_time]),
            Axis(field="initial.joint_angle_deg", values=angles),
        ],
    )
    return Study(spec, base_case(spec))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--flights", type=int, default=40)
    parser.add_argument("--max-time", type=float, default=6.0)
    args = parser.parse_args()
    st = make_study(args.flights, args.max_time)
    cases = [
        st.base.with_changes(
            **{
                "thrust.force": 3000.0,
                "solver.max_time": args.max_time,
                "initial.joint_angle_deg": a,
            }
        )
        for a in st.spec.axes[2].values
    ]
    simulate(assemble(cases[0]))  # compile / load the kernels outside the timings
    start = time.perf_counter()
    ranges = [simulate(assemble(c)).summary()["range_m"] for c in cases]
    own = time.perf_counter() - start
    n = len(cases)
    print(f"{n} flights, {own / n * 1e3:.1f} ms each in a plain loop ({own:.2f} s)")
    print(
        f"{'executor':<22} {'workers':>7} {'wall [s]':>9} {'flights/s':>10} "
        f"{'overhead [ms/flight]':>21} {'of a 2 s flight':>16}  rows"
    )
    runs = [
        ("serial", {"executor": "serial"}, 1),
        ("threads", {"executor": "threads", "workers": 1}, 1),
        ("threads", {"executor": "threads", "workers": 2}, 2),
        ("processes", {"executor": "processes", "workers": 2}, 2),
        ("dask LocalCluster", {"dask_local": 2}, 2),
    ]
    with tempfile.TemporaryDirectory() as tmp:
        for k, (name, options, workers) in enumerate(runs):
            start = time.perf_counter()
            result = study(st, Path(tmp) / f"run{k}", **options)
            wall = time.perf_counter() - start
            got = result.table.sort_values("index")["range_m"].to_numpy()
            same = "equal" if np.array_equal(got, np.array(ranges)) else "DIFFERENT"
            overhead = (wall * workers - own) / n
            print(
                f"{name:<22} {workers:>7} {wall:>9.2f} {n / wall:>10.2f} "
                f"{overhead * 1e3:>21.1f} {overhead / 2.0:>15.2%}  {same}"
            )


if __name__ == "__main__":
    main()
