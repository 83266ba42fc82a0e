"""The paper's joint: a spring with a dead band (``law = "freeplay"``, the default).

Zero moment (``inner_stiffness * delta`` for a bilinear spring) while
``|delta| <= freeplay_total / 2``, ``stiffness * (|delta| - freeplay_total / 2)`` more,
restoring, outside; ``freeplay_total_deg = 0`` is a linear spring. Contact damping on the
stops (a dashpot, Hunt-Crossley, or a restitution). The compiled law is the table law of
:mod:`slenderflight.joints.law`.
"""

from slenderflight.joints.piecewise import table_law

LAW = table_law("freeplay")
