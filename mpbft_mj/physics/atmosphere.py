"""US Standard Atmosphere 1976, from the maintained ``fluids`` library, with a fast lookup.

``fluids.atmosphere.ATMOSPHERE_1976`` takes *geometric* altitude and converts it to geopotential
altitude internally, as the standard requires. One call costs a few microseconds, too slow for the
physics hot path (RK4 asks for the drag four times a step), so :func:`density_grid` samples the
library once on a 10 m grid, which the flight interpolates linearly
(:func:`mpbft_mj.physics.air.density_lookup`; relative error below 4e-7, tested against the
library at random heights). This module is the reference: it imports no physics.
"""

from __future__ import annotations

import functools

import numpy as np
from fluids.atmosphere import ATMOSPHERE_1976

from ..config import MAX_ALTITUDE_MSL_M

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


@functools.lru_cache(maxsize=4)
def density_grid(step_m: float) -> tuple[float, ...]:
    """The library's density (kg/m^3) every ``step_m`` from 0 to 86 km, geometric altitude."""
    n = MAX_ALTITUDE_M / step_m
    if step_m <= 0.0 or abs(n - round(n)) > 1e-9:
        raise ValueError(f"step_m = {step_m!r} must be positive and divide {MAX_ALTITUDE_M} m")
    heights = np.linspace(0.0, MAX_ALTITUDE_M, int(round(n)) + 1)
    # A tuple of Python floats: indexing it in the hot path is cheaper than indexing numpy.
    return tuple(float(ATMOSPHERE_1976(float(h)).rho) for h in heights)
