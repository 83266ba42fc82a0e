"""The report's tables: the paper's values exactly as the paper prints them, ours in fixed
notation, missing values as '-', whatever tabulate's version (0.9 .. 0.10) and defaults.

Reference: the paper's Tables 5-7 as printed (transcribed below from the paper's text:
Table 5 "Divergence Velocity (m/s)", Table 6 "Flight characteristics with different
initial angles", Table 7 "Flight characteristics for different angles between two
sections"), not the floats of ``paper_results``: a cell must read as the paper prints it.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pandas as pd
import pytest

from slenderflight import paper_results as paper
from slenderflight import report
from slenderflight.report import report_text, write_report
from slenderflight.reproduce import THRUST_3KN, Plan, Reproduction, run
from slenderflight.stability import CriticalSpeed, StabilityResult
from slenderflight.sweep import FlightRecord

# the paper's Table 5 (its divergence speeds)
PRINTED_TABLE5 = {"Haddadpour (ref. 7)": "2511", "paper (present work)": "2475"}

# the paper's Table 6: launch angle, then range, max height, time with the nonlinear spring
# (delta = 2 deg) and with the linear spring
PRINTED_TABLE6 = """
10.0	15277.9	567.7	25.7	11572.9	376.3	18.1
20.0	22172.7	2079.8	45.5	19102.5	1544.3	36.1
30.0	25602.1	4048.9	61.4	23292.2	3237.6	51.8
40.0	27198.7	6278.7	75.1	25472.1	5231.6	65.6
50.0	27511.9	8561.4	86.7	26251.1	7344.9	77.5
60.0	26943.8	10722.2	96.3	25047.3	11223.4	95.5
"""

# the paper's Table 7: initial joint angle, X_end, Y_max, t_end, Theta_end
PRINTED_TABLE7 = """
-1.0	17608	3023	37	-22
-0.8	17612	3022	37	-22
-0.6	17771	3089	38	-22
-0.4	17712	3062	37	-22
-0.2	31054	15193	127	-32
0.0	31013	15460	128	-32
0.2	31044	15343	127	-32
0.4	31040	15516	128	-32
0.6	31066	15518	128	-32
0.8	31076	15476	128	-32
1.0	31018	15546	128	-32
"""

E_NOTATION = re.compile(r"\d[eE][+-]?\d")
NAN = re.compile(r"\bnan\b", re.IGNORECASE)


def _rows(text: str) -> list[list[str]]:
    return [line.split() for line in text.strip().splitlines()]


def _tables(text: str, heading: str) -> list[list[dict[str, str]]]:
    """The Markdown tables of the report section whose heading starts with ``heading``:
    each a list of rows, a row a dict of header -> cell text (stripped)."""
    section = text.split(f"\n## {heading}", 1)[1].split("\n## ", 1)[0]
    tables, current = [], []
    for line in [*section.splitlines(), ""]:
        if line.startswith("|"):
            current.append([cell.strip() for cell in line.strip().strip("|").split("|")])
        elif current:
            header, _, *body = current
            tables.append([dict(zip(header, row, strict=True)) for row in body])
            current = []
    return tables


def _table_with(text: str, heading: str, column: str) -> list[dict[str, str]]:
    (table,) = [t for t in _tables(text, heading) if t and column in t[0]]
    return table


def _check_clean(text: str) -> None:
    """No 'nan' anywhere, no e-notation in any table line."""
    assert not NAN.search(text), NAN.search(text)
    for line in text.splitlines():
        if line.startswith("|"):
            assert not E_NOTATION.search(line), line


def _check_printed_values(text: str, angles6=None, angles7=None) -> int:
    """Every printed value of Tables 5-7 in its cell of the report (for the launch and
    joint angles the report holds); returns the number of cells checked."""
    checked = 0
    t5 = {row["source"]: row for row in _table_with(text, "Table 5", "divergence_speed_m_s")}
    for source, value in PRINTED_TABLE5.items():
        assert t5[source]["divergence_speed_m_s"] == value
        checked += 1
    t6 = _table_with(text, "Table 6", "paper_range_m")
    for angle, *values in _rows(PRINTED_TABLE6):
        if angles6 is not None and float(angle) not in angles6:
            continue
        for joint, printed in (("freeplay", values[:3]), ("linear", values[3:])):
            rows = [r for r in t6 if r["launch_angle_deg"] == angle and r["joint"] == joint]
            assert rows, (angle, joint)
            for row in rows:  # one per reading
                shown = [row[f"paper_{c}"] for c in ("range_m", "max_height_m", "flight_time_s")]
                assert shown == printed, (angle, joint)
                checked += 3
    t7 = _table_with(text, "Table 7", "paper_range_m")
    for angle, *printed in _rows(PRINTED_TABLE7):
        if angles7 is not None and float(angle) not in angles7:
            continue
        rows = [r for r in t7 if r["initial_joint_angle_deg"] == angle]
        assert rows, angle
        for row in rows:
            names = ("range_m", "max_height_m", "flight_time_s", "final_pitch_deg")
            assert [row[f"paper_{c}"] for c in names] == printed, angle
            checked += 4
    return checked


def _synthetic(plan: Plan) -> Reproduction:
    """A reproduction of every entry of ``plan`` without flying: records of plausible
    magnitudes (ranges near 27 km, as in the paper), one with a missing height."""
    rng = np.random.default_rng(20)
    records = {}
    for k, job in enumerate(plan.jobs()):
        last = job.key[-1]
        upper = 1.0 if isinstance(last, float) and last < -0.2 else 30.0
        records[job.key] = FlightRecord(
            key=job.key,
            summary={
                "status": "landed",
                "range_m": 27198.74 + 3000.0 * rng.random(),
                "max_height_m": math.nan if k == 0 else 15000.0 * rng.random(),
                "flight_time_s": 130.0 * rng.random(),
                "joint_switches": int(rng.integers(0, 400)),
                "final_pitch_deg": -32.25,
                "final_joint_region": "upper",
            },
            region_times={"lower": 1.0, "slack": 2.0, "upper": 3.0},
            coast_region_times={"lower": 31.0 - upper, "slack": 2.0, "upper": upper},
            burn_time=5.0,
        )
    return Reproduction(
        plan=plan,
        records=records,
        stability=StabilityResult(sweep=None, critical=(CriticalSpeed("divergence", 2475.0, 0.0),)),
        divergence_by_modes={0: None, 1: 2598.38, 2: 2475.0034, 3: 2460.1, 4: 2459.9},
        flight_wall_time=100.0,
        stability_wall_time=2.0,
        workers=2,
    )


def test_the_full_report_shows_every_printed_value_of_tables_5_to_7():
    """Every entry of the full plan (without flying it): each of the paper's 2 + 36 + 44
    printed values of Tables 5-7 reads in its cell as the paper prints it, in every
    reading's rows (Table 6: two readings at six angles, three at 10, 30 and 50 deg;
    Table 7: two readings), a missing value as '-', and no table has 'nan' or e-notation."""
    text = report_text(_synthetic(Plan.full()))
    assert _check_printed_values(text) == 2 + (2 * 36 + 3 * 18) + 2 * 44
    _check_clean(text)
    t5 = {row["source"]: row for row in _table_with(text, "Table 5", "divergence_speed_m_s")}
    assert t5["slenderflight, 0 modes per section"]["divergence_speed_m_s"] == "-"
    assert t5["slenderflight, 2 modes per section"]["divergence_speed_m_s"] == "2475.00"
    assert t5["Haddadpour (ref. 7)"]["relative_to_paper"] == "+0.0145"  # 2511 / 2475 - 1
    # ours in fixed notation: a range near 27 km to 0.1 m, never 2.72e+04
    t6 = _table_with(text, "Table 6", "paper_range_m")
    assert all(re.fullmatch(r"[23]\d{4}\.\d", row["range_m"]) for row in t6)
    assert "-" in {row["max_height_m"] for row in t6} | {
        row["max_height_m"] for row in _table_with(text, "Fig. 5", "model")
    } | {row["max_height_m"] for row in _table_with(text, "Table 7", "paper_range_m")}
    quoted = {r["comparison"]: r["paper_abs"] for r in _table_with(text, "Fig. 5", "paper_abs")}
    assert quoted["rigid vs elastic (both freeplay)"] == "0.02"
    assert quoted["linear vs freeplay (both elastic)"] == "0.055"
    assert quoted["spread over mode counts (max-min)/elastic"] == "-"


@pytest.fixture(scope="module")
def real_report(tmp_path_factory):
    """A real, tiny reproduction (one reading, Table 6 at 40 deg, Table 7 at -0.8 deg,
    2 s flights, one mode): seconds, and the report written by ``write_report``."""
    plan = Plan(
        readings=(THRUST_3KN,),
        convention_readings=(),
        launch_angles_deg=(40.0,),
        convention_angles_deg=(),
        joint_angles_deg=(paper.FIG6_JOINT_ANGLE_DEG,),
        fig5_modes=(1,),
        n_modes=1,
        max_time=2.0,
        phase_sample_rate=200.0,
        stability_speeds=tuple(float(u) for u in range(0, 3001, 100)),
        divergence_modes=(0, 1),
        restitutions=(),
    )
    rep = run(plan, workers=1)
    return write_report(rep, tmp_path_factory.mktemp("report-format")).read_text()


def test_a_real_report_shows_the_printed_values_it_compares_with(real_report):
    """The report of a real reproduction: Table 5's two printed speeds, Table 6 at 40 deg
    (the issue's 27198.7, once printed 2.72e+04) and Table 7 at -0.8 deg as printed; no
    'nan', no e-notation."""
    assert _check_printed_values(real_report, angles6={40.0}, angles7={-0.8}) == 2 + 6 + 4
    _check_clean(real_report)


def test_a_table_is_the_same_text_under_any_tabulate():
    """Reference: the table written out by hand. Each column is formatted by its own spec
    and tabulate only lays out strings, so the text does not depend on tabulate's number
    parsing or float format (tabulate 0.10 writes 27198.7 with '.4g' as 2.72e+04 and a
    missing value as nan)."""
    frame = pd.DataFrame(
        {
            "reading": ["printed", "3 kN | half"],
            "range_m": [1_234_567.891, math.nan],
            "paper_range_m": [27198.7, None],
            "range_rel_diff": [0.000049, -0.5],
            "joint_switches": [12, 3],
        }
    )
    columns = {
        "reading": report.TEXT,
        "range_m": report.METRES,
        "paper_range_m": report.paper_value("Table 6"),
        "range_rel_diff": report.REL_DIFF,
        "joint_switches": report.INTEGER,
    }
    assert report.markdown_table(frame, columns).splitlines() == [
        "| reading      |   range_m |   paper_range_m |   range_rel_diff |   joint_switches |",
        "|:-------------|----------:|----------------:|-----------------:|-----------------:|",
        "| printed      | 1234567.9 |         27198.7 |          +0.0000 |               12 |",
        "| 3 kN \\| half |         - |               - |          -0.5000 |                3 |",
    ]


def test_a_column_without_a_format_is_refused():
    """Every column of a table needs its own format: a new column does not fall back to
    tabulate's defaults silently."""
    frame = pd.DataFrame({"reading": ["printed"], "range_m": [27198.7]})
    with pytest.raises(ValueError, match="range_m"):
        report.markdown_table(frame, {"reading": report.TEXT})
