"""The commanded pitch on the control-sample grid: one function for the flight computer and the
linear models (so both see the same reference, sample by sample). No MuJoCo import."""

from __future__ import annotations

import math

import numpy as np

from ..config import PitchCommand


def reference_samples_rad(command: PitchCommand, k: np.ndarray, period_s: float) -> np.ndarray:
    """The commanded pitch (rad) at samples ``k`` (time ``k * period_s``).

    A step changes at the first sample at or after ``step_time_s``; a profile is evaluated at the
    sample times, linearly between its points or held from each to the next (``hold``), and held
    beyond its ends (a point on the grid counts from its own sample: 1e-9 s of slack, as for a
    step's onset and the disturbances)."""
    k = np.asarray(k)
    if not command.profile:
        k_step = int(math.ceil(command.step_time_s / period_s - 1e-9))
        r0 = math.radians(command.initial_deg)
        return np.where(k >= k_step, math.radians(command.initial_deg + command.step_deg), r0)
    t = k * period_s
    ts = np.array([p[0] for p in command.profile])
    deg = np.array([p[1] for p in command.profile])
    if command.interpolation == "hold":
        i = np.clip(np.searchsorted(ts, t + 1e-9, side="right") - 1, 0, len(ts) - 1)
        return np.radians(deg[i])
    return np.radians(np.interp(t, ts, deg))
