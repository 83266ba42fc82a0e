"""Shared helpers: cases derived from the built-in paper case."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import scipy.linalg as sla

import slenderflight as sf
from slenderflight.dynamics import mass_matrix_and_forces
from slenderflight.paper_case import paper_case_dict


def case_dict(n_modes: int = 2, **changes) -> dict:
    """The paper case as a dict with top-level block updates, e.g. ``joint={...}``."""
    d = copy.deepcopy(paper_case_dict(n_modes))
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(d.get(key), dict):
            d[key].update(value)
        else:
            d[key] = value
    return d


def make_model(n_modes: int = 2, **changes) -> sf.Model:
    """Assembled model of :func:`case_dict`."""
    return sf.assemble(sf.case_from_dict(case_dict(n_modes, **changes)))


def states_on_grid(traj: sf.Trajectory, grid: np.ndarray) -> np.ndarray:
    """The samples of ``traj`` at the times of ``grid`` (rounded to 1e-9 s), event samples
    left out, so that two trajectories with different event times can be compared."""
    return traj.y[np.isin(np.round(traj.t, 9), np.round(grid, 9))]


def structural_frequencies(model: sf.Model) -> np.ndarray:
    """Free-free natural frequencies [rad/s] of the structure at rest (linearised).

    M from the model at q = 0; K by central differences of the (linear) restoring forces.
    """
    n = model.layout.n_dof
    y = np.zeros(2 * n)
    mass, _ = mass_matrix_and_forces(0.0, y, 0.0, model.arrays)
    stiff = np.zeros((n, n))
    h = 1e-6
    for i in range(n):
        yp, ym = y.copy(), y.copy()
        yp[i], ym[i] = h, -h
        fp = mass_matrix_and_forces(0.0, yp, 0.0, model.arrays)[1]
        fm = mass_matrix_and_forces(0.0, ym, 0.0, model.arrays)[1]
        stiff[:, i] = -(fp - fm) / (2 * h)
    w2 = sla.eigh(0.5 * (stiff + stiff.T), mass, eigvals_only=True)
    return np.sqrt(np.clip(w2, 0.0, None))


@pytest.fixture(scope="session")
def paper_model() -> sf.Model:
    """The built-in example, two modes per section."""
    return sf.assemble(sf.paper_case())
