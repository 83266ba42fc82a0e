"""Integrators of one smooth flight segment; nothing else calls an ODE solver.

A segment runs from ``t0`` to ``t_bound`` with the thrust on or off and a fixed set of
events, and ends at ``t_bound`` or at the first terminal event. Two interchangeable
back-ends produce the same :class:`Segment`:

* ``compiled`` - step control, dense output, event location and sampling all in one
  Numba-compiled loop (:mod:`slenderflight.integrate.compiled`), with the explicit DOP853
  (:mod:`~slenderflight.integrate.dop853`, the default) or the implicit Radau IIA
  (:mod:`~slenderflight.integrate.radau`); their shared parts are in
  :mod:`~slenderflight.integrate.common`;
* ``scipy`` - :func:`scipy.integrate.solve_ivp` with any of its methods, the independent
  reference (:mod:`slenderflight.integrate.reference`).

Event indices, shared by both: 0 ground impact (altitude crossing zero downwards, terminal),
1 validity margin (terminal), 2 apogee (vertical speed crossing zero downwards, recorded, not
terminal), 3... joint dead-band boundaries (terminal).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

GROUND, VALIDITY, APOGEE, FIRST_BOUNDARY = 0, 1, 2, 3


@dataclass(frozen=True)
class Segment:
    """What one segment integration returns.

    ``t``/``y`` are the samples inside the segment (grid points and the end point when it is
    a grid point), views of the flight's sample rows up to row ``k_end`` (exclusive);
    ``apogee_t``/``apogee_y`` the apogees met; ``event`` the index of the
    terminal event that ended it (-1 if it reached ``t_bound``), at ``t_end``/``y_end``.
    ``paused`` means the integrator returned early (for progress reports); resuming from
    ``t_end``, ``y_end`` with ``first_step = last_step`` continues the same step sequence
    with DOP853 (Radau restarts its Jacobian and step controller there).
    """

    t: np.ndarray
    y: np.ndarray
    apogee_t: np.ndarray
    apogee_y: np.ndarray
    event: int
    t_end: float
    y_end: np.ndarray
    n_rhs: int
    failed: str = ""
    last_step: float = 0.0
    paused: bool = False
    k_end: int = 0


def sample_rows(samples: np.ndarray, t0: float, n: int, out: np.ndarray | None = None):
    """``(out, k_start)``: the flight's sample rows (a new ``(samples.size, n)`` buffer when
    ``out`` is None) and the index of the first grid time after ``t0`` (a bisection)."""
    if out is None:
        out = np.empty((samples.size, n))
    elif out.shape != (samples.size, n):
        raise ValueError(f"sample buffer of shape {out.shape}; expected {(samples.size, n)}")
    return out, int(np.searchsorted(samples, t0, side="right"))
