"""Regression baselines: reference flights and stability sweeps against stored numbers.

``baselines.json`` holds, for three reference flights (the printed example, a 3 kN flight
of the paper's Table 6, a rigid flight with a linear joint) and for the paper case's
stability sweep (joint in contact and slack), the quantities a change of the model or of
the integrator would move: range, maximum height, flight time, impact speed, final pitch
of each section, the time spent in each joint region, the switch count, the final joint
region, the status, the whole state at a few early sample times; the divergence speeds and
the roots at 500, 1500 and 3000 m/s. Each number carries its own tolerance, set by the
sensitivity study of ``benchmarks/regenerate_baselines.py`` (rules in
``baseline_quantities.py``): ten times the larger of the change from rtol 1e-7 to 1e-9 or
1e-10 and the change from a 1e-9 relative perturbation of the initial state, never below
round-off. A failure names the quantity with the observed value, the baseline and the
tolerance.

Chaos. The printed example is predictable to impact: every run of the study (rtol 1e-9,
1e-10, four 1e-9 perturbations) gives its 217 joint switches, and the count is compared
exactly; range to 4 cm of 315 km. The 3 kN Table 6 flight is chaotic: the joint rattles
between its stops thousands of times and each contact sequence is set by the last bits of
the state (12919 switches at the default tolerance, 3043 to 6599 in the study's runs). Its
switch count and its time in each joint region are therefore not compared (stored with
``"check": "none"``: ten times the study's spread would exceed the values), and its
range, apogee and flight time carry the wider tolerances the study measured (range
19.6 m); its early sampled states, where the flight is still predictable, are the tight
checks (position to 1e-8 relative). The rigid flight has no freeplay and is predictable to
impact; its switch count (zero) is compared exactly. The final joint region and the status
agreed over the whole study for every flight and are compared exactly.

The baselines never change by themselves: a deliberate change of the results is followed
by ``python benchmarks/regenerate_baselines.py --write`` and a review of what it prints.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

import baseline_quantities as bq
import pytest

BASELINE_PATH = Path(__file__).with_name("baselines.json")
REGENERATE = "python benchmarks/regenerate_baselines.py --write"

SUMMARY = (*bq.SUMMARY_KEYS, "time_lower_s", "time_slack_s", "time_upper_s")
JOINT = ("joint_switches", "final_joint_region", "status")


@functools.cache
def baselines() -> dict:
    return json.loads(BASELINE_PATH.read_text())


@functools.cache
def flown(name: str) -> dict:
    """The regression quantities of reference flight ``name`` (flown once per session)."""
    return bq.measure_flight(bq.fly(name), bq.FLIGHTS[name]["sample_times"])


@functools.cache
def stability_measured(state: str) -> dict:
    model = bq.stability_model()
    return bq.measure_stability(model, joint_stiffness=None if state == "contact" else 0.0)


def _fail_message(where: str, bad: list[str]) -> str:
    return (
        f"{where}: {len(bad)} quantities off their baseline\n  "
        + "\n  ".join(bad)
        + (f"\n(if the change is deliberate: {REGENERATE})")
    )


def test_baselines_record_how_they_were_made():
    meta = baselines()["meta"]
    for key in ("package_version", "date", "numpy", "scipy", "numba", "command"):
        assert meta.get(key), f"baselines.json lacks meta.{key}"
    assert meta["command"] == REGENERATE
    assert set(baselines()["flights"]) == set(bq.FLIGHTS)


@pytest.mark.parametrize("name", list(bq.FLIGHTS))
def test_baseline_is_of_the_flight_defined_here(name):
    """The stored flight is the one ``baseline_quantities.FLIGHTS`` defines (an edited
    definition needs a deliberate regeneration)."""
    entry, spec = baselines()["flights"][name], bq.FLIGHTS[name]
    assert entry["n_modes"] == spec["n_modes"]
    assert entry["changes"] == spec["changes"]
    assert entry["sample_times_s"] == list(spec["sample_times"])


@pytest.mark.parametrize("name", list(bq.FLIGHTS))
def test_flight_summary(name):
    """Range, apogee, flight time, impact speed, final pitch, time in each joint region."""
    bad = bq.compare_flight(flown(name), baselines()["flights"][name], SUMMARY)
    assert not bad, _fail_message(name, bad)


@pytest.mark.parametrize("name", list(bq.FLIGHTS))
def test_flight_joint_outcome(name):
    """Status, final joint region (exact) and switch count (exact or as a statistic)."""
    bad = bq.compare_flight(flown(name), baselines()["flights"][name], JOINT)
    assert not bad, _fail_message(name, bad)
    entry = baselines()["flights"][name]
    assert entry["final_joint_region"]["check"] == "exact", (
        f"{name}: the final joint region was not stable in the sensitivity study "
        f"({entry['final_joint_region']['study']})"
    )


@pytest.mark.parametrize("name", list(bq.FLIGHTS))
def test_flight_early_states(name):
    """Every state component at the fixed early sample times."""
    entry = baselines()["flights"][name]
    keys = [k for k in entry["quantities"] if k.startswith("state@")]
    assert keys, f"{name}: no early states stored"
    bad = bq.compare_flight(flown(name), entry, keys)
    assert not bad, _fail_message(name, bad)


@pytest.mark.parametrize("state", ["contact", "slack"])
def test_stability(state):
    """Divergence (and flutter) speed and the roots at fixed speeds, joint in contact/slack."""
    bad = bq.compare_stability(stability_measured(state), baselines()["stability"][state])
    assert not bad, _fail_message(f"stability, joint {state}", bad)


def test_contact_divergence_is_the_readme_value():
    """The README quotes 2475.00 m/s for two modes per section."""
    speed = baselines()["stability"]["contact"]["divergence"]["speed"]
    assert f"{speed:.2f}" == "2475.00"


def test_a_change_beyond_its_tolerance_is_reported_with_the_numbers():
    """The comparison can fail, and says observed, baseline and tolerance."""
    entry = baselines()["flights"]["rigid_linear_3kN"]
    measured = {k: (q["value"], q["unit"]) for k, q in entry["quantities"].items()}
    measured.update({k: (entry[k]["value"], None) for k in JOINT})
    assert bq.compare_flight(measured, entry) == []
    ref = entry["quantities"]["range_m"]
    measured["range_m"] = (ref["value"] + 2.0 * ref["tol"], "m")
    measured["joint_switches"] = (1, None)
    bad = bq.compare_flight(measured, entry)
    assert len(bad) == 2
    assert bad[0].startswith("range_m: observed") and f"{ref['value']:.12g}" in bad[0]
    assert f"tolerance {ref['tol']:.12g} m" in bad[0]
    assert bad[1].startswith("joint_switches: observed 1, baseline 0")
