"""The study layer's own cost per flight, and its throughput on 1 and 2 workers.

Two studies of N and 3N flights (the paper case with rigid sections at 3 kN, initial joint
angles spread over +-0.5 deg; whole flights unless ``--max-time`` cuts them) are flown

* as a plain loop of ``simulate(assemble(case))`` in this process: the flights' own time;
* as studies on each executor: serial, threads, processes and a Dask LocalCluster, on 1
  and 2 workers.

The study layer's overhead is the workers' time outside the flights' rows: wall time x
workers less the sum of the rows' ``wall_time_s`` (the flight inside ``fly_row``: change,
assemble, simulate, summary), measured in the same run, so that the flights' own cost and
its noise cancel. Its slope between the two sizes is the overhead per flight (scheduling,
transfer, store, progress, idle workers), in milliseconds and as a share of a 2-second
flight (the issue's yardstick); the intercept is the start-up (a pool's processes, a
cluster). flights/s are those of the large study,
start-up included; ``steady`` is the rate between the two sizes (start-up excluded).
Each study's ranges are checked against the plain loop, bit for bit, so that no timing is
reported for wrong results.

    python benchmarks/study_overhead.py [--flights 20] [--max-time T]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from slenderflight.assembly import assemble
from slenderflight.simulation import simulate
from slenderflight.study import Plan, Study, StudySpec, study
from slenderflight.study.spec import Axis, base_case


def make_study(n: int, max_time: float | None) -> Study:
    angles = [float(a) for a in np.linspace(-0.5, 0.5, n)]
    axes = [Axis(field="thrust.force", values=[3000.0])]
    if max_time is not None:
        axes.append(Axis(field="solver.max_time", values=[max_time]))
    axes.append(Axis(field="initial.joint_angle_deg", values=angles))
    spec = StudySpec(name="overhead", base="paper", base_modes=0, axes=axes)
    return Study(spec, base_case(spec))


def _cases(st: Study) -> list:
    plan = Plan.of(st.spec)
    return [st.base.with_changes(**plan.flight(i).values) for i in range(len(plan))]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--flights", type=int, default=20, help="the small study (and 3x)")
    parser.add_argument("--max-time", type=float, default=None, help="cut each flight [s]")
    args = parser.parse_args()
    small, large = (make_study(n, args.max_time) for n in (args.flights, 3 * args.flights))
    simulate(assemble(_cases(small)[0]))  # compile / load the kernels outside the timings
    own, ranges = {}, {}
    for name, st in (("small", small), ("large", large)):
        start = time.perf_counter()
        ranges[name] = [simulate(assemble(c)).summary()["range_m"] for c in _cases(st)]
        own[name] = time.perf_counter() - start
    n1, n2 = args.flights, 3 * args.flights
    per = (own["large"] - own["small"]) / (n2 - n1)
    print(f"flights of {per * 1e3:.1f} ms each in a plain loop (from {n1} and {n2} flights)")
    print(
        f"{'executor':<18} {'workers':>7} {'flights/s':>10} {'steady':>10} {'start-up [s]':>13} "
        f"{'overhead [ms/flight]':>21} {'of a 2 s flight':>16}  ranges"
    )
    runs = [
        ("serial", {"executor": "serial"}, 1),
        ("threads", {"executor": "threads", "workers": 1}, 1),
        ("threads", {"executor": "threads", "workers": 2}, 2),
        ("processes", {"executor": "processes", "workers": 1}, 1),
        ("processes", {"executor": "processes", "workers": 2}, 2),
        ("dask LocalCluster", {"dask_local": 1}, 1),
        ("dask LocalCluster", {"dask_local": 2}, 2),
    ]
    with tempfile.TemporaryDirectory() as tmp:
        study(make_study(2, args.max_time), Path(tmp) / "warm-up", executor="serial")
        for k, (name, options, workers) in enumerate(runs):
            idle, wall, rows, same = {}, {}, {}, True
            for size, st in (("small", small), ("large", large)):
                start = time.perf_counter()
                result = study(st, Path(tmp) / f"run{k}-{size}", **options)
                wall[size] = time.perf_counter() - start
                table = result.table.sort_values("index")
                same &= bool(np.array_equal(table["range_m"].to_numpy(), ranges[size]))
                # the workers' time not spent inside a flight's row (fly_row)
                rows[size] = float(table["wall_time_s"].sum())
                idle[size] = wall[size] * workers - rows[size]
            # per flight: the slope between the two sizes; start-up: what is left at n = 0
            overhead = (idle["large"] - idle["small"]) / (n2 - n1)
            startup = (idle["small"] - overhead * n1) / workers
            print(
                f"{name:<18} {workers:>7} {n2 / wall['large']:>10.2f} "
                f"{(n2 - n1) / (wall['large'] - wall['small']):>10.2f} {startup:>13.2f} "
                f"{overhead * 1e3:>21.2f} {overhead / 2.0:>15.2%}  "
                f"{'equal' if same else 'DIFFERENT'}"
            )


if __name__ == "__main__":
    main()
