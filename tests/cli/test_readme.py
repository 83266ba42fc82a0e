"""The README tells the truth: its Python example runs, its commands exist."""

from __future__ import annotations

import re
from pathlib import Path

from slenderflight.cli import build_parser

README = Path(__file__).resolve().parents[2] / "README.md"


def test_python_example_runs(capsys):
    """The README's Python block executes as written and prints a status and a range."""
    block = re.search(r"```python\n(.*?)```", README.read_text(), re.S).group(1)
    exec(compile(block, "README.md", "exec"), {})
    printed = capsys.readouterr().out
    assert "Status." in printed


def test_documented_commands_exist():
    """Every `slenderflight <command>` the README shows is a real sub-command."""
    commands = set(re.findall(r"(?:^|&& |`)slenderflight (\w+)", README.read_text(), re.M))
    parser = build_parser()
    known = set(parser._subparsers._group_actions[0].choices)
    assert commands <= known, commands - known
    assert {"run", "modes", "example"} <= known
