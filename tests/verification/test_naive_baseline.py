"""The speed benchmark's naive baseline evaluates the same equations as the package.

``benchmarks/naive_rhs.py`` is a separate, plain-NumPy implementation of the right-hand side;
timings against it only mean something if it computes the same thing. Compared at random
states, with and without thrust, drag, the standard atmosphere and damping.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import slenderflight as sf
from slenderflight.dynamics import rhs

_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "naive_rhs.py"
_spec = importlib.util.spec_from_file_location("naive_rhs", _PATH)
naive = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(naive)


@pytest.mark.parametrize("n_modes", [0, 1, 2, 3])
@pytest.mark.parametrize(
    "changes",
    [
        {},
        {
            "aerodynamics.drag_coefficient": 0.3,
            "aerodynamics.atmosphere": "isa",
            "joint.damping": 50.0,
            "joint.offset_deg": 0.3,
            "thrust.misalignment_amplitude_deg": 0.5,
            "thrust.misalignment_frequency": 3.0,
        },
    ],
)
def test_naive_rhs_equals_package_rhs(n_modes, changes):
    model = sf.assemble(sf.paper_case(n_modes).with_changes(**changes))
    rng = np.random.default_rng(n_modes)
    nd = model.layout.n_dof
    for _ in range(5):
        y = rng.normal(size=2 * nd) * 0.02
        y[1] = rng.uniform(0.0, 20e3)
        y[2:4] = rng.uniform(-1.0, 1.0) + rng.normal(size=2) * 0.01
        y[nd : nd + 2] = rng.normal(size=2) * 400.0
        for thrust_on in (0.0, 1.0):
            a = rhs(0.7, y, thrust_on, model.arrays)
            b = naive.naive_rhs(0.7, y, thrust_on, model.arrays)
            assert np.allclose(a, b, rtol=1e-11, atol=1e-9 * np.abs(a).max())
