"""What a held joint needs from the vehicle: the moment that holds it, and the impulse
that stops its deflection when it is caught (compiled; the laws decide with the moment, see
:mod:`slenderflight.joints.interface`).

A stuck joint is the constraint ``u . q_ddot = 0`` with ``u = c_k`` (``delta_k = c_k . q -
offset``; ``e_theta2 - e_theta1`` for two sections): with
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

from slenderflight.dynamics import at, joint_direction_into, mass_matrix_and_forces, with_entry
from slenderflight.joints.registry import law_free_region, law_held


@njit(cache=True)
def _mass_and_forces(t, y, thrust_on, p, region, memory):
    mass, f = mass_matrix_and_forces(t, y, thrust_on, p, region, memory)
    n = f.size
    for i in range(n):  # the lower triangle is filled: mirror it
        for k in range(i + 1, n):
            mass[i, k] = mass[k, i]
    return mass, f


@njit(cache=True)
def stuck_moment(t, y, thrust_on, p, region, memory, joint=0):
    """``M_f*`` [N m]: the moment that holds joint ``joint``'s deflection rate constant at
    state ``y``: the forces of its law's free region of its region (the spring's, the
    slider's own moment left out; see the module doc), the other joints held by their laws
    held with it (``mu = (C M^-1 C')^-1 C M^-1 f``, C the rows ``c_k`` of the held joints,
    this one's first). ``region`` and ``memory``: per joint, or one for all."""
    kind = p.joint_kinds[joint]
    free = law_free_region(kind, at(region, joint), p.joint_parameters[joint])
    mass, f = _mass_and_forces(t, y, thrust_on, p, with_entry(region, joint, free), memory)
    nd = f.size
    others = _held_others(p, region, joint)
    u = joint_direction_into(p, joint, np.zeros(nd))
    if others == 0:
        w = np.linalg.solve(mass, u)
        x = np.linalg.solve(mass, f)
        return (u @ x) / (u @ w)
    c = _held_rows(p, region, joint, others, nd)
    w = np.linalg.solve(mass, np.ascontiguousarray(c.T))
    x = np.linalg.solve(mass, f)
    return np.linalg.solve(c @ w, c @ x)[0]


@njit(cache=True)
def held(t, y, thrust_on, p, region, memory, joint=0):
    """``y`` with the deflection rates of joint ``joint`` and of every other joint its law
    holds in ``region`` set to zero by the constraints' impulse (the state entering a held
    mode; see the module doc): ``v - M^-1 C' (C M^-1 C')^-1 C v``."""
    mass, _ = _mass_and_forces(t, y, thrust_on, p, region, memory)
    nd = mass.shape[0]
    v = y[nd:]
    out = y.copy()
    others = _held_others(p, region, joint)
    if others == 0:
        u = joint_direction_into(p, joint, np.zeros(nd))
        w = np.linalg.solve(mass, u)
        out[nd:] = v - w * ((u @ v) / (u @ w))
        return out
    c = _held_rows(p, region, joint, others, nd)
    w = np.linalg.solve(mass, np.ascontiguousarray(c.T))
    out[nd:] = v - w @ np.linalg.solve(c @ w, c @ v)
    return out


@njit(cache=True)
def _held_others(p, region, joint):
    """How many joints other than ``joint`` their laws hold in ``region``."""
    count = 0
    for k in range(p.n_modes.size - 1):
        if k != joint and law_held(p.joint_kinds[k], at(region, k), p.joint_parameters[k]):
            count += 1
    return count


@njit(cache=True)
def _held_rows(p, region, joint, others, nd):
    """The rows ``c_k`` of ``joint`` and of the ``others`` joints held with it."""
    c = np.zeros((others + 1, nd))
    joint_direction_into(p, joint, c[0])
    r = 1
    for k in range(p.n_modes.size - 1):
        if k != joint and law_held(p.joint_kinds[k], at(region, k), p.joint_parameters[k]):
            joint_direction_into(p, k, c[r])
            r += 1
    return c
