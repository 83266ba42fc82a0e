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
    from slenderflight.simulation import initial_state

    ref = _rk4(initial_state(model), t_end, dt, 0.0, model.arrays, every)
    on_grid = np.isin(np.round(traj.t, 9), np.round(np.arange(ref.shape[0]) * dt * every, 9))
    ours = traj.y[on_grid]
    assert ours.shape == ref.shape
    joint_ours = ours[:, 3] - ours[:, 2]
    joint_ref = ref[:, 3] - ref[:, 2]
    assert np.abs(joint_ours - joint_ref).max() < 1e-7
    np.testing.assert_allclose(ours[:, :2], ref[:, :2], rtol=1e-9)
    # every located switch sits on a boundary delta = +-h
    h = model.arrays.joint_half_width
    for event in traj.events:
        if event.kind == "contact":
            row = traj.y[np.searchsorted(traj.t, event.t)]
            assert abs(abs(row[3] - row[2]) - h) < 1e-10
    # the reference crosses the boundaries as often (counted between its samples)
    region = np.sign(np.where(np.abs(joint_ref) > h, joint_ref, 0.0))
    assert np.count_nonzero(np.diff(region)) <= traj.n_switches


def test_switching_is_accurate_where_smoothing_is_not():
    """The contact sequence and times do not depend on the tolerance once events are located:
    rtol 1e-7 and 1e-11 give the same switch times to 1e-6 s."""
    model = make_model(
        0,
        joint={"freeplay_total_deg": 1.0},
        thrust={"force": 0.0},
        initial={"speed": 400.0, "launch_angle_deg": 45.0, "joint_angle_deg": -0.8},
    )
    a = sf.simulate(model, rtol=1e-7, atol=1e-9, max_time=0.5)
    b = sf.simulate(model, rtol=1e-11, atol=1e-12, max_time=0.5)
    ta = [e.t for e in a.events if e.kind == "contact"]
    tb = [e.t for e in b.events if e.kind == "contact"]
    assert len(ta) == len(tb) >= 4
    assert max(abs(x - y) for x, y in zip(ta, tb, strict=True)) < 1e-6
    assert math.isfinite(a.summary()["range_m"])
