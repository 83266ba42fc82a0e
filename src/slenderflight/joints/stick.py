"""What a law with a slider needs from the vehicle: the moment that holds a stuck joint,
and the mode entered at a slider's event (compiled; see :mod:`slenderflight.joints.law`).

A stuck joint is the constraint ``u . q_ddot = 0`` with ``u = e_theta2 - e_theta1``: with
``M q_ddot = f - M_f u`` (the friction moment ``M_f`` acting as the spring's does) it needs
``M_f* = (u' M^-1 f) / (u' M^-1 u)``, ``f`` the forces with the joint free of friction. It
stays stuck while ``|M_f*| <= M_s`` and breaks away in the direction of ``M_f*``. Entering
the stuck mode, the joint's relative rate is set to zero by the impulse of the constraint
(``v - M^-1 u (u' v) / (u' M^-1 u)``): it is zero up to the event's location error, and the
impulse conserves momentum.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from slenderflight.dynamics import mass_matrix_and_forces
from slenderflight.joints.law import (
    HYSTERESIS_STIFFNESS,
    KINETIC,
    RATE,
    STATIC,
    YIELD,
    compose,
    mode_of,
    spring_of,
)


@njit(cache=True)
def _mass_and_forces(t, y, thrust_on, p, region, memory):
    mass, f = mass_matrix_and_forces(t, y, thrust_on, p, region, memory)
    n = f.size
    for i in range(n):  # the lower triangle is filled: mirror it
        for k in range(i + 1, n):
            mass[i, k] = mass[k, i]
    return mass, f


@njit(cache=True)
def stuck_moment(t, y, thrust_on, p, region, memory):
    """``M_f*`` [N m]: the moment that holds the joint's deflection rate constant at state
    ``y`` (the spring in ``region``'s law; see the module doc)."""
    mass, f = _mass_and_forces(t, y, thrust_on, p, compose(spring_of(region), 0), memory)
    u = np.zeros(f.size)
    u[2], u[3] = -1.0, 1.0
    w = np.linalg.solve(mass, u)
    x = np.linalg.solve(mass, f)
    return (u @ x) / (u @ w)


@njit(cache=True)
def held(t, y, thrust_on, p, region, memory):
    """``y`` with the joint's deflection rate set to zero by the constraint's impulse (the
    state entering the stuck mode; see the module doc)."""
    mass, _ = _mass_and_forces(t, y, thrust_on, p, region, memory)
    nd = mass.shape[0]
    u = np.zeros(nd)
    u[2], u[3] = -1.0, 1.0
    w = np.linalg.solve(mass, u)
    v = y[nd:]
    out = y.copy()
    out[nd:] = v - w * ((u @ v) / (u @ w))
    return out


@njit(cache=True)
def decide(kind, region, t, y, thrust_on, p, memory):
    """The region and memory entered at a slider's event of kind ``kind`` (RATE: the rate
    reached zero; STICK: the stuck joint's moment reached the static one)."""
    slip = p.joint_slip
    spring = spring_of(region)
    if slip[KINETIC] > 0.0:
        m_star = stuck_moment(t, y, thrust_on, p, region, memory)
        if kind == RATE and abs(m_star) <= slip[STATIC]:
            return compose(spring, 0), memory
        return compose(spring, 1 if m_star > 0.0 else -1), memory
    # the hysteretic element stops yielding: elastic again from its slider's new position,
    # the state a hair (1e-12 of the reach) inside the yield level it is on, so that the
    # restart does not count it as crossed at once when the rate is exactly zero there
    delta = y[3] - y[2] - p.joint_offset
    mode = mode_of(region)
    return compose(spring, 0), inside_memory(delta, mode, slip)


@njit(cache=True)
def inside_memory(delta, mode, slip):
    """The slider's position that leaves the hysteretic element at ``delta`` just inside
    its yield level on side ``mode``: ``delta - mode M_y / k_h`` moved by 1e-12 of the reach,
    and by whole floating-point steps until the level ``s + mode M_y / k_h`` (as the watched
    event computes it) lies strictly beyond ``delta``."""
    reach = slip[YIELD] / slip[HYSTERESIS_STIFFNESS]
    memory = delta - mode * reach * (1.0 - 1e-12)
    if mode > 0:
        while memory + reach <= delta:
            memory = np.nextafter(memory, np.inf)
    else:
        while memory - reach >= delta:
            memory = np.nextafter(memory, -np.inf)
    return memory


@njit(cache=True)
def initial_mode(t, y, thrust_on, p, spring, memory):
    """The slider's mode at the flight's start: friction slips with the joint's rate, or,
    at rest, holds unless the moment needed exceeds the static one; a hysteretic element
    starts elastic."""
    slip = p.joint_slip
    if slip[KINETIC] > 0.0:
        nd = y.size // 2
        rate = y[nd + 3] - y[nd + 2]
        if rate > 0.0:
            return 1
        if rate < 0.0:
            return -1
        m_star = stuck_moment(t, y, thrust_on, p, compose(spring, 0), memory)
        if abs(m_star) <= slip[STATIC]:
            return 0
        return 1 if m_star > 0.0 else -1
    return 0
