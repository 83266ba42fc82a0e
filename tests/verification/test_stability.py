"""Linear stability versus airspeed: checks against independent results.

* U = 0: the non-zero roots are the structure's free-free frequencies, computed here with
  the core issue's method (central-difference stiffness, ``tests/conftest.py``).
* Rigid two-body vehicle (zero modes): the divergence speed against the closed form from the
  steady pull-up (Jordan chain of the flight-path root): in a steady manoeuvre at unit pitch
  rate, the normal-force balance and the two pitch-moment balances about the joint,

      m U = P (a1 L1 + a2 L2) + P (Ma1 - Ma2) / U
     -G1 U = -P a1 Ma1 - P Ja1 / U + K (a2 - a1)
      G2 U =  P a2 Ma2 - P Ja2 / U - K (a2 - a1)        (P = rho S U^2 / 2)

  have a solution (a1, a2) only where the 3x3 determinant of coefficients and right-hand
  side vanishes: a quadratic in P. That is the loss of static stability of the free,
  flexible vehicle, i.e. divergence.
* The linear model's response to a small perturbation against the nonlinear simulation.
* Convergence of the divergence speed with the number of modes.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

import slenderflight as sf
from slenderflight.dynamics import rhs
from slenderflight.linearize import full_jacobian, linearize, reference_state
from slenderflight.paper_case import paper_case_dict
from slenderflight.stability import eigen_sweep, parse_speeds, stability

from conftest import make_model, structural_frequencies


def test_complex_step_matches_finite_differences():
    """The complex-step Jacobian agrees with a Richardson-extrapolated central difference."""
    model = make_model(2, joint={"freeplay_total_deg": 0.0})
    arrays = model.arrays._replace(gravity=0.0)  # a linear spring: no dead band
    y0 = reference_state(model, 900.0)
    exact = full_jacobian(arrays, y0)
    n = y0.size
    approx = np.empty((n, n))
    for k in range(n):
        h = 1e-4 * max(1.0, abs(y0[k]))
        e = np.zeros(n)
        e[k] = 1.0

        def d(step, k=k, e=e):
            return (rhs(0.0, y0 + step * e, 0.0, arrays) - rhs(0.0, y0 - step * e, 0.0, arrays)) / (
                2 * step
            )

        approx[:, k] = (4 * d(h / 2) - d(h)) / 3
    assert np.abs(exact - approx).max() < 1e-6 * np.abs(exact).max()


def test_zero_speed_roots_are_free_free_frequencies():
    """At U = 0 the oscillatory roots are +-i omega of the free structure.

    The rigid-body roots are zero in exact arithmetic, but they form Jordan blocks (a
    position and its rate), whose eigenvalues split by sqrt(eps |A|) under round-off of
    relative size eps in A: sqrt(eps |A|_2) = 9.3e-5 rad/s here (|A|_2 = 3.9e7). Observed:
    2.3e-5; over 200 perturbations of A by 4 eps (relative, per entry): up to 1.4e-4. The
    bound is 10 sqrt(eps |A|_2) = 9.3e-4, against the slowest structural root of 105 rad/s.
    """
    model = make_model(2, joint={"freeplay_total_deg": 0.0}, gravity=0.0)
    system = linearize(model, 0.0)
    roots = np.linalg.eigvals(system.matrix)
    oscillatory = np.abs(roots.imag) > 1.0
    assert np.abs(roots.real[oscillatory]).max() < 1e-9 * np.abs(roots).max()
    # the rigid-body roots are zero, to the round-off splitting of their Jordan blocks
    jordan_split = np.sqrt(np.finfo(float).eps * np.linalg.norm(system.matrix, 2))
    assert np.abs(roots[~oscillatory]).max() < 10.0 * jordan_split
    freq = np.sort(roots.imag[roots.imag > 1.0])
    structure = structural_frequencies(model)
    structure = np.sort(structure[structure > 1.0])
    np.testing.assert_allclose(freq, structure, rtol=1e-8)


def _closed_form_rigid(model: sf.Model) -> list[float]:
    a = model.arrays
    l1, l2 = a.lift
    m1, m2 = a.lift_moment
    j1, j2 = a.lift_inertia
    g1, g2 = a.first_moment
    k = model.case.joint.stiffness
    q = 0.5 * model.case.aerodynamics.density * a.reference_area
    beta = [a.mass.sum() - q * (m1 - m2), -g1 + q * j1, g2 + q * j2]

    def det(p):
        return np.linalg.det(
            [[p * l1, p * l2, beta[0]], [-p * m1 - k, k, beta[1]], [k, p * m2 - k, beta[2]]]
        )

    coeffs = np.polyfit([0.0, 1e5, 2e5], [det(0.0), det(1e5), det(2e5)], 2)
    return sorted(
        np.sqrt(p.real / q) for p in np.roots(coeffs) if abs(p.imag) < 1e-9 and p.real > 0
    )


@pytest.mark.parametrize(("scale", "stiffness"), [(1.0, 6e5), (1.0, 6e4)])
def test_rigid_divergence_closed_form(scale, stiffness):
    """Zero modes, linear spring: divergence speed to 1e-6 of the closed form."""
    d = paper_case_dict(0, scale=scale)
    d["joint"] = {"stiffness": stiffness}
    model = sf.assemble(sf.case_from_dict(d))
    expected = [u for u in _closed_form_rigid(model) if u > 10.0]
    assert len(expected) == 1
    result = stability(model, np.arange(10.0, 4001.0, 10.0))
    found = result.first("divergence")
    assert found is not None
    assert found.speed == pytest.approx(expected[0], rel=1e-6)


def test_linear_response_matches_nonlinear():
    """A 0.02 deg joint perturbation at 1000 m/s: the linear model (expm) and the nonlinear
    simulation give the same joint angle over 0.3 s to 0.5 % of its amplitude."""
    speed = 1000.0
    model = make_model(
        1,
        joint={"freeplay_total_deg": 0.0},
        thrust={"force": 0.0},
        gravity=0.0,
        initial={"speed": speed, "launch_angle_deg": 0.0, "joint_angle_deg": 0.02},
    )
    traj = sf.simulate(model, rtol=1e-11, atol=1e-13, max_time=0.3, sample_rate=1000.0)
    system = linearize(model, speed)
    names = system.state_names
    x0 = np.zeros(len(names))
    x0[names.index("alpha2")] = np.radians(0.02)  # theta2 = 0.02 deg, flight path unchanged
    times = traj.t[::10]
    linear = np.array([sla.expm(system.matrix * t) @ x0 for t in times])
    joint_linear = linear[:, names.index("alpha2")] - linear[:, names.index("alpha1")]
    joint_nonlinear = traj.derived()["joint_angle"][::10]
    amplitude = np.abs(joint_nonlinear).max()
    assert np.abs(joint_linear - joint_nonlinear).max() < 5e-3 * amplitude


def test_divergence_converges_with_modes():
    """Table 5 study: the divergence speed settles as modes are added (2475 m/s at two)."""
    speeds = np.arange(1500.0, 3501.0, 25.0)
    found = []
    for n in (1, 2, 3, 4):
        result = stability(sf.assemble(sf.paper_case(n)), speeds)
        found.append(result.first("divergence").speed)
    assert found[1] == pytest.approx(2475.0, abs=1.0)
    steps = np.abs(np.diff(found))
    assert steps[2] < steps[0] / 10


def test_branches_are_continuous():
    """Tracked branches change little between neighbouring speeds (no sort-induced jumps).

    The largest step, 0.176 of the root's size, is the rigid-pitch pair meeting the real
    axis at divergence (2475 m/s, a square-root branch point, between grid points 2470 and
    2480); it is set by the grid, not by round-off (the roots there are conditioned to
    ~1e-8), so it is the same with every allowed version. A swap with the nearest other
    root would be a step of at least 0.26 there, and of order 1 elsewhere."""
    sweep = eigen_sweep(make_model(2), np.arange(0.0, 3001.0, 10.0))
    jumps = np.abs(np.diff(sweep.eigenvalues, axis=0))
    size = np.abs(sweep.eigenvalues[1:]) + 10.0
    assert (jumps / size).max() < 0.2
    assert {"rigid pitch", "joint", "bending 1", "bending 2"} <= set(sweep.labels)


def test_slack_joint_diverges_at_any_speed():
    """With K = 0 (joint slack) the forward section, its nose lift ahead of the free hinge,
    is statically unstable at every speed: a positive real root from the lowest speed on,
    reported as an onset below the swept range (not as 'none')."""
    result = stability(make_model(2), np.arange(10.0, 4001.0, 20.0), joint_stiffness=0.0)
    crit = result.first("divergence")
    assert crit is not None and crit.below_range and crit.speed == 10.0
    real = result.sweep.eigenvalues.real.max(axis=1)
    assert np.all(real > 0)


@pytest.mark.parametrize("text", ["0:100", "5:1:1", "0:10:-1", "a,b", "3,2"])
def test_bad_speed_grid(text):
    """Malformed speed grids give a clear message."""
    with pytest.raises(ValueError, match="speeds"):
        parse_speeds(text)


def test_flutter_and_divergence_locator_on_a_known_system():
    """The locator on a synthetic system with known onsets: a pair (U - 1234.5) / 100 +- 40i
    (flutter at 1234.5 m/s, 40 rad/s) and a real root (U - 2222.2) / 50 (divergence)."""
    from slenderflight.stability import EigenSweep, locate_critical

    def matrix_at(u):
        a = (u - 1234.5) / 100.0
        return np.array([[a, -40.0, 0.0], [40.0, a, 0.0], [0.0, 0.0, (u - 2222.2) / 50.0]])

    speeds = np.arange(10.0, 3001.0, 10.0)
    vals = []
    for u in speeds:
        lam = np.linalg.eigvals(matrix_at(u))
        vals.append(sorted(lam, key=lambda z: (abs(z.imag) < 1e-12, z.imag)))
    sweep = EigenSweep(
        speeds=speeds,
        eigenvalues=np.array(vals),
        shapes=np.zeros((speeds.size, 3, 3), complex),
        state_names=("a", "b", "c"),
        labels=("pair-", "pair+", "real"),
        joint_stiffness=0.0,
    )
    found = {c.kind: c for c in locate_critical(sweep, matrix_at)}
    assert found["flutter"].speed == pytest.approx(1234.5, abs=0.01)
    assert found["flutter"].frequency == pytest.approx(40.0, rel=1e-9)
    assert found["divergence"].speed == pytest.approx(2222.2, abs=0.01)


def test_gravity_and_thrust_are_selectable():
    """With gravity the flight-path root is no longer exact: Y_rate stays a state; thrust adds
    its follower terms. Both change the matrix and keep it finite."""
    model = make_model(2, joint={"freeplay_total_deg": 0.0})
    base = linearize(model, 800.0)
    grav = linearize(model, 800.0, gravity=True)
    thr = linearize(model, 800.0, thrust=True, gravity=True)
    assert base.flight_path_removed and not grav.flight_path_removed
    assert "Y_rate" in grav.state_names and "Y_rate" not in base.state_names
    assert grav.matrix.shape[0] == base.matrix.shape[0] + 1
    assert np.all(np.isfinite(grav.matrix)) and np.all(np.isfinite(thr.matrix))
    assert thr.state_names == grav.state_names
    assert np.abs(thr.matrix - grav.matrix).max() > 1e-6
