"""The two-section model against its golden references (``golden_two_section.npz``).

Reference: the model itself at commit 82cce02, before its core was generalised to chains
(docs/design/chains.md, step 1); ``golden.py`` defines what is stored. The mass matrix,
forces, right-hand side, energy and holding moment are functions of the state alone: a
change of the equations moves them by far more than round-off, so each is compared to
``RTOL = 1e-10`` of its component's largest magnitude over the seeded states, or of
``FLOOR = 1e-3`` of the quantity's largest, whichever is larger (round-off of a sum of a few
tens of terms is ~1e-15 of the terms, and a component that cancels to nearly zero keeps
the terms' round-off: with the oldest allowed NumPy, SciPy and Numba such a mass-matrix
entry is 1e-17 where it was 0; a Numba build for another CPU may contract multiply-adds
differently, which stays at that level). The largest difference seen, with the oldest
versions against the newest (numpy 2.0.0, scipy 1.13.0, numba 0.60.0), is 1.9e-12 of that
scale, in the right-hand side, where the mass matrix's solve amplifies the round-off of its
integrals: the bound leaves a margin of 50, and any change of the equations moves these
numbers by many orders of magnitude more. With ``SLENDERFLIGHT_GOLDEN_EXACT=1``
they must be identical bit for bit (the gate while the kernel is refactored on one
machine). The rattling flights' event logs are compared in their sequence of kinds and
regions exactly and their times to ``T_TOL`` (their integrations at rtol 1e-11 differ
between builds by ~1e-13 s over a few tens of contacts).
"""

from __future__ import annotations

import functools
import os

import golden
import numpy as np
import pytest

pytestmark = pytest.mark.numerics

RTOL = 1e-10
FLOOR = 1e-3
T_TOL = 1e-9
EXACT = os.environ.get("SLENDERFLIGHT_GOLDEN_EXACT") == "1"
REGENERATE = "python benchmarks/regenerate_golden.py --write"


@functools.cache
def stored() -> dict[str, np.ndarray]:
    with np.load(golden.GOLDEN_PATH) as data:
        return dict(data)


def _compare(key: str, new: np.ndarray) -> None:
    old = stored()[key]
    assert new.shape == old.shape, f"{key}: shape {new.shape}, golden {old.shape}"
    if EXACT:
        assert np.array_equal(new, old, equal_nan=True), f"{key}: not bit for bit"
        return
    assert np.array_equal(np.isnan(new), np.isnan(old)), f"{key}: NaNs moved"
    magnitude = np.nan_to_num(np.abs(old))
    scale = np.max(magnitude, axis=0, keepdims=True)
    # a component that cancels to ~0 carries the round-off of the terms it sums: the floor
    floor = FLOOR * np.max(magnitude)
    bound = RTOL * np.maximum(scale, max(floor, 1e-300))
    err = np.nan_to_num(np.abs(new - old)) / bound
    worst = float(np.max(err)) if err.size else 0.0
    assert worst <= 1.0, (
        f"{key}: off its golden reference by {worst:.3g} x the bound (rtol {RTOL}); "
        f"if the change is deliberate: {REGENERATE}"
    )


def test_golden_file_covers_every_configuration():
    keys = set(stored())
    for name in golden.CONFIGS:
        assert f"{name}/rhs" in keys
    for name in golden.FLIGHTS:
        assert f"flight:{name}/t" in keys


@pytest.mark.parametrize("name", list(golden.CONFIGS))
def test_model_functions_match_golden(name):
    new = golden.measure(name)
    np.testing.assert_array_equal(new["states"], stored()[f"{name}/states"])
    np.testing.assert_array_equal(new["regions"], stored()[f"{name}/regions"])
    for key in ("mass", "force", "rhs", "energy", "stuck_moment"):
        _compare(f"{name}/{key}", new[key])


@pytest.mark.parametrize("name", list(golden.FLIGHTS))
def test_event_log_matches_golden(name):
    new = golden.event_log(name)
    old = {k.split("/")[1]: v for k, v in stored().items() if k.startswith(f"flight:{name}/")}
    assert new["t"].size == old["t"].size, f"{new['t'].size} events, golden {old['t'].size}"
    np.testing.assert_array_equal(new["kind"], old["kind"])
    np.testing.assert_array_equal(new["region"], old["region"])
    if EXACT:
        np.testing.assert_array_equal(new["t"], old["t"])
        np.testing.assert_array_equal(new["final"], old["final"])
        return
    np.testing.assert_allclose(new["t"], old["t"], rtol=0.0, atol=T_TOL)
    scale = np.abs(old["final"]) + 1e-3
    assert np.max(np.abs(new["final"] - old["final"]) / scale) <= 1e-7
