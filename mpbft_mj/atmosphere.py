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

from .params import MAX_ALTITUDE_MSL_M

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
    """A fast ``rho(altitude_m)`` (kg/m^3) sampled from the library on a ``step_m`` grid.

    Args:
        step_m: grid spacing, m; must divide 86 km.
        offset_m: height added to the argument (the site's elevation above MSL), m.

    The returned function interpolates ``rho`` linearly and clamps to the 0-86 km range: plain
    arithmetic, no exponential, so :func:`density_lanes` gives the same bits over arrays at numpy's
    speed. The relative error is below ``dh**2 / 8 * |rho''| / rho = (dh / H)**2 / 8`` for a local
    scale height ``H`` (>= 5.5 km below 86 km): 4e-7 at 10 m (tested against the library).
    It is a plain closure (no attribute look-ups), because the physics calls it at every stage.
    """
    table = _density_grid(float(step_m))
    inv_step = 1.0 / float(step_m)
    offset = float(offset_m)
    last = len(table) - 2
    bottom, top, top_x = table[0], table[last + 1], last + 1.0

    def rho(altitude_m: float) -> float:
        x = (altitude_m + offset) * inv_step
        if not x > 0.0:  # also NaN: the diverged state is then caught by the run loop
            return bottom
        if x >= top_x:  # above the table (also inf, which int() cannot take)
            return top
        i = int(x)
        lo = table[i]
        return lo + (table[i + 1] - lo) * (x - i)

    return rho


def density_lanes(offsets_m: np.ndarray, *, step_m: float = 10.0) -> Callable[[np.ndarray], np.ndarray]:
    """:func:`density_lookup` over an array of vehicles, each with its own site elevation
    ``offsets_m``: the same arithmetic element by element (bit-identical to the scalar lookup)."""
    grid = _density_grid(float(step_m))
    table = np.array(grid)
    last = len(table) - 2
    # rho[i+1] - rho[i], the same subtraction as the scalar lookup's, and 0 past the end, so the
    # clamped ends need no branch: x <= 0 (and NaN, by fmax) gives rho[0], x >= last+1 rho[last+1]
    slope = np.append(table[1:] - table[:-1], 0.0)
    inv_step = 1.0 / float(step_m)
    offsets = np.asarray(offsets_m, dtype=float)
    top = float(last + 1)
    # every site at sea level: h + 0.0 is h (a -0.0 becomes +0.0, which both clamp to rho[0])
    at_sea_level = not offsets.any()

    def rho(altitude_m: np.ndarray) -> np.ndarray:
        x = np.fmin(np.fmax((altitude_m if at_sea_level else altitude_m + offsets) * inv_step, 0.0), top)
        i = x.astype(int)
        return table[i] + slope[i] * (x - i)

    return rho


@functools.lru_cache(maxsize=4)
def _density_grid(step_m: float) -> tuple[float, ...]:
    n = MAX_ALTITUDE_M / step_m
    if step_m <= 0.0 or abs(n - round(n)) > 1e-9:
        raise ValueError(f"step_m = {step_m!r} must be positive and divide {MAX_ALTITUDE_M} m")
    heights = np.linspace(0.0, MAX_ALTITUDE_M, int(round(n)) + 1)
    # A tuple of Python floats: indexing it in the hot path is cheaper than indexing numpy.
    return tuple(float(ATMOSPHERE_1976(float(h)).rho) for h in heights)
