"""The whole flight in compiled code: segments, joint contacts, burn-out, apogee, impact.

:func:`fly` strings the segments of one flight together inside Numba, so Python is entered
once per flight and at pauses, not once per contact. A segment is integrated by the
method's segment kernel (:func:`slenderflight.integrate.dop853.integrate_segment` or
:func:`slenderflight.integrate.radau.integrate_segment`, unchanged); between segments
:func:`fly` does what a restart needs:

* a joint boundary crossed: the event is recorded with the region entered, the region's
  boundaries are asked of the joint law (its ``watch``), and the
  integration restarts there with a short first step;
* burn-out (a fixed time that ends a segment): the thrust is switched off, the region is
  taken from the state, and the integration restarts;
* ground impact, a validity limit, ``max_switches``, ``max_time`` or a failed step: the
  flight ends with that code.

Apogees (the joint's vertical speed crossing zero downwards) are recorded as events with
their state. Every event's time, kind, region and state go into preallocated arrays; the
samples into the rows of the sample grid, as in the segment kernels.

:func:`fly` returns early, with everything needed to resume, when it has spent
``max_evaluations`` right-hand-side evaluations since it was entered (between two
segments), when a segment kernel pauses (after ``max_steps`` steps), or when the event
arrays might not hold the next segment's events. The caller reports progress, checks its
wall-time budget and Ctrl-C, grows the event arrays if needed, and calls again with the
returned state: the sequence of segments and steps is the same as in one call.
The function releases the GIL, so threads can fly flights side by side.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from slenderflight.integrate import FIRST_BOUNDARY, GROUND, VALIDITY, dop853, radau
from slenderflight.integrate.common import MAX_APOGEES
from slenderflight.integrate.hold import held, stuck_moment
from slenderflight.joints.interface import MAX_EVENTS_PER_JOINT
from slenderflight.joints.law import DECIDE, EXACT, STICK
from slenderflight.joints.registry import (
    law_decide,
    law_held,
    law_initial,
    law_region,
    law_watch,
)

# methods; AUTO flies DOP853 and goes over to Radau for the rest of a segment where DOP853's
# step is held by stability (its stiffness test), back to DOP853 at the next restart
DOP853, RADAU, AUTO = 0, 1, 2
#: AUTO's state within a segment
EXPLICIT, TRIAL, IMPLICIT, EXPLICIT_ONLY = 0, 1, 2, 3
#: stiff tests in a row after which AUTO tries Radau (the DOP853 code's 15)
STIFF_AFTER = 15
#: Radau's trial: its steps, and how much faster per evaluation it must cover flight time
TRIAL_STEPS = 100
TRIAL_GAIN = 2.0
# event kinds in the event arrays
EV_APOGEE, EV_CONTACT, EV_BURNOUT, EV_IMPACT, EV_LIMIT, EV_END, EV_FAILED = range(7)
# what fly returns
RUNNING, PAUSED, EVENTS_FULL, IMPACT, LIMIT, MAX_TIME, MAX_SWITCHES, FAILED = range(8)
#: room the event arrays must have before a segment: its apogees and two more events
EVENTS_PER_SEGMENT = MAX_APOGEES + 2


@njit(cache=True)
def restart_step(span):
    """First step after a restart: short (1e-5 s), so that a brief excursion into the new
    region is resolved by the step sequence, never longer than half the remaining span;
    0 (the kernel's own initial step) for an empty span."""
    if span > 0.0:
        return min(1e-5, 0.5 * span)
    return 0.0


@njit(cache=True)
def joint_region(y, p, region):
    """The joint law's region of state ``y`` (deflection from the neutral angle and its
    rate), keeping what the law keeps through a restart from ``region`` (a slider's mode)."""
    nd = y.size // 2
    delta = y[3] - y[2] - p.joint_offset
    rate = y[nd + 3] - y[nd + 2]
    return law_region(p.joint_kind, delta, rate, p.joint_table, p.joint_params, region)


@njit(cache=True)
def initial_region(y, p, thrust_on):
    """The joint law's region and memory at the flight's start: its ``initial`` from the
    region of the state and the moment that would hold the joint there."""
    nd = y.size // 2
    spring = joint_region(y, p, EXACT)
    hold = stuck_moment(0.0, y, thrust_on, p, spring, 0.0)
    delta = y[3] - y[2] - p.joint_offset
    rate = y[nd + 3] - y[nd + 2]
    return law_initial(p.joint_kind, delta, rate, hold, p.joint_table, p.joint_params, spring)


@njit(cache=True)
def _record(ev_t, ev_kind, ev_region, ev_y, n_ev, t, kind, region, y, ev_memory, memory):
    ev_t[n_ev] = t
    ev_kind[n_ev] = kind
    ev_region[n_ev] = region
    ev_y[n_ev] = y
    ev_memory[n_ev] = memory
    return n_ev + 1


@njit(cache=True)
def _out(
    code, t, y, thrust_on, region, memory, n_switches, h, k_sample, n_ev, n_rhs, mode, n_implicit
):
    """What :func:`fly` returns (one place for the tuple)."""
    return (
        code,
        t,
        y,
        thrust_on,
        region,
        memory,
        n_switches,
        h,
        k_sample,
        n_ev,
        n_rhs,
        mode,
        n_implicit,
    )


@njit(cache=True, nogil=True)
def fly(
    method,
    p,
    t,
    y,
    thrust_on,
    region,
    memory,
    n_switches,
    first_step,
    t_max,
    burn,
    rtol,
    atol,
    samples,
    k_sample,
    out_y,
    limits,
    max_switches,
    ev_t,
    ev_kind,
    ev_region,
    ev_y,
    ev_memory,
    n_ev,
    max_steps,
    max_evaluations,
    mode,
):
    """Fly from ``(t, y)`` until the flight ends or a pause; see the module docstring.

    ``thrust_on`` (1.0 or 0.0), ``region`` and ``memory`` (the joint law's region code and
    memory: :mod:`slenderflight.joints.law`), ``n_switches``, ``first_step`` (0: the
    kernel's own initial step) and ``mode`` (with AUTO: EXPLICIT, IMPLICIT or
    EXPLICIT_ONLY for the current segment; 0 otherwise) are the state between segments.
    Samples go into ``out_y`` from row ``k_sample`` on; events into ``ev_*`` from index
    ``n_ev`` on.

    With AUTO each segment starts with DOP853 and its stiffness test. When the test says
    the step is held by stability, Radau flies a trial of ``TRIAL_STEPS`` steps; if it
    covers flight time at least ``TRIAL_GAIN`` times faster per evaluation than DOP853 did
    in the segment so far, Radau flies the rest of the segment (IMPLICIT), else DOP853 does,
    without the test (EXPLICIT_ONLY). Every restart (a contact, burn-out) starts afresh.

    An event whose next region is decided there (a rate's zero, a stuck joint's
    break-away) asks the law's ``decide`` with the moment that would hold the joint
    (:func:`slenderflight.integrate.hold.stuck_moment`); entering a held region, the
    joint's rate is set to zero by the constraint's impulse
    (:func:`slenderflight.integrate.hold.held`). Every event records the law's memory in
    ``ev_memory``.

    Returns ``(code, t, y, thrust_on, region, memory, n_switches, first_step, k_sample,
    n_ev, n_rhs, mode, n_implicit)``: ``code`` is PAUSED or EVENTS_FULL (call again with the
    returned state) or how the flight ended (IMPACT, LIMIT, MAX_TIME, MAX_SWITCHES,
    FAILED); ``n_rhs`` counts the evaluations of this call, ``n_implicit`` the segments
    this call handed to Radau after a trial.
    """
    offset = p.joint_offset
    kind_law = p.joint_kind
    table = p.joint_table
    params = p.joint_params
    levels = np.empty(MAX_EVENTS_PER_JOINT)
    directions = np.empty(MAX_EVENTS_PER_JOINT)
    kinds = np.empty(MAX_EVENTS_PER_JOINT, dtype=np.int64)
    nexts = np.empty(MAX_EVENTS_PER_JOINT, dtype=np.int64)
    n_rhs = 0
    n_implicit = 0
    if mode == TRIAL:  # a trial is not resumed: the segment starts afresh
        mode = EXPLICIT
    seg_t0, seg_rhs0, trial_t0, trial_rhs0, explicit_rate = t, 0, t, 0, 0.0
    code = RUNNING
    h_out = first_step  # the first step of the call that resumes
    while code == RUNNING:
        if n_ev + EVENTS_PER_SEGMENT > ev_t.size:
            code = EVENTS_FULL
        elif n_rhs >= max_evaluations and mode != TRIAL:
            code = PAUSED
        if code != RUNNING:
            if mode == TRIAL:
                mode = EXPLICIT
            h_out = first_step
            break
        t_bound = burn if (thrust_on > 0.0 and burn < t_max) else t_max
        watched_region = region
        n_watch = law_watch(
            kind_law, region, table, params, memory, levels, directions, kinds, nexts
        )
        watched = np.empty((2, n_watch))
        for b in range(n_watch):
            watched[0, b] = levels[b]
            watched[1, b] = kinds[b]
        implicit = method == RADAU or (method == AUTO and (mode == TRIAL or mode == IMPLICIT))
        args = (
            t,
            y,
            t_bound,
            thrust_on,
            p,
            rtol,
            atol,
            first_step,
            samples,
            k_sample,
            out_y,
            limits,
            watched,
            directions[:n_watch].copy(),
            offset,
            TRIAL_STEPS if mode == TRIAL else max_steps,
            region,
            memory,
        )
        if implicit:
            res = radau.integrate_segment(*args)
        else:
            stiff_after = STIFF_AFTER if (method == AUTO and mode == EXPLICIT) else 0
            res = dop853.integrate_segment(*args, stiff_after)
        k_sample, n_apo, apo_t, apo_y, event, t_end, y_end, seg_rhs, seg_code, last_h = res
        n_rhs += seg_rhs
        for a in range(n_apo):
            n_ev = _record(
                ev_t,
                ev_kind,
                ev_region,
                ev_y,
                n_ev,
                apo_t[a],
                EV_APOGEE,
                region,
                apo_y[a],
                ev_memory,
                memory,
            )
        t = t_end
        y = y_end.copy()
        h_out = last_h
        if seg_code == 1:
            n_ev = _record(
                ev_t, ev_kind, ev_region, ev_y, n_ev, t, EV_FAILED, region, y, ev_memory, memory
            )
            code = FAILED
        elif seg_code == 3:  # DOP853 held by stability: try Radau on the rest of the segment
            explicit_rate = (t - seg_t0) / max(n_rhs - seg_rhs0, 1)
            mode = TRIAL
            trial_t0, trial_rhs0 = t, n_rhs
            first_step = 0.0
        elif seg_code == 2 and mode == TRIAL:  # the trial is done: keep the faster method
            implicit_rate = (t - trial_t0) / max(n_rhs - trial_rhs0, 1)
            if implicit_rate >= TRIAL_GAIN * explicit_rate:
                mode = IMPLICIT
                n_implicit += 1
                first_step = last_h
            else:
                mode = EXPLICIT_ONLY
                first_step = 0.0
        elif seg_code == 2:
            code = PAUSED
        elif event == GROUND or event == VALIDITY:
            kind = EV_IMPACT if event == GROUND else EV_LIMIT
            n_ev = _record(
                ev_t, ev_kind, ev_region, ev_y, n_ev, t, kind, region, y, ev_memory, memory
            )
            code = IMPACT if event == GROUND else LIMIT
        else:  # a restart: a contact or burn-out; the next segment starts with DOP853 again
            mode = EXPLICIT
            seg_t0, seg_rhs0 = t, n_rhs
            if event >= FIRST_BOUNDARY:
                b = event - FIRST_BOUNDARY
                region = nexts[b]
                if region == DECIDE:  # the law decides, knowing the moment that would hold it
                    hold = stuck_moment(t, y, thrust_on, p, watched_region, memory)
                    region, memory = law_decide(
                        kind_law,
                        kinds[b],
                        watched_region,
                        y[3] - y[2] - offset,
                        hold,
                        table,
                        params,
                        memory,
                    )
                caught = law_held(kind_law, region, params)
                if caught:
                    y = held(t, y, thrust_on, p, region, memory)
                if kinds[b] == STICK or caught:
                    # held, or breaking away from held: the relative rate is exactly zero
                    # (no round-off of the wrong sign for the slide's rate event to see)
                    nd = y.size // 2
                    y[nd + 3] = y[nd + 2]
                n_ev = _record(
                    ev_t,
                    ev_kind,
                    ev_region,
                    ev_y,
                    n_ev,
                    t,
                    EV_CONTACT,
                    region,
                    y,
                    ev_memory,
                    memory,
                )
                first_step = restart_step(t_bound - t)
                n_switches += 1
                if n_switches > max_switches:
                    code = MAX_SWITCHES
                    h_out = first_step
            elif thrust_on > 0.0 and t_bound == burn and burn < t_max:  # burn-out
                thrust_on = 0.0
                region = joint_region(y, p, region)
                n_ev = _record(
                    ev_t,
                    ev_kind,
                    ev_region,
                    ev_y,
                    n_ev,
                    t,
                    EV_BURNOUT,
                    region,
                    y,
                    ev_memory,
                    memory,
                )
                first_step = restart_step(t_max - t)
            else:  # max_time
                n_ev = _record(
                    ev_t, ev_kind, ev_region, ev_y, n_ev, t, EV_END, region, y, ev_memory, memory
                )
                code = MAX_TIME
    return _out(
        code,
        t,
        y,
        thrust_on,
        region,
        memory,
        n_switches,
        h_out,
        k_sample,
        n_ev,
        n_rhs,
        mode,
        n_implicit,
    )
