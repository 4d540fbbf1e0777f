"""Landing and launch flights: scoring, report and plots (the pitch-step flight test is in
:mod:`mpbft_mj.flighttest`).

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

from .files import save_figure
from .flighttest import score_trace, software_versions
from .metrics import METRIC_KEYS, StepMetrics, judge
from .trace import Trace


@dataclass(frozen=True)
class VerticalResult:
    """A landing or launch flight, scored."""

    trace: Trace
    passed: bool
    reasons: tuple[str, ...]
    touchdown: dict[str, Any] | None
    checks: dict[str, bool]
    pitch_metrics: StepMetrics | None
    flight: dict[str, Any]

    @property
    def scenario(self):
        return self.trace.scenario

    def plot(self, out_dir: "Path | str | None" = None):
        """The flight's figure (a matplotlib Figure, which a notebook shows); with ``out_dir``,
        also written there as ``flight.png`` (returns its path then)."""
        if out_dir is not None:
            from .files import ensure_folder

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
            pitch = score_trace(s, tr.t_s, tr.theta_rad, tr.u_rad)
            v = judge(pitch, s.thresholds)
            checks = {k: bool(getattr(v, k)) for k in ("rise_time_s", "settling_time_s", "overshoot_pct",
                                                      "steady_state_error_deg", "damping_ratio")}
            reasons += [f"pitch-over: {k} fails its threshold" for k, ok in checks.items() if not ok]
        if tr.altitude_m.max() <= tr.altitude_m[0] + 0.1:
            reasons.append("never lifted off")
        passed = not reasons
        reasons = tuple(reasons)
    return VerticalResult(tr, passed, tuple(reasons), td, checks, pitch, _flight_summary(tr))


def format_vertical(r: VerticalResult, *, fmt: str = "simple") -> str:
    from tabulate import tabulate

    s = r.scenario
    f = r.flight
    lines = [f"{s.mode} flight '{s.name}': {f['duration_flown_s']:g} s flown, altitude {f['altitude_start_m']:.1f} -> "
             f"{f['altitude_end_m']:.2f} m (max {f['altitude_max_m']:.1f} m), thrust {f['thrust_min_n']:.0f}-"
             f"{f['thrust_max_n']:.0f} N, propellant used {f['propellant_used_kg']:.1f} kg "
             f"({f['propellant_left_kg']:.1f} kg left), max |pitch| {f['max_abs_pitch_deg']:.3g} deg", ""]
    if s.mode == "landing":
        lim = s.touchdown
        td = r.touchdown
        if td is not None:
            ok = lambda k: "PASS" if r.checks.get(k) else "FAIL"  # noqa: E731
            rows = [
                ["touchdown time", f"{td['time_s']:.3f} s", "-", ""],
                ["sink rate", f"{abs(td['vertical_speed_m_s']):.3g} m/s", f"<= {lim.max_vertical_speed_m_s:g} m/s", ok("vertical_speed")],
                ["lateral speed of the feet", f"{td['lateral_speed_m_s']:.3g} m/s", f"<= {lim.max_lateral_speed_m_s:g} m/s", ok("lateral_speed")],
                ["tilt", f"{td['tilt_deg']:.3g} deg", f"<= {lim.max_tilt_deg:g} deg", ok("tilt")],
                ["tilt rate", f"{td['tilt_rate_deg_s']:.3g} deg/s", f"<= {lim.max_tilt_rate_deg_s:g} deg/s", ok("tilt_rate")],
                *([["distance from the pad", f"{td['position_error_m']:.3g} m", f"<= {lim.max_position_error_m:g} m",
                    ok("position")]] if "position_error_m" in td else []),
                ["propellant used", f"{td['propellant_used_kg']:.1f} kg", f"<= {s.engine.propellant_kg:g} kg", ok("propellant")],
                ["stays upright", "yes" if r.checks.get("upright") else "no", f"|pitch| < {lim.tip_over_deg:g} deg", ok("upright")],
            ]
            lines.append(tabulate(rows, headers=["touchdown", "value", "limit", "verdict"], tablefmt=fmt))
    elif r.pitch_metrics is not None:
        m = r.pitch_metrics
        def secs(x: float | None) -> str:
            return "never" if x is None else f"{x:.3g} s"

        lines.append(f"pitch-over ({s.command.step_deg:g} deg at {s.command.step_time_s:g} s): rise "
                     f"{secs(m.rise_time_s)}, overshoot {m.overshoot_pct:.3g} %, settling {secs(m.settling_time_s)}, "
                     f"error at the end {m.steady_state_error_deg:.3g} deg")
        if f["lift_off_s"] is not None:
            lines.append(f"lift-off at {f['lift_off_s']:.3f} s")
    lines += ["", "overall: " + ("PASS" if r.passed else "FAIL: " + "; ".join(r.reasons))]
    return ("\n\n" if fmt == "github" else "\n").join(line for line in lines if line or fmt != "github")


def plot_vertical(r: VerticalResult, out_dir: Path) -> dict[str, Path]:
    """Write ``flight.png`` (:func:`vertical_figure`)."""
    path = out_dir / "flight.png"
    save_figure(vertical_figure(r), path, dpi=100)
    return {"flight_plot": path}


def vertical_figure(r: VerticalResult):
    """Altitude, vertical speed, thrust and mass, and pitch against time (a matplotlib Figure)."""
    from .plots import figure

    tr = r.trace
    fig = figure((9, 9))
    axes = fig.subplots(4, 1, sharex=True)
    axes[0].plot(tr.t_s, tr.altitude_m)
    axes[0].set_ylabel("altitude (m)")
    axes[1].plot(tr.t_s, tr.vz_m_s)
    axes[1].set_ylabel("vertical speed (m/s)")
    axes[2].plot(tr.t_s, tr.thrust_n / 1e3, label="thrust (kN)")
    ax_m = axes[2].twinx()
    ax_m.plot(tr.t_s, tr.mass_kg, color="tab:orange", label="mass (kg)")
    axes[2].set_ylabel("thrust (kN)")
    ax_m.set_ylabel("mass (kg)")
    axes[3].plot(tr.t_s, tr.theta_ref_deg, "k--", lw=1, label="command")
    axes[3].plot(tr.t_s, tr.theta_deg, label="pitch")
    axes[3].set_ylabel("pitch (deg)")
    axes[3].set_xlabel("time (s)")
    axes[3].legend(loc="best")
    td = r.touchdown
    for ax in axes:
        ax.grid(alpha=0.3)
        if td is not None:
            ax.axvline(td["time_s"], color="tab:red", ls=":", lw=1)
    fig.suptitle(f"{r.scenario.mode}: " + ("PASS" if r.passed else "FAIL"))
    return fig
