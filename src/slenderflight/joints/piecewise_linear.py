"""Any continuous piecewise-linear spring (``law = "piecewise-linear"``): ``stiffnesses``
between the ``breakpoints_deg``, ``preload`` at zero deflection; asymmetric stops,
preloaded or multi-stage springs. The compiled law is the table law of
:mod:`slenderflight.joints.law`.
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field

from slenderflight.joints.piecewise import ContactFields, PiecewiseLinear, table_law
from slenderflight.schema import (
    JOINT_STIFFNESS_RANGE,
    MAX_JOINT_BREAKPOINTS,
    MAX_JOINT_PRELOAD,
    bounded,
    field_error,
)


class PiecewiseLinearFields(ContactFields):
    """``stiffnesses`` between the ``breakpoints_deg`` (of ``delta``), continuous,
    ``preload`` at ``delta = 0``."""

    law: Literal["piecewise-linear"]
    breakpoints_deg: list[bounded(-45.0, 45.0)] = Field(
        default_factory=list,
        max_length=MAX_JOINT_BREAKPOINTS,
        description="the deflections where the slope changes [deg], increasing",
    )
    stiffnesses: list[bounded(0.0, JOINT_STIFFNESS_RANGE[1])] = Field(
        default_factory=list,
        max_length=MAX_JOINT_BREAKPOINTS + 1,
        description="the stiffness of each region [N m/rad], one more than breakpoints_deg",
    )
    preload: bounded(-MAX_JOINT_PRELOAD, MAX_JOINT_PRELOAD) = Field(
        default=0.0, description="the moment at zero deflection [N m]"
    )

    @classmethod
    def foreign(cls, name: str, owner: str) -> str:
        if name in ("stiffness", "freeplay_total_deg"):
            return "the piecewise-linear law takes stiffnesses and breakpoints_deg instead"
        return super().foreign(name, owner)

    def check_law(self) -> None:
        breaks = self.breakpoints_deg
        if any(b1 <= b0 for b0, b1 in zip(breaks, breaks[1:], strict=False)):
            raise field_error("breakpoints_deg", "must increase strictly")
        if len(self.stiffnesses) != len(breaks) + 1:
            raise field_error(
                "stiffnesses",
                f"needs one stiffness per region: {len(breaks) + 1} for {len(breaks)} "
                f"breakpoints, got {len(self.stiffnesses)}",
            )
        if all(k == 0.0 for k in self.stiffnesses):
            raise field_error("stiffnesses", "at least one region needs a stiffness > 0")
        damped = self.contact_damping > 0.0 or self.restitution < 1.0
        if (damped or self.contact == "hunt-crossley") and breaks:
            # the contact damping acts outside the region holding zero deflection: it must
            # be the band between the stops, inside them and the softest
            if 0.0 in breaks:
                raise field_error(
                    "breakpoints_deg",
                    "with contact damping, zero deflection must lie inside a region (the band "
                    "between the stops), not on a breakpoint",
                )
            home = sum(1 for b in breaks if b < 0.0)
            if self.stiffnesses[home] > min(self.stiffnesses):
                raise field_error(
                    "stiffnesses",
                    "with contact damping, the region holding zero deflection (the band "
                    "between the stops, where the damping does not act) must be the softest",
                )

    def has_stop(self) -> bool:
        return bool(self.breakpoints_deg)

    def spring(self) -> PiecewiseLinear:
        return PiecewiseLinear(
            tuple(math.radians(b) for b in self.breakpoints_deg),
            tuple(float(k) for k in self.stiffnesses),
            float(self.preload),
        )


LAW = table_law("piecewise-linear", PiecewiseLinearFields)
