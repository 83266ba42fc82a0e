"""Eigen-analysis of the linearised vehicle versus airspeed; divergence and flutter speeds.

* :func:`eigen_sweep` - all eigenvalues and eigenvectors over a speed grid, each branch
  followed from speed to speed by eigenvector continuity (an assignment problem on the modal
  assurance criterion, not by sorting), labelled by its dominant coordinate.
* :func:`critical_speeds` - divergence (a real root crossing zero, located as the sign change
  of ``det A(U)``, which is the product of the roots) and flutter (a complex pair crossing
  the imaginary axis), each refined by Brent's method to 0.01 m/s.

Frequencies are ``|Im lambda|`` [rad/s]; damping ratios ``-Re lambda / |lambda|``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import xarray as xr
from scipy.optimize import brentq, linear_sum_assignment

from slenderflight.assembly import Model
from slenderflight.linearize import LinearSystem, linearize, structural_modes

SPEED_TOL = 0.01  # m/s
REAL_TOL = 1e-7  # |Im| / |lambda| below which a root counts as real


@dataclass(frozen=True)
class EigenSweep:
    """Tracked eigenvalues over speed: ``eigenvalues[k, b]`` is branch ``b`` at ``speeds[k]``."""

    speeds: np.ndarray
    eigenvalues: np.ndarray  # (n_speeds, n_branches) complex
    shapes: np.ndarray  # (n_speeds, n_branches, n_states) complex, unit norm
    state_names: tuple[str, ...]
    labels: tuple[str, ...]
    joint_stiffness: float
    joint_region: int | None = None  # the joint law's region linearised, if one was named

    @property
    def frequencies(self) -> np.ndarray:
        """Damped frequency |Im lambda| [rad/s]."""
        return np.abs(self.eigenvalues.imag)

    @property
    def damping_ratios(self) -> np.ndarray:
        """-Re lambda / |lambda| (1 for a stable real root, -1 for an unstable one)."""
        mag = np.abs(self.eigenvalues)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(mag > 0, -self.eigenvalues.real / mag, 0.0)

    def to_xarray(self) -> xr.Dataset:
        """Eigenvalues, frequencies and damping on (speed, branch)."""
        coords = {
            "speed": ("speed", self.speeds, {"units": "m/s"}),
            "branch": np.arange(self.eigenvalues.shape[1]),
            "label": ("branch", list(self.labels)),
            "state": ("state", list(self.state_names)),
        }
        return xr.Dataset(
            {
                "real": (("speed", "branch"), self.eigenvalues.real, {"units": "1/s"}),
                "imag": (("speed", "branch"), self.eigenvalues.imag, {"units": "rad/s"}),
                "frequency": (("speed", "branch"), self.frequencies, {"units": "rad/s"}),
                "damping_ratio": (("speed", "branch"), self.damping_ratios),
                "shape_real": (("speed", "branch", "state"), self.shapes.real),
                "shape_imag": (("speed", "branch", "state"), self.shapes.imag),
            },
            coords=coords,
            attrs={"joint_stiffness": self.joint_stiffness},
        )


@dataclass(frozen=True)
class CriticalSpeed:
    """A divergence or flutter onset."""

    kind: str  # "divergence" or "flutter"
    speed: float
    frequency: float  # rad/s (0 for divergence)
    branch_label: str = ""
    #: True when the vehicle is already unstable at the lowest swept speed above zero, so the
    #: onset lies below it (``speed`` is then that lowest speed)
    below_range: bool = False


@dataclass(frozen=True)
class StabilityResult:
    """Sweep and critical speeds for one joint stiffness."""

    sweep: EigenSweep
    critical: tuple[CriticalSpeed, ...] = field(default_factory=tuple)

    def first(self, kind: str) -> CriticalSpeed | None:
        """Lowest critical speed of ``kind`` in the swept range, or None."""
        found = [c for c in self.critical if c.kind == kind]
        return min(found, key=lambda c: c.speed) if found else None


def _eig(system: LinearSystem) -> tuple[np.ndarray, np.ndarray]:
    values, vectors = np.linalg.eig(system.matrix)
    vectors /= np.linalg.norm(vectors, axis=0)
    return values, vectors


def _match(prev_vals, prev_vecs, vals, vecs) -> np.ndarray:
    """Permutation of the new roots that continues the previous branches."""
    mac = np.abs(prev_vecs.conj().T @ vecs) ** 2
    scale = np.abs(prev_vals)[:, None] + np.abs(vals)[None, :] + 1.0
    cost = (1.0 - mac) + 0.5 * np.abs(prev_vals[:, None] - vals[None, :]) / scale
    _, cols = linear_sum_assignment(cost)
    return cols


def _label(
    value: complex,
    vector: np.ndarray,
    names: tuple[str, ...],
    model: Model,
    elastic_min: float,
    joint_stiffness: float,
) -> str:
    """Dominant motion of a mode: rigid pitch, joint, or bending of a section.

    Roots well below the lowest elastic frequency of the structure (``elastic_min``) are the
    rigid-body flight modes. The others are named after the part that stores most strain
    energy in the mode: the joint ``K |d theta|^2 / 2`` or section j ``eta^H K_j eta / 2``,
    evaluated from the rates (``lambda`` times the displacements, the same in every state
    set).
    """
    if abs(value) < 0.5 * elastic_min:
        return "rigid pitch"
    p = model.arrays
    lay = model.layout
    index = {name: i for i, name in enumerate(names)}
    rates = np.zeros(lay.n_dof, dtype=complex)
    for k, coord in enumerate(lay.coordinate_names()[2:], start=2):
        # a joint held by friction has no theta2 of its own: it moves with theta1
        rates[k] = vector[index.get(f"{coord}_rate", index.get("theta1_rate"))]
    strain = {"joint": 0.5 * joint_stiffness * abs(rates[3] - rates[2]) ** 2}
    for j in range(2):
        eta = rates[lay.eta(j)]
        stiff = p.modal_stiff[j, : eta.size, : eta.size]
        strain[f"bending {j + 1}"] = 0.5 * float(np.real(eta.conj() @ stiff @ eta))
    return max(strain, key=strain.get)


def eigen_sweep(
    model: Model,
    speeds,
    *,
    joint_stiffness: float | None = None,
    joint_region: int | None = None,
    gravity: bool = False,
    thrust: bool = False,
) -> EigenSweep:
    """Eigenvalues of the linearised vehicle at each speed, tracked as branches."""
    speeds = np.asarray(speeds, dtype=float)
    if speeds.ndim != 1 or speeds.size == 0 or np.any(np.diff(speeds) <= 0):
        raise ValueError("speeds must be a non-empty, strictly increasing 1-D sequence")
    if speeds[0] < 0:
        raise ValueError(f"speeds must be >= 0 m/s, got {speeds[0]}")
    kw = {
        "joint_stiffness": joint_stiffness,
        "joint_region": joint_region,
        "gravity": gravity,
        "thrust": thrust,
    }
    # sweep on U > 0 only so that all speeds share one state set; U = 0 is nudged up
    grid = np.where(speeds == 0.0, min(1e-3, 0.5 * speeds[1]) if speeds.size > 1 else 1e-3, speeds)
    systems = [linearize(model, u, **kw) for u in grid]
    vals, vecs = _eig(systems[0])
    all_vals = [vals]
    all_vecs = [vecs]
    for system in systems[1:]:
        new_vals, new_vecs = _eig(system)
        order = _match(all_vals[-1], all_vecs[-1], new_vals, new_vecs)
        all_vals.append(new_vals[order])
        all_vecs.append(new_vecs[:, order])
    names = systems[0].state_names
    ref = int(np.searchsorted(grid, 1.0))  # label at the first speed of at least 1 m/s
    ref = min(ref, len(all_vecs) - 1)
    k_joint = systems[0].joint_stiffness
    omega = structural_modes(model, k_joint)[0]
    elastic = omega[omega > 1e-6 * max(omega.max(), 1.0)]
    elastic_min = float(elastic.min()) if elastic.size else np.inf
    labels = tuple(
        _label(all_vals[ref][b], all_vecs[ref][:, b], names, model, elastic_min, k_joint)
        for b in range(vals.size)
    )
    return EigenSweep(
        speeds=speeds,
        eigenvalues=np.array(all_vals),
        shapes=np.transpose(np.array(all_vecs), (0, 2, 1)),
        state_names=names,
        labels=labels,
        joint_stiffness=systems[0].joint_stiffness,
        joint_region=joint_region,
    )


def _signed_det(matrix: np.ndarray) -> float:
    """Sign-preserving, scale-compressed determinant (the product of the roots)."""
    sign, logdet = np.linalg.slogdet(matrix)
    return float(sign * np.exp(logdet / matrix.shape[0])) if np.isfinite(logdet) else 0.0


def critical_speeds(model: Model, sweep: EigenSweep, *, gravity=False, thrust=False):
    """Divergence and flutter onsets within the sweep's range, refined to 0.01 m/s."""
    if sweep.joint_region is not None:
        kw = {"joint_region": sweep.joint_region, "gravity": gravity, "thrust": thrust}
    else:
        kw = {"joint_stiffness": sweep.joint_stiffness, "gravity": gravity, "thrust": thrust}
    return locate_critical(sweep, lambda s: linearize(model, s, **kw).matrix)


def locate_critical(sweep: EigenSweep, matrix_at) -> tuple[CriticalSpeed, ...]:
    """Critical speeds from a tracked sweep and the system matrix as a function of speed."""
    speeds = sweep.speeds
    found: list[CriticalSpeed] = []
    positive = speeds > 0
    u = speeds[positive]
    lowest = np.linalg.eigvals(matrix_at(u[0]))
    real = lowest[np.abs(lowest.imag) <= REAL_TOL * np.maximum(np.abs(lowest), 1.0)].real
    if real.size and real.max() > 1e-6 * max(np.abs(lowest).max(), 1.0):
        found.append(CriticalSpeed("divergence", float(u[0]), 0.0, "", below_range=True))
    dets = np.array([_signed_det(matrix_at(s)) for s in u])
    for k in range(u.size - 1):
        if dets[k] == 0.0 or np.sign(dets[k]) == np.sign(dets[k + 1]):
            continue
        root = brentq(lambda s: _signed_det(matrix_at(s)), u[k], u[k + 1], xtol=SPEED_TOL / 10)
        # a real root crossing zero: divergence if a real root becomes positive
        vals = np.linalg.eigvals(matrix_at(root + SPEED_TOL))
        real = vals[np.abs(vals.imag) <= REAL_TOL * np.maximum(np.abs(vals), 1.0)]
        kind = "divergence" if real.size and real.real.max() > 0 else "restabilisation"
        found.append(CriticalSpeed(kind, float(root), 0.0))
    lam = sweep.eigenvalues[positive]
    for b in range(lam.shape[1]):
        branch = lam[:, b]
        oscillatory = np.abs(branch.imag) > REAL_TOL * np.maximum(np.abs(branch), 1.0)
        for k in range(u.size - 1):
            if not (oscillatory[k] and oscillatory[k + 1]):
                continue
            if branch[k].real < 0.0 <= branch[k + 1].real and branch[k].imag > 0:

                def real_part(s, k=k, branch=branch):
                    frac = (s - u[k]) / (u[k + 1] - u[k])
                    guess = branch[k] + frac * (branch[k + 1] - branch[k])
                    vals = np.linalg.eigvals(matrix_at(s))
                    return vals[np.argmin(np.abs(vals - guess))].real

                root = brentq(real_part, u[k], u[k + 1], xtol=SPEED_TOL / 10)
                vals = np.linalg.eigvals(matrix_at(root))
                freq = abs(vals[np.argmin(np.abs(vals - branch[k]))].imag)
                found.append(CriticalSpeed("flutter", float(root), float(freq), sweep.labels[b]))
    return tuple(sorted(found, key=lambda c: c.speed))


def stability(
    model: Model,
    speeds,
    *,
    joint_stiffness: float | None = None,
    joint_region: int | None = None,
    gravity=False,
    thrust=False,
) -> StabilityResult:
    """Sweep plus critical speeds for one joint stiffness or one region of the joint's law
    (see :func:`slenderflight.linearize.linearize`)."""
    sweep = eigen_sweep(
        model,
        speeds,
        joint_stiffness=joint_stiffness,
        joint_region=joint_region,
        gravity=gravity,
        thrust=thrust,
    )
    return StabilityResult(sweep, critical_speeds(model, sweep, gravity=gravity, thrust=thrust))


def divergence_by_modes(case, speeds, modes, **options) -> dict[int, CriticalSpeed | None]:
    """The first divergence of ``case`` with ``n`` modes per section, for each ``n`` in
    ``modes`` (the paper's Table 5 study); None where there is none in ``speeds``.
    ``options`` go to :func:`stability` (``gravity``, ``thrust``)."""
    from slenderflight.assembly import assemble

    found = {}
    for n in modes:
        changed = case.with_changes(**{"sections.0.n_modes": n, "sections.1.n_modes": n})
        found[n] = stability(assemble(changed), speeds, **options).first("divergence")
    return found


MAX_SPEEDS = 100_000


def parse_speeds(text: str, option: str = "--speeds") -> np.ndarray:
    """``"start:stop:step"`` (stop included when on the grid) or a comma list, in m/s.

    Speeds must be finite and >= 0, a list strictly increasing, a range with step > 0 and
    stop > start, and at most :data:`MAX_SPEEDS` of them; anything else is a ValueError
    that names ``option``.
    """
    usage = (
        f"{option} must be START:STOP:STEP (finite, START >= 0, STOP > START, STEP > 0) or a "
        f"comma list of increasing finite speeds >= 0 [m/s]; got {text!r}"
    )
    parts = [p.strip() for p in str(text).split(":" if ":" in str(text) else ",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise ValueError(usage) from None
    if not values or not np.all(np.isfinite(values)):
        raise ValueError(usage)
    if ":" in str(text):
        if len(values) != 3:
            raise ValueError(usage)
        start, stop, step = values
        if start < 0 or step <= 0 or stop <= start:
            raise ValueError(usage)
        ratio = (stop - start) / step
        if not ratio < MAX_SPEEDS:  # also an overflow to inf
            raise ValueError(
                f"{option} {text!r} gives more than {MAX_SPEEDS} speeds (use a larger step)"
            )
        count = int(np.floor(ratio + 1e-9)) + 1
        return start + step * np.arange(count)
    if values[0] < 0 or any(b <= a for a, b in zip(values, values[1:], strict=False)):
        raise ValueError(usage)
    if len(values) > MAX_SPEEDS:
        raise ValueError(f"{option} gives {len(values)} speeds, more than {MAX_SPEEDS}")
    return np.array(values)


def modes_table(sweep: EigenSweep, n_lowest: int = 8) -> list[dict]:
    """Rows for the lowest branches (one per conjugate pair): label, frequency and damping
    ratio at the first, middle and last speed."""
    first = sweep.eigenvalues[0]
    picks = [b for b in np.argsort(np.abs(first)) if first[b].imag >= 0][:n_lowest]
    rows = []
    for b in picks:
        row = {"branch": int(b), "label": sweep.labels[b]}
        for k, tag in ((0, "first"), (sweep.speeds.size // 2, "mid"), (-1, "last")):
            row[f"speed_{tag}"] = float(sweep.speeds[k])
            row[f"frequency_{tag}"] = float(sweep.frequencies[k, b])
            row[f"damping_{tag}"] = float(sweep.damping_ratios[k, b])
        rows.append(row)
    return rows
