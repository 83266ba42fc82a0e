"""The fidelity ladder: which screened points are flown again at full fidelity, and how
often the two fidelities disagree.

Every point of the study is first flown at the screen's fidelity (``ladder.screen_modes``
modes per section; with ``[refine]`` the refinement runs on the screened outcomes). Then
the points *near a basin boundary* (a flown point whose neighbour along any grid dimension,
on the screened and filled map, has another final joint region or status) and a seeded
random sample of ``sample_fraction`` of the other flown points whose flight went as planned
are flown at the study's own fidelity. The sample is drawn from
``SeedSequence(seed, spawn_key=(LADDER_SPAWN_KEY,))``, a key no flight index uses, so it
follows from the study file and the screened outcomes alone.
"""

from __future__ import annotations

import numpy as np

from slenderflight.study.maps import FULL, SCREEN, _shape, filled_arrays, outcomes
from slenderflight.study.plan import Plan

#: The spawn key of the ladder's sample (flight indices stay below 2**32).
LADDER_SPAWN_KEY = 2**32
OK_STATUSES = ("impact", "max_time")

__all__ = ["LADDER_SPAWN_KEY", "boundary_mask", "ladder_report", "refly"]


def boundary_mask(labels: np.ndarray, axes: int | None = None) -> np.ndarray:
    """True at every point of the grid-shaped object array ``labels`` whose neighbour along
    one of its first ``axes`` dimensions (default: all) has another label (None, a missing
    or failed point, is a label too). A Monte Carlo sample axis is not a neighbourhood."""
    mask = np.zeros(labels.shape, dtype=bool)
    for axis in range(labels.ndim if axes is None else axes):
        if labels.shape[axis] < 2:
            continue
        lo = [slice(None)] * labels.ndim
        hi = [slice(None)] * labels.ndim
        lo[axis], hi[axis] = slice(None, -1), slice(1, None)
        differ = labels[tuple(lo)] != labels[tuple(hi)]
        mask[tuple(lo)] |= differ
        mask[tuple(hi)] |= differ
    return mask


def _labels(data: dict[str, np.ndarray], n: int) -> np.ndarray:
    status = data.get("status", np.full(n, None, dtype=object))
    region = data.get("final_joint_region", np.full(n, None, dtype=object))
    return np.array([f"{s}/{r}" for s, r in zip(status, region, strict=True)], dtype=object)


def refly(plan: Plan, table) -> tuple[list[int], list[int]]:
    """The indices to fly at full fidelity: (near a boundary, sampled elsewhere), sorted."""
    ladder = plan.spec.ladder
    data, flown = filled_arrays(plan, table, SCREEN)
    labels = _labels(data, len(plan)).reshape(_shape(plan))
    near = (boundary_mask(labels, len(plan.shape)).ravel() & flown).nonzero()[0]
    status = data.get("status", np.full(len(plan), None, dtype=object))
    ok = np.isin(status, OK_STATUSES)
    others = (flown & ok & ~np.isin(np.arange(len(plan)), near)).nonzero()[0]
    k = int(round(ladder.sample_fraction * len(others)))
    rng = np.random.default_rng(
        np.random.SeedSequence(plan.spec.seed, spawn_key=(LADDER_SPAWN_KEY,))
    )
    sampled = np.sort(rng.choice(others, size=k, replace=False)) if k else np.zeros(0, int)
    return [int(i) for i in near], [int(i) for i in sampled]


def _compare(indices, screen, full) -> dict:
    pairs = [i for i in indices if i in full and i in screen]
    differ = [
        i for i in pairs if (screen[i].region, screen[i].status) != (full[i].region, full[i].status)
    ]
    rel = [  # flights that went as planned at both fidelities
        abs(full[i].range_m - screen[i].range_m) / abs(full[i].range_m)
        for i in pairs
        if full[i].status in OK_STATUSES
        and screen[i].status in OK_STATUSES
        and full[i].range_m
        and screen[i].range_m is not None
    ]
    return {
        "flown": len(pairs),
        "region_differs": len(differ),
        "fraction_differs": len(differ) / len(pairs) if pairs else None,
        "range_rel_diff_median": float(np.median(rel)) if rel else None,
        "range_rel_diff_max": float(np.max(rel)) if rel else None,
        "differing_indices": differ,
    }


def ladder_report(plan: Plan, table) -> dict:
    """How the two fidelities compare where both were flown: per group (near a boundary,
    sampled elsewhere, all) the points flown at both, how many differ in final joint region
    or status, and the relative range difference (median, max) over the pairs that both
    ended as planned."""
    near, sampled = refly(plan, table)
    screen, full = outcomes(table, SCREEN), outcomes(table, FULL)
    return {
        "screen_modes": plan.spec.ladder.screen_modes,
        "screen_flights": len(screen),
        "full_flights": len(full),
        "near_boundary": _compare(near, screen, full),
        "sampled": _compare(sampled, screen, full),
        "all": _compare(sorted(set(near) | set(sampled)), screen, full),
    }
