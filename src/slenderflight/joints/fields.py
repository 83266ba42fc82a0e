"""The base of every joint law's case fields (``[joint]`` in a case file).

A law module declares its fields as a subclass of :class:`JointFields` whose ``law`` is the
law's name as a ``Literal`` and passes it as ``JointLaw.fields``; the case schema takes the
joint as the union of them all, tagged by ``law`` (:func:`slenderflight.joints.registry.
joint_schema`). What the rest of the package asks of a validated joint is here: its neutral
angle, its viscous damping, what a key of another law means, and whether an initial joint
angle is possible.
"""

from __future__ import annotations

from slenderflight.schema import Strict


class JointFields(Strict):
    """A joint's case fields: ``law`` names the law (each law narrows it to its name)."""

    law: str

    @property
    def offset_rad(self) -> float:
        """The deflection's zero: ``delta = theta2 - theta1 - offset`` [rad]."""
        return 0.0

    @property
    def viscous_damping(self) -> float:
        """The viscous damping acting everywhere [N m s/rad]."""
        return 0.0

    @classmethod
    def foreign(cls, name: str, owner: str) -> str:
        """The message for a key ``name`` that is a field of law ``owner``, not of this one,
        given a value other than that law's default."""
        return f'belongs to law = "{owner}"'

    def initial_angle_problem(self, angle_deg: float) -> str | None:
        """Why the joint cannot start at ``angle_deg`` (of ``theta2 - theta1``), or None."""
        return None
