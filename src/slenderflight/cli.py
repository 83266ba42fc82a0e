"""Command line: ``slenderflight run | modes | stability | reproduce | example``.

Presentation only: parsing, progress, printing and files; the work is in the library.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from slenderflight.assembly import assemble
from slenderflight.io import CaseError, load_case, write_case
from slenderflight.paper_case import paper_case

_UNITS = {
    "range_m": "m",
    "max_height_m": "m",
    "flight_time_s": "s",
    "final_pitch_deg": "deg",
    "final_pitch_forward_deg": "deg",
    "final_joint_angle_deg": "deg",
    "impact_speed_m_s": "m/s",
    "wall_time_s": "s",
}


class _Progress:
    """A one-line progress indicator on stderr, shown once a run passes one second."""

    def __init__(self, t_max: float, stream=sys.stderr, delay: float = 1.0) -> None:
        self.t_max = t_max
        self.stream = stream
        self.start = time.perf_counter()
        self.delay = delay
        self.last = 0.0
        self.shown = False

    def __call__(self, t: float) -> None:
        now = time.perf_counter() - self.start
        if now < self.delay or now - self.last < 0.2:
            return
        self.last = now
        self.shown = True
        self.stream.write(
            f"\r  flying: t = {t:8.2f} s (max {self.t_max:g} s), {now:6.1f} s elapsed"
        )
        self.stream.flush()

    def close(self) -> None:
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()


def format_summary(summary: dict) -> str:
    """The summary as an aligned two-column table."""
    width = max(len(k) for k in summary)
    lines = []
    for key, value in summary.items():
        shown = f"{value:.6g}" if isinstance(value, float) else str(value)
        unit = _UNITS.get(key, "")
        lines.append(f"{key:<{width}}  {shown} {unit}".rstrip())
    return "\n".join(lines)


def _load(args) -> object:
    if getattr(args, "example", False):
        return paper_case()
    if args.case is None:
        raise CaseError("give a case file (or --example for the built-in paper case)")
    return load_case(args.case)


def cmd_run(args) -> int:
    """Fly a case, print the summary, write NetCDF, JSON and plots."""
    from slenderflight.simulation import simulate

    case = _load(args)
    model = assemble(case)
    progress = None if args.json else _Progress(case.solver.max_time)
    traj = simulate(model, progress=progress)
    if progress is not None:
        progress.close()
    out = Path(args.output)
    files = traj.write(out)
    figures = []
    if not args.no_plots:
        from slenderflight.plots import plot_flight  # matplotlib: only after the flight

        figures = plot_flight(traj, out)
    summary = traj.summary()
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(format_summary(summary))
        print(
            f"\nwrote {files['netcdf']}, {files['summary']}"
            + (f" and {len(figures)} plots" if figures else "")
        )
    return 0 if traj.status.ok else 3


def cmd_modes(args) -> int:
    """Print each section's cantilever frequencies and plot the mode shapes."""
    from slenderflight.plots import plot_mode_shapes

    case = _load(args)
    model = assemble(case)
    for j, (section, modes) in enumerate(zip(case.sections, model.modes, strict=True)):
        kind = "closed form" if section.is_uniform else f"finite elements ({section.n_elements})"
        print(f"section {j + 1} ({section.name or ('aft' if j == 0 else 'forward')}), {kind}:")
        if modes.n_modes == 0:
            print("  rigid (no modes)")
        for i, omega in enumerate(modes.frequencies):
            print(
                f"  mode {i + 1}: {omega:12.4f} rad/s  {omega / (2 * 3.141592653589793):10.4f} Hz"
            )
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    path = plot_mode_shapes(model, out / "mode_shapes.png")
    print(f"wrote {path}")
    return 0


def cmd_stability(args) -> int:
    """Eigenvalues versus speed, critical speeds, plots and data."""
    import pandas as pd

    from slenderflight.plots import plot_stability
    from slenderflight.stability import divergence_by_modes, modes_table, parse_speeds, stability

    try:
        speeds = parse_speeds(args.speeds)
    except ValueError as err:
        raise CaseError(str(err)) from None
    case = _load(args)
    model = assemble(case)
    kw = {"gravity": args.gravity, "thrust": args.thrust}
    states = {"contact": None}
    if case.joint.freeplay_total_deg > 0.0:
        states["slack"] = 0.0
    start = time.perf_counter()
    results = {
        name: stability(model, speeds, joint_stiffness=k, **kw) for name, k in states.items()
    }
    elapsed = time.perf_counter() - start
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    print(
        f"{case.name}: {speeds.size} speeds {speeds[0]:g}..{speeds[-1]:g} m/s, "
        f"modes per section {[s.n_modes for s in case.sections]}, {elapsed:.2f} s"
    )
    rows = []
    for name, result in results.items():
        k = result.sweep.joint_stiffness
        print(f"\njoint {name} (K = {k:g} N m/rad):")
        for kind in ("divergence", "flutter"):
            crit = result.first(kind)
            if crit is None:
                print(f"  {kind:<10}  none in range")
            elif crit.below_range:
                print(
                    f"  {kind:<10}  unstable already at {crit.speed:g} m/s, the lowest speed "
                    "swept (a real root > 0)"
                )
            else:
                extra = (
                    f", {crit.frequency:.2f} rad/s ({crit.branch_label})"
                    if kind == "flutter"
                    else ""
                )
                print(f"  {kind:<10}  {crit.speed:.2f} m/s{extra}")
        table = modes_table(result.sweep)
        print(
            f"  {'branch':<14}{'U [m/s]':>9}{'omega':>11}{'zeta':>9}"
            f"{'U':>9}{'omega':>11}{'zeta':>9}"
        )
        for row in table:
            print(
                f"  {row['label']:<14}{row['speed_first']:>9.0f}{row['frequency_first']:>11.3f}"
                f"{row['damping_first']:>9.4f}{row['speed_last']:>9.0f}"
                f"{row['frequency_last']:>11.3f}{row['damping_last']:>9.4f}"
            )
        ds = result.sweep.to_xarray()
        ds.attrs["critical_speeds"] = str([(c.kind, c.speed, c.frequency) for c in result.critical])
        ds.to_netcdf(out / f"stability_{name}.nc", engine="h5netcdf")
        frame = ds[["real", "imag", "frequency", "damping_ratio"]].to_dataframe().reset_index()
        frame.insert(0, "joint", name)
        rows.append(frame)
    pd.concat(rows).to_csv(out / "stability.csv", index=False)
    if args.modes_study:
        print("\ndivergence speed with the joint in contact, by modes per section:")
        study = []
        for n, crit in divergence_by_modes(case, speeds, range(0, 5), **kw).items():
            value = "none in range" if crit is None else f"{crit.speed:.2f} m/s"
            print(f"  {n} modes: {value}")
            study.append(
                {"modes_per_section": n, "divergence_speed": None if crit is None else crit.speed}
            )
        pd.DataFrame(study).to_csv(out / "divergence_vs_modes.csv", index=False)
    figures = plot_stability(results, out)
    print(f"\nwrote {out}/stability_*.nc, stability.csv and {len(figures)} plots")
    return 0


def cmd_reproduce(args) -> int:
    """Every table and figure of the paper, beside the paper's numbers, as a report."""
    from slenderflight.report import write_report
    from slenderflight.reproduce import Plan, distinct_flights, run

    if args.workers is not None and args.workers < 1:
        raise CaseError(f"--workers must be >= 1; got {args.workers}")
    plan = Plan.full()
    n_flights = len(distinct_flights(plan.jobs())[0])
    print(
        f"reproducing the paper: stability sweep, then {n_flights} flights (progress on stderr)",
        flush=True,
    )
    start = time.perf_counter()

    def progress(done: int, total: int, record) -> None:
        s = record.summary
        elapsed = time.perf_counter() - start
        print(
            f"  [{done:3d}/{total}] {' '.join(str(k) for k in record.key):<40} "
            f"range {s['range_m'] / 1e3:8.2f} km  {s['status']:<7} "
            f"{s['wall_time_s']:6.1f} s   ({elapsed / 60:.1f} min elapsed)",
            file=sys.stderr,
            flush=True,
        )

    result = run(plan, workers=args.workers, progress=progress)
    report = write_report(result, args.output)
    print(f"wrote {report} ({(time.perf_counter() - start) / 60:.1f} min)")
    return 0


def cmd_example(args) -> int:
    """Write the built-in paper case as a TOML case file."""
    path = write_case(paper_case(args.modes), args.output)
    print(f"wrote {path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``slenderflight`` command."""
    parser = argparse.ArgumentParser(prog="slenderflight", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="fly a case until ground impact")
    run.add_argument("case", nargs="?", help="case file (TOML)")
    run.add_argument("--example", action="store_true", help="fly the built-in paper case")
    run.add_argument("-o", "--output", default="slenderflight-out", help="output directory")
    run.add_argument("--json", action="store_true", help="print the summary as JSON")
    run.add_argument("--no-plots", action="store_true", help="skip the figures")
    run.set_defaults(func=cmd_run)

    modes = sub.add_parser("modes", help="section frequencies and mode shapes")
    modes.add_argument("case", nargs="?", help="case file (TOML)")
    modes.add_argument("--example", action="store_true", help="use the built-in paper case")
    modes.add_argument("-o", "--output", default="slenderflight-out", help="output directory")
    modes.set_defaults(func=cmd_modes)

    stab = sub.add_parser("stability", help="eigenvalues versus speed, divergence and flutter")
    stab.add_argument("case", nargs="?", help="case file (TOML)")
    stab.add_argument("--example", action="store_true", help="use the built-in paper case")
    stab.add_argument("--speeds", default="0:4000:10", help="START:STOP:STEP [m/s] or a list")
    stab.add_argument("--gravity", action="store_true", help="keep gravity in the linearisation")
    stab.add_argument("--thrust", action="store_true", help="keep thrust in the linearisation")
    stab.add_argument(
        "--modes-study",
        action="store_true",
        help="divergence speed with 0..4 modes per section (paper Table 5)",
    )
    stab.add_argument("-o", "--output", default="slenderflight-out", help="output directory")
    stab.set_defaults(func=cmd_stability)

    rep = sub.add_parser(
        "reproduce", help="run the paper's tables and figures, write a side-by-side report"
    )
    rep.add_argument("-o", "--output", default="slenderflight-reproduce", help="report folder")
    rep.add_argument(
        "--workers", type=int, default=None, help="worker processes (default: one per core)"
    )
    rep.set_defaults(func=cmd_reproduce)

    example = sub.add_parser("example", help="write the paper's test case as a case file")
    example.add_argument("-o", "--output", default="paper_case.toml", help="file to write")
    example.add_argument("--modes", type=int, default=2, help="bending modes per section")
    example.set_defaults(func=cmd_example)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``slenderflight`` command."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except CaseError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
