"""Result objects: a flight's samples, status, derived quantities and summary.

A :class:`Trajectory` holds the sampled state and the joint contact region at each sample,
the list of events (contact switches, burn-out, impact) and the run status. Derived
quantities are computed after the solve, never inside the right-hand side.
"""

from __future__ import annotations

import enum
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from slenderflight.assembly import Model
from slenderflight.atmosphere import wind_of
from slenderflight.io import case_to_toml
from slenderflight.joint import joint_moment, region_name
from slenderflight.output import OutputSet, package_version

if TYPE_CHECKING:  # xarray is imported when a result is exported, not to fly
    import xarray as xr


class Status(enum.Enum):
    """How a flight ended; the value is the message."""

    IMPACT = "ground impact: altitude of the joint back to zero"
    MAX_TIME = "reached solver.max_time before ground impact"
    LIMIT = "stopped: the state left the model's validity limits"
    FAILED = "stopped: the integrator failed (non-finite or unresolvable state)"
    MAX_SWITCHES = "stopped: more joint contact switches than solver.max_switches"
    WALL_TIME = "stopped: the flight used up solver.max_wall_time"
    INTERRUPTED = "stopped: interrupted (Ctrl-C or a cancel request)"

    @property
    def ok(self) -> bool:
        """True for a flight that ended normally (impact or maximum time)."""
        return self in (Status.IMPACT, Status.MAX_TIME)


@dataclass(frozen=True)
class Event:
    """Something that happened at time ``t``: 'contact', 'burnout', 'impact', 'limit'."""

    t: float
    kind: str
    detail: str = ""
    region: int | None = None  # for 'contact': the joint region entered


@dataclass(frozen=True)
class Trajectory:
    """A flight: samples of the state ``y`` at times ``t`` and the joint region there."""

    model: Model
    t: np.ndarray
    y: np.ndarray  # (n_samples, n_state)
    region: np.ndarray  # (n_samples,) int
    events: tuple[Event, ...]
    status: Status
    message: str
    n_rhs: int = 0
    wall_time: float = 0.0
    solver: dict = field(default_factory=dict)

    # ---------------------------------------------------------------- derived
    @property
    def n_switches(self) -> int:
        """Number of joint contact-region changes."""
        return sum(1 for e in self.events if e.kind == "contact")

    def region_times(self, t_from: float = 0.0) -> dict[str, float]:
        """Seconds spent in each joint region ('lower', 'slack', 'upper') after ``t_from``.

        Exact: the intervals run between the located contact events, not between samples.
        """
        changes = [(float(self.t[0]), int(self.region[0]))]
        changes += [(e.t, e.region) for e in self.events if e.kind == "contact"]
        ends = [t for t, _ in changes[1:]] + [float(self.t[-1])]
        out = {"lower": 0.0, "slack": 0.0, "upper": 0.0}
        for (start, region), end in zip(changes, ends, strict=True):
            out[region_name(region)] += max(0.0, end - max(start, t_from))
        return out

    def derived(self) -> dict[str, np.ndarray]:
        """Derived time histories (SI, radians)."""
        p = self.model.arrays
        lay = self.model.layout
        y = self.y
        nd = lay.n_dof
        delta = y[:, 3] - y[:, 2] - p.joint_offset
        out = {
            "joint_angle": y[:, 3] - y[:, 2],
            "joint_rate": y[:, nd + 3] - y[:, nd + 2],
            "joint_moment": _joint_moments(delta, p.joint_half_width, p.joint_stiffness)
            + p.joint_damping * (y[:, nd + 3] - y[:, nd + 2]),
            "speed": np.hypot(y[:, nd], y[:, nd + 1]),
            "altitude": y[:, 1],
            "flight_path_angle": np.arctan2(y[:, nd + 1], y[:, nd]),
        }
        for j in range(2):
            th = y[:, 2 + j]
            vx, vy = y[:, nd] - wind_of(p, y[:, 1]), y[:, nd + 1]  # through the air
            u_ax = vx * np.cos(th) + vy * np.sin(th)
            v_n = -vx * np.sin(th) + vy * np.cos(th)
            out[f"angle_of_attack{j + 1}"] = np.arctan2(-v_n, u_ax)
            eta = y[:, lay.eta(j)]
            out[f"tip_deflection{j + 1}"] = eta @ p.tip_phi[j, : lay.n_modes[j]]
        return out

    # ---------------------------------------------------------------- summary
    def summary(self) -> dict:
        """Range, apogee, flight time, final attitude, impact speed, switches and status.

        ``impact_speed_m_s`` is None unless the flight ended at ground impact.
        """
        lay = self.model.layout
        nd = lay.n_dof
        last = self.y[-1]
        return {
            "case": self.model.case.name,
            "status": self.status.name.lower(),
            "message": self.message,
            "range_m": float(last[0]),
            "max_height_m": float(self.y[:, 1].max()),
            "flight_time_s": float(self.t[-1]),
            "final_pitch_deg": math.degrees(last[2]),
            "final_pitch_forward_deg": math.degrees(last[3]),
            "final_joint_angle_deg": math.degrees(last[3] - last[2]),
            "final_joint_region": region_name(int(self.region[-1])),
            "impact_speed_m_s": (
                float(math.hypot(last[nd], last[nd + 1])) if self.status is Status.IMPACT else None
            ),
            "joint_switches": self.n_switches,
            "rhs_evaluations": int(self.n_rhs),
            "wall_time_s": float(self.wall_time),
        }

    # ---------------------------------------------------------------- export
    def to_xarray(self) -> xr.Dataset:
        """All states and derived quantities on a ``time`` coordinate."""
        import xarray as xr

        lay = self.model.layout
        names = lay.coordinate_names()
        data = {}
        units = {"X": "m", "Y": "m", "theta1": "rad", "theta2": "rad"}
        for i, name in enumerate(names):
            unit = units.get(name, "m")
            data[name] = ("time", self.y[:, i], {"units": unit})
            data[f"{name}_rate"] = ("time", self.y[:, lay.n_dof + i], {"units": f"{unit}/s"})
        derived_units = {
            "joint_angle": "rad",
            "joint_rate": "rad/s",
            "joint_moment": "N m",
            "speed": "m/s",
            "altitude": "m",
            "flight_path_angle": "rad",
            "angle_of_attack1": "rad",
            "angle_of_attack2": "rad",
            "tip_deflection1": "m",
            "tip_deflection2": "m",
        }
        for name, values in self.derived().items():
            data[name] = ("time", values, {"units": derived_units[name]})
        data["contact_region"] = (
            "time",
            self.region.astype(np.int8),
            {"description": "-1 lower contact, 0 slack, +1 upper contact (linear joint: 0)"},
        )
        summary = self.summary()
        attrs = {
            k: (v if not isinstance(v, bool) else int(v))
            for k, v in summary.items()
            if v is not None  # NetCDF has no null attribute: absent means None
        }
        attrs["slenderflight_version"] = package_version()
        attrs["events"] = json.dumps([[e.t, e.kind, e.detail] for e in self.events])
        attrs["case_toml"] = case_to_toml(self.model.case)
        return xr.Dataset(data, coords={"time": ("time", self.t, {"units": "s"})}, attrs=attrs)

    def summary_file(self) -> dict:
        """What ``summary.json`` holds: :meth:`summary`, the package version and the case."""
        return {
            **self.summary(),
            "slenderflight_version": package_version(),
            "case_file": case_to_toml(self.model.case),
        }

    def netcdf_bytes(self) -> bytes:
        """``trajectory.nc`` in memory (written to disk by the caller, never by HDF5)."""
        return bytes(self.to_xarray().to_netcdf(engine="h5netcdf"))

    def stage(self, outputs: OutputSet) -> dict[str, Path]:
        """Write ``trajectory.nc`` and ``summary.json`` into an :class:`OutputSet`."""
        nc = outputs.write_bytes("trajectory.nc", self.netcdf_bytes())
        js = outputs.write_bytes("summary.json", json.dumps(self.summary_file(), indent=2) + "\n")
        return {"netcdf": nc, "summary": js}

    def write(self, directory: str | Path) -> dict[str, Path]:
        """Write ``trajectory.nc`` and ``summary.json`` into ``directory`` as one set.

        The files replace the previous ``run`` set there atomically (see
        :mod:`slenderflight.output`); raises ``OutputError`` or ``WriteError``.
        """
        with OutputSet(directory, "run") as outputs:
            try:
                staged = self.stage(outputs)
                outputs.commit(**self.manifest_meta())
            except BaseException as err:
                outputs.fail(str(err) or type(err).__name__, status=self.status.name.lower())
                raise
        return {key: Path(directory) / path.name for key, path in staged.items()}

    def manifest_meta(self) -> dict:
        """The set's description in ``manifest.json``: status, case name and case file."""
        return {
            "status": self.status.name.lower(),
            "message": self.message,
            "case_name": self.model.case.name,
            "case_toml": case_to_toml(self.model.case),
        }


@njit(cache=True)
def _joint_moments(delta, half_width, stiffness):
    out = np.empty(delta.size)
    for i in range(delta.size):
        out[i] = joint_moment(delta[i], half_width, stiffness)
    return out
