"""The chain's kinematics at stored samples, for the outputs (vectorised over samples; the
right-hand side's own, compiled, is in :mod:`slenderflight.dynamics`, docs/model.md
section 11): each joint's angle and rate along its direction ``c_k``, and the velocity of
each section's clamp point."""

from __future__ import annotations

import numpy as np

from slenderflight.state import StateLayout


def along(rows: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``rows @ c`` over the nonzero entries of ``c`` only, in their order: a joint's angle
    from the coordinates or its rate from their rates (``c`` from
    :func:`slenderflight.assembly.joint_direction`). For the first joint that is exactly
    the pitch difference, and it stays finite where an unrelated coordinate is not."""
    out = np.zeros(rows.shape[0])
    for i in np.flatnonzero(c):
        out += c[i] * rows[:, i]
    return out


def clamp_velocities(p, layout: StateLayout, y: np.ndarray) -> list[tuple[np.ndarray, ...]]:
    """The ground velocity ``(vx, vy)`` of each section's clamp point at the samples ``y``
    (rows of states). Sections 1 and 2 are clamped at the reference point; section ``j >=
    3`` at the tip of section ``j - 1``, whose velocity is ``P_dot + theta_dot a + u_dot(L)
    n`` with ``a = s L n - u(L) e`` (docs/model.md section 11; the compiled
    ``integrate.common.validity_margin`` takes the same velocities for its angles of
    attack)."""
    reference = (y[:, layout.rate(layout.X)], y[:, layout.rate(layout.Y)])
    out = [reference] * min(p.n_sections, 2)
    for j in range(2, p.n_sections):
        i = j - 1  # the inner section, whose tip carries section j
        vx, vy = out[i]
        th, th_dot = y[:, layout.theta(i)], y[:, layout.rate(layout.theta(i))]
        n = int(p.n_modes[i])
        eta = layout.eta(i)
        phi = p.tip_phi[i, :n]
        u = y[:, eta] @ phi
        u_dot = y[:, layout.rate(eta)] @ phi
        ex, ey, nx, ny = np.cos(th), np.sin(th), -np.sin(th), np.cos(th)
        arm = p.side[i] * p.length[i]
        ax, ay = arm * nx - u * ex, arm * ny - u * ey
        out.append((vx + th_dot * ax + u_dot * nx, vy + th_dot * ay + u_dot * ny))
    return out
