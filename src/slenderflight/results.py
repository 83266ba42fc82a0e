"""Result objects: a flight's samples, status, derived quantities and summary.

A :class:`Trajectory` holds the sampled state and the joint contact region at each sample,
the list of events (contact switches, burn-out, apogee, impact) and the run status. Derived
quantities are computed after the solve, never inside the right-hand side.

The samples are the flight's output grid (``solver.sample_rate``) plus the state at every
event and at the end (see :mod:`slenderflight.simulation`). The maxima of the summary are
taken over those samples: their values and times are to the sample spacing, exact where
the maximum falls on an event. ``docs/outputs.md`` lists every summary key and NetCDF
variable.
"""

from __future__ import annotations

import enum
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from slenderflight.assembly import Model, joint_direction
from slenderflight.atmosphere import density_at, wind_of
from slenderflight.integrate.hold import stuck_moment
from slenderflight.io import case_to_toml
from slenderflight.joints.law import EXACT
from slenderflight.joints.registry import law_held, law_moment
from slenderflight.kinematics import along, clamp_velocities
from slenderflight.output import OutputSet, package_version, write_netcdf

if TYPE_CHECKING:  # xarray is imported when a result is exported, not to fly
    import xarray as xr

#: No angle of attack below this speed through the air [m/s] (as the validity limit:
#: ``integrate.common.validity_margin``, ``simulation.limit_name``).
MIN_AIR_SPEED = 1.0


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
    joint: int = 0  # for 'contact': which joint switched (0: the joint nearest the tail)


@dataclass(frozen=True)
class Trajectory:
    """A flight: samples of the state ``y`` at times ``t`` and every joint's region there."""

    model: Model
    t: np.ndarray
    y: np.ndarray  # (n_samples, n_state)
    regions: np.ndarray  # (n_samples, n_joints) int
    events: tuple[Event, ...]
    status: Status
    message: str
    n_rhs: int = 0
    wall_time: float = 0.0
    solver: dict = field(default_factory=dict)
    #: every joint law's memory at each sample, (n_samples, n_joints) (a hysteretic
    #: element's slider position [rad]; 0 for a law without one); None when no law keeps one
    memories: np.ndarray | None = None

    @property
    def region(self) -> np.ndarray:
        """The first joint's region at each sample (the one joint of two sections)."""
        return self.regions[:, 0]

    @property
    def joint_memory(self) -> np.ndarray | None:
        """The first joint law's memory at each sample; None for a law without one."""
        if self.memories is None or not self.model.law(0).stateful:
            return None
        return self.memories[:, 0]

    # ---------------------------------------------------------------- derived
    @property
    def n_switches(self) -> int:
        """Number of joint contact-region changes."""
        return sum(1 for e in self.events if e.kind == "contact")

    def region_times(self, t_from: float = 0.0, joint: int = 0) -> dict[str, float]:
        """Seconds joint ``joint`` spent in each region ('lower', 'slack', 'upper': below,
        in and above the home region) after ``t_from``.

        Exact: the intervals run between the located contact events, not between samples.
        """
        law = self.model.law(joint)
        changes = [(float(self.t[0]), int(self.regions[0, joint]))]
        changes += [
            (e.t, e.region) for e in self.events if e.kind == "contact" and e.joint == joint
        ]
        ends = [t for t, _ in changes[1:]] + [float(self.t[-1])]
        out = {"lower": 0.0, "slack": 0.0, "upper": 0.0}
        for (start, region), end in zip(changes, ends, strict=True):
            # the side of the home region: a multi-stage law's outer stages count with
            # its first stop on that side (and a slider's mode is left out)
            name = _SIDES[law.side(region)]
            out[name] += max(0.0, end - max(start, t_from))
        return out

    def derived(self) -> dict[str, np.ndarray]:
        """Derived time histories at the samples (SI, radians; see ``docs/outputs.md``).

        ``angle_of_attack1/2`` is the angle between each section's axis and the joint's
        velocity through the air at every sample (0 at rest); ``aero_angle_of_attack1/2`` is
        the same where it is reported: NaN where there is no air (aerodynamics off or zero
        density) or below ``MIN_AIR_SPEED`` through the air. ``air_speed``, ``mach`` and
        ``dynamic_pressure`` use the joint's velocity through the air (the ground velocity
        less the wind at its altitude) and the case's atmosphere at the joint's altitude, as
        the aerodynamic loads do; the Mach number is given also where there is no air (the
        speed over the atmosphere's speed of sound), the dynamic pressure is 0 there.
        """
        p = self.model.arrays
        lay = self.model.layout
        y = self.y
        nd = lay.n_dof
        out = {}
        memories = self.memories
        for k, prefix in enumerate(joint_prefixes(p.n_joints)):
            c = joint_direction(p, k)
            angle, rate = along(y[:, :nd], c), along(y[:, nd : 2 * nd], c)
            delta = angle - p.joint_offsets[k]
            memory = np.zeros(delta.size) if memories is None else memories[:, k]
            out[f"{prefix}_angle"] = angle
            out[f"{prefix}_rate"] = rate
            out[f"{prefix}_moment"] = (
                _joint_moments(p, k, delta, rate, np.ascontiguousarray(self.regions[:, k]), memory)
                + p.joint_dampings[k] * rate
                + self._holding_moments(k)
            )
        out["speed"] = np.hypot(y[:, nd], y[:, nd + 1])
        out["altitude"] = y[:, 1]
        out["flight_path_angle"] = np.arctan2(y[:, nd + 1], y[:, nd])
        wind = wind_of(p, y[:, 1])
        alphas, fast = [], []
        for j, (vx, vy) in enumerate(clamp_velocities(p, lay, y)):
            vx = vx - wind  # its clamp point's velocity through the air
            fast.append(vx * vx + vy * vy > MIN_AIR_SPEED**2)
            th = y[:, 2 + j]
            u_ax = vx * np.cos(th) + vy * np.sin(th)
            v_n = -vx * np.sin(th) + vy * np.cos(th)
            alphas.append(np.arctan2(-v_n, u_ax))
            out[f"angle_of_attack{j + 1}"] = alphas[j]
            eta = y[:, lay.eta(j)]
            out[f"tip_deflection{j + 1}"] = eta @ p.tip_phi[j, : lay.n_modes[j]]
        vx, vy = y[:, nd] - wind, y[:, nd + 1]  # the reference point's, through the air
        density, sound = _air_tables(
            np.ascontiguousarray(y[:, 1], dtype=float),
            p.atmosphere_altitude,
            p.atmosphere_density,
            p.atmosphere_scale_height,
            p.sound_altitude,
            p.sound_speed,
        )
        density = p.aero_on * density  # as the right-hand side: no air without aerodynamics
        air_speed = np.hypot(vx, vy)
        out["air_speed"] = air_speed
        out["mach"] = air_speed / sound
        out["dynamic_pressure"] = 0.5 * density * air_speed**2
        air = (p.aero_on > 0.0) & (density > 0.0)
        for j, alpha in enumerate(alphas):
            out[f"aero_angle_of_attack{j + 1}"] = np.where(air & fast[j], alpha, np.nan)
        return out

    # ---------------------------------------------------------------- summary
    def _holding_moments(self, k: int = 0) -> np.ndarray:
        """At the samples where friction holds joint ``k``, the moment that holds it (the
        constraint's, :func:`slenderflight.integrate.hold.stuck_moment`, with every other
        held joint held with it; 0 elsewhere)."""
        p = self.model.arrays
        out = np.zeros(self.t.size)
        if not self.model.law(k).hold_reported:
            return out
        burn = self.model.burn_time
        regions = np.ascontiguousarray(self.regions[:, k])
        for i in np.flatnonzero(_held(p, k, regions)):
            thrust_on = 1.0 if self.t[i] < burn else 0.0
            memory = np.zeros(p.n_joints) if self.memories is None else self.memories[i]
            out[i] = stuck_moment(self.t[i], self.y[i], thrust_on, p, self.regions[i], memory, k)
        return out

    def summary(self) -> dict:
        """Range, apogee, flight time, final attitude, impact speed, switches and status,
        burn-out, the peaks of the flight's loads and the time on each joint region.

        Every value is a number, a string or None (JSON as it is: no NaN). Keys and units
        are listed in ``docs/outputs.md``:

        * ``impact_speed_m_s`` is None unless the flight ended at ground impact;
        * ``burnout_time_s`` / ``burnout_speed_m_s``: the model's burn time and the ground
          speed at the first sample at or after it (the burn-out event's); None without
          thrust or when the flight ended before burn-out;
        * ``apogee_time_s``: the time of the located apogee event (the highest one if there
          are several); None when no apogee was located (still climbing at the end, or
          never climbing);
        * ``max_mach`` and ``max_dynamic_pressure_pa`` (through the air, see
          :meth:`derived`), ``max_angle_of_attack{1,2}_deg`` (absolute value; None where it
          is never reported, e.g. in vacuum) and ``max_joint_moment_n_m`` (absolute value
          of the spring's and the damper's moment), each with its ``..._time_s`` (the first
          sample where the maximum is reached);
        * ``time_lower_s``, ``time_slack_s``, ``time_upper_s``: :meth:`region_times`.

        The maxima are taken over the stored samples (the output grid, every event and the
        end state): their values and times are to the sample spacing
        (``1 / solver.sample_rate``), exact where the maximum falls on an event.

        Computed once (a pass over every derived history) and kept: later calls return a
        copy.
        """
        summary = self.__dict__.get("_summary_cache")
        if summary is None:
            summary = self._summary(self.derived())
            object.__setattr__(self, "_summary_cache", summary)
        return dict(summary)

    def _summary(self, d: dict[str, np.ndarray]) -> dict:
        """:meth:`summary` from the histories of :meth:`derived`."""
        lay = self.model.layout
        nd = lay.n_dof
        n_sec = self.model.arrays.n_sections
        prefixes = joint_prefixes(self.model.arrays.n_joints)
        last = self.y[-1]
        out = {
            "case": self.model.case.name,
            "status": self.status.name.lower(),
            "message": self.message,
            "range_m": float(last[0]),
            "max_height_m": float(self.y[:, 1].max()),
            "flight_time_s": float(self.t[-1]),
            "final_pitch_deg": math.degrees(last[2]),
            "final_pitch_forward_deg": math.degrees(last[2 + n_sec - 1]),
        }
        for k, prefix in enumerate(prefixes):
            out[f"final_{prefix}_angle_deg"] = math.degrees(d[f"{prefix}_angle"][-1])
            out[f"final_{prefix}_region"] = self.model.law(k).outcome(int(self.regions[-1, k]))
        out["impact_speed_m_s"] = (
            float(math.hypot(last[nd], last[nd + 1])) if self.status is Status.IMPACT else None
        )
        out["joint_switches"] = self.n_switches
        if len(prefixes) > 1:
            for k, prefix in enumerate(prefixes):
                out[f"{prefix}_switches"] = sum(
                    1 for e in self.events if e.kind == "contact" and e.joint == k
                )
        out["rhs_evaluations"] = int(self.n_rhs)
        out["wall_time_s"] = float(self.wall_time)
        t = self.t
        burn = float(self.model.burn_time)
        out["burnout_time_s"] = out["burnout_speed_m_s"] = None
        if burn > 0.0 and t[-1] >= burn:
            i = int(np.searchsorted(t, burn, side="left"))  # the burn-out event's sample
            out["burnout_time_s"] = burn
            out["burnout_speed_m_s"] = _finite_or_none(d["speed"][i])
        out["apogee_time_s"] = self._apogee_time()
        out["max_mach"], out["max_mach_time_s"] = _peak(t, d["mach"])
        q, t_q = _peak(t, d["dynamic_pressure"])
        out["max_dynamic_pressure_pa"], out["max_dynamic_pressure_time_s"] = q, t_q
        for j in range(1, n_sec + 1):
            alpha, t_alpha = _peak(t, np.abs(d[f"aero_angle_of_attack{j}"]))
            out[f"max_angle_of_attack{j}_deg"] = None if alpha is None else math.degrees(alpha)
            out[f"max_angle_of_attack{j}_time_s"] = t_alpha
        for prefix in prefixes:
            m, t_m = _peak(t, np.abs(d[f"{prefix}_moment"]))
            out[f"max_{prefix}_moment_n_m"], out[f"max_{prefix}_moment_time_s"] = m, t_m
        for k, prefix in enumerate(prefixes):
            side = "" if len(prefixes) == 1 else f"{prefix}_"
            for region, seconds in self.region_times(joint=k).items():
                out[f"time_{side}{region}_s"] = float(seconds)
        return out

    def _apogee_time(self) -> float | None:
        """The time of the highest located apogee (an event, so one of the samples)."""
        times = [e.t for e in self.events if e.kind == "apogee"]
        if not times:
            return None
        rows = np.minimum(np.searchsorted(self.t, times), self.t.size - 1)
        heights = self.y[rows, 1]
        return float(times[int(np.argmax(heights))])

    # ---------------------------------------------------------------- export
    def to_xarray(self) -> xr.Dataset:
        """All states and derived quantities on a ``time`` coordinate, each with ``units``
        and ``long_name``; the summary (:meth:`summary`) as global attributes (a key whose
        value is None is absent), with the events, the case file and the version.

        The samples are the output grid plus every event and the end state (their times are
        irregular near events). Variables and attributes: ``docs/outputs.md``.
        """
        import xarray as xr

        lay = self.model.layout
        p = self.model.arrays
        names = lay.coordinate_names()
        data = {}
        for i, name in enumerate(names):
            unit, long_name = _state_meta(name, p.n_sections)
            data[name] = ("time", self.y[:, i], {"units": unit, "long_name": long_name})
            data[f"{name}_rate"] = (
                "time",
                self.y[:, lay.n_dof + i],
                {"units": f"{unit}/s", "long_name": f"rate of {long_name}"},
            )
        derived = self.derived()
        for name, values in derived.items():
            unit, long_name = derived_meta(name, p.n_sections)
            data[name] = ("time", values, {"units": unit, "long_name": long_name})
        prefixes = joint_prefixes(p.n_joints)
        for k, prefix in enumerate(prefixes):
            which = "joint" if len(prefixes) == 1 else f"joint {k + 1}"
            data["contact_region" if len(prefixes) == 1 else f"{prefix}_region"] = (
                "time",
                self.regions[:, k].astype(np.int8),
                {
                    "description": "-1 lower contact, 0 slack, +1 upper contact (linear joint: "
                    "0; +-2 ... beyond for a piecewise-linear law); with friction or "
                    "hysteresis 64 * mode is added: mode 0 stuck or elastic, +-1 slipping",
                    "long_name": f"{which} contact region",
                },
            )
            if self.memories is not None and self.model.law(k).stateful:
                data[f"{prefix}_memory"] = (
                    "time",
                    self.memories[:, k],
                    {
                        "units": "rad",
                        "long_name": (
                            "hysteretic element's slider position"
                            + ("" if len(prefixes) == 1 else f" of joint {k + 1}")
                        ),
                    },
                )
        summary = self._summary(derived)
        object.__setattr__(self, "_summary_cache", summary)  # summary() needs no new pass
        attrs = {
            k: (v if not isinstance(v, bool) else int(v))
            for k, v in summary.items()
            if v is not None  # NetCDF has no null attribute: absent means None
        }
        attrs["slenderflight_version"] = package_version()
        attrs["events"] = json.dumps([[e.t, e.kind, e.detail] for e in self.events])
        attrs["case_toml"] = case_to_toml(self.model.case)
        time = ("time", self.t, {"units": "s", "long_name": "time since launch"})
        return xr.Dataset(data, coords={"time": time}, attrs=attrs)

    def summary_file(self) -> dict:
        """What ``summary.json`` holds: :meth:`summary`, the package version and the case."""
        return {
            **self.summary(),
            "slenderflight_version": package_version(),
            "case_file": case_to_toml(self.model.case),
        }

    def netcdf_bytes(self) -> bytes:
        """``trajectory.nc`` in memory: the bytes of the file :meth:`stage` writes (that one
        goes to the disk as HDF5 produces it, without the whole file in memory)."""
        buffer = io.BytesIO()
        write_netcdf(self.to_xarray(), buffer)
        return buffer.getvalue()

    def stage(self, outputs: OutputSet) -> dict[str, Path]:
        """Write ``trajectory.nc`` and ``summary.json`` into an :class:`OutputSet`."""
        nc = outputs.write_netcdf("trajectory.nc", self.to_xarray())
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


#: the time on each side of the joint law's home region, by ``JointLaw.side``
_SIDES = {-1: "lower", 0: "slack", 1: "upper"}


@njit(cache=True)
def _joint_moments(p, k, delta, rate, regions, memory):
    """Joint ``k``'s law's moment at each sample: its spring's from the deflection, its
    contact damping's and its slider's in the sample's region (a held joint's holding moment
    is the constraint's, not computed here: 0)."""
    out = np.empty(delta.size)
    kind, table, params = p.joint_kinds[k], p.joint_tables[k], p.joint_parameters[k]
    for i in range(delta.size):
        spring = law_moment(kind, delta[i], rate[i], table, params, EXACT, memory[i])[0]
        _, contact, slider = law_moment(
            kind, delta[i], rate[i], table, params, regions[i], memory[i]
        )
        out[i] = spring + contact
        out[i] += slider
    return out


@njit(cache=True)
def _held(p, k, regions):
    """Whether joint ``k``'s law holds it at each sample."""
    out = np.empty(regions.size, dtype=np.bool_)
    for i in range(regions.size):
        out[i] = law_held(p.joint_kinds[k], regions[i], p.joint_parameters[k])
    return out


@njit(cache=True)
def _air_tables(altitude, atm_altitude, atm_density, scale_height, sound_altitude, sound_speed):
    """Density [kg/m^3] and speed of sound [m/s] at each altitude, by the right-hand side's
    own table look-up (:func:`slenderflight.atmosphere.density_at`)."""
    density = np.empty(altitude.size)
    sound = np.empty(altitude.size)
    for i in range(altitude.size):
        density[i] = density_at(altitude[i], atm_altitude, atm_density, scale_height)
        sound[i] = density_at(altitude[i], sound_altitude, sound_speed, np.inf)
    return density, sound


def _finite_or_none(value) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


def _peak(t: np.ndarray, values: np.ndarray) -> tuple[float | None, float | None]:
    """The largest finite value and the time of its first sample; (None, None) if none."""
    finite = np.isfinite(values)
    if not finite.any():
        return None, None
    i = int(np.argmax(np.where(finite, values, -np.inf)))
    return float(values[i]), float(t[i])


def joint_prefixes(n_joints: int) -> list[str]:
    """The name each joint's histories and summary keys start with: ``joint`` for the one
    joint of two sections (the names of the two-section outputs), ``joint1 .. jointJ``
    (tail to nose) for more."""
    return ["joint"] if n_joints == 1 else [f"joint{k + 1}" for k in range(n_joints)]


def section_label(j: int, n_sections: int) -> str:
    """The name of section ``j`` (1-based, tail to nose) in the outputs' long names."""
    if n_sections == 2:
        return ("section 1 (aft)", "section 2 (forward)")[j - 1]
    if n_sections == 1:
        return "section 1"
    return f"section {j}" + {1: " (tail)", n_sections: " (nose)"}.get(j, "")


def derived_meta(name: str, n_sections: int = 2) -> tuple[str, str]:
    """``(units, long_name)`` of a history of :meth:`Trajectory.derived`."""
    for prefix, units, what in (
        (
            "aero_angle_of_attack",
            "rad",
            "angle of attack of {} where reported (NaN without "
            f"air or below {MIN_AIR_SPEED:g} m/s air speed)",
        ),
        ("angle_of_attack", "rad", "angle of attack of {} through the air, at every sample"),
        ("tip_deflection", "m", "tip deflection of {}"),
    ):
        if name.startswith(prefix) and name[len(prefix) :].isdigit():
            return units, what.format(section_label(int(name[len(prefix) :]), n_sections))
    if name in DERIVED_META:
        return DERIVED_META[name]
    joint, _, quantity = name.partition("_")  # joint{k}_angle, _rate, _moment
    k = int(joint[5:])
    units, long_name = _JOINT_META[quantity]
    return units, long_name.format(k=k, aft=k, fwd=k + 1)


#: ``(units, long_name)`` of each history of :meth:`Trajectory.derived` that is not per
#: section (the per-section ones: :func:`derived_meta`).
DERIVED_META: dict[str, tuple[str, str]] = {
    "joint_angle": ("rad", "joint angle theta2 - theta1"),
    "joint_rate": ("rad/s", "joint angle rate"),
    "joint_moment": (
        "N m",
        "joint moment: dead-band spring plus damper (+M on section 1, -M on section 2)",
    ),
    "speed": ("m/s", "ground speed of the joint"),
    "altitude": ("m", "altitude of the joint"),
    "flight_path_angle": ("rad", "flight-path angle of the joint's ground velocity"),
    "air_speed": ("m/s", "speed of the joint through the air (ground velocity less the wind)"),
    "mach": ("1", "Mach number: air speed over the speed of sound at the joint's altitude"),
    "dynamic_pressure": ("Pa", "dynamic pressure 0.5 rho V^2 of the air speed (0 without air)"),
}

#: joint k's histories in a chain of more than one joint
_JOINT_META = {
    "angle": ("rad", "angle of joint {k}: theta{fwd} less section {aft}'s tip tangent"),
    "rate": ("rad/s", "rate of the angle of joint {k}"),
    "moment": (
        "N m",
        "moment of joint {k}: its law plus damper (+M on section {aft}, -M on section {fwd})",
    ),
}


def _state_meta(name: str, n_sections: int = 2) -> tuple[str, str]:
    """``(units, long_name)`` of a generalised coordinate."""
    if name == "X":
        return "m", "downrange position of the joint"
    if name == "Y":
        return "m", "altitude of the joint"
    if name.startswith("theta"):
        return "rad", f"pitch angle of {section_label(int(name[5:]), n_sections)}"
    j, i = name[3:].split("_")  # eta{j}_{i}
    return "m", f"modal coordinate {i} of {section_label(int(j), n_sections)} (its tip deflection)"
