"""Invalid case files give one clear CaseError that names the field.

One test per kind of mistake, through the TOML loader as a user meets it.
"""

from __future__ import annotations

import numpy as np
import pytest
import tomli_w

import slenderflight as sf
from slenderflight.paper_case import paper_case_dict


def _write(tmp_path, data) -> str:
    path = tmp_path / "case.toml"
    path.write_text(tomli_w.dumps(data))
    return str(path)


def _error(tmp_path, mutate) -> str:
    data = paper_case_dict()
    mutate(data)
    with pytest.raises(sf.CaseError) as info:
        sf.load_case(_write(tmp_path, data))
    return str(info.value)


def test_valid_example_round_trips(tmp_path):
    """The built-in case written as TOML loads back to an equal case."""
    case = sf.paper_case()
    path = sf.write_case(case, tmp_path / "paper.toml")
    assert sf.load_case(path) == case


@pytest.mark.parametrize("value", [-2.5, 0.0])
def test_non_positive_length(tmp_path, value):
    """Section lengths must be >= 1 mm."""
    msg = _error(tmp_path, lambda d: d["sections"][0].update(length=value))
    assert "sections.0.length" in msg and "greater than or equal to 0.001" in msg


@pytest.mark.parametrize("value", [-10.0, 0.0])
def test_non_positive_mass(tmp_path, value):
    """Mass per length must be >= 1e-6 kg/m."""
    msg = _error(tmp_path, lambda d: d["sections"][1].update(mass_per_length=value))
    assert "sections.1.mass_per_length: Input should be greater than or equal to 1e-06" in msg


def test_non_positive_mass_table(tmp_path):
    """A tabulated mass must be >= 1e-6 kg/m at every station; the station is named."""
    table = {"x": [0.0, 2.5], "value": [10.0, -1.0]}
    msg = _error(tmp_path, lambda d: d["sections"][0].update(mass_per_length=table))
    expected = "sections.0.mass_per_length.value.1: Input should be greater than or equal to 1e-06"
    assert expected in msg and "(got -1.0)" in msg


def test_non_monotonic_table(tmp_path):
    """Table stations must be increasing."""
    table = {"x": [0.0, 1.5, 1.0, 2.5], "value": [1.0, 1.0, 1.0, 1.0]}
    msg = _error(tmp_path, lambda d: d["sections"][0].update(lift_slope=table))
    assert "sections.0.lift_slope.x.2" in msg and "must be increasing" in msg


def test_table_steps(tmp_path):
    """A repeated station is a step: allowed once inside the section, the value after it
    at the station itself; three equal stations, or a repeat at an end, are refused."""
    from slenderflight.case import LiftTable

    step = LiftTable(x=[0.0, 1.0, 1.0, 2.5], value=[1.0, 1.0, 3.0, 3.0])
    assert step.evaluate(np.array([0.5, 1.0 - 1e-12, 1.0, 2.0])).tolist() == [
        1.0,
        1.0,
        3.0,
        3.0,
    ]
    for x, where in (([0.0, 1.0, 1.0, 1.0, 2.5], "x.3"), ([0.0, 0.0, 1.0, 2.5], "x.1")):
        table = {"x": x, "value": [1.0] * len(x)}
        msg = _error(tmp_path, lambda d, t=table: d["sections"][0].update(lift_slope=t))
        assert f"sections.0.lift_slope.{where}" in msg


def test_table_must_span_section(tmp_path):
    """A table must run from the joint (0) to the section length."""
    table = {"x": [0.0, 2.0], "value": [3e5, 3e5]}
    msg = _error(tmp_path, lambda d: d["sections"][1].update(bending_stiffness=table))
    assert "sections.1.bending_stiffness.x.1: x must run from 0" in msg


def test_table_lengths_must_match(tmp_path):
    """x and value of a table have the same length."""
    table = {"x": [0.0, 1.0, 2.5], "value": [1.0, 1.0]}
    msg = _error(tmp_path, lambda d: d["sections"][1].update(lift_slope=table))
    assert "sections.1.lift_slope.value" in msg and "same length" in msg


def test_negative_freeplay(tmp_path):
    """The freeplay width is >= 0."""
    msg = _error(tmp_path, lambda d: d["joint"].update(freeplay_total_deg=-0.2))
    assert "joint.freeplay_total_deg" in msg and "greater than or equal to 0" in msg


def test_unknown_key(tmp_path):
    """Keys outside the schema are errors (a typo must not be ignored)."""
    msg = _error(tmp_path, lambda d: d["joint"].update(freeplay_deg=0.2))
    assert "joint.freeplay_deg" in msg and "unknown key" in msg


def test_unknown_top_level_key(tmp_path):
    """Unknown blocks are errors too."""
    msg = _error(tmp_path, lambda d: d.update(weather={"speed": 3.0}))
    assert "weather" in msg and "unknown key" in msg


def test_wrong_type(tmp_path):
    """A string where a number belongs."""
    msg = _error(tmp_path, lambda d: d["thrust"].update(force="thirty kN"))
    assert "thrust.force" in msg and "valid number" in msg


def test_wrong_type_modes(tmp_path):
    """Mode counts are integers in 0..8."""
    msg = _error(tmp_path, lambda d: d["sections"][0].update(n_modes=9))
    assert "sections.0.n_modes" in msg and "less than or equal to 8" in msg


def test_missing_field(tmp_path):
    """Required fields are named when missing."""
    msg = _error(tmp_path, lambda d: d["joint"].pop("stiffness"))
    assert "joint.stiffness" in msg and "required" in msg


def test_section_count(tmp_path):
    """Exactly two sections."""
    msg = _error(tmp_path, lambda d: d["sections"].pop())
    assert "sections" in msg and "exactly 2 sections" in msg


def test_modal_initial_shape(tmp_path):
    """Initial modal states need one entry per mode and section."""
    msg = _error(tmp_path, lambda d: d["initial"].update(modal_displacement=[[0.0], [0.0, 0.0]]))
    assert "initial.modal_displacement" in msg


def test_nan_rejected(tmp_path):
    """NaN or infinite values never reach the solver."""
    msg = _error(tmp_path, lambda d: d["initial"].update(speed=float("nan")))
    assert "initial.speed" in msg


def test_degrees_only_in_deg_fields():
    """Angles enter only through fields named ..._deg (schema audit)."""
    from slenderflight.case import Initial, Thrust
    from slenderflight.joints.registry import LAWS

    for model in (*(law.fields for law in LAWS), Thrust, Initial):
        for name in model.model_fields:
            if "angle" in name or "freeplay" in name or "offset" in name or "pitch" in name:
                assert name.endswith("_deg") or name == "pitch_rate", name


def test_not_toml(tmp_path):
    """A file that is not TOML gives a CaseError, not a parser traceback."""
    path = tmp_path / "bad.toml"
    path.write_text("[joint\nstiffness = 1")
    with pytest.raises(sf.CaseError, match="not valid TOML"):
        sf.load_case(path)


def test_missing_file(tmp_path):
    """A missing file gives a CaseError."""
    with pytest.raises(sf.CaseError, match="cannot read case file"):
        sf.load_case(tmp_path / "nope.toml")


# --------------------------------------------------------------------------------------
# strict types: nothing is coerced
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("block", "key", "value", "words"),
    [
        ("sections.0", "length", "2.5", "valid number (got '2.5')"),
        ("thrust", "force", True, "valid number (got True)"),
        ("aerodynamics", "enabled", "off", "valid boolean (got 'off')"),
        ("sections.0", "n_elements", 60.0, "valid integer (got 60.0)"),
        ("sections.1", "n_modes", 2.0, "valid integer (got 2.0)"),
        ("solver", "max_switches", True, "valid integer (got True)"),
        ("aerodynamics", "atmosphere", 1, "'constant' or 'isa'"),
        ("", "schema_version", True, "schema_version = 1"),
        ("", "schema_version", 1.0, "schema_version = 1"),
        ("", "name", 7, "valid string"),
    ],
)
def test_no_type_coercion(tmp_path, block, key, value, words):
    """Strings, booleans and floats are never converted to numbers, integers or booleans."""

    def mutate(d):
        node = d
        for part in filter(None, block.split(".")):
            node = node[int(part)] if isinstance(node, list) else node[part]
        node[key] = value

    msg = _error(tmp_path, mutate)
    field = f"{block}.{key}" if block else key
    assert f"{field}: " in msg and words in msg


def test_integers_are_floats(tmp_path):
    """An integer is a valid float (TOML `stiffness = 600000`), and reads back as a float."""
    data = paper_case_dict()
    data["joint"]["stiffness"] = 600000
    data["gravity"] = 10
    data["sections"][0]["lift_slope"]["x"][0] = 0
    case = sf.load_case(_write(tmp_path, data))
    assert case.joint.stiffness == 600000.0 and isinstance(case.joint.stiffness, float)
    assert isinstance(case.gravity, float) and case.sections[0].lift_slope.x[0] == 0.0


def test_number_or_table_fields_say_both(tmp_path):
    """A list where a number or a table belongs says which two forms are allowed."""
    msg = _error(tmp_path, lambda d: d["sections"][0].update(mass_per_length=[10.0, 12.0]))
    assert "sections.0.mass_per_length: Input should be a number or a table" in msg


# --------------------------------------------------------------------------------------
# broken tables: every problem names the table entry (none is dropped)
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("field", ["mass_per_length", "bending_stiffness"])
@pytest.mark.parametrize(
    ("table", "where", "words"),
    [
        ({"x": [0.0, 2.5], "value": [float("nan"), 1.0]}, "value.0", "finite number"),
        ({"x": [0.0, 2.5], "value": [10.0, float("inf")]}, "value.1", "finite number"),
        ({"x": [0.0, float("inf")], "value": [10.0, 10.0]}, "x.1", "finite number"),
        ({"x": [], "value": []}, "x", "at least 2 items"),
        ({"x": [0.0], "value": [10.0]}, "value", "at least 2 items"),
        ({"x": [0.0, 2.5], "value": [[10.0], 10.0]}, "value.0", "valid number"),
        ({"x": [0.0, 2.5], "value": ["10", 10.0]}, "value.0", "valid number (got '10')"),
        ({"x": [0.0, 2.5]}, "value", "Field required"),
        ({"x": [0.0, 2.5], "value": [10.0, 10.0], "v": 1}, "v", "unknown key"),
    ],
)
def test_broken_distribution_tables(tmp_path, field, table, where, words):
    """NaN, inf, empty, single-station, nested and string entries in a number-or-table
    field are errors at the entry; no message is a header alone."""
    msg = _error(tmp_path, lambda d: d["sections"][0].update({field: table}))
    assert f"sections.0.{field}.{where}: " in msg and words in msg, msg
    assert len(msg.splitlines()) >= 2


def test_table_value_ratio(tmp_path):
    """Mass and stiffness tables stay within a max/min ratio of 1e6."""
    table = {"x": [0.0, 2.5], "value": [1.0, 2e6]}
    msg = _error(tmp_path, lambda d: d["sections"][1].update(bending_stiffness=table))
    assert "sections.1.bending_stiffness.value: the largest value is more than 1e+06" in msg


# --------------------------------------------------------------------------------------
# bounds: values that used to overflow the assembly or the kernel
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("path", "value", "field"),
    [
        (("sections", 0, "bending_stiffness"), {"x": [0.0, 2.5], "value": [1e308] * 2}, "value.0"),
        (
            ("sections", 0, "bending_stiffness"),
            {"x": [0.0, 2.5], "value": [5e-324, 1.0]},
            "value.0",
        ),
        (("sections", 0, "length"), 1e-320, ""),
        (("sections", 1, "mass_per_length"), 1e-300, ""),
        (("aerodynamics", "density"), 1e308, ""),
        (("solver", "sample_rate"), 5e-324, ""),
        (("solver", "max_time"), 1e11, ""),
        (("gravity",), 1e4, ""),
        (("thrust", "force"), 1e10, ""),
        (("thrust", "misalignment_frequency"), 1e7, ""),
        (("joint", "stiffness"), 1e13, ""),
        (("aerodynamics", "reference_area"), 1e-7, ""),
        (("initial", "altitude"), 1e7, ""),
        (("solver", "max_switches"), 10**20, ""),
    ],
)
def test_bounds_keep_the_model_finite(path, value, field):
    """Values the schema used to accept and the assembly or kernel could not handle are
    named errors now."""
    data = paper_case_dict()
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    with pytest.raises(sf.CaseError) as info:
        sf.case_from_dict(data)
    dotted = ".".join(str(p) for p in path) + (f".{field}" if field else "")
    assert f"  {dotted}: Input should be" in str(info.value)


def test_scipy_needs_a_reachable_rtol():
    """solve_ivp raises an rtol below 100 machine epsilons with a warning: an error here."""
    data = paper_case_dict()
    data["solver"].update(backend="scipy", method="RK45", rtol=2e-14)
    with pytest.raises(sf.CaseError, match="solver.rtol: rtol below 2.22e-14"):
        sf.case_from_dict(data)


def test_non_finite_model_names_the_fields(monkeypatch):
    """The finiteness check at the end of assemble names the section and its fields, and a
    linear-algebra failure inside the modes becomes a CaseError naming the section."""
    import numpy as np

    from slenderflight import assembly

    model = sf.assemble(sf.paper_case())
    broken = model.arrays._replace(modal_stiff=model.arrays.modal_stiff * np.inf)
    with pytest.raises(sf.CaseError) as info:
        assembly.check_finite(model.case, broken)
    assert "sections.0.bending_stiffness: section 1: modal_stiff is not finite" in str(info.value)
    bad = model.arrays._replace(joint_tables=np.full((1, 8, 3), np.nan))
    with pytest.raises(sf.CaseError, match="joint: joint_tables"):
        assembly.check_finite(model.case, bad)
    assembly.check_finite(model.case, model.arrays)  # the real model is finite

    def fail(section):
        raise np.linalg.LinAlgError("leading minor not positive definite")

    monkeypatch.setattr(assembly, "section_modes", fail)
    with pytest.raises(sf.CaseError, match="sections.0.bending_stiffness: section 1: its modes"):
        sf.assemble(sf.paper_case())


# --------------------------------------------------------------------------------------
# error format: file and line
# --------------------------------------------------------------------------------------


def test_errors_give_file_and_line(tmp_path):
    """Each problem line starts with file:line: of its key; the header names the file."""
    text = sf.io.case_to_toml(sf.paper_case())
    text = text.replace("stiffness = 600000.0", "stiffness = -1.0")
    text = text.replace(
        "length = 2.5\nmass_per_length = 30.0", "length = 2.5\nmass_per_length = []"
    )
    text = text.replace("[thrust]\n", "[thrust]\nforse = 3\n")
    path = tmp_path / "paper_case.toml"
    path.write_text(text)
    lines = text.splitlines()

    def line_of(start: str, after: int = 0) -> int:
        return next(i for i, t in enumerate(lines, 1) if i > after and t.startswith(start))

    with pytest.raises(sf.CaseError) as info:
        sf.load_case(path)
    head, *problems = str(info.value).splitlines()
    assert head == f"invalid case file {path} (3 problems):"
    second = line_of("[[sections]]", line_of("[[sections]]"))
    assert problems == [
        f"  {path}:{line_of('mass_per_length', second)}: sections.1.mass_per_length: "
        "Input should be a number or a table {x = [...], value = [...]}",
        f"  {path}:{line_of('stiffness')}: joint.stiffness: "
        "Input should be greater than or equal to 1e-06 (got -1.0)",
        # an unknown key's value is not echoed (the file may be any file); the key meant is
        f"  {path}:{line_of('forse')}: thrust.forse: unknown key (not part of the case schema; "
        "did you mean 'force'?)",
    ]


def test_table_entries_have_their_own_line(tmp_path):
    """An entry of a multi-line array is reported on its own line."""
    text = sf.io.case_to_toml(sf.paper_case()).replace("    2.245,", "    -2.245,", 1)
    path = tmp_path / "c.toml"
    path.write_text(text)
    with pytest.raises(sf.CaseError) as info:
        sf.load_case(path)
    line = text.splitlines().index("    -2.245,") + 1
    assert f"c.toml:{line}: sections.0.lift_slope.x.1: " in str(info.value)


def test_key_lines_handle_dotted_quoted_and_inline_keys():
    """The line finder follows dotted and quoted keys, inline tables and comments."""
    from slenderflight.io import key_lines

    text = (
        "# a comment = [\n"
        'name = "a # [not a comment"\n'
        "[[sections]]\n"
        "mass_per_length = { x = [0, 1], value = [1, 2] }\n"
        '"lift_slope".x = [\n'
        "  0.0, 1.0,\n"
        "]\n"
        "[[sections]]\n"
        "length = 3\n"
        "[joint]\n"
        "stiffness = 1\n"
    )
    found = key_lines(text)
    assert found[("name",)] == 2
    assert found[("sections", "0", "mass_per_length")] == 4
    assert found[("sections", "0", "lift_slope", "x")] == 5
    assert found[("sections", "0", "lift_slope", "x", "1")] == 6
    assert found[("sections", "1", "length")] == 9
    assert found[("joint", "stiffness")] == 11


# --------------------------------------------------------------------------------------
# files: regular, UTF-8, bounded
# --------------------------------------------------------------------------------------


def _file_error(path) -> str:
    with pytest.raises(sf.CaseError) as info:
        sf.load_case(path)
    return str(info.value)


def test_not_utf8(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes('name = "Öl"\n'.encode("latin-1"))
    msg = _file_error(path)
    assert str(path) in msg and "not UTF-8 text (byte 0xd6 at line 1" in msg


def test_nested_too_deeply(tmp_path):
    path = tmp_path / "deep.toml"
    path.write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    assert "nested too deeply" in _file_error(path)


def test_nul_in_path(tmp_path):
    msg = _file_error(str(tmp_path / "a\0b.toml"))
    assert "NUL character" in msg and "\\x00" in msg


def test_too_large(tmp_path):
    path = tmp_path / "big.toml"
    path.write_text("#" * (sf.io.MAX_CASE_BYTES + 1))
    assert "limited to 1 MiB" in _file_error(path)


@pytest.mark.parametrize("kind", ["directory", "fifo", "device"])
def test_not_a_regular_file(tmp_path, kind):
    """A directory, a FIFO or /dev/zero is refused before anything is read (no hang)."""
    import os

    if kind == "directory":
        path = tmp_path
    elif kind == "fifo":
        path = tmp_path / "pipe.toml"
        os.mkfifo(path)
    else:
        path = "/dev/zero"
        if not os.path.exists(path):
            pytest.skip("no /dev/zero")
    msg = _file_error(path)
    assert f"cannot read case file {path}: not a regular file" in msg


# --------------------------------------------------------------------------------------
# with_changes
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("changes", "words"),
    [
        ({"joint.freeplay": 1.0}, "joint.freeplay: unknown field 'freeplay' in joint"),
        ({"weather": 1.0}, "weather: unknown field 'weather'"),
        ({"sections.2.length": 1.0}, "sections.2.length: index 2 out of range"),
        ({"sections.first.length": 1.0}, "sections.first.length: sections is a list"),
        ({"joint.stiffness.x": 1.0}, "joint.stiffness.x: joint.stiffness is a float"),
        ({"initial.pitch_deg.x": 1.0}, "initial.pitch_deg.x: initial.pitch_deg is not set"),
        ({"joint.stiffness": "1e6"}, "joint.stiffness: Input should be a valid number"),
        ({"sections.0.n_modes": 9}, "sections.0.n_modes: Input should be less than or equal"),
        ({"sections.0.lift_slope.value.1": "a"}, "sections.0.lift_slope.value.1: Input"),
    ],
)
def test_with_changes_names_the_path(changes, words):
    """Bad changes raise CaseError naming the dotted path, not KeyError/IndexError/..."""
    with pytest.raises(sf.CaseError) as info:
        sf.paper_case().with_changes(**changes)
    assert words in str(info.value)
    assert sf.io.CaseError is sf.CaseError


def test_with_changes_still_changes():
    case = sf.paper_case().with_changes(
        **{"joint.stiffness": 1e6, "sections.1.lift_slope.value.3": 0.5, "name": "x"}
    )
    assert case.joint.stiffness == 1e6 and case.sections[1].lift_slope.value[3] == 0.5


def test_a_misspelt_case_key_gets_the_key_meant(tmp_path):
    """Reference: the schema's own keys at that place (difflib's closest, cutoff 0.6): a
    misspelt key in a section, in [joint] and at the top level names the key meant; a key
    close to nothing gets no suggestion."""
    from slenderflight.case import CaseError
    from slenderflight.io import case_to_toml, load_case

    text = case_to_toml(sf.paper_case(2))
    path = tmp_path / "c.toml"
    for changed, expected in (
        (
            text.replace("bending_stiffness =", "bending_stifness =", 1),
            "sections.0.bending_stifness: unknown key (not part of the case schema; "
            "did you mean 'bending_stiffness'?)",
        ),
        (
            text.replace("[joint]\n", "[joint]\nstifness = 1.0\n", 1),
            "joint.stifness: unknown key (not part of the case schema; did you mean 'stiffness'?)",
        ),
        (
            "naem = 'x'\n" + text,
            "naem: unknown key (not part of the case schema; did you mean 'name'?)",
        ),
        (
            text.replace("[joint]\n", "[joint]\nqwxz = 1.0\n", 1),
            "joint.qwxz: unknown key (not part of the case schema)",
        ),
    ):
        path.write_text(changed)
        with pytest.raises(CaseError) as err:
            load_case(path)
        assert expected in str(err.value), str(err.value)
