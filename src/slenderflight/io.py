"""Case files (TOML) <-> :class:`~slenderflight.case.Case`.

Unknown keys, wrong types and out-of-range values raise :class:`CaseError`: a header that
says what was read, then one line per problem that names the dotted field path
(``sections.0.length``) and what is allowed; for a file, each line starts with
``file:line:`` of that field (best effort: the line of the key, else of its table).

A case file must be a regular file of at most :data:`MAX_CASE_BYTES` bytes of UTF-8 TOML.
"""

from __future__ import annotations

import os
import re
import tomllib
from pathlib import Path
from typing import Any

import tomli_w
from pydantic import ValidationError

from slenderflight.case import Case, CaseError, Solver, format_problems, problem_message
from slenderflight.files import read_regular
from slenderflight.propulsion import read_rasp

__all__ = [
    "MAX_CASE_BYTES",
    "CaseError",
    "case_from_dict",
    "case_from_toml",
    "case_to_toml",
    "load_case",
    "solver_with",
    "write_case",
]

#: Largest case file read [bytes] (1 MiB; the paper case is about 1 KiB).
MAX_CASE_BYTES = 1 << 20


def case_from_dict(
    data: dict[str, Any], source: str = "<dict>", base: str | Path | None = None
) -> Case:
    """Validate a plain dictionary as a case (a ``thrust.motor_file`` is read relative to
    ``base``, else the working directory)."""
    data = with_motor(data, base, source)
    try:
        return Case.model_validate(data)
    except ValidationError as err:
        raise CaseError(problem_message(f"invalid case {source}", format_problems(err))) from None


def solver_with(solver: Solver, **changes: Any) -> Solver:
    """``solver`` with the keyword options of ``simulate``, validated like the case file's
    ``[solver]`` block (same ranges, same messages); ``None`` leaves a field as it is."""
    data = {**solver.model_dump(), **{k: v for k, v in changes.items() if v is not None}}
    try:
        return Solver.model_validate(data)
    except ValidationError as err:
        lines = format_problems(err, prefix=("solver",))
        raise CaseError(problem_message("invalid solver options", lines)) from None


def case_from_toml(text: str, source: str = "<string>", base: str | Path | None = None) -> Case:
    """Parse and validate TOML text; problem lines start with ``source:line:``. A
    ``thrust.motor_file`` is read relative to ``base`` (else the working directory)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise CaseError(f"case file {source} is not valid TOML: {err}") from None
    except RecursionError:
        raise CaseError(
            f"case file {source} is not a case: tables or arrays nested too deeply"
        ) from None
    data = with_motor(data, base, source, line_prefix(text, source))
    try:
        return Case.model_validate(data)
    except ValidationError as err:
        lines = format_problems(err, where=line_prefix(text, source))
        raise CaseError(problem_message(f"invalid case file {source}", lines)) from None


def line_prefix(text: str, source: str):
    """``where(loc) -> "source:line: "``: the line of the key at dotted location ``loc`` in
    the TOML ``text`` (or of its nearest enclosing table; ``"source: "`` if none)."""
    lines_of = key_lines(text)

    def where(loc: tuple[str, ...]) -> str:
        for n in range(len(loc), 0, -1):
            line = lines_of.get(loc[:n])
            if line is not None:
                return f"{source}:{line}: "
        return f"{source}: "

    return where


def read_case_text(path: str | Path) -> str:
    """The text of a case file: a regular file of at most :data:`MAX_CASE_BYTES` of UTF-8.

    Any other file (a directory, a FIFO, a device such as ``/dev/zero``, a larger file, a
    file that is not UTF-8) raises :class:`CaseError` naming the file and the reason; nothing
    is read from a file that is not regular.
    """
    name = os.fspath(path) if isinstance(path, str | os.PathLike) else repr(path)
    if not isinstance(name, str) or not name.isprintable():
        name = repr(name)

    def fail(reason: str) -> CaseError:
        return CaseError(f"cannot read case file {name}: {reason}")

    raw = read_regular(path, MAX_CASE_BYTES, "case files are limited to 1 MiB", fail)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        line = raw.count(b"\n", 0, err.start) + 1
        raise fail(
            f"not UTF-8 text (byte 0x{raw[err.start]:02x} at line {line}, offset {err.start})"
        ) from None
    return text.removeprefix("\ufeff")  # a UTF-8 byte-order mark, as Windows editors write


def load_case(path: str | Path) -> Case:
    """Read and validate a TOML case file (a ``thrust.motor_file`` relative to its folder)."""
    text = read_case_text(path)
    return case_from_toml(text, source=os.fspath(path), base=Path(path).parent)


def with_motor(data: Any, base: str | Path | None, source: str, where=None) -> Any:
    """``data`` with a ``thrust.motor_file`` (a RASP ``.eng`` file) read into
    ``thrust.curve`` and ``thrust.motor`` (its designation), and the file's propellant mass
    as ``propellant.mass`` where a ``[propellant]`` block gives none. The validated case
    holds the curve itself, so it is complete without the file."""
    thrust = data.get("thrust") if isinstance(data, dict) else None
    if not isinstance(thrust, dict) or "motor_file" not in thrust:
        return data

    def fail(message: str) -> CaseError:
        position = where(("thrust", "motor_file")) if where is not None else ""
        return CaseError(
            problem_message(f"invalid case {source}", [f"  {position}thrust.motor_file: {message}"])
        )

    name = thrust["motor_file"]
    if not isinstance(name, str) or not name:
        raise fail("must be the path of a RASP .eng motor file (a string)")
    clash = [k for k in ("curve", "force", "burn_time") if k in thrust]
    if clash:
        raise fail(f"give motor_file or {' and '.join(clash)}, not both")
    path = Path(name)
    if not path.is_absolute():
        path = Path(base if base is not None else ".") / path
    try:
        motor = read_rasp(path)
    except CaseError as err:
        raise fail(str(err)) from None
    data = {**data, "thrust": {k: v for k, v in thrust.items() if k != "motor_file"}}
    data["thrust"]["curve"] = {"time": list(motor.time), "force": list(motor.force)}
    data["thrust"].setdefault("motor", motor.designation)
    propellant = data.get("propellant")
    if isinstance(propellant, dict) and "mass" not in propellant:
        data["propellant"] = {**propellant, "mass": motor.propellant_mass}
    return data


_HEADER = """\
# slenderflight case file, schema 1. SI units (m, kg, s, N); angles only in fields named *_deg.
# sections[0] is the aft section (thrust at its tail), sections[1] the forward one; table
# stations x are distances from the joint. Unknown keys are errors. See README.md.
"""


def case_to_toml(case: Case) -> str:
    """The case as TOML text with a short header (fields left at None are omitted)."""
    return _HEADER + tomli_w.dumps(case.model_dump(exclude_none=True))


def write_case(case: Case, path: str | Path) -> Path:
    """Write ``case`` to ``path`` as TOML (UTF-8) and return the path."""
    path = Path(path)
    path.write_text(case_to_toml(case), encoding="utf-8")
    return path


# --------------------------------------------------------------------------------------
# Where each key of a TOML text is (for the file:line: of error messages)
# --------------------------------------------------------------------------------------

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
_NEUTRAL = str.maketrans("[]{}=#", "______")


def _nesting(text: str) -> int:
    return text.count("[") + text.count("{") - text.count("]") - text.count("}")


def _strip(line: str, state: list) -> str:
    """``line`` with strings blanked and the comment removed; ``state[0]`` carries an open
    multi-line string delimiter from line to line."""
    out = []
    i, n = 0, len(line)
    while i < n:
        quote = state[0]
        if quote:
            end = line.find(quote, i)
            if end < 0:
                return "".join(out)
            out.append('""')
            i = end + 3
            state[0] = None
            continue
        c = line[i]
        if c == "#":
            break
        if line.startswith(('"""', "'''"), i):
            state[0] = line[i : i + 3]
            i += 3
            continue
        if c in "\"'":
            j = i + 1
            while j < n and line[j] != c:
                j += 2 if (c == '"' and line[j] == "\\") else 1
            # keep quoted keys readable, but no bracket, '=' or '#' of a string counts
            out.append(line[i : j + 1].translate(_NEUTRAL))
            i = j + 1
            continue
        out.append(c)
        i += 1
    return "".join(out)


def _key_parts(text: str) -> list[str] | None:
    """The parts of a dotted (possibly quoted) key, or None if it is not a key."""
    parts, rest = [], text.strip()
    while rest:
        if rest[0] in "\"'":
            end = rest.find(rest[0], 1)
            if end < 0:
                return None
            parts.append(rest[1:end])
            rest = rest[end + 1 :].strip()
        else:
            m = _BARE_KEY.match(rest)
            if not m:
                return None
            parts.append(m.group())
            rest = rest[m.end() :].strip()
        if rest.startswith("."):
            rest = rest[1:].strip()
        elif rest:
            return None
    return parts or None


def key_lines(text: str) -> dict[tuple[str, ...], int]:
    """Line number (from 1) of every key and table header of ``text``, by its path as
    pydantic reports it (array-of-tables entries by index: ``("sections", "0", "length")``).

    Best effort, for messages only: keys inside inline tables and multi-line arrays are
    found on the line where their outer key is.
    """
    found: dict[tuple[str, ...], int] = {}
    counts: dict[tuple[str, ...], int] = {}
    table: tuple[str, ...] = ()
    depth = 0
    array: tuple[str, ...] | None = None  # the multi-line array being read, if any
    item_count = 0
    state: list = [None]
    for number, raw in enumerate(text.splitlines(), start=1):
        line = _strip(raw, state).strip()
        if depth > 0:  # inside a multi-line array
            if array is not None and depth == 1 and not any(c in line for c in "[]{}"):
                for _ in filter(None, (item.strip() for item in line.split(","))):
                    found.setdefault((*array, str(item_count)), number)
                    item_count += 1
            elif line != "]":
                array = None  # nested values: their items stay on the key's line
            depth = max(0, depth + _nesting(line))
            continue
        if not line:
            continue
        if line.startswith("["):
            is_array = line.startswith("[[")
            inner = line[2 : line.find("]]")] if is_array else line[1 : line.find("]")]
            parts = _key_parts(inner)
            if parts is None:
                continue
            path: tuple[str, ...] = ()
            for k, part in enumerate(parts):
                path += (part,)
                if path in counts and (k < len(parts) - 1 or not is_array):
                    path += (str(counts[path] - 1),)
            if is_array:
                counts[path] = counts.get(path, 0) + 1
                found.setdefault(path, number)
                path += (str(counts[path] - 1),)
            table = path
            found.setdefault(table, number)
            continue
        key, sep, value = line.partition("=")
        parts = _key_parts(key) if sep else None
        if parts is None:
            continue
        path = table
        for part in parts:
            path += (part,)
            found.setdefault(path, number)
        depth = max(0, _nesting(value))
        array, item_count = (path, 0) if value.strip() == "[" else (None, 0)
    return found
