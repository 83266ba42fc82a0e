"""Command line: ``slenderflight run | modes | stability | reproduce | study | study-plot |
example``.

Presentation only: parsing, progress, printing and files; the work is in the library.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings
from pathlib import Path

from slenderflight.assembly import assemble
from slenderflight.io import CaseError, case_to_toml, load_case
from slenderflight.joints.registry import law_of_joint
from slenderflight.paper_case import paper_case

DEFAULT_OUTPUT = "slenderflight-out"
#: slenderflight.study.run.EXECUTORS (not imported here: it loads pyarrow).
STUDY_EXECUTORS = ("serial", "threads", "processes", "dask")

#: Exit statuses (README, "Statuses, exit codes and errors").
EXIT_OK = 0  # the work is done; a flight ended at ground impact or at solver.max_time
EXIT_USAGE = 2  # invalid case, command line or output path; nothing was done
EXIT_STOPPED = 3  # the flight stopped early (limit, failure, switches, wall time); written
EXIT_WRITE = 4  # writing the outputs failed (disk full, read-only, I/O error)
EXIT_INTERRUPTED = 130  # Ctrl-C

_UNITS = {
    "range_m": "m",
    "max_height_m": "m",
    "flight_time_s": "s",
    "final_pitch_deg": "deg",
    "final_pitch_forward_deg": "deg",
    "final_joint_angle_deg": "deg",
    "impact_speed_m_s": "m/s",
    "wall_time_s": "s",
    "burnout_time_s": "s",
    "burnout_speed_m_s": "m/s",
    "apogee_time_s": "s",
    "max_dynamic_pressure_pa": "Pa",
    "max_angle_of_attack1_deg": "deg",
    "max_angle_of_attack2_deg": "deg",
    "max_joint_moment_n_m": "N m",
    "time_lower_s": "s",
    "time_slack_s": "s",
    "time_upper_s": "s",
}
_UNITS.update({f"max_{k}_time_s": "s" for k in ("mach", "dynamic_pressure", "joint_moment")})
_UNITS.update({f"max_angle_of_attack{j}_time_s": "s" for j in (1, 2)})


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
        unit = _UNITS.get(key, "") if value is not None else ""
        if value is None:
            shown = "-"
        lines.append(f"{key:<{width}}  {shown} {unit}".rstrip())
    return "\n".join(lines)


class UsageError(Exception):
    """A command line that cannot be run as given (exit status 2)."""


class Interrupted(Exception):
    """Ctrl-C; the message says what was kept (exit status 130)."""


def _load(args) -> object:
    if getattr(args, "example", False):
        if args.case is not None:
            raise UsageError(
                f"give a case file or --example, not both (got {args.case} and --example)"
            )
        return paper_case()
    if args.case is None:
        raise UsageError("give a case file (or --example for the built-in paper case)")
    return load_case(args.case)


def _kernel_cache_dirs() -> list[Path]:
    """Where Numba keeps slenderflight's compiled kernels: beside the installed package,
    or under NUMBA_CACHE_DIR / the user-wide cache when the package is not writable."""
    import slenderflight

    package = Path(slenderflight.__file__).resolve().parent
    dirs = [package / "integrate" / "__pycache__", package / "__pycache__"]
    for extra in (os.environ.get("NUMBA_CACHE_DIR"), Path.home() / ".cache" / "numba"):
        if extra and Path(extra).is_dir():
            dirs.append(Path(extra))
    return dirs


def kernels_compiled(case) -> bool:
    """Whether the Numba cache holds the integrator kernel this case's flight uses."""
    if case.solver.backend != "compiled":
        stem = "dynamics.rhs-"
    else:
        stem = "radau.integrate_segment-" if case.solver.method == "Radau" else "dop853."
    for directory in _kernel_cache_dirs():
        pattern = f"{stem}*.nbi"
        hits = directory.glob(pattern) if "__pycache__" in directory.name else None
        if hits is None:
            hits = directory.rglob(pattern)
        if next(iter(hits), None) is not None:
            return True
    return False


def _compile_notice(case) -> None:
    if not kernels_compiled(case):
        print("compiling the flight kernels (first run only, about a minute)", file=sys.stderr)


def _output_set(directory, command: str):
    """Check and lock the output directory before any work (OutputError: exit 2)."""
    from slenderflight.output import OutputSet

    return OutputSet(directory, command)


def _write_set(outputs, stage, meta: dict) -> list[Path]:
    """Stage the files with ``stage(outputs)`` and swap them in as one set.

    A failure before the swap (staging: a full disk, Ctrl-C) leaves the directory as it
    was, the previous set complete; one inside the swap marks the set failed in the manifest
    (never a mixture of two runs).
    """
    from slenderflight.output import WriteError, describe_os_error

    def outcome(kept: bool) -> str:
        if kept:
            return (
                f"nothing of this run was written (its previous {outputs.command} set, if any, "
                "is kept as it was)"
            )
        return f"its {outputs.command} set is marked failed in manifest.json"

    try:
        stage(outputs)
        return outputs.commit(**meta)
    except KeyboardInterrupt:
        kept = outputs.fail("interrupted while writing", **meta)
        raise Interrupted(
            f"interrupted while writing {outputs.directory}; {outcome(kept)}"
        ) from None
    except (WriteError, OSError) as err:  # OSError: a library writing into the staging dir
        if not isinstance(err, WriteError):
            err = f"cannot write the results to {outputs.directory}: {describe_os_error(err)}"
        kept = outputs.fail(str(err), **meta)
        raise WriteError(f"{err}; {outcome(kept)}") from None
    except BaseException as err:
        outputs.fail(f"{type(err).__name__}: {err}", **meta)
        raise


def _case_meta(case) -> dict:
    return {"case_name": case.name, "case_toml": case_to_toml(case)}


def cmd_run(args) -> int:
    """Fly a case, print the summary, write NetCDF, JSON and plots."""
    from slenderflight.results import Status
    from slenderflight.simulation import simulate

    case = _load(args)
    directory = args.output
    if directory is None and not args.json:
        directory = DEFAULT_OUTPUT
    outputs = None if directory is None else _output_set(directory, "run")
    try:
        model = assemble(case)
        _compile_notice(case)
        progress = None if args.json else _Progress(case.solver.max_time)
        try:
            traj = simulate(model, progress=progress)
        finally:
            if progress is not None:
                progress.close()
        interrupted = traj.status is Status.INTERRUPTED
        files, n_plots = [], 0
        if outputs is not None:

            def stage(out) -> None:
                nonlocal n_plots
                traj.stage(out)
                if not args.no_plots:
                    from slenderflight.plots import plot_flight  # matplotlib: after the flight

                    for path in plot_flight(traj, out.staging):
                        out.add(path)
                        n_plots += 1

            files = _write_set(outputs, stage, traj.manifest_meta())
    finally:
        if outputs is not None:
            outputs.close()
    if args.json:
        print(json.dumps(traj.summary_file(), indent=2))
    else:
        print(format_summary(traj.summary()))
        if files:
            data = [str(p) for p in files if p.suffix != ".png"]
            print(f"\nwrote {', '.join(data)}" + (f" and {n_plots} plots" if n_plots else ""))
    if interrupted:
        kept = (
            f"the flight up to t = {traj.t[-1]:g} s was written to {outputs.directory} "
            "(status interrupted)"
            if files
            else "nothing written"
        )
        raise Interrupted(f"interrupted; {kept}")
    return 0 if traj.status.ok else 3


def cmd_modes(args) -> int:
    """Print each section's cantilever frequencies and plot the mode shapes."""
    case = _load(args)
    outputs = _output_set(args.output, "modes")
    try:
        model = assemble(case)
        for j, (section, modes) in enumerate(zip(case.sections, model.modes, strict=True)):
            kind = (
                "closed form" if section.is_uniform else f"finite elements ({section.n_elements})"
            )
            print(f"section {j + 1} ({section.name or ('aft' if j == 0 else 'forward')}), {kind}:")
            if modes.n_modes == 0:
                print("  rigid (no modes)")
            for i, omega in enumerate(modes.frequencies):
                print(
                    f"  mode {i + 1}: {omega:12.4f} rad/s  "
                    f"{omega / (2 * 3.141592653589793):10.4f} Hz"
                )

        def stage(out) -> None:
            from slenderflight.plots import plot_mode_shapes

            plot_mode_shapes(model, out.path("mode_shapes.png"))

        files = _write_set(outputs, stage, _case_meta(case))
    finally:
        outputs.close()
    print(f"wrote {files[0]}")
    return 0


def cmd_stability(args) -> int:
    """Eigenvalues versus speed, critical speeds, plots and data."""
    from slenderflight.stability import divergence_by_modes, modes_table, parse_speeds, stability

    try:
        speeds = parse_speeds(args.speeds)
    except ValueError as err:
        raise UsageError(str(err)) from None
    case = _load(args)
    outputs = _output_set(args.output, "stability")
    try:
        return _stability(args, case, speeds, outputs, stability, modes_table, divergence_by_modes)
    finally:
        outputs.close()


def _stability(args, case, speeds, outputs, stability, modes_table, divergence_by_modes) -> int:
    import pandas as pd

    from slenderflight.output import package_version

    model = assemble(case)
    kw = {"gravity": args.gravity, "thrust": args.thrust}
    states = law_of_joint(case.joint).states(case.joint)  # the law's bounds: a region each
    start = time.perf_counter()
    results = {
        name: stability(model, speeds, joint_region=region, **kw) for name, region in states.items()
    }
    elapsed = time.perf_counter() - start
    print(
        f"{case.name}: {speeds.size} speeds {speeds[0]:g}..{speeds[-1]:g} m/s, "
        f"modes per section {[s.n_modes for s in case.sections]}, {elapsed:.2f} s"
    )
    datasets, rows = {}, []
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
        ds.attrs["slenderflight_version"] = package_version()
        ds.attrs["case_toml"] = case_to_toml(case)
        datasets[name] = ds
        frame = ds[["real", "imag", "frequency", "damping_ratio"]].to_dataframe().reset_index()
        frame.insert(0, "joint", name)
        rows.append(frame)
    study = []
    if args.modes_study:
        print("\ndivergence speed with the joint in contact, by modes per section:")
        for n, crit in divergence_by_modes(case, speeds, range(0, 5), **kw).items():
            value = "none in range" if crit is None else f"{crit.speed:.2f} m/s"
            print(f"  {n} modes: {value}")
            study.append(
                {"modes_per_section": n, "divergence_speed": None if crit is None else crit.speed}
            )
    n_plots = 0

    def stage(out) -> None:
        nonlocal n_plots
        from slenderflight.plots import plot_stability

        for name, ds in datasets.items():
            stem = name.replace(", ", "_").replace(" ", "_").replace("/", "-")
            out.write_netcdf(f"stability_{stem}.nc", ds)
        out.write_bytes("stability.csv", pd.concat(rows).to_csv(index=False))
        if study:
            out.write_bytes("divergence_vs_modes.csv", pd.DataFrame(study).to_csv(index=False))
        for path in plot_stability(results, out.staging, case):
            out.add(path)
            n_plots += 1

    _write_set(outputs, stage, {**_case_meta(case), "speeds": args.speeds})
    out = outputs.directory
    print(f"\nwrote {out}/stability_*.nc, stability.csv and {n_plots} plots")
    return 0


def _check_executor_options(args) -> None:
    import math

    for option, value in (("--workers", args.workers), ("--dask-local", args.dask_local)):
        if value is not None and value < 1:
            raise UsageError(f"{option} must be >= 1; got {value}")
    timeout = args.scheduler_timeout
    if not (math.isfinite(timeout) and timeout > 0):
        raise UsageError(f"--scheduler-timeout must be a number of seconds > 0; got {timeout:g}")
    dask = "--scheduler" if args.scheduler is not None else None
    dask = "--dask-local" if args.dask_local is not None else dask
    if dask is not None and args.executor not in (None, "dask"):
        raise UsageError(
            f"--executor {args.executor} and {dask} ask for different executors "
            f"({dask} runs the flights on Dask): give one of them"
        )


def _execution(args) -> dict:
    """The options of :func:`_executor_options` as keywords of ``study`` / ``reproduce.run``."""
    return {
        "workers": args.workers,
        "executor": args.executor or "threads",
        "scheduler": args.scheduler,
        "dask_local": args.dask_local,
        "resume": args.resume,
        "scheduler_timeout": args.scheduler_timeout,
    }


#: On a stream that is not a terminal, about this many progress lines over a study.
PROGRESS_LINES = 10


def _is_terminal(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, OSError, ValueError):  # no isatty, or a closed stream
        return False


class _ProgressBar:
    """A study's ``progress(done, failed, total)`` on stderr: a tqdm bar on a terminal;
    on anything else (a log file, a pipe) plain lines, each state at most once: the first,
    one each time another tenth of the flights is done (:data:`PROGRESS_LINES`) and the
    last."""

    def __init__(self, stream=None) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.terminal = _is_terminal(self.stream)
        self.bar = None
        self.start = time.perf_counter()
        self.last: tuple[int, int, int] | None = None  # the latest state reported
        self.shown: tuple[int, int, int] | None = None  # the state of the latest line

    def __call__(self, done: int, failed: int, total: int) -> None:
        if not self.terminal:
            self.last = (done, failed, total)
            step = max(1, -(-total // PROGRESS_LINES))
            due = (
                self.shown is None
                or done == total
                or done // step > min(self.shown[0], total) // step
            )
            if total > 0 and due and self.last != self.shown:  # total 0: not known yet
                self._line(self.last)
            return
        if self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(
                total=total, initial=done, unit="flight", file=self.stream, dynamic_ncols=True
            )
        if self.bar.total != total:  # a refined study or a ladder learns its total as it goes
            self.bar.total = total
        self.bar.set_postfix_str(f"failed {failed}", refresh=False)  # drawn by the update
        self.bar.update(done - self.bar.n)

    def _line(self, state: tuple[int, int, int]) -> None:
        done, failed, total = state
        share = f" ({100 * done / total:.0f} %)" if total else ""
        elapsed = time.perf_counter() - self.start
        self.stream.write(f"flights: {done} of {total}{share}, {failed} failed, {elapsed:.0f} s\n")
        self.stream.flush()
        self.shown = state

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        elif self.last is not None and self.last[2] > 0 and self.last != self.shown:
            self._line(self.last)  # where the study stopped


def _check_reproduce_store(store: Path) -> None:
    """Refuse a ``.NAME.flights`` beside the report that is not the flight store of a
    reproduce (its ``study.json`` says so): whatever else is there is never removed (nor
    continued by ``--resume``). An empty directory is a run killed before it began."""
    from slenderflight.files import read_regular
    from slenderflight.study.store import FORMAT, STUDY_JSON

    if not store.exists() and not store.is_symlink():
        return
    if store.is_symlink() or not store.is_dir():
        why = "is not a directory"
    elif not any(True for _ in store.iterdir()):
        return
    else:
        try:  # a regular file only: a FIFO there would block the read
            data = read_regular(store / STUDY_JSON, 256 << 20, "too large", OSError)
            meta = json.loads(data.decode("utf-8"))
        except (OSError, UnicodeDecodeError, ValueError):
            meta = None
        spec = meta.get("spec") if isinstance(meta, dict) else None
        if isinstance(spec, dict) and meta.get("format") == FORMAT:
            if spec.get("name") == "reproduce":
                return
            why = f"holds another study ({spec.get('name')!r}), not the flights of a reproduce"
        else:
            why = f"holds no {STUDY_JSON} of the flights of a reproduce"
    raise UsageError(
        f"{store} {why}; reproduce keeps its flights there and would remove it: move it "
        "away or give another -o"
    )


def cmd_reproduce(args) -> int:
    """Every table and figure of the paper, beside the paper's numbers, as a report."""
    import shutil

    from slenderflight.output import ReportDirectory, WriteError, describe_os_error
    from slenderflight.report import write_report
    from slenderflight.reproduce import Plan, distinct_flights, run

    _check_executor_options(args)
    plan = Plan.full()
    n_flights = len(distinct_flights(plan.jobs())[0])
    target = Path(args.output)
    store = target.parent / f".{target.name}.flights"  # the flights' study store
    with ReportDirectory(target) as out:  # checked and locked before the work
        _check_reproduce_store(store)
        if store.exists() and not args.resume:
            print(
                f"removing the flights of an unfinished run in {store} (--resume continues them)",
                file=sys.stderr,
            )
            shutil.rmtree(store)
        print(
            f"reproducing the paper: stability sweep, then {n_flights} flights "
            f"(progress on stderr; flights kept in {store} until the report is written)",
            flush=True,
        )
        start = time.perf_counter()
        bar = _ProgressBar()
        try:
            result = run(plan, store=store, progress=bar, **_execution(args))
        except ValueError as err:
            raise UsageError(str(err)) from None
        except KeyboardInterrupt:
            raise Interrupted(
                f"interrupted; the finished flights are kept in {store} (reproduce --resume "
                "continues them)"
            ) from None
        finally:
            bar.close()
        try:
            report = write_report(result, out.staging)
            out.adopt(store, "flights")
        except OSError as err:
            raise WriteError(
                f"cannot write the report to {args.output}: {describe_os_error(err)}"
            ) from None
        written = out.commit()
    print(f"wrote {written / report.name} ({(time.perf_counter() - start) / 60:.1f} min)")
    return 0


def cmd_study(args) -> int:
    """Fly a study's flights into a Parquet store, with a progress bar on stderr."""
    from slenderflight.study import load_study, study

    _check_executor_options(args)
    the_study = load_study(args.study)
    bar = _ProgressBar()
    try:
        result = study(the_study, args.output, progress=bar, **_execution(args))
    except ValueError as err:
        raise UsageError(str(err)) from None
    except KeyboardInterrupt:
        raise Interrupted(
            f"interrupted; the finished flights are kept in {args.output} "
            "(--resume continues the study)"
        ) from None
    finally:
        bar.close()
    for line in study_lines(result):
        print(line)
    print(f"wrote {args.output}/part-*.parquet and study.json")
    return 0 if len(result.failed) == 0 else EXIT_STOPPED


def study_lines(result) -> list[str]:
    """What a finished study prints: flights by status, and for a refined map or a
    ladder how many flights it took and how the fidelities compare."""
    table, plan, spec = result.table, result.plan, result.plan.spec
    counts = table["status"].value_counts().to_dict()
    shown = ", ".join(f"{n} {status}" for status, n in sorted(counts.items()))
    if plan.refinement is None and spec.ladder is None:
        return [f"{spec.name}: {len(table)} of {len(plan)} flights ({shown})"]
    lines = [f"{spec.name}: {len(table)} flights ({shown})"]
    if plan.refinement is not None:
        ds = result.map_dataset()
        lines.append(
            f"refined map: {int(ds['flown'].sum())} of {len(plan)} lattice points flown "
            f"({100.0 * float(ds['flown'].mean()):.1f} %), lattice "
            + " x ".join(str(n) for n in plan.shape if n > 1)
        )
    report = result.ladder()
    if report is not None:
        a = report["all"]
        frac = "" if a["fraction_differs"] is None else f" ({100 * a['fraction_differs']:.1f} %)"
        lines.append(
            f"ladder: {report['screen_flights']} screened with {report['screen_modes']} modes, "
            f"{report['full_flights']} at full fidelity ({report['near_boundary']['flown']} "
            f"near a boundary, {report['sampled']['flown']} sampled); final region or status "
            f"differs in {a['region_differs']} of {a['flown']}{frac}"
        )
    return lines


def cmd_study_plot(args) -> int:
    """Draw a study's outcome maps, histograms and dispersion; write its statistics."""
    from slenderflight.study import open_study
    from slenderflight.study.store import STUDY_JSON

    directory = Path(args.directory)
    if not (directory / STUDY_JSON).is_file():
        raise UsageError(f"{directory} holds no study (no {STUDY_JSON})")
    result = open_study(directory)
    if result.table.empty:
        raise UsageError(f"the study in {directory} has no finished flight yet")
    outputs = _output_set(args.output or directory / "plots", "study-plot")
    notes: list[str] = []
    try:

        def stage(out) -> None:
            from slenderflight.study.figures import dispersion, plot_study

            for path in plot_study(result, out.staging):
                out.add(path)
            spec = result.plan.spec
            if spec.samples > 1 or spec.draws:
                try:
                    stats = dispersion(result.table)
                except ValueError as err:
                    notes.append(f"no dispersion: {err}")
                else:
                    out.write_bytes("dispersion.json", json.dumps(stats, indent=2) + "\n")
                    notes.append(
                        f"impacts: {stats['n']}, mean range {stats['mean_range_m']:.1f} m, "
                        f"std {stats['std_range_m']:.1f} m, CEP {stats['cep_m']:.1f} m"
                    )
            report = result.ladder()
            if report is not None:
                out.write_bytes("ladder.json", json.dumps(report, indent=2) + "\n")

        files = _write_set(outputs, stage, {"study": result.plan.spec.name})
    except ValueError as err:  # a study the figures cannot show (too many maps, ...)
        raise UsageError(str(err)) from None
    finally:
        outputs.close()
    for line in study_lines(result) + notes:
        print(line)
    print(f"wrote {', '.join(str(f) for f in files)}")
    return 0


#: The packaged example cases besides the paper's (``slenderflight example --name``), with
#: the files each needs beside it.
EXAMPLES = {"hpr-m2245": ("hpr_m2245.toml", ("Cesaroni_9977M2245-P.eng",))}
#: Where the packaged files are, inside the package.
_CASE_EXAMPLES, _STUDY_EXAMPLES = "examples", "study/examples"


def _package_file(relative: str):
    from importlib.resources import files

    node = files("slenderflight")  # not slenderflight.study: that would load pyarrow
    for part in relative.split("/"):
        node = node / part
    return node


def study_examples() -> dict[str, str]:
    """The packaged study files (``slenderflight example --study NAME``): name -> file
    name in ``slenderflight/study/examples`` (the name is the file's stem with hyphens)."""
    names = sorted(
        entry.name
        for entry in _package_file(_STUDY_EXAMPLES).iterdir()
        if entry.name.endswith(".toml")
    )
    return {name[: -len(".toml")].replace("_", "-"): name for name in names}


def _example_name(text: str) -> str:
    return text.replace("_", "-")


def _study_example_files(name: str, output: str | None) -> list[tuple[Path, str]]:
    """The packaged study ``name`` as (path, text) to write: the study file at ``output``
    (default its own name) and, when its base is a packaged example case, that case and
    the files it needs beside it, its ``base_file`` rewritten to the case beside it."""
    import posixpath
    import re
    import tomllib

    file_name = study_examples()[name]
    text = _package_file(f"{_STUDY_EXAMPLES}/{file_name}").read_text("utf-8")
    target = Path(file_name if output is None else output)
    files = [(target, text)]
    base_file = tomllib.loads(text).get("base_file")
    if base_file is None:
        return files
    packaged = posixpath.normpath(posixpath.join(_STUDY_EXAMPLES, base_file))
    needs = {f"{_CASE_EXAMPLES}/{case}": (case, extra) for case, extra in EXAMPLES.values()}
    if packaged not in needs:  # a packaging error: tests/cli/test_cli_friction.py
        raise UsageError(f"the packaged study {name} names a base_file that is not packaged")
    case, extra = needs[packaged]
    pattern = re.compile(r"""^(base_file\s*=\s*)(["'])[^"'\n]*\2""", re.MULTILINE)
    text, n = pattern.subn(lambda m: f'{m.group(1)}"{case}"', text, count=1)
    assert n == 1 and tomllib.loads(text)["base_file"] == case
    files[0] = (target, text)
    for extra_name in (case, *extra):
        source = _package_file(f"{_CASE_EXAMPLES}/{extra_name}").read_text("utf-8")
        files.append((target.parent / extra_name, source))
    return files


def _check_new_files(paths: list[Path], force: bool) -> None:
    """Before anything is written: each file writable, no two the same, and none there
    already unless ``force`` (UsageError naming them)."""
    from slenderflight.output import check_file_target

    seen: dict[Path, Path] = {}
    for path in paths:
        check_file_target(path)
        key = Path(os.path.abspath(path))
        if key in seen:
            raise UsageError(f"{path} would be written twice: give -o another file name")
        seen[key] = path
    there = [str(p) for p in paths if p.exists() or p.is_symlink()]
    if there and not force:
        verb = "exists" if len(there) == 1 else "exist"
        raise UsageError(
            f"{', '.join(there)} already {verb}; nothing written (give --force to overwrite)"
        )


def cmd_example(args) -> int:
    """Write the built-in paper case, a packaged example case (with its motor file beside
    it) or a packaged study file (with the case files it needs); each file through a
    temporary file and a rename, none over an existing file without ``--force``."""
    from slenderflight.output import package_version, write_file_atomic

    if args.study is not None:
        if args.modes is not None:
            raise UsageError("--modes is for the paper case; a study sets its own base_modes")
        files = _study_example_files(args.study, args.output)
    elif args.name in (None, "paper"):
        output = "paper_case.toml" if args.output is None else args.output
        modes = 2 if args.modes is None else args.modes
        text = f"# written by slenderflight {package_version()}\n" + case_to_toml(paper_case(modes))
        files = [(Path(output), text)]
    else:
        if args.modes is not None:
            raise UsageError("--modes is for the paper case; edit n_modes in the example's file")
        case_file, extra = EXAMPLES[args.name]
        output = Path(case_file if args.output is None else args.output)
        files = [
            (target, _package_file(f"{_CASE_EXAMPLES}/{name}").read_text("utf-8"))
            for name, target in [(case_file, output)]
            + [(name, output.parent / name) for name in extra]
        ]
    _check_new_files([path for path, _ in files], args.force)
    written = [write_file_atomic(path, text) for path, text in files]
    print(f"wrote {', '.join(str(p) for p in written)}")
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse, with a usage error as one ``error: ...`` line (raised, exit status 2)."""

    def error(self, message: str):
        raise UsageError(f"{message} (see {self.prog} --help)")


def _executor_options(parser, resume_help: str) -> None:
    """--workers, --executor, --scheduler | --dask-local, --scheduler-timeout and --resume
    (study, reproduce)."""
    parser.add_argument(
        "--workers", type=int, default=None, help="threads or processes (default: one per core)"
    )
    parser.add_argument(
        "--executor",
        choices=STUDY_EXECUTORS,
        default=None,  # given or not: --scheduler / --dask-local refuse any but dask
        help="where flights run (default: threads; dask with --scheduler or --dask-local)",
    )
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--scheduler", default=None, help="a Dask scheduler's address")
    where.add_argument(
        "--dask-local", type=int, default=None, help="a Dask LocalCluster of N worker processes"
    )
    parser.add_argument(
        "--scheduler-timeout",
        type=float,
        default=10.0,
        metavar="SECONDS",
        help="how long to try the Dask scheduler at --scheduler (default 10)",
    )
    parser.add_argument("--resume", action="store_true", help=resume_help)


def _wrap(*paragraphs: str) -> str:
    """Paragraphs for a RawDescriptionHelpFormatter: wrapped, never inside a name."""
    import textwrap

    fill = {"width": 79, "break_on_hyphens": False, "break_long_words": False}
    return "\n\n".join(textwrap.fill(p, **fill) for p in paragraphs)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``slenderflight`` command."""
    parser = _Parser(prog="slenderflight", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    studies = study_examples()  # the packaged study files (example --study)

    run = sub.add_parser("run", help="fly a case until ground impact")
    run.add_argument("case", nargs="?", help="case file (TOML)")
    run.add_argument("--example", action="store_true", help="fly the built-in paper case")
    run.add_argument(
        "-o",
        "--output",
        default=None,
        help=f"output directory (default {DEFAULT_OUTPUT}; with --json: none, nothing written)",
    )
    run.add_argument("--json", action="store_true", help="print the summary as JSON")
    run.add_argument("--no-plots", action="store_true", help="skip the figures")
    run.set_defaults(func=cmd_run)

    modes = sub.add_parser("modes", help="section frequencies and mode shapes")
    modes.add_argument("case", nargs="?", help="case file (TOML)")
    modes.add_argument("--example", action="store_true", help="use the built-in paper case")
    modes.add_argument("-o", "--output", default=DEFAULT_OUTPUT, help="output directory")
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
    stab.add_argument("-o", "--output", default=DEFAULT_OUTPUT, help="output directory")
    stab.set_defaults(func=cmd_stability)

    rep = sub.add_parser(
        "reproduce", help="run the paper's tables and figures, write a side-by-side report"
    )
    rep.add_argument("-o", "--output", default="slenderflight-reproduce", help="report folder")
    _executor_options(rep, "continue the flights of an interrupted reproduce into -o")
    rep.set_defaults(func=cmd_reproduce)

    stu = sub.add_parser(
        "study",
        help="fly a study (grid axes, Monte Carlo draws) into a Parquet store",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description=_wrap(
            "Fly every flight of a study file into a Parquet store (one row per flight), "
            "with a progress bar on stderr (on a terminal; elsewhere a line per tenth of "
            "the flights); `slenderflight study-plot DIR` draws it."
        ),
        epilog=_wrap(
            "The study file (TOML) takes a base case (base = 'paper' or base_file) and "
            "varies dotted case fields on [[axes]] (values or range, mode cross or zip) and "
            "by [[draws]] (normal, uniform, truncnormal), with [outputs], [refine] and "
            "[ladder]. Its format: the README's 'Studies' section and docs/studies.md of "
            "the source, or `python -m pydoc slenderflight.study.spec`.",
            "To start from a packaged study: `slenderflight example --study NAME -o FILE`, "
            f"NAME one of {', '.join(studies)}.",
        ),
    )
    stu.add_argument("study", help="study file (TOML)")
    stu.add_argument("-o", "--output", required=True, help="study directory (the store)")
    _executor_options(stu, "continue the study in -o: fly what is missing")
    stu.set_defaults(func=cmd_study)

    spl = sub.add_parser(
        "study-plot",
        help="outcome maps, histograms and impact dispersion of a study directory",
    )
    spl.add_argument("directory", help="the study directory (-o of `slenderflight study`)")
    spl.add_argument("-o", "--output", help="output directory (default: DIRECTORY/plots)")
    spl.set_defaults(func=cmd_study_plot)

    example = sub.add_parser(
        "example",
        help="write the paper's test case, a packaged example case or a packaged study file",
        description="Write the paper's test case (default), a packaged example case "
        "(--name) or a packaged study file (--study) to start from. An existing file is "
        "never overwritten without --force.",
    )
    which = example.add_mutually_exclusive_group()
    which.add_argument(
        "--name",
        choices=("paper", *EXAMPLES),
        default=None,
        help="paper (default), or hpr-m2245: a high-power rocket on a real motor with "
        "burn-off, Mach tables, ISA, wind and a gust (its motor file is written beside it)",
    )
    which.add_argument(
        "--study",
        type=_example_name,
        choices=tuple(studies),
        default=None,
        metavar="NAME",
        help=f"a packaged study file: {', '.join(studies)} (a case file it is based on is "
        "written beside it); then: slenderflight study FILE -o DIR",
    )
    example.add_argument(
        "-o",
        "--output",
        default=None,
        help="file to write (default paper_case.toml, hpr_m2245.toml, or the study's own "
        "file name, e.g. table7_map.toml); files it needs go beside it",
    )
    example.add_argument(
        "--modes", type=int, default=None, help="bending modes per section (paper case; 2)"
    )
    example.add_argument(
        "--force", action="store_true", help="overwrite files that exist (default: refuse)"
    )
    example.set_defaults(func=cmd_example)
    return parser


def _one_error(err: Exception) -> str:
    """The message of ``err`` as the ``error: ...`` text: a single-problem CaseError on its
    header's line; several problems keep their indented lines under one header."""
    text = str(err).strip() or type(err).__name__
    lines = text.splitlines()
    if len(lines) == 2 and lines[0].endswith(":") and lines[1].startswith("  "):
        text = f"{lines[0]} {lines[1].strip()}"
    while text.startswith("error: "):
        text = text[len("error: ") :]
    return text


def _interrupted_in(err: BaseException) -> bool:
    """A SystemError that Ctrl-C inside compiled code turned into (its cause or context)."""
    seen = 0
    while err is not None and seen < 10:
        if isinstance(err, KeyboardInterrupt):
            return True
        err = err.__cause__ or err.__context__
        seen += 1
    return False


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``slenderflight`` command; returns the exit status."""
    from slenderflight.output import OutputError, WriteError

    try:
        args = build_parser().parse_args(argv)
        with warnings.catch_warnings():
            # warnings (a slow flight, capped workers) as one line each on stderr
            warnings.showwarning = _show_warning
            return args.func(args)
    except (CaseError, UsageError, OutputError) as err:
        _error(_one_error(err))
        return EXIT_USAGE
    except WriteError as err:
        _error(_one_error(err))
        return EXIT_WRITE
    except Interrupted as err:
        _say(str(err))
        return EXIT_INTERRUPTED
    except KeyboardInterrupt:
        _say("interrupted; nothing written")
        return EXIT_INTERRUPTED
    except SystemError as err:
        if not _interrupted_in(err):
            raise
        _say("interrupted; nothing written")
        return EXIT_INTERRUPTED


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    _say(f"warning: {message}")


def _say(line: str) -> None:
    sys.stdout.flush()
    print(line, file=sys.stderr, flush=True)


def _error(message: str) -> None:
    _say(f"error: {message}")


if __name__ == "__main__":
    raise SystemExit(main())
