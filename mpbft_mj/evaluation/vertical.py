"""Landing and launch flights: scoring (their report is :func:`mpbft_mj.sinks.report.format_vertical`,
their figure :func:`mpbft_mj.sinks.plots.vertical_figure`; the pitch step is in
:mod:`mpbft_mj.evaluation.pitch_step`).

With the throttle moving, the thrust-dependent pitch terms vary in time, so there is no linear
time-invariant model to cross-check the whole flight against; these flights are scored on what they
are for. Landing: the touchdown (first contact of the vehicle with the ground, from MuJoCo's contact
data), against :class:`~mpbft_mj.config.TouchdownLimits`. Launch: lift-off, climb, and the
pitch-over scored as a pitch step with the same metrics code as the flight test.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..trace import Trace
from .metrics import METRIC_KEYS, StepMetrics
from .results import Result, software_versions
from .scoring import score


@dataclass(frozen=True)
class VerticalResult(Result):
    """A landing or launch flight, scored (``passed``: every check of :attr:`checks` held)."""

    trace: Trace
    passed: bool
    reasons: tuple[str, ...]
    touchdown: dict[str, Any] | None
    checks: dict[str, bool]
    pitch_metrics: StepMetrics | None
    flight: dict[str, Any]

    def plot(self, out_dir: "Path | str | None" = None):
        """The flight's figure (a matplotlib Figure, which a notebook shows); with ``out_dir``,
        also written there as ``flight.png`` (returns its path then)."""
        from ..sinks.plots import plot_vertical, vertical_figure  # matplotlib: only when drawn

        if out_dir is not None:
            from ..files import ensure_folder

            return plot_vertical(self, ensure_folder(out_dir))["flight_plot"]
        return vertical_figure(self)

    def to_json(self) -> dict[str, Any]:
        s = self.scenario
        out: dict[str, Any] = {
            "scenario": s.name, "mode": s.mode, "complete": self.trace.complete, "stop_reason": self.trace.stop_reason,
            "passed": {"overall": self.passed, **self.checks}, "reasons": list(self.reasons),
            "touchdown": self.touchdown, "touchdown_limits": s.to_dict()["touchdown"] if s.mode == "landing" else None,
            "flight": self.flight, "events": self.trace.events,
            "cross_check": {"max_abs_error_deg": None,
                            "note": "the throttle varies the thrust-dependent pitch terms: no time-invariant linear model"},
        }
        if self.pitch_metrics is not None:
            m = self.pitch_metrics.as_dict()
            out["pitch_over"] = {k: m[k] for k in METRIC_KEYS}
        out["parameters"] = s.to_dict()
        out["software"] = software_versions()
        return out


def _flight_summary(tr: Trace) -> dict[str, Any]:
    s = tr.scenario
    lift = np.nonzero(tr.altitude_m > tr.altitude_m[0] + 0.1)[0]
    return {
        "duration_flown_s": float(tr.t_s[-1]),
        "altitude_start_m": float(tr.altitude_m[0]), "altitude_end_m": float(tr.altitude_m[-1]),
        "altitude_max_m": float(tr.altitude_m.max()),
        "vertical_speed_end_m_s": float(tr.vz_m_s[-1]),
        "max_abs_pitch_deg": float(np.degrees(np.max(np.abs(tr.theta_rad)))),
        "pitch_end_deg": float(np.degrees(tr.theta_rad[-1])),
        "thrust_min_n": float(tr.thrust_n.min()), "thrust_max_n": float(tr.thrust_n.max()),
        "propellant_used_kg": float(s.vehicle.mass_kg - tr.mass_kg[-1]),
        "propellant_left_kg": float(tr.mass_kg[-1] - (s.vehicle.mass_kg - s.engine.propellant_kg)),
        "lift_off_s": float(tr.t_s[lift[0]]) if s.mode == "launch" and lift.size else None,
        "peak_gimbal_demand_rad": float(np.max(np.abs(tr.u_rad))),
    }


def score_landing(tr: Trace) -> tuple[bool, tuple[str, ...], dict[str, Any] | None, dict[str, bool]]:
    """Pass/fail of a landing, with the reasons it failed."""
    s = tr.scenario
    lim = s.touchdown
    ev = tr.events
    td = ev.get("touchdown")
    reasons = []
    checks: dict[str, bool] = {}
    if not tr.complete:
        reasons.append(f"the flight stopped: {tr.stop_reason}")
    if td is None:
        reasons.append(f"never reached the ground within the run ({tr.t_s[-1]:g} s, {tr.altitude_m[-1]:.1f} m up)")
    else:
        checks = {
            "vertical_speed": abs(td["vertical_speed_m_s"]) <= lim.max_vertical_speed_m_s,
            "lateral_speed": td["lateral_speed_m_s"] <= lim.max_lateral_speed_m_s,
            "tilt": abs(td["tilt_deg"]) <= lim.max_tilt_deg,
            "tilt_rate": abs(td["tilt_rate_deg_s"]) <= lim.max_tilt_rate_deg_s,
        }
        if "position_error_m" in td:  # a 6-DOF vehicle: where it came down
            checks["position"] = td["position_error_m"] <= lim.max_position_error_m
        if not checks["vertical_speed"]:
            reasons.append(f"hit too hard: {abs(td['vertical_speed_m_s']):.3g} m/s > {lim.max_vertical_speed_m_s:g} m/s")
        if not checks["lateral_speed"]:
            reasons.append(f"feet sliding at {td['lateral_speed_m_s']:.3g} m/s > {lim.max_lateral_speed_m_s:g} m/s")
        if not checks["tilt"]:
            reasons.append(f"tilted {td['tilt_deg']:.3g} deg at contact (limit {lim.max_tilt_deg:g} deg)")
        if not checks["tilt_rate"]:
            reasons.append(f"tilting at {td['tilt_rate_deg_s']:.3g} deg/s at contact (limit {lim.max_tilt_rate_deg_s:g})")
        if not checks.get("position", True):
            reasons.append(f"came down {td['position_error_m']:.3g} m from the pad (limit {lim.max_position_error_m:g} m)")
    if "tipped_over_s" in ev:
        checks["upright"] = False
        reasons.append(f"tipped over at t={ev['tipped_over_s']:.2f} s (|pitch| > {lim.tip_over_deg:g} deg)")
    elif td is not None:
        checks["upright"] = True
    if "propellant_exhausted_s" in ev and (td is None or ev["propellant_exhausted_s"] < td["time_s"]):
        checks["propellant"] = False
        reasons.append(f"ran out of propellant at t={ev['propellant_exhausted_s']:.2f} s, before touchdown")
    else:
        checks["propellant"] = True
    return (not reasons), tuple(reasons), td, checks


def evaluate_vertical(tr: Trace) -> VerticalResult:
    s = tr.scenario
    pitch = None
    if s.mode == "landing":
        passed, reasons, td, checks = score_landing(tr)
    else:
        td, reasons, checks = None, [], {}
        if not tr.complete:
            reasons.append(f"the flight stopped: {tr.stop_reason}")
        if s.command.step_deg != 0.0 and len(tr) > 3 and tr.t_s[-1] > s.command.step_time_s:
            scored = score(s, tr.t_s, tr.theta_rad, tr.u_rad)
            pitch, v = scored.metrics, scored.verdict
            checks = {k: bool(getattr(v, k)) for k in ("rise_time_s", "settling_time_s", "overshoot_pct",
                                                      "steady_state_error_deg", "damping_ratio")}
            checks["gimbal_limit"] = v.gimbal_ok is not False
            reasons += [f"pitch-over: {k} fails its threshold" for k, ok in checks.items() if not ok and k != "gimbal_limit"]
            if not checks["gimbal_limit"]:
                reasons.append(f"pitch-over: the gimbal command reached {pitch.peak_actuator_demand_rad:.3g} rad, beyond "
                               f"the gimbal limit of {s.controller.gimbal_limit_deg:g} deg")
        if tr.altitude_m.max() <= tr.altitude_m[0] + 0.1:
            reasons.append("never lifted off")
        passed = not reasons
        reasons = tuple(reasons)
    return VerticalResult(tr, passed, tuple(reasons), td, checks, pitch, _flight_summary(tr))


