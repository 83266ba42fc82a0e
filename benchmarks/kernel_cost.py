"""What the vehicle and environment inputs cost per right-hand side, in one process.

Run: ``python benchmarks/kernel_cost.py [--span 4] [--repeats 5]`` (about 3 minutes on 2
cores with a warm Numba cache). The case is the paper's vehicle at 3 kN for 5 s, two modes
per section, 0.2 deg freeplay, flown for ``--span`` seconds (the burn and its joint
contacts). Variants of it:

* ``default``    - as given (constant thrust, constant drag off, still air);
* ``mach+wind``  - ISA, a drag table and lift factors over Mach, a wind profile;
* ``burn-off``   - a thrust curve and 40 kg of propellant burning off the aft section;
* ``gust``       - a 1 - cos gust long enough that some strip is in it the whole span;
* ``all``        - all of them;
* ``bilinear``, ``hunt-crossley``, ``friction``, ``hysteresis`` - the default with another
  joint law (a residual stiffness in the band; Hunt-Crossley contact damping; Coulomb
  friction M_c = 40, M_s = 60 N m; a hysteretic element k_h = 2e5 N m/rad, M_y = 100 N m):
  their flights differ, so their evaluations do too.

Printed for each: the median wall time of ``--repeats`` flights, right-hand-side
evaluations, microseconds per evaluation, and that over the default's, measured in the same
run. Accuracy beside it: each variant's final downrange position against the same variant
at rtol 1e-11. Run it in a checkout of another version to compare the default's cost
across versions (the variants the other version lacks are skipped).
"""

from __future__ import annotations

import argparse
import statistics
import time

import slenderflight as sf
from slenderflight.case import Case
from slenderflight.paper_case import paper_case_dict

RTOL = 1e-9


def variants(span: float) -> dict[str, dict]:
    base = paper_case_dict(2)
    base["thrust"] = {"force": 3000.0, "burn_time": 5.0}
    base["solver"] = {"max_time": span, "sample_rate": 100.0}
    mach = {
        "aerodynamics": {
            **base["aerodynamics"],
            "atmosphere": "isa",
            "drag_mach": {"mach": [0.0, 0.9, 1.1, 2.0], "cd": [0.3, 0.35, 0.6, 0.4]},
            "lift_mach_scale": {
                "mach": [0.0, 1.0, 2.0],
                "aft": [1.0, 1.1, 0.8],
                "forward": [1.0, 1.0, 1.0],
            },
        },
        "wind": {"altitude": [0.0, 2000.0], "speed": [5.0, 15.0]},
    }
    mach["aerodynamics"].pop("density")
    burn = {
        "thrust": {"curve": {"time": [0.0, 0.2, 4.0, 5.0], "force": [0.0, 3500.0, 2800.0, 0.0]}},
        "propellant": {"mass": 40.0, "x_start": 1.0, "x_end": 2.4},
    }
    gust = {"gusts": [{"start": -10.0, "length": 1e4, "amplitude": 5.0, "across": "altitude"}]}
    out = {"default": {}, "mach+wind": mach, "burn-off": burn, "gust": gust}
    out["all"] = {**mach, **burn, **gust}
    joint = base["joint"]
    out["bilinear"] = {"joint": {**joint, "inner_stiffness": 5.0e4}}
    out["hunt-crossley"] = {
        "joint": {**joint, "contact": "hunt-crossley", "contact_damping": 1.0e6}
    }
    out["friction"] = {
        "joint": {
            **joint,
            "law": "friction",
            "friction_moment": 40.0,
            "static_friction_moment": 60.0,
        }
    }
    out["hysteresis"] = {
        "joint": {
            **joint,
            "law": "hysteresis",
            "hysteresis_stiffness": 2.0e5,
            "yield_moment": 100.0,
        }
    }
    return {name: {**base, **changes} for name, changes in out.items()}


def build(data: dict) -> Case | None:
    try:
        return sf.case_from_dict(data)
    except sf.CaseError:
        return None  # a variant this version does not have


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--span", type=float, default=4.0, help="simulated seconds")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    rows = []
    for name, data in variants(args.span).items():
        case = build(data)
        if case is None:
            print(f"{name:<14} skipped (not in this version)")
            continue
        model = sf.assemble(case)
        sf.simulate(model, rtol=RTOL, atol=RTOL)  # compile, warm
        times = []
        for _ in range(args.repeats):
            start = time.perf_counter()
            traj = sf.simulate(model, rtol=RTOL, atol=RTOL)
            times.append(time.perf_counter() - start)
        ref = sf.simulate(model, rtol=1e-11, atol=1e-11)
        wall = statistics.median(times)
        rows.append((name, wall, traj.n_rhs, abs(traj.y[-1, 0] - ref.y[-1, 0])))
    per0 = rows[0][1] / rows[0][2]
    print(f"span {args.span:g} s, rtol {RTOL:g}, median of {args.repeats}")
    print(f"{'variant':<14} {'wall s':>8} {'rhs':>9} {'us/rhs':>8} {'x default':>10} {'dX m':>9}")
    for name, wall, n_rhs, err in rows:
        per = wall / n_rhs
        print(f"{name:<14} {wall:8.3f} {n_rhs:9d} {1e6 * per:8.3f} {per / per0:10.3f} {err:9.1e}")


if __name__ == "__main__":
    main()
