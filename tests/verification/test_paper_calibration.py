"""The built-in example's single lift scale reproduces the paper's divergence speed.

Paper Table 5: 2475 m/s with two bending modes per section and K = 6e5 N m/rad. The
reconstructed slender-body distribution is scaled by ``LIFT_SCALE`` (``paper_case.py``);
with it the linearised straight flight (gravity and thrust off, linear joint) must be
stable at 2450 m/s and have a real positive root at 2500 m/s. The Jacobian is taken by
central differences here; the stability analysis proper has its own exact linearisation.
"""

from __future__ import annotations

import numpy as np

from slenderflight.dynamics import rhs
from slenderflight.simulation import initial_state

from conftest import make_model


def _largest_real_root(speed: float) -> float:
    model = make_model(
        2,
        joint={"freeplay_total_deg": 0.0},
        thrust={"force": 0.0},
        gravity=0.0,
        initial={"speed": speed, "launch_angle_deg": 0.0},
    )
    y0 = initial_state(model)
    n = y0.size
    jac = np.zeros((n, n))
    for i in range(n):
        h = 1e-6 * max(1.0, abs(y0[i]))
        e = np.zeros(n)
        e[i] = h
        jac[:, i] = rhs(0.0, y0 + e, 0.0, model.arrays) - rhs(0.0, y0 - e, 0.0, model.arrays)
        jac[:, i] /= 2 * h
    eig = np.linalg.eigvals(jac)
    real = eig[np.abs(eig.imag) < 1e-9].real
    return float(real.max())


def test_divergence_brackets_paper_value():
    """Stable (no positive real root) at 2450 m/s, divergent at 2500 m/s."""
    assert _largest_real_root(2450.0) < 1e-6
    assert _largest_real_root(2500.0) > 0.1
