"""Whole flights against independent results: conservation, ballistics, the rigid limit.

* Energy: with aerodynamics, thrust and damping off the Lagrangian system is conservative
  (gravity, elastic and joint potentials included; the dead-band spring is a potential too).
* Ballistic: in vacuum without thrust the joint flies the parabola
  ``x = v t cos g``, ``y = v t sin g - g t^2 / 2`` (range ``v^2 sin 2g / g``).
* Rigid limit: with zero modes and a very stiff joint the two sections are one rigid body;
  compared with a 3-DOF Newton-Euler model about the centre of mass written here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp, trapezoid

import slenderflight as sf
from slenderflight.dynamics import mechanical_energy

from conftest import case_dict, make_model


def _energy_history(rtol: float, method: str) -> np.ndarray:
    model = make_model(
        1,
        joint={"freeplay_total_deg": 2.0, "offset_deg": 0.3},
        aerodynamics={"enabled": False},
        thrust={"force": 0.0},
        initial={
            "speed": 100.0,
            "launch_angle_deg": 60.0,
            "joint_angle_deg": 3.0,
            "modal_displacement": [[0.002], [-0.003]],
            "pitch_rate": 0.5,
        },
    )
    traj = sf.simulate(model, method=method, rtol=rtol, atol=rtol * 1e-3, max_time=0.5)
    assert traj.status is sf.Status.MAX_TIME
    assert traj.n_switches >= 4  # the joint crosses its dead band: the piecewise law is exercised
    return np.array([mechanical_energy(y, model.arrays) for y in traj.y])


@pytest.mark.parametrize("method", ["DOP853", "Radau", "auto"])
def test_energy_conserved_to_tolerance(method):
    """Energy drift over 0.5 s with many dead-band crossings: < 1e-9 of the total at rtol 1e-10,
    and it shrinks with the tolerance (so it is integration error, not model error). Both
    compiled methods: the implicit one's numerical damping must vanish with the tolerance."""
    tight = _energy_history(1e-10, method)
    loose = _energy_history(1e-6, method)
    drift_tight = np.abs(tight - tight[0]).max() / abs(tight[0])
    drift_loose = np.abs(loose - loose[0]).max() / abs(loose[0])
    assert drift_tight < 1e-9, drift_tight
    assert drift_tight < drift_loose


@pytest.mark.parametrize("method", ["DOP853", "Radau", "auto"])
def test_ballistic_parabola(method):
    """Vacuum, no thrust, flexible sections and freeplay: the closed-form parabola, with the
    compiled methods and auto, the default (apogee and impact located on each method's own
    dense output)."""
    v, gam = 120.0, math.radians(50.0)
    model = make_model(
        1,
        aerodynamics={"enabled": False},
        thrust={"force": 0.0},
        initial={"speed": v, "launch_angle_deg": 50.0},
    )
    traj = sf.simulate(model, method=method, rtol=1e-10, atol=1e-10)
    g = model.case.gravity
    s = traj.summary()
    assert traj.status is sf.Status.IMPACT
    assert s["range_m"] == pytest.approx(v**2 * math.sin(2 * gam) / g, rel=1e-9)
    assert s["flight_time_s"] == pytest.approx(2 * v * math.sin(gam) / g, rel=1e-9)
    assert s["max_height_m"] == pytest.approx((v * math.sin(gam)) ** 2 / (2 * g), rel=1e-7)
    t = traj.t
    np.testing.assert_allclose(traj.y[:, 0], v * math.cos(gam) * t, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(
        traj.y[:, 1], v * math.sin(gam) * t - 0.5 * g * t**2, rtol=1e-9, atol=1e-6
    )
    assert s["impact_speed_m_s"] == pytest.approx(v, rel=1e-9)


def _rigid_body_reference(case: sf.Case, t_end: float) -> np.ndarray:
    """Newton-Euler of one rigid body (both sections frozen together) about its centre of mass.

    Returns the joint position and pitch angle ``(X, Y, theta)`` at ``t_end``.
    """
    aft, fwd = case.sections
    xi = [np.linspace(-aft.length, 0.0, 4001), np.linspace(0.0, fwd.length, 4001)]
    dm = [aft.mass_at(-xi[0]), fwd.mass_at(xi[1])]
    lift = [aft.lift_slope.evaluate(-xi[0]), fwd.lift_slope.evaluate(xi[1])]
    mass = sum(trapezoid(m, x) for m, x in zip(dm, xi, strict=True))
    xcg = sum(trapezoid(m * x, x) for m, x in zip(dm, xi, strict=True)) / mass
    icg = sum(trapezoid(m * (x - xcg) ** 2, x) for m, x in zip(dm, xi, strict=True))
    rho, area, g = case.aerodynamics.density, case.aerodynamics.reference_area, case.gravity
    force, burn = case.thrust.force, case.thrust.burn_time

    def rates(t, s):
        xc, yc, th, vx, vy, w = s
        e = np.array([math.cos(th), math.sin(th)])
        n = np.array([-math.sin(th), math.cos(th)])
        vj = np.array([vx, vy]) - xcg * w * n
        u, vn = vj @ e, vj @ n
        normal = moment = 0.0
        for x, lx in zip(xi, lift, strict=True):
            f = 0.5 * rho * area * lx * (-u * (vn + x * w))
            normal += trapezoid(f, x)
            moment += trapezoid(f * (x - xcg), x)
        acc = normal * n / mass + np.array([0.0, -g])
        if t < burn:
            acc += force * e / mass
        return [vx, vy, w, acc[0], acc[1], moment / icg]

    init = case.initial
    th0 = init.pitch_rad
    gam = math.radians(init.launch_angle_deg)
    e0 = np.array([math.cos(th0), math.sin(th0)])
    n0 = np.array([-math.sin(th0), math.cos(th0)])
    vj0 = init.speed * np.array([math.cos(gam), math.sin(gam)])
    vc0 = vj0 + xcg * init.pitch_rate * n0
    s0 = [*(xcg * e0), th0, *vc0, init.pitch_rate]
    sol = solve_ivp(rates, (0.0, t_end), s0, method="DOP853", rtol=1e-11, atol=1e-11)
    xc, yc, th = sol.y[:3, -1]
    return np.array([xc - xcg * math.cos(th), yc - xcg * math.sin(th), th])


def test_rigid_limit_is_one_rigid_body():
    """Zero modes and a stiff joint: the two-body model flies as the 3-DOF rigid body
    (aerodynamics, thrust and gravity on, initial angle of attack 2 deg). The difference is
    the joint's compliance, so it must fall like 1/K: K = 1e7 -> 1e8 N m/rad.

    Observed: 5.93e-5 and 6.18e-6 (ratio 9.6, the 1/K law's 10); the same to 3 digits with
    the newest and the oldest allowed versions. These are model differences, not round-off:
    the integration at rtol 1e-11 and the 4001-point quadrature of the reference contribute
    below 1e-9, so the 1e-5 bound (the compliance at 1e8 N m/rad, with 1.6x) cannot be
    crossed by a different machine, and the 1/K check has a margin of 2."""
    t_end = 2.0
    errors = []
    for stiffness in (1e7, 1e8):
        d = case_dict(
            0,
            joint={"stiffness": stiffness, "freeplay_total_deg": 0.0},
            initial={"speed": 400.0, "launch_angle_deg": 45.0, "pitch_deg": 47.0},
        )
        case = sf.case_from_dict(d)
        traj = sf.simulate(sf.assemble(case), rtol=1e-11, atol=1e-11, max_time=t_end)
        assert traj.t[-1] == pytest.approx(t_end)
        ref = _rigid_body_reference(case, t_end)
        end = traj.y[-1]
        errors.append(
            max(np.abs(end[:2] - ref[:2]).max() / np.abs(ref[:2]).max(), abs(end[2] - ref[2]))
        )
        assert abs(end[3] - end[2]) < 1e-4
    assert errors[1] < 1e-5, errors
    assert errors[1] < errors[0] / 5.0, errors
    # the pitch motion is a real test: it changed by far more than the tolerance
    assert abs(ref[2] - math.radians(47.0)) > 1e-3
