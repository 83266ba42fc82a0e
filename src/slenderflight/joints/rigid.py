"""The rigid joint (``rigid = true``, or ``law = "rigid"``): the constraint
``theta2 = theta1``, one pitch degree of freedom instead of a spring. Always held; no moment
of its own, no events, no other fields.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numba import njit
from pydantic import Field

from slenderflight.joints.fields import JointFields
from slenderflight.joints.interface import JointLaw
from slenderflight.joints.law import N_SLIDER
from slenderflight.joints.piecewise import PiecewiseLinear


class RigidFields(JointFields):
    """``rigid = true``: the constraint, with no other field (its dump is ``rigid = true``,
    as it is written)."""

    law: Literal["rigid"] = Field(default="rigid", exclude=True)
    rigid: Literal[True] = Field(
        default=True,
        description="a rigid joint: the constraint theta2 = theta1 (one pitch degree of "
        "freedom), instead of a spring",
    )

    @classmethod
    def foreign(cls, name: str, owner: str) -> str:
        return f"a rigid joint (rigid = true) has no {name}: it is a constraint"

    def initial_angle_problem(self, angle_deg: float) -> str | None:
        if angle_deg != 0.0:
            return (
                "a rigid joint holds theta2 = theta1: the initial joint angle must be 0 "
                f"(got {angle_deg!r})"
            )
        return None


@njit(cache=True)
def moment(delta, rate, table, params, region, memory):
    zero = 0.0 * rate + 0.0 * delta
    return zero, zero, zero


@njit(cache=True)
def energy(delta, table, params, memory):
    return 0.0 * delta


@njit(cache=True)
def watch(region, table, params, memory, levels, directions, kinds, nexts):
    return 0


@njit(cache=True)
def decide(kind, region, delta, hold, table, params, memory):
    return region, memory


@njit(cache=True)
def held(region, params):
    return True


@njit(cache=True)
def free_region(region, params):
    return region


@njit(cache=True)
def region(delta, rate, table, params, code):
    return 0


@njit(cache=True)
def initial(delta, rate, hold, table, params, spring):
    return 0, 0.0


def pack(joint, inertia) -> tuple[np.ndarray, np.ndarray]:
    return PiecewiseLinear((), (0.0,)).table(), np.zeros(N_SLIDER)


LAW = JointLaw(
    name="rigid",
    fields=RigidFields,
    moment=moment,
    energy=energy,
    watch=watch,
    decide=decide,
    held=held,
    free_region=free_region,
    region=region,
    initial=initial,
    pack=pack,
    states=lambda joint: {},
    tangent=lambda table, params, code: (0.0, 0.0),
    default_region=lambda table, params: 0,
    region_name=lambda code: "slack",
    outcome=lambda code: "slack",
    side=lambda code: 0,
    breakpoints=lambda table, params: np.zeros(0),
    stiffness_source=lambda joint, code: "joint",
    regions_of=lambda delta, rate, table, params: np.zeros(np.shape(delta), dtype=np.int64),
    memory_along=lambda regions, memory, delta, params: memory,
)
