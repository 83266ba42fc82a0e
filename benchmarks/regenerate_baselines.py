"""Regenerate the regression baselines of ``tests/regression/baselines.json``, deliberately.

    python benchmarks/regenerate_baselines.py            # measure, compare, write nothing
    python benchmarks/regenerate_baselines.py --write    # ... and rewrite the JSON

Flies every reference flight of ``tests/regression/baseline_quantities.py`` at the default
accuracy, then the sensitivity study that sets each quantity's tolerance (the same flight
at rtol 1e-9 and 1e-10, and with four 1e-9 relative perturbations of the initial state;
the stability sweeps on shifted speed grids and with the joint stiffness and the speeds
perturbed by 1e-9), prints the old baseline beside the new one, and writes only with
``--write``. The tests never call it. About 5 minutes on a 2-core machine (``--only``
regenerates part of the file and keeps the rest).

Rules (the module docstring of ``baseline_quantities`` has the reasoning):

* a number: ``tol = MARGIN * max(d_rtol, d_perturbation, round-off floor)``;
* a summary quantity whose tolerance comes out at least as large as its value (the time
  in each joint region of a chaotic flight) is stored but marked ``"check": "none"``;
* the switch count: exact where every run of the study gives the same count, otherwise a
  statistic with ``tol = MARGIN * max |count - baseline|`` over the study, or not compared
  where that tolerance would reach the count itself (a chaotic flight: then the time in
  each joint region is not compared either);
* the final joint region and the status: exact where every run of the study agrees,
  otherwise not compared (and the JSON says so);
* the divergence speed: the larger study change, with Brent's bracket (0.001 m/s) as the
  floor; a divergence already present at the lowest speed swept is compared exactly;
* each root: the largest change under the 1e-9 perturbations of K and U (for the slack
  joint, K = 0, only U), with a floor of ``FLOOR_ULPS * eps * cond * ||B||`` (the root's
  condition number times the norm of the balanced system matrix that LAPACK works on,
  both from the sweep's eigenvectors).
"""

from __future__ import annotations

import argparse
import datetime
import hashlib
import importlib.util
import json
import math
import platform
import subprocess
import sys
import time
from pathlib import Path

import numba
import numpy as np
import scipy
from scipy.linalg import matrix_balance
from scipy.optimize import linear_sum_assignment

import slenderflight as sf
from slenderflight.stability import stability

ROOT = Path(__file__).resolve().parents[1]
BASELINE = ROOT / "tests" / "regression" / "baselines.json"
COMMAND = "python benchmarks/regenerate_baselines.py --write"  # --only adds its entries

_spec = importlib.util.spec_from_file_location(
    "baseline_quantities", ROOT / "tests" / "regression" / "baseline_quantities.py"
)
bq = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bq)


def case_sha256(case: sf.Case) -> str:
    """Fingerprint of a case: what the tests check before they compare anything."""
    text = json.dumps(case.model_dump(mode="json"), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _git_commit() -> str:
    try:
        head = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no", "src"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + (" (src/ modified)" if dirty else "")


def metadata() -> dict:
    """What made the baselines: versions, date, machine and command."""
    return {
        "package_version": sf.__version__,
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "command": COMMAND,
        "git_commit": _git_commit(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "numba": numba.__version__,
        "machine": f"{platform.machine()} {platform.processor() or platform.system()}",
        "margin": bq.MARGIN,
        "floor_ulps": bq.FLOOR_ULPS,
        "tight_tolerances": [list(t) for t in bq.TIGHT_TOLERANCES],
        "perturbation": bq.PERTURBATION,
    }


# ---------------------------------------------------------------------- flights
def study_flight(name: str, log) -> dict:
    """The baseline entry of one reference flight, with its sensitivity study."""
    spec = bq.FLIGHTS[name]
    times = spec["sample_times"]
    start = time.perf_counter()
    base_traj = bq.fly(name)
    base = bq.measure_flight(base_traj, times)
    log(f"  {name}: default accuracy, {time.perf_counter() - start:.1f} s")
    tight, perturbed = [], []
    for rtol, atol in bq.TIGHT_TOLERANCES:
        start = time.perf_counter()
        tight.append(bq.measure_flight(bq.fly(name, rtol=rtol, atol=atol), times))
        log(f"  {name}: rtol {rtol:g}, {time.perf_counter() - start:.1f} s")
    for label, factor in bq.perturbation_factors(base_traj.y.shape[1]):
        start = time.perf_counter()
        perturbed.append(bq.measure_flight(bq.fly(name, y0_factor=factor), times))
        log(f"  {name}: initial state {label}, {time.perf_counter() - start:.1f} s")
    runs = tight + perturbed
    quantities = {}
    for key, (value, unit) in base.items():
        if unit is None:
            continue
        d_rtol = max(abs(r[key][0] - value) for r in tight)
        d_pert = max(abs(r[key][0] - value) for r in perturbed)
        floor = bq.round_off_floor(value, unit)
        tol = bq.MARGIN * max(d_rtol, d_pert, floor)
        # a summary quantity whose tolerance exceeds its own size is the spread of a chaotic
        # flight, not a check; it is kept, marked, and not compared (early states are
        # always compared: one may be near zero at its sample time)
        chaotic = not key.startswith("state@") and value != 0.0 and tol >= abs(value)
        quantities[key] = {
            "value": value,
            "unit": unit,
            "tol": tol,
            "check": "none" if chaotic else "tolerance",
            "d_rtol": d_rtol,
            "d_perturbation": d_pert,
            "floor": floor,
        }
    entry = {
        "description": spec["description"],
        "n_modes": spec["n_modes"],
        "changes": spec["changes"],
        "case_sha256": case_sha256(bq.flight_case(name)),
        "sample_times_s": list(times),
        "quantities": quantities,
    }
    counts = [r["joint_switches"][0] for r in runs]
    n0 = base["joint_switches"][0]
    spread = max(abs(c - n0) for c in counts)
    if spread == 0:
        check = "exact"
    elif bq.MARGIN * spread < n0:
        check = "statistic"
    else:  # the study's counts spread over more than a tenth of the count: chaotic
        check = "none"
    entry["joint_switches"] = {
        "value": n0,
        "check": check,
        "tol": bq.MARGIN * spread,
        "study": counts,
    }
    if check == "none":  # chaotic contact sequence: the time in each region is not predictable
        for region in ("lower", "slack", "upper"):
            quantities[f"time_{region}_s"]["check"] = "none"
    for key in ("final_joint_region", "status"):
        seen = [r[key][0] for r in runs]
        entry[key] = {
            "value": base[key][0],
            "check": "exact" if all(v == base[key][0] for v in seen) else "none",
            "study": seen,
        }
    return entry


# ---------------------------------------------------------------------- stability
def _shifted_grids() -> list[np.ndarray]:
    """The README grid shifted by 3 m/s and a 7 m/s grid: other brackets for Brent."""
    return [np.arange(3.0, 4004.0, 10.0), np.arange(0.0, 4001.0, 7.0)]


def eigenvalue_floor(model, speed: float, joint_stiffness, roots: np.ndarray) -> np.ndarray:
    """Round-off floor of each of ``roots`` at ``speed``: ``FLOOR_ULPS * eps * cond * ||B||``.

    LAPACK's ``geev`` (``numpy.linalg.eig``) balances the matrix, ``B = D^-1 A D``, and its
    QR iteration is backward stable on ``B``: the roots are exact for ``B + E`` with
    ``||E||`` a small multiple of ``eps ||B||``, which moves a root by up to its condition
    number in ``B``'s coordinates times that. ``A = V diag(lambda) V^-1`` and the
    eigenvectors come from the sweep (unit right eigenvectors).
    """
    sweep = stability(model, np.array([speed]), joint_stiffness=joint_stiffness).sweep
    lam = sweep.eigenvalues[0]
    vectors = sweep.shapes[0].T  # columns: unit right eigenvectors
    matrix = vectors @ np.diag(lam) @ np.linalg.inv(vectors)
    balanced, scaling = matrix_balance(matrix, permute=False, separate=True)
    right = vectors / scaling[0][:, None]
    right /= np.linalg.norm(right, axis=0)
    cond = np.linalg.norm(np.linalg.inv(right), axis=1)  # ||y_i|| with y_i^H x_i = 1
    floors = bq.FLOOR_ULPS * bq.EPS * cond * np.linalg.norm(balanced, 2)
    _, cols = linear_sum_assignment(np.abs(roots[:, None] - lam[None, :]))
    return floors[cols]


def study_stability(log) -> dict:
    """The stability baseline (joint in contact and slack), with its sensitivity study."""
    model = bq.stability_model()
    k_case = model.case.joint.stiffness
    speeds = np.asarray(bq.STABILITY_SPEEDS)
    entry = {
        "n_modes": bq.STABILITY_N_MODES,
        "case_sha256": case_sha256(model.case),
        "speeds": "0:4000:10 m/s",
    }
    for state, k in (("contact", None), ("slack", 0.0)):
        start = time.perf_counter()
        base = bq.measure_stability(model, speeds, joint_stiffness=k)
        k_value = k_case if k is None else k
        k_pert = [
            bq.measure_stability(model, speeds, joint_stiffness=k_value * f)
            for f in (1.0 + bq.PERTURBATION, 1.0 - bq.PERTURBATION)
        ]
        u_pert = [
            bq.measure_stability(model, speeds * f, joint_stiffness=k_value)
            for f in (1.0 + bq.PERTURBATION, 1.0 - bq.PERTURBATION)
        ]
        shifted = [bq.measure_stability(model, g, joint_stiffness=k) for g in _shifted_grids()]
        log(f"  stability, joint {state}: {time.perf_counter() - start:.1f} s")
        out = {"joint_stiffness": k_value}
        div = base["divergence"]
        if div is None:
            out["divergence"] = None
        elif div["below_range"]:
            out["divergence"] = {**div, "tol": 0.0, "note": "below the lowest speed swept"}
        else:
            others = [r["divergence"]["speed"] for r in k_pert + shifted]
            d_study = max(abs(s - div["speed"]) for s in others)
            out["divergence"] = {
                **div,
                "tol": bq.MARGIN * max(d_study, bq.DIVERGENCE_XTOL),
                "d_study": d_study,
                "floor": bq.DIVERGENCE_XTOL,
            }
        out["flutter"] = (
            None
            if base["flutter"] is None
            else {"speed": base["flutter"], "tol": bq.MARGIN * bq.DIVERGENCE_XTOL}
        )
        out["roots"] = {}
        for speed, roots in base["roots"].items():
            ref = bq.as_complex(roots["values"])
            changes = np.zeros(ref.size)
            for r in k_pert + u_pert:  # U (1 +- 1e-9): on the grid to 1e-8, so measured
                obs = bq.match_roots(bq.as_complex(r["roots"][speed]["all"]), ref)
                changes = np.maximum(changes, np.abs(obs - ref))
            floor = eigenvalue_floor(model, float(speed), k, ref)
            out["roots"][speed] = {
                "values": roots["values"],
                "tol": [bq.MARGIN * max(float(c), f) for c, f in zip(changes, floor, strict=True)],
                "d_perturbation": [float(c) for c in changes],
                "floor": [float(f) for f in floor],
            }
        entry[state] = out
    return entry


# ---------------------------------------------------------------------- report
def flatten(baseline: dict | None) -> dict[str, tuple]:
    """Every stored value of a baseline file with its tolerance, by a dotted name."""
    out: dict[str, tuple] = {}
    if baseline is None:
        return out
    for name, entry in baseline.get("flights", {}).items():
        out[f"{name}.case_sha256"] = (entry["case_sha256"], None)
        for key, q in entry["quantities"].items():
            out[f"{name}.{key}"] = (q["value"], q["tol"] if q["check"] != "none" else None)
        for key in ("joint_switches", "final_joint_region", "status"):
            q = entry[key]
            out[f"{name}.{key}"] = (q["value"], q.get("tol") if q["check"] != "none" else None)
    for state in ("contact", "slack"):
        entry = (baseline.get("stability") or {}).get(state)
        if entry is None:
            continue
        div = entry["divergence"]
        if div is not None:
            out[f"stability.{state}.divergence_speed"] = (div["speed"], div["tol"])
        flutter = entry["flutter"]
        out[f"stability.{state}.flutter_speed"] = (
            (None, None) if flutter is None else (flutter["speed"], flutter["tol"])
        )
        for speed, roots in entry["roots"].items():
            for i, (z, tol) in enumerate(zip(roots["values"], roots["tol"], strict=True)):
                out[f"stability.{state}.root@{speed}[{i}]"] = (complex(*z), tol)
    return out


def print_comparison(old: dict | None, new: dict) -> int:
    """Old beside new, each change in units of the old tolerance; the number changed."""
    before, after = flatten(old), flatten(new)
    changed = 0
    print(f"{'quantity':<52} {'old':>22} {'new':>22} {'old tol':>10} {'|d|/tol':>8}")
    for key in list(after) + [k for k in before if k not in after]:
        new_value = after.get(key, ("(removed)", None))[0]
        old_value, old_tol = before.get(key, ("-", None))
        numbers = all(isinstance(v, int | float | complex) for v in (new_value, old_value))
        if numbers and old_tol:
            ratio = f"{abs(new_value - old_value) / old_tol:.3g}"
        else:
            ratio = "" if new_value == old_value else "changed"
        changed += new_value != old_value
        print(
            f"{key:<52} {_fmt(old_value):>22} {_fmt(new_value):>22} {_fmt(old_tol):>10} {ratio:>8}"
        )
    return changed


def _fmt(value) -> str:
    if isinstance(value, complex):
        return f"{value.real:.9g}{value.imag:+.9g}j"
    if isinstance(value, float):
        return f"{value:.10g}" if abs(value) >= 1e-3 or value == 0 else f"{value:.3e}"
    return "" if value is None else str(value)


def print_tolerances(new: dict) -> None:
    """The sensitivity study behind each tolerance."""
    print(
        f"\n{'quantity':<52} {'d_rtol':>10} {'d_pert':>10} {'floor':>10} {'tol':>10} {'tol/|v|':>9}"
    )
    for name, entry in new["flights"].items():
        for key, q in entry["quantities"].items():
            rel = q["tol"] / abs(q["value"]) if q["value"] else math.inf
            print(
                f"{name + '.' + key:<52} {q['d_rtol']:>10.3g} {q['d_perturbation']:>10.3g} "
                f"{q['floor']:>10.3g} {q['tol']:>10.3g} {rel:>9.2g} {q['check']}"
            )
        for key in ("joint_switches", "final_joint_region", "status"):
            q = entry[key]
            print(f"{name + '.' + key:<52} {q['check']}: {q['value']}, study {q['study']}")
    for state in ("contact", "slack"):
        entry = (new.get("stability") or {}).get(state)
        if entry is None:
            continue
        div = entry["divergence"]
        print(f"stability.{state}.divergence: {div}")
        for speed, roots in entry["roots"].items():
            rows = zip(
                roots["values"], roots["d_perturbation"], roots["floor"], roots["tol"], strict=True
            )
            for z, d, floor, tol in rows:
                print(
                    f"stability.{state}.root@{speed}: {_fmt(complex(*z)):>30} "
                    f"d_pert {d:.3g} floor {floor:.3g} tol {tol:.3g}"
                )


def dumps(obj, indent: int = 0) -> str:
    """JSON with one line per leaf record (a quantity, a root list): compact, and a
    regeneration's diff shows which quantities changed."""
    flat = not isinstance(obj, dict) or all(
        not isinstance(v, dict) and not (isinstance(v, list) and v and isinstance(v[0], list))
        for v in obj.values()
    )
    if flat or not obj:
        return json.dumps(obj)
    pad = " " * (indent + 1)
    items = [f"{pad}{json.dumps(k)}: {dumps(v, indent + 1)}" for k, v in obj.items()]
    return "{\n" + ",\n".join(items) + "\n" + " " * indent + "}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="rewrite the baseline JSON")
    parser.add_argument(
        "--only",
        nargs="+",
        choices=[*bq.FLIGHTS, "stability"],
        help="regenerate these entries only and keep the others as they are",
    )
    args = parser.parse_args(argv)
    old = json.loads(BASELINE.read_text()) if BASELINE.exists() else None
    selected = args.only or [*bq.FLIGHTS, "stability"]

    def log(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    new = {"meta": {**metadata(), "regenerated": selected}, "flights": {}, "stability": None}
    if old is not None:
        new["flights"] = {k: v for k, v in old["flights"].items() if k in bq.FLIGHTS}
        new["stability"] = old.get("stability")
    for name in bq.FLIGHTS:
        if name in selected:
            new["flights"][name] = study_flight(name, log)
    if "stability" in selected:
        new["stability"] = study_stability(log)
    new["flights"] = {k: new["flights"][k] for k in bq.FLIGHTS if k in new["flights"]}
    changed = print_comparison(old, new)
    print_tolerances(new)
    if not args.write:
        print(f"\n{changed} stored values would change; nothing written (pass --write)")
        return 0
    BASELINE.write_text(dumps(new) + "\n")
    print(f"\nwrote {BASELINE.relative_to(ROOT)} ({changed} stored values changed)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
