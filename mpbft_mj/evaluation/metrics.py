"""Step-response metrics: one implementation scores the MuJoCo trace and the linear model alike.

Definitions (``reference="command"``, the default): all relative to the commanded step, with onset
``t0`` (the first sample at or after the step time), pre-step command ``r0`` and amplitude ``A``,
target ``r1 = r0 + A``, normalised response ``y = (theta - r0) / A``, over samples ``t >= t0``:

* rise time: from ``y`` first reaching 0.1 to ``y`` first reaching 0.9, both instants linearly
  interpolated between samples; ``None`` when 0.9 is never reached;
* settling time: from ``t0`` until ``|theta - r1| <= band |A|`` holds to the end of the run (the
  exit from the band interpolated between samples); ``None`` when the last sample is outside;
* overshoot: ``max(0, max(y) - 1)``, percent; peak time: time of ``max(y)`` from ``t0``;
* steady-state error: ``|r1 - theta|`` at the last sample, deg;
* IAE ``int |e| dt`` (deg s) and ITAE ``int (t - t0) |e| dt`` (deg s^2) over ``[t0, end]``,
  trapezoidal, ``e = r - theta``;
* RMS of ``u`` (rad) and of the control moment (N m) over ``[t0, end)``: both are held constant
  over each control period, so the RMS is exact for the signal actually applied;
* damping ratio ``zeta = -ln(Mp) / sqrt(pi^2 + ln(Mp)^2)`` and natural frequency
  ``wn = pi / (tp sqrt(1 - zeta^2))`` from overshoot ``Mp`` and peak time ``tp`` (the
  second-order estimate; ``None`` without overshoot, when it says only ``zeta >= 1``).

``reference="final"`` gives MATLAB ``stepinfo`` semantics: rise, settling and overshoot relative
to the change from the response's value at ``t0`` to its final value; the steady-state error
stays relative to the command.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..config import Thresholds

METRIC_KEYS = (
    "rise_time_s", "settling_time_s", "overshoot_pct", "steady_state_error_deg", "peak_time_s",
    "damping_ratio", "natural_frequency_rad_s", "iae_deg_s", "itae_deg_s2", "u_rms_rad",
    "control_moment_rms_nm",
)


@dataclass(frozen=True)
class StepMetrics:
    """The requirements metrics of one step response (units in the names; see module doc)."""

    rise_time_s: float | None
    settling_time_s: float | None
    overshoot_pct: float
    steady_state_error_deg: float
    peak_time_s: float
    damping_ratio: float | None
    natural_frequency_rad_s: float | None
    iae_deg_s: float
    itae_deg_s2: float
    u_rms_rad: float | None
    control_moment_rms_nm: float | None
    peak_actuator_demand_rad: float | None
    reference: str

    def as_dict(self) -> dict[str, float | None | str]:
        return asdict(self)


def _first_crossing(t: np.ndarray, y: np.ndarray, level: float) -> float | None:
    """Interpolated time at which ``y`` first reaches ``level`` from below."""
    above = np.nonzero(y >= level)[0]
    if above.size == 0:
        return None
    i = int(above[0])
    if i == 0 or y[i] == level:
        return float(t[i])
    frac = (level - y[i - 1]) / (y[i] - y[i - 1])
    return float(t[i - 1] + frac * (t[i] - t[i - 1]))


def time_into_band(t: np.ndarray, dev: np.ndarray, band: float) -> float | None:
    """Time at which ``dev`` (>= 0) last drops to ``band`` and stays to the end (interpolated
    between samples); ``t[0]`` if it is never outside, ``None`` if the last sample is outside."""
    outside = np.nonzero(dev > band)[0]
    if outside.size == 0:
        return float(t[0])
    i = int(outside[-1])
    if i == len(t) - 1:
        return None
    frac = (dev[i] - band) / (dev[i] - dev[i + 1])
    return float(t[i] + frac * (t[i + 1] - t[i]))


def _after_step(t_s: np.ndarray, theta_deg: np.ndarray, step_time_s: float, step_deg: float):
    """The samples from the step on: (the index of the first at or after ``step_time_s``, their
    times from it, s, and their pitch, deg); ValueError where there is no step to score."""
    t = np.asarray(t_s, dtype=float)
    y_deg = np.asarray(theta_deg, dtype=float)
    if t.shape != y_deg.shape or t.ndim != 1 or t.size < 3:
        raise ValueError(f"t_s and theta_deg must be 1-D of equal length >= 3, got {t.shape}, {y_deg.shape}")
    if step_deg == 0.0:
        raise ValueError("step_deg must be non-zero to score a step response")
    i0 = int(np.searchsorted(t, step_time_s - 1e-9 * max(1.0, abs(step_time_s))))
    if i0 >= t.size - 2:
        raise ValueError(f"the step at {step_time_s} s leaves fewer than 3 samples to score")
    return i0, t[i0:] - float(t[i0]), y_deg[i0:]


def _second_order_fit(overshoot_pct: float, peak_time_s: float) -> tuple[float | None, float | None]:
    """The damping ratio and natural frequency (rad/s) of the second-order system with this
    overshoot and peak time (None for a response without overshoot)."""
    if not (overshoot_pct > 0.0 and peak_time_s > 0.0):
        return None, None
    ln_mp = math.log(overshoot_pct / 100.0)
    zeta = -ln_mp / math.sqrt(math.pi**2 + ln_mp**2)
    return zeta, math.pi / (peak_time_s * math.sqrt(1.0 - zeta**2))


def step_metrics(
    t_s: np.ndarray,
    theta_deg: np.ndarray,
    *,
    step_time_s: float,
    initial_deg: float,
    step_deg: float,
    u_rad: np.ndarray | None = None,
    moment_n_m: np.ndarray | None = None,
    band: float = 0.02,
    reference: str = "command",
) -> StepMetrics:
    """Score a pitch-step response sampled at ``t_s`` (see the module docstring).

    Args:
        t_s: sample times, s, increasing.
        theta_deg: pitch at those times, deg.
        step_time_s: commanded onset; the first sample at or after it is ``t0``.
        initial_deg, step_deg: command before the step and its amplitude ``A`` (non-zero), deg.
        u_rad, moment_n_m: the held control output and moment at the same samples (optional).
        band: settling band as a fraction of ``|A|``.
        reference: ``"command"`` or ``"final"`` (``stepinfo``).
    """
    i0, tt, yy = _after_step(t_s, theta_deg, step_time_s, step_deg)
    target = initial_deg + step_deg

    if reference == "final":
        base, amp = float(yy[0]), float(yy[-1] - yy[0])
        if amp == 0.0:
            amp = step_deg
    else:
        base, amp = initial_deg, step_deg
    y = (yy - base) / amp
    rise10 = _first_crossing(tt, y, 0.1)
    rise90 = _first_crossing(tt, y, 0.9)
    rise = None if rise10 is None or rise90 is None else rise90 - rise10
    settle = time_into_band(tt, np.abs(y - 1.0), band)
    ipk = int(np.argmax(y))
    overshoot = max(0.0, float(y[ipk]) - 1.0) * 100.0
    peak_time = float(tt[ipk])

    err = np.abs(target - yy)
    iae = float(np.trapezoid(err, tt))
    itae = float(np.trapezoid(tt * err, tt))
    ess = float(abs(target - yy[-1]))

    zeta, wn = _second_order_fit(overshoot, peak_time)
    dt = np.diff(tt)

    def held_rms(x: np.ndarray | None) -> float | None:
        return None if x is None else _held_rms(np.asarray(x, dtype=float)[i0:], dt, tt[-1])

    peak_demand = None if u_rad is None else float(np.max(np.abs(np.asarray(u_rad, dtype=float))))
    return StepMetrics(
        rise_time_s=rise,
        settling_time_s=settle,
        overshoot_pct=overshoot,
        steady_state_error_deg=ess,
        peak_time_s=peak_time,
        damping_ratio=zeta,
        natural_frequency_rad_s=wn,
        iae_deg_s=iae,
        itae_deg_s2=itae,
        u_rms_rad=held_rms(u_rad),
        control_moment_rms_nm=held_rms(moment_n_m),
        peak_actuator_demand_rad=peak_demand,
        reference=reference,
    )


def _held_rms(x: np.ndarray, dt_s: np.ndarray, span_s: float) -> float:
    """RMS over ``span_s`` of a signal held at ``x[i]`` for ``dt_s[i]`` (the last sample starts no
    interval): exact for a control output held over each period."""
    return float(math.sqrt(np.sum(x[:-1] ** 2 * dt_s) / span_s))


def tracking_metrics(t_s: np.ndarray, theta_deg: np.ndarray, reference_deg: np.ndarray, *,
                     u_rad: np.ndarray | None = None, moment_n_m: np.ndarray | None = None) -> StepMetrics:
    """Score the tracking of a command profile (not a step): the error ``e = r - theta`` over the
    whole run gives IAE and ITAE (from t = 0), the steady-state error is ``|e|`` at the last
    sample, and the RMS of ``u`` and of the moment are as for a step. Rise, settling, overshoot,
    peak time and the second-order estimates are not defined for a profile: ``None``, and
    :func:`judge` does not judge them (``reference = "profile"``)."""
    t = np.asarray(t_s, dtype=float)
    y = np.asarray(theta_deg, dtype=float)
    r = np.asarray(reference_deg, dtype=float)
    if t.shape != y.shape or t.shape != r.shape or t.ndim != 1 or t.size < 3:
        raise ValueError(f"t_s, theta_deg and reference_deg must be 1-D of equal length >= 3, got {t.shape}")
    e = np.abs(r - y)
    tt = t - t[0]
    iae = float(np.trapezoid(e, t))
    itae = float(np.trapezoid(tt * e, t))

    dt = np.diff(t)

    def held_rms(x: np.ndarray | None) -> float | None:
        return None if x is None else _held_rms(np.asarray(x, dtype=float), dt, tt[-1])

    return StepMetrics(
        rise_time_s=None, settling_time_s=None, overshoot_pct=None, steady_state_error_deg=float(e[-1]),  # type: ignore[arg-type]
        peak_time_s=None, damping_ratio=None, natural_frequency_rad_s=None,  # type: ignore[arg-type]
        iae_deg_s=iae, itae_deg_s2=itae, u_rms_rad=held_rms(u_rad), control_moment_rms_nm=held_rms(moment_n_m),
        peak_actuator_demand_rad=None if u_rad is None else float(np.max(np.abs(np.asarray(u_rad, dtype=float)))),
        reference="profile",
    )


@dataclass(frozen=True)
class Verdict:
    """Pass/fail of each requirement and overall; ``gimbal_ok`` is reported beside them. A
    requirement that does not apply (a command profile has no rise, settling or overshoot) is
    ``None`` and does not count in ``overall``."""

    rise_time_s: bool | None
    settling_time_s: bool | None
    overshoot_pct: bool | None
    steady_state_error_deg: bool
    damping_ratio: bool | None
    overall: bool
    gimbal_ok: bool | None

    def as_dict(self) -> dict[str, bool | None]:
        return asdict(self)


def judge(m: StepMetrics, thresholds: Thresholds, *, gimbal_limit_rad: float | None = None) -> Verdict:
    """Compare metrics with the thresholds. A metric that is ``None`` (never rose, never settled)
    fails; a damping estimate of ``None`` (no overshoot, so ``zeta >= 1``) passes."""
    if m.reference == "profile":  # tracking a profile: only the final tracking error is a requirement
        ess = m.steady_state_error_deg < thresholds.steady_state_error_deg
        gimbal = None if gimbal_limit_rad is None or m.peak_actuator_demand_rad is None else \
            m.peak_actuator_demand_rad <= gimbal_limit_rad
        return Verdict(None, None, None, ess, None, ess, gimbal)
    rise = m.rise_time_s is not None and m.rise_time_s < thresholds.rise_time_s
    settle = m.settling_time_s is not None and m.settling_time_s < thresholds.settling_time_s
    over = m.overshoot_pct < thresholds.overshoot_pct
    ess = m.steady_state_error_deg < thresholds.steady_state_error_deg
    zeta = m.damping_ratio is None or m.damping_ratio > thresholds.damping_ratio_min
    gimbal = None
    if gimbal_limit_rad is not None and m.peak_actuator_demand_rad is not None:
        gimbal = m.peak_actuator_demand_rad <= gimbal_limit_rad
    return Verdict(rise, settle, over, ess, zeta, all((rise, settle, over, ess, zeta)), gimbal)
