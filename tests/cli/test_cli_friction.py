"""CLI friction (issue 20, findings 5 and 6): `study --help` points to the file format and
the packaged studies, `example --study NAME` writes one that loads as written, `example`
never overwrites a file without --force, and `reproduce` removes only its own flight store."""

from __future__ import annotations

import json
import os
from importlib import resources
from pathlib import Path

import pytest

from slenderflight import reproduce
from slenderflight.cli import EXAMPLES, main, study_examples
from slenderflight.study import load_study

#: The packaged study files, read from the package's folder (the reference for the names).
PACKAGED = sorted(
    p.name
    for p in (resources.files("slenderflight") / "study" / "examples").iterdir()
    if p.name.endswith(".toml")
)


def test_study_help_points_to_the_format_and_the_examples(capsys):
    """Reference: the README's "Studies" section and docs/studies.md describe the format;
    every packaged study is named, with the command that writes it."""
    with pytest.raises(SystemExit) as done:
        main(["study", "--help"])
    assert done.value.code == 0
    text = capsys.readouterr().out
    assert "docs/studies.md" in text and "README" in text
    assert "slenderflight example --study NAME -o FILE" in text
    for name in PACKAGED:
        assert name[:-5].replace("_", "-") in text, name


def test_every_packaged_study_is_offered():
    assert sorted(study_examples().values()) == PACKAGED and len(PACKAGED) >= 6


@pytest.mark.parametrize("name", sorted(n[:-5].replace("_", "-") for n in PACKAGED))
def test_example_study_writes_a_file_that_loads_as_written(name, tmp_path, capsys):
    """Reference: load_study, the check `slenderflight study FILE -o DIR` makes first; a
    study on a packaged case gets that case and its motor file beside it."""
    target = tmp_path / "sub" / "mine.toml"
    target.parent.mkdir()
    assert main(["example", "--study", name, "-o", str(target)]) == 0
    assert f"wrote {target}" in capsys.readouterr().out
    study = load_study(target)
    assert study.spec.name == name.replace("-", "_")
    if study.spec.base_file is not None:
        case, extra = EXAMPLES["hpr-m2245"]
        assert study.spec.base_file == case
        assert sorted(p.name for p in target.parent.iterdir()) == sorted(
            ["mine.toml", case, *extra]
        )


def test_example_study_flies_as_written(tmp_path, capsys, monkeypatch):
    """The packaged table7-map (15 rigid flights), written with its default name, flies."""
    monkeypatch.chdir(tmp_path)
    assert main(["example", "--study", "table7_map"]) == 0  # the file's stem also works
    assert (tmp_path / "table7_map.toml").is_file()
    args = ["study", "table7_map.toml", "-o", "map", "--executor", "serial"]
    assert main(args) == 0
    assert "table7_map: 15 of 15 flights" in capsys.readouterr().out


def _refused(capsys, *paths: Path) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "--force" in err[0], err
    for path in paths:
        assert str(path) in err[0]
    return err[0]


def test_example_never_overwrites_a_case_without_force(tmp_path, capsys):
    """Reference: the user's edited file, byte for byte, after a refused example."""
    case = tmp_path / "mycase.toml"
    assert main(["example", "-o", str(case)]) == 0
    case.write_text(case.read_text() + "# my edit\n")
    edited = case.read_bytes()
    capsys.readouterr()
    assert main(["example", "-o", str(case)]) == 2
    _refused(capsys, case)
    assert case.read_bytes() == edited
    assert main(["example", "-o", str(case), "--force"]) == 0
    assert b"# my edit" not in case.read_bytes()


def test_example_never_overwrites_a_motor_file_beside_the_case(tmp_path, capsys):
    """A user's .eng of the packaged motor's name is kept, and nothing at all is written."""
    case_file, (motor,) = EXAMPLES["hpr-m2245"]
    mine = tmp_path / motor
    mine.write_text("; my motor\n")
    case = tmp_path / "rocket.toml"
    assert main(["example", "--name", "hpr-m2245", "-o", str(case)]) == 2
    _refused(capsys, mine)
    assert mine.read_text() == "; my motor\n" and not case.exists()
    assert main(["example", "--name", "hpr-m2245", "-o", str(case), "--force"]) == 0
    assert mine.read_text() != "; my motor\n" and case.exists()


def test_example_study_never_overwrites_without_force(tmp_path, capsys):
    target = tmp_path / "s.toml"
    target.write_text("# mine\n")
    assert main(["example", "--study", "table7-map", "-o", str(target)]) == 2
    _refused(capsys, target)
    assert target.read_text() == "# mine\n"
    beside = tmp_path / EXAMPLES["hpr-m2245"][0]  # the case a study is based on
    beside.write_text("# my case\n")
    assert main(["example", "--study", "hpr-dispersion", "-o", str(target), "--force"]) == 0
    assert beside.read_text() != "# my case\n" and load_study(target).spec.samples == 200


def test_example_refuses_modes_with_a_study(tmp_path, capsys):
    assert (
        main(["example", "--study", "table7-map", "--modes", "1", "-o", str(tmp_path / "s")]) == 2
    )
    assert "--modes is for the paper case" in capsys.readouterr().err


# ---------------------------------------------------------------- reproduce's flight store
class _Ran(Exception):
    """reproduce.run was called (the check under test comes before it)."""


@pytest.fixture
def no_flights(monkeypatch):
    """reproduce with its run replaced: it raises _Ran, so that nothing flies."""

    def run(*args, **kwargs):
        raise _Ran

    monkeypatch.setattr(reproduce, "run", run)


def _user_folder(path: Path) -> Path:
    path.mkdir()
    (path / "notes.txt").write_text("keep me\n")
    return path


def _contents(folder: Path) -> dict:
    """Each entry's bytes (a regular file's; a FIFO's kind only: reading it would block)."""
    return {p.name: p.read_bytes() if p.is_file() else "fifo" for p in folder.iterdir()}


@pytest.mark.parametrize("resume", [False, True])
@pytest.mark.parametrize(
    "kind", ["user folder", "another study", "a file", "bad json", "a fifo study.json"]
)
def test_reproduce_refuses_a_flights_folder_that_is_not_its_store(
    kind, resume, tmp_path, capsys, no_flights
):
    """Reference: the folder's own files, untouched; one error line naming it, exit 2."""
    store = tmp_path / ".rep.flights"
    if kind == "a file":
        store.write_text("keep me\n")
    else:
        _user_folder(store)
        if kind == "another study":
            meta = {"format": "slenderflight-study/1", "spec": {"name": "small"}}
            (store / "study.json").write_text(json.dumps(meta))
        elif kind == "bad json":
            (store / "study.json").write_text("{not json")
        elif kind == "a fifo study.json":  # never opened: a read would block for ever
            os.mkfifo(store / "study.json")
    before = _contents(store) if store.is_dir() else None
    args = ["reproduce", "-o", str(tmp_path / "rep")] + (["--resume"] if resume else [])
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {store} ") and "another -o" in err[0]
    if before is None:
        assert store.read_text() == "keep me\n"
    else:
        assert _contents(store) == before
    assert not (tmp_path / "rep").exists()


def test_reproduce_still_removes_its_own_unfinished_store(tmp_path, capsys, no_flights):
    """Reference: a store whose study.json is a reproduce's (format and spec name, as
    reproduce.flights_study writes it) is removed, with the note, before the flights."""
    store = tmp_path / ".rep.flights"
    store.mkdir()
    meta = {"format": "slenderflight-study/1", "spec": {"name": "reproduce"}}
    (store / "study.json").write_text(json.dumps(meta))
    (store / "part-000000.parquet").write_bytes(b"")
    with pytest.raises(_Ran):
        main(["reproduce", "-o", str(tmp_path / "rep")])
    assert not store.exists()
    assert "removing the flights of an unfinished run" in capsys.readouterr().err
