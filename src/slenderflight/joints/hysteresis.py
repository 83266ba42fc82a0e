"""A yielding element in parallel with the freeplay spring (``law = "hysteresis"``): a
spring ``hysteresis_stiffness`` in series with a slider of strength ``yield_moment``
(the elastic-perfectly-plastic Jenkins element). The compiled law is the table law with its
slider (:mod:`slenderflight.joints.law`); its memory is the slider's position.
"""

from slenderflight.joints.piecewise import table_law

LAW = table_law("hysteresis", stateful=True, scipy_ok=False)
