"""The case schema: every input of a flight, validated when built, in SI units.

A :class:`Case` is the validated form of a case file. Lengths are in metres, masses in
kilograms, times in seconds, forces in newtons, angles in radians *inside* the package.
Angles enter the schema only through fields whose name ends in ``_deg``; the ``*_rad``
properties convert them once, at this edge.

Conventions (see ``docs/model.md``):

* ``sections[0]`` is the aft section (section 1 of the paper, thrust at its tail),
  ``sections[1]`` the forward section (section 2, nose). Both body frames sit at the joint.
* Every section-local coordinate ``x`` is the distance from the joint along the section,
  ``0 <= x <= length``; ``x = length`` is the tail for section 1 and the nose for section 2.
* The joint angle is ``theta2 - theta1`` (forward minus aft pitch angle). The spring is slack
  while ``|theta2 - theta1 - offset| <= freeplay_total / 2`` and has stiffness ``stiffness``
  outside that dead band.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    field_validator,
    model_validator,
)

SCHEMA_VERSION = 1
#: Upper bound of max_time * sample_rate (about 1 GB of samples for 24 states).
MAX_SAMPLES = 5_000_000

PositiveFloat = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNegativeFloat = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]


class _Strict(BaseModel):
    """Base for all schema blocks: unknown keys are errors, values are frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=False)


class Table(_Strict):
    """A piecewise-linear distribution ``value(x)`` over a section, ``x`` from the joint.

    ``x`` must be strictly increasing, start at 0 and end at the section length (checked by
    the section that owns the table).
    """

    x: list[FiniteFloat] = Field(min_length=2, description="stations from the joint [m]")
    value: list[FiniteFloat] = Field(min_length=2, description="values at the stations")

    @model_validator(mode="after")
    def _check_shape(self) -> Table:
        if len(self.x) != len(self.value):
            raise ValueError(
                f"x has {len(self.x)} stations but value has {len(self.value)}; "
                "they must have the same length"
            )
        if np.any(np.diff(self.x) <= 0.0):
            raise ValueError("x must be strictly increasing")
        return self

    def evaluate(self, x: np.ndarray) -> np.ndarray:
        """Linear interpolation of the table at ``x``."""
        return np.interp(x, self.x, self.value)


Distribution = PositiveFloat | Table


class Section(_Strict):
    """One Euler-Bernoulli beam section, clamped at the joint for its modes."""

    name: str = ""
    length: PositiveFloat = Field(description="section length [m]")
    mass_per_length: Distribution = Field(description="m(x) [kg/m]: uniform value or table")
    bending_stiffness: Distribution = Field(description="EI(x) [N m^2]: uniform or table")
    lift_slope: Table = Field(
        description="L_alpha(x): normal-force-coefficient slope per unit length "
        "[1/(m rad)] referred to the reference area"
    )
    n_modes: int = Field(ge=0, le=8, strict=True, description="number of cantilever modes")
    modal_damping_ratio: NonNegativeFloat = Field(default=0.0, lt=1.0)
    n_elements: int = Field(
        default=60, ge=4, le=400, description="finite elements for tabulated sections"
    )

    @model_validator(mode="after")
    def _check_tables(self) -> Section:
        for field in ("mass_per_length", "bending_stiffness", "lift_slope"):
            table = getattr(self, field)
            if not isinstance(table, Table):
                continue
            if abs(table.x[0]) > 1e-12 or abs(table.x[-1] - self.length) > 1e-9 * self.length:
                raise ValueError(
                    f"{field}.x must run from 0 (the joint) to the section length "
                    f"{self.length} m; got {table.x[0]} .. {table.x[-1]}"
                )
            if field != "lift_slope" and min(table.value) <= 0.0:
                raise ValueError(f"{field}.value must be > 0 everywhere")
        if not self.is_uniform and self.n_modes > self.n_elements // 2:
            raise ValueError(
                f"n_modes ({self.n_modes}) needs n_elements >= {2 * self.n_modes} for a "
                f"tabulated section; got n_elements = {self.n_elements}"
            )
        return self

    @property
    def is_uniform(self) -> bool:
        """True when mass and stiffness are both uniform (closed-form modes apply)."""
        return not isinstance(self.mass_per_length, Table) and not isinstance(
            self.bending_stiffness, Table
        )

    def mass_at(self, x: np.ndarray) -> np.ndarray:
        """Mass per unit length at stations ``x`` [kg/m]."""
        return _evaluate(self.mass_per_length, x)

    def stiffness_at(self, x: np.ndarray) -> np.ndarray:
        """Bending stiffness at stations ``x`` [N m^2]."""
        return _evaluate(self.bending_stiffness, x)


def _evaluate(dist: Distribution, x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if isinstance(dist, Table):
        return dist.evaluate(x)
    return np.full_like(x, float(dist))


class Joint(_Strict):
    """Rotational spring with a symmetric freeplay dead band (paper Fig. 4).

    The joint moment is zero while ``|delta| <= freeplay_total/2`` with
    ``delta = theta2 - theta1 - offset``, and ``stiffness * (|delta| - freeplay_total/2)``
    (restoring) outside. ``freeplay_total_deg = 0`` is a linear spring.
    """

    stiffness: PositiveFloat = Field(description="K outside the dead band [N m/rad]")
    freeplay_total_deg: NonNegativeFloat = Field(
        default=0.0, lt=90.0, description="total dead-band width [deg]"
    )
    offset_deg: FiniteFloat = Field(
        default=0.0, ge=-45.0, le=45.0, description="centre of the dead band [deg]"
    )
    damping: NonNegativeFloat = Field(default=0.0, description="viscous damping [N m s/rad]")

    @property
    def half_width_rad(self) -> float:
        """Half the dead-band width [rad]."""
        return math.radians(self.freeplay_total_deg) / 2.0

    @property
    def offset_rad(self) -> float:
        """Centre of the dead band [rad]."""
        return math.radians(self.offset_deg)


class Aerodynamics(_Strict):
    """Quasi-steady strip aerodynamics and the atmosphere."""

    reference_area: PositiveFloat = Field(description="S [m^2] the lift slopes refer to")
    atmosphere: Literal["constant", "isa"] = "constant"
    density: PositiveFloat = Field(
        default=1.225, description="air density for atmosphere='constant' [kg/m^3]"
    )
    drag_coefficient: NonNegativeFloat = Field(
        default=0.0, description="zero-lift drag coefficient on S, acting at the joint"
    )
    enabled: bool = True


class Thrust(_Strict):
    """Follower thrust at the tail of section 1 along the local (deflected) tangent."""

    force: NonNegativeFloat = Field(default=0.0, description="thrust [N]")
    burn_time: NonNegativeFloat = Field(default=0.0, description="burn duration [s]")
    misalignment_amplitude_deg: FiniteFloat = Field(default=0.0, ge=-10.0, le=10.0)
    misalignment_frequency: NonNegativeFloat = Field(
        default=0.0, description="omega of theta0*sin(omega t) [rad/s]"
    )


class Initial(_Strict):
    """Initial state at t = 0."""

    speed: NonNegativeFloat = Field(le=2.0e4, description="speed of the joint [m/s]")
    launch_angle_deg: FiniteFloat = Field(ge=-90.0, le=90.0, description="flight path angle")
    pitch_deg: FiniteFloat | None = Field(
        default=None, ge=-180.0, le=180.0, description="theta1; defaults to the launch angle"
    )
    joint_angle_deg: FiniteFloat = Field(
        default=0.0, ge=-45.0, le=45.0, description="theta2 - theta1 at t = 0"
    )
    pitch_rate: FiniteFloat = Field(default=0.0, description="theta1_dot = theta2_dot [rad/s]")
    altitude: NonNegativeFloat = Field(default=0.0, description="Y of the joint [m]")
    modal_displacement: list[list[FiniteFloat]] | None = Field(
        default=None, description="eta per section [m of tip deflection per mode]"
    )
    modal_velocity: list[list[FiniteFloat]] | None = None

    @property
    def pitch_rad(self) -> float:
        """theta1 at t = 0 [rad]."""
        deg = self.launch_angle_deg if self.pitch_deg is None else self.pitch_deg
        return math.radians(deg)


COMPILED_METHODS = ("DOP853", "Radau")


class Solver(_Strict):
    """Integration options and run-away limits."""

    backend: Literal["compiled", "scipy"] = Field(
        default="compiled",
        description="compiled: the whole flight in compiled code; scipy: solve_ivp (the reference)",
    )
    method: Literal["DOP853", "RK45", "Radau", "LSODA", "BDF"] = Field(
        default="DOP853",
        description="integration method; the compiled back-end has DOP853 (explicit, the "
        "default) and Radau (implicit Radau IIA); the others need scipy",
    )
    rtol: float = Field(default=1e-7, gt=1e-14, lt=1e-1)
    atol: float = Field(default=1e-9, gt=0.0, lt=1.0)
    max_time: PositiveFloat = Field(default=600.0, description="stop time if no impact [s]")
    sample_rate: PositiveFloat = Field(default=100.0, le=1e5, description="output rate [Hz]")
    max_joint_angle_deg: PositiveFloat = Field(default=30.0, le=180.0)
    max_angle_of_attack_deg: PositiveFloat = Field(default=30.0, le=90.0)
    max_tip_deflection_ratio: PositiveFloat = Field(
        default=0.1, le=1.0, description="|tip deflection| / length that stops the run"
    )
    max_switches: int = Field(default=100_000, ge=1, description="joint contact switches")
    max_wall_time: PositiveFloat | None = Field(
        default=None,
        description="stop the flight (status 'wall_time') after this many seconds of wall "
        "time; none by default",
    )

    @model_validator(mode="after")
    def _bounded_output(self) -> Solver:
        samples = self.max_time * self.sample_rate
        if samples > MAX_SAMPLES:
            raise ValueError(
                f"max_time * sample_rate = {samples:.3g} samples exceeds {MAX_SAMPLES:.0e}; "
                "lower sample_rate or max_time"
            )
        return self

    @model_validator(mode="after")
    def _method_fits_backend(self) -> Solver:
        if self.backend == "compiled" and self.method not in COMPILED_METHODS:
            raise ValueError(
                f"method {self.method!r} needs backend = 'scipy'; the compiled back-end "
                f"has {' and '.join(COMPILED_METHODS)}"
            )
        return self


class Case(_Strict):
    """A complete, validated flight case."""

    schema_version: Literal[1] = SCHEMA_VERSION
    name: str = "case"
    gravity: NonNegativeFloat = Field(default=9.80665, description="g [m/s^2]")
    sections: list[Section] = Field(description="[aft (section 1), forward (section 2)]")
    joint: Joint
    aerodynamics: Aerodynamics
    thrust: Thrust = Thrust()
    initial: Initial
    solver: Solver = Solver()

    @field_validator("sections")
    @classmethod
    def _two_sections(cls, sections: list[Section]) -> list[Section]:
        if len(sections) != 2:
            raise ValueError(
                f"exactly 2 sections are supported (aft, forward); got {len(sections)}"
            )
        return sections

    @model_validator(mode="after")
    def _check_modal_initial(self) -> Case:
        for field in ("modal_displacement", "modal_velocity"):
            values = getattr(self.initial, field)
            if values is None:
                continue
            counts = [s.n_modes for s in self.sections]
            if len(values) != 2 or [len(v) for v in values] != counts:
                raise ValueError(
                    f"initial.{field} must hold one list per section with "
                    f"{counts} entries; got {[len(v) for v in values]}"
                )
        return self

    def with_changes(self, **changes: object) -> Case:
        """Return a re-validated copy with dotted-path changes, e.g. ``{"joint.stiffness": 1}``.

        Sections are addressed as ``sections.0.n_modes``.
        """
        data = self.model_dump()
        for path, value in changes.items():
            keys = path.split(".")
            node = data
            for key in keys[:-1]:
                node = node[int(key)] if isinstance(node, list) else node[key]
            last = keys[-1]
            if isinstance(node, list):
                node[int(last)] = value
            elif last not in node:
                raise KeyError(f"unknown case field {path!r}")
            else:
                node[last] = value
        return Case.model_validate(data)
