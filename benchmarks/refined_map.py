"""The worked outcome map: a refined study, its cost against the uniform lattice, and a check
of its basin boundaries against a uniform grid flown point by point.

    python benchmarks/refined_map.py STUDY.toml OUT [--check-stride 4] [--workers 2]

1. flies the refined study ``STUDY.toml`` into ``OUT/map`` (resumable: run it again to
   continue) and prints the flights it took against its lattice (the uniform grid of the
   same resolution) with the wall time;
2. flies, as a plain study into ``OUT/check``, the uniform grid of every
   ``check-stride``-th lattice point of the two refined axes (at the fidelity the refinement
   ran on: the screen's with a ladder), and compares each point's final joint region and
   status with the refined map's (flown or filled) value there. Every disagreement is
   listed with its distance, in lattice steps, to the nearest flown point of another
   region (a point next to a boundary the refinement found, or not);
3. with a ladder, prints the fidelities' comparison (``StudyResult.ladder()``).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from slenderflight.study import load_study, open_study, study
from slenderflight.study.maps import FULL, SCREEN, filled_arrays
from slenderflight.study.spec import Axis, Study
from slenderflight.study.store import STUDY_JSON


def _fly(the_study: Study, directory: Path, workers: int):
    resume = (directory / STUDY_JSON).exists()
    start = time.perf_counter()
    result = study(the_study, directory, workers=workers, resume=resume)
    return result, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("study")
    parser.add_argument("out")
    parser.add_argument("--check-stride", type=int, default=4)
    parser.add_argument("--workers", type=int, default=None)
    args = parser.parse_args()
    out = Path(args.out)
    the_study = load_study(args.study)
    spec = the_study.spec
    if spec.refine is None:
        raise SystemExit("the study has no [refine]")
    result, wall = _fly(the_study, out / "map", args.workers)
    plan = result.plan
    refinement = plan.refinement
    fidelity = SCREEN if spec.ladder is not None else FULL
    rows = result.table[result.table["fidelity"] == fidelity]
    lattice = " x ".join(str(plan.shape[d]) for d in refinement.dims)
    print(
        f"refined map: {len(rows)} flights ({fidelity} fidelity) for a lattice of {lattice} = "
        f"{len(plan)} points: {len(rows) / len(plan):.1%} of the uniform grid, "
        f"{wall / 60:.1f} min (resumed runs: this run only)"
    )
    if spec.ladder is not None:
        full = result.table[result.table["fidelity"] == FULL]
        report = result.ladder()
        print(
            f"ladder: {len(full)} flights at full fidelity; region or status differs in "
            f"{report['all']['region_differs']} of {report['all']['flown']} "
            f"(near boundaries {report['near_boundary']['region_differs']} of "
            f"{report['near_boundary']['flown']}, sampled {report['sampled']['region_differs']}"
            f" of {report['sampled']['flown']}); range difference median "
            f"{report['all']['range_rel_diff_median']}, max {report['all']['range_rel_diff_max']}"
        )

    # the uniform check grid: every stride-th lattice point of the refined axes
    k = args.check_stride
    names = [plan.dims[d].name for d in refinement.dims]
    picks = {
        name: plan.dims[d].coords[name][::k] for name, d in zip(names, refinement.dims, strict=True)
    }
    axes = []
    for axis in spec.axes:
        if axis.field in picks:
            axes.append(Axis(field=axis.field, values=picks[axis.field], mode="cross"))
        else:
            axes.append(axis)
    check_spec = spec.model_copy(
        update={"name": f"{spec.name}_check", "axes": axes, "refine": None, "ladder": None}
    )
    base = the_study.base
    if spec.ladder is not None:
        m = spec.ladder.screen_modes
        base = base.with_changes(**{"sections.0.n_modes": m, "sections.1.n_modes": m})
    check_spec = check_spec.model_copy(
        update={"base": None, "base_modes": None, "base_file": "(in memory)"}
    )
    check, check_wall = _fly(Study(check_spec, base, "check"), out / "check", args.workers)
    print(
        f"uniform check grid: {len(check.table)} flights "
        f"({' x '.join(str(len(v)) for v in picks.values())}, "
        f"every {k}th lattice point), {check_wall / 60:.1f} min"
    )
    data, flown = filled_arrays(plan, result.table, fidelity)
    shape = plan.shape
    status = data["status"].reshape(shape)
    region = data["final_joint_region"].reshape(shape)
    flown = flown.reshape(shape)
    label = np.array(
        [f"{s}/{r}" for s, r in zip(status.ravel(), region.ravel(), strict=True)], dtype=object
    ).reshape(shape)
    a, b = refinement.dims
    agree = 0
    wrong = []
    for row in open_study(out / "check").table.to_dict("records"):
        grid = list(check.plan.flight(int(row["index"])).grid)
        grid[a] *= k
        grid[b] *= k
        want = f"{row['status']}/{row['final_joint_region']}"
        got = label[tuple(grid)]
        if got == want:
            agree += 1
            continue
        # distance to the nearest flown point of another label in the same map
        sl = list(grid)
        sl[a], sl[b] = slice(None), slice(None)
        sl = tuple(sl)
        other = np.argwhere(flown[sl] & (label[sl] != got))
        d = np.abs(other - [grid[a], grid[b]]).max(axis=1).min() if len(other) else None
        wrong.append((grid[a], grid[b], got, want, bool(flown[tuple(grid)]), d))
    total = agree + len(wrong)
    print(
        f"check: the refined map gives the final region and status of {agree} of {total} "
        f"uniform-grid points ({agree / total:.2%})"
    )
    for i, j, got, want, was_flown, d in wrong:
        print(
            f"  lattice ({i}, {j}): map {got} ({'flown' if was_flown else 'filled'}), "
            f"uniform grid {want}; nearest flown point of another region {d} steps away"
        )


if __name__ == "__main__":
    main()
