"""One segment with a compiled kernel, from Python: the kernels' own face, for tests and
measurements of a single segment. Flights do not use it: :func:`simulate` runs the whole
flight in :func:`slenderflight.integrate.flight.fly`, which calls the same kernels.

Two kernels share one signature, one contract and the event code of
:mod:`slenderflight.integrate.common`:

* ``DOP853`` (:mod:`slenderflight.integrate.dop853`), explicit, order 8;
* ``Radau`` (:mod:`slenderflight.integrate.radau`), implicit Radau IIA of order 5,
  L-stable, with the complex-step Jacobian.

Python only prepares the arrays and wraps the result in a :class:`Segment`.
"""

from __future__ import annotations

import numpy as np

from slenderflight.integrate import Segment, dop853, radau, sample_rows
from slenderflight.joints import EXACT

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
    out=None,
    region=EXACT,
) -> Segment:
    """One segment with the compiled kernel ``method``; ``watch`` as from
    ``joint.boundaries``.

    ``samples`` is the flight's sample grid; the states at its times in ``(t0, t_bound]``
    are written into the rows of ``out`` with the same index (a new buffer when ``out`` is
    None), and the segment's ``t``/``y`` are views of them: no per-segment copy or search
    over the grid beyond a bisection. Returns after at most ``max_steps`` steps with
    ``paused=True`` so that the caller can report progress and resume. ``region`` is the
    joint law the segment holds (:func:`slenderflight.joints.joint_moment`).
    """
    out, k_start = sample_rows(samples, t0, np.size(y0), out)
    # the watched deflection levels (row 1: their kind, DEFLECTION = 0; row 2: their joint)
    levels = np.zeros((3, len(watch)))
    levels[0] = [b[0] for b in watch]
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
        k_start,
        out,
        limits,
        levels,
        directions,
        int(max_steps),
        int(region),
        0.0,
    )
    k_end, n_apo, apo_t, apo_y, event, t_end, y_end, n_rhs, code, last_h = res
    failed = "step size fell below round-off (stiff or non-finite state)" if code == 1 else ""
    return Segment(
        t=samples[k_start:k_end],
        y=out[k_start:k_end],
        apogee_t=apo_t[:n_apo].copy(),
        apogee_y=apo_y[:n_apo].copy(),
        event=int(event),
        t_end=float(t_end),
        y_end=np.asarray(y_end).copy(),
        n_rhs=int(n_rhs),
        failed=failed,
        last_step=float(last_h),
        paused=code == 2,
        k_end=int(k_end),
    )
