"""Before a flight: a lower bound of its cost, and a warning when it is large.

:func:`estimated_cost` bounds the work from what the integrator must resolve (the top
structural mode against DOP853's stability limit, the thrust misalignment's period) over
the span the flight can last; :func:`warn_if_slow` turns a large bound into a
:class:`SlowFlightWarning` that names the cause. :func:`slenderflight.simulation.simulate`
calls it before every flight.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from slenderflight.assembly import Model


class SlowFlightWarning(UserWarning):
    """A flight whose estimated cost is large for the chosen method (see :func:`warn_if_slow`)."""


#: DOP853's stability limit along the imaginary axis, |h lambda| <= 5.96 (from its
#: stability function R(z) = 1 + z b^T (I - z A)^-1 1; 6.39 on the negative real axis).
DOP853_IMAGINARY_LIMIT = 5.96
#: Right-hand-side evaluations per second assumed for the estimate, per state component
#: (1.3-1.5 us per evaluation at 12 states on this project's 2-core machine).
_EVALUATIONS_PER_SECOND_12 = 7e5
#: Estimated wall time above which simulate warns [s].
SLOW_FLIGHT_SECONDS = 300.0


def estimated_cost(model: Model, opts) -> dict[str, float]:
    """A lower bound of a flight's cost from what must be resolved, before flying it.

    * the span: ``max_time``, or less where gravity brings the vehicle down sooner (a
      vertical shot with the whole thrust impulse: ``burn + v_max / g`` plus the fall from
      the apex and the initial altitude);
    * an explicit method needs ``omega_top h <= 5.96`` on the undamped top structural mode
      (its cantilever frequency, the highest of both sections), over the whole span;
    * any method needs at least two steps per period of the thrust misalignment during the
      burn (DOP853 takes 3-8 at rtol 1e-7).

    Returns the span, the step floor of the piece that costs most and what sets it
    (``cause``: "structure" or "thrust"; "" when nothing does), the evaluations (12 per step)
    and the wall time they imply.
    """
    case = model.case
    span = opts.max_time
    g = case.gravity
    if g > 0.0:
        mass = float(np.sum(model.arrays.mass))
        impulse_speed = case.thrust.force * min(case.thrust.burn_time, span) / mass
        v_up = max(case.initial.speed * math.sin(math.radians(case.initial.launch_angle_deg)), 0)
        v_max = v_up + impulse_speed
        fall = math.sqrt(2.0 * (case.initial.altitude + v_max**2 / (2.0 * g)) / g)
        span = min(span, case.thrust.burn_time + v_max / g + fall)
    omega_top = max((float(np.max(m.frequencies)) for m in model.modes if m.n_modes), default=0.0)
    pieces = {}  # what sets a step floor: (duration, floor)
    if opts.method in ("DOP853", "RK45") and omega_top > 0.0:  # "auto" leaves the floor
        pieces["structure"] = (span, DOP853_IMAGINARY_LIMIT / omega_top)
    omega = case.thrust.misalignment_frequency
    if case.thrust.force > 0.0 and case.thrust.misalignment_amplitude_deg != 0.0 and omega > 0:
        pieces["thrust"] = (min(case.thrust.burn_time, span), math.pi / omega)
    steps = {name: duration / floor for name, (duration, floor) in pieces.items()}
    cause = max(steps, key=steps.get) if steps else ""
    evaluations = 12.0 * sum(steps.values())
    per_second = _EVALUATIONS_PER_SECOND_12 * 12.0 / model.layout.n_state
    return {
        "span_s": span,
        "step_floor_s": pieces[cause][1] if cause else math.inf,
        "evaluations": evaluations,
        "wall_time_s": evaluations / per_second,
        "omega_top": omega_top,
        "cause": cause,
    }


def warn_if_slow(model: Model, opts) -> None:
    """Warn (:class:`SlowFlightWarning`) before a flight estimated to take more than
    :data:`SLOW_FLIGHT_SECONDS`, naming what makes it slow and what to change."""
    cost = estimated_cost(model, opts)
    if cost["wall_time_s"] <= SLOW_FLIGHT_SECONDS:
        return
    if cost["cause"] == "structure":
        why = (
            f"the top structural mode ({cost['omega_top']:.3g} rad/s) holds the explicit "
            f"{opts.method} to steps below {cost['step_floor_s']:.2g} s; "
            "method = 'Radau' (implicit) is not held by it, or use fewer modes"
        )
    else:
        why = (
            f"the thrust misalignment ({model.case.thrust.misalignment_frequency:.3g} rad/s) "
            f"needs steps below {cost['step_floor_s']:.2g} s during the burn"
        )
    warnings.warn(
        f"this flight is estimated to take more than {cost['wall_time_s']:.3g} s "
        f"({cost['evaluations']:.3g} right-hand-side evaluations over up to "
        f"{cost['span_s']:.3g} s of flight): {why}; solver.max_wall_time bounds it",
        SlowFlightWarning,
        stacklevel=3,
    )
