"""write_report(reproduction, directory): the paper-reproduction report (presentation only).

Writes ``report.md`` (Markdown that refers to the PNG figures beside it), ``data/*.csv``
(the paper's tables, ours beside the paper's with relative differences), ``data/*.nc`` (the
kept flight histories and the eigenvalue sweep) and the figures. Every number of ours in the
text is computed from the reproduction; the paper's values in the tables come from
:mod:`paper_results` (a few are also quoted in the prose).

Every table formats each of its columns itself (:class:`Column`; the specs ``*_COLUMNS``
below) and hands tabulate strings with its number parsing off, so the text is the same
under every tabulate version: the paper's values with the decimals the paper prints
(:data:`PAPER_DECIMALS`), ours in fixed notation, a missing value as ``-``.
"""

from __future__ import annotations

import datetime
import platform
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import xarray as xr
from tabulate import tabulate

from slenderflight import __version__
from slenderflight import paper_results as paper
from slenderflight.output import write_netcdf
from slenderflight.paper_case import LIFT_SCALE, paper_case
from slenderflight.reproduce import (
    PAPER_FREEPLAY_DEG,
    PAPER_SPEED,
    Reproduction,
    distinct_flights,
    paper_self_consistency,
    velocity_gain,
)

#: The decimals of the paper's printed values, per table (Tables 5 and 7 print whole
#: numbers, Table 6 one decimal): the report shows them exactly as printed.
PAPER_DECIMALS = {"Table 5": 0, "Table 6": 1, "Table 7": 0}

#: How a missing value (None, NaN) appears in the report's tables.
MISSING = "-"


@dataclass(frozen=True)
class Column:
    """How one column of a report table is written: ``render(value) -> str`` for a value
    that is present, and the column's alignment. Every table formats each of its columns
    with one of these, so the text depends on no default of tabulate's (its number parsing
    is off: it lays out the strings as given)."""

    render: Callable[[Any], str]
    align: str = "right"

    def __call__(self, value: Any) -> str:
        if _missing(value):
            return MISSING
        return self.render(value)


def _missing(value: Any) -> bool:
    if value is None:
        return True
    try:
        return bool(pd.isna(value))
    except (TypeError, ValueError):
        return False


def fixed(decimals: int, signed: bool = False) -> Column:
    """Fixed-point notation with ``decimals`` decimals (never e-notation), ``+`` on
    positive values when ``signed``."""
    spec = f"{'+' if signed else ''}.{decimals}f"
    return Column(lambda v: format(float(v), spec))


def paper_value(table: str) -> Column:
    """The paper's values of ``table`` ("Table 5" .. "Table 7") as the paper prints them."""
    return fixed(PAPER_DECIMALS[table])


#: A whole number (counts)
INTEGER = Column(lambda v: str(int(v)))
#: A value given to as many digits as it holds (the paper's quoted fractions: 0.02, 0.055)
EXACT = Column(lambda v: np.format_float_positional(float(v), trim="-"))
#: Text, left-aligned; a '|' would end the Markdown cell, so it is escaped
TEXT = Column(lambda v: " ".join(str(v).split()).replace("|", "\\|"), align="left")
#: Text already formatted by the caller, right-aligned (numbers of differing formats)
FORMATTED = Column(str)

METRES = fixed(1)
SPEED = fixed(1)  # m/s
SECONDS = fixed(2)
DEGREES = fixed(1)
REL_DIFF = fixed(4, signed=True)
FRACTION = fixed(3)


def markdown_table(frame: pd.DataFrame, columns: dict[str, Column]) -> str:
    """``frame`` as a Markdown (pipe) table, each column formatted by ``columns`` (which
    must hold every column of ``frame``); missing values as :data:`MISSING`."""
    if frame.empty:
        return "_(not run in this plan)_"
    unformatted = [c for c in frame.columns if c not in columns]
    if unformatted:
        raise ValueError(f"report table: no format for the column(s) {unformatted}")
    names = list(frame.columns)
    rows = [
        [columns[name](value) for name, value in zip(names, row, strict=True)]
        for row in frame.itertuples(index=False, name=None)
    ]
    return tabulate(
        rows,
        headers=names,
        tablefmt="pipe",
        disable_numparse=True,
        colalign=[columns[name].align for name in names],
    )


# ---------------------------------------------------------------------- table columns
# Each table's columns and how each is written: the paper's values with the decimals the
# paper prints (PAPER_DECIMALS), ours in fixed notation with the digits the comparison
# needs (0.1 m, 0.01 s, relative differences to 1e-4), missing values as MISSING.

CONSISTENCY_COLUMNS = {
    "launch_angle_deg": DEGREES,
    "height_over_g_t2_8": FRACTION,
    "implied_speed_after_burn_m_s": SPEED,
    "implied_velocity_gain_m_s": SPEED,
}
SCORE_COLUMNS = {
    "table": TEXT,
    "reading": TEXT,
    "flights": INTEGER,
    "mean_abs_rel_diff": FRACTION,
}
TABLE5_COLUMNS = {
    "source": TEXT,
    "divergence_speed_m_s": FORMATTED,  # the paper's rows as printed, ours to 0.01 m/s
    "relative_to_paper": REL_DIFF,
}
FIG5_COLUMNS = {
    "reading": TEXT,
    "model": TEXT,
    "status": TEXT,
    "range_m": METRES,
    "max_height_m": METRES,
    "flight_time_s": SECONDS,
    "joint_switches": INTEGER,
}
FIG5_DIFFERENCE_COLUMNS = {
    "reading": TEXT,
    "comparison": TEXT,
    "ours": REL_DIFF,
    "paper_abs": EXACT,  # the text's ~2 % and 5.5 % as fractions
}
TABLE6_COLUMNS = {
    "reading": TEXT,
    "joint": TEXT,
    "launch_angle_deg": DEGREES,
    "range_m": METRES,
    "paper_range_m": paper_value("Table 6"),
    "range_rel_diff": REL_DIFF,
    "max_height_m": METRES,
    "paper_max_height_m": paper_value("Table 6"),
    "max_height_rel_diff": REL_DIFF,
    "flight_time_s": SECONDS,
    "paper_flight_time_s": paper_value("Table 6"),
    "flight_time_rel_diff": REL_DIFF,
    "joint_switches": INTEGER,
}
TABLE7_COLUMNS = {
    "reading": TEXT,
    "initial_joint_angle_deg": DEGREES,
    "range_m": METRES,
    "paper_range_m": paper_value("Table 7"),
    "range_rel_diff": REL_DIFF,
    "max_height_m": METRES,
    "paper_max_height_m": paper_value("Table 7"),
    "flight_time_s": SECONDS,
    "paper_flight_time_s": paper_value("Table 7"),
    "final_pitch_deg": DEGREES,
    "paper_final_pitch_deg": paper_value("Table 7"),
    "coast_limit": TEXT,
    "coast_upper_fraction": FRACTION,
    "coast_lower_fraction": FRACTION,
    "final_joint_region": TEXT,
    "joint_switches": INTEGER,
}
FAMILY_COLUMNS = {
    "source": TEXT,
    "family": TEXT,
    "initial_joint_angles_deg": TEXT,
    "range_m": METRES,
    "max_height_m": METRES,
    "flight_time_s": SECONDS,
    "height_over_g_t2_8": FRACTION,
}
DAMPING_COLUMNS = {
    "table": TEXT,
    "restitution": fixed(2),
    "flights": INTEGER,
    "switches_median": fixed(1),
    "switches_max": INTEGER,
    "coast_slack_mean_s": SECONDS,
    "coast_lower_mean_s": SECONDS,
    "coast_upper_mean_s": SECONDS,
    "ends_lower": INTEGER,
    "ends_upper": INTEGER,
    "limit_as_elastic": INTEGER,
    "range_min_m": METRES,
    "range_max_m": METRES,
}


def _table5_shown(t5: pd.DataFrame) -> pd.DataFrame:
    """Table 5 with its speeds written out: the paper's rows as printed, ours to 0.01 m/s."""
    if t5.empty:
        return t5
    ours, printed = fixed(2), paper_value("Table 5")
    speeds = [
        (printed if source in paper.DIVERGENCE_SPEED else ours)(speed)
        for source, speed in zip(t5["source"], t5["divergence_speed_m_s"], strict=True)
    ]
    return t5.assign(divergence_speed_m_s=speeds)


def _pct(value) -> str:
    return "-" if value is None or not np.isfinite(value) else f"{100.0 * value:+.1f} %"


def _replace_netcdf(dataset, path: Path) -> None:
    """Write ``dataset`` at ``path``, replacing a file of an earlier report there (a symlink
    is removed, its target left as it was): :func:`write_netcdf` writes new files only."""
    path.unlink(missing_ok=True)
    write_netcdf(dataset, path)


def write_report(rep: Reproduction, directory: str | Path) -> Path:
    """Write the report and its data into ``directory``; return the report's path."""
    from slenderflight.plots import (
        plot_lift_distribution,
        plot_phase_record,
        plot_spring_law,
        plot_stability,
        plot_table_versus,
        plot_trajectory_set,
    )

    out = Path(directory)
    data = out / "data"
    data.mkdir(parents=True, exist_ok=True)
    plan = rep.plan
    readings = {r.name: r for r in plan.all_readings}

    t5, f5, f5d = rep.table5(), rep.fig5(), rep.fig5_differences()
    t6, t7, scores = rep.table6(), rep.table7(), rep.reading_scores()
    consistency = paper_self_consistency()
    for name, frame in (
        ("table5_divergence", t5),
        ("fig5_flights", f5),
        ("fig5_differences", f5d),
        ("table6_launch_angle", t6),
        ("table7_initial_joint_angle", t7),
        ("reading_scores", scores),
        ("paper_self_consistency", consistency),
        ("damping_study", rep.damping()),
        ("damping_flights", rep.damping_flights()),
    ):
        frame.to_csv(data / f"{name}.csv", index=False)
    sweep = rep.stability.sweep.to_xarray()
    sweep.attrs["critical_speeds"] = str([(c.kind, c.speed) for c in rep.stability.critical])
    _replace_netcdf(sweep, data / "stability_sweep.nc")
    for key, rec in rep.records.items():
        if rec.history is None:
            continue
        name = "_".join(str(k).replace(" ", "") for k in key)
        ds = xr.Dataset(
            {k: ("time", v) for k, v in rec.history.items() if k != "t"},
            coords={"time": ("time", rec.history["t"], {"units": "s"})},
            attrs={k: v for k, v in rec.summary.items() if isinstance(v, int | float | str)},
        )
        _replace_netcdf(ds, data / f"{name}.nc")

    # ------------------------------------------------------------------ figures
    figures = {}
    case = paper_case(plan.n_modes)
    figures["fig2"] = plot_lift_distribution(case, out / "fig2_lift_distribution.png").name
    widths = {"linear spring": 0.0, f"delta = {PAPER_FREEPLAY_DEG} deg": PAPER_FREEPLAY_DEG}
    widths |= {"delta = 1 deg": 1.0, "delta = 2 deg": 2.0}
    figures["fig4"] = plot_spring_law(
        case.joint.stiffness, widths, out / "fig4_spring_law.png"
    ).name
    stab_figs = plot_stability({"contact": rep.stability}, out / "fig3")
    figures["fig3"] = [str(p.relative_to(out)) for p in stab_figs]
    figures["fig5"] = {}
    for r in plan.readings:
        hists = {k[2]: rec.history for k, rec in rep.records.items() if k[:2] == ("fig5", r.name)}
        if hists:
            path = out / f"fig5_{r.name}.png"
            title = f"Fig. 5 ({r.label}): 45 deg, 400 m/s, delta = {PAPER_FREEPLAY_DEG} deg"
            figures["fig5"][r.name] = plot_trajectory_set(hists, path, title).name
    figures["fig6"] = {}
    for r in plan.readings:
        rec = rep.records.get(("table7", r.name, paper.FIG6_JOINT_ANGLE_DEG))
        if rec is not None and rec.history is not None:
            path = out / f"fig6_{r.name}.png"
            title = (
                f"Fig. 6 ({r.label}): initial joint angle {paper.FIG6_JOINT_ANGLE_DEG} deg, "
                f"delta = {paper.TABLE7_FREEPLAY_DEG} deg"
            )
            width = r.freeplay_factor * paper.TABLE7_FREEPLAY_DEG
            figures["fig6"][r.name] = plot_phase_record(
                rec.history, rec.burn_time, width, path, title
            ).name
    figures["table6"] = {}
    for joint in ("freeplay", "linear"):
        part = t6[t6["joint"] == joint] if not t6.empty else t6
        if not part.empty:
            path = out / f"table6_{joint}.png"
            cols = {
                "range_m": "range [m]",
                "max_height_m": "max height [m]",
                "flight_time_s": "flight time [s]",
            }
            figures["table6"][joint] = plot_table_versus(
                part, "launch_angle_deg", cols, "reading", path, f"Table 6, {joint} joint"
            ).name

    # ------------------------------------------------------------------ text
    text = _render(rep, readings, figures, t5, f5, f5d, t6, t7, scores, consistency)
    report = out / "report.md"
    report.write_text(text)
    return report


def report_text(rep: Reproduction, figures: dict | None = None) -> str:
    """The text of ``report.md`` for ``rep`` without writing anything: the figures'
    file names from ``figures`` (as :func:`write_report` makes them; default none)."""
    figures = {"fig2": "", "fig4": "", "fig3": [], "fig5": {}, "fig6": {}, "table6": {}} | (
        figures or {}
    )
    readings = {r.name: r for r in rep.plan.all_readings}
    frames = (rep.table5(), rep.fig5(), rep.fig5_differences(), rep.table6(), rep.table7())
    return _render(rep, readings, figures, *frames, rep.reading_scores(), paper_self_consistency())


def _render(rep, readings, figures, t5, f5, f5d, t6, t7, scores, consistency) -> str:
    plan = rep.plan
    n_flights = len(distinct_flights(plan.jobs())[0])
    total = rep.flight_wall_time + rep.stability_wall_time
    lines = [
        "# slenderflight: reproduction of the paper's results",
        "",
        f"Generated {datetime.date.today().isoformat()} by slenderflight {__version__} on "
        f"{platform.machine()} ({platform.system()}), {rep.workers} worker process(es). "
        f"{n_flights} flights ({len(rep.records)} table entries) in "
        f"{rep.flight_wall_time:.0f} s, stability analysis in "
        f"{rep.stability_wall_time:.1f} s (total {total / 60:.1f} min). "
        f"Modes per section: {plan.n_modes} unless a row says otherwise.",
        "",
        "Every flight uses the built-in paper case (`slenderflight example`), with its "
        "reconstructed lift distribution (`docs/lift_distribution.md`, single calibration "
        f"factor LIFT_SCALE = {LIFT_SCALE} fixed by the paper's divergence speed at two "
        "modes). Nothing is tuned to the tables below. Relative differences are "
        "ours / paper - 1.",
        "",
        "## Readings of the paper's inputs",
        "",
    ]
    rows = [
        {"reading": r.name, "label": r.label, "what it changes": r.description}
        for r in readings.values()
    ]
    lines += [markdown_table(pd.DataFrame(rows), dict.fromkeys(rows[0], TEXT)), ""]
    lines += _which_reading(scores, consistency)
    lines += _table5_section(rep, t5, figures)
    lines += _fig5_section(f5, f5d, figures)
    lines += _table6_section(t6, figures)
    lines += _table7_section(rep, t7, figures)
    lines += _damping_section(rep)
    lines += _conclusions(rep, t6, t7, f5d, scores)
    lines += [
        "## Fig. 4 and Fig. 2: the joint law and the lift distribution",
        "",
        f"![spring law]({figures['fig4']})",
        "",
        "The dead band of total width delta (+-delta/2 about the offset), K outside it.",
        "",
        f"![lift distribution]({figures['fig2']})",
        "",
        "The paper's Fig. 2 is not reproduced in numbers anywhere in its text; this is the "
        "slender-body reconstruction (conical nose, Barrowman fin set at the tail) scaled by "
        "LIFT_SCALE. See `docs/lift_distribution.md`.",
        "",
        "## Data",
        "",
        "`data/*.csv` holds Tables 5-7, the Fig. 5 flights and differences, the reading "
        "scores and the paper's self-consistency check, with the paper's values and the "
        "relative differences (the freeplay gain, the Table 7 families and the sign rule are "
        "in this report only); `data/*.nc` the kept flight histories (Fig. 5 flights and "
        "the Fig. 6 flight) and the eigenvalue sweep.",
        "",
    ]
    return "\n".join(lines)


def _which_reading(scores, consistency) -> list[str]:
    gains = consistency["implied_velocity_gain_m_s"]
    ratio = consistency["height_over_g_t2_8"]
    printed_gain = velocity_gain(30_000.0)
    low_gain = velocity_gain(3_000.0)
    lines = [
        "### What the paper's own numbers say",
        "",
        "Without any model: for a drag-free flight after a short burn the apogee is "
        "g t^2 / 8 of the flight time t, and the speed after the burn is about "
        "sqrt((R/t)^2 + (g t/2)^2). From the paper's linear-spring column of Table 6:",
        "",
        markdown_table(consistency, CONSISTENCY_COLUMNS),
        "",
        f"- apogee / (g t^2/8) = {ratio.min():.3f} .. {ratio.max():.3f}: the paper's flights "
        "follow ballistic flight after the burn. This check alone does not exclude drag (a "
        "moderate drag keeps the ratio near 1 as well; see the drag reading below): the "
        "model comparison decides that.",
        f"- the implied velocity gain over the 400 m/s launch is {gains.min():.0f} .. "
        f"{gains.max():.0f} m/s. The printed thrust, 30 kN for 5 s on 100 kg, gives "
        f"{printed_gain:.0f} m/s (at 45 deg, less gravity loss); 3 kN for 5 s gives "
        f"{low_gain:.0f} m/s. The paper's flights had about a tenth of the printed impulse.",
        "",
    ]
    if not scores.empty:
        lines += [
            "### What the model says",
            "",
            "Mean |relative difference| to the paper over range, maximum height and flight "
            "time (Table 6 on the launch angles every reading ran):",
            "",
            markdown_table(scores, SCORE_COLUMNS),
            "",
        ]
        t6s = scores[scores["table"] == "Table 6"].sort_values("mean_abs_rel_diff")
        if not t6s.empty:
            best = t6s.iloc[0]
            printed = t6s[t6s["reading"] == "printed"]
            lines.append(
                f"Best Table 6 agreement: **{best['reading']}** "
                f"(mean |difference| {100 * best['mean_abs_rel_diff']:.0f} %)"
                + (
                    f"; as printed: {100 * printed['mean_abs_rel_diff'].iloc[0]:.0f} %."
                    if not printed.empty
                    else "."
                )
            )
            lines.append("")
    return lines


def _conclusions(rep, t6, t7, f5d, scores) -> list[str]:
    """The findings, every number computed from this reproduction."""
    lines = ["## Conclusions", ""]
    t6s = scores[scores["table"] == "Table 6"].set_index("reading")["mean_abs_rel_diff"]
    if "printed" in t6s and len(t6s) > 1:
        others = t6s.drop("printed")
        lines.append(
            f"1. **Thrust.** As printed, Table 6 is missed by {100 * t6s['printed']:.0f} % on "
            f"average (ranges of {t6[t6['reading'] == 'printed']['range_m'].min() / 1e3:.0f}"
            f"-{t6[t6['reading'] == 'printed']['range_m'].max() / 1e3:.0f} km against the "
            "paper's 12-28 km). With a tenth of the printed impulse (3 kN for 5 s, equally "
            "30 kN for 0.5 s) the mean difference falls to "
            f"{100 * others.min():.0f}-{100 * others.max():.0f} % over the variants; the "
            "paper's own flight times say the same without any model (above)."
        )
    for name, verdict in (
        ("thrust-3kN-half-width", "reading delta as the half-width"),
        ("thrust-3kN-drag", "adding drag"),
        ("thrust-3kN-isa", "the standard atmosphere instead of constant density"),
    ):
        if name in t6s and "thrust-3kN" in t6s:
            better = t6s[name] < t6s["thrust-3kN"]
            lines.append(
                f"   - {verdict}: {100 * t6s[name]:.0f} % against {100 * t6s['thrust-3kN']:.0f} "
                f"% on the same flights ({'closer' if better else 'further'})."
            )
    main = "thrust-3kN" if "thrust-3kN" in set(t6["reading"]) else None
    if main is not None:
        part = t6[t6["reading"] == main]
        wide = part.pivot_table(index="launch_angle_deg", columns="joint", values="range_m")
        if {"freeplay", "linear"} <= set(wide.columns):
            ratio = wide["freeplay"] / wide["linear"] - 1.0
            printed = {a: c["freeplay"][0] / c["linear"][0] - 1.0 for a, c in paper.TABLE6.items()}
            if len(ratio) > 1:
                lines.append(
                    f"2. **Freeplay and range (Table 6, {main}).** Freeplay / linear range - 1 "
                    f"runs from {100 * ratio.iloc[0]:+.0f} % at {ratio.index[0]:g} deg to "
                    f"{100 * ratio.iloc[-1]:+.0f} % at {ratio.index[-1]:g} deg; the paper's "
                    f"from {100 * printed[ratio.index[0]]:+.0f} % to "
                    f"{100 * printed.get(ratio.index[-1], float('nan')):+.0f} %."
                )
        d = f5d[f5d["reading"] == main].set_index("comparison")["ours"] if not f5d.empty else {}
        if len(d):
            spread = d.get("spread over mode counts (max-min)/elastic")
            rigid = d.get("rigid vs elastic (both freeplay)")
            linear = d.get("linear vs freeplay (both elastic)")
            smaller = [
                name
                for name, ours, quoted in (
                    ("rigid", rigid, paper.FIG5_RIGID_VS_ELASTIC),
                    ("linear", linear, paper.FIG5_LINEAR_VS_FREEPLAY),
                )
                if ours is not None and abs(ours) < quoted
            ]
            lines.append(
                "3. **Fig. 5.** "
                + (
                    ""
                    if spread is None
                    else f"Under {main} the mode count changes the range by "
                    f"{100 * spread:.2f} % (the paper: negligible). "
                )
                + f"Rigid against elastic {_pct(rigid)} (paper about "
                f"{100 * paper.FIG5_RIGID_VS_ELASTIC:.0f} %), linear against "
                f"freeplay {_pct(linear)} (paper {100 * paper.FIG5_LINEAR_VS_FREEPLAY:.1f} %): "
                + (
                    "both smaller than the paper's."
                    if len(smaller) == 2
                    else "not both smaller than the paper's."
                )
            )
    if not t7.empty:
        fam = rep.table7_families()
        ballistic = paper_self_consistency()["height_over_g_t2_8"]
        lines.append(
            "4. **Table 7.** The flight falls into two families set by the limit the joint "
            "rides after burn-out, as the paper says. "
            + " ".join(
                f"{r['reading']}: inside the dead band the limit "
                + (
                    "follows the sign of the initial angle"
                    if r["follows_sign"]
                    else "does not follow the sign of the initial angle"
                )
                + f" (negative: {r['inside_negative'] or '-'}, positive: "
                f"{r['inside_positive'] or '-'}); starts pressed against a stop: "
                f"{r['pressed_against_a_stop'] or '-'}."
                for _, r in rep.sign_rule().iterrows()
            )
            + " The paper's switch lies between -0.4 and -0.2 deg. Mean range of the shorter "
            "/ longer family: "
            + "; ".join(
                f"{src} {r['range_m'] / 1e3:.1f} km ({r['family']}) / "
                f"{q['range_m'] / 1e3:.1f} km ({q['family']})"
                for src in fam["source"].unique()
                if len(part := fam[fam["source"] == src].sort_values("range_m")) == 2
                for r, q in [(part.iloc[0], part.iloc[1])]
            )
            + ". "
            + _family_shape(fam, ballistic)
        )
        coast = t7[["coast_upper_fraction", "coast_lower_fraction"]].max(axis=1)
        for reading, part in t7.assign(on_limit=coast).groupby("reading", sort=False):
            lines.append(
                f"   - {reading}: after burn-out the joint spends "
                f"{100 * part['on_limit'].min():.1f}-{100 * part['on_limit'].max():.1f} % "
                "of the time on its limit (the rest crossing the dead band)."
            )
    lines += [
        "5. **Divergence (Table 5)** agrees by construction at two modes; its convergence "
        "with the mode count is the model's own.",
        "",
        "What is not reproduced is stated above with its cause where the model shows one; "
        "nothing here was tuned to a printed number.",
        "",
    ]
    return lines


def _family_shape(fam: pd.DataFrame, ballistic: pd.Series) -> str:
    """Compare the shape of the Table 7 families: how far from ballistic, how far apart."""
    speeds = [PAPER_SPEED + velocity_gain(force) for force in (30_000.0, 3_000.0)]
    q_ratio = (speeds[0] / speeds[1]) ** 2
    parts = []
    for src in fam["source"].unique():
        part = fam[fam["source"] == src].sort_values("range_m")
        if len(part) != 2:
            continue
        ratio = part["range_m"].iloc[1] / part["range_m"].iloc[0]
        shape = " / ".join(f"{v:.2f}" for v in part["height_over_g_t2_8"])
        parts.append(
            f"{src}: apogee / (g t^2/8) {shape} (shorter / longer), ranges {ratio:.2f} apart"
        )
    return (
        "A family's shape says how strongly the aerodynamics bend its path: "
        + "; ".join(parts)
        + f". The paper's Table 6 is ballistic ({ballistic.min():.2f}-{ballistic.max():.2f}); "
        "its Table 7 is not. Compare the readings above: the one that reproduces Table 6 "
        "(3 kN) gives Table 7 families near ballistic and close together; the paper's Table 7 "
        "shape is that of strong lift, which our model reaches with the printed thrust "
        f"(about {q_ratio:.0f} times the dynamic pressure after the burn), at ten times the "
        "scale. We do not change the lift distribution (pinned by the divergence speed) to "
        "make one reading give both tables."
    )


def _table5_section(rep, t5, figures) -> list[str]:
    ours = rep.divergence_by_modes.get(rep.plan.n_modes)
    paper_speed = paper.DIVERGENCE_SPEED["paper (present work)"]
    haddadpour = paper.DIVERGENCE_SPEED["Haddadpour (ref. 7)"]
    lines = [
        "## Table 5 and Fig. 3: divergence speed, frequencies and damping",
        "",
        markdown_table(_table5_shown(t5), TABLE5_COLUMNS),
        "",
        f"At {rep.plan.n_modes} modes the agreement with the paper's {paper_speed:.0f} m/s is by "
        "construction: it is the one number the reconstructed lift distribution is scaled "
        "to. The independent content is the rest of the table: how the divergence speed "
        f"converges with the mode count, and the {100 * (1 - paper_speed / haddadpour):.1f} % gap "
        f"to Haddadpour's {haddadpour:.0f} m/s, which "
        "the paper also reports. The flutter search found "
        + (
            "no flutter"
            if rep.stability.first("flutter") is None
            else f"flutter at {rep.stability.first('flutter').speed:.0f} m/s"
        )
        + f" up to {rep.plan.stability_speeds[-1]:.0f} m/s"
        + ("" if ours is None else f"; divergence at {ours:.2f} m/s")
        + ".",
        "",
    ]
    lines += [f"![{p}]({p})" for p in figures["fig3"]]
    lines.append("")
    return lines


def _fig5_section(f5, f5d, figures) -> list[str]:
    lines = [
        "## Fig. 5: mode count, rigid sections, linear spring",
        "",
        f"45 deg, 400 m/s, delta = {PAPER_FREEPLAY_DEG} deg; 'rigid' has no bending modes "
        "(with the freeplay joint), 'linear' is elastic with delta = 0.",
        "",
        markdown_table(f5, FIG5_COLUMNS),
        "",
        "The paper's two quoted range differences beside ours (ours signed, the paper gives "
        "magnitudes only):",
        "",
        markdown_table(f5d, FIG5_DIFFERENCE_COLUMNS),
        "",
    ]
    for name, fig in figures["fig5"].items():
        lines += [f"![Fig. 5 {name}]({fig})", ""]
    return lines


def _table6_section(t6, figures) -> list[str]:
    lines = ["## Table 6: launch angle, freeplay (delta = 2 deg) against the linear spring", ""]
    if t6.empty:
        return lines + ["_(not run)_", ""]
    lines += [markdown_table(t6[list(TABLE6_COLUMNS)], TABLE6_COLUMNS), ""]
    gain = []
    for reading, part in t6.groupby("reading", sort=False):
        wide = part.pivot_table(index="launch_angle_deg", columns="joint", values="range_m")
        if {"freeplay", "linear"} <= set(wide.columns):
            ratio = wide["freeplay"] / wide["linear"] - 1.0
            gain.append(
                {
                    "reading": reading,
                    **{f"{a:g} deg": r for a, r in ratio.items()},
                }
            )
    printed = {
        "reading": "paper",
        **{f"{a:g} deg": c["freeplay"][0] / c["linear"][0] - 1.0 for a, c in paper.TABLE6.items()},
    }
    angles = list(dict.fromkeys(k for row in (printed, *gain) for k in row if k != "reading"))
    lines += [
        "Range with freeplay relative to the linear spring (freeplay / linear - 1), the "
        "paper's central Table 6 finding:",
        "",
        markdown_table(
            pd.DataFrame([printed, *gain]), {"reading": TEXT} | dict.fromkeys(angles, REL_DIFF)
        ),
        "",
    ]
    for joint, fig in figures["table6"].items():
        lines += [f"![Table 6 {joint}]({fig})", ""]
    return lines


def _damping_section(rep) -> list[str]:
    """The contact-damping study: does the rattle survive a fitting's contact loss?"""
    study = rep.damping()
    plan = rep.plan
    lines = [
        "## Contact damping: does the rattle survive? (not in the paper)",
        "",
        f"The '{plan.damping_reading.label}' Table 6 flights (freeplay joint) and Table 7 "
        "flights again, with the stops' contacts losing energy: a coefficient of restitution "
        f"{', '.join(f'{e:g}' for e in plan.restitutions)} (a dashpot on the stops, "
        "docs/model.md section 4) beside the paper's elastic stops (restitution 1). "
        "coast_* are the mean seconds after burn-out on each stop and in the dead band; "
        "ends_* count the flights by the limit ridden longest after burn-out; "
        "limit_as_elastic counts those that ride the limit they ride with elastic stops.",
        "",
    ]
    if study.empty:
        return lines + ["_(not run)_", ""]
    lines += [markdown_table(study, DAMPING_COLUMNS), ""]
    elastic = study[study["restitution"] == 1.0]
    damped = study[study["restitution"] < 1.0]
    if not elastic.empty and not damped.empty:
        lines += [
            "What it says about the paper's Fig. 6 remark that 'the energy of the system "
            "would gradually dampen': with elastic stops the joint is in its dead band for "
            f"{elastic['coast_slack_mean_s'].min():.3g} .. "
            f"{elastic['coast_slack_mean_s'].max():.3g} s of the coast on average (only the "
            "air damps the rattle); with the damped stops "
            f"{damped['coast_slack_mean_s'].min():.3g} .. "
            f"{damped['coast_slack_mean_s'].max():.3g} s, with at most "
            f"{int(damped['switches_max'].max())} switches in a flight against "
            f"{int(elastic['switches_max'].max())}. The range still follows the limit "
            f"ridden ({_families(rep.damping_flights())}); "
            f"{int(damped['limit_as_elastic'].sum())} of {int(damped['flights'].sum())} "
            "damped flights ride the limit they ride with elastic stops.",
            "",
        ]
    return lines


def _families(flights: pd.DataFrame) -> str:
    """The damped flights' range per table and limit ridden, e.g. 'table7 lower 29.1-29.4 km'."""
    damped = flights[flights["restitution"] < 1.0]
    parts = []
    for (table, limit), part in damped.groupby(["table", "coast_limit"], sort=True):
        lo, hi = part["range_m"].min() / 1e3, part["range_m"].max() / 1e3
        parts.append(f"{table} {limit}: {lo:.2f}-{hi:.2f} km")
    return "; ".join(parts)


def _table7_section(rep, t7, figures) -> list[str]:
    lines = [
        "## Table 7: initial joint angle, 45 deg launch, delta = 1 deg",
        "",
        "coast_limit is the joint limit ridden longest after burn-out (time fractions beside "
        "it, exact from the located contact events); final_joint_region is the region at "
        "impact.",
        "",
    ]
    if t7.empty:
        return lines + ["_(not run)_", ""]
    lines += [markdown_table(t7[list(TABLE7_COLUMNS)], TABLE7_COLUMNS), ""]
    lines += [
        "The paper's Table 7 falls into two families: a short flight (about 17.6 km, "
        "37 s) for initial angles -1.0 .. -0.4 deg and a long one (about 31 km, 128 s) for "
        "-0.2 .. 1.0 deg, which it attributes to the limit the joint ends on.",
        "",
    ]
    families = rep.table7_families()
    lines += [
        "Grouped by the limit ridden after burn-out (ours) and by the paper's two families "
        "(means; the last column is the ballistic check of the first section):",
        "",
        markdown_table(families, FAMILY_COLUMNS),
        "",
    ]
    for name, fig in figures["fig6"].items():
        lines += [f"![Fig. 6 {name}]({fig})", ""]
    return lines
