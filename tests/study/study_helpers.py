"""Small studies for the tests: the paper case with rigid sections, a few seconds of flight."""

from __future__ import annotations

from pathlib import Path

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
