"""The SciPy back-end: :func:`scipy.integrate.solve_ivp` on the same right-hand side.

Independent of the compiled loop in everything but the model: SciPy's own step control,
dense output and event location (``brentq`` on the dense output). Any ``solve_ivp`` method
can be chosen; it is the reference the compiled back-end is tested against.
"""

from __future__ import annotations

import numpy as np

from slenderflight.dynamics import rhs
from slenderflight.integrate import APOGEE, Segment, sample_rows
from slenderflight.integrate.common import validity_margin
from slenderflight.joints import EXACT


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
    progress=None,
    rhs_function=rhs,
    out=None,
    region=EXACT,
) -> Segment:
    """One segment with ``solve_ivp``; same contract as the compiled ``run_segment``.

    ``rhs_function(t, y, thrust_on, arrays)`` replaces the package's right-hand side (the
    speed benchmark passes its plain-NumPy baseline of the same equations; it applies the
    joint law by the deflection). The package's own right-hand side holds ``region``'s law
    in the segment, as the compiled kernels do.
    """
    from scipy.integrate import solve_ivp  # imported when this back-end is used

    p = model.arrays
    nd = model.layout.n_dof

    def ground(t, y, *args):
        return y[1]

    def validity(t, y, *args):
        if progress is not None:
            progress(t)
        return validity_margin(y, p, limits)

    def apogee(t, y, *args):
        return y[nd + 1]

    ground.terminal, ground.direction = True, -1.0
    validity.terminal, validity.direction = True, -1.0
    apogee.terminal, apogee.direction = False, -1.0
    events = [ground, validity, apogee]
    for level, direction, _ in watch:
        events.append(_boundary(level, direction, p.joint_offsets[0]))
    out, k_start = sample_rows(samples, t0, len(y0), out)
    inside = samples[k_start : int(np.searchsorted(samples, t_bound, side="right"))]
    t_eval = inside if inside.size and inside[-1] == t_bound else np.append(inside, t_bound)
    sol = solve_ivp(
        rhs_function,
        (t0, t_bound),
        np.asarray(y0, float),
        method=method,
        t_eval=t_eval,
        events=events,
        rtol=rtol,
        atol=atol,
        first_step=first_step,
        args=(thrust_on, p, region) if rhs_function is rhs else (thrust_on, p),
    )
    t_out = np.asarray(sol.t, dtype=float)
    y_out = np.asarray(sol.y, dtype=float).T.reshape(t_out.size, len(y0))
    on_grid = np.isin(t_out, inside)
    k_end = k_start + int(np.count_nonzero(on_grid))  # solve_ivp returns a prefix of t_eval
    out[k_start:k_end] = y_out[on_grid]
    event, t_end, y_end = -1, t_bound, (y_out[-1] if t_out.size else np.asarray(y0))
    if sol.status == 1:
        hits = [(te[0], k) for k, te in enumerate(sol.t_events) if te.size and k != APOGEE]
        t_end, event = min(hits)
        y_end = sol.y_events[event][0]
    apo_t = np.asarray(sol.t_events[APOGEE], dtype=float)
    apo_y = np.asarray(sol.y_events[APOGEE], dtype=float).reshape(apo_t.size, len(y0))
    return Segment(
        t=samples[k_start:k_end],
        y=out[k_start:k_end],
        apogee_t=apo_t,
        apogee_y=apo_y,
        event=int(event),
        t_end=float(t_end),
        y_end=np.asarray(y_end, dtype=float),
        n_rhs=int(sol.nfev),
        failed=sol.message if sol.status == -1 else "",
        k_end=k_end,
    )


def _boundary(level: float, direction: int, offset: float):
    def crossing(t, y, *args):
        return y[3] - y[2] - offset - level

    crossing.terminal = True
    crossing.direction = float(direction)
    return crossing
