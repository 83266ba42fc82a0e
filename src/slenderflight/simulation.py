"""simulate(model) -> Trajectory: time integration until ground impact.

The flight is integrated as a sequence of smooth segments. A segment ends at

* a joint dead-band boundary ``delta = +-h`` (located as an event; the integration restarts
  there with the joint law of the next region, so the piecewise-linear law is integrated
  exactly rather than smoothed),
* burn-out (a fixed time: the segment ends there and the thrust is switched off),
* ground impact (altitude of the joint back to zero, moving down),
* a validity limit (joint angle, angle of attack or tip deflection beyond the solver limits),
* the maximum time.

Each segment holds its joint region's law (``docs/model.md``, section 9). Samples are taken
at the requested rate from the integrator's dense output and at every event; the apogee
(vertical speed of the joint crossing zero downwards) is located as a non-terminal event, so
the maximum height is exact rather than the largest sample.

With the compiled back-end the whole sequence runs in one compiled call
(:func:`slenderflight.integrate.flight.fly`, ``method`` auto, DOP853 or Radau); this module
enters it again at its pauses, to report progress, honour Ctrl-C, ``cancel`` and
``solver.max_wall_time``, and grow the event arrays, then turns its records into a
:class:`~slenderflight.results.Trajectory`. The SciPy back-end runs the same segments from
a Python loop (:func:`_fly_segments`), the independent reference.
"""

from __future__ import annotations

import math
import signal
import threading
import time as _time
from collections.abc import Callable
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass
from dataclasses import field as _field
from functools import partial

import numpy as np

from slenderflight.assembly import Model, joint_direction
from slenderflight.atmosphere import wind_of
from slenderflight.case import CaseError
from slenderflight.cost import warn_if_slow
from slenderflight.integrate import FIRST_BOUNDARY, GROUND, VALIDITY, flight, reference
from slenderflight.integrate.common import validity_margin
from slenderflight.io import solver_with
from slenderflight.joints import EXACT, boundaries
from slenderflight.kinematics import along, clamp_velocities
from slenderflight.results import Event, Status, Trajectory

#: steps of a segment kernel between two pauses
_MAX_STEPS = 20_000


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
    ratios = {}
    for k in range(p.n_joints):
        name = "joint angle" if p.n_joints == 1 else f"angle of joint {k + 1}"
        delta = float(joint_direction(p, k) @ y[:nd]) - p.joint_offsets[k]
        ratios[name] = abs(delta) / limits[0]
    velocities = clamp_velocities(p, lay, y[None, :])
    for j in range(p.n_sections):
        th = y[2 + j]
        e = np.array([math.cos(th), math.sin(th)])
        n = np.array([-math.sin(th), math.cos(th)])
        v = np.array([velocities[j][0][0] - wind_of(p, y[1]), velocities[j][1][0]])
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
    cancel: Callable[[], bool] | None = None,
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
    or is interrupted (:attr:`Status.INTERRUPTED`): by Ctrl-C (with the compiled back-end
    in the main thread the first Ctrl-C stops at the next pause, a second one at once) or
    when ``cancel()``, polled at the same pauses, returns True (then simulate leaves
    SIGINT alone: the caller owns it, as :func:`slenderflight.batch.simulate_many` does).
    A :class:`~slenderflight.cost.SlowFlightWarning` is issued before a flight whose estimated
    cost is large (:func:`~slenderflight.cost.estimated_cost`: from the model's Jacobian at
    the state it starts from, before the first step).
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
    if backend == "compiled" and rhs_function is not None:
        raise ValueError("rhs_function needs backend='scipy'")
    p = model.arrays
    if backend == "scipy" and p.n_joints != 1:
        raise CaseError(
            "solver.backend: the SciPy reference flies one joint; a chain needs "
            'backend = "compiled"'
        )
    if backend == "scipy" and not model.law(0).scipy_ok:
        raise CaseError(
            f"solver.backend: the SciPy reference flies the piecewise-linear joint laws; "
            f'joint.law = "{model.law(0).name}" needs backend = "compiled"'
        )
    if y0 is None and p.n_sections != 2:
        raise ValueError(
            f"a chain of {p.n_sections} sections starts from the state y0 given to simulate: "
            "the case's initial conditions are of two sections"
        )
    y = initial_state(model) if y0 is None else np.array(y0, dtype=float)
    if y.shape != (model.layout.n_state,):
        raise ValueError(f"y0 must have {model.layout.n_state} entries, got shape {y.shape}")
    regions0, memories0 = _initial_joints(y, model)
    # from the model and the state the flight starts from, before any step
    slow = warn_if_slow(model, opts, y, regions0, memories0)
    grid = sample_grid(t_max, rate)
    # every grid sample of the flight, written in place (row k holds the state at grid[k])
    rows = np.empty((grid.size, y.size))
    rows[0] = y
    run = _Run(
        model=model,
        opts=opts,
        limits=limits,
        grid=grid,
        rows=rows,
        t=0.0,
        y=y,
        regions=regions0,
        memories=memories0,
        thrust_on=1.0 if model.burn_time > 0.0 else 0.0,
        start=_time.perf_counter(),
        progress=progress,
        slow=slow,
    )
    run.law_changes.append((0.0, regions0.copy(), memories0.copy()))
    if validity_margin(y, p, limits) <= 0.0:
        what = limit_name(y, model, limits)
        run.events.append(Event(0.0, "limit", what))
        run.status = Status.LIMIT
        run.message = (
            f"{Status.LIMIT.value}: {what} already in the initial state (see [solver] max_*)"
        )
    else:
        flag = interrupt_flag() if cancel is None and backend == "compiled" else nullcontext()
        with flag as interrupted:
            interrupted = cancel or interrupted or _never
            if backend == "compiled":
                _fly_compiled(run, interrupted)
            else:
                extra = {} if rhs_function is None else {"rhs_function": rhs_function}
                scipy_method = "DOP853" if method == "auto" else method
                segment = partial(
                    reference.run_segment, method=scipy_method, progress=progress, **extra
                )
                _fly_segments(run, segment, interrupted)

    # the grid rows written, then the off-grid rows; a part of the buffer is copied once
    t_all = np.concatenate([grid[: run.k_done], *run.times])
    y_all = np.concatenate([rows[: run.k_done], *run.states])
    del rows, run.rows
    t_all, unique = np.unique(t_all, return_index=True)
    y_all = y_all[unique]
    regions, memories = _joint_histories(model, run.law_changes, t_all, y_all)
    return Trajectory(
        model=model,
        t=t_all,
        y=y_all,
        regions=regions,
        memories=memories,
        events=tuple(sorted(run.events, key=lambda e: e.t)),
        status=run.status,
        message=run.message,
        n_rhs=run.n_rhs,
        wall_time=_time.perf_counter() - run.start,
        solver={
            "backend": backend,
            "method": method,
            "rtol": rtol,
            "atol": atol,
            "implicit_segments": run.implicit_segments,
        },
    )


@dataclass
class _Run:
    """A flight in progress: its state between segments and what it has recorded."""

    model: Model
    opts: object
    limits: np.ndarray
    grid: np.ndarray
    rows: np.ndarray
    t: float
    y: np.ndarray
    regions: np.ndarray  # (n_joints,) int64: every joint's region now
    memories: np.ndarray  # (n_joints,): every joint law's memory now
    thrust_on: float
    start: float
    progress: Callable[[float], None] | None = None
    #: why the flight was estimated slow before it started ("" if it was not)
    slow: str = ""
    n_switches: int = 0
    first_step: float = 0.0
    k_done: int = 1  # grid rows written
    mode: int = 0  # method auto: explicit, implicit or explicit-only in the current segment
    implicit_segments: int = 0
    n_rhs: int = 0
    times: list = _field(default_factory=list)  # off-grid rows: apogees, events, end states
    states: list = _field(default_factory=list)
    events: list = _field(default_factory=list)
    #: the joint laws' (time, regions, memories) from the start and at each change
    law_changes: list = _field(default_factory=list)
    status: Status | None = None
    message: str = ""

    def keep(self, t: float, y: np.ndarray) -> None:
        """An off-grid row (an event's or the last state)."""
        self.times.append(np.array([t]))
        self.states.append(np.asarray(y)[None, :])

    def stop(self, status: Status, message: str) -> None:
        self.status, self.message = status, message

    def budget_spent(self, interrupted: Callable[[], bool]) -> bool:
        """Stop (keeping the last state) on Ctrl-C or past ``max_wall_time``."""
        if interrupted():
            self.keep(self.t, self.y)
            self.stop(
                Status.INTERRUPTED,
                f"{Status.INTERRUPTED.value} at t = {self.t:.6g} s; the flight so far is kept",
            )
            return True
        limit = self.opts.max_wall_time
        if limit is not None and self.n_rhs and _time.perf_counter() - self.start > limit:
            self.keep(self.t, self.y)
            self.stop(
                Status.WALL_TIME,
                f"{Status.WALL_TIME.value} at t = {self.t:.6g} s after {limit:g} s of wall time",
            )
            return True
        return False

    def stopped_at_limit(self) -> None:
        what = limit_name(self.y, self.model, self.limits)
        self.events.append(Event(self.t, "limit", what))
        self.stop(
            Status.LIMIT,
            f"{Status.LIMIT.value}: {what} at t = {self.t:.6g} s (see [solver] max_*)",
        )

    def failed(self, why: str) -> None:
        """Stop with FAILED, naming what the estimate before the flight found slow (the
        stiffness or mass that made the step fail, most often)."""
        if self.slow:
            why = f"{why}; estimated slow before the flight: {self.slow}"
        self.stop(Status.FAILED, f"{Status.FAILED.value} at t = {self.t:.6g} s: {why}")


_FAILED_STEP = "step size fell below round-off (stiff or non-finite state)"
#: right-hand-side evaluations between two looks from Python (progress, Ctrl-C, budget)
_EVALUATIONS_PER_CALL = 240_000
_FLIGHT_END = {
    flight.IMPACT: Status.IMPACT,
    flight.MAX_TIME: Status.MAX_TIME,
    flight.MAX_SWITCHES: Status.MAX_SWITCHES,
}


def _fly_compiled(run: _Run, interrupted: Callable[[], bool]) -> None:
    """The flight in :func:`slenderflight.integrate.flight.fly`, entered again only at its
    pauses (progress, Ctrl-C, the wall-time budget) and to grow the event arrays."""
    model, opts = run.model, run.opts
    p = model.arrays
    n = run.y.size
    n_j = p.n_joints
    capacity = 256
    ev = _event_arrays(capacity, n, n_j)
    method = {"Radau": flight.RADAU, "DOP853": flight.DOP853}.get(opts.method, flight.AUTO)
    region_before = run.regions.copy()  # the regions the next recorded contact leaves
    names = [model.law(k).region_name for k in range(n_j)]
    n_seen = 0
    while not run.budget_spent(interrupted):
        (
            code,
            t,
            y,
            thrust_on,
            regions,
            memories,
            n_switches,
            first_step,
            k_done,
            n_ev,
            n_rhs,
            mode,
            n_implicit,
        ) = flight.fly(
            method,
            p,
            run.t,
            run.y,
            run.thrust_on,
            run.regions.copy(),
            run.memories.copy(),
            run.n_switches,
            run.first_step,
            opts.max_time,
            model.burn_time,
            opts.rtol,
            opts.atol,
            run.grid,
            run.k_done,
            run.rows,
            run.limits,
            opts.max_switches,
            ev,
            n_seen,
            _MAX_STEPS,
            _EVALUATIONS_PER_CALL,
            run.mode,
        )
        run.mode = int(mode)
        run.implicit_segments += int(n_implicit)
        run.t, run.y, run.thrust_on = float(t), y, float(thrust_on)
        run.regions, run.memories = np.array(regions, np.int64), np.array(memories, float)
        ev_t, ev_kind, ev_joint, ev_region, ev_y, ev_memory = ev
        run.n_switches, run.first_step, run.k_done = int(n_switches), float(first_step), int(k_done)
        run.n_rhs += int(n_rhs)
        for i in range(n_seen, n_ev):
            kind, te, ye = int(ev_kind[i]), float(ev_t[i]), ev_y[i].copy()
            run.keep(te, ye)
            if kind == flight.EV_APOGEE:
                run.events.append(Event(te, "apogee"))
            elif kind == flight.EV_CONTACT:
                k = int(ev_joint[i])
                entered = int(ev_region[i, k])
                detail = f"{names[k](int(region_before[k]))} -> {names[k](entered)}"
                if n_j > 1:
                    detail = f"joint {k + 1}: {detail}"
                run.events.append(Event(te, "contact", detail, entered, k))
                run.law_changes.append((te, ev_region[i].copy(), ev_memory[i].copy()))
                region_before[k] = entered
            elif kind == flight.EV_BURNOUT:
                run.events.append(Event(te, "burnout"))
                region_before = ev_region[i].copy()
                run.law_changes.append((te, ev_region[i].copy(), ev_memory[i].copy()))
            elif kind == flight.EV_IMPACT:
                run.events.append(Event(te, "impact"))
        n_seen = n_ev
        if run.progress is not None:
            run.progress(run.t)
        if code in _FLIGHT_END:
            status = _FLIGHT_END[code]
            run.stop(status, status.value)
            return
        if code == flight.LIMIT:
            run.stopped_at_limit()
            return
        if code == flight.FAILED:
            run.failed(_FAILED_STEP)
            return
        if code == flight.EVENTS_FULL:  # room for more events; the flight goes on
            capacity *= 4
            ev = tuple(_grown(a, capacity) for a in ev)


def _event_arrays(capacity: int, n: int, n_joints: int) -> tuple[np.ndarray, ...]:
    """The event arrays :func:`slenderflight.integrate.flight.fly` fills: time, kind, the
    joint that switched, every joint's region and memory after it, and the state."""
    return (
        np.empty(capacity),
        np.empty(capacity, np.int64),
        np.empty(capacity, np.int64),
        np.empty((capacity, n_joints), np.int64),
        np.empty((capacity, n)),
        np.empty((capacity, n_joints)),
    )


def _grown(a: np.ndarray, capacity: int) -> np.ndarray:
    out = np.empty((capacity, *a.shape[1:]), dtype=a.dtype)
    out[: a.shape[0]] = a
    return out


def _fly_segments(run: _Run, segment: Callable, interrupted: Callable[[], bool]) -> None:
    """The flight as a Python loop over segments of ``segment`` (the SciPy back-end: the
    independent reference of the compiled flight, with the same restarts and records)."""
    model, opts = run.model, run.opts
    burn, t_max = model.burn_time, opts.max_time
    while not run.budget_spent(interrupted):
        t_bound = burn if (run.thrust_on and burn < t_max) else t_max
        region = int(run.regions[0])  # the SciPy reference flies one joint
        watch = boundaries(region, model.arrays.joint_tables[0])
        try:
            seg = segment(
                model,
                run.t,
                run.y,
                t_bound,
                run.thrust_on,
                rtol=opts.rtol,
                atol=opts.atol,
                first_step=run.first_step or None,
                samples=run.grid,
                limits=run.limits,
                watch=watch,
                out=run.rows,
                region=region,
            )
        except KeyboardInterrupt:  # the segment is lost whole
            run.keep(run.t, run.y)
            run.stop(
                Status.INTERRUPTED,
                f"{Status.INTERRUPTED.value} at t = {run.t:.6g} s; the flight so far is kept",
            )
            return
        run.k_done = seg.k_end
        run.n_rhs += seg.n_rhs
        run.times.append(seg.apogee_t)
        run.states.append(seg.apogee_y)
        run.events += [Event(float(ta), "apogee") for ta in seg.apogee_t]
        if run.progress is not None:
            run.progress(seg.t_end)
        run.t, run.y = seg.t_end, seg.y_end
        if seg.failed:
            run.keep(run.t, run.y)
            run.failed(seg.failed)
            return
        if seg.paused:
            run.first_step = seg.last_step
            continue
        if seg.event >= 0:
            run.keep(run.t, run.y)
        if seg.event == GROUND:
            run.events.append(Event(run.t, "impact"))
            run.stop(Status.IMPACT, Status.IMPACT.value)
            return
        if seg.event == VALIDITY:
            run.stopped_at_limit()
            return
        if seg.event >= FIRST_BOUNDARY:
            new_region = watch[seg.event - FIRST_BOUNDARY][2]
            name = model.law(0).region_name
            detail = f"{name(region)} -> {name(new_region)}"
            run.events.append(Event(run.t, "contact", detail, new_region))
            run.regions = np.array([new_region], np.int64)
            run.law_changes.append((run.t, run.regions.copy(), run.memories.copy()))
            run.first_step = flight.restart_step(t_bound - run.t)
            run.n_switches += 1
            if run.n_switches > opts.max_switches:
                run.stop(Status.MAX_SWITCHES, Status.MAX_SWITCHES.value)
                return
            continue
        # reached t_bound
        if run.thrust_on and t_bound == burn and burn < t_max:
            run.thrust_on = 0.0
            run.events.append(Event(run.t, "burnout"))
            run.keep(run.t, run.y)
            run.regions = np.array([_region(run.y, model.arrays)], np.int64)
            run.law_changes.append((run.t, run.regions.copy(), run.memories.copy()))
            run.first_step = flight.restart_step(t_max - run.t)
            continue
        run.keep(run.t, run.y)  # the end state, also when max_time is off the grid
        run.stop(Status.MAX_TIME, Status.MAX_TIME.value)
        return


def sample_grid(t_max: float, rate: float) -> np.ndarray:
    """The output times ``0, 1/rate, 2/rate, ... <= t_max``."""
    grid = np.arange(0.0, t_max + 0.5 / rate, 1.0 / rate)
    return grid[grid <= t_max]


def _never() -> bool:
    return False


@contextmanager
def interrupt_flag():
    """Within the block, the first SIGINT sets a flag (read by calling the yielded function)
    instead of raising, so that compiled flights stop at their next pause with what they
    have; a second SIGINT raises KeyboardInterrupt. Only in the main thread and only over
    Python's default handler; otherwise the flag stays False and SIGINT is left alone."""
    flag = []
    installed = False
    previous = None
    if threading.current_thread() is threading.main_thread():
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


def _joint_histories(model: Model, law_changes: list, t: np.ndarray, y: np.ndarray):
    """Every joint's region and memory at the samples ``(t, y)``, ``(n, J)`` each (the
    memories None when no joint's law keeps one). A law whose region follows from the state
    takes it from each sample's deflection and rate; a stateful law's region is held between
    its changes (``law_changes``: the time, every joint's region and memory from the start
    and at each change), its memory continued along the deflection between them."""
    p, nd = model.arrays, model.layout.n_dof
    n_j = p.n_joints
    regions = np.empty((t.size, n_j), np.int64)
    memories = np.zeros((t.size, n_j))
    any_memory = False
    times = np.array([c[0] for c in law_changes])
    at = np.searchsorted(times, t, side="right") - 1
    for k in range(n_j):
        law = model.law(k)
        delta = along(y[:, :nd], joint_direction(p, k)) - p.joint_offsets[k]
        if law.stateful:  # the region is not a function of the state: held between events
            held = np.array([c[1][k] for c in law_changes], dtype=np.int64)[at]
            memory = np.array([c[2][k] for c in law_changes])[at]
            regions[:, k] = held
            memories[:, k] = law.memory_along(held, memory, delta, p.joint_parameters[k])
            any_memory = True
        else:
            rate = along(y[:, nd : 2 * nd], joint_direction(p, k))
            regions[:, k] = law.regions_of(delta, rate, p.joint_tables[k], p.joint_parameters[k])
    return regions, memories if any_memory else None


def _region(y: np.ndarray, p) -> int:
    """The law's region of a state from the state alone (burn-out with the SciPy
    reference, whose laws keep nothing through a restart)."""
    return int(flight.joint_region(y, p, EXACT))


def _initial_joints(y: np.ndarray, model: Model) -> tuple[np.ndarray, np.ndarray]:
    """Every joint law's region and memory at the start (its ``initial``, from the region
    of the state and the moment that would hold the joint there)."""
    thrust_on = 1.0 if model.burn_time > 0.0 else 0.0
    regions, memories = flight.initial_region(np.asarray(y, dtype=float), model.arrays, thrust_on)
    return np.array(regions, np.int64), np.array(memories, float)
