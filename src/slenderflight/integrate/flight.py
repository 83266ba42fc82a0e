"""The whole flight in compiled code: segments, joint contacts, burn-out, apogee, impact.

:func:`fly` strings the segments of one flight together inside Numba, so Python is entered
once per flight and at pauses, not once per contact. A segment is integrated by the
method's segment kernel (:func:`slenderflight.integrate.dop853.integrate_segment` or
:func:`slenderflight.integrate.radau.integrate_segment`, unchanged); between segments
:func:`fly` does what a restart needs:

* a joint boundary crossed: the event is recorded with the region entered, the region's
  boundaries are asked of the joint law (:func:`slenderflight.joint.watch_into`), and the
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
from slenderflight.joint import region_of, watch_into

# methods
DOP853, RADAU = 0, 1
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
def joint_region(y, p):
    """The joint region of state ``y`` (deflection from the neutral angle and its rate)."""
    nd = y.size // 2
    return region_of(y[3] - y[2] - p.joint_offset, y[nd + 3] - y[nd + 2], p.joint_half_width)


@njit(cache=True)
def _record(ev_t, ev_kind, ev_region, ev_y, n_ev, t, kind, region, y):
    ev_t[n_ev] = t
    ev_kind[n_ev] = kind
    ev_region[n_ev] = region
    ev_y[n_ev] = y
    return n_ev + 1


@njit(cache=True, nogil=True)
def fly(
    method,
    p,
    t,
    y,
    thrust_on,
    region,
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
    n_ev,
    max_steps,
    max_evaluations,
):
    """Fly from ``(t, y)`` until the flight ends or a pause; see the module docstring.

    ``thrust_on`` (1.0 or 0.0), ``region``, ``n_switches`` and ``first_step`` (0: the
    kernel's own initial step) are the state between segments. Samples go into ``out_y``
    from row ``k_sample`` on; events into ``ev_*`` from index ``n_ev`` on.

    Returns ``(code, t, y, thrust_on, region, n_switches, first_step, k_sample, n_ev,
    n_rhs)``: ``code`` is PAUSED or EVENTS_FULL (call again with the returned state) or how
    the flight ended (IMPACT, LIMIT, MAX_TIME, MAX_SWITCHES, FAILED); ``n_rhs`` counts the
    evaluations of this call.
    """
    offset = p.joint_offset
    half_width = p.joint_half_width
    levels = np.empty(2)
    directions = np.empty(2)
    nexts = np.empty(2, dtype=np.int64)
    n_rhs = 0
    while True:
        if n_ev + EVENTS_PER_SEGMENT > ev_t.size:
            return (
                EVENTS_FULL,
                t,
                y,
                thrust_on,
                region,
                n_switches,
                first_step,
                k_sample,
                n_ev,
                n_rhs,
            )
        if n_rhs >= max_evaluations:
            return (PAUSED, t, y, thrust_on, region, n_switches, first_step, k_sample, n_ev, n_rhs)
        t_bound = burn if (thrust_on > 0.0 and burn < t_max) else t_max
        n_watch = watch_into(region, half_width, levels, directions, nexts)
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
            levels[:n_watch].copy(),
            directions[:n_watch].copy(),
            offset,
            max_steps,
            region,
        )
        if method == RADAU:
            res = radau.integrate_segment(*args)
        else:
            res = dop853.integrate_segment(*args)
        k_sample, n_apo, apo_t, apo_y, event, t_end, y_end, seg_rhs, code, last_h = res
        n_rhs += seg_rhs
        for a in range(n_apo):
            n_ev = _record(
                ev_t, ev_kind, ev_region, ev_y, n_ev, apo_t[a], EV_APOGEE, region, apo_y[a]
            )
        t = t_end
        y = y_end.copy()
        if code == 1:
            n_ev = _record(ev_t, ev_kind, ev_region, ev_y, n_ev, t, EV_FAILED, region, y)
            return (FAILED, t, y, thrust_on, region, n_switches, last_h, k_sample, n_ev, n_rhs)
        if code == 2:
            return (PAUSED, t, y, thrust_on, region, n_switches, last_h, k_sample, n_ev, n_rhs)
        if event == GROUND:
            n_ev = _record(ev_t, ev_kind, ev_region, ev_y, n_ev, t, EV_IMPACT, region, y)
            return (IMPACT, t, y, thrust_on, region, n_switches, last_h, k_sample, n_ev, n_rhs)
        if event == VALIDITY:
            n_ev = _record(ev_t, ev_kind, ev_region, ev_y, n_ev, t, EV_LIMIT, region, y)
            return (LIMIT, t, y, thrust_on, region, n_switches, last_h, k_sample, n_ev, n_rhs)
        if event >= FIRST_BOUNDARY:
            region = nexts[event - FIRST_BOUNDARY]
            n_ev = _record(ev_t, ev_kind, ev_region, ev_y, n_ev, t, EV_CONTACT, region, y)
            first_step = restart_step(t_bound - t)
            n_switches += 1
            if n_switches > max_switches:
                return (
                    MAX_SWITCHES,
                    t,
                    y,
                    thrust_on,
                    region,
                    n_switches,
                    first_step,
                    k_sample,
                    n_ev,
                    n_rhs,
                )
            continue
        # reached t_bound
        if thrust_on > 0.0 and t_bound == burn and burn < t_max:
            thrust_on = 0.0
            region = joint_region(y, p)
            n_ev = _record(ev_t, ev_kind, ev_region, ev_y, n_ev, t, EV_BURNOUT, region, y)
            first_step = restart_step(t_max - t)
            continue
        n_ev = _record(ev_t, ev_kind, ev_region, ev_y, n_ev, t, EV_END, region, y)
        return (MAX_TIME, t, y, thrust_on, region, n_switches, last_h, k_sample, n_ev, n_rhs)
