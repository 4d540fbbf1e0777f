"""The landing guidance's position loop, linear (python-control): the horizontal position loop of
:mod:`mpbft_mj.gnc.guidance` closed around the attitude loop it commands, on one horizontal axis,
for small offsets (no limit reached).

The guidance inverts the acceleration it asks for into a tilt with the thrust and mass it
measures, so that the flown horizontal acceleration is the commanded one through the attitude
loop: ``a = T(s) a_cmd`` with ``T(s) = theta / theta_ref`` the closed pitch loop
(:func:`mpbft_mj.linear.model.reference_loop_tf`, the paper's plant and PID; the same on yaw), with
the guidance's attitude trim around it (:func:`attitude_tf`). The
guidance law in the linear range, ``a_cmd = (k_v + k_i / s) (k_p (r - x) - s x)``, gives the loop
gain (broken at ``a_cmd``) and the response to a reference ``r``::

    L(s) = (k_v + k_i / s) (s + k_p) T(s) / s^2
    x / r = (k_v + k_i / s) k_p T(s) / s^2 / (1 + L(s))

A start ``x0`` off the pad (at rest, the integral empty) is the same loop's response to ``r`` moving
from ``x0`` to the pad: ``x(t) = x0 (1 - step(t))``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np

from .model import reference_loop_tf


def applies(scenario) -> str | None:
    """None where the position loop has this model (the PID with the ideal torque, the paper's
    attitude loop), else why not."""
    if scenario.controller.type != "pid":
        return (f"controller.type = {scenario.controller.type!r}: the guidance's position loop is modelled around "
                "the built-in PID's attitude loop only")
    if scenario.sim.gimbal != "ideal-torque":
        return (f"simulation.gimbal = {scenario.sim.gimbal!r}: the guidance's position loop is modelled around the "
                "ideal torque's attitude loop (the paper's plant) only")
    return None


def _law(scenario) -> tuple[control.TransferFunction, float]:
    g = scenario.guidance
    s = control.tf("s")
    return (g.velocity_gain_1_s + g.velocity_integral_gain_1_s2 / s), g.position_gain_1_s


def attitude_tf(scenario) -> control.TransferFunction:
    """The flown tilt per commanded tilt: the attitude loop ``T(s)`` with the guidance's attitude
    trim around it (gain ``k``, ``guidance.attitude_trim_gain_1_s``): ``T (s + k) / (s + k T)``."""
    t = reference_loop_tf(scenario)
    k = scenario.guidance.attitude_trim_gain_1_s if scenario.sim.gimbal == "ideal-torque" else 0.0
    if k <= 0.0:
        return t
    s = control.tf("s")
    return control.minreal(t * (s + k) / (s + k * t), verbose=False)


def position_loop_tf(scenario) -> control.TransferFunction:
    """``L(s)``: the position loop's gain, broken at the acceleration command."""
    law, kp = _law(scenario)
    s = control.tf("s")
    return law * (s + kp) * attitude_tf(scenario) / (s * s)


def position_response_tf(scenario) -> control.TransferFunction:
    """``x / r``: the position's response to the position reference."""
    law, kp = _law(scenario)
    s = control.tf("s")
    forward = law * kp * attitude_tf(scenario) / (s * s)
    return control.minreal(forward / (1 + position_loop_tf(scenario)), verbose=False)


@dataclass(frozen=True)
class GuidanceMargins:
    """The position loop's margins (None where the phase or the gain never crosses), its
    closed-loop poles and its response to an offset."""

    gain_margin_db: float | None
    phase_margin_deg: float | None
    gain_crossover_rad_s: float | None
    phase_crossover_rad_s: float | None
    poles: tuple[complex, ...]

    def as_dict(self) -> dict:
        return {"gain_margin_db": self.gain_margin_db, "phase_margin_deg": self.phase_margin_deg,
                "gain_crossover_rad_s": self.gain_crossover_rad_s, "phase_crossover_rad_s": self.phase_crossover_rad_s,
                "closed_loop_poles": [[p.real, p.imag] for p in self.poles],
                "stable": all(p.real < 0 for p in self.poles)}


def margins(scenario) -> GuidanceMargins:
    """The position loop's gain and phase margins (python-control's ``margin``) and poles."""
    gm, pm, wpc, wgc = control.margin(position_loop_tf(scenario))

    def clean(x: float) -> float | None:
        x = float(x)
        return x if math.isfinite(x) else None

    gm_c = clean(gm)
    loop = position_loop_tf(scenario)
    poles = tuple(complex(p) for p in control.feedback(loop, 1).poles())
    return GuidanceMargins(20.0 * math.log10(gm_c) if gm_c and gm_c > 0 else None, clean(pm), clean(wgc), clean(wpc),
                           poles)


def offset_response_m(scenario, x0_m: float, t_s: np.ndarray) -> np.ndarray:
    """The position (m, from the pad) of a start ``x0_m`` off it, at rest, at times ``t_s``."""
    step = control.step_response(position_response_tf(scenario), T=np.asarray(t_s, dtype=float))
    return x0_m * (1.0 - np.asarray(step.outputs, dtype=float).reshape(-1))


def summary(scenario) -> str:
    """``mpbft linear``'s lines for the guidance's position loop."""
    m = margins(scenario)
    g = scenario.guidance
    gm = "infinite (the phase never crosses -180 deg)" if m.gain_margin_db is None else \
        f"{m.gain_margin_db:.3g} dB at {m.phase_crossover_rad_s:.3g} rad/s" + (
            " (a gain-reduction margin: the loop, with three integrators, stays stable down to that gain)"
            if m.gain_margin_db < 0 else "")
    pm = "none (the gain never crosses 1)" if m.phase_margin_deg is None else \
        f"{m.phase_margin_deg:.3g} deg at {m.gain_crossover_rad_s:.3g} rad/s"
    slow = max(m.poles, key=lambda p: p.real)
    return (f"Landing guidance, position loop around the attitude loop (k_p {g.position_gain_1_s:g} 1/s, k_v "
            f"{g.velocity_gain_1_s:g} 1/s, k_i {g.velocity_integral_gain_1_s2:g} 1/s^2; linear.guidance):\n"
            f"  gain margin: {gm}; phase margin: {pm}\n"
            f"  slowest closed-loop pole {slow.real:.4g}{slow.imag:+.4g}j "
            f"({'stable' if all(p.real < 0 for p in m.poles) else 'UNSTABLE'})")
