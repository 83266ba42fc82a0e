"""Files a case or study names: ``thrust.motor_file`` (a RASP ``.eng``) and ``base_file``.

Reference: the rules for case files (``io.read_case_text``): only a regular file is
read (a FIFO, a device, a directory is refused before anything waits on it), one error
names the field and the path, a NUL or control byte is refused with its line, a UTF-8
byte-order mark is accepted (editors on Windows write one). A file that fails to parse is
never echoed: the error gives the line and what was expected, not the line's text.
"""

from __future__ import annotations

import os
import threading

import pytest
import tomli_w

import slenderflight as sf
from slenderflight.cli import main
from slenderflight.io import case_to_toml
from slenderflight.propulsion import read_rasp
from slenderflight.study.spec import study_from_dict

from conftest import case_dict

#: A motor file as thrustcurve.org writes them
ENG = "; a test motor\nT40 150 1200 0 40.0 52.0 Test\n0.1 8000.0\n1.0 6000.0\n1.5 0.0\n"

#: Generous: the refusals take milliseconds; the limit only turns a hang into a failure
HANG_S = 120.0

#: A token that must never reach an error message
SECRET = "SECRET-7f3a"


def _within(fn, *args, fifo=None):
    """``fn(*args)`` in a daemon thread: its result or its exception, or a test failure if
    it has not returned after :data:`HANG_S` (a reader stuck on ``fifo`` is then released
    by opening and closing the FIFO's write end)."""
    outcome = {}
    done = threading.Event()

    def target():
        try:
            outcome["value"] = fn(*args)
        except BaseException as err:  # handed to the test's thread
            outcome["error"] = err
        finally:
            done.set()

    threading.Thread(target=target, daemon=True).start()
    if not done.wait(HANG_S):
        if fifo is not None:
            try:
                os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
            except OSError:
                pass
        pytest.fail(f"{getattr(fn, '__name__', fn)} did not return in {HANG_S:.0f} s (hangs)")
    if "error" in outcome:
        raise outcome["error"]
    return outcome.get("value")


def _motor_case(tmp_path, motor_file: str):
    """A case file in ``tmp_path`` whose thrust comes from ``motor_file``."""
    d = case_dict(0, thrust={"motor_file": motor_file})
    del d["thrust"]["force"], d["thrust"]["burn_time"]
    path = tmp_path / "case.toml"
    path.write_text(tomli_w.dumps(d))
    return path


def _case_error(path) -> str:
    with pytest.raises(sf.CaseError) as err:
        _within(sf.load_case, path)
    return str(err.value)


# ---------------------------------------------------------------------- motor files


def test_a_fifo_motor_file_is_refused_not_waited_on(tmp_path):
    """Before: ``open()`` of the FIFO waited for a writer for ever."""
    fifo = tmp_path / "m.eng"
    os.mkfifo(fifo)
    with pytest.raises(sf.CaseError) as err:
        _within(sf.load_case, _motor_case(tmp_path, "m.eng"), fifo=fifo)
    message = str(err.value)
    assert "thrust.motor_file" in message and str(fifo) in message
    assert "not a regular file (a FIFO)" in message


def test_run_on_a_case_naming_a_fifo_is_one_error_and_exit_2(tmp_path, capsys):
    """The CLI: ``run`` gives one ``error:`` line naming the field and the FIFO, exit 2."""
    fifo = tmp_path / "m.eng"
    os.mkfifo(fifo)
    case = _motor_case(tmp_path, "m.eng")
    code = _within(main, ["run", str(case), "-o", str(tmp_path / "out")], fifo=fifo)
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("error: ") and len(err.strip().splitlines()) == 1, err
    assert "thrust.motor_file" in err and "a FIFO" in err and str(fifo) in err


@pytest.mark.parametrize(
    ("target", "kind"),
    [(".", "a directory"), ("/dev/null", "a character device")],
)
def test_motor_files_that_are_not_regular_files(tmp_path, target, kind):
    if not os.path.exists(target):
        pytest.skip(f"no {target} here")
    message = _case_error(_motor_case(tmp_path, target))
    assert "thrust.motor_file" in message and f"not a regular file ({kind})" in message


@pytest.mark.parametrize(
    ("content", "expected"),
    [
        (b"T40 150 1200 0 40 52 Test\n0.1\x00 8000\n1 0\n", "m.eng:2: a NUL byte"),
        (b"; comment\nT40 150 1200 0 40 52 Te\x01st\n", "m.eng:2: a control character (0x01)"),
        (b"\x7fELF\x02\x01\x01\x00\x00\x00", "m.eng:1: a control character (0x7f)"),
        (ENG.encode("utf-16"), "UTF-16 text; save it as UTF-8 or ASCII"),
    ],
)
def test_binary_motor_files_are_one_error_with_the_line(tmp_path, content, expected):
    """Before: a NUL byte gave a ``ValueError`` traceback (in the path) or a parse error
    that echoed the line; now one CaseError with the file and line."""
    (tmp_path / "m.eng").write_bytes(content)
    message = _case_error(_motor_case(tmp_path, "m.eng"))
    assert "thrust.motor_file" in message and expected in message


def test_a_nul_in_the_motor_file_path_is_one_error(tmp_path):
    """Before: ``ValueError: embedded null byte`` from ``open()``, a traceback."""
    message = _case_error(_motor_case(tmp_path, "m\x00.eng"))
    assert "thrust.motor_file" in message and "the path contains a NUL character" in message


def test_a_motor_file_with_a_utf8_byte_order_mark_is_read(tmp_path):
    """Before: the BOM was part of the designation's first word (or refused)."""
    (tmp_path / "m.eng").write_bytes(b"\xef\xbb\xbf" + ENG.encode())
    motor = read_rasp(tmp_path / "m.eng")
    assert motor.designation == "T40" and motor.force[1] == 8000.0
    case = sf.load_case(_motor_case(tmp_path, "m.eng"))
    assert case.thrust.motor == "T40"


def test_iso_8859_1_motor_files_and_any_line_ending_are_read(tmp_path):
    """RASP files are read as OpenRocket reads them (ISO-8859-1 when not UTF-8); CRLF and
    CR line endings count lines as an editor does."""
    (tmp_path / "m.eng").write_bytes(b"; Caf\xe9 motors\r\n" + ENG.encode().replace(b"\n", b"\r\n"))
    assert read_rasp(tmp_path / "m.eng").designation == "T40"
    (tmp_path / "m.eng").write_bytes(b"M 1 2 0 1 2 X\r0.5 10\r0.4 0\r")
    message = _case_error(_motor_case(tmp_path, "m.eng"))
    assert "m.eng:3: time must increase" in message


@pytest.mark.parametrize(
    ("content", "line", "expected"),
    [
        (f"{SECRET} password\n", 1, "the header must read"),
        (f"{SECRET} a b c d e f\n", 1, "field 2 (diameter)"),
        (f"X 1 2 0 1 2 M\n{SECRET}\n", 2, "expected 'time thrust' (found 1 field)"),
        (f"X 1 2 0 1 2 M\n0.5 {SECRET}\n", 2, "time and thrust must be numbers"),
        (f"X 1 2 0 1 2 M\n0.5 1 {SECRET}\n", 2, "expected 'time thrust' (found 3 fields)"),
    ],
)
def test_a_motor_file_that_fails_to_parse_is_not_echoed(tmp_path, content, line, expected):
    """Before: ``(got 'SECRET-...')``, the line's text, in the error: a case file could
    show any readable file's first line."""
    (tmp_path / "m.eng").write_text(content)
    message = _case_error(_motor_case(tmp_path, "m.eng"))
    assert f"m.eng:{line}: " in message and expected in message
    assert SECRET not in message and "password" not in message


# ---------------------------------------------------------------------- base files


def _study(base_file) -> dict:
    return {
        "study_version": 1,
        "name": "s",
        "base_file": str(base_file),
        "axes": [{"field": "initial.joint_angle_deg", "values": [0.0, 0.5]}],
    }


def test_a_fifo_base_file_is_refused_naming_the_field(tmp_path):
    fifo = tmp_path / "base.toml"
    os.mkfifo(fifo)
    with pytest.raises(sf.CaseError) as err:
        _within(study_from_dict, _study(fifo), "s.toml", tmp_path, fifo=fifo)
    message = str(err.value)
    assert str(fifo) in message and "base_file" in message.replace(str(fifo), "")
    assert "not a regular file (a FIFO)" in message


def test_a_base_file_or_case_file_with_a_utf8_byte_order_mark_is_read(tmp_path):
    """Before: 'not valid TOML: Invalid statement (at line 1, column 1)'."""
    path = tmp_path / "base.toml"
    path.write_bytes(b"\xef\xbb\xbf" + case_to_toml(sf.paper_case(0)).encode())
    assert sf.load_case(path) == sf.paper_case(0)
    assert study_from_dict(_study(path), "s.toml", tmp_path).base == sf.paper_case(0)


def test_a_base_file_that_is_not_a_case_is_not_echoed(tmp_path):
    """A file of ``KEY = "value"`` lines (a ``.env``) is valid TOML: before, each unknown
    key's value was shown, ``(got 'SECRET-...')``."""
    path = tmp_path / "env"
    path.write_text(f'API_KEY = "{SECRET}"\n')
    with pytest.raises(sf.CaseError) as err:
        study_from_dict(_study(path), "s.toml", tmp_path)
    message = str(err.value)
    assert "API_KEY: unknown key" in message and SECRET not in message
    with pytest.raises(sf.CaseError) as err:
        sf.load_case(path)
    assert SECRET not in str(err.value)
