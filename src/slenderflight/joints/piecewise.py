"""Piecewise-linear joint laws as data: breakpoints, slopes, preload, contact damping.

:class:`PiecewiseLinear` is the law the case asks for, in SI; :meth:`PiecewiseLinear.table`
packs it into the table the compiled law (:mod:`slenderflight.joints.law`) reads, and
:meth:`PiecewiseLinear.tangent_states` lists the linear laws a linearisation can take (one
per distinct region: the law's bounds). :func:`law_of` reads a validated case's joint.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from slenderflight.joints import law as compiled
from slenderflight.joints.fields import JointFields
from slenderflight.joints.interface import JointLaw
from slenderflight.joints.law import (
    BREAKS,
    DASHPOT,
    E_REF,
    HUNT,
    HYSTERESIS_STIFFNESS,
    M_REF,
    N_ROWS,
    SIZE,
    SLOPE,
    X_REF,
    YIELD,
    compose,
    joint_moment,
    mode_of,
    modes_of,
    region_name,
    regions_of,
    spring_of,
)
from slenderflight.schema import (
    MAX_JOINT_DAMPING,
    FiniteFloat,
    bounded,
    field_error,
)

#: contact damping kinds
DASHPOT_CONTACT, HUNT_CROSSLEY = "dashpot", "hunt-crossley"


@dataclass(frozen=True)
class PiecewiseLinear:
    """A continuous piecewise-linear spring ``M(delta)`` with contact damping.

    ``breakpoints`` [rad] strictly increasing; ``stiffnesses`` [N m/rad] one per region
    (``len(breakpoints) + 1``); ``preload`` [N m] the moment at ``delta = 0``. The home
    region is the one holding ``delta = 0`` (on a breakpoint: the region above it). Outside
    the home region the contact damping acts: ``contact_damping`` per region (a dashpot
    [N m s/rad], or with ``contact = "hunt-crossley"`` the coefficient ``lambda`` of
    ``lambda p rate`` [N m s/rad^2], ``p`` the penetration past the home region's edge).
    """

    breakpoints: tuple[float, ...]
    stiffnesses: tuple[float, ...]
    preload: float = 0.0
    contact: str = DASHPOT_CONTACT
    contact_damping: tuple[float, ...] | None = None

    def __post_init__(self):
        if len(self.stiffnesses) != len(self.breakpoints) + 1:
            raise ValueError("a piecewise-linear law needs one stiffness per region")
        if any(b1 <= b0 for b0, b1 in zip(self.breakpoints, self.breakpoints[1:], strict=False)):
            raise ValueError("breakpoints must increase strictly")
        if self.contact not in (DASHPOT_CONTACT, HUNT_CROSSLEY):
            raise ValueError(f"contact must be {DASHPOT_CONTACT!r} or {HUNT_CROSSLEY!r}")
        if self.contact_damping is not None and len(self.contact_damping) != self.n_regions:
            raise ValueError("contact_damping needs one value per region")

    @property
    def n_regions(self) -> int:
        return len(self.stiffnesses)

    @property
    def home(self) -> int:
        """Index of the home region (code 0)."""
        return int(np.searchsorted(self.breakpoints, 0.0, side="right"))

    def codes(self) -> range:
        """The region codes, lowest first."""
        return range(-self.home, self.n_regions - self.home)

    def with_contact_damping(self, damping) -> PiecewiseLinear:
        """The law with ``damping`` per region (the home region's is ignored unless the law
        has one region)."""
        return PiecewiseLinear(
            self.breakpoints, self.stiffnesses, self.preload, self.contact, tuple(damping)
        )

    def table(self) -> np.ndarray:
        """The compiled law's table (rows of :mod:`slenderflight.joints.law`)."""
        n = self.n_regions
        home = self.home
        k = np.asarray(self.stiffnesses, dtype=float)
        b = np.asarray(self.breakpoints, dtype=float)
        table = np.zeros((N_ROWS, n))
        table[BREAKS, : n - 1] = b
        table[BREAKS, n - 1] = home
        table[SIZE, 0] = n
        table[SLOPE] = k
        # each region's reference point is its edge nearer the home region (0 for home),
        # where its moment and energy are carried over from the region inside it
        table[M_REF, home] = self.preload
        for i in range(home + 1, n):
            x0 = table[X_REF, i - 1]
            table[X_REF, i] = b[i - 1]
            d = b[i - 1] - x0
            table[M_REF, i] = table[M_REF, i - 1] + k[i - 1] * d
            table[E_REF, i] = table[E_REF, i - 1] + table[M_REF, i - 1] * d + 0.5 * k[i - 1] * d * d
        for i in range(home - 1, -1, -1):
            x0 = table[X_REF, i + 1]
            table[X_REF, i] = b[i]
            d = b[i] - x0
            table[M_REF, i] = table[M_REF, i + 1] + k[i + 1] * d
            table[E_REF, i] = table[E_REF, i + 1] + table[M_REF, i + 1] * d + 0.5 * k[i + 1] * d * d
        damping = np.zeros(n) if self.contact_damping is None else np.array(self.contact_damping)
        if n > 1:
            damping[home] = 0.0
        table[HUNT if self.contact == HUNT_CROSSLEY else DASHPOT] = damping
        return table

    def tangent_states(self) -> dict[str, int]:
        """The law's bounds for a linearisation: a name for each distinct linear law
        (stiffness and contact dashpot) and the region code that has it, outermost regions
        merged where equal ("contact" for equal lower and upper stops)."""
        damping = self.table()[DASHPOT]
        groups: dict[tuple[float, float], list[int]] = {}
        for i, code in enumerate(self.codes()):
            groups.setdefault((self.stiffnesses[i], float(damping[i])), []).append(code)
        states = {}
        for codes in groups.values():
            nonzero = [c for c in codes if c != 0]
            if 0 in codes:
                name = "slack" if self.stiffnesses[self.home] == 0.0 else "band"
                if self.n_regions == 1:
                    name = "contact"
            elif set(nonzero) >= {-1, 1} and len(nonzero) == 2:
                name = "contact"
            else:
                name = "/".join(region_name(c) for c in nonzero)
            states[name] = min(codes, key=lambda c: (abs(c) != 1, abs(c), -c))
        # the contact (stiff) states first, as the paper reports them
        return dict(sorted(states.items(), key=lambda kv: kv[0] in ("slack", "band")))

    def moment(self, delta) -> np.ndarray:
        """``M(delta)`` [N m] over an array (Python; plots and tests)."""

        table = self.table()
        return np.array([joint_moment(float(d), table) for d in np.ravel(delta)]).reshape(
            np.shape(delta)
        )


def freeplay(stiffness: float, half_width: float, inner_stiffness: float = 0.0):
    """The paper's dead band (``inner_stiffness = 0``) or a bilinear spring: ``stiffness``
    beyond ``+-half_width``, ``inner_stiffness`` inside; a linear spring for ``half_width =
    0``."""
    if half_width == 0.0:
        return PiecewiseLinear((), (float(stiffness),))
    k = float(stiffness)
    return PiecewiseLinear((-half_width, half_width), (k, float(inner_stiffness), k))


def law_of(joint) -> PiecewiseLinear:
    """The piecewise-linear law of a validated joint of the table family (without the
    restitution's dashpot, which needs the vehicle: see :func:`pack`)."""
    law = joint.spring()
    law = PiecewiseLinear(law.breakpoints, law.stiffnesses, law.preload, joint.contact)
    return law.with_contact_damping([float(joint.contact_damping)] * law.n_regions)


def linear_table(stiffness: float, dashpot: float = 0.0) -> np.ndarray:
    """The table of a linear spring ``stiffness`` with a dashpot ``dashpot`` (a linearised
    joint)."""
    return PiecewiseLinear((), (float(stiffness),)).with_contact_damping([dashpot]).table()


def default_region(table: np.ndarray) -> int:
    """The region a linearisation takes by default: the one above the home region (the
    joint on its upper stop, "in contact"), else the one below it, or the home region of a
    linear spring."""
    n = int(table[SIZE, 0])
    home = int(table[BREAKS, n - 1])
    if n > home + 1:
        return 1
    return -1 if home > 0 else 0  # a stop below only


def tangent(table: np.ndarray, region: int) -> tuple[float, float]:
    """``(stiffness, dashpot)`` of region ``region``'s linear law: its slope and its
    contact dashpot (a Hunt-Crossley term is zero at the stop's edge, so it adds none)."""
    n = int(table[SIZE, 0])
    i = int(region) + int(table[BREAKS, n - 1])
    if not 0 <= i < n:
        raise ValueError(f"the joint law has no region {region}")
    return float(table[SLOPE, i]), float(table[DASHPOT, i])


def law_states(joint) -> dict[str, int]:
    """The bounds a stability analysis reports for a validated joint: the spring's
    (:meth:`PiecewiseLinear.tangent_states`), and with a slider each of them "sliding" plus
    one "stuck" (friction: the joint held, theta2 moving with theta1), or each "elastic"
    (the hysteretic element's stiffness added) and "yielding" (hysteresis). Names map to
    region codes (:func:`slenderflight.joints.law.compose`)."""

    spring = law_of(joint).tangent_states()
    if joint.law == "friction":
        states = {f"{name}, sliding": compose(code, 1) for name, code in spring.items()}
        return {**states, "stuck": compose(0, 0)}
    if joint.law == "hysteresis":
        states = {}
        for name, code in spring.items():
            states[f"{name}, elastic"] = compose(code, 0)
            states[f"{name}, yielding"] = compose(code, 1)
        return states
    return spring


def restitution_damping(e: float, stiffness: float, inertia: float) -> float:
    """The contact dashpot that gives one contact of a spring ``stiffness`` on ``inertia`` the
    coefficient of restitution ``e`` (a linear spring-dashpot, its contact ending where it
    began): ``e = exp(-zeta pi / sqrt(1 - zeta^2))``, ``c = 2 zeta sqrt(K I)``."""
    if e >= 1.0:
        return 0.0
    log_e = math.log(e)
    zeta = -log_e / math.sqrt(math.pi**2 + log_e**2)
    return 2.0 * zeta * math.sqrt(stiffness * inertia)


# ---------------------------------------------------------------------------------------
# The case fields the table-and-slider family shares
# ---------------------------------------------------------------------------------------
class ContactFields(JointFields):
    """The fields of every law of the table family: the neutral angle, the viscous damping
    and the contact damping on the stops. A law of the family gives its spring
    (:meth:`spring`), whether it has a stop (:meth:`has_stop`) and its own checks
    (:meth:`check_law`)."""

    offset_deg: FiniteFloat = Field(
        default=0.0, ge=-45.0, le=45.0, description="centre of the dead band [deg]"
    )
    damping: bounded(0.0, MAX_JOINT_DAMPING) = Field(
        default=0.0, description="viscous damping [N m s/rad]"
    )
    contact: Literal["dashpot", "hunt-crossley"] = Field(
        default="dashpot",
        description="the contact damping's law on the stops: a dashpot c rate, or "
        "Hunt-Crossley lambda p rate (p the penetration), whose moment starts from zero",
    )
    contact_damping: bounded(0.0, MAX_JOINT_DAMPING) = Field(
        default=0.0,
        description="the damping acting only while the joint is on a stop: c [N m s/rad], "
        "or lambda [N m s/rad^2] for Hunt-Crossley",
    )
    restitution: bounded(0.0, 1.0) = Field(
        default=1.0,
        description="coefficient of restitution of a contact (0 < e <= 1; 1, the default: "
        "elastic stops): below 1 it sets the contact dashpot from the vehicle's inertia "
        "about the joint",
    )

    @model_validator(mode="after")
    def _check_contact(self) -> ContactFields:
        damped = self.restitution < 1.0
        if damped and self.contact_damping > 0.0:
            raise field_error(
                "restitution", "give contact_damping or restitution (which sets it), not both"
            )
        if self.restitution <= 0.0:
            raise field_error("restitution", "must be greater than 0 (0 < e <= 1)")
        if damped and self.contact == HUNT_CROSSLEY:
            raise field_error(
                "restitution",
                "a Hunt-Crossley contact's restitution depends on the approach rate: give "
                'its contact_damping (lambda) instead, or contact = "dashpot"',
            )
        self.check_law()
        has_stop = self.has_stop()
        if damped and not has_stop:
            raise field_error(
                "restitution",
                "a restitution is of a contact with the stops: it needs a dead band "
                "(freeplay_total_deg > 0); use damping for a linear spring",
            )
        if self.contact == HUNT_CROSSLEY and not has_stop:
            raise field_error(
                "contact",
                "a Hunt-Crossley contact needs a stop to penetrate (freeplay_total_deg > 0 "
                "or breakpoints_deg); use damping for a linear spring",
            )
        return self

    def check_law(self) -> None:
        """The law's own checks (raise :func:`~slenderflight.schema.field_error`)."""

    def has_stop(self) -> bool:
        """Whether the spring has a stop (a region outside the one holding zero)."""
        return bool(self.spring().breakpoints)

    @abstractmethod
    def spring(self) -> PiecewiseLinear:
        """The spring, without its contact damping (each law of the family gives its own)."""

    @property
    def slider(self) -> tuple[float, float, float, float]:
        """``(M_c, M_s, k_h, M_y)``: the slider's parameters (zeros without one)."""
        return (0.0, 0.0, 0.0, 0.0)

    @property
    def offset_rad(self) -> float:
        return math.radians(self.offset_deg)

    @property
    def viscous_damping(self) -> float:
        return float(self.damping)


# ---------------------------------------------------------------------------------------
# The Python part of the table-and-slider family's interface (joints.interface)
# ---------------------------------------------------------------------------------------
def pack(joint, inertia) -> tuple[np.ndarray, np.ndarray]:
    """The law table and the slider array of a validated joint; a restitution below 1 sets
    each stop's contact dashpot from the vehicle's ``inertia()`` about the joint."""
    law = law_of(joint)
    if joint.restitution < 1.0:
        about = inertia()
        law = law.with_contact_damping(
            [restitution_damping(joint.restitution, k, about) for k in law.stiffnesses]
        )
    return law.table(), np.array(joint.slider, dtype=float)


def table_tangent(table: np.ndarray, params: np.ndarray, region: int) -> tuple[float, float]:
    """``(stiffness, dashpot)`` of ``region``: its spring's slope and contact dashpot, and
    a hysteretic element's stiffness while it is elastic."""

    k, dashpot = tangent(table, int(spring_of(region)))
    if params[HYSTERESIS_STIFFNESS] > 0.0 and mode_of(region) == 0:
        k += float(params[HYSTERESIS_STIFFNESS])
    return k, dashpot


def table_default_region(table: np.ndarray, params: np.ndarray) -> int:
    return default_region(table)


def side(region: int) -> int:
    """-1, 0 or +1: the stop below the home region (and the stages beyond it), the home
    region, the stop above (a slider's mode left out)."""

    return max(-1, min(1, int(spring_of(region))))


def outcome(region: int) -> str:
    """The spring's region's name (the slider's mode left out): 'slack', 'upper2' ..."""

    return region_name(int(spring_of(region)))


def breakpoints(table: np.ndarray, params: np.ndarray) -> np.ndarray:
    """The spring's breakpoints [rad of deflection]."""
    n = int(table[SIZE, 0])
    return np.array(table[BREAKS, : n - 1])


def stiffness_source(joint, region: int) -> str:
    """The case fields that set the joint's stiffness in ``region``: its spring's slope
    there and a hysteretic element's while elastic (those not 0)."""

    code = int(spring_of(region))
    law = law_of(joint)
    fields = []
    if law.stiffnesses[code + law.home] > 0.0:
        if joint.law == "piecewise-linear":
            fields.append(f"joint.stiffnesses[{code + law.home}]")
        elif code == 0 and joint.freeplay_total_deg > 0.0:
            fields.append("joint.inner_stiffness")
        else:
            fields.append("joint.stiffness")
    if joint.law == "hysteresis" and mode_of(region) == 0:
        fields.append("joint.hysteresis_stiffness")
    return " + ".join(fields) or "joint"


def table_regions_of(delta, rate, table: np.ndarray, params: np.ndarray) -> np.ndarray:

    return regions_of(delta, rate, table)


def same_memory(regions, memory, delta, params) -> np.ndarray:
    """The memory at each sample: the one at the law's last event."""
    return memory


def yield_memory(regions, memory, delta, params) -> np.ndarray:
    """The hysteretic element's slider at each sample: while yielding it moves with the
    joint, its reach behind it; elastic, where the last event left it."""

    mode = modes_of(regions)
    reach = params[YIELD] / params[HYSTERESIS_STIFFNESS]
    return np.where(mode != 0, delta - mode * reach, memory)


def table_law(name: str, fields: type[ContactFields], **flags):
    """The interface object of a law of the table-and-slider family whose case fields are
    ``fields``."""
    friction = name == "friction"
    return JointLaw(
        name=name,
        fields=fields,
        moment=compiled.table_moment,
        energy=compiled.table_energy,
        watch=compiled.watch_into,
        decide=compiled.table_decide,
        held=compiled.table_held,
        free_region=compiled.table_free_region,
        region=compiled.table_region,
        initial=compiled.table_initial,
        pack=pack,
        states=law_states,
        tangent=table_tangent,
        default_region=table_default_region,
        region_name=lambda code: region_name(code, friction),
        outcome=outcome,
        side=side,
        breakpoints=breakpoints,
        stiffness_source=stiffness_source,
        regions_of=table_regions_of,
        memory_along=yield_memory if name == "hysteresis" else same_memory,
        **flags,
    )
