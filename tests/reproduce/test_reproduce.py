"""`slenderflight reproduce`: the plan, the paper's data, the report, reduced to CI size.

The full reproduction (74 flights, about 20 minutes on 2 cores) is run by the command; these
tests run a reduced plan end to end and check the bookkeeping against hand computations.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from slenderflight import paper_results as paper
from slenderflight.report import write_report
from slenderflight.reproduce import (
    PRINTED,
    THRUST_3KN,
    THRUST_3KN_DRAG,
    THRUST_3KN_HALF_WIDTH,
    THRUST_3KN_ISA,
    Plan,
    distinct_flights,
    paper_self_consistency,
    run,
    velocity_gain,
)
from slenderflight.sweep import fly


def test_paper_tables_imply_a_tenth_of_the_printed_impulse():
    """From the paper's own linear-spring column of Table 6 (no model): apogee = g t^2/8
    within 7 % (ballistic after the burn), and a velocity gain of
    100-250 m/s, against 1465 m/s for the printed 30 kN x 5 s on 100 kg at 45 deg
    (hand: 300 - 9.80665 sin 45 deg = 293.07 m/s^2 for 5 s) and 115 m/s for 3 kN."""
    frame = paper_self_consistency()
    assert list(frame["launch_angle_deg"]) == [10.0, 20.0, 30.0, 40.0, 50.0, 60.0]
    assert frame["height_over_g_t2_8"].between(0.93, 1.01).all()
    assert frame["implied_velocity_gain_m_s"].between(100.0, 250.0).all()
    assert velocity_gain(30_000.0) == pytest.approx(5 * (300.0 - 9.80665 * math.sqrt(0.5)))
    assert velocity_gain(3_000.0) == pytest.approx(5 * (30.0 - 9.80665 * math.sqrt(0.5)))


def test_full_plan_covers_every_table_entry_once():
    plan = Plan.full()
    jobs = plan.jobs()
    keys = [j.key for j in jobs]
    # the readings' Fig. 5, Table 6 and 7 entries, the conventions' Table 6 ones, and the
    # damping study's Table 6 (freeplay) and Table 7 flights at three restitutions
    assert len(keys) == len(set(keys)) == 2 * (5 + 12 + 11) + 3 * 2 * 3 + 3 * (6 + 11)
    for e in plan.restitutions:
        for angle in paper.TABLE6:
            assert ("damping", "table6", e, angle) in keys
        for ja in paper.TABLE7:
            assert ("damping", "table7", e, ja) in keys
    for reading in (PRINTED, THRUST_3KN):
        for angle in paper.TABLE6:
            for joint in ("freeplay", "linear"):
                assert ("table6", reading.name, joint, angle) in keys
        for ja in paper.TABLE7:
            assert ("table7", reading.name, ja) in keys
        for label in ("1 mode", "2 modes", "3 modes", "rigid", "linear"):
            assert ("fig5", reading.name, label) in keys
    by_key = {j.key: j for j in jobs}
    damped = by_key[("damping", "table7", 0.7, -0.8)].case
    elastic = by_key[("table7", THRUST_3KN.name, -0.8)].case
    assert damped.joint.restitution == 0.7
    assert damped.with_changes(
        **{"joint.restitution": 1.0, "name": elastic.name}
    ) == elastic.with_changes(**{"solver.sample_rate": damped.solver.sample_rate})
    # each reading changes exactly what it says, on the built-in case
    free = by_key[("table6", THRUST_3KN_HALF_WIDTH.name, "freeplay", 30.0)].case
    assert free.joint.freeplay_total_deg == 4.0 and free.thrust.force == 3000.0
    assert by_key[("table6", THRUST_3KN_ISA.name, "linear", 10.0)].case.aerodynamics.atmosphere == (
        "isa"
    )
    drag = by_key[("table6", THRUST_3KN_DRAG.name, "freeplay", 50.0)].case
    assert drag.aerodynamics.drag_coefficient == 0.3 and drag.joint.freeplay_total_deg == 2.0
    printed = by_key[("table7", PRINTED.name, -0.8)]
    assert printed.history and printed.case.solver.sample_rate == plan.phase_sample_rate
    assert printed.case.thrust.force == 30_000.0 and printed.case.joint.freeplay_total_deg == 1.0
    assert math.isclose(printed.case.initial.joint_angle_deg, -0.8)
    rigid = by_key[("fig5", PRINTED.name, "rigid")].case
    assert [s.n_modes for s in rigid.sections] == [0, 0]
    assert by_key[("fig5", PRINTED.name, "linear")].case.joint.freeplay_total_deg == 0.0


@pytest.fixture(scope="module")
def reduced(tmp_path_factory):
    """A reduced plan: one launch angle, two joint angles, short flights, one mode."""
    plan = Plan(
        readings=(THRUST_3KN,),
        convention_readings=(THRUST_3KN_HALF_WIDTH,),
        launch_angles_deg=(10.0,),
        convention_angles_deg=(10.0,),
        joint_angles_deg=(-0.8, 0.8),
        fig5_modes=(1,),
        n_modes=1,
        max_time=6.0,
        phase_sample_rate=500.0,
        stability_speeds=tuple(float(u) for u in range(0, 3001, 100)),
        divergence_modes=(0, 1),
        restitutions=(0.7,),
    )
    store = tmp_path_factory.mktemp("reproduce-store") / "flights"
    rep = run(plan, workers=2, store=store)
    out = tmp_path_factory.mktemp("reproduce")
    return rep, write_report(rep, out), out, store


def test_reduced_report_has_every_section_and_data(reduced):
    rep, report, out, _ = reduced
    text = report.read_text()
    for heading in (
        "Table 5",
        "Fig. 5",
        "Table 6",
        "Table 7",
        "Fig. 4",
        "Readings",
        "Contact damping",
    ):
        assert heading in text
    for name in ("fig2_lift_distribution.png", "fig4_spring_law.png", "fig6_thrust-3kN.png"):
        assert (out / name).stat().st_size > 1000
    # fig5, t6, t7, t6 variant, and the damping study's t6 (freeplay) and t7 at e = 0.7
    assert len(rep.records) == len(rep.plan.jobs()) == 3 + 2 + 2 + 2 + 3
    damping = pd.read_csv(out / "data" / "damping_study.csv")
    columns = (damping["table"], damping["restitution"], damping["flights"])
    assert sorted(zip(*columns, strict=True)) == [
        ("table6", 0.7, 1),
        ("table6", 1.0, 1),
        ("table7", 0.7, 2),
        ("table7", 1.0, 2),
    ]
    flights = pd.read_csv(out / "data" / "damping_flights.csv")
    elastic = flights[flights["restitution"] == 1.0].set_index(["table", "angle_deg"])
    for _, row in flights.iterrows():  # the e = 1 rows are the reading's own Table 6 and 7
        if row["restitution"] == 1.0 and row["table"] == "table7":
            t7_rows = rep.table7()
            own = t7_rows[t7_rows["initial_joint_angle_deg"] == row["angle_deg"]].iloc[0]
            assert own["range_m"] == pytest.approx(row["range_m"], rel=1e-12)  # via CSV
        assert row["limit_as_elastic"] == (
            row["coast_limit"] == elastic.loc[(row["table"], row["angle_deg"]), "coast_limit"]
        )
    assert (damping["switches_max"] >= damping["switches_median"]).all()
    t6 = pd.read_csv(out / "data" / "table6_launch_angle.csv")
    assert set(t6["reading"]) == {"thrust-3kN", "thrust-3kN-half-width"}
    row = t6[(t6["reading"] == "thrust-3kN") & (t6["joint"] == "linear")].iloc[0]
    assert row["paper_range_m"] == paper.TABLE6[10.0]["linear"][0]
    assert row["range_rel_diff"] == pytest.approx(row["range_m"] / row["paper_range_m"] - 1)
    t7 = pd.read_csv(out / "data" / "table7_initial_joint_angle.csv")
    assert sorted(t7["initial_joint_angle_deg"]) == [-0.8, 0.8]
    assert (t7["coast_upper_fraction"] + t7["coast_lower_fraction"] <= 1.0 + 1e-12).all()
    t5 = pd.read_csv(out / "data" / "table5_divergence.csv")
    one = t5[t5["source"].str.contains("1 mode ")]["divergence_speed_m_s"].iloc[0]
    assert one == pytest.approx(2598.38, abs=0.05)  # docs/stability.md, 1 mode per section
    assert (out / "data" / "table7_thrust-3kN_-0.8.nc").exists()


def test_reduced_fig5_differences_are_ratios_of_the_flights(reduced):
    rep, _, _, _ = reduced
    f5 = rep.fig5().set_index("model")["range_m"]
    diffs = rep.fig5_differences().set_index("comparison")["ours"]
    assert diffs["rigid vs elastic (both freeplay)"] == pytest.approx(
        f5["rigid"] / f5["1 mode"] - 1
    )
    assert diffs["linear vs freeplay (both elastic)"] == pytest.approx(
        f5["linear"] / f5["1 mode"] - 1
    )


def test_full_plan_flies_shared_flights_once():
    """The linear-spring Table 6 flights of the half-width reading are the 3 kN reading's
    own (a linear spring has no dead band): 125 entries (51 of the damping study), 122
    flights, and the cases of each shared pair differ only in their names."""
    jobs = Plan.full().jobs()
    flights, flown_by = distinct_flights(jobs)
    assert len(jobs) == 125 and len(flights) == 122
    shared = {key: source for key, source in flown_by.items() if key != source}
    assert sorted(k[3] for k in shared) == [10.0, 30.0, 50.0]
    cases = {job.key: job.case for job in jobs}
    for key, source in shared.items():
        assert key[:3] == ("table6", "thrust-3kN-half-width", "linear")
        assert cases[key] != cases[source]
        assert cases[key].model_dump(exclude={"name"}) == cases[source].model_dump(exclude={"name"})


def test_the_study_layer_gives_each_flight_as_flown_alone(reduced):
    """Reference: ``sweep.fly`` of each job in this process (the pre-study path): the
    reproduction's records, flown as one study of zip axes and read back from its Parquet
    store, hold the same summary, region and coast times and histories, bit for bit."""
    rep, _, _, _ = reduced
    for job in rep.plan.jobs():
        alone = fly(job)
        rec = rep.records[job.key]
        assert len(rec.summary) > 20
        for key, value in rec.summary.items():
            if key not in ("wall_time_s", "case"):
                assert value == alone.summary[key], (job.key, key)
        assert rec.region_times == alone.region_times
        assert rec.coast_region_times == alone.coast_region_times
        assert rec.burn_time == alone.burn_time
        assert (rec.history is None) == (alone.history is None)
        if alone.history is not None:
            for name, values in alone.history.items():
                np.testing.assert_array_equal(rec.history[name], values, err_msg=name)
                assert rec.history[name].dtype == values.dtype


def test_a_resumed_reproduction_flies_nothing_again(reduced):
    """Reference: the store of the reduced run holds every flight; resuming it flies none
    (the progress starts and ends at the total) and gives the same records."""
    rep, _, _, store = reduced
    calls = []
    again = run(rep.plan, workers=1, store=store, resume=True, progress=lambda *a: calls.append(a))
    n = len(distinct_flights(rep.plan.jobs())[0])
    assert calls == [(n, 0, n)]
    for key, rec in rep.records.items():
        assert again.records[key].summary == rec.summary
