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
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numba import njit

from slenderflight.case import CaseError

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
    """Read a RASP ``.eng`` file; :class:`CaseError` names the file, line and problem."""
    name = os.fspath(path)
    try:
        with open(path, "rb") as handle:
            raw = handle.read(MAX_MOTOR_BYTES + 1)
    except OSError as err:
        raise CaseError(f"cannot read motor file {name}: {err.strerror or err}") from None
    if len(raw) > MAX_MOTOR_BYTES:
        raise CaseError(f"cannot read motor file {name}: larger than {MAX_MOTOR_BYTES} bytes")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    return parse_rasp(text, name)


def parse_rasp(text: str, source: str = "<string>") -> MotorFile:
    """Parse the text of a RASP file (see the module docstring)."""

    def fail(line: int | None, why: str) -> CaseError:
        where = f"{source}:{line}" if line is not None else source
        return CaseError(f"motor file {where}: {why}")

    header = None
    points: list[tuple[float, float]] = []
    for number, line in enumerate(text.splitlines(), start=1):
        body = line.split(";", 1)[0].strip()
        if not body:
            continue
        words = body.split()
        if header is None:
            if len(words) < 7:
                raise fail(
                    number,
                    "the header must read 'designation diameter[mm] length[mm] delays "
                    f"propellant_mass[kg] total_mass[kg] manufacturer' (got {body!r})",
                )
            try:
                sizes = [float(w) for w in (words[1], words[2], words[4], words[5])]
            except ValueError:
                raise fail(
                    number, f"the header's sizes and masses are not numbers: {body!r}"
                ) from None
            if not all(math.isfinite(v) and v > 0.0 for v in sizes):
                raise fail(number, f"the header's sizes and masses must be positive: {body!r}")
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
            raise fail(number, f"expected 'time thrust' (got {body!r})")
        try:
            t, f = float(words[0]), float(words[1])
        except ValueError:
            raise fail(number, f"time and thrust must be numbers (got {body!r})") from None
        if not (math.isfinite(t) and math.isfinite(f)) or t < 0.0 or f < 0.0:
            raise fail(number, f"time and thrust must be finite and >= 0 (got {body!r})")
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
