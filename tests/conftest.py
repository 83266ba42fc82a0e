"""Shared helpers: cases derived from the built-in paper case."""

from __future__ import annotations

import copy
import subprocess
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

import slenderflight as sf
from slenderflight.dynamics import mass_matrix_and_forces
from slenderflight.paper_case import paper_case_dict
from slenderflight.simulation import initial_state


@contextmanager
def tmpfs(directory: Path, size: str):
    """A tmpfs of ``size`` (``"200k"``) mounted at the new folder ``directory`` for the
    ``with`` block, unmounted after; the test is skipped where none can be mounted (not
    root)."""
    directory.mkdir()
    mount = ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(directory)]
    if subprocess.run(mount, check=False).returncode != 0:
        pytest.skip("cannot mount a tmpfs here")
    try:
        yield directory
    finally:
        subprocess.run(["umount", str(directory)], check=False)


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


def kicked(model: sf.Model, rate: float, max_time: float, sample_rate: float = 20000.0):
    """The flight of ``model`` with its sections turning apart at ``rate`` [rad/s] from
    the initial state (rtol 1e-11, atol 1e-12): the joint tests' impacts and rattles."""
    y0 = initial_state(model)
    nd = model.layout.n_dof
    y0[nd + 2], y0[nd + 3] = -0.5 * rate, 0.5 * rate
    return sf.simulate(
        model, y0=y0, max_time=max_time, rtol=1e-11, atol=1e-12, sample_rate=sample_rate
    )


def states_on_grid(traj: sf.Trajectory, grid: np.ndarray) -> np.ndarray:
    """The samples of ``traj`` at the times of ``grid`` (rounded to 1e-9 s), event samples
    left out, so that two trajectories with different event times can be compared."""
    return traj.y[np.isin(np.round(traj.t, 9), np.round(grid, 9))]


def contact_times(traj: sf.Trajectory) -> np.ndarray:
    """The times of the located joint contact switches."""
    return np.array([e.t for e in traj.events if e.kind == "contact"])


# The joint-angle error that one contact may add to an integration at ``rtol``, in units of
# rtol * Theta (Theta = 0.785 rad, the pitch angles the tolerance is relative to), for the
# comparisons of whole bouncing flights (tests/verification/test_backends.py, test_radau.py):
# the worst seen is 1.74 (compiled against SciPy DOP853 at rtol 1e-12, with numpy 2.0.0 /
# scipy 1.13.0 / numba 0.60.0; 0.07 with the newest versions); 20 leaves a margin of 11.
CONTACT_ERROR = 20.0
ANGLE_SCALE = 0.785


@dataclass(frozen=True)
class ErrorGrowth:
    """How a flight amplifies a joint-angle error, measured (see :func:`error_growth`).

    ``state`` (per grid row) is the largest relative state change (per component, over its
    range) and ``time`` (per switch) the change of the switch time [s], each per radian of
    initial joint angle and made non-decreasing in time; ``k_grid`` is the number of switches
    before each grid time.
    """

    state: np.ndarray
    time: np.ndarray
    k_grid: np.ndarray

    def state_bound(self, rtol: float) -> np.ndarray:
        """Bound on the relative state difference at each grid time between two integrations
        at ``rtol`` (or tighter): every contact so far adds at most ``CONTACT_ERROR * rtol *
        ANGLE_SCALE`` to the joint angle, and the flight amplifies it by at most ``state``."""
        return np.maximum(self.k_grid, 1) * CONTACT_ERROR * rtol * ANGLE_SCALE * self.state

    def time_bound(self, rtol: float) -> np.ndarray:
        """The same for the k-th switch time [s]."""
        k = np.arange(1, self.time.size + 1)
        return k * CONTACT_ERROR * rtol * ANGLE_SCALE * self.time


def error_growth(model: sf.Model, grid: np.ndarray, max_time: float) -> ErrorGrowth:
    """Fly ``model`` twice at rtol 1e-13, the second time with the initial joint angle 1e-9 rad
    larger, and measure the amplification. At rtol 1e-13 the two runs' own integration errors
    are about 3 % of the 1e-9 response; 1e-9 keeps the response linear (the switch count is
    the same)."""
    delta = 1e-9
    kw = {"rtol": 1e-13, "atol": 1e-15, "max_time": max_time}
    y0 = initial_state(model)
    a = sf.simulate(model, y0=y0, **kw)
    y0[3] += delta
    b = sf.simulate(model, y0=y0, **kw)
    ya, yb = states_on_grid(a, grid), states_on_grid(b, grid)
    scale = np.abs(ya).max(axis=0) + 1e-6
    ta, tb = contact_times(a), contact_times(b)
    assert ta.size == tb.size
    state = np.maximum.accumulate((np.abs(yb - ya) / scale).max(axis=1) / delta)
    time = np.maximum.accumulate(np.abs(tb - ta) / delta)
    return ErrorGrowth(state, time, np.searchsorted(ta, grid, side="right"))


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


# Numerically sensitive tests: also run against the oldest allowed versions by .ci/run
# (``pytest -m numerics`` in a venv installed with .ci/constraints-oldest.txt).
NUMERICS_PATHS = (
    "verification",
    "reproduce",
    "regression",
    "unit/test_edge_cases.py",
    "unit/test_sweep.py",
    "unit/test_batch.py",
    "unit/test_flight_budget.py",
)


def pytest_configure(config):
    # matplotlib up to 3.10.0 at least calls pyparsing's camelCase names and arguments, which
    # pyparsing >= 3.3 deprecates (warned from matplotlib or from pyparsing itself): a
    # dependency's warning about a dependency, not about this package
    config.addinivalue_line("filterwarnings", "ignore::DeprecationWarning:matplotlib.*")
    config.addinivalue_line("filterwarnings", "ignore::DeprecationWarning:pyparsing.*")


def pytest_collection_modifyitems(config, items):
    tests = Path(__file__).parent
    for item in items:
        rel = Path(item.fspath).relative_to(tests).as_posix()
        if any(rel == p or rel.startswith(p + "/") for p in NUMERICS_PATHS):
            item.add_marker(pytest.mark.numerics)


@pytest.fixture(scope="session")
def paper_model() -> sf.Model:
    """The built-in example, two modes per section."""
    return sf.assemble(sf.paper_case())
