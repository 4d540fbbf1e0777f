"""The flight test's text and files: the report a person reads (pitch step, landing, launch),
``trace.csv``, ``metrics.json`` (complete or not), and the JSON and CSV writers every command uses.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

import numpy as np
from tabulate import tabulate

from .. import files
from ..background import _forked
from ..evaluation.pitch_step import FlightTestResult, cross_coupling_deg
from ..evaluation.results import software_versions
from ..evaluation.vertical import VerticalResult
from ..trace import Trace


def _fmt(x: float | None, unit: str = "", digits: int = 4) -> str:
    if x is None:
        return "never" if unit == " s" else "n/a"
    return f"{x:.{digits}g}{unit}"


def requirements_table(result: FlightTestResult) -> list[list[str]]:
    """Rows: metric, value, linear model, threshold, verdict."""
    m, th, v = result.metrics, result.scenario.thresholds, result.verdict
    lm = result.linear_metrics if result.linear_metrics is not None else _NoLinear()
    ok = lambda b: "n/a (profile)" if b is None else ("PASS" if b else "FAIL")  # noqa: E731
    rows = [
        ["rise time (10-90 %)", _fmt(m.rise_time_s, " s"), _fmt(lm.rise_time_s, " s"), f"< {th.rise_time_s:g} s", ok(v.rise_time_s)],
        [f"settling time ({th.settling_band:.0%})", _fmt(m.settling_time_s, " s"), _fmt(lm.settling_time_s, " s"),
         f"< {th.settling_time_s:g} s", ok(v.settling_time_s)],
        ["overshoot", _fmt(m.overshoot_pct, " %"), _fmt(lm.overshoot_pct, " %"), f"< {th.overshoot_pct:g} %", ok(v.overshoot_pct)],
        ["steady-state error", _fmt(m.steady_state_error_deg, " deg"), _fmt(lm.steady_state_error_deg, " deg"),
         f"< {th.steady_state_error_deg:g} deg", ok(v.steady_state_error_deg)],
        ["damping ratio (from overshoot)", _fmt(m.damping_ratio), _fmt(lm.damping_ratio), f"> {th.damping_ratio_min:g}",
         ok(v.damping_ratio)],
        ["peak time", _fmt(m.peak_time_s, " s"), _fmt(lm.peak_time_s, " s"), "-", "reported"],
        ["natural frequency (from overshoot)", _fmt(m.natural_frequency_rad_s, " rad/s"),
         _fmt(lm.natural_frequency_rad_s, " rad/s"), "-", "reported"],
        ["IAE", _fmt(m.iae_deg_s, " deg s"), _fmt(lm.iae_deg_s, " deg s"), "-", "reported"],
        ["ITAE", _fmt(m.itae_deg_s2, " deg s^2"), _fmt(lm.itae_deg_s2, " deg s^2"), "-", "reported"],
        ["u RMS", _fmt(m.u_rms_rad, " rad"), _fmt(lm.u_rms_rad, " rad"), "-", "reported"],
        ["control moment RMS", _fmt(m.control_moment_rms_nm, " N m"), _fmt(lm.control_moment_rms_nm, " N m"), "-", "reported"],
        ["peak gimbal demand", _fmt(m.peak_actuator_demand_rad, " rad"), _fmt(lm.peak_actuator_demand_rad, " rad"),
         f"<= {result.gimbal_limit_rad:.4g} rad ({result.scenario.controller.gimbal_limit_deg:g} deg)",
         "FLAG: exceeds gimbal limit" if result.verdict.gimbal_ok is False else "ok"],
    ]
    if result.linear_metrics is None:  # no linear model of this controller
        for row in rows:
            row[2] = "n/a"
    if m.reference == "profile":  # a step's metrics do not apply to a profile
        for row in rows:
            if row[4] == "n/a (profile)" or row[0] in ("peak time", "natural frequency (from overshoot)"):
                row[1] = row[2] = "n/a"
        rows[3][0] = "tracking error at the end"
    return rows


class _NoLinear:
    """The linear column of a controller without a linear model: every entry n/a."""

    def __getattr__(self, name: str) -> None:
        return None


def format_report(result: FlightTestResult, *, fmt: str = "simple") -> str:
    """The requirements table, the dominant poles and the cross-check, as text."""
    s = result.scenario
    head = ["metric", "MuJoCo", "linear model", "threshold", "verdict"]
    table = tabulate(requirements_table(result), headers=head, tablefmt=fmt)
    p = result.poles
    if p is None:
        linear_line = "linear model: none for this controller (no poles, no closed-loop cross-check)"
    else:
        linear_line = (f"linear model: dominant pole {p.dominant_pole.real:.4g}{p.dominant_pole.imag:+.4g}j "
                       f"(zeta {p.dominant_damping_ratio:.3g}, wn {p.dominant_natural_frequency_rad_s:.4g} rad/s); "
                       f"least damped zeta {p.least_damped_ratio:.3g}; {'stable' if p.stable else 'UNSTABLE'}")
    c = result.check
    if c.max_abs_error_deg is None and c.sampled_data_max_abs_error_deg is None:
        check_line = f"cross-check: {c.missing}"
    else:
        sym = {"pitch": "theta", "yaw": "psi", "roll": "phi"}[s.command.axis]
        check_line = (f"cross-check: max |{sym}_MuJoCo - {sym}_linear| = "
                      + ("n/a (continuous-time: " + (c.missing or "") + ")" if c.max_abs_error_deg is None else
                         f"{c.max_abs_error_deg:.3g} deg (continuous-time, {c.model})")
                      + f"; {c.sampled_data_max_abs_error_deg:.3g} deg (exact sampled-data model)")
    lines = [
        f"flight test '{s.name}': {result.controller or s.controller.type}, "
        + (f"command profile of {len(s.command.profile)} points ({s.command.interpolation}), " if s.command.profile else
           f"{s.command.step_deg:g} deg {'' if s.command.axis == 'pitch' else s.command.axis + ' '}step at "
           f"t={s.command.step_time_s:g} s, ") + f"{s.sim.duration_s:g} s, "
        f"physics {1.0 / s.sim.physics_dt_s:g} Hz {s.sim.integrator}, control {1.0 / s.sim.control_period_s:g} Hz"
        + (", linearized" if s.sim.linearized else "")
        + (f", 6-DOF ({s.sim.gimbal} gimbal)" if s.sim.dof == 6 else ""),
        "",
        table,
        "",
        f"overall: {'PASS' if result.verdict.overall else 'FAIL'} (metrics relative to the {result.metrics.reference}"
        + (" value" if result.metrics.reference == "final" else "") + ")",
        linear_line,
        check_line
        + (f"; not in the linear model, so part of that gap: {', '.join(result.check.not_modelled)}"
           if result.check.not_modelled else ""),
    ]
    coupling = cross_coupling_deg(result.trace)
    if coupling is not None:
        lines.append(f"{s.command.axis} step, cross-coupling: "
                     + ", ".join(f"max |{k}| {v:.3g} deg" for k, v in coupling.items()))
    return ("\n\n" if fmt == "github" else "\n").join(line for line in lines if line or fmt != "github")


def write_trace_csv(trace: Trace, path: Path) -> None:
    write_csv_table(*trace.csv_table(), path)


#: a trace of at least this many values is written by a process of its own (:func:`start_trace_csv`)
BACKGROUND_CSV_VALUES = 100_000


def start_trace_csv(trace: Trace, path: Path) -> Callable[[], None]:
    """Begin writing ``trace.csv``; returns ``finish()``, which returns once the file is written
    and raises what writing it raised. The float text of a long trace (0.17-0.4 s for a 20 s flight
    at 1 kHz, as fast as the flight itself: 420,000 float reprs) is written by
    a forked process (:func:`_forked`) while the caller draws the plots and finishes the recording;
    if it does not succeed for any reason the file is written here, in ``finish()``. Short traces,
    and systems without a safe fork, are written at once."""
    header, data = trace.csv_table()
    child = _forked(write_csv_table, header, data, path) if data.size >= BACKGROUND_CSV_VALUES else None
    if child is None:
        write_csv_table(header, data, path)
        return lambda: None

    def finish() -> None:
        child.join()
        if child.exitcode != 0:
            write_csv_table(header, data, path)  # whatever went wrong there: here, with its error

    return finish


def write_csv_table(header: list[str], data: np.ndarray, path: Path) -> None:
    """A CSV with a header row; floats written with ``repr`` (round-trip exact); atomically."""
    lines = [",".join(header)]
    lines += [",".join(map(repr, row)) for row in np.asarray(data, dtype=float).tolist()]  # Python floats: fast repr
    files.write_text(path, "\r\n".join(lines) + "\r\n")  # the csv module's dialect, as before


def write_json(obj: dict[str, Any], path: Path) -> None:
    files.write_json(obj, path, default=_json_default)


def _json_default(x: Any) -> Any:
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def incomplete_json(trace: Trace) -> dict[str, Any]:
    """``metrics.json`` content for a run that stopped early: what is known, marked incomplete
    (an external flight computer's link statistics included: they matter most when it stopped)."""
    out = {
        "scenario": trace.scenario.name,
        "complete": False,
        "stop_reason": trace.stop_reason,
        "samples_recorded": len(trace),
        "last_time_s": float(trace.t_s[-1]) if len(trace) else None,
        "parameters": trace.scenario.to_dict(),
        "software": software_versions(),
    }
    if "sil_link" in trace.events:
        out["sil_link"] = trace.events["sil_link"]
    return out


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
