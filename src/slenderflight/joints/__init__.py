"""The joint laws: the moment a joint carries, its regions and the boundaries between them.

The flight kernel, the linearisation, the results and the plots use the joint through this
package only; :mod:`slenderflight.joints.law` holds the compiled law.
"""

from slenderflight.joints.law import (
    EXACT,
    LOWER,
    SLACK,
    UPPER,
    boundaries,
    contact_moment,
    joint_energy,
    joint_moment,
    region_name,
    region_of,
    regions_of,
    watch_into,
)

__all__ = [
    "EXACT",
    "LOWER",
    "SLACK",
    "UPPER",
    "boundaries",
    "contact_moment",
    "joint_energy",
    "joint_moment",
    "region_name",
    "region_of",
    "regions_of",
    "watch_into",
]
