"""The paper mix: four flights that stand for what users fly, timed and checked for accuracy.

* ``printed``: the built-in example as printed (2 modes, 0.2 deg freeplay, 30 kN, 217
  contacts);
* ``table6-10deg``: the 3 kN reading of Table 6 at 10 deg (2 deg freeplay, 2 modes), a
  chattering flight;
* ``table7-m0.8``: the 3 kN reading of Table 7, delta = 1 deg, initial joint angle -0.8 deg;
* ``rigid-stiff``: rigid sections, a stiff linear joint (K = 1e9 N m/rad), 3 kN, aero on.

For each flight the script prints the wall time and the right-hand-side evaluations of
the package's default (``simulate(model)``) and of the compiled DOP853 of a baseline commit
(default c975c50, the tree when this benchmark was asked for; run in a subprocess from a
temporary git worktree, so both are timed in the same run of this script), and the
accuracy of both against a tight reference (the default tree's DOP853 at rtol 1e-11):
relative errors of range, apogee and flight time, the final joint region, the time on each
stop against the flight time, and the switch count. A flight is marked chaotic when a
1e-9 relative perturbation of the initial state changes its switch count by more than 2 %;
its single contacts are then not predictable and only the statistics above are compared.

Then the mix's throughput on the cores: the process pool (``sweep.run_flights``) against
the threads of ``batch.simulate_many``, each flying the mix twice.

The last line is ``paper-mix speedup vs compiled DOP853: N x``, the ratio of the mix's total
wall times (baseline / default).

    python benchmarks/paper_mix.py [--baseline-commit c975c50] [--skip-reference]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

MIX = ("printed", "table6-10deg", "table7-m0.8", "rigid-stiff")
REPO = Path(__file__).resolve().parents[1]


def mix_case(name: str):
    """The case of one flight of the mix (works with the baseline tree's API too)."""
    import slenderflight as sf
    from slenderflight import paper_results as paper
    from slenderflight.reproduce import THRUST_3KN

    if name == "printed":
        return sf.paper_case()
    if name == "table6-10deg":
        return THRUST_3KN.case(
            n_modes=2,
            freeplay_deg=paper.TABLE6_FREEPLAY_DEG,
            launch_angle_deg=10.0,
            sample_rate=10.0,
            max_time=600.0,
        )
    if name == "table7-m0.8":
        return THRUST_3KN.case(
            n_modes=2,
            freeplay_deg=paper.TABLE7_FREEPLAY_DEG,
            launch_angle_deg=paper.TABLE7_LAUNCH_DEG,
            joint_angle_deg=-0.8,
            sample_rate=10.0,
            max_time=600.0,
        )
    if name == "rigid-stiff":
        case = THRUST_3KN.case(
            n_modes=0, freeplay_deg=0.0, launch_angle_deg=45.0, sample_rate=10.0, max_time=600.0
        )
        return case.with_changes(**{"joint.stiffness": 1e9})
    raise ValueError(name)


def outcome(traj) -> dict:
    """What the accuracy contract compares, from one flight."""
    s = traj.summary()
    return {
        "range_m": s["range_m"],
        "max_height_m": s["max_height_m"],
        "flight_time_s": s["flight_time_s"],
        "final_joint_region": s["final_joint_region"],
        "joint_switches": traj.n_switches,
        "region_times": traj.region_times(),
        "n_rhs": int(traj.n_rhs),
        "status": s["status"],
    }


def fly(name: str, repeats: int = 1, **options) -> tuple[float, dict]:
    """Best wall time of ``repeats`` flights and the flight's outcome."""
    import slenderflight as sf

    model = sf.assemble(mix_case(name))
    sf.simulate(model, max_time=1e-3, **options)  # compiled code loaded outside the timing
    best, traj = np.inf, None
    for _ in range(repeats):
        start = time.perf_counter()
        traj = sf.simulate(model, **options)
        best = min(best, time.perf_counter() - start)
    return best, outcome(traj)


def _baseline(commit: str, repeats: int) -> dict:
    """The mix with the compiled DOP853 of ``commit``, in a subprocess on a worktree."""
    with tempfile.TemporaryDirectory() as tmp:
        tree = Path(tmp) / "baseline"
        subprocess.run(
            ["git", "-C", str(REPO), "worktree", "add", "--detach", str(tree), commit],
            check=True,
            capture_output=True,
        )
        try:
            env = {**os.environ, "PYTHONPATH": str(tree / "src")}
            out = subprocess.run(
                [sys.executable, __file__, "--child", "--repeats", str(repeats)],
                env=env,
                check=True,
                capture_output=True,
                text=True,
                cwd=tmp,
            )
            return json.loads(out.stdout.strip().splitlines()[-1])
        finally:
            subprocess.run(
                ["git", "-C", str(REPO), "worktree", "remove", "--force", str(tree)],
                check=False,
                capture_output=True,
            )


def _child(repeats: int) -> None:
    """In the baseline tree: the mix with its compiled DOP853, as one JSON line."""
    out = {}
    for name in MIX:
        wall, res = fly(name, repeats, method="DOP853")
        out[name] = {"wall": wall, **res}
    print(json.dumps(out))


def _errors(res: dict, ref: dict) -> dict:
    rel = {
        k: abs(res[k] - ref[k]) / abs(ref[k]) for k in ("range_m", "max_height_m", "flight_time_s")
    }
    stop = (
        max(abs(res["region_times"][r] - ref["region_times"][r]) for r in ("lower", "upper"))
        / ref["flight_time_s"]
    )
    sw = abs(res["joint_switches"] - ref["joint_switches"]) / max(ref["joint_switches"], 1)
    return {
        **rel,
        "stops": stop,
        "switches": sw,
        "region_same": res["final_joint_region"] == ref["final_joint_region"],
    }


def _chaotic(name: str) -> bool:
    """Does a 1e-9 relative perturbation of the initial state move the switch count > 2 %?"""
    import slenderflight as sf
    from slenderflight.simulation import initial_state

    model = sf.assemble(mix_case(name))
    y0 = initial_state(model)
    base = sf.simulate(model).n_switches
    counts = [sf.simulate(model, y0=y0 * (1.0 + s * 1e-9)).n_switches for s in (1.0, -1.0)]
    return any(abs(c - base) > 0.02 * max(base, 1) for c in counts)


def _throughput(workers: int) -> tuple[float, float]:
    """Flights per second of the mix flown twice: process pool, then threads."""
    import slenderflight as sf
    from slenderflight.batch import simulate_many
    from slenderflight.sweep import FlightJob, run_flights

    cases = [mix_case(n) for n in MIX] * 2
    jobs = [FlightJob(i, c) for i, c in enumerate(cases)]
    start = time.perf_counter()
    run_flights(jobs, workers=workers)
    pool = len(cases) / (time.perf_counter() - start)
    models = [sf.assemble(c) for c in cases]
    start = time.perf_counter()
    simulate_many(models, threads=workers, reduce=lambda tr: tr.summary())
    threads = len(cases) / (time.perf_counter() - start)
    return pool, threads


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline-commit", default="c975c50")
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--skip-reference", action="store_true")
    parser.add_argument("--skip-throughput", action="store_true")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        _child(args.repeats)
        return
    import slenderflight as sf

    print(f"slenderflight {sf.__file__}; baseline {args.baseline_commit}", flush=True)
    base = _baseline(args.baseline_commit, args.repeats)
    rows = []
    for name in MIX:
        wall, res = fly(name, args.repeats)
        ref = (
            None
            if args.skip_reference
            else fly(name, 1, method="DOP853", rtol=1e-11, atol=1e-13)[1]
        )
        rows.append((name, wall, res, base[name], ref, _chaotic(name)))
        print(f"  flown: {name}", flush=True)
    head = (
        f"{'flight':<14}{'method':<10}{'wall [s]':>10}{'evals':>11}{'switches':>9}"
        f"{'range':>10}{'apogee':>10}{'time':>10}{'stops':>9}{'region':>7}"
    )
    print(head)
    total_new = total_base = 0.0
    for name, wall, res, b, ref, chaotic in rows:
        total_new += wall
        total_base += b["wall"]
        for label, r, w in (("default", res, wall), ("baseline", b, b["wall"])):
            err = _errors(r, ref) if ref else None
            cols = (
                f"{err['range_m']:>10.1e}{err['max_height_m']:>10.1e}{err['flight_time_s']:>10.1e}"
                f"{err['stops']:>9.1e}{'same' if err['region_same'] else 'DIFF':>7}"
                if err
                else ""
            )
            print(
                f"{name:<14}{label:<10}{w:>10.3f}{r['n_rhs']:>11d}{r['joint_switches']:>9d}{cols}"
            )
        if ref:
            print(
                f"{'':<14}{'reference':<10}{'':>10}{ref['n_rhs']:>11d}{ref['joint_switches']:>9d}"
                f"  {'chaotic (1e-9 perturbation moves the switch count > 2 %)' if chaotic else ''}"
            )
    if not args.skip_throughput:
        for workers in (1, 2):
            pool, threads = _throughput(workers)
            print(
                f"throughput, {workers} worker(s): process pool {pool:.3f} flights/s, "
                f"threads (simulate_many) {threads:.3f} flights/s ({threads / pool:.2f} x)"
            )
    print(f"paper-mix speedup vs compiled DOP853: {total_base / total_new:.2f} x")


if __name__ == "__main__":
    main()
