"""What a held joint needs from the vehicle: the moment that holds it, and the impulse
that stops its deflection when it is caught (compiled; the laws decide with the moment, see
:mod:`slenderflight.joints.interface`).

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
from slenderflight.joints.registry import law_free_region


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
    ``y``: the forces of the joint law's free region of ``region`` (the spring's, the
    slider's own moment left out; see the module doc)."""
    free = law_free_region(p.joint_kind, region, p.joint_params)
    mass, f = _mass_and_forces(t, y, thrust_on, p, free, memory)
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
