"""Coulomb friction in parallel with the freeplay spring (``law = "friction"``): kinetic
moment ``friction_moment`` while slipping, held (the constraint ``delta_dot = 0``) until
the moment needed exceeds ``static_friction_moment``. The compiled law is the table law
with its slider (:mod:`slenderflight.joints.law`); its region keeps the slider's mode, so
the samples take it from the law's events, and the SciPy reference cannot fly it.
"""

from slenderflight.joints.piecewise import table_law

LAW = table_law("friction", stateful=True, scipy_ok=False, hold_reported=True)
