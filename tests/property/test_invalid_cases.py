"""Property: every invalid case (one mutation of a valid one) gives one CaseError whose
problem lines name the mutated field by its dotted path; never a header alone, never
another exception. Through a TOML file the same problems come with ``file:line:``."""

from __future__ import annotations

import copy
import math
import re

import pytest
import tomli_w
from hypothesis import event, given, settings
from hypothesis import strategies as st

import slenderflight as sf
from slenderflight.io import case_from_toml

from . import strategies as S
from .conftest import examples

Path = tuple[str, ...]

OPTIONAL = {"pitch_deg", "max_wall_time", "modal_displacement", "modal_velocity"}
INTS = {"n_modes", "n_elements", "max_switches"}
LITERALS = {"atmosphere": "constant", "backend": "compiled", "method": "DOP853"}
REQUIRED = {
    "case": ["sections", "joint", "aerodynamics", "initial"],
    "section": ["length", "mass_per_length", "bending_stiffness", "lift_slope", "n_modes"],
    "joint": ["stiffness"],
    "aerodynamics": ["reference_area"],
    "initial": ["speed", "launch_angle_deg"],
    "table": ["x", "value"],
}
#: (lower, upper, lower inclusive, upper inclusive) by field name, as documented.
BOUNDS = {
    "gravity": (0.0, S.GRAVITY, True, True),
    "length": (*S.LENGTH, True, True),
    "modal_damping_ratio": (0.0, 1.0, True, False),
    "n_modes": (0, 8, True, True),
    "n_elements": (4, 400, True, True),
    "stiffness": (*S.JOINT_STIFFNESS, True, True),
    "freeplay_total_deg": (0.0, 90.0, True, False),
    "offset_deg": (-45.0, 45.0, True, True),
    "damping": (0.0, S.JOINT_DAMPING, True, True),
    "reference_area": (*S.AREA, True, True),
    "density": (0.0, S.DENSITY, False, True),
    "drag_coefficient": (0.0, S.DRAG, True, True),
    "force": (0.0, S.THRUST, True, True),
    "burn_time": (0.0, S.BURN, True, True),
    "misalignment_amplitude_deg": (-10.0, 10.0, True, True),
    "misalignment_frequency": (0.0, S.MISALIGNMENT_FREQUENCY, True, True),
    "speed": (0.0, S.SPEED, True, True),
    "launch_angle_deg": (-90.0, 90.0, True, True),
    "pitch_deg": (-180.0, 180.0, True, True),
    "joint_angle_deg": (-45.0, 45.0, True, True),
    "pitch_rate": (-S.PITCH_RATE, S.PITCH_RATE, True, True),
    "altitude": (0.0, S.ALTITUDE, True, True),
    "rtol": (1e-14, 0.1, False, False),
    "atol": (S.ATOL[0], 1.0, True, False),
    "max_time": (*S.MAX_TIME, True, True),
    "sample_rate": (*S.SAMPLE_RATE, True, True),
    "max_joint_angle_deg": (0.0, 180.0, False, True),
    "max_angle_of_attack_deg": (0.0, 90.0, False, True),
    "max_tip_deflection_ratio": (0.0, 1.0, False, True),
    "max_switches": (1, S.MAX_SWITCHES, True, True),
    "max_wall_time": (0.0, S.MAX_WALL_TIME, False, True),
}
TABLE_BOUNDS = {
    "mass_per_length": S.MASS,
    "bending_stiffness": S.STIFFNESS,
    "lift_slope": (-S.LIFT, S.LIFT),
}


def leaves(node, path: Path = ()):
    """(path, value) of every scalar in a nested dict/list."""
    if isinstance(node, dict):
        for key, value in node.items():
            yield from leaves(value, (*path, key))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from leaves(value, (*path, str(i)))
    else:
        yield path, node


def nodes(node, path: Path = ()):
    """(path, dict) of every mapping, with its kind (case, section, table, joint, ...)."""
    if isinstance(node, dict):
        if not path:
            kind = "case"
        elif path[0] == "sections" and len(path) == 2:
            kind = "section"
        elif path[0] == "sections":
            kind = "table"
        else:
            kind = path[0]
        yield path, node, kind
        for key, value in node.items():
            yield from nodes(value, (*path, key))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from nodes(value, (*path, str(i)))


def get(data, path: Path):
    for key in path:
        data = data[int(key)] if isinstance(data, list) else data[key]
    return data


def put(data, path: Path, value) -> None:
    parent = get(data, path[:-1])
    if isinstance(parent, list):
        parent[int(path[-1])] = value
    else:
        parent[path[-1]] = value


def field_of(path: Path) -> str:
    """The schema field a path ends in (list indices skipped)."""
    return next(part for part in reversed(path) if not part.isdigit())


def wrong_types(path: Path, value) -> list:
    name = field_of(path)
    no_none = [] if name in OPTIONAL else [None]
    if name == "schema_version":
        return [True, 1.0, "1", 2]
    if isinstance(value, bool):
        return ["off", "true", 1, 0, 1.0, *no_none]
    if isinstance(value, int):
        return [float(value), str(value), True, [value], *no_none]
    if isinstance(value, float):
        return [repr(value), True, False, [value], [[value]], {"value": value}, *no_none]
    if name in LITERALS:
        return [f"bogus-{value}", 1, True, [value]]
    return [123, True, [value], "x" * (S.NAME_LENGTH + 1)]


def outside(lo, hi, lo_in, hi_in, integer: bool) -> list:
    """Values just and far outside [lo, hi]."""
    if integer:
        return [lo - 1, hi + 1, -(10**12)]
    low = [lo - max(abs(lo), 1.0), -1e308, lo - abs(lo) * 1e-9 - 5e-324 if lo != 0 else -5e-324]
    if lo > 0:
        low += [lo / 2.0, 0.0]
    high = [hi * 2.0 + 1.0, 1e308, math.nextafter(hi, math.inf)]
    if not lo_in:
        low.append(lo)
    if not hi_in:
        high.append(hi)
    return low + high


@st.composite
def mutations(draw):
    """(invalid case dict, the dotted paths one of which a problem must name, mutation)."""
    data = copy.deepcopy(draw(S.case_dicts()))
    kind = draw(
        st.sampled_from(
            [
                "wrong_type",
                "out_of_range",
                "non_finite",
                "unknown_key",
                "missing",
                "broken_table",
                "section_count",
                "modes_need_elements",
                "modal_lists",
                "too_many_samples",
                "method_needs_scipy",
                "scipy_rtol",
            ]
        )
    )
    scalars = [(p, v) for p, v in leaves(data)]
    if kind == "wrong_type":
        path, value = draw(st.sampled_from(scalars))
        put(data, path, draw(st.sampled_from(wrong_types(path, value))))
        return data, [path], kind
    if kind in ("out_of_range", "non_finite"):
        numeric = [
            (p, v)
            for p, v in scalars
            if isinstance(v, int | float) and not isinstance(v, bool) and p[-1] != "schema_version"
        ]
        if kind == "out_of_range":
            numeric = [
                (p, v)
                for p, v in numeric
                if field_of(p) in BOUNDS or (p[-2] == "value" and p[-3] in TABLE_BOUNDS)
            ]
        path, value = draw(st.sampled_from(numeric))
        if kind == "non_finite":
            bad = [math.nan, math.inf, -math.inf]
        elif p_is_table_value(path):
            lo, hi = TABLE_BOUNDS[path[-3]]
            bad = outside(lo, hi, True, True, False)
        else:
            name = field_of(path)
            lo, hi, lo_in, hi_in = BOUNDS[name]
            bad = outside(lo, hi, lo_in, hi_in, name in INTS)
        put(data, path, draw(st.sampled_from(bad)))
        return data, [path], kind
    blocks = list(nodes(data))
    if kind == "unknown_key":
        path, node, _ = draw(st.sampled_from(blocks))
        key = draw(
            st.from_regex(r"[a-z][a-z_]{0,11}", fullmatch=True).filter(lambda k: k not in node)
        )
        node[key] = draw(st.sampled_from([1, 1.5, "x", True, [1.0], {"a": 1}]))
        return data, [(*path, key)], kind
    if kind == "missing":
        options = [(p, n, k) for p, n, k in blocks if any(r in n for r in REQUIRED.get(k, []))]
        path, node, block = draw(st.sampled_from(options))
        key = draw(st.sampled_from([r for r in REQUIRED[block] if r in node]))
        del node[key]
        return data, [(*path, key)], kind
    j = draw(st.integers(0, 1))
    section = data["sections"][j]
    if kind == "broken_table":
        name = draw(st.sampled_from(list(TABLE_BOUNDS)))
        if not isinstance(section[name], dict):
            section[name] = {"x": [0.0, section["length"]], "value": [section[name]] * 2}
        table = section[name]
        x, value = table["x"], table["value"]
        how = draw(
            st.sampled_from(
                [
                    "empty",
                    "empty_x",
                    "single",
                    "nested",
                    "nan",
                    "inf_x",
                    "unequal",
                    "not_increasing",
                    "start",
                    "end",
                    "list",
                    "ratio",
                    "strings",
                    "x_scalar",
                ]
            )
        )
        if how == "empty":
            table.update(x=[], value=[])
        elif how == "empty_x":
            table["x"] = []
        elif how == "single":
            table.update(x=[0.0], value=value[:1])
        elif how == "nested":
            value[draw(st.integers(0, len(value) - 1))] = [value[0]]
        elif how == "nan":
            value[draw(st.integers(0, len(value) - 1))] = math.nan
        elif how == "inf_x":
            x[-1] = math.inf
        elif how == "unequal":
            value.append(value[-1])
        elif how == "not_increasing":
            x[1] = x[0]
        elif how == "start":
            x[0] = x[1] / 2.0
        elif how == "end":
            x[-1] = x[-1] * 2.0 + 1e-3
        elif how == "list":
            if name == "lift_slope":
                section[name] = list(value)
            else:
                section[name] = [*value]
        elif how == "ratio":
            if name == "lift_slope":
                table["value"] = "steep"
            else:
                lo, hi = TABLE_BOUNDS[name]
                table["value"] = [lo, *([lo * 1e7] * (len(value) - 1))]
        elif how == "strings":
            value[0] = "1.0"
        elif how == "x_scalar":
            table["x"] = section["length"]
        return data, [("sections", str(j), name)], f"{kind}:{how}"
    if kind == "section_count":
        if draw(st.booleans()):
            data["sections"].pop()
        else:
            data["sections"].append(copy.deepcopy(section))
        return data, [("sections",)], kind
    if kind == "modes_need_elements":
        if not isinstance(section["mass_per_length"], dict):
            m = section["mass_per_length"]
            section["mass_per_length"] = {"x": [0.0, section["length"]], "value": [m, m]}
        section["n_modes"] = draw(st.integers(3, 8))
        section["n_elements"] = draw(st.integers(4, 2 * section["n_modes"] - 1))
        data["initial"].pop("modal_displacement", None)
        data["initial"].pop("modal_velocity", None)
        return data, [("sections", str(j), "n_elements")], kind
    if kind == "modal_lists":
        key = draw(st.sampled_from(["modal_displacement", "modal_velocity"]))
        counts = [s["n_modes"] for s in data["sections"]]
        wrong = draw(
            st.sampled_from(
                [
                    [[0.0] * (counts[0] + 1), [0.0] * counts[1]],
                    [[0.0] * counts[0]],
                    [[0.0] * counts[0], [0.0] * counts[1], []],
                ]
            )
        )
        data["initial"][key] = wrong
        return data, [("initial", key)], kind
    solver = data.setdefault("solver", {})
    if kind == "too_many_samples":
        solver.update(max_time=S.MAX_TIME[1], sample_rate=S.SAMPLE_RATE[1])
        return data, [("solver", "sample_rate")], kind
    if kind == "scipy_rtol":
        solver.update(backend="scipy", rtol=draw(st.floats(1.01e-14, 2.2e-14)))
        return data, [("solver", "rtol")], kind
    solver.update(backend="compiled", method=draw(st.sampled_from(["RK45", "LSODA", "BDF"])))
    return data, [("solver", "method")], kind


def p_is_table_value(path: Path) -> bool:
    return len(path) >= 3 and path[-2] == "value" and path[-3] in TABLE_BOUNDS


_LINE = re.compile(r"^  (?:(?P<source>[^:\n]+):(?:(?P<line>\d+):)? )?(?P<loc>[^\s:]+): \S")


def problems(message: str, source: str | None = None) -> list[tuple[Path, str | None]]:
    """(location, line number) of every problem line; the format is asserted."""
    head, *lines = message.split("\n")
    assert head and not head.startswith(" ") and head.endswith("):"), message
    assert lines, f"header only: {message!r}"
    out = []
    for line in lines:
        m = _LINE.match(line)
        assert m, f"problem line without a dotted field: {line!r}"
        if source is not None:
            assert m["source"] == source, line
        out.append((tuple(m["loc"].split(".")), m["line"]))
    return out


def names_one_of(locations: list[Path], expected: list[Path]) -> bool:
    return any(loc[: len(exp)] == exp for loc in locations for exp in expected)


@settings(max_examples=examples("invalid"))
@given(mutations())
def test_invalid_cases_name_the_field(mutation):
    data, expected, kind = mutation
    event(kind)
    with pytest.raises(sf.CaseError) as info:
        sf.case_from_dict(copy.deepcopy(data))
    message = str(info.value)
    found = problems(message)
    assert names_one_of([loc for loc, _ in found], expected), (expected, message)
    if any(v is None for _, v in leaves(data)):
        return  # TOML has no null
    text = tomli_w.dumps(data)
    with pytest.raises(sf.CaseError) as info:
        case_from_toml(text, source="mutated.toml")
    in_file = problems(str(info.value), source="mutated.toml")
    # the same problems, each with the line of its key (or table) where the key is there
    assert [loc for loc, _ in in_file] == [loc for loc, _ in found]
    n_lines = text.count("\n") + 1
    for loc, line in in_file:
        if loc[0] in data and (len(loc) == 1 or loc[0] != "sections" or loc[1].isdigit()):
            assert line is not None and 1 <= int(line) <= n_lines, (loc, str(info.value))
