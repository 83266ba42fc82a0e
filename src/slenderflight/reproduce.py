"""Reproduce the paper: its flights and stability results as data, next to its printed numbers.

The pipeline is ``Plan -> jobs -> a study (slenderflight.study) -> Reproduction -> tables``;
the report that sets the tables out is written by :mod:`slenderflight.report`.

*Readings.* The paper's stated inputs may not be what produced its tables. A
:class:`Reading` is one interpretation of them, applied to the built-in paper case; the paper
as printed is always one of them, and each alternative is run and reported under its own
label, never silently substituted. No reading changes a hidden parameter: the lift
distribution, its calibration and the structure are those of the built-in case throughout.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Hashable
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from slenderflight import paper_results as paper
from slenderflight.assembly import assemble
from slenderflight.case import Case
from slenderflight.paper_case import (
    AFT_MASS_PER_LENGTH,
    FORWARD_MASS_PER_LENGTH,
    GRAVITY,
    SECTION_LENGTH,
    paper_case,
)
from slenderflight.stability import StabilityResult, divergence_by_modes, stability
from slenderflight.study.spec import Axis, Outputs, Study, StudySpec
from slenderflight.study.store import SUMMARY_COLUMNS
from slenderflight.sweep import FlightJob, FlightRecord, default_workers

PAPER_FREEPLAY_DEG = 0.2  # Sec. 3.1, Fig. 5
PAPER_SPEED = 400.0  # m/s
PAPER_LAUNCH_DEG = 45.0


@dataclass(frozen=True)
class Reading:
    """One interpretation of the paper's flight inputs.

    ``freeplay_factor`` converts the paper's ``delta`` to our total dead-band width: 1 reads
    ``delta`` as the whole dead band (``+-delta/2``, Fig. 4 as drawn), 2 as its half-width.
    """

    name: str
    label: str
    description: str
    thrust_force: float
    freeplay_factor: float = 1.0
    atmosphere: str = "constant"
    drag_coefficient: float = 0.0

    def case(
        self,
        *,
        n_modes: int,
        freeplay_deg: float,
        launch_angle_deg: float = PAPER_LAUNCH_DEG,
        joint_angle_deg: float = 0.0,
        sample_rate: float,
        max_time: float,
    ) -> Case:
        """The paper case under this reading (``freeplay_deg`` is the paper's delta)."""
        return paper_case(n_modes).with_changes(
            **{
                "name": f"paper-{self.name}",
                "thrust.force": self.thrust_force,
                "joint.freeplay_total_deg": self.freeplay_factor * freeplay_deg,
                "initial.launch_angle_deg": launch_angle_deg,
                "initial.joint_angle_deg": joint_angle_deg,
                "solver.sample_rate": sample_rate,
                "solver.max_time": max_time,
                "aerodynamics.atmosphere": self.atmosphere,
                "aerodynamics.drag_coefficient": self.drag_coefficient,
            }
        )


PRINTED = Reading(
    "printed",
    "as printed",
    "30 kN thrust for 5 s on 100 kg, no drag, constant sea-level density, delta = the "
    "whole dead-band width",
    30_000.0,
)
THRUST_3KN = Reading(
    "thrust-3kN",
    "3 kN thrust",
    "as printed but 3 kN for 5 s: a total impulse of 15 kN s (30 kN for 0.5 s is the same "
    "impulse), the one the paper's own Table 6 implies",
    3_000.0,
)
THRUST_3KN_HALF_WIDTH = Reading(
    "thrust-3kN-half-width",
    "3 kN, delta = half-width",
    "as '3 kN thrust' with the paper's delta read as the dead band's half-width (+-delta)",
    3_000.0,
    2.0,
)
THRUST_3KN_ISA = Reading(
    "thrust-3kN-isa",
    "3 kN, ISA density",
    "as '3 kN thrust' with the density of the standard atmosphere at the joint's altitude "
    "instead of the constant sea-level value",
    3_000.0,
    atmosphere="isa",
)
THRUST_3KN_DRAG = Reading(
    "thrust-3kN-drag",
    "3 kN, drag C_D0 = 0.3",
    "as '3 kN thrust' with a zero-lift drag coefficient of 0.3 on the reference area (the "
    "paper models no drag; a typical value for a finned slender body)",
    3_000.0,
    drag_coefficient=0.3,
)


@dataclass(frozen=True)
class Plan:
    """What to run. :meth:`full` is the paper's whole set; tests use a reduced plan."""

    readings: tuple[Reading, ...] = (PRINTED, THRUST_3KN)
    #: readings run for Table 6 only, at ``convention_angles_deg``: one input changed each
    convention_readings: tuple[Reading, ...] = (
        THRUST_3KN_HALF_WIDTH,
        THRUST_3KN_ISA,
        THRUST_3KN_DRAG,
    )
    launch_angles_deg: tuple[float, ...] = tuple(sorted(paper.TABLE6))
    convention_angles_deg: tuple[float, ...] = (10.0, 30.0, 50.0)
    joint_angles_deg: tuple[float, ...] = tuple(sorted(paper.TABLE7))
    fig5_modes: tuple[int, ...] = (1, 2, 3)
    n_modes: int = 2
    sample_rate: float = 10.0
    phase_sample_rate: float = 2000.0
    max_time: float = 600.0
    stability_speeds: tuple[float, ...] = tuple(np.arange(0.0, 4000.0 + 1.0, 10.0))
    divergence_modes: tuple[int, ...] = (0, 1, 2, 3, 4)
    #: the contact-damping study: the '3 kN thrust' Table 6 (freeplay) and Table 7 flights
    #: again with these coefficients of restitution, beside the elastic stops (e = 1)
    restitutions: tuple[float, ...] = (0.9, 0.7, 0.5)
    damping_reading: Reading = THRUST_3KN

    @classmethod
    def full(cls) -> Plan:
        """Every table and figure of the paper, under every reading."""
        return cls()

    def jobs(self) -> list[FlightJob]:
        """The flights of this plan, the most expensive first (better load balance)."""
        common = {"sample_rate": self.sample_rate, "max_time": self.max_time}
        jobs = []
        for r in self.readings:
            for m in self.fig5_modes:
                label = modes_label(m)
                case = r.case(n_modes=m, freeplay_deg=PAPER_FREEPLAY_DEG, **common)
                jobs.append(FlightJob(("fig5", r.name, label), case, history=True))
            jobs.append(
                FlightJob(
                    ("fig5", r.name, "rigid"),
                    r.case(n_modes=0, freeplay_deg=PAPER_FREEPLAY_DEG, **common),
                    history=True,
                )
            )
            jobs.append(
                FlightJob(
                    ("fig5", r.name, "linear"),
                    r.case(n_modes=self.n_modes, freeplay_deg=0.0, **common),
                    history=True,
                )
            )
            jobs += self._table6_jobs(r, self.launch_angles_deg, common)
            for ja in self.joint_angles_deg:
                phase = math.isclose(ja, paper.FIG6_JOINT_ANGLE_DEG)
                case = r.case(
                    n_modes=self.n_modes,
                    freeplay_deg=paper.TABLE7_FREEPLAY_DEG,
                    launch_angle_deg=paper.TABLE7_LAUNCH_DEG,
                    joint_angle_deg=ja,
                    sample_rate=self.phase_sample_rate if phase else self.sample_rate,
                    max_time=self.max_time,
                )
                jobs.append(FlightJob(("table7", r.name, ja), case, history=phase))
        for r in self.convention_readings:
            jobs += self._table6_jobs(r, self.convention_angles_deg, common)
        jobs += self.damping_jobs()
        return sorted(jobs, key=_expected_cost, reverse=True)

    def damping_jobs(self) -> list[FlightJob]:
        """The contact-damping study: keys ``("damping", table, restitution, angle)``; the
        elastic stops' flights are the reading's own Table 6 and Table 7 entries."""
        r = self.damping_reading
        common = {"sample_rate": self.sample_rate, "max_time": self.max_time}
        jobs = []
        for e in self.restitutions:
            for angle in self.launch_angles_deg:
                case = r.case(
                    n_modes=self.n_modes,
                    freeplay_deg=paper.TABLE6_FREEPLAY_DEG,
                    launch_angle_deg=angle,
                    **common,
                ).with_changes(**{"joint.restitution": e})
                jobs.append(FlightJob(("damping", "table6", e, angle), case))
            for ja in self.joint_angles_deg:
                case = r.case(
                    n_modes=self.n_modes,
                    freeplay_deg=paper.TABLE7_FREEPLAY_DEG,
                    launch_angle_deg=paper.TABLE7_LAUNCH_DEG,
                    joint_angle_deg=ja,
                    **common,
                ).with_changes(**{"joint.restitution": e})
                jobs.append(FlightJob(("damping", "table7", e, ja), case))
        return jobs

    def _table6_jobs(self, reading: Reading, angles, common: dict) -> list[FlightJob]:
        """Table 6 under ``reading``: freeplay and linear spring at each launch angle."""
        return [
            FlightJob(
                ("table6", reading.name, joint, angle),
                reading.case(
                    n_modes=self.n_modes, freeplay_deg=width, launch_angle_deg=angle, **common
                ),
            )
            for angle in angles
            for joint, width in (("freeplay", paper.TABLE6_FREEPLAY_DEG), ("linear", 0.0))
        ]

    @property
    def all_readings(self) -> tuple[Reading, ...]:
        """Every reading of the plan, the full ones first."""
        return self.readings + self.convention_readings


def modes_label(n_modes: int) -> str:
    """'1 mode', '2 modes': the Fig. 5 row names of the elastic flights."""
    return f"{n_modes} mode" + ("" if n_modes == 1 else "s")


def _expected_cost(job: FlightJob) -> float:
    """A rough relative cost: the stiffest top mode grows with the mode count, and the
    printed thrust flies about three times longer."""
    modes = job.case.sections[0].n_modes
    return (1.0 + modes) ** 1.5 * (1.0 + job.case.thrust.force / 15_000.0)


@dataclass
class Reproduction:
    """Everything a reproduction computed; tables are built from it on demand."""

    plan: Plan
    records: dict
    stability: StabilityResult
    divergence_by_modes: dict[int, float | None]
    flight_wall_time: float
    stability_wall_time: float
    workers: int

    # ------------------------------------------------------------------ tables
    def table5(self) -> pd.DataFrame:
        """Divergence speed by modes per section, ours beside the paper's two values."""
        rows = []
        ref = paper.DIVERGENCE_SPEED["paper (present work)"]
        for n, speed in self.divergence_by_modes.items():
            rows.append(
                {
                    "source": f"slenderflight, {modes_label(n)} per section",
                    "divergence_speed_m_s": speed,
                    "relative_to_paper": None if speed is None else speed / ref - 1.0,
                }
            )
        for name, speed in paper.DIVERGENCE_SPEED.items():
            rows.append(
                {
                    "source": name,
                    "divergence_speed_m_s": speed,
                    "relative_to_paper": speed / ref - 1.0,
                }
            )
        return pd.DataFrame(rows)

    def fig5(self) -> pd.DataFrame:
        """Range, apogee and time of the Fig. 5 flights, and the paper's two range ratios."""
        rows = []
        for r in self.plan.readings:
            for key, rec in self._records("fig5", r.name):
                rows.append({"reading": r.name, "model": key[2], **_outcome(rec)})
        return pd.DataFrame(rows)

    def fig5_differences(self) -> pd.DataFrame:
        """The paper's Fig. 5 comparisons: rigid vs elastic, linear vs freeplay, modes."""
        rows = []
        elastic = modes_label(self.plan.n_modes)
        for r in self.plan.readings:
            rng = {key[2]: rec.summary["range_m"] for key, rec in self._records("fig5", r.name)}
            if elastic not in rng:
                continue
            base = rng[elastic]
            modes = [v for k, v in rng.items() if k.endswith(("mode", "modes"))]
            pairs = [
                ("rigid vs elastic (both freeplay)", "rigid", paper.FIG5_RIGID_VS_ELASTIC),
                ("linear vs freeplay (both elastic)", "linear", paper.FIG5_LINEAR_VS_FREEPLAY),
            ]
            for what, other, quoted in pairs:
                if other in rng:
                    rows.append(
                        {
                            "reading": r.name,
                            "comparison": what,
                            "ours": rng[other] / base - 1.0,
                            "paper_abs": quoted,
                        }
                    )
            if len(modes) > 1:
                rows.append(
                    {
                        "reading": r.name,
                        "comparison": "spread over mode counts (max-min)/elastic",
                        "ours": (max(modes) - min(modes)) / base,
                        "paper_abs": None,
                    }
                )
        return pd.DataFrame(rows)

    def table6(self) -> pd.DataFrame:
        """Table 6 rows: ours and the paper's range, height and time, relative differences."""
        rows = []
        for r in self.plan.all_readings:
            for key, rec in self._records("table6", r.name):
                joint, angle = key[2], key[3]
                printed = paper.TABLE6[angle][joint] if angle in paper.TABLE6 else (None,) * 3
                rows.append(
                    {
                        "reading": r.name,
                        "joint": joint,
                        "launch_angle_deg": angle,
                        **_outcome(rec),
                        **_paper_columns(rec, printed),
                    }
                )
        return pd.DataFrame(rows)

    def table7(self) -> pd.DataFrame:
        """Table 7 rows, with the joint limit ridden after burn-out."""
        rows = []
        for r in self.plan.readings:
            for key, rec in self._records("table7", r.name):
                ja = key[2]
                printed = paper.TABLE7.get(ja, (None,) * 4)
                coast = rec.coast_region_times
                coast_total = sum(coast.values()) or 1.0
                row = {
                    "reading": r.name,
                    "initial_joint_angle_deg": ja,
                    **_outcome(rec),
                    "final_pitch_deg": rec.summary["final_pitch_deg"],
                    "coast_limit": rec.coast_limit,
                    "coast_upper_fraction": coast["upper"] / coast_total,
                    "coast_lower_fraction": coast["lower"] / coast_total,
                    "final_joint_region": rec.summary["final_joint_region"],
                    **_paper_columns(rec, printed[:3]),
                    "paper_final_pitch_deg": printed[3],
                }
                rows.append(row)
        return pd.DataFrame(rows)

    def table7_families(self) -> pd.DataFrame:
        """Table 7 grouped by the limit ridden after burn-out: ours per reading, and the
        paper's two families (its short and long flights)."""
        rows = []
        t7 = self.table7()
        cols = ["range_m", "max_height_m", "flight_time_s"]
        for (reading, limit), part in t7.groupby(["reading", "coast_limit"], sort=False):
            angles = sorted(part["initial_joint_angle_deg"])
            rows.append(
                {
                    "source": reading,
                    "family": limit,
                    "initial_joint_angles_deg": " ".join(f"{a:+.1f}" for a in angles),
                    **part[cols].mean().to_dict(),
                }
            )
        for family, angles in (
            ("short", [a for a, v in paper.TABLE7.items() if v[0] < 25_000.0]),
            ("long", [a for a, v in paper.TABLE7.items() if v[0] >= 25_000.0]),
        ):
            values = np.array([paper.TABLE7[a][:3] for a in angles])
            rows.append(
                {
                    "source": "paper",
                    "family": family,
                    "initial_joint_angles_deg": " ".join(f"{a:+.1f}" for a in sorted(angles)),
                    **dict(zip(cols, values.mean(axis=0), strict=True)),
                }
            )
        frame = pd.DataFrame(rows)
        g = GRAVITY
        frame["height_over_g_t2_8"] = frame["max_height_m"] / (
            g * frame["flight_time_s"] ** 2 / 8.0
        )
        return frame

    def sign_rule(self) -> pd.DataFrame:
        """Per reading: the limits ridden after burn-out by starts inside the dead band with
        a negative and with a positive initial joint angle, and by starts pressed against a
        stop (``|angle| > delta/2``). 'follows_sign' when each inside group rides a single,
        different limit."""
        rows = []
        half = paper.TABLE7_FREEPLAY_DEG / 2.0
        for reading, part in self.table7().groupby("reading", sort=False):
            ja = part["initial_joint_angle_deg"]
            inside = part[(ja.abs() < half) & (ja != 0.0)]
            neg = set(inside[inside["initial_joint_angle_deg"] < 0]["coast_limit"])
            pos = set(inside[inside["initial_joint_angle_deg"] > 0]["coast_limit"])
            outside = part[ja.abs() > half]
            rows.append(
                {
                    "reading": reading,
                    "inside_negative": " ".join(sorted(neg)),
                    "inside_positive": " ".join(sorted(pos)),
                    "follows_sign": len(neg) == 1 and len(pos) == 1 and neg != pos,
                    "pressed_against_a_stop": ", ".join(
                        f"{a:+.1f}: {lim}"
                        for a, lim in zip(
                            outside["initial_joint_angle_deg"], outside["coast_limit"], strict=True
                        )
                    ),
                }
            )
        return pd.DataFrame(rows)

    def reading_scores(self) -> pd.DataFrame:
        """Mean |relative difference| to the paper over range, height and time, per table
        and reading: the evidence for which reading reproduces the paper. Table 6 is scored
        on the launch angles every reading ran, so the readings compare like for like."""
        rows = []
        t6 = self.table6()
        if not t6.empty:
            counts = t6.groupby("launch_angle_deg")["reading"].nunique()
            n_readings = t6["reading"].nunique()
            common = counts.index[counts == n_readings]
            t6 = t6[t6["launch_angle_deg"].isin(common)]
        for name, frame in (("Table 6", t6), ("Table 7", self.table7())):
            if frame.empty:
                continue
            cols = ["range_rel_diff", "max_height_rel_diff", "flight_time_rel_diff"]
            for reading, group in frame.groupby("reading", sort=False):
                values = group[cols].abs().to_numpy(dtype=float)
                rows.append(
                    {
                        "table": name,
                        "reading": reading,
                        "flights": len(group),
                        "mean_abs_rel_diff": float(np.nanmean(values)),
                    }
                )
        return pd.DataFrame(rows)

    def damping_flights(self) -> pd.DataFrame:
        """Every flight of the contact-damping study, the elastic stops (restitution 1)
        beside: switches, the time on each stop and in the dead band after burn-out, the
        limit ridden, range."""
        rows = []
        name = self.plan.damping_reading.name
        for key, rec in self.records.items():
            if key[0] == "damping":
                table, e, angle = key[1], key[2], key[3]
            elif key[:2] == ("table7", name):
                table, e, angle = "table7", 1.0, key[2]
            elif key[:3] == ("table6", name, "freeplay"):
                table, e, angle = "table6", 1.0, key[3]
            else:
                continue
            coast = rec.coast_region_times
            rows.append(
                {
                    "table": table,
                    "restitution": e,
                    "angle_deg": angle,
                    **_outcome(rec),
                    "coast_lower_s": coast["lower"],
                    "coast_slack_s": coast["slack"],
                    "coast_upper_s": coast["upper"],
                    "coast_limit": rec.coast_limit,
                    "final_joint_region": rec.summary["final_joint_region"],
                }
            )
        if not rows:
            return pd.DataFrame(rows)
        frame = pd.DataFrame(rows).sort_values(["table", "restitution", "angle_deg"])
        frame = frame.reset_index(drop=True)
        elastic = frame[frame["restitution"] == 1.0].set_index(["table", "angle_deg"])
        limit = elastic["coast_limit"]
        frame["limit_as_elastic"] = [
            limit.get((t, a)) == lim
            for t, a, lim in zip(
                frame["table"], frame["angle_deg"], frame["coast_limit"], strict=True
            )
        ]
        return frame

    def damping(self) -> pd.DataFrame:
        """The contact-damping study by table and restitution: switch counts, the mean time
        on each stop and in the dead band after burn-out, the flights ending on each limit,
        how many ride the limit they ride with elastic stops, and the range."""
        flights = self.damping_flights()
        rows = []
        if flights.empty:
            return pd.DataFrame(rows)
        for (table, e), part in flights.groupby(["table", "restitution"], sort=True):
            rows.append(
                {
                    "table": table,
                    "restitution": e,
                    "flights": len(part),
                    "switches_median": float(part["joint_switches"].median()),
                    "switches_max": int(part["joint_switches"].max()),
                    "coast_slack_mean_s": float(part["coast_slack_s"].mean()),
                    "coast_lower_mean_s": float(part["coast_lower_s"].mean()),
                    "coast_upper_mean_s": float(part["coast_upper_s"].mean()),
                    "ends_lower": int((part["coast_limit"] == "lower").sum()),
                    "ends_upper": int((part["coast_limit"] == "upper").sum()),
                    "limit_as_elastic": int(part["limit_as_elastic"].sum()),
                    "range_min_m": float(part["range_m"].min()),
                    "range_max_m": float(part["range_m"].max()),
                }
            )
        return pd.DataFrame(rows).sort_values(["table", "restitution"], ascending=[True, False])

    # ------------------------------------------------------------------ access
    def _records(self, experiment: str, reading: str) -> list[tuple[tuple, FlightRecord]]:
        return [
            (k, rec) for k, rec in self.records.items() if k[0] == experiment and k[1] == reading
        ]


def _outcome(rec: FlightRecord) -> dict:
    s = rec.summary
    return {
        "status": s["status"],
        "range_m": s["range_m"],
        "max_height_m": s["max_height_m"],
        "flight_time_s": s["flight_time_s"],
        "joint_switches": s["joint_switches"],
    }


def _paper_columns(rec: FlightRecord, printed) -> dict:
    names = ("range_m", "max_height_m", "flight_time_s")
    out = {}
    for name, value in zip(names, printed, strict=True):
        out[f"paper_{name}"] = value
    for name, value in zip(names, printed, strict=True):
        ours = rec.summary[name]
        out[f"{name.rsplit('_', 1)[0]}_rel_diff"] = None if value is None else ours / value - 1.0
    return out


def paper_self_consistency() -> pd.DataFrame:
    """What the paper's own linear-spring column of Table 6 implies, without our model.

    For a drag-free flight after a short burn, ``h = g t^2 / 8`` (apogee from flight time),
    and the speed after the burn is about ``sqrt((R/t)^2 + (g t / 2)^2)`` (mean horizontal
    speed and initial vertical speed). The velocity gain over the 400 m/s launch then says
    what impulse the paper's flights had; the printed 30 kN for 5 s on 100 kg would give
    about 1500 m/s less gravity losses.
    """
    g = GRAVITY
    rows = []
    for angle, cols in sorted(paper.TABLE6.items()):
        rng, height, t = cols["linear"]
        speed = math.hypot(rng / t, g * t / 2.0)
        rows.append(
            {
                "launch_angle_deg": angle,
                "height_over_g_t2_8": height / (g * t * t / 8.0),
                "implied_speed_after_burn_m_s": speed,
                "implied_velocity_gain_m_s": speed - PAPER_SPEED,
            }
        )
    return pd.DataFrame(rows)


def velocity_gain(thrust_force: float, burn_time: float = 5.0, launch_angle_deg: float = 45.0):
    """Velocity gain of a straight burn along the launch direction, with gravity loss [m/s]."""
    g = GRAVITY
    mass = (AFT_MASS_PER_LENGTH + FORWARD_MASS_PER_LENGTH) * SECTION_LENGTH  # 100 kg
    return (thrust_force / mass - g * math.sin(math.radians(launch_angle_deg))) * burn_time


def distinct_flights(jobs: list[FlightJob]) -> tuple[list[FlightJob], dict[Hashable, Hashable]]:
    """The jobs that fly distinct flights, and for every job's key the key of the job that
    flies its flight. Two jobs are the same flight when their cases differ only in the name
    and they keep the same history (e.g. a linear spring under two dead-band conventions)."""
    first: dict[tuple[str, bool], FlightJob] = {}
    flown_by = {}
    for job in jobs:
        identity = (json.dumps(job.case.model_dump(exclude={"name"}), sort_keys=True), job.history)
        flown_by[job.key] = first.setdefault(identity, job).key
    return list(first.values()), flown_by


def flights_study(flights: list[FlightJob], base: Case) -> Study:
    """The flights as one study on ``base``: one zip axis per case field that some flight
    changes (a flight's values are its case's), so flight ``i`` of the study is
    ``flights[i]``. The study keeps every flight's samples (the figures need them)."""
    base_flat = _flatten(base.model_dump(exclude={"name"}))
    flats = [_flatten(job.case.model_dump(exclude={"name"})) for job in flights]
    fields = sorted({k for flat in flats for k, v in flat.items() if base_flat.get(k) != v})
    axes = []
    for field in fields:
        values = [flat.get(field) for flat in flats]
        if not all(type(v) in (bool, int, float, str) for v in values):
            raise ValueError(f"the flights change {field}, which a study axis cannot hold")
        axes.append(Axis(field=field, values=values, mode="zip"))
    spec = StudySpec(
        name="reproduce",
        base="paper",
        base_modes=base.sections[0].n_modes,
        axes=axes,
        outputs=Outputs(samples=True),
    )
    return Study(spec, base, "(reproduce plan)")


def _flatten(data, prefix: str = "") -> dict:
    """A nested dump as {dotted path: leaf}; lists of scalars stay one leaf."""
    out = {}
    items = data.items() if isinstance(data, dict) else enumerate(data)
    for key, value in items:
        path = f"{prefix}{key}"
        if isinstance(value, dict) or (
            isinstance(value, list) and value and isinstance(value[0], dict)
        ):
            out.update(_flatten(value, path + "."))
        else:
            out[path] = value
    return out


def _record(row: dict, job: FlightJob) -> FlightRecord:
    """A study row as the :class:`FlightRecord` of ``job``."""

    def plain(value):
        if value is None or (isinstance(value, float) and math.isnan(value)):
            return None
        return value.item() if isinstance(value, np.generic) else value

    summary = {"case": job.case.name, "status": row["status"], "message": row["message"]}
    summary.update({k: plain(row[k]) for k in SUMMARY_COLUMNS})
    summary["rhs_evaluations"] = plain(row["rhs_evaluations"])
    summary["wall_time_s"] = float(row["wall_time_s"])
    history = None
    if job.history:
        history = {
            name: np.asarray(row[f"sample_{column}"], dtype=float)
            for name, column in (
                ("t", "t_s"),
                ("X", "x_m"),
                ("Y", "y_m"),
                ("theta1", "theta1_rad"),
                ("theta2", "theta2_rad"),
                ("joint_angle", "joint_angle_rad"),
                ("joint_rate", "joint_rate_rad_s"),
            )
        }
        history["region"] = np.asarray(row["sample_region"], dtype=np.int8)
    thrust = job.case.thrust
    return FlightRecord(
        key=job.key,
        summary=summary,
        region_times={k: float(row[f"time_{k}_s"]) for k in ("lower", "slack", "upper")},
        coast_region_times={
            k: float(row[f"coast_time_{k}_s"]) for k in ("lower", "slack", "upper")
        },
        burn_time=thrust.burn_time if thrust.force > 0 else 0.0,
        history=history,
    )


def run(
    plan: Plan | None = None,
    *,
    workers: int | None = None,
    executor: str = "threads",
    scheduler: str | None = None,
    dask_local: int | None = None,
    store: str | os.PathLike | None = None,
    resume: bool = False,
    progress: Callable[[int, int, int], None] | None = None,
    scheduler_timeout: float = 10.0,
) -> Reproduction:
    """Run the stability analysis and every flight of ``plan`` (default: the full set).

    The flights are a study (:func:`flights_study`) flown by
    :func:`slenderflight.study.study` on ``executor`` (or Dask: ``scheduler`` /
    ``dask_local``) into the study store ``store`` (default: a temporary directory,
    removed afterwards); ``resume`` continues the flights already in ``store``. A
    ``scheduler`` is checked first, within about ``scheduler_timeout`` seconds
    (:class:`~slenderflight.study.run.SchedulerError`, before the stability sweep).
    ``progress(done, failed, total)`` as flights finish. A flight that fails raises a
    ``RuntimeError`` naming its key (the store keeps what was flown)."""
    from slenderflight.study import study
    from slenderflight.study.run import check_scheduler

    if scheduler is not None:  # fail before the stability sweep, not minutes later
        check_scheduler(scheduler, scheduler_timeout)
    plan = Plan.full() if plan is None else plan
    start = time.perf_counter()
    speeds = np.asarray(plan.stability_speeds, float)
    model = assemble(paper_case(plan.n_modes))
    result = stability(model, speeds)
    divergence = {
        n: None if crit is None or crit.below_range else crit.speed
        for n, crit in divergence_by_modes(model.case, speeds, plan.divergence_modes).items()
    }
    stability_time = time.perf_counter() - start
    start = time.perf_counter()
    flights, flown_by = distinct_flights(plan.jobs())
    the_study = flights_study(flights, paper_case(plan.n_modes))
    workers = default_workers() if workers is None else workers
    workers = max(1, min(workers, default_workers(), len(flights)))
    directory = store
    if directory is None:
        directory = tempfile.mkdtemp(prefix="slenderflight-reproduce-")
    try:
        table = study(
            the_study,
            directory,
            workers=workers,
            executor=executor,
            scheduler=scheduler,
            dask_local=dask_local,
            resume=resume,
            progress=progress,
            scheduler_timeout=scheduler_timeout,
        ).table
    finally:
        if store is None:
            shutil.rmtree(directory, ignore_errors=True)
    flown = {}
    for row in table.to_dict("records"):
        job = flights[int(row["index"])]
        if row["status"] == "error":
            raise RuntimeError(f"flight {job.key!r} failed: {row['message']}")
        flown[job.key] = _record(row, job)
    return Reproduction(
        plan=plan,
        records={key: replace(flown[source], key=key) for key, source in flown_by.items()},
        stability=result,
        divergence_by_modes=divergence,
        flight_wall_time=time.perf_counter() - start,
        stability_wall_time=stability_time,
        workers=workers,
    )
