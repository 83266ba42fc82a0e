"""The naive baseline of the speed benchmark: the same equations as plain NumPy.

What a straightforward implementation of this model looks like: the mass matrix and the
generalised forces written with NumPy array operations per section (no compiler), and
``np.linalg.solve``, called by ``solve_ivp``. It evaluates the same equations as
``slenderflight.dynamics.rhs`` (``tests/verification/test_naive_baseline.py`` checks them
equal to round-off), so timings against it measure the implementation, not the model.
"""

from __future__ import annotations

import math

import numpy as np


def _density(altitude: float, p) -> float:
    top = p.atmosphere_altitude[-1]
    if altitude > top and p.atmosphere_scale_height < np.inf:
        return p.atmosphere_density[-1] * math.exp(-(altitude - top) / p.atmosphere_scale_height)
    return float(np.interp(altitude, p.atmosphere_altitude, p.atmosphere_density))


def _joint_moment(delta: float, law: np.ndarray) -> float:
    # the piecewise-linear law's table (slenderflight.joints.law): region by breakpoints
    i = int(np.searchsorted(law[0, :-1], delta, side="right"))
    return law[3, i] + law[1, i] * (delta - law[2, i])


def naive_rhs(t, y, thrust_on, p):
    """``y_dot = (q_dot, M^-1 f)`` with NumPy operations (``p``: ``ModelArrays``)."""
    if p.mach_on > 0.0 or p.wind_on > 0.0 or p.prop_on > 0.0 or p.thrust_table.shape[1] > 2:
        raise NotImplementedError(
            "the baseline has no Mach tables, wind, thrust curve or propellant"
        )
    n_modes = (int(p.n_modes[0]), int(p.n_modes[1]))
    nd = 4 + n_modes[0] + n_modes[1]
    q, qd = y[:nd], y[nd:]
    mass = np.zeros((nd, nd))
    f = np.zeros(nd)
    vx, vy = qd[0], qd[1]
    g = p.gravity
    qs = 0.5 * p.aero_on * _density(q[1], p) * p.reference_area
    m_total = p.mass[0] + p.mass[1]
    mass[0, 0] = mass[1, 1] = m_total
    f[1] -= g * m_total
    off = 4
    for j in range(2):
        n = n_modes[j]
        sl = slice(off, off + n)
        sg, k = p.side[j], 2 + j
        th, thd = q[k], qd[k]
        c, s = math.cos(th), math.sin(th)
        eta, etad = q[sl], qd[sl]
        inertia = p.modal_inertia[j, :n]
        modal_mass = p.modal_mass[j, :n, :n]
        gm = p.first_moment[j]
        ie, ied = inertia @ eta, inertia @ etad
        m_eta = modal_mass @ eta
        mass[0, k] = mass[k, 0] = -sg * gm * s - ie * c
        mass[1, k] = mass[k, 1] = sg * gm * c - ie * s
        mass[k, k] = p.second_moment[j] + eta @ m_eta
        mass[0, sl] = mass[sl, 0] = -s * inertia
        mass[1, sl] = mass[sl, 1] = c * inertia
        mass[k, sl] = mass[sl, k] = sg * p.modal_moment[j, :n]
        mass[sl, sl] = modal_mass
        f[0] += thd**2 * (sg * gm * c - ie * s) + 2.0 * thd * ied * c
        f[1] += thd**2 * (sg * gm * s + ie * c) + 2.0 * thd * ied * s
        f[k] -= 2.0 * thd * (eta @ modal_mass @ etad) + g * (sg * gm * c - ie * s)
        u_ax, v_n = vx * c + vy * s, -vx * s + vy * c
        normal = qs * (
            u_ax**2 * sg * (p.lift_slope[j, :n] @ eta)
            - u_ax * (v_n * p.lift[j] + sg * thd * p.lift_moment[j] + p.lift_phi[j, :n] @ etad)
        )
        moment = qs * (
            u_ax**2 * sg * (p.lift_x_slope[j, :n] @ eta)
            - u_ax
            * (v_n * p.lift_moment[j] + sg * thd * p.lift_inertia[j] + p.lift_x_phi[j, :n] @ etad)
        )
        f[0] -= normal * s
        f[1] += normal * c
        f[k] += sg * moment
        f[sl] += (
            thd**2 * m_eta
            - p.modal_stiff[j, :n, :n] @ eta
            - p.modal_damp[j, :n, :n] @ etad
            - g * c * inertia
        )
        f[sl] += qs * (
            u_ax**2 * sg * (p.lift_phi_slope[j, :n, :n] @ eta)
            - u_ax
            * (
                v_n * p.lift_phi[j, :n]
                + sg * thd * p.lift_x_phi[j, :n]
                + p.lift_phi_phi[j, :n, :n] @ etad
            )
        )
        off += n
    cd = p.drag_cd[0, 0]  # a constant drag coefficient (no Mach tables, no wind here)
    if cd > 0.0:
        speed = math.hypot(vx, vy)
        f[0] -= qs * cd * speed * vx
        f[1] -= qs * cd * speed * vy
    m_joint = _joint_moment(q[3] - q[2] - p.joint_offsets[0], p.joint_tables[0])
    m_joint += p.joint_dampings[0] * (qd[3] - qd[2])
    f[2] += m_joint
    f[3] -= m_joint
    if thrust_on > 0.0:
        n0 = n_modes[0]
        sg = p.side[0]
        eta = q[4 : 4 + n0]
        u_tip = p.tip_phi[0, :n0] @ eta
        rel = sg * (p.tip_slope[0, :n0] @ eta) + p.misalignment_amplitude * math.sin(
            p.misalignment_frequency * t
        )
        force = p.thrust_table[1, 0]
        f[0] += force * math.cos(q[2] + rel)
        f[1] += force * math.sin(q[2] + rel)
        f[2] += sg * p.length[0] * force * math.sin(rel) - u_tip * force * math.cos(rel)
        f[4 : 4 + n0] += p.tip_phi[0, :n0] * force * math.sin(rel)
    return np.concatenate((qd, np.linalg.solve(mass, f)))
