"""Small studies for the tests: the paper case with rigid sections, a few seconds of flight."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from slenderflight.study import StudySpec
from slenderflight.study.plan import Plan
from slenderflight.study.run import StudyResult

JOINT, LAUNCH = "initial.joint_angle_deg", "initial.launch_angle_deg"

SMALL = """\
study_version = 1
name = "small"
base = "paper"
base_modes = 0
seed = 7

[[axes]]
field = "solver.max_time"
values = [2.0]

[[axes]]
field = "thrust.force"
values = [3000.0]

[[axes]]
field = "initial.joint_angle_deg"
values = [-0.8, 0.0, 0.8]

[[axes]]
field = "initial.launch_angle_deg"
range = "20:40:10"
"""


def write_study(directory: Path, text: str = SMALL, name: str = "study.toml") -> Path:
    """Write a study file into ``directory`` and return its path."""
    path = Path(directory) / name
    path.write_text(text, encoding="utf-8")
    return path


def comparable(table):
    """The table without the one column that differs from run to run (the wall time)."""
    return table.drop(columns=["wall_time_s"])


def synthetic_result(spec: dict, directory) -> StudyResult:
    """A StudyResult of ``spec`` with made-up rows (no flights): "upper" where the launch
    angle exceeds 30 + 10 x the joint angle, ranges and times from the launch angle."""
    plan = Plan.of(StudySpec.model_validate({"base": "paper", "base_modes": 0, **spec}))
    rows = []
    for flight in plan.flights():
        v = flight.values
        upper = v[LAUNCH] > 30.0 + 10.0 * v[JOINT] + 5.0 * flight.sample
        rows.append(
            {
                "index": flight.index,
                "fidelity": "full",
                **v,
                "status": "impact",
                "range_m": 1e3 * (4.0 + v[LAUNCH] / 10.0) + 10.0 * flight.sample,
                "flight_time_s": 30.0 + v[LAUNCH] + 0.1 * flight.sample**2,
                "final_joint_region": "upper" if upper else "lower",
            }
        )
    return StudyResult(pd.DataFrame(rows), plan, directory)
