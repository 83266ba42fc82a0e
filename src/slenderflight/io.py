"""Case files (TOML) <-> :class:`~slenderflight.case.Case`.

Unknown keys, wrong types and out-of-range values raise :class:`CaseError`, one message per
problem that names the dotted field path (``sections.0.length``) and what is allowed.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import tomli_w
from pydantic import ValidationError

from slenderflight.case import Case, Solver


class CaseError(ValueError):
    """A case file or dictionary that does not describe a valid case."""


def _format_errors(err: ValidationError, source: str, prefix: str = "") -> str:
    lines = [f"invalid case {source}:"]
    for item in err.errors():
        value = item.get("input")
        tags = [part for part in item["loc"] if _is_union_tag(part)]
        # a uniform-or-table field reports both union branches; keep the one the user meant
        if tags and ("Table" in tags[0]) != isinstance(value, dict):
            continue
        loc = prefix + ".".join(str(part) for part in item["loc"] if not _is_union_tag(part))
        msg = item["msg"]
        if item["type"] == "extra_forbidden":
            msg = "unknown key (not part of the case schema)"
        shown = "" if isinstance(value, dict | list) or value is None else f" (got {value!r})"
        lines.append(f"  {loc or '<root>'}: {msg}{shown}")
    return "\n".join(lines)


def _is_union_tag(part: object) -> bool:
    """Names pydantic inserts into error locations for the members of ``float | Table``."""
    return isinstance(part, str) and (
        part in {"constrained-float", "float", "Table"} or part.startswith("function-")
    )


def case_from_dict(data: dict[str, Any], source: str = "<dict>") -> Case:
    """Validate a plain dictionary as a case."""
    try:
        return Case.model_validate(data)
    except ValidationError as err:
        raise CaseError(_format_errors(err, source)) from None


def solver_with(solver: Solver, **changes: Any) -> Solver:
    """``solver`` with the keyword options of ``simulate``, validated like the case file's
    ``[solver]`` block (same ranges, same messages); ``None`` leaves a field as it is."""
    data = {**solver.model_dump(), **{k: v for k, v in changes.items() if v is not None}}
    try:
        return Solver.model_validate(data)
    except ValidationError as err:
        raise CaseError(_format_errors(err, "options", prefix="solver.")) from None


def load_case(path: str | Path) -> Case:
    """Read and validate a TOML case file."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise CaseError(f"cannot read case file {path}: {err.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise CaseError(f"case file {path} is not valid TOML: {err}") from None
    return case_from_dict(data, source=str(path))


_HEADER = """\
# slenderflight case file, schema 1. SI units (m, kg, s, N); angles only in fields named *_deg.
# sections[0] is the aft section (thrust at its tail), sections[1] the forward one; table
# stations x are distances from the joint. Unknown keys are errors. See README.md.
"""


def case_to_toml(case: Case) -> str:
    """The case as TOML text with a short header (fields left at None are omitted)."""
    return _HEADER + tomli_w.dumps(case.model_dump(exclude_none=True))


def write_case(case: Case, path: str | Path) -> Path:
    """Write ``case`` to ``path`` as TOML and return the path."""
    path = Path(path)
    path.write_text(case_to_toml(case))
    return path
