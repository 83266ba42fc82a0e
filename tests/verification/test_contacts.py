"""Joint contacts are neither missed nor integrated across, and method "auto".

* the crossing rule of ``integrate.common.boundary_crossing`` on a hand-made continuous
  extension (the Radau collocation cubic, whose state is a polynomial we choose): an
  excursion across a boundary and back inside one step, with the event function of the
  same sign at both ends, is found and located at the first root of the deflection; a state
  on or just past a boundary at the start of a step is crossed at once when it moves on;
* on whole flights the switch count over the predictable first 0.2 s does not depend on
  the tolerance, from rtol 1e-3 to 1e-10 (the law held per segment and the excursion test:
  before them rtol 1e-3 gave 61 switches against 63);
* every sample of a chattering flight lies in the region the kernel held (no segment runs
  its law on the wrong side of a boundary: before the restart-on-boundary rule a 3 kN
  flight rode the dead band's law past the stop and hit the 30 deg joint limit);
* "auto" goes over to Radau where DOP853's step is held by stability (a stiff linear
  joint: more than 50 times fewer evaluations, the same range to 1e-10) and stays with
  DOP853 where it is not (the printed example's first 2 s: bit-identical).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import slenderflight as sf
from slenderflight.integrate import FIRST_BOUNDARY
from slenderflight.integrate.common import COLLOCATION, boundary_crossing, may_graze
from slenderflight.reproduce import THRUST_3KN

from conftest import make_model


def _cubic_step(delta_poly, h):
    """A step of length ``h`` whose state (0 modes: 8 entries) has the joint deflection
    ``delta(x) = c0 + c1 x + c2 x^2 + c3 x^3`` (x the fraction of the step) and its rate
    ``delta'(x) / h``, as Radau's collocation cubic ``y_old + sum q_k x^(k+1)``."""
    c0, c1, c2, c3 = delta_poly
    y_old = np.zeros(8)
    y_old[3] = c0
    y_old[7] = c1 / h
    q = np.zeros((3, 8))
    q[:, 3] = (c1, c2, c3)
    q[:, 7] = (2.0 * c2 / h, 3.0 * c3 / h, 0.0)
    y_new = y_old + q.sum(axis=0)
    return y_old, y_new, q


def _crossing(delta_poly, level, direction, h=1e-3):
    p = make_model(0, joint={"freeplay_total_deg": 1.0}).arrays
    y_old, y_new, q = _cubic_step(delta_poly, h)
    levels = np.array([[level], [0.0], [0.0]])  # a deflection level (kind 0) of joint 0
    directions = np.array([direction, direction, direction, direction])  # events 0..3
    g = np.array([0.0, 0.0, 0.0, y_old[3] - level]), np.array([0.0, 0.0, 0.0, y_new[3] - level])
    flagged = may_graze(y_old, y_new, directions, levels, p, *g)
    x = boundary_crossing(
        FIRST_BOUNDARY,
        COLLOCATION,
        q,
        y_old,
        y_new,
        h,
        0.0,
        (0.0, 0, 0.0),  # thrust off, region 0, no memory
        p,
        np.ones(3),
        levels,
        directions,
        y_old[3] - level,
        y_new[3] - level,
    )
    return flagged, x


def test_an_excursion_inside_one_step_is_found_at_its_first_root():
    """delta(x) = 0.9 + 0.4 x - 0.4 x^2 (peak 1.0 at x = 0.5) against a level of 0.99 watched
    upwards: both ends (0.9 and 0.9) are below the level, yet the deflection crosses it at
    the first root of 0.4 x^2 - 0.4 x + 0.09, x = (1 - sqrt(0.1)) / 2; a level above the
    peak is not crossed."""
    flagged, x = _crossing((0.9, 0.4, -0.4, 0.0), 0.99, 1.0)
    assert flagged
    assert x == pytest.approx((1.0 - math.sqrt(0.1)) / 2.0, abs=1e-12)
    flagged, x = _crossing((0.9, 0.4, -0.4, 0.0), 1.01, 1.0)
    assert flagged and x == -1.0
    # the same excursion downwards through a lower boundary
    flagged, x = _crossing((-0.9, -0.4, 0.4, 0.0), -0.99, -1.0)
    assert flagged and x == pytest.approx((1.0 - math.sqrt(0.1)) / 2.0, abs=1e-12)


def test_a_start_on_or_past_a_boundary_is_crossed_at_once():
    """On the boundary and moving past it, or already past it by round-off: fraction 0 (the
    region changes before the step's law is used on the wrong side). On it and moving back
    into the region, then past it at the end: located between the minimum and the end."""
    assert _crossing((1.0, 0.1, 0.0, 0.0), 1.0, 1.0) == (True, 0.0)
    assert _crossing((1.0 + 1e-15, -0.1, 0.0, 0.0), 1.0, 1.0) == (True, 0.0)
    flagged, x = _crossing((1.0, -0.2, 0.4, 0.0), 1.0, 1.0)  # down to 0.975 at x = 0.25, then up
    assert flagged and x == pytest.approx(0.5, abs=1e-12)
    assert _crossing((1.0, -0.2, 0.0, 0.0), 1.0, 1.0) == (False, -1.0)  # moves away
    # on it at rest (a start at rest on a breakpoint): the step decides
    assert _crossing((1.0, 0.0, 0.1, 0.0), 1.0, 1.0) == (True, 0.0)
    assert _crossing((1.0, 0.0, -0.1, 0.0), 1.0, 1.0) == (False, -1.0)


def test_switch_count_over_the_predictable_span_does_not_depend_on_the_tolerance():
    """One mode per section, 1 deg freeplay, a coast at 400 m/s with the joint at -0.8 deg:
    63 contacts in the first 0.2 s at every rtol from 1e-3 to 1e-10."""
    model = make_model(
        1,
        joint={"freeplay_total_deg": 1.0},
        thrust={"force": 0.0},
        initial={"speed": 400.0, "launch_angle_deg": 45.0, "joint_angle_deg": -0.8},
    )
    counts = [
        sf.simulate(model, rtol=r, atol=r * 1e-2, max_time=0.2).n_switches
        for r in (1e-3, 1e-4, 1e-5, 1e-7, 1e-10)
    ]
    assert counts == [counts[-1]] * len(counts), counts


def test_every_sample_lies_in_the_region_its_segment_held():
    """The 3 kN reading with one mode and the paper's 0.2 deg freeplay, 30 s at 100 Hz
    (about 10 000 contacts): the region the kernel held (from the contact events) is the
    region of the state at every sample, up to samples within 1e-9 h of a boundary."""
    case = THRUST_3KN.case(n_modes=1, freeplay_deg=0.2, sample_rate=100.0, max_time=30.0)
    model = sf.assemble(case)
    traj = sf.simulate(model)
    assert traj.status is sf.Status.MAX_TIME, traj.message
    p = model.arrays
    delta = traj.y[:, 3] - traj.y[:, 2] - p.joint_offsets[0]
    contacts = [(e.t, e.region) for e in traj.events if e.kind == "contact"]
    assert len(contacts) > 1000
    times = np.array([c[0] for c in contacts])
    regions = np.array([c[1] for c in contacts])
    at = np.searchsorted(times, traj.t, side="right") - 1
    held = np.where(at >= 0, regions[np.maximum(at, 0)], traj.region[0])
    h = case.joint.half_width_rad
    clear = np.abs(np.abs(delta) - h) > 1e-9 * h
    assert np.array_equal(held[clear], traj.region[clear])


def _stiff_joint(max_time):
    case = THRUST_3KN.case(
        n_modes=0, freeplay_deg=0.0, launch_angle_deg=45.0, sample_rate=10.0, max_time=max_time
    )
    return sf.assemble(case.with_changes(**{"joint.stiffness": 1e9}))


def test_auto_goes_over_to_radau_where_the_explicit_step_is_held_by_stability():
    """Rigid sections and a stiff linear joint (K = 1e9 N m/rad, a joint mode near
    2.8e4 rad/s that the flight does not excite): DOP853 sits on its stability limit.
    "auto" hands the segments to Radau after the trial and needs more than 50 times fewer
    evaluations; range and height agree with DOP853 at rtol 1e-11 to 1e-9 relative (the
    flight is smooth: both methods are far inside the requested rtol 1e-7)."""
    model = _stiff_joint(10.0)
    auto = sf.simulate(model)
    explicit = sf.simulate(model, method="DOP853")
    ref = sf.simulate(model, method="DOP853", rtol=1e-11, atol=1e-13)
    assert auto.solver["method"] == "auto" and auto.solver["implicit_segments"] >= 1
    assert explicit.n_rhs > 50 * auto.n_rhs, (explicit.n_rhs, auto.n_rhs)
    for traj in (auto, explicit):
        for key in ("range_m", "max_height_m"):
            rel = abs(traj.summary()[key] / ref.summary()[key] - 1.0)
            assert rel < 1e-9, (key, rel)


def test_auto_keeps_dop853_where_it_is_not_held_by_stability():
    """The printed example's first 2 s (121 contacts, structural modes rung by every
    contact): where the stiffness test fires, Radau's trial is not twice as fast and DOP853
    goes on, so no segment is handed to Radau; the trial costs under 5 % more evaluations,
    and the flight agrees with DOP853's: the same contacts, the range to 1e-8 relative (the
    restart after a trial changes the step sequence, not the accuracy asked for)."""
    model = sf.assemble(sf.paper_case())
    auto = sf.simulate(model, max_time=2.0)
    explicit = sf.simulate(model, max_time=2.0, method="DOP853")
    assert auto.solver["implicit_segments"] == 0
    assert auto.n_switches == explicit.n_switches > 100
    assert auto.n_rhs < 1.05 * explicit.n_rhs
    rel = abs(auto.summary()["range_m"] / explicit.summary()["range_m"] - 1.0)
    assert rel < 1e-8, rel


@pytest.mark.parametrize("name", ["printed", "table6-10deg", "table7-m0.8", "rigid-stiff"])
def test_the_default_method_on_the_paper_mix_short_spans(name):
    """The four flights of ``benchmarks/paper_mix.py`` over their first 0.3 s, the default
    method against DOP853 at rtol 1e-11: the same contacts (count and, per contact, time to
    1e-5 s), and the joint's position to 1e-6 m and the pitch angles to 1e-6 rad (the
    requested rtol 1e-7 on states of order 10-100 m and 1 rad, with the contacts' growth of
    errors; the observed differences are below 2e-7)."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location(
        "paper_mix", Path(__file__).parents[2] / "benchmarks" / "paper_mix.py"
    )
    mix = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mix)
    model = sf.assemble(mix.mix_case(name))
    ours = sf.simulate(model, max_time=0.3)
    ref = sf.simulate(model, max_time=0.3, method="DOP853", rtol=1e-11, atol=1e-13)
    t_ours = [e.t for e in ours.events if e.kind == "contact"]
    t_ref = [e.t for e in ref.events if e.kind == "contact"]
    assert len(t_ours) == len(t_ref)
    if t_ref:
        assert np.max(np.abs(np.subtract(t_ours, t_ref))) < 1e-5
    end_ours, end_ref = ours.y[-1], ref.y[-1]
    assert np.max(np.abs(end_ours[:2] - end_ref[:2])) < 1e-6
    assert np.max(np.abs(end_ours[2:4] - end_ref[2:4])) < 1e-6
