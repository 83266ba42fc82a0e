"""Hypothesis strategies for case dictionaries over the whole schema.

Every number is drawn from a mixture: a plausible vehicle range (near the paper's case),
the whole documented range (log-uniform where it spans decades) and its end points. The
bounds are written out here, independently of ``slenderflight.case``, so that a schema
that drifts from the documented bounds fails these tests.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from hypothesis import strategies as st

# The documented bounds (README "Case files"), by field.
LENGTH = (1e-3, 1e4)
MASS = (1e-6, 1e8)
STIFFNESS = (1e-3, 1e15)
TABLE_RATIO = 1e6
LIFT = 1e6
STATIONS = 1000
NAME_LENGTH = 200
JOINT_STIFFNESS = (1e-6, 1e12)
JOINT_DAMPING = 1e9
GRAVITY = 1e3
AREA = (1e-6, 1e3)
DENSITY = 1e3
DRAG = 100.0
THRUST = 1e9
BURN = 1e6
MISALIGNMENT_FREQUENCY = 1e6
SPEED = 2e4
ALTITUDE = 1e6
PITCH_RATE = 1e4
MODAL_DISPLACEMENT = 1e4
MODAL_VELOCITY = 1e6
ATOL = (1e-30, 1.0)
MAX_TIME = (1e-6, 1e10)
SAMPLE_RATE = (1e-3, 1e5)
MAX_SAMPLES = 5e6
SCIPY_RTOL = 2.220446049250313e-14  # 100 machine epsilons: solve_ivp's smallest
MAX_SWITCHES = 1_000_000_000
MAX_WALL_TIME = 1e7


@functools.cache
def log_uniform(lo: float, hi: float) -> st.SearchStrategy[float]:
    """Log-uniform in [lo, hi] (both > 0), clipped onto the interval."""
    a, b = math.log10(lo), math.log10(hi)
    return st.floats(a, b).map(lambda e: min(max(10.0**e, lo), hi))


@functools.cache
def mixed(
    plausible: st.SearchStrategy[float], lo: float, hi: float, *, log: bool = False
) -> st.SearchStrategy[float]:
    """A plausible value most of the time, anything in [lo, hi] or an end point otherwise."""
    whole = log_uniform(lo, hi) if log else st.floats(lo, hi)
    return st.one_of(plausible, plausible, whole, st.sampled_from([lo, hi]))


@functools.cache
def positive(lo: float, hi: float, plausible: tuple[float, float]) -> st.SearchStrategy[float]:
    return mixed(log_uniform(*plausible), lo, hi, log=True)


@functools.cache
def non_negative(hi: float, plausible: tuple[float, float]) -> st.SearchStrategy[float]:
    """0, or positive up to ``hi`` (log-uniform over the decades)."""
    return st.one_of(st.just(0.0), positive(1e-12 * hi, hi, plausible))


@functools.cache
def symmetric(bound: float, plausible: float) -> st.SearchStrategy[float]:
    return mixed(st.floats(-plausible, plausible), -bound, bound)


_STATION_COUNT = st.one_of(st.just(2), st.integers(2, 8), st.integers(2, 60))
_SEED = st.integers(0, 2**32 - 1)


def stations(rng: np.random.Generator, n: int, length: float) -> list[float]:
    """``n`` strictly increasing stations from 0 to ``length`` (both exactly)."""
    weights = rng.uniform(1e-3, 1.0, n - 1)
    inner = [length * float(f) for f in np.cumsum(weights)[:-1] / weights.sum()]
    x = [0.0]
    for v in [*inner, length]:
        if v > x[-1]:
            x.append(v)
    return x if x[-1] == length else [0.0, length]


def _spread(rng: np.random.Generator, lo: float, hi: float, n: int) -> list[float]:
    """``n`` values in [lo, hi] (> 0), log-uniform, end points included now and then."""
    values = [float(min(max(10.0**e, lo), hi)) for e in rng.uniform(np.log10(lo), np.log10(hi), n)]
    for i in range(n):
        if rng.random() < 0.1:
            values[i] = lo if rng.random() < 0.5 else hi
    return values


def table(draw, length: float, lo: float, hi: float, *, lift: bool = False) -> dict:
    """A table over [0, length], drawn with ``draw``. The number of stations and the ratio
    of its values are drawn by Hypothesis, the values themselves from a drawn seed (cheap
    to generate)."""
    n = draw(_STATION_COUNT)
    rng = np.random.default_rng(draw(_SEED))
    x = stations(rng, n, length)
    n = len(x)
    if lift:
        scale = draw(st.sampled_from([0.0, 1.0, 10.0, 1e3, hi]))
        values = [float(v) for v in np.clip(rng.uniform(-scale, scale, n), -hi, hi)]
        if rng.random() < 0.3:
            values[: n // 2] = [0.0] * (n // 2)
        return {"x": x, "value": values}
    # values within the documented max/min ratio
    base = draw(log_uniform(lo, hi))
    ratio = draw(st.sampled_from([1.0, 10.0, 1e3, TABLE_RATIO]))
    top = min(hi, base * ratio)
    return {"x": x, "value": _spread(rng, base, top, n) if top > base else [base] * n}


def names() -> st.SearchStrategy[str]:
    return st.text(max_size=24)


@st.composite
def sections(draw) -> dict:
    length = draw(positive(*LENGTH, (0.5, 10.0)))
    tabulated_mass = draw(st.booleans())
    tabulated_stiffness = draw(st.booleans())
    n_modes = draw(st.integers(0, 8))
    section = {
        "length": length,
        "mass_per_length": (
            table(draw, length, *MASS) if tabulated_mass else draw(positive(*MASS, (1.0, 100.0)))
        ),
        "bending_stiffness": (
            table(draw, length, *STIFFNESS)
            if tabulated_stiffness
            else draw(positive(*STIFFNESS, (1e4, 1e7)))
        ),
        "lift_slope": table(draw, length, -LIFT, LIFT, lift=True),
        "n_modes": n_modes,
    }
    if draw(st.booleans()):
        section["name"] = draw(names())
    if draw(st.booleans()):
        section["modal_damping_ratio"] = draw(
            st.one_of(st.just(0.0), st.floats(0.0, 1.0, exclude_max=True))
        )
    lowest = max(4, 2 * n_modes) if (tabulated_mass or tabulated_stiffness) else 4
    if draw(st.booleans()) or lowest > 4:
        section["n_elements"] = draw(
            st.one_of(st.integers(lowest, max(lowest, 40)), st.integers(lowest, 400))
        )
    return section


def _optional(draw, block: dict, key: str, strategy: st.SearchStrategy) -> None:
    if draw(st.booleans()):
        block[key] = draw(strategy)


@st.composite
def solvers(draw) -> dict:
    backend = draw(st.sampled_from(["compiled", "compiled", "compiled", "scipy"]))
    methods = ["DOP853", "DOP853", "Radau"]
    if backend == "scipy":
        methods = ["DOP853", "RK45", "Radau", "LSODA", "BDF"]
    solver = {"backend": backend, "method": draw(st.sampled_from(methods))}
    _optional(draw, solver, "rtol", st.one_of(log_uniform(1e-12, 1e-3), st.floats(1e-14, 0.1)))
    solver["rtol"] = solver.get("rtol", 1e-7)
    if not 1e-14 < solver["rtol"] < 0.1 or (backend == "scipy" and solver["rtol"] < SCIPY_RTOL):
        solver["rtol"] = 1e-7
    _optional(draw, solver, "atol", st.one_of(log_uniform(1e-12, 1e-3), log_uniform(*ATOL)))
    if solver.get("atol", 0.5) >= 1.0:
        solver["atol"] = 1e-9
    rate = draw(positive(*SAMPLE_RATE, (10.0, 1000.0)))
    solver["sample_rate"] = rate
    top = min(MAX_TIME[1], MAX_SAMPLES / rate * (1.0 - 1e-12))
    if top >= MAX_TIME[0]:
        solver["max_time"] = draw(positive(MAX_TIME[0], top, (min(1.0, top), min(600.0, top))))
    else:
        solver["sample_rate"] = 100.0
    _optional(draw, solver, "max_joint_angle_deg", mixed(st.floats(1.0, 60.0), 1e-9, 180.0))
    _optional(draw, solver, "max_angle_of_attack_deg", mixed(st.floats(1.0, 45.0), 1e-9, 90.0))
    _optional(draw, solver, "max_tip_deflection_ratio", mixed(st.floats(0.01, 0.5), 1e-9, 1.0))
    _optional(draw, solver, "max_switches", st.integers(1, MAX_SWITCHES))
    _optional(draw, solver, "max_wall_time", positive(1e-9, MAX_WALL_TIME, (1.0, 100.0)))
    return solver


_SECTIONS = sections()
_SOLVERS = solvers()


@st.composite
def case_dicts(draw) -> dict:
    """A valid case as a plain dictionary (optional fields present or absent)."""
    two = [draw(_SECTIONS), draw(_SECTIONS)]
    joint = {"stiffness": draw(positive(*JOINT_STIFFNESS, (1e3, 1e7)))}
    _optional(draw, joint, "freeplay_total_deg", mixed(st.floats(0.0, 2.0), 0.0, 89.999))
    _optional(draw, joint, "offset_deg", symmetric(45.0, 1.0))
    _optional(draw, joint, "damping", non_negative(JOINT_DAMPING, (1.0, 1e3)))
    atmosphere = draw(st.sampled_from(["constant", "isa"]))
    aero = {"reference_area": draw(positive(*AREA, (1e-3, 1.0))), "atmosphere": atmosphere}
    _optional(draw, aero, "density", positive(1e-12, DENSITY, (0.1, 1.5)))
    _optional(draw, aero, "drag_coefficient", non_negative(DRAG, (0.1, 1.0)))
    _optional(draw, aero, "enabled", st.booleans())
    case = {"sections": two, "joint": joint, "aerodynamics": aero}
    if draw(st.booleans()):
        thrust = {}
        _optional(draw, thrust, "force", non_negative(THRUST, (1e2, 1e5)))
        _optional(draw, thrust, "burn_time", non_negative(BURN, (0.001, 10.0)))
        _optional(draw, thrust, "misalignment_amplitude_deg", symmetric(10.0, 1.0))
        _optional(
            draw, thrust, "misalignment_frequency", non_negative(MISALIGNMENT_FREQUENCY, (1, 100))
        )
        case["thrust"] = thrust
    initial = {
        "speed": draw(mixed(st.floats(0.0, 1000.0), 0.0, SPEED)),
        "launch_angle_deg": draw(mixed(st.floats(0.0, 80.0), -90.0, 90.0)),
    }
    _optional(draw, initial, "pitch_deg", mixed(st.floats(-10.0, 80.0), -180.0, 180.0))
    _optional(draw, initial, "joint_angle_deg", symmetric(45.0, 0.5))
    _optional(draw, initial, "pitch_rate", symmetric(PITCH_RATE, 1.0))
    _optional(draw, initial, "altitude", non_negative(ALTITUDE, (1.0, 1e4)))
    counts = [s["n_modes"] for s in two]
    for key, bound, small in (
        ("modal_displacement", MODAL_DISPLACEMENT, 1e-3),
        ("modal_velocity", MODAL_VELOCITY, 1e-2),
    ):
        if draw(st.booleans()):
            rng = np.random.default_rng(draw(_SEED))
            scale = draw(st.sampled_from([0.0, small, bound]))
            initial[key] = [[float(v) for v in rng.uniform(-scale, scale, n)] for n in counts]
    case["initial"] = initial
    if draw(st.booleans()):
        case["solver"] = draw(_SOLVERS)
    _optional(draw, case, "gravity", mixed(st.just(9.80665), 0.0, GRAVITY))
    _optional(draw, case, "name", names())
    _optional(draw, case, "schema_version", st.just(1))
    return case
