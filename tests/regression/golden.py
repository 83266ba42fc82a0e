"""The golden two-section references: what the model's compiled functions return at seeded
states, and the event logs of three short rattling flights, for every joint law and the
model's options (0, 2 and 3 modes; rigid; burning; a gust; Mach tables with wind).

They pin today's two-section model while its core is generalised to chains
(docs/design/chains.md, step 1): ``benchmarks/regenerate_golden.py --write`` stores them in
``golden_two_section.npz`` and ``test_golden_two_section.py`` compares. The quantities are
functions of the state alone, so they are reproducible to round-off on any machine; the
event logs come from flights short enough (a few contacts) that round-off stays far below
the comparison's bound.
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np

import slenderflight as sf
from slenderflight.dynamics import mass_matrix_and_forces, mechanical_energy, rhs
from slenderflight.integrate.hold import stuck_moment
from slenderflight.joints.law import EXACT, compose
from slenderflight.joints.piecewise import law_of, law_states
from slenderflight.paper_case import paper_case_dict
from slenderflight.simulation import initial_state

GOLDEN_PATH = Path(__file__).with_name("golden_two_section.npz")
N_STATES = 20
SEED = 20261222
EXAMPLE = Path(sf.__file__).with_name("examples") / "hpr_m2245.toml"


def _paper(n_modes: int = 2, **changes) -> dict:
    d = copy.deepcopy(paper_case_dict(n_modes))
    for key, value in changes.items():
        d[key] = value
    return d


def _example(n_modes: int = 2) -> dict:
    d = sf.load_case(EXAMPLE).model_dump(mode="json", exclude_none=True)
    for s in d["sections"]:
        s["n_modes"] = n_modes
    return d


FREEPLAY = {"stiffness": 6.0e5, "freeplay_total_deg": 0.2}

#: name -> (case dict, time of the states [s], thrust on, altitude of the states [m] or None)
CONFIGS: dict[str, tuple[dict, float, float, float | None]] = {
    "modes0": (_paper(0), 0.0, 1.0, None),
    "modes2": (_paper(2), 0.0, 1.0, None),
    "modes3": (_paper(3), 0.0, 1.0, None),
    "linear": (_paper(2, joint={"stiffness": 6.0e5, "damping": 40.0}), 0.0, 0.0, None),
    "bilinear_dashpot": (
        _paper(
            2,
            joint={
                **FREEPLAY,
                "inner_stiffness": 1.0e4,
                "damping": 5.0,
                "contact_damping": 300.0,
            },
        ),
        0.0,
        1.0,
        None,
    ),
    "restitution": (_paper(2, joint={**FREEPLAY, "restitution": 0.6}), 0.0, 1.0, None),
    "hunt_crossley": (
        _paper(2, joint={**FREEPLAY, "contact": "hunt-crossley", "contact_damping": 4.0e5}),
        0.0,
        1.0,
        None,
    ),
    "piecewise": (
        _paper(
            2,
            joint={
                "law": "piecewise-linear",
                "breakpoints_deg": [-0.15, 0.05, 0.3],
                "stiffnesses": [8.0e5, 2.0e4, 4.0e5, 9.0e5],
                "preload": 50.0,
                "offset_deg": 0.02,
            },
        ),
        0.0,
        1.0,
        None,
    ),
    "friction": (
        _paper(
            2,
            joint={
                **FREEPLAY,
                "law": "friction",
                "friction_moment": 40.0,
                "static_friction_moment": 60.0,
            },
        ),
        0.0,
        1.0,
        None,
    ),
    "hysteresis": (
        _paper(
            2,
            joint={
                **FREEPLAY,
                "law": "hysteresis",
                "hysteresis_stiffness": 3.0e4,
                "yield_moment": 80.0,
            },
        ),
        0.0,
        1.0,
        None,
    ),
    "rigid": (_paper(2, joint={"rigid": True}), 0.0, 1.0, None),
    "burning": (_example(2), 1.2, 1.0, None),
    "burning_modes0": (_example(0), 0.4, 1.0, None),
    "gust_inside": (_example(2), 5.0, 0.0, 1560.0),
    "mach_wind": (_example(3), 9.0, 0.0, 800.0),
}

#: name -> (config, joint rate kick [rad/s], flight time [s]) of the event logs
FLIGHTS = {
    "freeplay": ("modes2", 0.4, 0.25),
    "friction": ("friction", 0.4, 0.25),
    "hysteresis": ("hysteresis", 0.4, 0.25),
}
#: event kinds, as stored
EVENT_KINDS = ("contact", "burnout", "impact", "limit")


def model(name: str) -> sf.Model:
    return sf.assemble(sf.case_from_dict(CONFIGS[name][0]))


def regions(m: sf.Model) -> list[int]:
    """The region codes to evaluate: EXACT, and each state of the law (every region and
    slider mode of it)."""
    if m.case.joint.law == "rigid":
        return [EXACT]
    codes = [EXACT, *law_states(m.case.joint).values(), *law_of(m.case.joint).codes()]
    if m.case.joint.law in ("friction", "hysteresis"):
        codes += [compose(s, mode) for s in (-1, 0, 1) for mode in (-1, 0, 1)]
    return sorted(set(codes))


def states(m: sf.Model, altitude: float | None) -> np.ndarray:
    """``N_STATES`` seeded states about the model's initial state: pitches and joint angles
    across the dead band and onto the stops, modal coordinates and rates of flight size."""
    rng = np.random.default_rng(SEED)
    y0 = initial_state(m)
    nd = m.layout.n_dof
    out = np.empty((N_STATES, y0.size))
    for k in range(N_STATES):
        y = y0.copy()
        if altitude is not None:
            y[1] = altitude
        y[0] += rng.uniform(-50.0, 50.0)
        y[1] += rng.uniform(0.0, 50.0)
        y[2] += rng.uniform(-0.05, 0.05)
        y[3] = y[2] + rng.uniform(-0.006, 0.006)
        y[4:nd] = rng.uniform(-1e-3, 1e-3, nd - 4)
        y[nd : nd + 2] *= rng.uniform(0.8, 1.2)
        y[nd + 2 : nd + 4] = rng.uniform(-0.5, 0.5, 2)
        y[nd + 4 :] = rng.uniform(-0.5, 0.5, nd - 4)
        if m.case.joint.law == "rigid":
            y[3], y[nd + 3] = y[2], y[nd + 2]
        out[k] = y
    return out


def measure(name: str) -> dict[str, np.ndarray]:
    """Every golden quantity of configuration ``name``: ``M`` (lower triangle filled, the
    rest mirrored), ``f`` and ``rhs`` per region code, the energy, and with friction the
    holding moment."""
    _, t, thrust_on, altitude = CONFIGS[name]
    m = model(name)
    p = m.arrays
    ys = states(m, altitude)
    codes = regions(m)
    nd = m.layout.n_dof
    mass = np.empty((N_STATES, nd, nd))
    force = np.empty((N_STATES, len(codes), nd))
    rates = np.empty((N_STATES, len(codes), 2 * nd))
    energy = np.empty(N_STATES)
    held = np.full((N_STATES, len(codes)), np.nan)
    for k, y in enumerate(ys):
        for c, code in enumerate(codes):
            mm, ff = mass_matrix_and_forces(t, y, thrust_on, p, code, 1e-4)
            if c == 0:
                mass[k] = np.tril(mm) + np.tril(mm, -1).T
            force[k, c] = ff
            rates[k, c] = rhs(t, y, thrust_on, p, code, 1e-4)
            if m.case.joint.law == "friction" and code != EXACT:
                held[k, c] = stuck_moment(t, y, thrust_on, p, code, 1e-4)
        energy[k] = mechanical_energy(y, p, t)
    return {
        "states": ys,
        "regions": np.array(codes),
        "mass": mass,
        "force": force,
        "rhs": rates,
        "energy": energy,
        "stuck_moment": held,
    }


def event_log(name: str) -> dict[str, np.ndarray]:
    """The event log ``(t, kind, region)`` of rattling flight ``name`` (the joint kicked
    apart at the given rate, rtol 1e-11) and its final state."""
    config, rate, max_time = FLIGHTS[name]
    m = model(config)
    y0 = initial_state(m)
    nd = m.layout.n_dof
    y0[nd + 2], y0[nd + 3] = -0.5 * rate, 0.5 * rate
    traj = sf.simulate(m, y0=y0, max_time=max_time, rtol=1e-11, atol=1e-12, sample_rate=100.0)
    events = [e for e in traj.events if e.kind in EVENT_KINDS]
    return {
        "t": np.array([e.t for e in events]),
        "kind": np.array([EVENT_KINDS.index(e.kind) for e in events], dtype=np.int64),
        "region": np.array(
            [EXACT if e.region is None else e.region for e in events], dtype=np.int64
        ),
        "final": traj.y[-1],
        "final_t": np.array(traj.t[-1]),
    }


def measure_all() -> dict[str, np.ndarray]:
    """Every golden quantity, keyed ``config/quantity`` and ``flight:name/quantity``."""
    out = {}
    for name in CONFIGS:
        for key, value in measure(name).items():
            out[f"{name}/{key}"] = value
    for name in FLIGHTS:
        for key, value in event_log(name).items():
            out[f"flight:{name}/{key}"] = value
    return out
