"""The building blocks of the input schemas (the case, its joint laws, the studies): the
strict base model, bounded numbers, and the named error of one sub-field.

Kept apart from :mod:`slenderflight.case` so that a joint-law module
(:mod:`slenderflight.joints`) can declare its own case fields without importing the case
schema, which in turn gathers the laws' fields from the registry.
"""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field
from pydantic_core import PydanticCustomError

#: Joint stiffness [N m/rad].
JOINT_STIFFNESS_RANGE = (1e-6, 1e12)
#: Joint viscous and contact damping [N m s/rad].
MAX_JOINT_DAMPING = 1e9
#: Breakpoints of a piecewise-linear joint law.
MAX_JOINT_BREAKPOINTS = 16
#: Joint preload, friction and yield moments [N m].
MAX_JOINT_PRELOAD = 1e9


def bounded(lo: float | None = None, hi: float | None = None, **kw: Any) -> Any:
    """A finite float in ``[lo, hi]``."""
    return Annotated[float, Field(ge=lo, le=hi, allow_inf_nan=False, **kw)]


PositiveFloat = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNegativeFloat = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]


def field_error(field: str, message: str) -> PydanticCustomError:
    """A validation error of the sub-field ``field`` (dotted, relative to the model that
    raises it), so that the message names the field itself, not only its block."""
    return PydanticCustomError("case_field", "{message}", {"field": field, "message": message})


class Strict(BaseModel):
    """Base for all schema blocks: unknown keys are errors, values are frozen, and types are
    strict: no string, boolean or float is converted to a number, integer or boolean (an
    integer is still a valid float: ``length = 5``)."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)
