"""US Standard Atmosphere 1976, from the maintained ``fluids`` library, with a fast lookup.

``fluids.atmosphere.ATMOSPHERE_1976`` takes *geometric* altitude and converts it to geopotential
altitude internally, as the standard requires. One call costs a few microseconds, too slow for the
physics hot path (RK4 asks for the drag four times a step), so :func:`density_lookup` samples the
library once on a 10 m grid and interpolates linearly (relative error below 4e-7, tested against
the library at random heights).
"""

from __future__ import annotations

import functools
from typing import Callable

import numpy as np
from fluids.atmosphere import ATMOSPHERE_1976

from .config import MAX_ALTITUDE_MSL_M

#: Highest geometric altitude of the 1976 standard's lower atmosphere model, m (scenarios are
#: validated against it).
MAX_ALTITUDE_M = MAX_ALTITUDE_MSL_M


def density_kg_m3(altitude_m: float) -> float:
    """Air density at geometric altitude ``altitude_m`` (m above mean sea level), kg/m^3.

    Heights below 0 m are clamped to 0 m and above 86 km to 86 km.
    """
    return float(ATMOSPHERE_1976(min(max(float(altitude_m), 0.0), MAX_ALTITUDE_M)).rho)


def state(altitude_m: float) -> dict[str, float]:
    """Temperature (K), pressure (Pa), density (kg/m^3) and speed of sound (m/s) at a height."""
    atm = ATMOSPHERE_1976(min(max(float(altitude_m), 0.0), MAX_ALTITUDE_M))
    return {
        "temperature_k": float(atm.T),
        "pressure_pa": float(atm.P),
        "density_kg_m3": float(atm.rho),
        "speed_of_sound_m_s": float(atm.v_sonic),
    }


def density_lookup(*, step_m: float = 10.0, offset_m: float = 0.0) -> Callable[[float], float]:
    """``rho(altitude_m)`` (kg/m^3) as the flight has it: the compiled lookup
    (:func:`mpbft_mj.physics.air.density`) on the library's values every ``step_m`` (10 m, the
    table the flight uses), ``offset_m`` (the site's elevation above MSL, m) added to the argument.

    Linear between the grid's points, clamped to the 0-86 km range (NaN gives the bottom). The
    relative error is below ``dh**2 / 8 * |rho''| / rho = (dh / H)**2 / 8`` for a local scale height
    ``H`` (>= 5.5 km below 86 km): 4e-7 at 10 m (tested against the library).
    """
    from .physics import air

    table = np.array(_density_grid(float(step_m)))
    if float(step_m) != air.DENSITY_STEP_M:
        raise ValueError(f"step_m = {step_m!r}: the flight's table has {air.DENSITY_STEP_M:g} m")
    offset = float(offset_m)

    def rho(altitude_m: float) -> float:
        return float(air.density(table, float(altitude_m) + offset))

    return rho


@functools.lru_cache(maxsize=4)
def _density_grid(step_m: float) -> tuple[float, ...]:
    n = MAX_ALTITUDE_M / step_m
    if step_m <= 0.0 or abs(n - round(n)) > 1e-9:
        raise ValueError(f"step_m = {step_m!r} must be positive and divide {MAX_ALTITUDE_M} m")
    heights = np.linspace(0.0, MAX_ALTITUDE_M, int(round(n)) + 1)
    # A tuple of Python floats: indexing it in the hot path is cheaper than indexing numpy.
    return tuple(float(ATMOSPHERE_1976(float(h)).rho) for h in heights)
