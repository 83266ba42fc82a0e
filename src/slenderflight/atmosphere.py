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

from slenderflight.case import Aerodynamics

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


@njit(cache=True)
def density_at(altitude, table_altitude, table_density, scale_height):  # noqa: D103
    top = table_altitude[-1]
    if altitude > top and scale_height < np.inf:
        return table_density[-1] * math.exp(-(altitude - top) / scale_height)
    return np.interp(altitude, table_altitude, table_density)
