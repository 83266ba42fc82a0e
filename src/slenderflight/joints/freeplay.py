"""The paper's joint: a spring with a dead band (``law = "freeplay"``, the default).

Zero moment (``inner_stiffness * delta`` for a bilinear spring) while
``|delta| <= freeplay_total / 2``, ``stiffness * (|delta| - freeplay_total / 2)`` more,
restoring, outside; ``freeplay_total_deg = 0`` is a linear spring. Contact damping on the
stops (a dashpot, Hunt-Crossley, or a restitution). The compiled law is the table law of
:mod:`slenderflight.joints.law`.
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field

from slenderflight.joints.piecewise import ContactFields, PiecewiseLinear, freeplay, table_law
from slenderflight.schema import (
    JOINT_STIFFNESS_RANGE,
    NonNegativeFloat,
    bounded,
    field_error,
)


class FreeplayFields(ContactFields):
    """The dead-band spring (paper Fig. 4): ``stiffness`` K outside
    ``|delta| <= freeplay_total / 2`` with ``delta = theta2 - theta1 - offset``,
    ``inner_stiffness`` inside (0: slack)."""

    law: Literal["freeplay"] = Field(
        default="freeplay",
        description="the joint's law: freeplay, piecewise-linear, friction (Coulomb, with "
        "the freeplay spring), hysteresis (a yielding element, with the freeplay spring) or "
        "rigid = true",
    )
    stiffness: bounded(*JOINT_STIFFNESS_RANGE) | None = Field(
        default=None, description="K outside the dead band [N m/rad]"
    )
    freeplay_total_deg: NonNegativeFloat = Field(
        default=0.0, lt=90.0, description="total dead-band width [deg]"
    )
    inner_stiffness: bounded(0.0, JOINT_STIFFNESS_RANGE[1]) = Field(
        default=0.0,
        description="stiffness inside the dead band [N m/rad] (a bilinear spring; 0: slack)",
    )

    def check_law(self) -> None:
        if self.stiffness is None:
            raise field_error(
                "stiffness", "Field required: the joint's stiffness [N m/rad] (or rigid = true)"
            )
        if self.inner_stiffness > 0.0 and self.freeplay_total_deg == 0.0:
            raise field_error(
                "inner_stiffness", "is the stiffness inside a dead band: freeplay_total_deg is 0"
            )

    def has_stop(self) -> bool:
        return self.freeplay_total_deg > 0.0

    def spring(self) -> PiecewiseLinear:
        return freeplay(self.stiffness, self.half_width_rad, self.inner_stiffness)

    @property
    def half_width_rad(self) -> float:
        """Half the dead-band width [rad]."""
        return math.radians(self.freeplay_total_deg) / 2.0


LAW = table_law("freeplay", FreeplayFields)
