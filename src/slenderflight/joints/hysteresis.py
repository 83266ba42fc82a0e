"""A yielding element in parallel with the freeplay spring (``law = "hysteresis"``): a
spring ``hysteresis_stiffness`` in series with a slider of strength ``yield_moment``
(the elastic-perfectly-plastic Jenkins element). The compiled law is the table law with its
slider (:mod:`slenderflight.joints.law`); its memory is the slider's position.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from slenderflight.joints.freeplay import FreeplayFields
from slenderflight.joints.piecewise import table_law
from slenderflight.schema import JOINT_STIFFNESS_RANGE, MAX_JOINT_PRELOAD, bounded, field_error


class HysteresisFields(FreeplayFields):
    """The freeplay spring with a Jenkins element (spring and slider in series) in
    parallel."""

    law: Literal["hysteresis"]
    hysteresis_stiffness: bounded(0.0, JOINT_STIFFNESS_RANGE[1]) = Field(
        default=0.0,
        description="the stiffness k_h of the element in series with its slider [N m/rad]",
    )
    yield_moment: bounded(0.0, MAX_JOINT_PRELOAD) = Field(
        default=0.0, description="the slider's strength M_y [N m]"
    )

    def check_law(self) -> None:
        super().check_law()
        for name in ("hysteresis_stiffness", "yield_moment"):
            if getattr(self, name) <= 0.0:
                raise field_error(name, 'Field required: law = "hysteresis" needs it > 0')

    @property
    def slider(self) -> tuple[float, float, float, float]:
        return (0.0, 0.0, float(self.hysteresis_stiffness), float(self.yield_moment))


LAW = table_law("hysteresis", HysteresisFields, stateful=True, scipy_ok=False)
