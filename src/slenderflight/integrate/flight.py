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

from slenderflight.dynamics import joint_deflection, joint_rate, joint_seat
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
def joint_region(y, p, region, joint=0):
    """Joint ``joint``'s law's region of state ``y`` (deflection from the neutral angle and
    its rate), keeping what the law keeps through a restart from ``region`` (a slider's
    mode)."""
    return law_region(
        p.joint_kinds[joint],
        joint_deflection(y, p, joint),
        joint_rate(y, p, joint),
        p.joint_tables[joint],
        p.joint_parameters[joint],
        region,
    )


@njit(cache=True)
def initial_region(y, p, thrust_on):
    """The joint laws' regions and memories at the flight's start (arrays, one per joint):
    each law's ``initial`` from the region of the state and the moment that would hold the
    joint there (the others in the regions of the state)."""
    n_j = p.n_modes.size - 1
    springs = np.empty(n_j, dtype=np.int64)
    for k in range(n_j):
        springs[k] = joint_region(y, p, EXACT, k)
    regions = springs.copy()
    memories = np.zeros(n_j)
    for k in range(n_j):
        hold = stuck_moment(0.0, y, thrust_on, p, springs, 0.0, k)
        regions[k], memories[k] = law_initial(
            p.joint_kinds[k],
            joint_deflection(y, p, k),
            joint_rate(y, p, k),
            hold,
            p.joint_tables[k],
            p.joint_parameters[k],
            springs[k],
        )
    return regions, memories


@njit(cache=True)
def _record(ev, n_ev, t, kind, joint, regions, y, memories):
    """Record an event: its time, kind, the joint that switched (-1: none), every joint's
    region and memory after it, and the state."""
    ev_t, ev_kind, ev_joint, ev_region, ev_y, ev_memory = ev
    ev_t[n_ev] = t
    ev_kind[n_ev] = kind
    ev_joint[n_ev] = joint
    ev_region[n_ev] = regions
    ev_y[n_ev] = y
    ev_memory[n_ev] = memories
    return n_ev + 1


@njit(cache=True)
def _zero_joint_rate(y, p, k):
    """Set joint ``k``'s deflection rate in ``y`` exactly to zero (its forward pitch rate
    to its aft side's)."""
    nd = y.size // 2
    y[nd + 3 + k] = joint_seat(y, p, k, nd)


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
    ev,
    n_ev,
    max_steps,
    max_evaluations,
    mode,
):
    """Fly from ``(t, y)`` until the flight ends or a pause; see the module docstring.

    ``thrust_on`` (1.0 or 0.0), ``region`` and ``memory`` (arrays: each joint law's region
    code and memory, :mod:`slenderflight.joints.law`), ``n_switches`` (of all joints
    together), ``first_step`` (0: the kernel's own initial step) and ``mode`` (with AUTO:
    EXPLICIT, IMPLICIT or EXPLICIT_ONLY for the current segment; 0 otherwise) are the state
    between segments. Samples go into ``out_y`` from row ``k_sample`` on; events into the
    arrays of ``ev`` (``t, kind, joint, region (n, J), y, memory (n, J)``) from index
    ``n_ev`` on.

    Every joint's law watches its events; the segment ends at the first of them all, and
    only that joint switches at the restart. Another joint's boundary crossed later in the
    same step is found again from the restart, with the first joint's new law in force, so
    the joints switch in time order; one already on or past its boundary at the restart
    switches at once (the crossing rules of :func:`slenderflight.integrate.common.
    boundary_crossing`).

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
    n_j = p.n_modes.size - 1
    region = region.copy()
    memory = memory.copy()
    room = MAX_EVENTS_PER_JOINT * max(n_j, 1)
    levels = np.empty(room)
    directions = np.empty(room)
    kinds = np.empty(room, dtype=np.int64)
    nexts = np.empty(room, dtype=np.int64)
    joints = np.empty(room, dtype=np.int64)
    lv = np.empty(MAX_EVENTS_PER_JOINT)
    dr = np.empty(MAX_EVENTS_PER_JOINT)
    kd = np.empty(MAX_EVENTS_PER_JOINT, dtype=np.int64)
    nx = np.empty(MAX_EVENTS_PER_JOINT, dtype=np.int64)
    n_rhs = 0
    n_implicit = 0
    if mode == TRIAL:  # a trial is not resumed: the segment starts afresh
        mode = EXPLICIT
    seg_t0, seg_rhs0, trial_t0, trial_rhs0, explicit_rate = t, 0, t, 0, 0.0
    code = RUNNING
    h_out = first_step  # the first step of the call that resumes
    while code == RUNNING:
        if n_ev + EVENTS_PER_SEGMENT > ev[0].size:
            code = EVENTS_FULL
        elif n_rhs >= max_evaluations and mode != TRIAL:
            code = PAUSED
        if code != RUNNING:
            if mode == TRIAL:
                mode = EXPLICIT
            h_out = first_step
            break
        t_bound = burn if (thrust_on > 0.0 and burn < t_max) else t_max
        watched_region = region.copy()
        n_watch = 0
        for k in range(n_j):
            count = law_watch(
                p.joint_kinds[k],
                region[k],
                p.joint_tables[k],
                p.joint_parameters[k],
                memory[k],
                lv,
                dr,
                kd,
                nx,
            )
            for i in range(count):
                levels[n_watch] = lv[i]
                directions[n_watch] = dr[i]
                kinds[n_watch] = kd[i]
                nexts[n_watch] = nx[i]
                joints[n_watch] = k
                n_watch += 1
        watched = np.empty((3, n_watch))
        for b in range(n_watch):
            watched[0, b] = levels[b]
            watched[1, b] = kinds[b]
            watched[2, b] = joints[b]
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
            n_ev = _record(ev, n_ev, apo_t[a], EV_APOGEE, -1, region, apo_y[a], memory)
        t = t_end
        y = y_end.copy()
        h_out = last_h
        if seg_code == 1:
            n_ev = _record(ev, n_ev, t, EV_FAILED, -1, region, y, memory)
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
            n_ev = _record(ev, n_ev, t, kind, -1, region, y, memory)
            code = IMPACT if event == GROUND else LIMIT
        else:  # a restart: a contact or burn-out; the next segment starts with DOP853 again
            mode = EXPLICIT
            seg_t0, seg_rhs0 = t, n_rhs
            if event >= FIRST_BOUNDARY:
                b = event - FIRST_BOUNDARY
                k = joints[b]
                entered = nexts[b]
                if entered == DECIDE:  # the law decides, knowing the moment that would hold it
                    hold = stuck_moment(t, y, thrust_on, p, watched_region, memory, k)
                    entered, memory[k] = law_decide(
                        p.joint_kinds[k],
                        kinds[b],
                        watched_region[k],
                        joint_deflection(y, p, k),
                        hold,
                        p.joint_tables[k],
                        p.joint_parameters[k],
                        memory[k],
                    )
                region[k] = entered
                caught = law_held(p.joint_kinds[k], entered, p.joint_parameters[k])
                if caught:
                    y = held(t, y, thrust_on, p, region, memory, k)
                if kinds[b] == STICK or caught:
                    # held, or breaking away from held: the relative rate is exactly zero
                    # (no round-off of the wrong sign for the slide's rate event to see)
                    _zero_joint_rate(y, p, k)
                n_ev = _record(ev, n_ev, t, EV_CONTACT, k, region, y, memory)
                first_step = restart_step(t_bound - t)
                n_switches += 1
                if n_switches > max_switches:
                    code = MAX_SWITCHES
                    h_out = first_step
            elif thrust_on > 0.0 and t_bound == burn and burn < t_max:  # burn-out
                thrust_on = 0.0
                for k in range(n_j):
                    region[k] = joint_region(y, p, region[k], k)
                n_ev = _record(ev, n_ev, t, EV_BURNOUT, -1, region, y, memory)
                first_step = restart_step(t_max - t)
            else:  # max_time
                n_ev = _record(ev, n_ev, t, EV_END, -1, region, y, memory)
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
