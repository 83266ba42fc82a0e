"""What a chain costs: the right-hand side and a rattling flight for N = 2, 3, 5, 8 sections.

Run: ``python benchmarks/chain_cost.py [--sections 2 3 5 8] [--modes 0 2] [--repeats 3]
[--baseline PATH]`` in a checkout (with ``PYTHONPATH=src``). The vehicle is the paper's (5 m,
10 kg/m aft of its middle and 30 kg/m forward of it, EI = 3.33e5 N m^2, its fins and nose
lift) cut into N sections of equal length, every cut a freeplay joint of the paper's
(K = 6e5 N m/rad, 0.2 deg), each section with ``--modes`` modes (0: rigid). The cut tables
keep the vehicle's distributions exactly (a cut across the mass step at 2.5 m gives that
section a step in its table, and finite-element modes). N = 2 is the paper case itself.
It flies at 3 kN for 5 s and coasts 3 s more (``--span 8``), from straight flight at the
paper's 400 m/s and 45 deg; its joints rattle on their stops.

Printed for each chain:

* ``us/rhs``: the best of ``--repeats`` compiled loops of ``--calls`` evaluations of
  ``dynamics.rhs_into`` at one state (thrust on, every joint 0.17 deg past a stop, a little
  bending), in microseconds;
* the flight's median wall time of ``--repeats`` flights at rtol = atol = 1e-9, its
  right-hand-side evaluations and its joint switches; accuracy beside it: the final
  downrange position against the same flight at rtol = atol = 1e-11 (``dX``);
* the fitted exponent ``b`` of ``us/rhs ~ n_state^b`` over the chains of each mode count,
  which the design asks to be at most 2 (docs/design/chains.md, step 8).

``--baseline PATH`` runs the N = 2 paper flight and its right-hand side from the checkout
at ``PATH`` (its ``src``, in a second process, after this one's) and prints this version's
times over it: the two-section flight of the chain kernels against the version before them,
in the same run. The baseline's part uses only what every version has (``assemble``,
``simulate``, ``rhs_into``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit

import slenderflight as sf
from slenderflight.dynamics import rhs_into
from slenderflight.paper_case import paper_case_dict
from slenderflight.simulation import initial_state

RTOL, RTOL_REF = 1e-9, 1e-11
THRUST = {"force": 3000.0, "burn_time": 5.0}
PAST_STOP = math.radians(0.1 + 0.17)  # past the 0.1 deg half band


@njit
def _loop(p, y, n, i_vary):
    out = np.empty_like(y)
    total = 0.0
    for i in range(n):
        y[i_vary] = 1e-4 * (i % 7)  # the altitude changes, so no call is hoisted
        rhs_into(0.1, y, 1.0, p, out)
        total += out[-1]
    return total


def paper_dict(n_modes: int, span: float) -> dict:
    d = paper_case_dict(n_modes)
    d["thrust"] = dict(THRUST)
    d["solver"] = {**d.get("solver", {}), "max_time": span, "sample_rate": 100.0}
    return d


def rhs_cost(model, y: np.ndarray, calls: int, repeats: int, i_vary: int) -> float:
    """The best of ``repeats`` loops of ``calls`` right-hand sides [us per call]."""
    _loop(model.arrays, y.copy(), 10, i_vary)
    best = math.inf
    for _ in range(repeats):
        z = y.copy()
        start = time.perf_counter()
        _loop(model.arrays, z, calls, i_vary)
        best = min(best, time.perf_counter() - start)
    return best / calls * 1e6


def flight_cost(model, y0, repeats: int) -> dict:
    """Median wall time of ``repeats`` flights, and the flight's counts and accuracy."""
    kw = {} if y0 is None else {"y0": y0}
    sf.simulate(model, rtol=RTOL, atol=RTOL, **kw)  # compile, warm
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        traj = sf.simulate(model, rtol=RTOL, atol=RTOL, **kw)
        times.append(time.perf_counter() - start)
    ref = sf.simulate(model, rtol=RTOL_REF, atol=RTOL_REF, **kw)
    s = traj.summary()
    return {
        "wall_s": statistics.median(times),
        "rhs": int(traj.n_rhs),
        "switches": int(s["joint_switches"]),
        "status": s["status"],
        "t_end": float(traj.t[-1]),
        "dx_m": abs(float(traj.y[-1, 0] - ref.y[-1, 0])),
    }


def contact_state(model, y0: np.ndarray) -> np.ndarray:
    """``y0`` with thrust-on bending and every joint 0.17 deg past a stop (alternating)."""
    lay = model.layout
    y = y0.copy()
    nd = lay.n_dof
    n_sec = len(lay.n_modes)
    for j in range(n_sec):
        y[lay.eta(j)] = 1e-3 * (j + 1) / (1 + np.arange(lay.n_modes[j]))
    for k in range(n_sec - 1):  # the aft section's tip slope is left in the angle
        y[3 + k] = y[2 + k] + (PAST_STOP if k % 2 == 0 else -PAST_STOP)
    y[nd + 2 : nd + 2 + n_sec] += 0.05
    return y


def two_section(args) -> dict:
    """The paper case's flight and right-hand side (any version)."""
    model = sf.assemble(sf.case_from_dict(paper_dict(args.n2_modes, args.span)))
    y0 = initial_state(model)
    y = contact_state(model, y0)
    us = rhs_cost(model, y, args.calls, args.repeats, 1)
    return {"us_rhs": us, "n_state": int(y.size), **flight_cost(model, None, args.repeats)}


# ---------------------------------------------------------------------------------------
# the cut vehicle (this version's chain assembly)
# ---------------------------------------------------------------------------------------
def _profile(d: dict, field: str) -> tuple[np.ndarray, np.ndarray]:
    """Field ``field`` of the two paper sections along ``s`` (tail 0 to nose), a table
    with the steps as repeated stations."""
    aft, fwd = d["sections"]
    xs, vs = [], []
    for sec, sign, origin in ((aft, -1.0, aft["length"]), (fwd, 1.0, aft["length"])):
        value = sec[field]
        if isinstance(value, dict):
            x, v = np.asarray(value["x"], float), np.asarray(value["value"], float)
        else:
            x, v = np.array([0.0, sec["length"]]), np.array([float(value)] * 2)
        s = origin + sign * x
        order = np.argsort(s, kind="stable")
        xs.append(s[order])
        vs.append(v[order])
    return np.concatenate(xs), np.concatenate(vs)


def _limit(xs: np.ndarray, vs: np.ndarray, s: float, right: bool) -> float:
    hits = np.flatnonzero(xs == s)
    if hits.size:
        return float(vs[hits[-1] if right else hits[0]])
    return float(np.interp(s, xs, vs))


def _piece(xs, vs, a: float, b: float, from_tail: bool) -> dict | float:
    """The table of ``(xs, vs)`` over ``a <= s <= b`` in the section's ``x`` (from the
    section's clamp: ``b`` for the tail section, ``a`` for the others); a number if uniform."""
    inside = (xs > a) & (xs < b)
    s = np.concatenate([[a], xs[inside], [b]])
    v = np.concatenate([[_limit(xs, vs, a, True)], vs[inside], [_limit(xs, vs, b, False)]])
    if np.all(v == v[0]):
        return float(v[0])
    x = b - s if from_tail else s - a
    if from_tail:
        x, v = x[::-1], v[::-1]
    x[0], x[-1] = 0.0, b - a
    return {"x": [float(t) for t in x], "value": [float(t) for t in v]}


def cut_chain(n_sec: int, n_modes: int, span: float):
    """The case, sections and joints of the paper vehicle cut into ``n_sec`` equal sections."""
    from slenderflight.case import Section

    d = paper_dict(n_modes, span)
    total = sum(s["length"] for s in d["sections"])
    ei = d["sections"][0]["bending_stiffness"]
    mass, lift = _profile(d, "mass_per_length"), _profile(d, "lift_slope")
    length = total / n_sec
    sections = []
    for j in range(n_sec):
        a, b = j * length, (j + 1) * length
        tail = j == 0
        lift_table = _piece(*lift, a, b, tail)
        if not isinstance(lift_table, dict):
            lift_table = {"x": [0.0, length], "value": [lift_table] * 2}
        sections.append(
            Section.model_validate(
                {
                    "name": f"section{j + 1}",
                    "length": length,
                    "mass_per_length": _piece(*mass, a, b, tail),
                    "bending_stiffness": ei,
                    "lift_slope": lift_table,
                    "n_modes": n_modes,
                }
            )
        )
    case = sf.case_from_dict(d)
    return case, tuple(sections), (case.joint,) * (n_sec - 1)


def straight_state(model, case) -> np.ndarray:
    """Straight flight at the case's speed and launch angle: every pitch the launch angle,
    no bending, at rest about the centre line."""
    lay = model.layout
    init = case.initial
    gamma = math.radians(init.launch_angle_deg)
    y = np.zeros(lay.n_state)
    y[lay.Y] = init.altitude
    y[2 : 2 + len(lay.n_modes)] = gamma
    y[lay.rate(lay.X)] = init.speed * math.cos(gamma)
    y[lay.rate(lay.Y)] = init.speed * math.sin(gamma)
    return y


def chain_row(n_sec: int, n_modes: int, args) -> dict:
    from slenderflight.assembly import assemble_chain

    if n_sec == 2:
        model = sf.assemble(sf.case_from_dict(paper_dict(n_modes, args.span)))
        y0 = straight_state(model, model.case)
    else:
        case, sections, joints = cut_chain(n_sec, n_modes, args.span)
        model = assemble_chain(case, sections, joints)
        y0 = straight_state(model, case)
    y = contact_state(model, y0)
    us = rhs_cost(model, y, args.calls, args.repeats, 1)
    mass = float(model.arrays.mass.sum())
    return {
        "us_rhs": us,
        "n_state": int(y.size),
        "mass_kg": mass,
        **flight_cost(model, y0, args.repeats),
    }


def baseline(path: Path, args) -> dict:
    env = {**os.environ, "PYTHONPATH": str(path / "src")}
    cmd = [sys.executable, __file__, "--two-section-only", "--calls", str(args.calls)]
    cmd += ["--repeats", str(args.repeats), "--span", str(args.span)]
    cmd += ["--n2-modes", str(args.n2_modes)]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True, cwd=path)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sections", type=int, nargs="+", default=[2, 3, 5, 8])
    parser.add_argument("--modes", type=int, nargs="+", default=[0, 2])
    parser.add_argument("--calls", type=int, default=50_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--span", type=float, default=8.0, help="simulated seconds")
    parser.add_argument("--baseline", type=Path, default=None, help="another checkout")
    parser.add_argument("--n2-modes", type=int, default=2, help="modes of the baseline's N = 2")
    parser.add_argument("--two-section-only", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.two_section_only:
        print(json.dumps(two_section(args)))
        return
    print(f"span {args.span:g} s, flights at rtol {RTOL:g} (dX against {RTOL_REF:g})")
    head = f"{'N':>2} {'modes':>5} {'n_state':>7} {'us/rhs':>8} {'wall s':>8} {'rhs':>9}"
    print(head + f" {'us/rhs*':>8} {'switches':>8} {'status':>8} {'dX m':>9} {'mass kg':>8}")
    rows = {}
    for n_modes in args.modes:
        for n_sec in args.sections:
            r = chain_row(n_sec, n_modes, args)
            rows[n_sec, n_modes] = r
            print(
                f"{n_sec:2d} {n_modes:5d} {r['n_state']:7d} {r['us_rhs']:8.3f} "
                f"{r['wall_s']:8.3f} {r['rhs']:9d} {1e6 * r['wall_s'] / r['rhs']:8.3f} "
                f"{r['switches']:8d} {r['status']:>8} {r['dx_m']:9.1e} {r['mass_kg']:8.2f}",
                flush=True,
            )
    print("us/rhs*: the flight's wall time per evaluation (with the integrator's own work)")
    for n_modes in args.modes:
        pts = [(r["n_state"], r["us_rhs"]) for (n, m), r in rows.items() if m == n_modes]
        if len(pts) >= 2:
            n, us = np.log(np.array(pts)).T
            b = float(np.polyfit(n, us, 1)[0])
            verdict = "within" if b <= 2.0 else "ABOVE"
            print(f"{n_modes} modes: us/rhs ~ n_state^{b:.2f} ({verdict} the bound 2)")
    if args.baseline is not None:
        mine = two_section(args)
        base = baseline(args.baseline.resolve(), args)
        print(f"N = 2, {args.n2_modes} modes, the paper case from its own initial state:")
        for name, r in (("this version", mine), (f"{args.baseline}", base)):
            print(
                f"  {name:<24} {r['us_rhs']:8.3f} us/rhs, flight {r['wall_s']:.3f} s, "
                f"{r['rhs']} rhs, {r['switches']} switches, dX {r['dx_m']:.1e} m"
            )
        print(
            f"  ratio this/baseline: rhs {mine['us_rhs'] / base['us_rhs']:.3f}, flight "
            f"{mine['wall_s'] / base['wall_s']:.3f}, flight per rhs "
            f"{(mine['wall_s'] / mine['rhs']) / (base['wall_s'] / base['rhs']):.3f}"
        )


if __name__ == "__main__":
    main()
