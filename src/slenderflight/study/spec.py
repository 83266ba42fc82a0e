"""The study schema: a base case, grid axes and Monte Carlo draws over dotted case fields.

A study file is TOML, validated like a case file (unknown keys, wrong types and
out-of-range values are :class:`~slenderflight.case.CaseError` lines naming the dotted
field and the line of its key)::

    study_version = 1
    name = "table7_map"
    base = "paper"          # the built-in paper case ...
    base_modes = 0          # ... with this many modes per section
    # base_file = "case.toml"   # or a case file, relative to the study file
    seed = 20261215         # master seed of the Monte Carlo draws
    samples = 1             # Monte Carlo samples per grid point (needs [[draws]] if > 1)

    [[axes]]
    field = "initial.joint_angle_deg"
    values = [-0.8, 0.0, 0.8]
    [[axes]]
    field = "initial.launch_angle_deg"
    range = "10:50:20"      # start:stop:step, stop included when on the grid
    mode = "cross"          # or "zip": the zip axes move together, one dimension

    [[draws]]
    field = "joint.stiffness"
    distribution = "normal" # normal (mean, std), uniform (low, high), truncnormal (all four)
    mean = 6e5
    std = 3e4

    [outputs]
    summary = true
    region_times = true
    history_rate = 10.0     # optional: t, X, Y, joint angle at 10 Hz, as list columns
    samples = false         # optional: every sample of the flight (sample_* list columns)

    [refine]                # optional: adaptive refinement of a two-axis map
    axes = ["initial.joint_angle_deg", "initial.launch_angle_deg"]  # two cross axes
    depth = 3               # halvings: each axis interval gets 2**depth lattice steps
    range_threshold_m = 500.0   # optional: also split cells whose ranges differ by more

    [ladder]                # optional: screen at low fidelity, re-fly near the boundaries
    screen_modes = 0        # modes per section of the screening flights
    sample_fraction = 0.05  # and re-fly this fraction of the other screened points

Every axis value is checked against the base case when the study is loaded (a value the
case schema refuses is an error naming ``axes.N.values.M``); a drawn value outside the
case's bounds makes that flight's row status ``error``.
"""

from __future__ import annotations

import difflib
import math
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from slenderflight.case import (
    Case,
    CaseError,
    field_error,
    format_problems,
    problem_message,
    schema_keys,
)
from slenderflight.io import line_prefix, load_case, read_case_text

STUDY_VERSION = 1
#: Largest number of flights a study expands to.
MAX_FLIGHTS = 1_000_000
#: Largest rate of the histories kept per flight [Hz].
MAX_HISTORY_RATE = 1e3
#: Largest number of values of one axis and of Monte Carlo samples.
MAX_AXIS_VALUES = 100_000

__all__ = [
    "MAX_FLIGHTS",
    "STUDY_VERSION",
    "Axis",
    "Draw",
    "Ladder",
    "Outputs",
    "Refine",
    "Study",
    "StudySpec",
    "base_case",
    "load_study",
    "parse_range",
    "study_from_dict",
    "study_from_toml",
]

FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
AxisValue = bool | int | FiniteFloat | str


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


def parse_range(text: str) -> list[float]:
    """``"start:stop:step"`` -> the values, stop included when on the grid (ValueError)."""
    usage = (
        "range must be 'start:stop:step' with finite numbers, step > 0, stop >= start; "
        f"got {text!r}"
    )
    parts = text.split(":")
    if len(parts) != 3:
        raise ValueError(usage)
    try:
        start, stop, step = (float(p) for p in parts)
    except ValueError:
        raise ValueError(usage) from None
    if not all(math.isfinite(v) for v in (start, stop, step)) or step <= 0 or stop < start:
        raise ValueError(usage)
    ratio = (stop - start) / step
    if not ratio < MAX_AXIS_VALUES:
        raise ValueError(f"range {text!r} gives more than {MAX_AXIS_VALUES} values")
    count = int(math.floor(ratio + 1e-9)) + 1
    # start + i * step, rounded to 12 significant digits so that 0.1 steps read as written
    return [float(f"{start + i * step:.12g}") for i in range(count)]


class Axis(_Strict):
    """One grid axis: a dotted case field and its values (a list or a range)."""

    field: str = Field(min_length=1, description="dotted case field, e.g. initial.speed")
    values: list[AxisValue] | None = Field(default=None, min_length=1, max_length=MAX_AXIS_VALUES)
    range: str | None = Field(default=None, description="start:stop:step")
    mode: Literal["cross", "zip"] = "cross"

    @model_validator(mode="after")
    def _one_source(self) -> Axis:
        if (self.values is None) == (self.range is None):
            raise field_error("values", "give exactly one of values = [...] or range = 'a:b:c'")
        if self.range is not None:
            try:
                parse_range(self.range)
            except ValueError as err:
                raise field_error("range", str(err)) from None
        return self

    @property
    def points(self) -> list:
        """The axis values, in order."""
        return list(self.values) if self.values is not None else parse_range(self.range)


class Draw(_Strict):
    """One Monte Carlo draw of a dotted (numeric) case field."""

    field: str = Field(min_length=1)
    distribution: Literal["normal", "uniform", "truncnormal"]
    mean: FiniteFloat | None = None
    std: FiniteFloat | None = Field(default=None, gt=0.0)
    low: FiniteFloat | None = None
    high: FiniteFloat | None = None

    @model_validator(mode="after")
    def _parameters(self) -> Draw:
        need = {
            "normal": ("mean", "std"),
            "uniform": ("low", "high"),
            "truncnormal": ("mean", "std", "low", "high"),
        }[self.distribution]
        for name in ("mean", "std", "low", "high"):
            given = getattr(self, name) is not None
            if name in need and not given:
                raise field_error(name, f"the {self.distribution} distribution needs {name}")
            if name not in need and given:
                raise field_error(
                    name, f"the {self.distribution} distribution takes only {', '.join(need)}"
                )
        if self.low is not None and self.high is not None and not self.high > self.low:
            raise field_error("high", f"high must be greater than low ({self.low!r})")
        return self


class Outputs(_Strict):
    """What each flight's row keeps besides its inputs, status and timings."""

    summary: bool = True
    region_times: bool = True
    history_rate: float | None = Field(
        default=None,
        gt=0.0,
        le=MAX_HISTORY_RATE,
        allow_inf_nan=False,
        description="keep t, X, Y and the joint angle at this rate [Hz], as list columns",
    )
    samples: bool = Field(
        default=False,
        description="keep the flight's own samples (t, X, Y, both pitch angles, the joint "
        "angle and rate, the contact region) as list columns",
    )


class Refine(_Strict):
    """Adaptive refinement of the map over two cross axes (see :mod:`.refine`)."""

    axes: list[str] = Field(min_length=2, max_length=2, description="two cross axes' fields")
    depth: int = Field(ge=1, le=12, description="halvings of each axis interval")
    range_threshold_m: FiniteFloat | None = Field(
        default=None, gt=0.0, description="split cells whose corner ranges differ by more"
    )


class Ladder(_Strict):
    """The fidelity ladder: every point is screened with ``screen_modes`` modes per
    section; the points next to a basin boundary of the screened map, and a seeded sample
    of ``sample_fraction`` of the others, are flown again at the study's own fidelity."""

    screen_modes: int = Field(default=0, ge=0, le=8)
    sample_fraction: FiniteFloat = Field(default=0.05, ge=0.0, le=1.0)


class StudySpec(_Strict):
    """A validated study: the base case, axes, draws, seed and outputs."""

    study_version: int = STUDY_VERSION
    name: str = Field(default="study", max_length=200)
    base: Literal["paper"] | None = None
    base_modes: int | None = Field(default=None, ge=0, le=8)
    base_file: str | None = None
    seed: int = Field(default=0, ge=0, lt=2**63)
    samples: int = Field(default=1, ge=1, le=MAX_AXIS_VALUES)
    axes: list[Axis] = Field(default_factory=list)
    draws: list[Draw] = Field(default_factory=list)
    outputs: Outputs = Outputs()
    refine: Refine | None = None
    ladder: Ladder | None = None

    @model_validator(mode="after")
    def _check(self) -> StudySpec:
        if self.study_version != STUDY_VERSION:
            raise field_error("study_version", "this version reads study_version = 1")
        if (self.base is None) == (self.base_file is None):
            raise field_error("base", "give exactly one of base = 'paper' or base_file = '...'")
        if self.base_modes is not None and self.base is None:
            raise field_error("base_modes", "base_modes goes with base = 'paper'")
        seen: dict[str, str] = {}
        for kind, items in (("axes", self.axes), ("draws", self.draws)):
            for i, item in enumerate(items):
                if item.field in seen:
                    raise field_error(
                        f"{kind}.{i}.field",
                        f"{item.field!r} is already varied by {seen[item.field]}",
                    )
                seen[item.field] = f"{kind}.{i}"
        zipped = [a for a in self.axes if a.mode == "zip"]
        for a in zipped[1:]:
            if len(a.points) != len(zipped[0].points):
                raise field_error(
                    f"axes.{self.axes.index(a)}.mode",
                    f"zip axes need the same number of values: {len(a.points)} here, "
                    f"{len(zipped[0].points)} in axes.{self.axes.index(zipped[0])}",
                )
        if self.samples > 1 and not self.draws:
            raise field_error("samples", "samples > 1 needs [[draws]] (else they are repeats)")
        if self.refine is not None:
            self._check_refine()
        for name in ("refine", "ladder"):
            if getattr(self, name) is not None and not self.outputs.summary:
                raise field_error(
                    "outputs.summary", f"[{name}] compares the flights' summaries: keep them"
                )
        if self.ladder is not None:
            for i, item in enumerate(self.axes + self.draws):
                if item.field.startswith("sections.") and item.field.endswith(".n_modes"):
                    raise field_error(
                        "ladder",
                        f"the ladder sets the modes of its screening flights; the study "
                        f"varies {item.field} ({'axes' if i < len(self.axes) else 'draws'})",
                    )
        n = self.samples
        for a in self.axes:
            if a.mode == "cross":
                n *= self.lattice_size(a)
        if zipped:
            n *= len(zipped[0].points)
        if n > MAX_FLIGHTS:
            raise field_error("axes", f"the study has {n} flights; at most {MAX_FLIGHTS}")
        return self

    def _check_refine(self) -> None:
        refine = self.refine
        if refine.axes[0] == refine.axes[1]:
            raise field_error("refine.axes", "name two different axes")
        if self.samples > 1 or self.draws:
            raise field_error(
                "refine", "refinement maps a grid; it takes no Monte Carlo samples or draws"
            )
        by_field = {a.field: a for a in self.axes}
        for k, field in enumerate(refine.axes):
            axis = by_field.get(field)
            if axis is None:
                raise field_error(f"refine.axes.{k}", f"{field!r} is not an axis of the study")
            if axis.mode != "cross":
                raise field_error(f"refine.axes.{k}", f"{field!r} is a zip axis; refine cross axes")
            points = axis.points
            if (
                len(points) < 2
                or not all(type(v) in (int, float) for v in points)
                or not all(b > a for a, b in zip(points, points[1:], strict=False))
            ):
                raise field_error(
                    f"refine.axes.{k}",
                    f"{field!r} needs at least two numbers in increasing order to refine",
                )

    def lattice_size(self, axis: Axis) -> int:
        """The points of a cross axis in the plan: its values, or with refinement its
        lattice of ``(n - 1) * 2**depth + 1`` points."""
        n = len(axis.points)
        if self.refine is not None and axis.field in self.refine.axes:
            return (n - 1) * 2**self.refine.depth + 1
        return n

    @property
    def fields(self) -> list[str]:
        """The dotted fields the study varies: axes, then draws."""
        return [a.field for a in self.axes] + [d.field for d in self.draws]


def base_case(spec: StudySpec, root: str | Path | None = None) -> Case:
    """The base case of ``spec``; ``base_file`` is relative to ``root`` (the study's folder)."""
    if spec.base == "paper":
        from slenderflight.paper_case import paper_case

        return paper_case() if spec.base_modes is None else paper_case(spec.base_modes)
    path = Path(spec.base_file)
    if root is not None and not path.is_absolute():
        path = Path(root) / path
    try:
        return load_case(path)
    except CaseError as err:
        raise CaseError(f"base_file {spec.base_file!r}: {err}") from None


def _study_keys(table: tuple[str, ...]) -> list[str]:
    """The keys the study schema allows in the table at ``table`` (keys and list indices
    from the top level: ``()``, ``("axes", "0")``, ``("refine",)``)."""
    return schema_keys(StudySpec, table)


def _suggest_keys(err: ValidationError, lines: list[str]) -> list[str]:
    """``lines`` (:func:`format_problems` of ``err``) with a "did you mean" on each unknown
    key that is close to a key the study schema allows there; the "Field required" line of
    the key it suggests is dropped (the misspelling is the one problem)."""
    lines = list(lines)
    unknown = "unknown key (not part of the study schema)"
    meant = set()
    for item in err.errors():
        if item["type"] != "extra_forbidden" or not item["loc"]:
            continue
        loc = tuple(str(part) for part in item["loc"])
        match = difflib.get_close_matches(loc[-1], _study_keys(loc[:-1]), n=1, cutoff=0.6)
        if not match:
            continue
        meant.add(".".join((*loc[:-1], match[0])))
        here = f"{'.'.join(loc)}: {unknown}"
        for k, line in enumerate(lines):
            if here in line:
                lines[k] = line.replace(here, f"{here[:-1]}; did you mean {match[0]!r}?)", 1)
                break
    required = {f" {dotted}: Field required" for dotted in meant}
    kept = [line for line in lines if not any(line.endswith(r) for r in required)]
    return kept or lines


def _field_hint(case: dict, field: str) -> str | None:
    """None when no key on the dotted ``field``'s path is unknown in the case dump ``case``
    (an index, a block that is not set or a bad value is left to :meth:`Case.with_changes`);
    else ``"; did you mean 'path'?"`` with the closest known key there (difflib), or ``""``."""
    keys = field.split(".")
    node: Any = case
    for depth, key in enumerate(keys):
        if isinstance(node, list):
            if not key.isdigit() or int(key) >= len(node):
                return None
            node = node[int(key)]
        elif isinstance(node, dict):
            if key not in node:
                allowed = schema_keys(Case, tuple(keys[:depth]))
                if key in allowed:  # another joint law's field: the dump leaves it out
                    return None
                match = difflib.get_close_matches(key, allowed or list(node), n=1, cutoff=0.6)
                if not match:
                    return ""
                path = ".".join([*keys[:depth], match[0], *keys[depth + 1 :]])
                return f"; did you mean {path!r}?"
            node = node[key]
        else:
            return None
    return None


def _check_fields(spec: StudySpec, base: Case) -> list[tuple[tuple[str, ...], str]]:
    """Every axis value and every draw's field against the base case: (location, problem).

    A field whose path names no field of the case is one problem (at its first value, with
    the closest field's path), not one per value."""
    problems = []
    dump = base.model_dump()
    unknown = {f for f in spec.fields if _field_hint(dump, f) is not None}
    # a value invalid alone may be valid with the other axes at their first values: fields
    # that depend on each other (a joint law and its parameters) are swept together
    firsts = {axis.field: axis.points[0] for axis in spec.axes}

    def trial(loc: tuple[str, ...], field: str, value: Any) -> bool:
        """Whether ``field = value`` is a valid change (alone, or with the other axes at
        their first values); if not, the problem (alone) is recorded."""
        try:
            base.with_changes(**{field: value})
        except CaseError as err:
            try:
                base.with_changes(**{**firsts, field: value})
                return True
            except CaseError:
                pass
            detail = "; ".join(line.strip() for line in str(err).splitlines()[1:])
            hint = (_field_hint(dump, field) or "") if field in unknown else ""
            problems.append((loc, f"{field} = {value!r} is not a valid change: {detail}{hint}"))
            return False
        return True

    for i, axis in enumerate(spec.axes):
        if axis.values is not None:
            for j, value in enumerate(axis.values):
                if not trial(("axes", str(i), "values", str(j)), axis.field, value):
                    if axis.field in unknown:
                        break
        else:  # a range: its first bad value is the one problem reported
            for value in axis.points:
                if not trial(("axes", str(i), "range"), axis.field, value):
                    break
    if spec.refine is not None:  # the refined axes also take the values between theirs
        for k, field in enumerate(spec.refine.axes):
            if field in unknown:
                continue  # named at its axis
            axis = next(a for a in spec.axes if a.field == field)
            a, b = axis.points[:2]
            trial(("refine", "axes", str(k)), field, float(a + (b - a) / 2))
    for i, draw in enumerate(spec.draws):
        value = draw.mean if draw.mean is not None else (draw.low + draw.high) / 2.0
        trial(("draws", str(i), "field"), draw.field, value)
    return problems


def screen_case(spec: StudySpec, base: Case) -> Case:
    """The base case of the ladder's screening flights (``screen_modes`` per section)."""
    m = spec.ladder.screen_modes
    return base.with_changes(**{"sections.0.n_modes": m, "sections.1.n_modes": m})


def ladder_problem(spec: StudySpec, base: Case) -> str | None:
    """Why the ladder cannot screen this base case, if it cannot."""
    m = spec.ladder.screen_modes
    if any(s.n_modes <= m for s in base.sections):
        modes = [s.n_modes for s in base.sections]
        return (
            f"the screen must have fewer modes than the study's flights; the base case has "
            f"{modes} modes per section and the screen {m}"
        )
    if base.initial.modal_displacement is not None or base.initial.modal_velocity is not None:
        return "the base case sets modal initial conditions, which a screen cannot keep"
    try:
        screen_case(spec, base)
    except CaseError as err:
        return " ".join(str(err).split())
    return None


@dataclass(frozen=True)
class Study:
    """A validated study and its base case (the case every flight changes)."""

    spec: StudySpec
    base: Case
    source: str = "<dict>"


def study_from_dict(
    data: dict[str, Any], source: str = "<dict>", root: str | Path | None = None
) -> Study:
    """Validate a study dictionary (CaseError); ``base_file`` is relative to ``root``."""
    return _validate(data, source, root, where=None)


def study_from_toml(text: str, source: str = "<string>", root: str | Path | None = None) -> Study:
    """Parse and validate study TOML; problem lines start with ``source:line:``."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise CaseError(f"study file {source} is not valid TOML: {err}") from None
    except RecursionError:
        raise CaseError(f"study file {source} is not a study: nested too deeply") from None
    return _validate(data, source, root, where=line_prefix(text, source))


def _validate(data, source, root, where) -> Study:
    kind = "study file" if where is not None else "study"
    try:
        spec = StudySpec.model_validate(data)
    except ValidationError as err:
        lines = _suggest_keys(err, format_problems(err, where=where, schema="study"))
        raise CaseError(problem_message(f"invalid {kind} {source}", lines)) from None
    base = base_case(spec, root)
    problems = _check_fields(spec, base)
    if spec.ladder is not None:
        problem = ladder_problem(spec, base)
        if problem:
            problems.append((("ladder", "screen_modes"), problem))
    if problems:
        lines = [f"  {where(loc) if where else ''}{'.'.join(loc)}: {msg}" for loc, msg in problems]
        raise CaseError(problem_message(f"invalid {kind} {source}", lines))
    return Study(spec, base, source)


def load_study(path: str | Path) -> Study:
    """Read and validate a TOML study file (the same file checks as case files)."""
    try:
        text = read_case_text(path)
    except CaseError as err:
        message = str(err).replace("cannot read case file", "cannot read study file", 1)
        raise CaseError(message) from None
    return study_from_toml(text, source=os.fspath(path), root=Path(path).parent)
