"""Event-located dead-band switching against a very fine fixed-step reference.

The reference integrates the same right-hand side (whose joint law is the exact piecewise
law) with classical RK4 at a fixed step of 2 microseconds, without any event handling: its
error comes from stepping over the kinks, O(h^2) per crossing, and is far below the
tolerance checked here. The event-driven solution must agree with it, and each located
switch must lie on the dead-band boundary.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

import slenderflight as sf
from slenderflight.dynamics import rhs
from slenderflight.simulation import initial_state

from conftest import make_model


@njit(cache=True)
def _rk4(y0, t_end, dt, thrust_on, p, every):
    n_steps = int(round(t_end / dt))
    out = np.empty((n_steps // every + 1, y0.size))
    y = y0.copy()
    out[0] = y
    t = 0.0
    for k in range(n_steps):
        k1 = rhs(t, y, thrust_on, p)
        k2 = rhs(t + dt / 2, y + dt / 2 * k1, thrust_on, p)
        k3 = rhs(t + dt / 2, y + dt / 2 * k2, thrust_on, p)
        k4 = rhs(t + dt, y + dt * k3, thrust_on, p)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += dt
        if (k + 1) % every == 0:
            out[(k + 1) // every] = y
    return out


def test_switching_matches_fine_fixed_step():
    """Rigid sections, 1 deg freeplay, aerodynamics on, initial joint angle -0.8 deg: the joint
    bounces between the limits; joint angle history agrees with RK4 (h = 2 us) to 1e-7 rad."""
    model = make_model(
        0,
        joint={"freeplay_total_deg": 1.0},
        thrust={"force": 0.0},
        initial={
            "speed": 400.0,
            "launch_angle_deg": 45.0,
            "joint_angle_deg": -0.8,
            "pitch_rate": 0.3,
        },
    )
    t_end, dt, every = 0.6, 2e-6, 5000  # reference samples every 10 ms
    traj = sf.simulate(model, rtol=1e-11, atol=1e-12, max_time=t_end, sample_rate=100.0)
    assert traj.n_switches >= 4, traj.n_switches
    ref = _rk4(initial_state(model), t_end, dt, 0.0, model.arrays, every)
    on_grid = np.isin(np.round(traj.t, 9), np.round(np.arange(ref.shape[0]) * dt * every, 9))
    ours = traj.y[on_grid]
    assert ours.shape == ref.shape
    joint_ours = ours[:, 3] - ours[:, 2]
    joint_ref = ref[:, 3] - ref[:, 2]
    assert np.abs(joint_ours - joint_ref).max() < 1e-7
    np.testing.assert_allclose(ours[:, :2], ref[:, :2], rtol=1e-9)
    # every located switch sits on a boundary delta = +-h
    h = model.case.joint.half_width_rad
    for event in traj.events:
        if event.kind == "contact":
            row = traj.y[np.searchsorted(traj.t, event.t)]
            assert abs(abs(row[3] - row[2]) - h) < 1e-10
    # the reference crosses the boundaries as often (counted between its samples)
    region = np.sign(np.where(np.abs(joint_ref) > h, joint_ref, 0.0))
    assert np.count_nonzero(np.diff(region)) <= traj.n_switches


def test_piecewise_switching_matches_fine_fixed_step():
    """An asymmetric, bilinear, preloaded law (breakpoints -0.6 and +0.3 deg, stiffnesses
    8e5 / 2e4 / 3e5 N m/rad, 40 N m preload) on rigid sections with aerodynamics: the
    joint moves through all three regions; its angle agrees with RK4 (h = 2 us, no event
    handling, exact law) to 1e-7 rad, and every located switch lies on its breakpoint."""
    breaks = (-0.6, 0.3)
    model = make_model(
        0,
        joint={
            "law": "piecewise-linear",
            "stiffness": None,
            "freeplay_total_deg": 0.0,
            "breakpoints_deg": list(breaks),
            "stiffnesses": [8e5, 2e4, 3e5],
            "preload": 40.0,
        },
        thrust={"force": 0.0},
        initial={
            "speed": 400.0,
            "launch_angle_deg": 45.0,
            "joint_angle_deg": -0.8,
            "pitch_rate": 0.3,
        },
    )
    t_end, dt, every = 0.6, 2e-6, 5000
    traj = sf.simulate(model, rtol=1e-11, atol=1e-12, max_time=t_end, sample_rate=100.0)
    assert set(np.asarray(traj.region).tolist()) == {-1, 0, 1}
    assert traj.n_switches >= 3, traj.n_switches
    ref = _rk4(initial_state(model), t_end, dt, 0.0, model.arrays, every)
    on_grid = np.isin(np.round(traj.t, 9), np.round(np.arange(ref.shape[0]) * dt * every, 9))
    ours = traj.y[on_grid]
    assert ours.shape == ref.shape
    assert np.abs((ours[:, 3] - ours[:, 2]) - (ref[:, 3] - ref[:, 2])).max() < 1e-7
    levels = np.radians(breaks)
    for event in traj.events:
        if event.kind == "contact":
            row = traj.y[np.searchsorted(traj.t, event.t)]
            assert np.abs(levels - (row[3] - row[2])).min() < 1e-10


def _switches(traj: sf.Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """Times of the contact switches and the joint rate at each (from the event samples)."""
    t = np.array([e.t for e in traj.events if e.kind == "contact"])
    nd = traj.model.layout.n_dof
    rows = traj.y[np.searchsorted(traj.t, t)]
    return t, rows[:, nd + 3] - rows[:, nd + 2]


# Joint-angle error that one contact may add, in units of rtol * (angle scale): the worst
# seen is 1.13 (derivation in the test's docstring); the bound takes 10, a margin of ~9.
ANGLE_ERROR_PER_CONTACT = 10.0


def switch_time_bound(rtol: float, angle_scale: float, rate: np.ndarray) -> np.ndarray:
    """Bound on the error of the k-th located switch time (k = 1, 2, ...) for a flight
    integrated at ``rtol``: k contacts' joint-angle errors over the joint rate there."""
    k = np.arange(1, rate.size + 1)
    return k * ANGLE_ERROR_PER_CONTACT * rtol * angle_scale / np.abs(rate)


def test_switching_is_accurate_where_smoothing_is_not():
    """Located switch times at rtol 1e-7 agree with a tight reference (rtol 1e-12) to what
    rtol 1e-7 asks for, switch by switch; a switch off by 1e-4 s (smoothed or stepped over)
    fails.

    Derivation of the bound. A located switch is where the joint angle delta reaches the
    boundary, so its time error is (error of delta there) / (joint rate there). The tolerance
    asks for a local error of rtol relative to each state component; the angles are about
    Theta = |theta_1(0)| = 0.785 rad, so each contact (a stiff impact of ~20 steps, the
    crossing step straddling the kink of the joint law) can leave an error of order
    rtol * Theta in delta and a relative error of order rtol in its rate, which turns into a
    phase drift of the later bounces: the errors accumulate over successive contacts. The
    bound on switch k is therefore ``k * c * rtol * Theta / |rate_k|``.

    Measured (numpy 2.4.6, numba 0.68.1): the error of
    switch k, times |rate_k| / (k rtol Theta), is at most 0.81 at rtol 1e-7 / atol 1e-9 over
    40 runs from initial states perturbed by 1e-14 (relative; the outcomes are bimodal,
    0.02-0.14 or 0.44-0.81, as one contact's crossing step falls) and at most 1.13 over
    rtol 3e-8 ... 1e-6; the largest switch-time error seen is 1.96e-6 s (switch 33 of 33 at
    0.48 s). With the oldest allowed versions (numpy 2.0.0, numba 0.60.0) the same 40 runs
    give at most 0.43. c = 10 gives a margin of about 9. At the last switch (k = 33, |rate| 1.05
    rad/s) the bound is 2.5e-5 s, and it is smaller before, so a switch that is off by
    1e-4 s fails. The reference's own error (against rtol 1e-13) is below 1e-11 s. None of
    the crossings is grazing (|rate| > 1 rad/s, a contact goes ~5e-3 rad past the stop,
    against state errors of ~1e-6 rad), so both runs switch equally often.
    """
    model = make_model(
        0,
        joint={"freeplay_total_deg": 1.0},
        thrust={"force": 0.0},
        initial={"speed": 400.0, "launch_angle_deg": 45.0, "joint_angle_deg": -0.8},
    )
    rtol = 1e-7
    a = sf.simulate(model, rtol=rtol, atol=1e-9, max_time=0.5)
    ref = sf.simulate(model, rtol=1e-12, atol=1e-14, max_time=0.5)
    ta, _ = _switches(a)
    tb, rate = _switches(ref)
    assert len(ta) == len(tb) >= 4
    assert np.abs(rate).min() > 0.5  # no grazing contact: the count is robust
    angle_scale = abs(float(initial_state(model)[2]))
    bound = switch_time_bound(rtol, angle_scale, rate)
    error = np.abs(ta - tb)
    assert np.all(error < bound), (error / bound).max()
    assert bound.max() < 1e-4
    # a located switch off by 1e-4 s, anywhere in the sequence, fails the bound
    for k in (0, len(ta) // 2, len(ta) - 1):
        shifted = ta.copy()
        shifted[k] += 1e-4
        assert not np.all(np.abs(shifted - tb) < bound)
    assert math.isfinite(a.summary()["range_m"])
