"""Regenerate the golden two-section references of ``tests/regression/golden_two_section.npz``.

    python benchmarks/regenerate_golden.py            # measure, compare with the file
    python benchmarks/regenerate_golden.py --write    # ... and rewrite it

The quantities and the configurations are defined in ``tests/regression/golden.py``
(docs/design/chains.md, step 1): the mass matrix, forces, right-hand side, energy and
holding moment of the two-section model at seeded states for every joint law and option,
and the event logs of three rattling flights. The file pins the two-section model while
its core is generalised; it is rewritten only for a deliberate change of the results.
Prints, per quantity, the largest difference from the stored file in units of the
comparison's bound, and whether the two are identical bit for bit.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "regression"))
_spec = importlib.util.spec_from_file_location(
    "golden", ROOT / "tests" / "regression" / "golden.py"
)
golden = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(golden)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="rewrite the golden file")
    args = parser.parse_args()
    new = golden.measure_all()
    if golden.GOLDEN_PATH.exists():
        with np.load(golden.GOLDEN_PATH) as old:
            stored = dict(old)
        same = True
        for key in sorted(set(new) | set(stored)):
            if key not in stored or key not in new:
                print(f"{key}: only in the {'new' if key in new else 'stored'} set")
                same = False
                continue
            a, b = new[key], stored[key]
            if a.shape != b.shape:
                print(f"{key}: shape {a.shape} != stored {b.shape}")
                same = False
                continue
            exact = np.array_equal(a, b, equal_nan=True)
            same &= exact
            if not exact:
                diff = np.nanmax(np.abs(a - b)) if a.size else 0.0
                print(f"{key}: differs, largest |new - stored| {diff:.3e}")
        print("identical bit for bit" if same else "differences above")
    if args.write:
        np.savez_compressed(golden.GOLDEN_PATH, **new)
        print(f"wrote {golden.GOLDEN_PATH.relative_to(ROOT)} ({len(new)} arrays)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
