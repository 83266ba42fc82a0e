"""The study store's checksums: a damaged, missing or unverifiable part, or an invalid
``study.json``, is one error naming the file; ``--resume`` flies a damaged part's rows again.

The reference throughout is the undamaged store of the same study, flown once (one row per
part): a read of a damaged copy must refuse it, and a resume of a damaged copy must give that
store's table again (all but the wall time).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import struct
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest
from study_helpers import comparable, write_study

from slenderflight.cli import main
from slenderflight.output import OutputError
from slenderflight.study import open_study, read_table, study
from slenderflight.study.store import (
    CHECKSUMS,
    STUDY_JSON,
    DamagedPartWarning,
    StoreError,
)

#: the CLI shows a DamagedPartWarning as one "warning:" line (pytest would raise it)
SHOW_DAMAGE = pytest.mark.filterwarnings("always::slenderflight.study.store.DamagedPartWarning")


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The study file and its undamaged store: 9 flights, one part (and checksum) each."""
    root = tmp_path_factory.mktemp("reference")
    path = write_study(root)
    result = study(path, root / "store", executor="serial", part_seconds=0.0)
    return path, root / "store", result.table


@pytest.fixture
def store(reference, tmp_path):
    """A copy of the reference store to damage."""
    _, src, _ = reference
    dst = tmp_path / "store"
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns(".slenderflight.lock"))
    return dst


def _part(store: Path, n: int) -> Path:
    return store / f"part-{n:06d}.parquet"


def _flip(path: Path) -> None:
    """Flip every bit of one byte in the middle of the file (its size unchanged)."""
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))


def _flip_a_value(path: Path) -> None:
    """Flip the lowest bit of the part's stored range (its first copy, in the data): a
    Parquet reader reads the file as before, with a range 1 ulp off."""
    data = bytearray(path.read_bytes())
    value = pq.read_table(path, columns=["range_m"]).column(0)[0].as_py()
    at = data.find(struct.pack("<d", value))
    assert at >= 0
    data[at] ^= 0x01
    path.write_bytes(bytes(data))
    assert pq.read_table(path, columns=["range_m"]).column(0)[0].as_py() != value


DAMAGE = {
    "flipped": (lambda p: _flip(p), "is corrupt"),
    "flipped bit": (_flip_a_value, "is corrupt"),
    "truncated": (lambda p: p.write_bytes(p.read_bytes()[: p.stat().st_size // 2]), "truncated"),
    "emptied": (lambda p: p.write_bytes(b""), "is empty"),
    "appended": (lambda p: p.write_bytes(p.read_bytes() + b"\0"), "more than its"),
    "missing": (lambda p: p.unlink(), "is missing"),
    "no checksum file": (lambda p: p.with_suffix(".json").unlink(), "has no checksum file"),
    "invalid checksum file": (
        lambda p: p.with_suffix(".json").write_text("{", encoding="utf-8"),
        "invalid checksum file",
    ),
}


def test_every_part_has_its_size_and_sha256_beside_it(reference):
    """Reference: each part's own bytes (hashlib) against its checksum file; study.json
    keeps its keys and says the parts carry checksums."""
    _, src, table = reference
    parts = sorted(src.glob("part-*.parquet"))
    assert len(parts) == len(table) == 9
    for part in parts:
        record = json.loads(part.with_suffix(".json").read_text(encoding="utf-8"))
        data = part.read_bytes()
        assert record == {
            "part": part.name,
            "size": len(data),
            "sha256": hashlib.sha256(data).hexdigest(),
            "rows": 1,
        }
    meta = json.loads((src / STUDY_JSON).read_text(encoding="utf-8"))
    assert {"format", "spec", "base_case_toml", "n_flights", "columns"} <= set(meta)
    assert meta[CHECKSUMS] == "sha256"


@pytest.mark.parametrize("kind", DAMAGE)
def test_a_damaged_part_is_one_error_naming_it(store, kind):
    """Before the checksums, flipped bytes were read silently and a truncated part gave a
    pyarrow traceback; now every reader refuses the store in one line naming the part."""
    damage, what = DAMAGE[kind]
    damage(_part(store, 4))
    with pytest.raises(StoreError) as err:
        read_table(store)
    message = str(err.value)
    assert "\n" not in message and what in message, message
    assert str(_part(store, 4)) in message
    assert isinstance(err.value, OutputError)  # exit status 2 on the command line


@pytest.mark.parametrize("kind", ["flipped bit", "truncated", "missing"])
def test_study_plot_on_a_damaged_store_exits_2_naming_the_file(store, kind, capsys):
    DAMAGE[kind][0](_part(store, 2))
    assert main(["study-plot", str(store), "-o", str(store.parent / "plots")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: damaged study store: ") and "part-000002.parquet" in err
    assert len(err.strip().splitlines()) == 1, err
    assert not (store.parent / "plots").exists()


@pytest.mark.parametrize("kind", DAMAGE)
def test_resume_moves_a_damaged_part_aside_and_flies_its_rows_again(reference, store, kind):
    """Reference: the undamaged study's table (all but the wall time)."""
    path, _, table = reference
    DAMAGE[kind][0](_part(store, 4))
    with pytest.warns(DamagedPartWarning, match="part-000004.parquet") as caught:
        result = study(path, store, executor="serial", resume=True)
    assert len(caught) == 1 and "fly again" in str(caught[0].message)
    pd.testing.assert_frame_equal(comparable(result.table), comparable(table))
    pd.testing.assert_frame_equal(read_table(store), result.table)
    if kind != "missing":
        assert (store / "damaged-part-000004.parquet").is_file()
    # the re-flown rows are a new part with its own checksum file
    assert all(p.with_suffix(".json").is_file() for p in store.glob("part-*.parquet"))


def test_several_damaged_parts_are_still_one_line(store):
    for n in (1, 3, 5, 7):
        _part(store, n).write_bytes(b"")
    with pytest.raises(StoreError, match=r"part-000001\.parquet is empty .*and 3 more") as err:
        read_table(store)
    assert "\n" not in str(err.value)


@SHOW_DAMAGE
def test_the_cli_resume_names_the_damaged_part_in_one_warning_line(reference, store, capsys):
    path, _, table = reference
    DAMAGE["truncated"][0](_part(store, 6))
    args = ["study", str(path), "-o", str(store), "--resume", "--executor", "serial"]
    assert main(args) == 0
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.startswith("warning:")]
    assert len(lines) == 1 and "part-000006.parquet is truncated" in lines[0], err
    assert "moved aside to damaged-part-000006.parquet" in lines[0]
    pd.testing.assert_frame_equal(comparable(read_table(store)), comparable(table))


def test_a_part_that_is_no_regular_file_is_named_not_opened(store):
    """A FIFO at a part's name would block an open() for ever."""
    _part(store, 8).unlink()
    os.mkfifo(_part(store, 8))
    with pytest.raises(StoreError, match="part-000008.parquet is not a regular file"):
        read_table(store)


def test_a_second_damage_of_the_same_part_number_keeps_both_aside(reference, store):
    path, _, table = reference
    for _ in range(2):
        _flip(_part(store, 8))  # the last part: its rows come back as part 8 again
        with pytest.warns(DamagedPartWarning):
            study(path, store, executor="serial", resume=True)
    assert (store / "damaged-part-000008.parquet").is_file()
    assert (store / "damaged-2-part-000008.parquet").is_file()
    pd.testing.assert_frame_equal(comparable(read_table(store)), comparable(table))


def test_what_a_kill_leaves_while_committing_a_part_is_no_damage(reference, store):
    """A kill between the checksum file's rename and the part's leaves the part under its
    temporary name: it was not committed, so readers skip it and a resume flies it again."""
    path, _, table = reference
    _part(store, 8).rename(store / ".part-tmp-part-000008.parquet")
    before = read_table(store)
    assert len(before) == 8 and 8 not in set(before["index"])
    result = study(path, store, executor="serial", resume=True)  # no warning
    pd.testing.assert_frame_equal(comparable(result.table), comparable(table))
    assert not list(store.glob(".part-tmp-*"))


def _legacy(store: Path) -> None:
    """The store as slenderflight wrote it before the checksums."""
    for sums in store.glob("part-*.json"):
        sums.unlink()
    meta = json.loads((store / STUDY_JSON).read_text(encoding="utf-8"))
    del meta[CHECKSUMS]
    (store / STUDY_JSON).write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")


def test_a_store_from_before_the_checksums_still_opens_and_resume_adds_them(reference, store):
    """Reference: the same rows read from the checksummed store."""
    path, _, table = reference
    _legacy(store)
    pd.testing.assert_frame_equal(read_table(store), table)
    study(path, store, executor="serial", resume=True)
    assert len(list(store.glob("part-*.json"))) == 9
    assert json.loads((store / STUDY_JSON).read_text(encoding="utf-8"))[CHECKSUMS] == "sha256"
    pd.testing.assert_frame_equal(read_table(store), table)


@pytest.mark.parametrize("kind", ["truncated", "emptied"])
def test_an_unreadable_part_of_an_old_store_is_named_and_resumed(reference, store, kind):
    path, _, table = reference
    _legacy(store)
    DAMAGE[kind][0](_part(store, 0))
    with pytest.raises(StoreError, match="part-000000.parquet is"):
        read_table(store)
    with pytest.warns(DamagedPartWarning, match="part-000000.parquet"):
        study(path, store, executor="serial", resume=True)
    pd.testing.assert_frame_equal(comparable(read_table(store)), comparable(table))


INVALID_META = {
    "not JSON": (b"{not json", "not JSON"),
    "not UTF-8": (b"\xff\xfe{}", "not UTF-8"),
    "a list": (b"[1, 2]", "a JSON list, not an object"),
    "another format": (b'{"format": "other/9"}', "format is 'other/9'"),
}


def _meta_without(store: Path, key: str) -> bytes:
    meta = json.loads((store / STUDY_JSON).read_text(encoding="utf-8"))
    del meta[key]
    return json.dumps(meta).encode()


def _invalid_meta(store: Path, kind: str) -> str:
    """Write an invalid study.json of ``kind``; the words its error must hold."""
    if kind.startswith("no "):
        data, what = _meta_without(store, kind[3:]), f"no '{kind[3:]}'"
    elif kind == "bad spec":
        meta = json.loads((store / STUDY_JSON).read_text(encoding="utf-8"))
        meta["spec"] = {"study_version": 1, "axes": "none"}
        data, what = json.dumps(meta).encode(), "'spec' is not a valid study"
    elif kind == "bad columns":
        meta = json.loads((store / STUDY_JSON).read_text(encoding="utf-8"))
        meta["columns"] = [["index", "int128"]]
        data, what = json.dumps(meta).encode(), "'columns' is not a list of [name, type]"
    else:
        data, what = INVALID_META[kind]
    (store / STUDY_JSON).write_bytes(data)
    return what


META_KINDS = [*INVALID_META, "no spec", "no columns", "no n_flights", "bad columns"]


@pytest.mark.parametrize("kind", META_KINDS)
def test_an_invalid_study_json_is_one_error_naming_it(store, kind):
    """Before: a JSONDecodeError or KeyError traceback."""
    what = _invalid_meta(store, kind)
    with pytest.raises(StoreError) as err:
        read_table(store)
    message = str(err.value)
    assert str(store / STUDY_JSON) in message and what in message, message
    assert "\n" not in message


@pytest.mark.parametrize("kind", ["not JSON", "a list", "no columns"])
def test_resume_on_an_invalid_study_json_exits_2_naming_it(reference, store, kind, capsys):
    path, _, _ = reference
    what = _invalid_meta(store, kind)
    assert main(["study", str(path), "-o", str(store), "--resume", "--executor", "serial"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and str(store / STUDY_JSON) in err and what in err, err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("kind", ["not JSON", "a list", "no spec", "bad spec"])
def test_open_study_on_an_invalid_study_json_names_it(store, kind):
    what = _invalid_meta(store, kind)
    with pytest.raises(StoreError, match="study.json") as err:
        open_study(store)
    assert what in str(err.value)


@pytest.mark.parametrize("kind", ["not JSON", "no spec", "bad spec"])
def test_study_plot_on_an_invalid_study_json_exits_2_naming_it(store, kind, capsys):
    what = _invalid_meta(store, kind)
    assert main(["study-plot", str(store), "-o", str(store.parent / "plots")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and str(store / STUDY_JSON) in err and what in err, err
    assert len(err.strip().splitlines()) == 1
