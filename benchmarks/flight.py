"""Flight integration speed: slenderflight's compiled loops against the naive baseline.

Run: ``python benchmarks/flight.py`` (about 10 minutes on 2 cores; ``--help`` for options).

In one process and on the same case (the paper example, first ``--span`` seconds: burn and
freeplay contacts included, the same span for every option), for each mode count:

* ``naive``     - the baseline: plain-NumPy right-hand side (``benchmarks/naive_rhs.py``,
  the same equations) with ``solve_ivp(DOP853)`` and the same events and restarts;
* ``scipy``     - ``solve_ivp(DOP853)`` calling the package's Numba right-hand side;
* ``compiled``  - slenderflight's default: DOP853, step control, dense output, events and
  restarts all in one Numba loop;
* ``radau``     - the same loop with the implicit, L-stable Radau IIA of order 5 and the
  complex-step Jacobian (``solver.method = "Radau"``).

Printed per option: wall time (median of ``--repeats`` runs for ``compiled``; one run of
the options that last seconds or more), ratio to the baseline, right-hand-side
evaluations, wall time over the explicit floor, and the error of the downrange position at
the end of the span against a tight-tolerance reference (compiled DOP853, rtol 1e-11). The
*explicit floor* is the fewest evaluations the explicit stability limit allows (DOP853's
imaginary-axis stability bound, computed from its tableau, against the highest structural
frequency, 12 evaluations per step) times the cost of one evaluation inside compiled code.

Then, for the compiled loops:

* ``accuracy`` - work against accuracy on the whole example flight: each method over a range
  of tolerances, with its error in range, apogee, flight time and joint history (switch
  count, switch times, time on the stops) against DOP853 at rtol 1e-10; then, for each
  accuracy level, the fastest run of each method that reaches it;
* ``stiff``    - a configuration where the top modes are damped and not excited (8 modes, 5 %
  modal damping, a linear joint), the same comparison;
* ``full``     - full-flight wall times of both methods;
* ``memory``   - peak memory of a 130 s flight sampled at 1 kHz (separate processes);
* ``sweep``    - throughput on 1 and 2 worker processes.

The last line reads ``speedup at 3 modes vs baseline: N x``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit

import slenderflight as sf
from slenderflight.dynamics import rhs
from slenderflight.integrate.dop853_tables import N_STAGES, A, B
from slenderflight.integrate.radau import jacobian
from slenderflight.linearize import structural_modes
from slenderflight.simulation import initial_state
from slenderflight.sweep import FlightJob, run_flights

_spec = importlib.util.spec_from_file_location(
    "naive_rhs", Path(__file__).resolve().parent / "naive_rhs.py"
)
_naive = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_naive)
naive_rhs = _naive.naive_rhs

OPTIONS = {
    "naive": {"backend": "scipy", "rhs_function": naive_rhs},
    "scipy": {"backend": "scipy"},
    "compiled": {"backend": "compiled"},
    "radau": {"backend": "compiled", "method": "Radau"},
}


def dop853_stability_radius(direction: complex = 1j) -> float:
    """Largest ``r`` with ``|R(r' d)| <= 1`` for all ``0 <= r' <= r`` along the unit direction
    ``d`` of the complex plane (DOP853 tableau; ``d = 1j`` is the imaginary axis)."""
    a, b = A[:N_STAGES, :N_STAGES], B[:N_STAGES]
    eye, ones = np.eye(N_STAGES), np.ones(N_STAGES)
    d = direction / abs(direction)
    for r in np.arange(0.001, 10.0, 0.001):
        z = r * d
        if abs(1.0 + z * b @ np.linalg.solve(eye - z * a, ones)) > 1.0 + 1e-12:
            return float(r - 0.001)
    return 10.0


def dop853_imaginary_stability() -> float:
    """DOP853's stability bound on the imaginary axis, ``|h omega| <= 5.960``."""
    return dop853_stability_radius(1j)


def explicit_floor_step(eigenvalues: np.ndarray) -> float:
    """The longest step DOP853 is stable with for every eigenvalue of the Jacobian (the
    stiffest ones: each against the stability radius along its own direction)."""
    lam = eigenvalues[np.abs(eigenvalues) > 1e-3 * np.abs(eigenvalues).max()]
    stiffest = lam[np.argsort(-np.abs(lam))[:8]]
    return min(dop853_stability_radius(z) / abs(z) for z in stiffest)


@njit(cache=True)
def _rhs_loop(y, p, count):
    acc = 0.0
    for _ in range(count):
        acc += rhs(0.0, y, 1.0, p)[-1]
    return acc


def compiled_rhs_cost(model) -> float:
    """Seconds per right-hand-side evaluation inside compiled code."""
    y = initial_state(model)
    _rhs_loop(y, model.arrays, 10)
    count = 200_000
    start = time.perf_counter()
    _rhs_loop(y, model.arrays, count)
    return (time.perf_counter() - start) / count


def _timed(model, repeats, **kw):
    times, traj = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        traj = sf.simulate(model, **kw)
        times.append(time.perf_counter() - start)
    return statistics.median(times), traj


def span_table(args) -> dict:
    """The per-option table over the shortened flight; returns the 3-mode ratios."""
    stab = dop853_imaginary_stability()
    print(f"span {args.span:g} s of the paper example, rtol 1e-7 / atol 1e-9 (the default)")
    print(f"DOP853 imaginary-axis stability bound |h omega| <= {stab:.3f}\n")
    head = (
        f"{'modes':>5} {'option':>9} {'wall [s]':>9} {'vs naive':>9} {'n_rhs':>10} "
        f"{'/ floor':>8} {'|dX| [m]':>10}"
    )
    print(head)
    print("-" * len(head))
    ratios = {}
    for n in args.modes:
        model = sf.assemble(sf.paper_case(n))
        omega_max = float(np.max(structural_modes(model)[0]))
        floor_evals = math.ceil(args.span * omega_max / stab) * 12
        cost = compiled_rhs_cost(model)
        floor_time = floor_evals * cost
        for kw in OPTIONS.values():  # compile / warm every path outside the timing
            sf.simulate(model, max_time=0.01, **kw)
        ref = sf.simulate(model, max_time=args.span, rtol=1e-11, atol=1e-13)
        rows = {}
        for name, kw in OPTIONS.items():
            if name == "naive" and n not in args.naive_modes:
                continue
            if name == "scipy" and n not in args.scipy_modes:
                continue
            repeats = args.repeats if name == "compiled" else 1  # the slower ones: once
            wall, traj = _timed(model, repeats, max_time=args.span, **kw)
            rows[name] = (wall, traj.n_rhs, abs(traj.y[-1, 0] - ref.y[-1, 0]))
        base = rows.get("naive", (math.nan,))[0]
        for name, (wall, n_rhs, err) in rows.items():
            print(
                f"{n:>5} {name:>9} {wall:>9.3f} {base / wall:>9.1f} {n_rhs:>10d} "
                f"{wall / floor_time:>8.1f} {err:>10.2e}"
            )
        print(
            f"{'':>5} {'floor':>9} {floor_time:>9.3f} {base / floor_time:>9.1f} "
            f"{floor_evals:>10d} {1.0:>8.1f}   omega_max {omega_max:.0f} rad/s, "
            f"{cost * 1e6:.2f} us per evaluation"
        )
        if "naive" in rows:
            ratios[n] = base / rows["compiled"][0]
    return ratios


def full_flights(args) -> None:
    print("\nfull example flight (to ground impact), compiled loops:")
    for n in args.full_modes:
        model = sf.assemble(sf.paper_case(n))
        for method, rtol in (("DOP853", 1e-7), ("Radau", 1e-4)):
            sf.simulate(model, max_time=0.01, method=method)
            wall, traj = _timed(model, 1, method=method, rtol=rtol, atol=rtol * 1e-2)
            s = traj.summary()
            print(
                f"  {n} modes, {method:>6} rtol {rtol:g}: {wall:6.1f} s wall, "
                f"{s['flight_time_s']:.1f} s flown, {traj.n_rhs / 1e6:.2f} M evaluations, "
                f"range {s['range_m'] / 1e3:.3f} km, {s['joint_switches']} switches"
            )


def _stop_time(traj) -> float:
    """Seconds the joint spends against either stop (outside the dead band)."""
    times = traj.region_times()
    return times.get("lower", 0.0) + times.get("upper", 0.0)


def _errors(traj, ref) -> dict:
    s, r = traj.summary(), ref.summary()
    sw = np.array([e.t for e in traj.events if e.kind == "contact"])
    sw_ref = np.array([e.t for e in ref.events if e.kind == "contact"])
    return {
        "range": abs(s["range_m"] - r["range_m"]),
        "apogee": abs(s["max_height_m"] - r["max_height_m"]),
        "time": abs(s["flight_time_s"] - r["flight_time_s"]),
        "switches": sw.size - sw_ref.size,
        "switch_t": float(np.abs(sw - sw_ref).max()) if sw.size == sw_ref.size else math.inf,
        "on_stops": abs(_stop_time(traj) - _stop_time(ref)),
    }


ACCURACY_RUNS = (
    ("DOP853", (1e-4, 1e-5, 1e-7, 1e-9)),
    ("Radau", (1e-3, 1e-4, 1e-5, 1e-6, 1e-7)),
)
ACCURACY_LEVELS = (1.0, 1e-1, 1e-2, 1e-3)  # metres, on both range and apogee


def accuracy_table(args) -> None:
    """Work against accuracy on whole flights; the fastest run of each method per level."""
    for n in args.accuracy_modes:
        model = sf.assemble(sf.paper_case(n))
        for method, _ in ACCURACY_RUNS:
            sf.simulate(model, max_time=0.01, method=method)
        start = time.perf_counter()
        ref = sf.simulate(model, rtol=1e-10, atol=1e-12)
        r = ref.summary()
        print(
            f"\naccuracy on the whole example flight, {n} mode(s), against DOP853 rtol 1e-10 "
            f"({time.perf_counter() - start:.1f} s): range {r['range_m']:.3f} m, apogee "
            f"{r['max_height_m']:.3f} m, {r['flight_time_s']:.4f} s, "
            f"{r['joint_switches']} switches, {_stop_time(ref):.3f} s on the stops"
        )
        head = (
            f"{'method':>7} {'rtol':>6} {'wall [s]':>9} {'n_rhs':>10} {'|d range|':>10} "
            f"{'|d apogee|':>10} {'|d time|':>9} {'d sw':>5} {'|d t_sw|':>9} {'|d stops|':>9}"
        )
        print(head)
        print("-" * len(head))
        rows = []
        for method, rtols in ACCURACY_RUNS:
            for rtol in rtols:
                wall, traj = _timed(model, 1, method=method, rtol=rtol, atol=rtol * 1e-2)
                e = _errors(traj, ref)
                rows.append((method, rtol, wall, e))
                print(
                    f"{method:>7} {rtol:>6.0e} {wall:>9.2f} {traj.n_rhs:>10d} "
                    f"{e['range']:>10.2e} {e['apogee']:>10.2e} {e['time']:>9.1e} "
                    f"{e['switches']:>+5d} {e['switch_t']:>9.1e} {e['on_stops']:>9.1e}"
                )
        print(
            "fastest run reaching each accuracy (|d range| and |d apogee| at most, "
            "every switch of the reference):"
        )
        for level in ACCURACY_LEVELS:
            best = {}
            for method, rtol, wall, e in rows:
                if e["range"] <= level and e["apogee"] <= level and e["switches"] == 0:
                    if method not in best or wall < best[method][1]:
                        best[method] = (rtol, wall)
            if len(best) < 2:
                print(f"  {level:g} m: only {', '.join(best) or 'none'}")
                continue
            (r_d, w_d), (r_r, w_r) = best["DOP853"], best["Radau"]
            print(
                f"  {level:g} m: DOP853 {w_d:.2f} s (rtol {r_d:g}), Radau {w_r:.2f} s "
                f"(rtol {r_r:g}); DOP853 / Radau = {w_d / w_r:.2f}"
            )


def stiff_table(args) -> None:
    """Damped, unexcited top modes: where the implicit method belongs."""
    case = sf.paper_case(args.stiff_modes)
    case = case.with_changes(
        **{
            "joint.freeplay_total_deg": 0.0,
            "sections.0.modal_damping_ratio": 0.05,
            "sections.1.modal_damping_ratio": 0.05,
        }
    )
    model = sf.assemble(case)
    omega_max = float(np.max(structural_modes(model)[0]))
    for method in ("DOP853", "Radau"):
        sf.simulate(model, max_time=0.01, method=method)
    ref = sf.simulate(model, max_time=args.stiff_span, rtol=1e-11, atol=1e-13)
    print(
        f"\nstiff configuration: {args.stiff_modes} modes, 5 % modal damping, linear joint, "
        f"{args.stiff_span:g} s; omega_max {omega_max:.0f} rad/s"
    )
    nd = model.layout.n_dof
    rigid = [0, 1, 2, 3, nd, nd + 1, nd + 2, nd + 3]
    scale = np.abs(ref.y[:, rigid]).max(axis=0)
    walls = {}
    for method in ("DOP853", "Radau"):
        repeats = args.repeats if method == "Radau" else 1  # DOP853 lasts seconds here
        wall, traj = _timed(model, repeats, max_time=args.stiff_span, method=method)
        walls[method] = wall
        err = (np.abs(traj.y[:, rigid] - ref.y[:, rigid]) / scale).max()
        print(
            f"  {method:>6} rtol 1e-7: {wall:7.3f} s, {traj.n_rhs:>9d} evaluations, "
            f"rigid-body states to {err:.1e} of their range"
        )
    eigenvalues = np.linalg.eigvals(jacobian(0.0, initial_state(model), 1.0, model.arrays))
    h_max = explicit_floor_step(eigenvalues)
    floor_evals = math.ceil(args.stiff_span / h_max) * 12
    floor_time = floor_evals * compiled_rhs_cost(model)
    print(
        f"  the damped top modes are real eigenvalues down to "
        f"{eigenvalues.real.min():.3g} 1/s: DOP853 is stable only for h <= {h_max:.3g} s"
    )
    print(
        f"  explicit floor {floor_time:.3f} s ({floor_evals} evaluations); "
        f"DOP853 / floor = {walls['DOP853'] / floor_time:.1f}, "
        f"Radau / floor = {walls['Radau'] / floor_time:.3f}"
    )
    print(f"  DOP853 / Radau = {walls['DOP853'] / walls['Radau']:.1f}")


_MEMORY_CHILD = """
import json, resource, sys, tracemalloc

def peak_kb():
    # VmHWM, reset below: ru_maxrss would keep the parent's peak from before the exec
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmHWM:"):
                return int(line.split()[1])
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss

try:
    with open("/proc/self/clear_refs", "w") as refs:
        refs.write("5")  # reset the peak resident set size to the current one
except OSError:
    pass
import slenderflight as sf
rate, span, trace = float(sys.argv[1]), float(sys.argv[2]), sys.argv[3] == "trace"
model = sf.assemble(sf.paper_case(2))
sf.simulate(model, max_time=0.01)
before = peak_kb()
if trace:
    tracemalloc.start()
traj = sf.simulate(model, max_time=span, sample_rate=rate)
traced = tracemalloc.get_traced_memory()[1] / 2**20 if trace else float("nan")
after = peak_kb()
print(json.dumps({"before_kb": before, "after_kb": after, "samples": int(traj.t.size),
                  "traced_peak_mb": traced, "n_rhs": int(traj.n_rhs),
                  "array_mb": traj.y.nbytes / 2**20}))
"""


def peak_memory() -> None:
    """Peak memory: the process's peak RSS for a 130 s flight at 1 Hz and 1 kHz, and the
    flight's own peak allocation (tracemalloc sees NumPy's buffers; tracing slows the run
    about six times, so it is taken over the first 20 s) against the sampled states."""
    print("\npeak memory, the example (2 modes), separate processes:")
    # a first child fills the Numba cache, so that no measured child compiles (compiling
    # raises the peak RSS above anything the flight itself needs)
    subprocess.run(
        [sys.executable, "-c", _MEMORY_CHILD, "1", "0.01", ""], check=True, capture_output=True
    )
    for rate, span, trace in ((1.0, 130.0, False), (1000.0, 130.0, False), (1000.0, 20.0, True)):
        out = subprocess.run(
            [sys.executable, "-c", _MEMORY_CHILD, str(rate), str(span), "trace" * trace],
            capture_output=True,
            text=True,
            check=True,
        )
        r = json.loads(out.stdout.strip().splitlines()[-1])
        traced = f"; allocated at the peak {r['traced_peak_mb']:.1f} MB" if trace else ""
        print(
            f"  {span:5g} s at {rate:6g} Hz: peak RSS {r['after_kb'] / 1024:6.1f} MB "
            f"(after import and compile {r['before_kb'] / 1024:6.1f} MB), {r['samples']} "
            f"samples = {r['array_mb']:.1f} MB of states{traced}; "
            f"{r['n_rhs'] / 1e6:.2f} M evaluations"
        )


def sweep_throughput(args) -> None:
    print("\nsweep throughput, the example case (2 modes, full flights), process pool:")
    case = sf.paper_case(2)
    for workers, flights in ((1, args.sweep_flights), (2, 2 * args.sweep_flights)):
        jobs = [
            FlightJob(k, case.with_changes(**{"initial.launch_angle_deg": 45.0 + 0.01 * k}))
            for k in range(flights)
        ]
        start = time.perf_counter()
        run_flights(jobs, workers=workers)
        wall = time.perf_counter() - start
        print(
            f"  {workers} worker(s): {flights} flights in {wall:6.1f} s = "
            f"{flights / wall:.4f} flights/s (worker start-up included)"
        )


def main() -> None:
    """Run every part and print the tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--span", type=float, default=2.0, help="simulated seconds per run")
    parser.add_argument("--repeats", type=int, default=3, help="compiled runs (median)")
    parser.add_argument("--modes", type=int, nargs="+", default=[1, 2, 3, 5])
    parser.add_argument("--naive-modes", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--scipy-modes", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--full-modes", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--accuracy-modes", type=int, nargs="+", default=[1])
    parser.add_argument("--stiff-modes", type=int, default=8)
    parser.add_argument("--stiff-span", type=float, default=1.0, help="seconds")
    parser.add_argument("--sweep-flights", type=int, default=1, help="flights per worker")
    parts = ["span", "accuracy", "stiff", "full", "memory", "sweep"]
    parser.add_argument(
        "--parts",
        nargs="+",
        default=parts,
        choices=parts,
        help="which parts to run (the last line needs 'span')",
    )
    args = parser.parse_args()
    if 3 not in args.modes or 3 not in args.naive_modes:
        parser.error("the 3-mode naive and compiled runs are needed for the last line")
    start = time.perf_counter()
    print(
        f"machine: {platform.machine()}, {platform.processor() or '?'}, Python "
        f"{platform.python_version()}, {time.strftime('%Y-%m-%d')}"
    )
    ratios = span_table(args) if "span" in args.parts else {}
    if "accuracy" in args.parts:
        accuracy_table(args)
    if "stiff" in args.parts:
        stiff_table(args)
    if "full" in args.parts:
        full_flights(args)
    if "memory" in args.parts:
        peak_memory()
    if "sweep" in args.parts:
        sweep_throughput(args)
    print(f"\nwhole script {time.perf_counter() - start:.0f} s")
    if 3 in ratios:
        print(f"speedup at 3 modes vs baseline: {ratios[3]:.1f} x")


if __name__ == "__main__":
    main()
