"""The paper's qualitative findings that slenderflight reproduces, on full flights.

Each flight is one row of the full reproduction (``slenderflight reproduce``), run with the
same reading objects; the assertions are the paper's claims with margins, not our numbers:

* Table 7: the flight ends in one of two families, set by the joint limit ridden after
  burn-out, and inside the dead band that limit follows the sign of the initial joint angle;
* Table 6: freeplay lengthens the flight at a low launch angle (paper: +32 % at 10 deg);
* Fig. 5: the range hardly depends on the structural model (paper: mode count negligible,
  rigid against elastic about 2 %);
* the printed thrust (30 kN for 5 s) cannot give the paper's ranges (Sec. 3.1 tables).
"""

from __future__ import annotations

import pytest

from slenderflight import paper_results as paper
from slenderflight.reproduce import PAPER_FREEPLAY_DEG, PRINTED, THRUST_3KN
from slenderflight.sweep import FlightJob, run_flights

pytestmark = pytest.mark.slow

COMMON = {"sample_rate": 10.0, "max_time": 600.0}
FIG5_DELTA = PAPER_FREEPLAY_DEG


@pytest.fixture(scope="module")
def flights():
    t7 = {
        "freeplay_deg": paper.TABLE7_FREEPLAY_DEG,
        "launch_angle_deg": paper.TABLE7_LAUNCH_DEG,
        "n_modes": 2,
    }
    jobs = [
        FlightJob("t7 -0.2", THRUST_3KN.case(joint_angle_deg=-0.2, **t7, **COMMON)),
        FlightJob("t7 +0.2", THRUST_3KN.case(joint_angle_deg=0.2, **t7, **COMMON)),
        FlightJob(
            "t6 freeplay",
            THRUST_3KN.case(n_modes=2, freeplay_deg=2.0, launch_angle_deg=10.0, **COMMON),
        ),
        FlightJob(
            "t6 linear",
            THRUST_3KN.case(n_modes=2, freeplay_deg=0.0, launch_angle_deg=10.0, **COMMON),
        ),
        FlightJob("f5 1 mode", THRUST_3KN.case(n_modes=1, freeplay_deg=FIG5_DELTA, **COMMON)),
        FlightJob("f5 rigid", THRUST_3KN.case(n_modes=0, freeplay_deg=FIG5_DELTA, **COMMON)),
        FlightJob(
            "printed linear",
            PRINTED.case(n_modes=2, freeplay_deg=0.0, launch_angle_deg=10.0, **COMMON),
        ),
    ]
    records = run_flights(jobs, workers=2)
    for rec in records:
        assert rec.summary["status"] == "impact", (rec.key, rec.summary["message"])
    return {rec.key: rec for rec in records}


def test_table7_two_families_set_by_the_limit(flights):
    """Paper Table 7 / Fig. 6: the joint settles toward one limit, chosen by the initial
    joint angle, and the range depends on which (paper: 17.6 km against 31.0 km)."""
    neg, pos = flights["t7 -0.2"], flights["t7 +0.2"]
    assert {neg.coast_limit, pos.coast_limit} == {"lower", "upper"}
    for rec in (neg, pos):
        times = rec.coast_region_times
        ridden = times[rec.coast_limit]
        assert ridden > 0.8 * sum(times.values())  # mostly on the limit after burn-out
    longer = max(neg, pos, key=lambda r: r.summary["range_m"])
    shorter = min(neg, pos, key=lambda r: r.summary["range_m"])
    assert longer.summary["range_m"] > 1.03 * shorter.summary["range_m"]
    assert longer.summary["flight_time_s"] > shorter.summary["flight_time_s"]


def test_table6_freeplay_lengthens_a_low_launch(flights):
    """Paper Table 6 at 10 deg: freeplay 15.3 km against linear 11.6 km (+32 %).

    Ours: +33 %; the freeplay flight (thousands of switches) varies by 0.5 % with 1e-9 rad
    or 0.05 deg of initial joint angle (12068-12128 m), far inside the 1.2 factor."""
    free = flights["t6 freeplay"].summary
    linear = flights["t6 linear"].summary
    assert free["range_m"] > 1.2 * linear["range_m"]
    assert free["max_height_m"] > linear["max_height_m"]
    assert free["flight_time_s"] > linear["flight_time_s"]
    assert flights["t6 linear"].summary["joint_switches"] == 0


def test_fig5_structure_changes_the_range_little(flights):
    """Paper Fig. 5: rigid and elastic sections give nearly the same range (about 2 %).

    These flights start in the middle of the dead band and switch thousands of times, so
    which stop the rigid vehicle rides after burn-out is decided by 1e-9 rad of initial
    joint angle (or by rtol): measured with rtol 1e-8 ... 2e-7 and initial joint angles of
    +-1e-9 and +-0.05 deg, the elastic one always rides the upper stop (30533 m, to 2e-5)
    and the rigid one the upper (30511-30528 m) or the lower (30099-30105 m). The ratio is
    thus either about 0.07 % or about 1.4 % (as in the default run); the paper's 2 % covers
    both outcomes, the within-outcome spread (~1e-5) cannot reach it."""
    elastic = flights["f5 1 mode"].summary["range_m"]
    rigid = flights["f5 rigid"].summary["range_m"]
    assert abs(rigid / elastic - 1.0) < 0.02


def test_printed_thrust_overshoots_the_papers_ranges(flights):
    """As printed (30 kN for 5 s on 100 kg: about +1.5 km/s) the 10 deg linear flight goes
    several times the paper's 11.6 km; a finding of the reproduction, kept as a test so that
    a change to the example's data cannot pass unnoticed."""
    printed = flights["printed linear"].summary["range_m"]
    assert printed > 5.0 * paper.TABLE6[10.0]["linear"][0]
