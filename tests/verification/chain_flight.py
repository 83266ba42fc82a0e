"""What the chain tests share: a vacuum chain's sections, and its flight by the compiled
flight kernel directly (``flight.fly``) while ``simulate`` flies one joint
(docs/design/chains.md, steps 4-5)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

import slenderflight as sf
from slenderflight.case import Section
from slenderflight.integrate import flight
from slenderflight.simulation import _event_arrays


def vacuum_case(n_modes: int = 0):
    """The paper case without air and gravity (the chain's other inputs)."""
    from conftest import case_dict

    return sf.case_from_dict(case_dict(n_modes, aerodynamics={"enabled": False}, gravity=0.0))


def uniform_sections(specs, n_modes: int) -> tuple[Section, ...]:
    """Validated uniform sections, tail to nose, from ``(length, mass per length, EI)``, no
    lift."""
    return tuple(
        Section.model_validate(
            {
                "name": f"s{j}",
                "length": length,
                "mass_per_length": m,
                "bending_stiffness": ei,
                "n_modes": n_modes,
                "lift_slope": {"x": [0.0, length], "value": [0.0, 0.0]},
            }
        )
        for j, (length, m, ei) in enumerate(specs)
    )


@dataclass(frozen=True)
class ChainFlight:
    """The samples (grid and event states, in time order), the contact switches
    ``(t, joint, region entered)``, the rows of the switches' states among the samples, and
    every joint's region from each sample on (to the next sample)."""

    t: np.ndarray
    y: np.ndarray
    regions: np.ndarray  # (n, J)
    switches: list
    switch_rows: np.ndarray


def fly_chain(model, y0, t_end, rate=1e4, rtol=1e-12, atol=1e-14, method=flight.DOP853):
    """Fly ``model`` from ``y0`` (thrust off) to ``t_end`` with samples at ``rate`` [Hz]."""
    p = model.arrays
    grid = np.linspace(0.0, t_end, int(round(t_end * rate)) + 1)
    rows = np.empty((grid.size, y0.size))
    rows[0] = y0
    regions, memories = flight.initial_region(y0, p, 0.0)
    ev = _event_arrays(1 << 16, y0.size, p.n_joints)
    limits = np.array([math.radians(30.0), math.inf, 0.1])
    out = flight.fly(
        method, p, 0.0, np.asarray(y0, float), 0.0, regions.copy(), memories, 0, 0.0, t_end,
        0.0, rtol, atol, grid, 1, rows, limits, 10**6, ev, 0, 10**9, 10**12, 0,
    )  # fmt: skip
    code, n_ev = out[0], out[9]
    assert code == flight.MAX_TIME, code
    ev_t, ev_kind, ev_joint, ev_region, ev_y = ev[0], ev[1], ev[2], ev[3], ev[4]
    contact = [i for i in range(n_ev) if ev_kind[i] == flight.EV_CONTACT]
    switches = [(float(ev_t[i]), int(ev_joint[i]), int(ev_region[i, ev_joint[i]])) for i in contact]
    t = np.concatenate([grid, ev_t[contact]])
    y = np.concatenate([rows, ev_y[contact]])
    # an event's state is the state after it: after the grid sample at the same time
    order = np.lexsort((np.r_[np.zeros(grid.size), np.ones(len(contact))], t))
    region_rows = np.empty((t.size, p.n_joints), np.int64)
    current = regions.copy()
    last = 0
    event_region = {grid.size + j: ev_region[i] for j, i in enumerate(contact)}
    for n, i in enumerate(order):
        if i in event_region:
            current = event_region[i].copy()
        region_rows[n] = current
        last = n
    assert last == t.size - 1
    rows_of = np.argsort(order)[grid.size :]
    return ChainFlight(t[order], y[order], region_rows, switches, rows_of)
