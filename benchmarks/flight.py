"""Flight integration speed: compiled DOP853 loop versus SciPy's solve_ivp on the same model.

Run: ``python benchmarks/flight.py [--span 5] [--repeats 3] [--modes 1 2 3]``

For each mode count, on the paper case's first ``span`` seconds (burn, freeplay contacts
included; the same span for every option), in one process:

* ``scipy``    - ``solve_ivp(method="DOP853")`` calling the Numba right-hand side,
* ``compiled`` - slenderflight's compiled DOP853 loop (the default back-end),

each at the case's tolerance; prints the median wall time of ``repeats`` runs, its ratio to
the SciPy run, the right-hand-side evaluations, and the error in downrange position at the
end of the span against a tight-tolerance (rtol 1e-11) compiled reference. Then the full
example flight with the compiled loop. Compilation happens in a warm-up run that is not
timed. The naive NumPy-right-hand-side baseline and the implicit/exponential integrators of
the speed issue are not here yet.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import numpy as np

import slenderflight as sf


def _timed(model, repeats, **kw):
    times = []
    traj = None
    for _ in range(repeats):
        start = time.perf_counter()
        traj = sf.simulate(model, **kw)
        times.append(time.perf_counter() - start)
    return statistics.median(times), traj


def main() -> None:
    """Run the comparison and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--span", type=float, default=5.0, help="simulated seconds per run")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--modes", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--no-full", action="store_true", help="skip the full example flight")
    args = parser.parse_args()
    machine = platform.processor() or platform.machine()
    print(f"machine: {machine}, Python {platform.python_version()}")
    print(f"span {args.span:g} s of the paper case, median of {args.repeats} runs\n")
    header = (
        f"{'modes':>5} {'option':>9} {'wall [s]':>9} {'ratio':>7} {'n_rhs':>10} {'|dX| [m]':>10}"
    )
    print(header)
    print("-" * len(header))
    for n in args.modes:
        model = sf.assemble(sf.paper_case(n))
        sf.simulate(model, max_time=0.05)  # compile outside the timing
        sf.simulate(model, max_time=0.05, backend="scipy")
        ref = sf.simulate(model, max_time=args.span, rtol=1e-11, atol=1e-13)
        x_ref = ref.y[-1, 0]
        rows = {}
        for backend in ("scipy", "compiled"):
            wall, traj = _timed(model, args.repeats, max_time=args.span, backend=backend)
            rows[backend] = (wall, traj.n_rhs, abs(traj.y[-1, 0] - x_ref))
        base = rows["scipy"][0]
        for backend, (wall, n_rhs, err) in rows.items():
            print(f"{n:>5} {backend:>9} {wall:>9.3f} {base / wall:>7.1f} {n_rhs:>10d} {err:>10.2e}")
    if not args.no_full:
        model = sf.assemble(sf.paper_case(2))
        wall, traj = _timed(model, 1)
        s = traj.summary()
        print(
            f"\nfull example flight, 2 modes, compiled: {wall:.1f} s wall, "
            f"{s['flight_time_s']:.1f} s flown, {traj.n_rhs} evaluations, "
            f"{traj.n_rhs / wall / 1e6:.2f} M evaluations/s, range {s['range_m'] / 1e3:.1f} km"
        )
    print(
        f"\nnote: ratios are whole-run medians measured in this process; "
        f"{np.__name__} {np.__version__}"
    )


if __name__ == "__main__":
    main()
