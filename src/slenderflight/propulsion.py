"""Motors: thrust against time, RASP (``.eng``) motor files, and the propellant's burn-off.

The thrust is a curve ``F(t)``, linear between its points (a constant thrust is two equal
points). The propellant burns off in proportion to the impulse delivered, as RocketPy and
OpenRocket assume: the remaining fraction is ``mu(t) = 1 - I(t) / I_total`` with
``I(t) = int_0^t F``, exact for the linear curve (piecewise quadratic), and the mass flow
is ``m_p F(t) / I_total``. The compiled dynamics read the curve and its running impulse
from :class:`~slenderflight.assembly.ModelArrays` through :func:`burn_state`.

RASP files (the ``.eng`` format of thrustcurve.org and OpenRocket): ``;`` starts a comment;
the header line is ``designation diameter[mm] length[mm] delays propellant_mass[kg]
total_mass[kg] manufacturer``; then one ``time[s] thrust[N]`` pair per line, the last
thrust normally 0. A curve that does not start at ``t = 0`` gets a point ``(0, 0)``
first (the format's convention). RockSim ``.rse`` files are not read.

A motor file is read like a case file (:func:`read_rasp`): a regular file only (a FIFO or a
device is refused before it is opened), at most :data:`MAX_MOTOR_BYTES`, UTF-8 (a
byte-order mark is dropped) or else ISO-8859-1, with no NUL or control bytes. Its errors
give the file, the line and what was expected, never the line's text.
"""

from __future__ import annotations

import codecs
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numba import njit

from slenderflight.case import CaseError
from slenderflight.files import read_regular

#: Largest motor file read [bytes].
MAX_MOTOR_BYTES = 1 << 20


@dataclass(frozen=True)
class MotorFile:
    """What a RASP motor file holds (SI units)."""

    designation: str
    diameter: float  # [m]
    length: float  # [m]
    delays: str
    propellant_mass: float  # [kg]
    total_mass: float  # [kg]
    manufacturer: str
    time: tuple[float, ...]  # [s], from 0
    force: tuple[float, ...]  # [N]

    @property
    def total_impulse(self) -> float:
        """Integral of the linear curve [N s]."""
        t, f = np.array(self.time), np.array(self.force)
        return float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(t)))


def read_rasp(path: str | Path) -> MotorFile:
    """Read a RASP ``.eng`` file; :class:`CaseError` names the file, line and problem.

    The file must be a regular file (a FIFO, a device or a directory is refused before it
    is opened, so nothing waits on it) of at most :data:`MAX_MOTOR_BYTES`. Its text is
    UTF-8 (a byte-order mark is dropped) or else ISO-8859-1, as OpenRocket reads RASP
    files; a NUL or other control byte (a binary file) is refused with its line. No error
    repeats the file's text: it names the line and what was expected (at most the numbers
    read from it).
    """
    name = _printable(path)
    raw = _read_regular(path, name)
    if raw.startswith(codecs.BOM_UTF8):
        raw = raw[len(codecs.BOM_UTF8) :]
    elif raw.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
        raise CaseError(f"motor file {name}: UTF-16 text; save it as UTF-8 or ASCII")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")  # every byte is a character: OpenRocket's RASP charset
    return parse_rasp(text, name)


def _printable(path) -> str:
    """The path as it can be printed in one error line."""
    try:
        name = os.fspath(path)
    except TypeError:
        return repr(path)
    if isinstance(name, bytes):
        name = os.fsdecode(name)
    return name if name.isprintable() else repr(name)


def _read_regular(path, name: str) -> bytes:
    """The bytes of ``path``, a regular file of at most :data:`MAX_MOTOR_BYTES`; anything
    else is refused without reading from it (a FIFO is never opened for a blocking read)."""

    def fail(reason: str) -> CaseError:
        return CaseError(f"cannot read motor file {name}: {reason}")

    note = f"motor files are limited to {MAX_MOTOR_BYTES} bytes"
    return read_regular(path, MAX_MOTOR_BYTES, note, fail)


#: A line break of any convention (the line numbers of the errors count these)
_LINE_BREAK = re.compile(r"\r\n|\r|\n")
#: Control characters no text file holds (tab and the other whitespace are allowed)
_CONTROL = re.compile(r"[\x00-\x08\x0e-\x1f\x7f]")
#: The header's fields, by position (from 1)
_HEADER_FIELDS = "designation diameter[mm] length[mm] delays propellant_mass[kg] total_mass[kg]"


def parse_rasp(text: str, source: str = "<string>") -> MotorFile:
    """Parse the text of a RASP file (see the module docstring). Errors name ``source``,
    the line and what was expected, never the line's text."""

    def fail(line: int | None, why: str) -> CaseError:
        where = f"{source}:{line}" if line is not None else source
        return CaseError(f"motor file {where}: {why}")

    header = None
    points: list[tuple[float, float]] = []
    for number, line in enumerate(_LINE_BREAK.split(text.removeprefix("\ufeff")), start=1):
        control = _CONTROL.search(line)
        if control:
            byte = ord(control.group())
            what = "a NUL byte" if byte == 0 else f"a control character (0x{byte:02x})"
            raise fail(number, f"{what}: not a text file (a RASP .eng file is plain text)")
        body = line.split(";", 1)[0].strip()
        if not body:
            continue
        words = body.split()
        if header is None:
            if len(words) < 7:
                raise fail(
                    number,
                    f"the header must read '{_HEADER_FIELDS} manufacturer' "
                    f"(found {_fields(len(words))})",
                )
            sizes = []
            for k, label in (
                (1, "diameter"),
                (2, "length"),
                (4, "propellant mass"),
                (5, "total mass"),
            ):
                try:
                    value = float(words[k])
                except ValueError:
                    raise fail(
                        number,
                        f"the header's sizes and masses are not numbers: field {k + 1} "
                        f"({label}) of '{_HEADER_FIELDS} manufacturer'",
                    ) from None
                if not (math.isfinite(value) and value > 0.0):
                    raise fail(
                        number,
                        f"the header's sizes and masses must be positive: field {k + 1} "
                        f"({label}) is not",
                    )
                sizes.append(value)
            if sizes[2] > sizes[3]:
                raise fail(
                    number,
                    f"propellant mass {sizes[2]:g} kg exceeds the total mass {sizes[3]:g} kg",
                )
            header = (words[0], *sizes, words[3], " ".join(words[6:]))
            continue
        if len(words) != 2:
            if len(words) >= 7:
                raise fail(number, "a second motor: give a file with one motor")
            raise fail(number, f"expected 'time thrust' (found {_fields(len(words))})")
        try:
            t, f = float(words[0]), float(words[1])
        except ValueError:
            raise fail(number, "time and thrust must be numbers") from None
        if not (math.isfinite(t) and math.isfinite(f)) or t < 0.0 or f < 0.0:
            raise fail(number, "time and thrust must be finite and >= 0")
        if points and t <= points[-1][0]:
            raise fail(number, f"time must increase (got {t:g} s after {points[-1][0]:g} s)")
        points.append((t, f))
    if header is None:
        raise fail(None, "no header line (designation diameter length delays ...)")
    if not points or max(f for _, f in points) <= 0.0:
        raise fail(None, "no thrust points (one 'time thrust' pair per line after the header)")
    if points[0][0] > 0.0:
        points.insert(0, (0.0, 0.0))
    designation, diameter, length, prop, total, delays, maker = header
    return MotorFile(
        designation=designation,
        diameter=diameter / 1000.0,
        length=length / 1000.0,
        delays=delays,
        propellant_mass=prop,
        total_mass=total,
        manufacturer=maker,
        time=tuple(t for t, _ in points),
        force=tuple(f for _, f in points),
    )


def _fields(n: int) -> str:
    return f"{n} field{'s' if n != 1 else ''}"


def running_impulse(time: np.ndarray, force: np.ndarray) -> np.ndarray:
    """``I(t_k) = int_0^t_k F`` at the curve's points (trapezoids: exact for the linear
    curve)."""
    out = np.zeros(time.size)
    if time.size > 1:
        out[1:] = np.cumsum(0.5 * (force[1:] + force[:-1]) * np.diff(time))
    return out


@njit(cache=True, inline="always")
def burn_state(t, table, total_impulse):
    """``(F(t), mu(t), dmu/dt)`` for the curve ``table`` (rows: time, force, running impulse
    at the points) at ``t`` (real): the thrust (the end values held beyond the curve, so the
    last point's thrust at burn-out itself; the flight switches the thrust off there), the
    unburnt fraction ``1 - I(t)/I_total`` (0 from burn-out on) and ``-F(t)/I_total``."""
    n = table.shape[1]
    if n == 1 or t >= table[0, n - 1]:
        f = table[1, n - 1]
        burnt = total_impulse
    elif t <= table[0, 0]:
        f = table[1, 0]
        burnt = 0.0
    else:
        j = 0
        while table[0, j + 1] <= t:
            j += 1
        tau = t - table[0, j]
        slope = (table[1, j + 1] - table[1, j]) / (table[0, j + 1] - table[0, j])
        f = table[1, j] + slope * tau
        burnt = table[2, j] + tau * (table[1, j] + 0.5 * slope * tau)
    if total_impulse > 0.0:
        return f, 1.0 - burnt / total_impulse, -f / total_impulse
    return f, 1.0, 0.0
