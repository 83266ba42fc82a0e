"""The paper's printed results, as data (what ``slenderflight reproduce`` compares against).

Transcribed from the paper's Sec. 3 (its tables are numbered twice in the text; the names
here follow the order of the results: Table 5 divergence, Table 6 launch angles, Table 7
initial joint angles). Units: m, s, deg, m/s.
"""

from __future__ import annotations

#: Table 5: divergence speed with two modes per section and K = 6e5 N m/rad [m/s]
DIVERGENCE_SPEED = {"Haddadpour (ref. 7)": 2511.0, "paper (present work)": 2475.0}

#: Fig. 5 text: range difference, rigid vs elastic sections (both with freeplay), and
#: linear spring vs freeplay (both elastic), as fractions; mode count "negligible"
FIG5_RIGID_VS_ELASTIC = 0.02
FIG5_LINEAR_VS_FREEPLAY = 0.055

#: Table 6: launch angle [deg] -> (range, max height, time) with the freeplay joint
#: (delta = 2 deg) and with the linear spring (delta = 0); initial joint angle 0
TABLE6_FREEPLAY_DEG = 2.0
TABLE6 = {
    10.0: {"freeplay": (15277.9, 567.7, 25.7), "linear": (11572.9, 376.3, 18.1)},
    20.0: {"freeplay": (22172.7, 2079.8, 45.5), "linear": (19102.5, 1544.3, 36.1)},
    30.0: {"freeplay": (25602.1, 4048.9, 61.4), "linear": (23292.2, 3237.6, 51.8)},
    40.0: {"freeplay": (27198.7, 6278.7, 75.1), "linear": (25472.1, 5231.6, 65.6)},
    50.0: {"freeplay": (27511.9, 8561.4, 86.7), "linear": (26251.1, 7344.9, 77.5)},
    60.0: {"freeplay": (26943.8, 10722.2, 96.3), "linear": (25047.3, 11223.4, 95.5)},
}

#: Table 7: launch 45 deg, delta = 1 deg; initial joint angle [deg] ->
#: (final range, max height, flight time, final pitch angle [deg])
TABLE7_FREEPLAY_DEG = 1.0
TABLE7_LAUNCH_DEG = 45.0
TABLE7 = {
    -1.0: (17608.0, 3023.0, 37.0, -22.0),
    -0.8: (17612.0, 3022.0, 37.0, -22.0),
    -0.6: (17771.0, 3089.0, 38.0, -22.0),
    -0.4: (17712.0, 3062.0, 37.0, -22.0),
    -0.2: (31054.0, 15193.0, 127.0, -32.0),
    0.0: (31013.0, 15460.0, 128.0, -32.0),
    0.2: (31044.0, 15343.0, 127.0, -32.0),
    0.4: (31040.0, 15516.0, 128.0, -32.0),
    0.6: (31066.0, 15518.0, 128.0, -32.0),
    0.8: (31076.0, 15476.0, 128.0, -32.0),
    1.0: (31018.0, 15546.0, 128.0, -32.0),
}

#: Fig. 6: initial joint angle of the phase portrait [deg]
FIG6_JOINT_ANGLE_DEG = -0.8
