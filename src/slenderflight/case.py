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

import difflib
import math
from collections.abc import Callable
from typing import Annotated, Any, Literal, get_args

import numpy as np
from pydantic import (
    BaseModel,
    Discriminator,
    Field,
    Tag,
    ValidationError,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError

from slenderflight.joints import registry as joint_laws
from slenderflight.schema import (
    FiniteFloat,
    NonNegativeFloat,
    PositiveFloat,
    Strict,
    bounded,
    field_error,
)

SCHEMA_VERSION = 1
#: Upper bound of max_time * sample_rate (5e6 samples: 0.64 GB of samples for 16 states;
#: run peaks at 1.9 GB, 2.5 GB with plots).
MAX_SAMPLES = 5_000_000

# Bounds of the schema. Each is physically generous (far beyond any vehicle this model
# describes) and keeps every accepted case finite through assembly and the right-hand side:
# the modal frequencies, masses, loads and the output grid stay well inside float range.
#: Section length [m].
LENGTH_RANGE = (1e-3, 1e4)
#: Mass per unit length, uniform or at every table station [kg/m].
MASS_PER_LENGTH_RANGE = (1e-6, 1e8)
#: Bending stiffness EI, uniform or at every table station [N m^2].
BENDING_STIFFNESS_RANGE = (1e-3, 1e15)
#: Largest ratio of the largest to the smallest value of a mass or stiffness table: beyond
#: it the finite-element eigenproblem loses every digit.
MAX_TABLE_RATIO = 1e6
#: Magnitude of a lift slope at a table station [1/(m rad)].
MAX_LIFT_SLOPE = 1e6
#: Stations of a table.
MAX_TABLE_STATIONS = 1000
#: Characters of a name.
MAX_NAME_LENGTH = 200
# The joint's bounds (JOINT_STIFFNESS_RANGE, MAX_JOINT_*) are in slenderflight.schema,
# beside the laws' fields that use them.
#: Gravity [m/s^2].
MAX_GRAVITY = 1e3
#: Reference area [m^2], air density [kg/m^3] and zero-lift drag coefficient.
REFERENCE_AREA_RANGE = (1e-6, 1e3)
MAX_DENSITY = 1e3
MAX_DRAG_COEFFICIENT = 100.0
#: Largest Mach number of a Mach table, and largest lift-slope factor.
MAX_MACH = 50.0
MAX_LIFT_SCALE = 100.0
#: Speed of sound bounds [m/s]; the ISA sea-level value for atmosphere = "constant".
SPEED_OF_SOUND_RANGE = (1.0, 1e4)
ISA_SEA_LEVEL_SPEED_OF_SOUND = 340.294
#: Largest wind speed [m/s].
MAX_WIND_SPEED = 1e3
MAX_GUSTS = 100
#: Shortest gust [m]: the loads are integrated on fixed strips about 2 cm apart.
MIN_GUST_LENGTH = 1.0
#: Thrust [N], burn time [s] and misalignment frequency [rad/s].
MAX_THRUST = 1e9
MAX_BURN_TIME = 1e6
#: Points of a thrust curve (motor files have tens).
MAX_CURVE_POINTS = 10_000
MAX_PROPELLANT_MASS = 1e8
MAX_MISALIGNMENT_FREQUENCY = 1e6
#: Initial altitude [m], pitch rate [rad/s], modal displacement [m] and velocity [m/s].
MAX_ALTITUDE = 1e6
MAX_PITCH_RATE = 1e4
MAX_MODAL_DISPLACEMENT = 1e4
MAX_MODAL_VELOCITY = 1e6
#: Smallest rtol solve_ivp takes as given (100 machine epsilons; it raises smaller ones).
SCIPY_MIN_RTOL = 100 * float(np.finfo(float).eps)
#: Solver: absolute tolerance, span [s], sample rate [Hz], contact switches, wall time [s].
MIN_ATOL = 1e-30
MAX_TIME_RANGE = (1e-6, 1e10)
SAMPLE_RATE_RANGE = (1e-3, 1e5)
MAX_SWITCHES = 1_000_000_000
MAX_WALL_TIME = 1e7


class CaseError(ValueError):
    """A case file, dictionary or change that does not describe a valid case.

    The message is a header line (what was read: file, dictionary or change) followed by one
    indented line per problem, each naming the dotted field (``sections.0.length: ...``) and,
    for a file, ``file:line:`` of that field first.
    """


_bounded = bounded
Name = Annotated[str, Field(max_length=MAX_NAME_LENGTH)]


def check_columns(axis: str, values: list, **columns: list) -> None:
    """Raise the named error of a table whose ``axis`` column is not strictly increasing,
    or whose other ``columns`` do not have as many points as it."""
    for i in range(1, len(values)):
        if values[i] <= values[i - 1]:
            raise field_error(
                f"{axis}.{i}",
                f"{axis} must be strictly increasing (got {values[i]!r} after {values[i - 1]!r})",
            )
    for name, column in columns.items():
        if len(column) != len(values):
            raise field_error(
                name,
                f"{axis} has {len(values)} points but {name} has {len(column)}; they "
                "must have the same length",
            )


_Strict = Strict


class Table(_Strict):
    """A piecewise-linear distribution ``value(x)`` over a section, ``x`` from the joint.

    ``x`` must be increasing, start at 0 and end at the section length (checked by the
    section that owns the table); a station given twice inside is a step (the value before
    it, then the value after it). Subclasses bound the values.
    """

    x: list[_bounded(0.0, LENGTH_RANGE[1])] = Field(
        min_length=2, max_length=MAX_TABLE_STATIONS, description="stations from the joint [m]"
    )
    value: list[FiniteFloat] = Field(
        min_length=2, max_length=MAX_TABLE_STATIONS, description="values at the stations"
    )

    @model_validator(mode="after")
    def _check_shape(self) -> Table:
        if len(self.x) != len(self.value):
            raise field_error(
                "value",
                f"x has {len(self.x)} stations but value has {len(self.value)}; "
                "they must have the same length",
            )
        for i in range(1, len(self.x)):
            if self.x[i] < self.x[i - 1]:
                raise field_error(
                    f"x.{i}",
                    f"x must be increasing (got {self.x[i]!r} after {self.x[i - 1]!r})",
                )
            if self.x[i] == self.x[i - 1] and (i == 1 or i == len(self.x) - 1):
                raise field_error(
                    f"x.{i}",
                    f"a repeated x (a step) must lie inside the section (got {self.x[i]!r} "
                    "twice at an end)",
                )
            if i >= 2 and self.x[i] == self.x[i - 1] == self.x[i - 2]:
                raise field_error(
                    f"x.{i}",
                    f"x {self.x[i]!r} appears three times; a step is one repeated x "
                    "(the value before it, then the value after it)",
                )
        return self

    def evaluate(self, x: np.ndarray) -> np.ndarray:
        """The table at ``x``: linear between stations; at a step (a repeated x) the value
        after it."""
        xs, vs = np.asarray(self.x, float), np.asarray(self.value, float)
        out = np.interp(x, xs, vs)
        steps = np.flatnonzero(np.diff(xs) == 0.0)
        if steps.size:
            x = np.asarray(x, float)
            for k in steps:
                out = np.where(x == xs[k], vs[k + 1], out)
        return out


class MassTable(Table):
    """Mass per unit length at the stations [kg/m]."""

    value: list[_bounded(*MASS_PER_LENGTH_RANGE)] = Field(
        min_length=2, max_length=MAX_TABLE_STATIONS
    )


class StiffnessTable(Table):
    """Bending stiffness at the stations [N m^2]."""

    value: list[_bounded(*BENDING_STIFFNESS_RANGE)] = Field(
        min_length=2, max_length=MAX_TABLE_STATIONS
    )


class LiftTable(Table):
    """Lift slope at the stations [1/(m rad)]; any sign."""

    value: list[_bounded(-MAX_LIFT_SLOPE, MAX_LIFT_SLOPE)] = Field(
        min_length=2, max_length=MAX_TABLE_STATIONS
    )


def _distribution_kind(value: object) -> str:
    """The branch of ``number | table`` the input means: a table for a mapping, else a number."""
    return "table" if isinstance(value, dict | Table) else "number"


#: Tags of the two branches of a distribution; they appear in pydantic's error locations.
DISTRIBUTION_TAGS = ("number", "table")
DISTRIBUTION_FIELDS = ("mass_per_length", "bending_stiffness")


def _distribution(bounds: tuple[float, float], table: type[Table]) -> Any:
    return Annotated[
        Annotated[_bounded(*bounds), Tag("number")] | Annotated[table, Tag("table")],
        Discriminator(_distribution_kind),
    ]


MassDistribution = _distribution(MASS_PER_LENGTH_RANGE, MassTable)
StiffnessDistribution = _distribution(BENDING_STIFFNESS_RANGE, StiffnessTable)
Distribution = float | Table


class Section(_Strict):
    """One Euler-Bernoulli beam section, clamped at the joint for its modes."""

    name: Name = ""
    length: _bounded(*LENGTH_RANGE) = Field(description="section length [m]")
    mass_per_length: MassDistribution = Field(description="m(x) [kg/m]: uniform value or table")
    bending_stiffness: StiffnessDistribution = Field(description="EI(x) [N m^2]: uniform or table")
    lift_slope: LiftTable = Field(
        description="L_alpha(x): normal-force-coefficient slope per unit length "
        "[1/(m rad)] referred to the reference area"
    )
    n_modes: int = Field(ge=0, le=8, description="number of cantilever modes")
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
            if abs(table.x[0]) > 1e-12:
                raise field_error(
                    f"{field}.x.0",
                    f"x must run from 0 (the joint) to the section length {self.length} m; "
                    f"got {table.x[0]} .. {table.x[-1]}",
                )
            if abs(table.x[-1] - self.length) > 1e-9 * self.length:
                raise field_error(
                    f"{field}.x.{len(table.x) - 1}",
                    f"x must run from 0 (the joint) to the section length {self.length} m; "
                    f"got {table.x[0]} .. {table.x[-1]}",
                )
            if field != "lift_slope" and max(table.value) > MAX_TABLE_RATIO * min(table.value):
                raise field_error(
                    f"{field}.value",
                    f"the largest value is more than {MAX_TABLE_RATIO:.0e} times the smallest "
                    f"({max(table.value)!r} / {min(table.value)!r})",
                )
        if not self.is_uniform and self.n_modes > self.n_elements // 2:
            raise field_error(
                "n_elements",
                f"n_modes ({self.n_modes}) needs n_elements >= {2 * self.n_modes} for a "
                f"tabulated section; got n_elements = {self.n_elements}",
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


class _MachTable(_Strict):
    """Values against Mach number: linear between the points, the end values beyond them
    (one point: a constant). ``mach`` strictly increasing."""

    mach: list[_bounded(0.0, MAX_MACH)] = Field(
        min_length=1, max_length=MAX_TABLE_STATIONS, description="Mach numbers"
    )

    def _check_lengths(self, **columns: list) -> None:
        check_columns("mach", self.mach, **columns)


class DragTable(_MachTable):
    """Zero-lift drag coefficient on S against Mach number (the form RocketPy and
    OpenRocket users have: Mach, CD)."""

    cd: list[_bounded(0.0, MAX_DRAG_COEFFICIENT)] = Field(
        min_length=1, max_length=MAX_TABLE_STATIONS, description="CD on S at each Mach"
    )

    @model_validator(mode="after")
    def _check(self) -> DragTable:
        self._check_lengths(cd=self.cd)
        return self


class LiftMachScale(_MachTable):
    """A factor on each section's lift-slope table against Mach number."""

    aft: list[_bounded(0.0, MAX_LIFT_SCALE)] = Field(
        min_length=1, max_length=MAX_TABLE_STATIONS, description="factor on the aft section"
    )
    forward: list[_bounded(0.0, MAX_LIFT_SCALE)] = Field(
        min_length=1, max_length=MAX_TABLE_STATIONS, description="factor on the forward one"
    )

    @model_validator(mode="after")
    def _check(self) -> LiftMachScale:
        self._check_lengths(aft=self.aft, forward=self.forward)
        return self


class Aerodynamics(_Strict):
    """Quasi-steady strip aerodynamics and the atmosphere."""

    reference_area: _bounded(*REFERENCE_AREA_RANGE) = Field(
        description="S [m^2] the lift slopes refer to"
    )
    atmosphere: Literal["constant", "isa"] = "constant"
    density: PositiveFloat = Field(
        default=1.225, le=MAX_DENSITY, description="air density for atmosphere='constant' [kg/m^3]"
    )
    drag_coefficient: _bounded(0.0, MAX_DRAG_COEFFICIENT) = Field(
        default=0.0, description="zero-lift drag coefficient on S, acting at the joint"
    )
    drag_mach: DragTable | None = Field(
        default=None, description="zero-lift drag coefficient against Mach (instead of it)"
    )
    lift_mach_scale: LiftMachScale | None = Field(
        default=None, description="factor on each section's lift-slope table against Mach"
    )
    speed_of_sound: _bounded(*SPEED_OF_SOUND_RANGE) | None = Field(
        default=None,
        description="for atmosphere='constant' [m/s] (default the ISA sea-level 340.294); "
        "the ISA atmosphere gives its own",
    )
    enabled: bool = True

    @model_validator(mode="after")
    def _check_mach(self) -> Aerodynamics:
        if self.drag_mach is not None and self.drag_coefficient > 0.0:
            raise field_error(
                "drag_mach", "give drag_coefficient or drag_mach (a table over Mach), not both"
            )
        if self.speed_of_sound is not None and self.atmosphere != "constant":
            raise field_error(
                "speed_of_sound",
                "the ISA atmosphere gives the speed of sound by altitude; speed_of_sound is "
                "for atmosphere = 'constant'",
            )
        return self

    @property
    def uses_mach(self) -> bool:
        """Whether a Mach table is given (the loads then follow the flight's Mach number)."""
        return self.drag_mach is not None or self.lift_mach_scale is not None


class ThrustCurve(_Strict):
    """Thrust against time from ignition: linear between the points; the burn ends at the
    last point. ``time`` starts at 0 and is strictly increasing."""

    time: list[_bounded(0.0, MAX_BURN_TIME)] = Field(
        min_length=2, max_length=MAX_CURVE_POINTS, description="time from ignition [s]"
    )
    force: list[_bounded(0.0, MAX_THRUST)] = Field(
        min_length=2, max_length=MAX_CURVE_POINTS, description="thrust [N]"
    )

    @model_validator(mode="after")
    def _check(self) -> ThrustCurve:
        if self.time[0] != 0.0:
            raise field_error(
                "time.0", f"the curve starts at ignition, time 0 (got {self.time[0]!r})"
            )
        check_columns("time", self.time, force=self.force)
        if max(self.force) <= 0.0:
            raise field_error("force", "the curve has no thrust (every force is 0)")
        return self


class Thrust(_Strict):
    """Follower thrust at the tail of section 1 along the local (deflected) tangent: a
    constant ``force`` for ``burn_time``, or a ``curve`` (from a motor file: ``motor_file``
    in a case file, read by :func:`slenderflight.io.load_case`)."""

    force: _bounded(0.0, MAX_THRUST) = Field(default=0.0, description="thrust [N]")
    burn_time: _bounded(0.0, MAX_BURN_TIME) = Field(default=0.0, description="burn duration [s]")
    curve: ThrustCurve | None = Field(
        default=None, description="thrust against time (instead of force and burn_time)"
    )
    motor: Name | None = Field(default=None, description="the motor's designation (a label)")
    misalignment_amplitude_deg: FiniteFloat = Field(default=0.0, ge=-10.0, le=10.0)
    misalignment_frequency: _bounded(0.0, MAX_MISALIGNMENT_FREQUENCY) = Field(
        default=0.0, description="omega of theta0*sin(omega t) [rad/s]"
    )

    @model_validator(mode="after")
    def _one_law(self) -> Thrust:
        if self.curve is not None and (self.force > 0.0 or self.burn_time > 0.0):
            raise field_error(
                "curve", "give force and burn_time (a constant thrust) or curve, not both"
            )
        return self

    @property
    def burn_end(self) -> float:
        """Time of burn-out [s]: 0 when there is no thrust."""
        if self.curve is not None:
            return float(self.curve.time[-1])
        return float(self.burn_time) if self.force > 0.0 else 0.0

    def table(self) -> tuple[np.ndarray, np.ndarray]:
        """``(time [s], force [N])``, linear between points, over the burn (a constant
        thrust is two equal points; no thrust is ``[0], [0]``)."""
        if self.curve is not None:
            return np.array(self.curve.time, float), np.array(self.curve.force, float)
        if self.burn_end == 0.0:
            return np.array([0.0]), np.array([0.0])
        return np.array([0.0, self.burn_time]), np.array([self.force, self.force])

    @property
    def total_impulse(self) -> float:
        """The thrust's integral over the burn [N s] (exact for the linear curve)."""
        t, f = self.table()
        return float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(t))) if t.size > 1 else 0.0


class Propellant(_Strict):
    """The motor's propellant in the aft section: ``mass`` [kg] spread evenly over
    ``x_start`` ... ``x_end`` (distances from the joint [m]). It burns off in proportion to
    the impulse delivered (the mass flow is ``mass * F(t) / total impulse``) and leaves
    through the nozzle at the tail. The section's own mass table is the dry structure (with
    the motor casing)."""

    mass: _bounded(0.0, MAX_PROPELLANT_MASS) | None = Field(
        default=None, description="propellant mass at ignition [kg] (default: the motor file's)"
    )
    x_start: _bounded(0.0, LENGTH_RANGE[1]) = Field(description="grain start from the joint [m]")
    x_end: _bounded(0.0, LENGTH_RANGE[1]) = Field(description="grain end from the joint [m]")

    @model_validator(mode="after")
    def _check(self) -> Propellant:
        if self.mass is None:
            raise field_error(
                "mass", "give the propellant mass [kg] (or a motor_file under [thrust] that has it)"
            )
        if self.mass <= 0.0:
            raise field_error("mass", f"must be positive (got {self.mass!r})")
        if self.x_end <= self.x_start:
            raise field_error(
                "x_end", f"must be beyond x_start = {self.x_start!r} (got {self.x_end!r})"
            )
        return self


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
    pitch_rate: _bounded(-MAX_PITCH_RATE, MAX_PITCH_RATE) = Field(
        default=0.0, description="theta1_dot = theta2_dot [rad/s]"
    )
    altitude: _bounded(0.0, MAX_ALTITUDE) = Field(default=0.0, description="Y of the joint [m]")
    modal_displacement: (
        list[list[_bounded(-MAX_MODAL_DISPLACEMENT, MAX_MODAL_DISPLACEMENT)]] | None
    ) = Field(default=None, description="eta per section [m of tip deflection per mode]")
    modal_velocity: list[list[_bounded(-MAX_MODAL_VELOCITY, MAX_MODAL_VELOCITY)]] | None = None

    @property
    def pitch_rad(self) -> float:
        """theta1 at t = 0 [rad]."""
        deg = self.launch_angle_deg if self.pitch_deg is None else self.pitch_deg
        return math.radians(deg)


COMPILED_METHODS = ("auto", "DOP853", "Radau")


class Solver(_Strict):
    """Integration options and run-away limits."""

    backend: Literal["compiled", "scipy"] = Field(
        default="compiled",
        description="compiled: the whole flight in compiled code; scipy: solve_ivp (the reference)",
    )
    method: Literal["auto", "DOP853", "RK45", "Radau", "LSODA", "BDF"] = Field(
        default="auto",
        description="integration method; the compiled back-end has auto (the default: "
        "DOP853, going over to Radau where DOP853's step is held by stability), DOP853 "
        "(explicit) and Radau (implicit Radau IIA); the others need scipy, where auto "
        "means DOP853",
    )
    rtol: float = Field(default=1e-7, gt=1e-14, lt=1e-1)
    atol: float = Field(default=1e-9, ge=MIN_ATOL, lt=1.0)
    max_time: _bounded(*MAX_TIME_RANGE) = Field(
        default=600.0, description="stop time if no impact [s]"
    )
    sample_rate: _bounded(*SAMPLE_RATE_RANGE) = Field(default=100.0, description="output rate [Hz]")
    max_joint_angle_deg: PositiveFloat = Field(default=30.0, le=180.0)
    max_angle_of_attack_deg: PositiveFloat = Field(default=30.0, le=90.0)
    max_tip_deflection_ratio: PositiveFloat = Field(
        default=0.1, le=1.0, description="|tip deflection| / length that stops the run"
    )
    max_switches: int = Field(
        default=100_000, ge=1, le=MAX_SWITCHES, description="joint contact switches"
    )
    max_wall_time: PositiveFloat | None = Field(
        default=None,
        le=MAX_WALL_TIME,
        description="stop the flight (status 'wall_time') after this many seconds of wall "
        "time; none by default",
    )

    @model_validator(mode="after")
    def _bounded_output(self) -> Solver:
        samples = self.max_time * self.sample_rate
        if samples > MAX_SAMPLES:
            raise field_error(
                "sample_rate",
                f"max_time * sample_rate = {samples:.3g} samples exceeds {MAX_SAMPLES:.0e}; "
                "lower sample_rate or max_time",
            )
        return self

    @model_validator(mode="after")
    def _scipy_rtol(self) -> Solver:
        if self.backend == "scipy" and self.rtol < SCIPY_MIN_RTOL:
            raise field_error(
                "rtol",
                f"rtol below {SCIPY_MIN_RTOL:.3g} (100 machine epsilons) needs backend = "
                "'compiled'; solve_ivp would raise it",
            )
        return self

    @model_validator(mode="after")
    def _method_fits_backend(self) -> Solver:
        if self.backend == "compiled" and self.method not in COMPILED_METHODS:
            raise field_error(
                "method",
                f"method {self.method!r} needs backend = 'scipy'; the compiled back-end "
                f"has {', '.join(COMPILED_METHODS)}",
            )
        return self


class Wind(_Strict):
    """A steady horizontal wind over altitude, in the plane of flight: ``speed`` [m/s]
    towards +X (a head wind for a flight towards +X is negative) at each ``altitude`` [m],
    linear between them, the end values beyond (one point: a uniform wind). It moves the
    air the aerodynamic loads see; the same at every point of the body (the joint's
    altitude)."""

    altitude: list[_bounded(-MAX_ALTITUDE, MAX_ALTITUDE)] = Field(
        min_length=1, max_length=MAX_TABLE_STATIONS, description="altitudes [m]"
    )
    speed: list[_bounded(-MAX_WIND_SPEED, MAX_WIND_SPEED)] = Field(
        min_length=1, max_length=MAX_TABLE_STATIONS, description="wind towards +X [m/s]"
    )

    @model_validator(mode="after")
    def _check(self) -> Wind:
        check_columns("altitude", self.altitude, speed=self.speed)
        return self


class Gust(_Strict):
    """A discrete 1 - cos gust, frozen in space: the air moves at
    ``amplitude/2 (1 - cos(2 pi (z - start)/length))`` for ``start <= z <= start + length``,
    towards ``direction_deg`` (0: +X, 90: up), where ``z`` is the altitude (``across =
    "altitude"``, the launch-vehicle practice of a gust embedded in the wind profile) or the
    downrange distance (``"downrange"``) of each strip of the body, so that each strip meets
    it in turn (the convection delay)."""

    start: _bounded(-MAX_ALTITUDE, MAX_ALTITUDE) = Field(description="where it begins [m]")
    length: _bounded(MIN_GUST_LENGTH, MAX_ALTITUDE) = Field(
        description="its whole length [m] (at least 1 m: the body's strips are about 2 cm)"
    )
    amplitude: _bounded(-MAX_WIND_SPEED, MAX_WIND_SPEED) = Field(description="peak speed [m/s]")
    direction_deg: FiniteFloat = Field(default=90.0, ge=-180.0, le=180.0)
    across: Literal["altitude", "downrange"] = "altitude"


class Case(_Strict):
    """A complete, validated flight case."""

    schema_version: Literal[1] = SCHEMA_VERSION
    name: Name = "case"
    gravity: _bounded(0.0, MAX_GRAVITY) = Field(default=9.80665, description="g [m/s^2]")
    sections: list[Section] = Field(description="[aft (section 1), forward (section 2)]")
    joint: joint_laws.JointSchema = Field(
        description="the joint's law (law = ..., default freeplay) and its fields"
    )
    aerodynamics: Aerodynamics
    thrust: Thrust = Thrust()
    propellant: Propellant | None = Field(
        default=None, description="propellant burnt off during the thrust (aft section)"
    )
    initial: Initial
    wind: Wind | None = Field(default=None, description="steady horizontal wind by altitude")
    gusts: list[Gust] | None = Field(
        default=None, min_length=1, max_length=MAX_GUSTS, description="discrete 1 - cos gusts"
    )
    solver: Solver = Solver()

    @field_validator("schema_version", mode="before")
    @classmethod
    def _exact_version(cls, value: object) -> object:
        # Literal[1] alone would take True and 1.0
        if type(value) is not int or value != SCHEMA_VERSION:
            raise PydanticCustomError(
                "schema_version",
                "{message}",
                {"message": f"this version reads schema_version = {SCHEMA_VERSION} (an integer)"},
            )
        return value

    @field_validator("sections")
    @classmethod
    def _two_sections(cls, sections: list[Section]) -> list[Section]:
        if len(sections) != 2:
            raise PydanticCustomError(
                "section_count",
                "{message}",
                {
                    "message": "exactly 2 sections are supported (aft, forward); "
                    f"got {len(sections)}"
                },
            )
        return sections

    @field_validator("joint", mode="before")
    @classmethod
    def _joint_law(cls, value: object) -> object:
        return joint_laws.normalise_joint(value)

    @model_validator(mode="after")
    def _check_initial_joint(self) -> Case:
        problem = self.joint.initial_angle_problem(self.initial.joint_angle_deg)
        if problem:
            raise field_error("initial.joint_angle_deg", problem)
        return self

    @model_validator(mode="after")
    def _check_modal_initial(self) -> Case:
        for field in ("modal_displacement", "modal_velocity"):
            values = getattr(self.initial, field)
            if values is None:
                continue
            counts = [s.n_modes for s in self.sections]
            if len(values) != 2 or [len(v) for v in values] != counts:
                raise field_error(
                    f"initial.{field}",
                    f"must hold one list per section with {counts} entries; "
                    f"got {[len(v) for v in values]}",
                )
        return self

    @model_validator(mode="after")
    def _check_propellant(self) -> Case:
        prop = self.propellant
        if prop is None:
            return self
        if self.thrust.total_impulse <= 0.0:
            raise field_error(
                "propellant", "a propellant needs a thrust to burn it ([thrust] force or curve)"
            )
        length = self.sections[0].length
        if prop.x_end > length:
            raise field_error(
                "propellant.x_end",
                f"the grain must lie in the aft section, 0 ... {length!r} m from the joint "
                f"(got {prop.x_end!r})",
            )
        return self

    def with_changes(self, **changes: object) -> Case:
        """Return a re-validated copy with dotted-path changes, e.g. ``{"joint.stiffness": 1}``.

        Sections are addressed as ``sections.0.n_modes``, table entries as
        ``sections.0.lift_slope.value.1``. An unknown field, an index out of range, a path
        through a value that has no fields, or an invalid new value raises :class:`CaseError`
        naming the dotted path.
        """
        data = self.model_dump()
        problems = []
        for path, value in changes.items():
            problem = _set_path(data, path, value)
            if problem:
                problems.append(f"  {path}: {problem}")
        if problems:
            raise CaseError(problem_message(f"invalid change of case {self.name!r}", problems))
        try:
            return Case.model_validate(data)
        except ValidationError as err:
            raise CaseError(
                problem_message(f"invalid change of case {self.name!r}", format_problems(err))
            ) from None


def _set_path(data: dict, path: str, value: object) -> str | None:
    """Set ``value`` at the dotted ``path`` of ``data`` in place; the problem, if any."""
    if not isinstance(path, str) or not path:
        return "empty field path"
    keys = path.split(".")
    node: Any = data
    for depth, key in enumerate(keys):
        here = ".".join(keys[:depth]) or "the case"
        last = depth == len(keys) - 1
        if isinstance(node, list):
            if not key.isdigit():
                return f"{here} is a list: {key!r} is not an index (0, 1, ...)"
            index = int(key)
            if index >= len(node):
                return f"index {index} out of range ({here} has {len(node)} entries)"
            if last:
                node[index] = value
                return None
            node = node[index]
        elif isinstance(node, dict):
            # a key of the schema the dump leaves out: another joint law's field
            known = key in node or (last and key in schema_keys(Case, tuple(keys[:depth])))
            if not known:
                return f"unknown field {key!r} in {here} (not part of the case schema)"
            if last:
                node[key] = value
                return None
            node = node[key]
        else:
            kind = "not set" if node is None else f"a {type(node).__name__}, not a block"
            return f"{here} is {kind}: it has no field {key!r}"
    return None


def _shown(value: object) -> str:
    if isinstance(value, bool | int | float | str):
        text = repr(value)
        return f" (got {text[:60]}...)" if len(text) > 64 else f" (got {text})"
    return ""


def _is_tag(loc: list[str], i: int) -> bool:
    """Whether ``loc[i]`` is a union's tag pydantic inserts: a distribution's kind after
    its field, a joint law's name after ``joint``."""
    if i == 0:
        return False
    part, before = loc[i], loc[i - 1]
    if part in DISTRIBUTION_TAGS and before in DISTRIBUTION_FIELDS:
        return True
    return part in joint_laws.NAMES and before == "joint"


def _location(item: dict) -> tuple[str, ...]:
    """The dotted path of one pydantic error: union tags dropped, the sub-field a model
    validator named (:func:`field_error`) appended."""
    loc = [str(part) for part in item["loc"]]
    parts = [part for i, part in enumerate(loc) if not _is_tag(loc, i)]
    field = (item.get("ctx") or {}).get("field")
    if item["type"] == "case_field" and field:
        parts += str(field).split(".")
    return tuple(parts)


_BOUND_WORDS = {
    "greater_than": ("gt", "greater than"),
    "greater_than_equal": ("ge", "greater than or equal to"),
    "less_than": ("lt", "less than"),
    "less_than_equal": ("le", "less than or equal to"),
}


def _number(value: object) -> str:
    """A bound as people write it: 1e-06, 0.001, 1e+15, 45."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        short = f"{value:g}"
        if float(short) == value:
            return short
    return str(value)


def _models_of(annotation) -> list[type[BaseModel]]:
    """The schema blocks an annotation holds (``Refine | None``, ``list[Axis]``, a union of
    joint laws' fields)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    found: list[type[BaseModel]] = []
    for arg in get_args(annotation):
        found += [m for m in _models_of(arg) if m not in found]
    return found


def schema_keys(model: type[BaseModel], table: tuple[str, ...]) -> list[str]:
    """The keys the schema ``model`` allows in the table at ``table`` (keys and list
    indices from the top level: ``()``, ``("sections", "0")``, ``("joint",)``); none where
    the path leaves the schema. Where the table is a union (the joint's laws), the keys of
    every member."""
    nodes: list[type[BaseModel]] = [model]
    for part in table:
        if part.isdigit():
            continue
        nodes = [
            found
            for node in nodes
            if part in node.model_fields
            for found in _models_of(node.model_fields[part].annotation)
        ]
        if not nodes:
            return []
    keys: dict[str, None] = {}
    for node in nodes:
        keys.update(dict.fromkeys(node.model_fields))
    return list(keys)


def did_you_mean(model: type[BaseModel], loc: tuple[str, ...]) -> str:
    """``"; did you mean 'key'?"`` for the unknown key at ``loc`` when a key the schema
    allows there is close to it (difflib), else ``""``."""
    match = difflib.get_close_matches(loc[-1], schema_keys(model, loc[:-1]), n=1, cutoff=0.6)
    return f"; did you mean {match[0]!r}?" if match else ""


def format_problems(
    err: ValidationError,
    prefix: tuple[str, ...] = (),
    where: Callable[[tuple[str, ...]], str] | None = None,
    schema: str = "case",
) -> list[str]:
    """One indented line per problem: ``[where]dotted.field: message (got value)``.

    ``prefix`` is prepended to every location; ``where(location)`` gives a position to
    print first (``file:line: ``) or ``""``; ``schema`` names the schema of unknown keys.
    """
    lines = []
    for item in err.errors():
        loc = prefix + _location(item)
        msg = item["msg"]
        if item["type"] == "extra_forbidden":
            hint = did_you_mean(Case, _location(item)) if schema == "case" and loc else ""
            msg = f"unknown key (not part of the {schema} schema{hint})"
        elif (
            item["type"] == "float_type"
            and len(item["loc"]) >= 2
            and item["loc"][-1] == "number"
            and item["loc"][-2] in DISTRIBUTION_FIELDS
        ):
            msg = "Input should be a number or a table {x = [...], value = [...]}"
        elif item["type"] in _BOUND_WORDS:
            ctx = item.get("ctx") or {}
            key, words = _BOUND_WORDS[item["type"]]
            if key in ctx:
                msg = f"Input should be {words} {_number(ctx[key])}"
        # an unknown key's value is not shown: the file may be any file (a base_file naming
        # a .env), and the key and its line are what the user needs
        hidden = item["type"] in ("case_field", "extra_forbidden")
        shown = "" if hidden else _shown(item.get("input"))
        position = where(loc) if where is not None else ""
        line = f"  {position}{'.'.join(loc) or '(case)'}: {msg}{shown}"
        if line not in lines:
            lines.append(line)
    return lines or ["  (case): invalid (no detail from the validator)"]


def problem_message(header: str, lines: list[str]) -> str:
    """``header (n problems):`` followed by the problem lines."""
    n = len(lines)
    return f"{header} ({n} problem{'s' if n != 1 else ''}):\n" + "\n".join(lines)
