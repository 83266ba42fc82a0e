"""Cost of a flight against the length of its sample grid (``max_time * sample_rate``).

A flight that hits the ground at the same time must cost the same whatever ``max_time``
allows beyond it: the sample grid is bisected once per segment and written in place, so a
flight is linear in its samples plus its segments. This flies one chattering flight (the
3 kN reading of the paper, Table 7 point delta = 1 deg, initial joint angle -0.8 deg, one
mode per section: thousands of contact segments) with ``max_time`` 100, 1e5 and 1e6 s at
``sample_rate`` 5 Hz (1e6 s is the largest grid the schema allows at that rate), and prints
each wall time, its ratio to the first, and whether the three flights are identical.

    python benchmarks/sample_grid.py [--modes 1] [--rate 5]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import slenderflight as sf
from slenderflight.reproduce import THRUST_3KN


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--modes", type=int, default=1)
    parser.add_argument("--rate", type=float, default=5.0)
    parser.add_argument("--max-times", default="100,1e5,1e6")
    args = parser.parse_args()
    base = THRUST_3KN.case(
        n_modes=args.modes,
        freeplay_deg=1.0,
        launch_angle_deg=45.0,
        joint_angle_deg=-0.8,
        sample_rate=args.rate,
        max_time=100.0,
    )
    model = sf.assemble(base)
    sf.simulate(model, max_time=0.01)  # compile / load the cache outside the timings
    first = None
    reference = None
    print(
        f"{'max_time [s]':>12} {'grid':>9} {'wall [s]':>9} {'ratio':>6} {'switches':>9} "
        f"{'flight [s]':>10} {'same':>5}"
    )
    for max_time in (float(v) for v in args.max_times.split(",")):
        start = time.perf_counter()
        traj = sf.simulate(model, max_time=max_time)
        wall = time.perf_counter() - start
        first = first or wall
        # the flights end at impact: the same samples up to there
        same = "-"
        if reference is None:
            reference = traj
        else:
            same = str(np.array_equal(traj.t, reference.t) and np.array_equal(traj.y, reference.y))
        print(
            f"{max_time:>12.6g} {int(max_time * args.rate) + 1:>9d} {wall:>9.2f} "
            f"{wall / first:>6.2f} {traj.n_switches:>9d} {traj.t[-1]:>10.2f} {same:>5}"
        )


if __name__ == "__main__":
    main()
