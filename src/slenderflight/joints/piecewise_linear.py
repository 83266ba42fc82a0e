"""Any continuous piecewise-linear spring (``law = "piecewise-linear"``): ``stiffnesses``
between the ``breakpoints_deg``, ``preload`` at zero deflection; asymmetric stops,
preloaded or multi-stage springs. The compiled law is the table law of
:mod:`slenderflight.joints.law`.
"""

from slenderflight.joints.piecewise import table_law

LAW = table_law("piecewise-linear")
