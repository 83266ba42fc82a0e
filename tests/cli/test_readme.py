"""The README tells the truth: its Python example runs, its commands exist."""

from __future__ import annotations

import re
from pathlib import Path

from slenderflight.cli import build_parser

README = Path(__file__).resolve().parents[2] / "README.md"


def test_python_examples_run(capsys):
    """The README's Python blocks execute as written (flight, stability, a parallel sweep),
    each as the main module of a script."""
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    assert len(blocks) >= 3
    for block in blocks:
        exec(compile(block, "README.md", "exec"), {"__name__": "__main__"})
    printed = capsys.readouterr().out
    assert "Status." in printed
    assert "2475.0" in printed
    assert "45.0 " in printed and "'upper'" in printed  # the sweep's records


def test_documented_commands_exist():
    """Every `slenderflight <command>` the README shows is a real sub-command."""
    commands = set(re.findall(r"(?:^|&& |`)slenderflight (\w+)", README.read_text(), re.M))
    parser = build_parser()
    known = set(parser._subparsers._group_actions[0].choices)
    assert commands <= known, commands - known
    assert {"run", "modes", "example"} <= known
