"""The cost of one right-hand side of the two-section model, in a compiled loop.

Run: ``python benchmarks/rhs_cost.py [--calls 200000] [--repeats 7]`` in a checkout (with
``PYTHONPATH=src``), and in another checkout alternately, to compare versions on a machine
whose speed drifts: each run prints the best of ``--repeats`` loops of ``--calls``
evaluations of ``dynamics.rhs_into`` (the paper's vehicle, two modes per section, thrust
on, the joint on its upper stop) in microseconds per call, and the right-hand side's
values at the state (two versions that compute the same model print the same values).
``benchmarks/kernel_cost.py`` times whole flights and their variants.
"""

from __future__ import annotations

import argparse
import hashlib
import time

import numpy as np
from numba import njit

import slenderflight as sf
from slenderflight.dynamics import rhs_into
from slenderflight.paper_case import paper_case_dict


@njit
def _loop(p, y, n):
    out = np.empty_like(y)
    total = 0.0
    for i in range(n):
        y[5] = 1e-4 * (i % 7)  # a modal coordinate changes, so no call is hoisted
        rhs_into(0.1, y, 1.0, p, out)
        total += out[-1]
    return total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--calls", type=int, default=200_000)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    d = paper_case_dict(2)
    d["thrust"] = {"force": 3000.0, "burn_time": 5.0}
    model = sf.assemble(sf.case_from_dict(d))
    nd = model.layout.n_dof
    y = np.zeros(model.layout.n_state)
    y[nd] = 300.0
    y[2], y[3], y[4] = 0.7, 0.703, 1e-3  # the joint 0.17 deg past its upper stop
    _loop(model.arrays, y, 10)
    best = np.inf
    for _ in range(args.repeats):
        start = time.perf_counter()
        _loop(model.arrays, y, args.calls)
        best = min(best, time.perf_counter() - start)
    y[5] = 0.0
    values = np.empty_like(y)
    rhs_into(0.1, y, 1.0, model.arrays, values)
    digest = hashlib.sha256(values.tobytes()).hexdigest()[:16]
    print(f"{best / args.calls * 1e6:.4f} us per right-hand side; values sha256 {digest}")


if __name__ == "__main__":
    main()
