"""The compiled back-end's Python face: one segment with a Numba kernel.

Two kernels share one signature, one contract and the event code of
:mod:`slenderflight.integrate.common`:

* ``DOP853`` (:mod:`slenderflight.integrate.dop853`), explicit, order 8, the default;
* ``Radau`` (:mod:`slenderflight.integrate.radau`), implicit Radau IIA of order 5,
  L-stable, with the complex-step Jacobian.

Python only prepares the arrays and wraps the result in a :class:`Segment`.
"""

from __future__ import annotations

import numpy as np

from slenderflight.integrate import Segment, dop853, radau

KERNELS = {"DOP853": dop853.integrate_segment, "Radau": radau.integrate_segment}


def run_segment(
    model,
    t0,
    y0,
    t_bound,
    thrust_on,
    *,
    rtol,
    atol,
    first_step,
    samples,
    limits,
    watch,
    method="DOP853",
    max_steps=20_000,
) -> Segment:
    """One segment with the compiled kernel ``method``; ``watch`` as from
    ``joint.boundaries``.

    Returns after at most ``max_steps`` steps with ``paused=True`` so that the caller can
    report progress and resume.
    """
    levels = np.array([b[0] for b in watch], dtype=float)
    directions = np.array([float(b[1]) for b in watch])
    res = KERNELS[method](
        float(t0),
        np.asarray(y0, float),
        float(t_bound),
        float(thrust_on),
        model.arrays,
        float(rtol),
        float(atol),
        float(first_step or 0.0),
        samples,
        limits,
        levels,
        directions,
        float(model.arrays.joint_offset),
        int(max_steps),
    )
    n_out, out_y, n_apo, apo_t, apo_y, event, t_end, y_end, n_rhs, code, last_h = res
    failed = "step size fell below round-off (stiff or non-finite state)" if code == 1 else ""
    return Segment(
        t=samples[np.searchsorted(samples, t0, side="right") :][:n_out].copy(),
        # a view of a part would keep the whole buffer alive; a full buffer is kept as it is
        y=out_y if n_out == out_y.shape[0] else out_y[:n_out].copy(),
        apogee_t=apo_t[:n_apo].copy(),
        apogee_y=apo_y[:n_apo].copy(),
        event=int(event),
        t_end=float(t_end),
        y_end=np.asarray(y_end).copy(),
        n_rhs=int(n_rhs),
        failed=failed,
        last_step=float(last_h),
        paused=code == 2,
    )
