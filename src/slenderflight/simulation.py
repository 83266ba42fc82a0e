"""simulate(model) -> Trajectory: time integration until ground impact.

The flight is integrated as a sequence of smooth segments. A segment ends at

* a joint dead-band boundary ``delta = +-h`` (located as an event; the integration restarts
  there with the joint law of the next region, so the piecewise-linear law is integrated
  exactly rather than smoothed),
* burn-out (a fixed time: the segment ends there and the thrust is switched off),
* ground impact (altitude of the joint back to zero, moving down),
* a validity limit (joint angle, angle of attack or tip deflection beyond the solver limits),
* the maximum time.

Samples are taken at the requested rate from the integrator's dense output and at every event;
the apogee (vertical speed of the joint crossing zero downwards) is located as a non-terminal
event, so the maximum height is exact rather than the largest sample.
"""

from __future__ import annotations

import math
import signal
import threading
import time as _time
import warnings
from collections.abc import Callable
from contextlib import contextmanager
from functools import partial

import numpy as np

from slenderflight.assembly import Model
from slenderflight.integrate import FIRST_BOUNDARY, GROUND, VALIDITY, compiled, reference
from slenderflight.integrate.common import validity_margin
from slenderflight.io import solver_with
from slenderflight.joint import boundaries, region_name, region_of, regions_of
from slenderflight.results import Event, Status, Trajectory


def initial_state(model: Model) -> np.ndarray:
    """The state vector at t = 0 from the case's initial conditions."""
    init = model.case.initial
    lay = model.layout
    y = np.zeros(lay.n_state)
    gamma = math.radians(init.launch_angle_deg)
    y[lay.Y] = init.altitude
    y[2] = init.pitch_rad
    y[3] = init.pitch_rad + math.radians(init.joint_angle_deg)
    y[lay.rate(lay.X)] = init.speed * math.cos(gamma)
    y[lay.rate(lay.Y)] = init.speed * math.sin(gamma)
    y[lay.rate(2)] = init.pitch_rate
    y[lay.rate(3)] = init.pitch_rate
    for field, offset in (("modal_displacement", 0), ("modal_velocity", lay.n_dof)):
        values = getattr(init, field)
        if values is None:
            continue
        for j in range(2):
            sl = lay.eta(j)
            y[sl.start + offset : sl.stop + offset] = values[j]
    return y


def limit_name(y: np.ndarray, model: Model, limits: np.ndarray) -> str:
    """Which validity limit a state violates most (for the stop message)."""
    p, lay = model.arrays, model.layout
    nd = lay.n_dof
    if not np.all(np.isfinite(y)):
        return "non-finite state"
    ratios = {"joint angle": abs(y[3] - y[2] - p.joint_offset) / limits[0]}
    v = y[nd : nd + 2]
    for j in range(2):
        th = y[2 + j]
        e = np.array([math.cos(th), math.sin(th)])
        n = np.array([-math.sin(th), math.cos(th)])
        if v @ v > 1.0:  # as in validity_margin: no angle of attack below 1 m/s
            alpha = abs(math.atan2(-(v @ n), v @ e))
            ratios[f"angle of attack of section {j + 1}"] = alpha / limits[1]
        eta = y[lay.eta(j)]
        tip = abs(float(eta @ p.tip_phi[j, : eta.size]))
        ratios[f"tip deflection of section {j + 1}"] = tip / (limits[2] * p.length[j])
    return max(ratios, key=ratios.get)


def simulate(
    model: Model,
    *,
    backend: str | None = None,
    method: str | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    max_time: float | None = None,
    sample_rate: float | None = None,
    max_wall_time: float | None = None,
    y0: np.ndarray | None = None,
    progress: Callable[[float], None] | None = None,
    rhs_function: Callable | None = None,
) -> Trajectory:
    """Fly ``model`` from its initial state until ground impact or ``max_time``.

    Options left at None take the case's ``[solver]`` values; the others are validated
    against the same ranges (a :class:`~slenderflight.io.CaseError` names the field).
    ``backend`` is ``"compiled"`` (``method`` DOP853 or Radau, in compiled code) or
    ``"scipy"`` (``solve_ivp`` with ``method``). ``progress`` is called with the simulated
    time every few thousand steps. ``rhs_function`` (SciPy
    back-end only) replaces the right-hand side with another implementation of the same
    signature as :func:`slenderflight.dynamics.rhs`, e.g. a benchmark baseline.

    The flight stops with a status and keeps what it computed when it runs past
    ``max_wall_time`` seconds (:attr:`Status.WALL_TIME`, checked every few thousand steps)
    or is interrupted with Ctrl-C (:attr:`Status.INTERRUPTED`; with the compiled back-end
    in the main thread the first Ctrl-C stops at the next pause, a second one at once).
    A :class:`SlowFlightWarning` is issued before a flight whose estimated cost is large.
    """
    # keyword options are checked against the [solver] schema's ranges
    opts = solver_with(
        model.case.solver,
        backend=backend,
        method=method,
        rtol=rtol,
        atol=atol,
        max_time=max_time,
        sample_rate=sample_rate,
        max_wall_time=max_wall_time,
    )
    backend, method, rtol, atol = opts.backend, opts.method, opts.rtol, opts.atol
    t_max, rate = opts.max_time, opts.sample_rate
    # the angle-of-attack limit guards the linear aerodynamics; in vacuum it means nothing
    alpha_limit = math.radians(opts.max_angle_of_attack_deg)
    limits = np.array(
        [
            math.radians(opts.max_joint_angle_deg),
            alpha_limit if model.case.aerodynamics.enabled else math.inf,
            opts.max_tip_deflection_ratio,
        ]
    )
    if backend == "compiled":
        if rhs_function is not None:
            raise ValueError("rhs_function needs backend='scipy'")
        run = partial(compiled.run_segment, method=method)
    else:
        extra = {} if rhs_function is None else {"rhs_function": rhs_function}
        run = partial(reference.run_segment, method=method, progress=progress, **extra)
    warn_if_slow(model, opts)
    p = model.arrays
    half_width = p.joint_half_width
    y = initial_state(model) if y0 is None else np.array(y0, dtype=float)
    nd = model.layout.n_dof
    grid = sample_grid(t_max, rate)
    # every grid sample of the flight, written in place by the segments (row k at grid[k])
    rows = np.empty((grid.size, y.size))
    rows[0] = y
    k_done = 1  # grid rows written so far
    burn = model.burn_time

    t = 0.0
    region = _region(y, nd, p)
    thrust_on = 1.0 if burn > 0.0 else 0.0
    times, states = [], []  # apogees, events and end states: off the grid
    events: list[Event] = []
    n_rhs = 0
    n_switches = 0
    first_step = None
    status, message = Status.MAX_TIME, Status.MAX_TIME.value
    start = _time.perf_counter()
    deadline = math.inf if opts.max_wall_time is None else start + opts.max_wall_time

    def stop_here(stop: Status, detail: str) -> tuple[Status, str]:
        times.append(np.array([t]))
        states.append(y[None, :])
        return stop, f"{stop.value} at t = {t:.6g} s{detail}"

    if validity_margin(y, p, limits) <= 0.0:
        what = limit_name(y, model, limits)
        events.append(Event(0.0, "limit", what))
        status = Status.LIMIT
        message = f"{status.value}: {what} already in the initial state (see [solver] max_*)"
    with _interrupts(enabled=backend == "compiled") as interrupted:
        while status is not Status.LIMIT:
            if interrupted():
                status, message = stop_here(Status.INTERRUPTED, "; the flight so far is kept")
                break
            if n_rhs and _time.perf_counter() > deadline:  # after at least one segment
                status, message = stop_here(
                    Status.WALL_TIME, f" after {opts.max_wall_time:g} s of wall time"
                )
                break
            t_bound = burn if (thrust_on and burn < t_max) else t_max
            watch = boundaries(region, half_width)
            try:
                seg = run(
                    model,
                    t,
                    y,
                    t_bound,
                    thrust_on,
                    rtol=rtol,
                    atol=atol,
                    first_step=first_step,
                    samples=grid,
                    limits=limits,
                    watch=watch,
                    out=rows,
                )
            except KeyboardInterrupt:  # the SciPy back-end: the segment is lost whole
                status, message = stop_here(Status.INTERRUPTED, "; the flight so far is kept")
                break
            k_done = seg.k_end
            n_rhs += seg.n_rhs
            times.append(seg.apogee_t)
            states.append(seg.apogee_y)
            events += [Event(float(ta), "apogee") for ta in seg.apogee_t]
            if progress is not None:
                progress(seg.t_end)
            if seg.failed:
                times.append(np.array([seg.t_end]))
                states.append(seg.y_end[None, :])
                status = Status.FAILED
                message = f"{status.value} at t = {seg.t_end:.6g} s: {seg.failed}"
                break
            t, y = seg.t_end, seg.y_end
            if seg.paused:
                first_step = seg.last_step
                continue
            if seg.event >= 0:
                times.append(np.array([t]))
                states.append(y[None, :])
            if seg.event == GROUND:
                events.append(Event(t, "impact"))
                status, message = Status.IMPACT, Status.IMPACT.value
                break
            if seg.event == VALIDITY:
                what = limit_name(y, model, limits)
                events.append(Event(t, "limit", what))
                status = Status.LIMIT
                message = f"{status.value}: {what} at t = {t:.6g} s (see [solver] max_*)"
                break
            if seg.event >= FIRST_BOUNDARY:
                new_region = watch[seg.event - FIRST_BOUNDARY][2]
                events.append(
                    Event(
                        t,
                        "contact",
                        f"{region_name(region)} -> {region_name(new_region)}",
                        new_region,
                    )
                )
                region = new_region
                # restart with a short first step so that a brief excursion into the new
                # region is resolved by the step sequence rather than stepped over
                first_step = _restart_step(t_bound - t)
                n_switches += 1
                if n_switches > opts.max_switches:
                    status, message = Status.MAX_SWITCHES, Status.MAX_SWITCHES.value
                    break
                continue
            # reached t_bound
            if thrust_on and t_bound == burn and burn < t_max:
                thrust_on = 0.0
                events.append(Event(t, "burnout"))
                times.append(np.array([t]))
                states.append(y[None, :])
                region = _region(y, nd, p)
                first_step = _restart_step(t_max - t)
                continue
            times.append(np.array([t]))  # the end state, also when max_time is off the grid
            states.append(y[None, :])
            status, message = Status.MAX_TIME, Status.MAX_TIME.value
            break

    # the grid rows written, then the off-grid rows; a part of the buffer is copied once
    t_all = np.concatenate([grid[:k_done], *times])
    y_all = np.concatenate([rows[:k_done], *states])
    del rows
    t_all, unique = np.unique(t_all, return_index=True)
    y_all = y_all[unique]
    regions = regions_of(*_deflection_and_rate(y_all, nd, p), p.joint_half_width)
    return Trajectory(
        model=model,
        t=t_all,
        y=y_all,
        region=regions,
        events=tuple(sorted(events, key=lambda e: e.t)),
        status=status,
        message=message,
        n_rhs=n_rhs,
        wall_time=_time.perf_counter() - start,
        solver={"backend": backend, "method": method, "rtol": rtol, "atol": atol},
    )


def sample_grid(t_max: float, rate: float) -> np.ndarray:
    """The output times ``0, 1/rate, 2/rate, ... <= t_max``."""
    grid = np.arange(0.0, t_max + 0.5 / rate, 1.0 / rate)
    return grid[grid <= t_max]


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
    if opts.method in ("DOP853", "RK45") and omega_top > 0.0:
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


@contextmanager
def _interrupts(enabled: bool):
    """Within the block, the first SIGINT sets a flag (read by calling the yielded function)
    instead of raising, so that a compiled flight stops at its next pause with what it has;
    a second SIGINT raises KeyboardInterrupt. Only in the main thread and only over Python's
    default handler; otherwise the block runs unchanged."""
    flag = []
    installed = False
    previous = None
    if enabled and threading.current_thread() is threading.main_thread():
        previous = signal.getsignal(signal.SIGINT)
        if previous is signal.default_int_handler:

            def handler(signum, frame):
                if flag:
                    raise KeyboardInterrupt
                flag.append(signum)

            signal.signal(signal.SIGINT, handler)
            installed = True
    try:
        yield lambda: bool(flag)
    finally:
        if installed:
            signal.signal(signal.SIGINT, previous)


def _deflection_and_rate(y: np.ndarray, nd: int, p):
    """Joint deflection from its neutral angle and its rate, of one state or of rows."""
    return y[..., 3] - y[..., 2] - p.joint_offset, y[..., nd + 3] - y[..., nd + 2]


def _region(y: np.ndarray, nd: int, p) -> int:
    return region_of(*_deflection_and_rate(y, nd, p), p.joint_half_width)


def _restart_step(span: float) -> float | None:
    """First step after a restart: short, but never longer than the remaining span."""
    return min(1e-5, 0.5 * span) if span > 0 else None
