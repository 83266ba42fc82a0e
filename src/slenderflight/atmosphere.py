"""Air density as a table of altitude, built once per case.

* ``atmosphere = "constant"``: the case's ``density`` at every altitude.
* ``atmosphere = "isa"``: the ICAO/ISA 1993 standard atmosphere from the ``ambiance`` package,
  tabulated every 100 m from -1 km to 81 km (the package's range) and interpolated linearly.
  Above 81 km the density is continued exponentially with the scale height of the last
  table interval (about 5.6 km); the aerodynamic loads there are negligible.

The compiled dynamics only read the table (:func:`density_at`), so the atmosphere model is
one replaceable piece.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from slenderflight.case import ISA_SEA_LEVEL_SPEED_OF_SOUND, Aerodynamics

ISA_TOP = 81_000.0
ISA_BOTTOM = -1_000.0


def density_table(aero: Aerodynamics) -> tuple[np.ndarray, np.ndarray, float]:
    """Return ``(altitude [m], density [kg/m^3], scale height above the table [m])``."""
    if aero.atmosphere == "constant":
        return np.array([0.0, 1.0]), np.array([aero.density, aero.density]), math.inf
    from ambiance import Atmosphere

    altitude = np.linspace(ISA_BOTTOM, ISA_TOP, 821)
    density = np.asarray(Atmosphere(altitude).density, dtype=float)
    scale_height = (altitude[-1] - altitude[-2]) / math.log(density[-2] / density[-1])
    return altitude, density, float(scale_height)


def sound_speed_table(aero: Aerodynamics) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(altitude [m], speed of sound [m/s])``: the constant atmosphere's
    ``speed_of_sound`` (ISA sea level if not given), or the ISA's on the density table's
    altitudes (its top value held above it: the ISA is isothermal there, 186.9 K)."""
    if aero.atmosphere == "constant":
        a = ISA_SEA_LEVEL_SPEED_OF_SOUND if aero.speed_of_sound is None else aero.speed_of_sound
        return np.array([0.0, 1.0]), np.array([a, a])
    from ambiance import Atmosphere

    altitude = np.linspace(ISA_BOTTOM, ISA_TOP, 821)
    return altitude, np.asarray(Atmosphere(altitude).speed_of_sound, dtype=float)


@njit(cache=True, inline="always")
def table_at(x, xs, ys, row):
    """Row ``row`` of ``ys`` against the increasing ``xs``, linear between points, the end
    values beyond them, at ``x`` (real or complex: the interval is found from the real
    part, so a complex step differentiates the table's line). One point is a constant.
    (A row index, not a row view: the right-hand side runs without reference counting.)"""
    n = xs.size
    if n == 1 or x.real <= xs[0]:
        return ys[row, 0] + 0.0 * x
    if x.real >= xs[n - 1]:
        return ys[row, n - 1] + 0.0 * x
    j = 0
    while xs[j + 1] <= x.real:
        j += 1
    return ys[row, j] + (ys[row, j + 1] - ys[row, j]) / (xs[j + 1] - xs[j]) * (x - xs[j])


def wind_of(arrays, altitude):
    """The wind towards +X [m/s] of a model's ``arrays`` at ``altitude`` (scalar or array;
    0 without a wind), as :func:`wind_at` (for outputs and messages, in NumPy)."""
    if arrays.wind_on == 0.0:
        return 0.0 * np.asarray(altitude, dtype=float)
    return np.interp(altitude, arrays.wind_altitude, arrays.wind_speed)


@njit(cache=True, inline="always")
def wind_at(altitude, table_altitude, table_speed):
    """Horizontal wind [m/s] at ``altitude`` [m] (real): linear between the table's points,
    the end values beyond them."""
    n = table_altitude.size
    if n == 1 or altitude <= table_altitude[0]:
        return table_speed[0]
    if altitude >= table_altitude[n - 1]:
        return table_speed[n - 1]
    j = 0
    while table_altitude[j + 1] <= altitude:
        j += 1
    x0 = table_altitude[j]
    return table_speed[j] + (table_speed[j + 1] - table_speed[j]) / (table_altitude[j + 1] - x0) * (
        altitude - x0
    )


@njit(cache=True, inline="always")
def density_at(altitude, table_altitude, table_density, scale_height):
    """Density [kg/m^3] at ``altitude`` [m]: the table interpolated linearly (the table's
    end values outside it), or the exponential continuation above an ISA table.

    The same arithmetic as ``np.interp`` (bit-identical results, NaN for a NaN altitude), but
    the interval is found from the table's mean spacing and corrected by a step or two,
    exact for any increasing table; ``np.interp`` in Numba allocated and searched, and cost
    about six times as much. Inlined into the right-hand side.
    """
    n = table_altitude.size
    top = table_altitude[n - 1]
    if altitude > top and scale_height < np.inf:
        return table_density[n - 1] * math.exp(-(altitude - top) / scale_height)
    if altitude != altitude:  # NaN
        return altitude
    bottom = table_altitude[0]
    if n == 1 or altitude < bottom:
        return table_density[0]
    if altitude >= top:
        return table_density[n - 1]
    # table_altitude[j] <= altitude < table_altitude[j + 1], 0 <= j <= n - 2
    j = int((altitude - bottom) * ((n - 1) / (top - bottom)))
    j = min(max(j, 0), n - 2)
    while j > 0 and table_altitude[j] > altitude:
        j -= 1
    while j < n - 2 and table_altitude[j + 1] <= altitude:
        j += 1
    x0 = table_altitude[j]
    y0 = table_density[j]
    if x0 == altitude:
        return y0
    x1 = table_altitude[j + 1]
    y1 = table_density[j + 1]
    slope = (y1 - y0) / (x1 - x0)
    value = slope * (altitude - x0) + y0
    if np.isnan(value):  # as np.interp: try from the other end of the interval
        value = slope * (altitude - x1) + y1
        if np.isnan(value) and y0 == y1:
            value = y0
    return value
