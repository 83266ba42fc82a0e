"""Discrete 1 - cos gusts along the body (docs/model.md, section 5).

References: the gust's generalised forces integrated here independently (a composite
Gauss rule of its own, broken where the strips meet the gust's ends, of the strip theory's
``1/2 rho S U L_alpha(x) W_n(x)`` against the sections' lift tables and modes), and the
response of the linearised model to them with the convection delay written out strip by
strip.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate

import slenderflight as sf
from slenderflight.dynamics import mass_matrix_and_forces, rhs
from slenderflight.linearize import full_jacobian

from conftest import case_dict

pytestmark = pytest.mark.numerics

GUST = {"start": 30.0, "length": 20.0, "amplitude": 2.0, "direction_deg": 90.0}


def gust_speed(z, gust):
    """The 1 - cos profile at ``z`` [m/s]."""
    r = (z - gust["start"]) / gust["length"]
    return np.where((r > 0) & (r < 1), 0.5 * gust["amplitude"] * (1 - np.cos(2 * np.pi * r)), 0.0)


def gust_forces(model: sf.Model, y: np.ndarray, gust: dict, across: str) -> np.ndarray:
    """Generalised forces of ``gust`` at state ``y``: for each section the normal load
    ``1/2 rho S U L(x) W_n(x)`` on the strip at ``R + s x e``, with its virtual work
    ``n . dR + s x dtheta + phi_i deta_i`` (the strip theory of section 5, to first order in
    the gust), by a composite Gauss rule 6 times finer than the kernel's, broken at the
    lift table's stations and at the gust's ends."""
    case, lay = model.case, model.layout
    nd = lay.n_dof
    q, qd = y[:nd], y[nd:]
    rho = case.aerodynamics.density
    area = case.aerodynamics.reference_area
    out = np.zeros(nd)
    gx, gw = np.polynomial.legendre.leggauss(8)
    for j, sg in enumerate((-1.0, 1.0)):
        th = q[2 + j]
        e, n = np.array([math.cos(th), math.sin(th)]), np.array([-math.sin(th), math.cos(th)])
        section, modes = case.sections[j], model.modes[j]
        # where the strips meet the gust's ends
        z0, dz = (q[1], sg * e[1]) if across == "altitude" else (q[0], sg * e[0])
        ends = [(gust["start"] - z0) / dz, (gust["start"] + gust["length"] - z0) / dz]
        edges = np.unique(
            np.clip(
                [*np.linspace(0.0, section.length, 101), *section.lift_slope.x, *ends],
                0.0,
                section.length,
            )
        )
        a, b = edges[:-1, None], edges[1:, None]
        x = (0.5 * (a + b) + 0.5 * (b - a) * gx).ravel()
        w = (0.5 * (b - a) * gw).ravel()
        w_n = math.sin(math.radians(gust["direction_deg"]) - th)
        load = 0.5 * rho * area * (qd[:2] @ e) * section.lift_slope.evaluate(x) * w_n
        load *= gust_speed(z0 + dz * x, gust) * w
        out[:2] += load.sum() * n
        out[2 + j] += sg * (x @ load)
        sl = lay.eta(j)
        if sl.stop > sl.start:
            out[sl] += modes.shape(x) @ load
    return out


def _mass(model, y):
    mass, _ = mass_matrix_and_forces(0.0, y, 0.0, model.arrays)
    return np.tril(mass) + np.tril(mass, -1).T


@pytest.mark.parametrize(
    ("across", "nose_in", "bound"),
    [("downrange", 0.4, 1e-8), ("altitude", 0.4, 1e-8), ("downrange", 0.1, 1e-6)],
)
def test_gust_loads_against_quadrature(across, nose_in, bound):
    """The right-hand side gains ``M^-1 Q_gust``, ``Q_gust`` from the finer quadrature
    above (broken where the strips meet the gust's ends). With the whole body inside the
    gust (nose 8 m into it, tail 3.7 m) observed relative difference 1.4e-11 and 1.2e-11,
    bound 1e-8; with the gust's start between the tail and the nose (nose 2 m into it) the
    kernel's fixed strips, which do not break at the gust's ends, give 5.9e-10 (a second
    reader found up to 4.5e-6 at other positions of a 20 m gust), bound 1e-6."""
    d = case_dict(2, gusts=[{**GUST, "across": across}], thrust={"force": 0.0})
    model = sf.assemble(sf.case_from_dict(d))
    still = model.arrays._replace(gust_on=0.0)
    lay = model.layout
    y = np.zeros(lay.n_state)
    th = math.radians(35.0 if across == "downrange" else 60.0)
    y[2], y[3] = th, th + 0.01
    y[4:8] = [0.01, -0.004, 0.008, 0.002]
    z_nose = GUST["start"] + nose_in * GUST["length"]
    if across == "downrange":
        y[0] = z_nose - 2.5 * math.cos(th)
    else:
        y[1] = z_nose - 2.5 * math.sin(th)
    y[lay.n_dof : lay.n_dof + 2] = 300.0 * math.cos(th), 300.0 * math.sin(th)
    delta = rhs(0.0, y, 0.0, model.arrays) - rhs(0.0, y, 0.0, still)
    expected = np.linalg.solve(_mass(model, y), gust_forces(model, y, GUST, across))
    nd = lay.n_dof
    assert np.abs(delta[nd:]).max() > 1e-3  # the gust acts
    assert np.allclose(delta[:nd], 0.0)
    err = np.abs(delta[nd:] - expected).max() / np.abs(expected).max()
    assert err < bound, err


def test_gust_response_against_the_linearised_model():
    """A level flight at 300 m/s without gravity, drag or thrust is a straight line; a
    0.01 m/s vertical gust 20 m long met across downrange disturbs it. The disturbance
    follows the linearised model ``d' = A d + B(t)`` (``A`` the Jacobian about the straight
    flight, ``B`` the forces above on the reference line, so each strip meets the gust
    ``x / U`` after the nose: the convection delay), integrated by SciPy. The flights differ
    from it by the nonlinear remainder, O(gust / U) = 3.3e-5 of it, and by the flights'
    own error: observed 9e-9 … 7.6e-6 of each coordinate's largest disturbance (1.1e-5 on
    the oldest allowed versions, in the second mode's rate), bound 3 gust / U = 1e-4."""
    gust = {**GUST, "amplitude": 0.01}
    d = case_dict(
        2,
        gravity=0.0,
        thrust={"force": 0.0},
        joint={"stiffness": 6.0e5, "freeplay_total_deg": 0.0},
        initial={"speed": 300.0, "launch_angle_deg": 0.0, "altitude": 100.0},
        gusts=[{**gust, "across": "downrange"}],
        solver={"max_time": 0.5},
    )
    model = sf.assemble(sf.case_from_dict(d))
    traj = sf.simulate(model, rtol=1e-11, atol=1e-13, sample_rate=400.0)
    lay = model.layout
    nd = lay.n_dof
    y_ref = traj.y[0].copy()
    jac = full_jacobian(model.arrays._replace(gust_on=0.0), y_ref)
    mass = _mass(model, y_ref)

    def reference(t):
        y = y_ref.copy()
        y[0] += 300.0 * t
        return y

    def linear(t, dy):
        force = gust_forces(model, reference(t), gust, "downrange")
        return jac @ dy + np.concatenate([np.zeros(nd), np.linalg.solve(mass, force)])

    sol = scipy.integrate.solve_ivp(
        linear,
        (0.0, 0.5),
        np.zeros(lay.n_state),
        t_eval=traj.t,
        rtol=1e-10,
        atol=1e-14,
        max_step=0.004,
    )
    disturbance = traj.y - np.array([reference(t) for t in traj.t])
    # the pitch, joint and modal coordinates and their rates
    cols = [2, 3, *range(4, nd), *range(nd + 1, 2 * nd)]
    scale = np.abs(disturbance[:, cols]).max(axis=0)
    assert scale.min() > 0.0
    err = np.abs(disturbance[:, cols] - sol.y.T[:, cols]).max(axis=0) / scale
    assert np.all(err < 3.0 * gust["amplitude"] / 300.0), err


def test_no_gust_is_today():
    """A gust the flight never meets leaves it bit for bit as without gusts."""
    base = case_dict(2, solver={"max_time": 3.0})
    far = case_dict(2, solver={"max_time": 3.0}, gusts=[{**GUST, "start": 1e5}])
    a = sf.simulate(sf.assemble(sf.case_from_dict(base)))
    b = sf.simulate(sf.assemble(sf.case_from_dict(far)))
    assert np.array_equal(a.y, b.y)


def test_gust_errors():
    """A gust's fields are validated with named errors."""
    for gust, field in (
        ({**GUST, "length": 0.5}, "gusts.0.length"),
        ({**GUST, "across": "sideways"}, "gusts.0.across"),
        ({**GUST, "gust": 1}, "gusts.0.gust"),
    ):
        with pytest.raises(sf.CaseError) as err:
            sf.case_from_dict(case_dict(2, gusts=[gust]))
        assert field in str(err.value)
