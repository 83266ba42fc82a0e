"""What the regression baselines measure, shared by the tests and the regeneration script.

The reference flights and stability sweeps are defined here once; ``test_baselines.py``
measures them and compares with ``baselines.json``; ``benchmarks/regenerate_baselines.py``
measures them, runs the sensitivity study that sets each tolerance, and (with ``--write``
only) rewrites the JSON. Only the public API is used: ``sf.paper_case``,
``Case.with_changes``, ``sf.assemble``, ``sf.simulate`` and
``slenderflight.stability.stability``.

Tolerances (set by the regeneration script, stored per quantity in the JSON)::

    tol = MARGIN * max(d_rtol, d_perturbation, round-off floor)

* ``d_rtol``: the largest change of the quantity when the same flight is flown with
  ``rtol`` 1e-9 and 1e-10 (``atol`` scaled with it) instead of the default 1e-7: the
  truncation error at the accuracy asked for. Another machine or library version changes
  the flight by round-off; where that flips a step-size decision the step sequence changes
  and the result moves by about the truncation error, which this bounds.
* ``d_perturbation``: the largest change for a 1e-9 relative perturbation of the initial
  state (several sign patterns): how far round-off, amplified by the dynamics, can carry
  the result. For a predictable flight 1e-9 is far above any round-off; for a chaotic one
  (the joint rattling between its stops) the change saturates and is the spread of a
  statistic, not an error.
* the floor, ``FLOOR_ULPS`` units of round-off of the quantity's value (or of its unit
  scale when the value is near zero), so that no check is tighter than the arithmetic.

Where a flight is chaotic (the joint rattling between its stops, each contact sequence set
by the last bits of the state), the study's changes are the spread of a statistic. A
summary quantity or switch count whose tolerance would reach its own size is then stored
with ``"check": "none"`` and not compared; the switch count is otherwise compared exactly
where the whole study agreed on it, or as a statistic within the tolerance above. The
final joint region and the status are compared exactly where the whole study agreed.

Stability: the roots of each speed change, under 1e-9 relative perturbations of the joint
stiffness and of the speed, by far more than the round-off of assembling the system matrix
(the mass matrix's condition number is about 2e4); the floor of each root is its
condition number times the round-off of LAPACK's balanced matrix (see the regeneration
script). The divergence speed is located by Brent's method to ``DIVERGENCE_XTOL``, its
floor; the study adds shifted speed grids (other brackets).

The rhs evaluation count and the wall time are not regression quantities: they depend on
the machine and on the kernel's internals.
"""

from __future__ import annotations

import math

import numpy as np

import slenderflight as sf
from slenderflight.stability import stability

MARGIN = 10.0  # tolerance = MARGIN x the largest change in the sensitivity study
FLOOR_ULPS = 1000.0  # round-off floor: this many units of round-off of the value
EPS = float(np.finfo(float).eps)

#: tighter accuracies of the sensitivity study (rtol, atol); the default is 1e-7, 1e-9
TIGHT_TOLERANCES = ((1e-9, 1e-11), (1e-10, 1e-12))
#: relative size of the initial-state perturbations
PERTURBATION = 1e-9
#: sign patterns of the perturbations: all +, all -, and random signs from these seeds
PERTURBATION_SEEDS = (0, 1)

#: unit scale of each kind of quantity: the floor's reference where the value is near zero
UNIT_SCALE = {"m": 1.0, "s": 1.0, "deg": 1.0, "m/s": 1.0, "rad": 1e-3, "rad/s": 1e-3}

#: the three reference flights: the case (changes to ``sf.paper_case(n_modes)``), the span,
#: and the early sample times at which the state is compared
FLIGHTS = {
    "paper_example": {
        "description": "the printed example, sf.paper_case() as it is (2 modes, 30 kN, "
        "0.2 deg freeplay, 400 m/s at 45 deg), flown to impact",
        "n_modes": 2,
        "changes": {},
        "sample_times": (0.25, 0.5, 1.0),
    },
    "thrust_3kN_table6_10deg": {
        "description": "the '3 kN thrust' reading's Table 6 flight at a 10 deg launch angle "
        "with the freeplay joint (delta = 2 deg), as slenderflight.reproduce builds it "
        "(sample rate 10 Hz), flown to impact",
        "n_modes": 2,
        "changes": {
            "name": "paper-thrust-3kN",
            "thrust.force": 3000.0,
            "joint.freeplay_total_deg": 2.0,
            "initial.launch_angle_deg": 10.0,
            "initial.joint_angle_deg": 0.0,
            "solver.sample_rate": 10.0,
            "solver.max_time": 600.0,
        },
        "sample_times": (0.5, 1.0, 2.0),
    },
    "rigid_linear_3kN": {
        "description": "rigid sections (n_modes = 0), linear joint (K = 6e5 N m/rad, no "
        "freeplay), 3 kN for 5 s, aerodynamics on, 400 m/s at 45 deg, flown to impact",
        "n_modes": 0,
        "changes": {
            "name": "rigid-linear-3kN",
            "thrust.force": 3000.0,
            "joint.freeplay_total_deg": 0.0,
            "aerodynamics.enabled": True,
            "solver.sample_rate": 10.0,
            "solver.max_time": 600.0,
        },
        "sample_times": (1.0, 5.0, 20.0),
    },
}

#: the stability baselines: the paper case's roots at these speeds, and its critical speeds
#: over the README's grid 0..4000 m/s in 10 m/s steps
STABILITY_SPEEDS = tuple(float(u) for u in np.arange(0.0, 4001.0, 10.0))
ROOT_SPEEDS = (500.0, 1500.0, 3000.0)
STABILITY_N_MODES = 2
#: the divergence speed is located by Brent's method to this bracket [m/s]
#: (slenderflight.stability.SPEED_TOL / 10): the accuracy asked for
DIVERGENCE_XTOL = 0.001

SUMMARY_KEYS = {
    "range_m": "m",
    "max_height_m": "m",
    "flight_time_s": "s",
    "impact_speed_m_s": "m/s",
    "final_pitch_deg": "deg",
    "final_pitch_forward_deg": "deg",
}


def flight_case(name: str, **solver) -> sf.Case:
    """The case of reference flight ``name``; ``solver`` overrides ``[solver]`` fields."""
    spec = FLIGHTS[name]
    changes = dict(spec["changes"])
    changes.update({f"solver.{k}": v for k, v in solver.items()})
    case = sf.paper_case(spec["n_modes"])
    return case.with_changes(**changes) if changes else case


def state_units(model: sf.Model) -> dict[str, str]:
    """Unit of each state component, by name (``X``, ``theta1_rate``, ``eta1_1``...)."""
    units = {}
    for name in model.layout.coordinate_names():
        unit = "rad" if name.startswith("theta") else "m"
        units[name] = unit
        units[f"{name}_rate"] = f"{unit}/s"
    return units


def state_names(model: sf.Model) -> list[str]:
    """Names of the state vector's components, in order."""
    names = model.layout.coordinate_names()
    return names + [f"{n}_rate" for n in names]


def measure_flight(traj: sf.Trajectory, sample_times) -> dict:
    """The regression quantities of a flight: ``{name: (value, unit)}``; the switch count
    and the final joint region come as ``(value, None)``."""
    s = traj.summary()
    out = {key: (float(s[key]), unit) for key, unit in SUMMARY_KEYS.items()}
    for region, seconds in traj.region_times().items():
        out[f"time_{region}_s"] = (float(seconds), "s")
    out["joint_switches"] = (int(s["joint_switches"]), None)
    out["final_joint_region"] = (s["final_joint_region"], None)
    out["status"] = (s["status"], None)
    names = state_names(traj.model)
    units = state_units(traj.model)
    for t in sample_times:
        hit = np.flatnonzero(np.abs(traj.t - t) <= 1e-9)
        if hit.size == 0:
            raise ValueError(f"no sample at t = {t} s (sample rate too low?)")
        row = traj.y[hit[0]]
        for i, name in enumerate(names):
            out[f"state@{t:g}s/{name}"] = (float(row[i]), units[name])
    return out


def fly(name: str, *, y0_factor: np.ndarray | None = None, **solver) -> sf.Trajectory:
    """Fly reference flight ``name``; ``y0_factor`` multiplies the initial state."""
    model = sf.assemble(flight_case(name))
    y0 = None
    if y0_factor is not None:
        from slenderflight.simulation import initial_state

        y0 = initial_state(model) * y0_factor
    return sf.simulate(model, y0=y0, **solver)


def perturbation_factors(n_state: int) -> list[tuple[str, np.ndarray]]:
    """The initial-state factors of the perturbation study, ``1 + 1e-9 * sign``."""
    out = [
        ("+1e-9", np.full(n_state, 1.0 + PERTURBATION)),
        ("-1e-9", np.full(n_state, 1.0 - PERTURBATION)),
    ]
    for seed in PERTURBATION_SEEDS:
        signs = np.random.default_rng(seed).choice([-1.0, 1.0], size=n_state)
        out.append((f"random signs (seed {seed})", 1.0 + PERTURBATION * signs))
    return out


def round_off_floor(value: float, unit: str) -> float:
    """The smallest tolerance the arithmetic justifies for a value in ``unit``."""
    return FLOOR_ULPS * EPS * max(abs(value), UNIT_SCALE[unit])


# ---------------------------------------------------------------------- stability
def stability_model() -> sf.Model:
    """The paper case with ``STABILITY_N_MODES`` modes per section."""
    return sf.assemble(sf.paper_case(STABILITY_N_MODES))


def measure_stability(model: sf.Model, speeds=STABILITY_SPEEDS, joint_stiffness=None) -> dict:
    """Critical speeds and roots of the joint in contact (``joint_stiffness`` None: the
    case's K) or slack (0): ``{"divergence": {...}, "flutter": ..., "roots": {U: {...}}}``.

    The roots are those of the sweep at ``ROOT_SPEEDS`` (on the grid): ``"values"`` one of
    each conjugate pair (``im >= 0``, what the baseline stores) as ``[re, im]`` sorted by
    imaginary then real part, ``"all"`` every root. The comparison pairs the stored roots
    with all observed ones by an assignment, so the order is only that of storage.
    """
    speeds = np.asarray(speeds, float)
    result = stability(model, speeds, joint_stiffness=joint_stiffness)
    div = result.first("divergence")
    flutter = result.first("flutter")
    out = {
        "divergence": None
        if div is None
        else {"speed": float(div.speed), "below_range": bool(div.below_range)},
        "flutter": None if flutter is None else float(flutter.speed),
        "roots": {},
    }
    for u in ROOT_SPEEDS:
        k = int(np.argmin(np.abs(speeds - u)))
        if abs(speeds[k] - u) > 1e-8 * max(u, 1.0):
            continue  # not on this grid (the sensitivity study's shifted grids)
        upper = [z for z in result.sweep.eigenvalues[k] if z.imag >= 0.0]  # one of each pair
        lam = sorted(upper, key=lambda z: (round(z.imag, 6), z.real))
        out["roots"][f"{u:g}"] = {
            "values": [[float(z.real), float(z.imag)] for z in lam],
            "all": [[float(z.real), float(z.imag)] for z in result.sweep.eigenvalues[k]],
        }
    return out


def match_roots(observed: np.ndarray, baseline: np.ndarray) -> np.ndarray:
    """The roots of ``observed`` paired with those of ``baseline`` (least total distance;
    ``observed`` may hold more roots, e.g. both members of each conjugate pair)."""
    from scipy.optimize import linear_sum_assignment

    cost = np.abs(baseline[:, None] - observed[None, :])
    _, cols = linear_sum_assignment(cost)
    return observed[cols]


def as_complex(pairs) -> np.ndarray:
    """``[[re, im], ...]`` to a complex array."""
    arr = np.asarray(pairs, float).reshape(-1, 2)
    return arr[:, 0] + 1j * arr[:, 1]


def describe(value, unit) -> str:
    """A number with its unit, for messages."""
    if isinstance(value, float):
        return f"{value:.12g} {unit or ''}".rstrip()
    return f"{value} {unit or ''}".rstrip()


def relative(value: float, ref: float) -> float:
    """|value - ref| / |ref| (inf for a zero reference and a non-zero value)."""
    if ref == 0.0:
        return 0.0 if value == 0.0 else math.inf
    return abs(value - ref) / abs(ref)


# ---------------------------------------------------------------------- comparison
def _mismatch(what: str, observed, baseline, tol, unit="") -> str:
    diff = abs(observed - baseline) if isinstance(observed, int | float) else None
    extra = "" if diff is None else f", |difference| {diff:.3g} {unit}".rstrip()
    return (
        f"{what}: observed {describe(observed, unit)}, baseline {describe(baseline, unit)}, "
        f"tolerance {describe(tol, unit)}{extra}"
    )


def compare_flight(measured: dict, entry: dict, keys=None) -> list[str]:
    """Mismatches of a measured flight against its baseline entry, one line each with
    the observed value, the baseline and the tolerance. ``keys`` restricts the check to
    those quantity names (default: all stored); entries marked ``"check": "none"`` (the
    spread of a chaotic flight) are skipped."""
    bad = []
    for key, ref in entry["quantities"].items():
        if keys is not None and key not in keys or ref["check"] == "none":
            continue
        if key not in measured:
            bad.append(f"{key}: not measured (baseline {describe(ref['value'], ref['unit'])})")
            continue
        value = measured[key][0]
        if ref["check"] == "tolerance" and not abs(value - ref["value"]) <= ref["tol"]:
            bad.append(_mismatch(key, value, ref["value"], ref["tol"], ref["unit"]))
    for key in ("joint_switches", "final_joint_region", "status"):
        if keys is not None and key not in keys:
            continue
        ref = entry[key]
        value = measured[key][0]
        if ref["check"] == "exact" and value != ref["value"]:
            bad.append(_mismatch(key, value, ref["value"], "exact"))
        elif ref["check"] == "statistic" and not abs(value - ref["value"]) <= ref["tol"]:
            bad.append(_mismatch(f"{key} (statistic)", value, ref["value"], ref["tol"]))
    return bad


def compare_stability(measured: dict, entry: dict) -> list[str]:
    """Mismatches of one joint state's critical speeds and roots against the baseline."""
    bad = []
    div, ref = measured["divergence"], entry["divergence"]
    if (div is None) != (ref is None):
        bad.append(_mismatch("divergence", div, ref, "present or absent alike"))
    elif ref is not None:
        if div["below_range"] != ref["below_range"]:
            bad.append(_mismatch("divergence below range", div, ref, "exact"))
        elif not abs(div["speed"] - ref["speed"]) <= ref["tol"]:
            bad.append(_mismatch("divergence speed", div["speed"], ref["speed"], ref["tol"], "m/s"))
    if (measured["flutter"] is None) != (entry["flutter"] is None) or (
        entry["flutter"] is not None
        and not abs(measured["flutter"] - entry["flutter"]["speed"]) <= entry["flutter"]["tol"]
    ):
        bad.append(_mismatch("flutter", measured["flutter"], entry["flutter"], "as stored"))
    for speed, ref_roots in entry["roots"].items():
        base = as_complex(ref_roots["values"])
        obs = match_roots(as_complex(measured["roots"][speed]["all"]), base)
        for z, b, tol in zip(obs, base, ref_roots["tol"], strict=True):
            if not abs(z - b) <= tol:
                bad.append(
                    f"root at {speed} m/s: observed {z:.12g}, baseline {b:.12g}, "
                    f"tolerance {tol:.3g} 1/s, |difference| {abs(z - b):.3g} 1/s"
                )
    return bad
