"""Check that .ci/constraints-oldest.txt pins every dependency of pyproject.toml (the test
extra included) at its lower bound, so that the second CI configuration is the oldest one
allowed. Exit status 1 with a list of mismatches."""

from __future__ import annotations

import re
import sys
import tomllib
from pathlib import Path

root = Path(__file__).resolve().parents[1]
project = tomllib.loads((root / "pyproject.toml").read_text())["project"]
requirements = project["dependencies"] + project["optional-dependencies"]["test"]
pins = {}
for line in (root / ".ci" / "constraints-oldest.txt").read_text().splitlines():
    line = line.split("#")[0].strip()
    if line:
        name, version = line.split("==")
        pins[name.strip().lower()] = version.strip()


def release(version: str) -> tuple[int, ...]:
    return tuple(int(part) for part in version.split("."))


problems = []
for req in requirements:
    m = re.match(r"^([A-Za-z0-9_.-]+)\s*>=\s*([0-9.]+)", req)
    if not m:
        problems.append(f"{req}: no lower bound")
        continue
    name, lower = m.group(1).lower(), m.group(2)
    pin = pins.get(name)
    if pin is None:
        problems.append(f"{name}: not pinned in constraints-oldest.txt")
        continue
    # the pin is the lower bound, or its first patch release (numpy>=2.0 -> 2.0.0)
    width = len(release(lower))
    if release(pin)[:width] != release(lower) or any(release(pin)[width:]):
        problems.append(f"{name}: lower bound {lower}, pinned {pin}")
for problem in problems:
    print("constraints-oldest:", problem)
sys.exit(1 if problems else 0)
