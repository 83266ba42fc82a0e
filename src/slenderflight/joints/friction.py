"""Coulomb friction in parallel with the freeplay spring (``law = "friction"``): kinetic
moment ``friction_moment`` while slipping, held (the constraint ``delta_dot = 0``) until
the moment needed exceeds ``static_friction_moment``. The compiled law is the table law
with its slider (:mod:`slenderflight.joints.law`); its region keeps the slider's mode, so
the samples take it from the law's events, and the SciPy reference cannot fly it.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from slenderflight.joints.freeplay import FreeplayFields
from slenderflight.joints.piecewise import table_law
from slenderflight.schema import MAX_JOINT_PRELOAD, bounded, field_error


class FrictionFields(FreeplayFields):
    """The freeplay spring with a Coulomb slider in parallel."""

    law: Literal["friction"]
    friction_moment: bounded(0.0, MAX_JOINT_PRELOAD) = Field(
        default=0.0, description="the kinetic Coulomb moment M_c [N m]"
    )
    static_friction_moment: bounded(0.0, MAX_JOINT_PRELOAD) | None = Field(
        default=None,
        description="the static moment M_s >= M_c that a stuck joint holds [N m] (default M_c)",
    )

    def check_law(self) -> None:
        super().check_law()
        if self.friction_moment <= 0.0:
            raise field_error(
                "friction_moment", 'Field required: law = "friction" needs M_c > 0 [N m]'
            )
        static = self.static_friction_moment
        if static is not None and static < self.friction_moment:
            raise field_error(
                "static_friction_moment",
                f"must be at least friction_moment ({self.friction_moment:g} N m)",
            )

    @property
    def slider(self) -> tuple[float, float, float, float]:
        static = self.static_friction_moment
        kinetic = float(self.friction_moment)
        return (kinetic, kinetic if static is None else float(static), 0.0, 0.0)


LAW = table_law("friction", FrictionFields, stateful=True, scipy_ok=False, hold_reported=True)
