"""A flight test: fly the scenario, score it, cross-check it against the linear model, report it."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .. import linear
from ..background import _FORK_SAFE, _forked
from ..config import Scenario
from ..trace import Trace
from .metrics import METRIC_KEYS, StepMetrics, Verdict
from .results import Result, software_versions
from .scoring import score, score_trace


@dataclass(frozen=True)
class CrossCheck:
    """How far the MuJoCo pitch trace is from the linear model, on the same sample grid (deg).

    Attributes:
        max_abs_error_deg: against the analytic continuous-time closed loop (Eq. 14).
        sampled_data_max_abs_error_deg: against the exact sampled-data model of this controller's
            difference equations with a zero-order-hold plant (no sample-and-hold difference left;
            what remains is integration error and, unless ``linearized``, the ``sin`` nonlinearity).
        linearized: whether the MuJoCo run used ``theta`` for ``sin(theta)``.
        samples: number of samples compared.
        not_modelled: what the flight had that the linear models leave out (then the gap is that
            effect, not an error): see :func:`linear_model_gaps`.
    """

    max_abs_error_deg: float | None
    sampled_data_max_abs_error_deg: float | None
    linearized: bool
    samples: int
    not_modelled: tuple[str, ...] = ()
    controller: str = "pid"
    #: why a comparison is missing (None when both were made)
    missing: str | None = None
    #: the continuous-time model compared (:func:`continuous_model_name`)
    model: str = "Eq. 14"

    def as_dict(self) -> dict[str, Any]:
        law = "the PID's difference equations" if self.controller == "pid" else "the state-space controller's exact discrete form"
        return {
            "max_abs_error_deg": self.max_abs_error_deg,
            "sampled_data_max_abs_error_deg": self.sampled_data_max_abs_error_deg,
            "linear_model": None if self.max_abs_error_deg is None else f"continuous-time closed loop: {self.model}",
            "sampled_data_model": None if self.sampled_data_max_abs_error_deg is None else
            f"ZOH plant + {law} at the control period",
            "not_compared": self.missing,
            "linearized": self.linearized,
            "samples": self.samples,
            "not_in_linear_model": list(self.not_modelled),
        }


def linear_model_gaps(scenario: Scenario) -> tuple[str, ...]:
    """What of ``scenario`` the linear models leave out. They hold the plant, the PID, the servo's
    linear dynamics (lag or second order) and the disturbance torques; everything else listed
    here makes the MuJoCo trace differ from them by its own effect."""
    gaps = []
    a = scenario.actuator
    if a.enabled:
        for name, on in (("actuator rate limit", a.rate_limit_deg_s > 0), ("actuator position limit", a.position_limit_deg > 0),
                         ("actuator deadband", a.deadband_width_deg > 0), ("actuator hysteresis", a.hysteresis_width_deg > 0),
                         ("actuator bias", a.bias_deg != 0),
                         ("actuator delay (in the sampled-data model, not the continuous one)", a.delay_s > 0),
                         ("actuator failure", a.failure != "none")):
            if on:
                gaps.append(name)
    n = scenario.sensor
    if n.enabled:
        for name, on in (("sensor noise", n.noise_deg > 0 or n.rate_noise_deg_s > 0),
                         ("sensor bias", n.bias_deg != 0 or n.rate_bias_deg_s != 0), ("sensor drift", n.drift_deg_sqrt_s > 0),
                         ("sensor quantisation", n.quantisation_deg > 0), ("sensor lag", n.lag_s > 0),
                         ("sensor delay", n.delay_s > 0), ("sensor sample rate", n.sample_period_s > 0)):
            if on:
                gaps.append(name)
    w = scenario.wind
    if w.enabled:
        for name, on in (("steady wind", w.speed_m_s != 0), ("gust", w.gust_amplitude_m_s != 0),
                         ("turbulence", w.turbulence != "none" and w.turbulence_scale > 0),
                         ("still-air normal-force moment", w.still_air_moment)):
            if on:
                gaps.append(name)
    if scenario.controller.output_limit_rad is not None:
        gaps.append("controller output limit")
    if scenario.sim.dof == 6:
        if scenario.sim.gimbal != "ideal-torque" and scenario.command.axis != "roll":
            gaps.append("gimbal travel (the servo's target is clamped to it) and second-order angle terms")
            if scenario.sim.drag:
                gaps.append("the crossflow drag on the sideways drift (its moment about the nozzle's hinge)")
        if scenario.command.axis == "roll":
            gaps.append("roll torque limit")
    return tuple(gaps)


def continuous_model_name(scenario: Scenario) -> str:
    """The continuous-time linear model a flight's stepped axis is compared with, as reports,
    legends and ``metrics.json`` name it (the PID's Eq. 14 only where it is the PID's loop)."""
    if scenario.sim.dof == 6 and scenario.command.axis == "roll":
        return "the roll loop (roll PID on the roll inertia)"
    if scenario.sim.dof == 6 and scenario.sim.gimbal != "ideal-torque":
        return "the physical gimbal's loop (PID on linear.gimbal_plant)"
    if scenario.controller.type == "statespace":
        return "the state-space law's closed loop on the plant of Eq. 7"
    return "T(s) = Gc Gp / (1 + Gc Gp), Eq. 14"


def stepped_axis(trace: Trace) -> tuple[np.ndarray, np.ndarray | None]:
    """The angle (rad) of the axis the command steps, and its gimbal command (rad; None for the
    roll axis, whose command is a torque): pitch, or for the 6-DOF vehicle yaw or roll."""
    axis = trace.scenario.command.axis
    if axis == "yaw":
        return trace.psi_rad, trace.u_yaw_rad
    if axis == "roll":
        return trace.phi_rad, None
    return trace.theta_rad, trace.u_rad


#: responses computed ahead (:func:`start_linear_responses`), each taken once: ``(scenario, sampled_data) -> response``
_AHEAD: dict[tuple[Scenario, bool], linear.LinearResponse] = {}
#: closed-loop poles computed ahead, taken once: ``scenario -> summary``
_POLES_AHEAD: dict[Scenario, linear.PoleSummary] = {}


def _axis_response(s: Scenario, *, sampled_data: bool, t_s: np.ndarray | None) -> linear.LinearResponse:
    """The linear model of the stepped axis: the pitch loop (also the 6-DOF yaw loop with the ideal
    torque: the same plant and gains; from rest, the pitch-axis disturbances and initial state
    left out), or the roll loop, on the samples ``t_s`` (None: the scenario's whole grid)."""
    ahead = _AHEAD.pop((s, sampled_data), None) if _AHEAD else None  # (used once)
    if ahead is not None and np.array_equal(ahead.t_s, t_s):
        return ahead
    axis = s.command.axis
    if axis == "roll":
        return linear.roll_response(s, sampled_data=sampled_data, t_s=t_s)
    if axis == "yaw":
        s = s.replace(disturbances=()).with_values({"initial.pitch_deg": 0.0, "initial.pitch_rate_deg_s": 0.0})
    if s.sim.dof == 6 and s.sim.gimbal != "ideal-torque":  # the physical gimbal's own plant
        return linear.gimbal_response(s, sampled_data=sampled_data, t_s=t_s)
    return linear.response(s, sampled_data=sampled_data, t_s=t_s)


def cross_coupling_deg(trace: Trace) -> dict[str, float] | None:
    """6-DOF: the largest excursion of each axis the command does not step, deg (None for planar)."""
    if trace.scenario.sim.dof != 6:
        return None
    axes = {"pitch": trace.theta_rad, "yaw": trace.psi_rad, "roll": trace.phi_rad}
    return {k: float(np.max(np.abs(np.degrees(v)))) if len(v) else 0.0 for k, v in axes.items()
            if k != trace.scenario.command.axis}


def start_linear_responses(scenario: Scenario) -> Callable[[], None]:
    """Have the cross-check's linear reference of ``scenario`` (its responses on the whole sample
    grid and its poles) ready when the flight is scored: kept from an earlier run
    (:mod:`mpbft_mj.linear.cache`: then python-control is not even imported), or computed in a
    forked process (:func:`_forked`, where python-control is imported) while the caller flies it on
    the other core, and kept for the next run. Returns ``done()``, which waits for them and keeps
    them for :func:`cross_check` and :func:`evaluate` (each taken once; the same functions in a copy
    of this process: the same bits). Where they do not come (no linear loop, no fork, the child
    failed), the scoring computes them itself, as always."""
    _AHEAD.clear()
    _POLES_AHEAD.clear()
    if not linear.has_linear_loop(scenario):
        return lambda: None
    from ..linear import cache

    kept = cache.load(scenario)
    if kept is not None:
        _take(scenario, kept)
        return lambda: None
    if not _FORK_SAFE:
        return lambda: None
    import multiprocessing

    receive, send = multiprocessing.get_context("fork").Pipe(duplex=False)
    child = _forked(_send_reference, scenario, send)
    send.close()
    if child is None:
        receive.close()
        return lambda: None

    def done() -> None:
        got = None
        try:
            got = receive.recv() if receive.poll(60.0) else None
        except (EOFError, OSError):  # the child failed
            got = None
        finally:
            receive.close()
            # A child that answered exits by itself: not waited for here (its exit, the teardown of a
            # copy of this process, takes a few ms); multiprocessing reaps it at the next fork or at
            # exit. One that did not answer is waited for, then stopped.
            if got is None:
                child.join(5.0)
                if child.is_alive():  # pragma: no cover - a child that never answered
                    child.kill()
        if got is not None:
            _take(scenario, got)

    return done


def linear_reference(scenario: Scenario) -> Any:
    """The scenario's linear reference on its whole grid (:class:`mpbft_mj.linear.cache.Reference`),
    computed here with python-control."""
    from ..linear.cache import Reference

    sampled = _axis_response(scenario, sampled_data=True, t_s=None)
    continuous = _axis_response(scenario, sampled_data=False, t_s=None) if linear.has_continuous_loop(scenario) else None
    return Reference(sampled, continuous, linear.pole_summary(linear.closed_loop_poles(scenario)))


def _take(scenario: Scenario, ref: Any) -> None:
    _AHEAD[(scenario, True)] = ref.sampled
    if ref.continuous is not None:
        _AHEAD[(scenario, False)] = ref.continuous
    _POLES_AHEAD[scenario] = ref.poles


def _send_reference(scenario: Scenario, send: Any) -> None:
    from ..linear import cache

    ref = linear_reference(scenario)
    cache.store(scenario, ref)  # the next run of this scenario needs no python-control
    send.send(ref)


def cross_check(trace: Trace) -> tuple[CrossCheck, linear.LinearResponse | None]:
    """Compare a trace with both linear models of the loop; returns the check and the reference
    response (the continuous loop's, or the sampled-data one's where no continuous loop is
    defined; None for a controller without a linear model: a user's Python class)."""
    s = trace.scenario
    kind = s.controller.type
    angle, _ = stepped_axis(trace)
    if not linear.has_linear_loop(s):
        why = (f"controller.type = {kind!r}: a nonlinear or external controller has no linear closed-loop model, "
               "so there is no closed-loop cross-check")
        if s.sim.dof == 6 and s.sim.gimbal != "ideal-torque" and kind in ("pid", "statespace"):
            why = (f"simulation.gimbal = {s.sim.gimbal!r}: the physical gimbal's linear model (linear.gimbal_plant) "
                   "takes the PID and the steps and pulses of a disturbance, not this controller or a ramp, so "
                   "there is no closed-loop cross-check")
        return CrossCheck(None, None, s.sim.linearized, len(trace), linear_model_gaps(s), kind, why,
                          continuous_model_name(s)), None
    disc = _axis_response(s, sampled_data=True, t_s=trace.t_s)
    err_d = float(np.max(np.abs(np.degrees(angle - disc.theta_rad))))
    if not linear.has_continuous_loop(s):
        why = "the controller is given in discrete time: no continuous-time loop to compare with"
        return CrossCheck(None, err_d, s.sim.linearized, len(trace), linear_model_gaps(s), kind, why,
                          continuous_model_name(s)), disc
    cont = _axis_response(s, sampled_data=False, t_s=trace.t_s)
    err_c = float(np.max(np.abs(np.degrees(angle - cont.theta_rad))))
    return CrossCheck(err_c, err_d, s.sim.linearized, len(trace), linear_model_gaps(s), kind,
                      model=continuous_model_name(s)), cont


@dataclass(frozen=True)
class FlightTestResult(Result):
    """A pitch step scored: its metrics and verdict, the linear model's, the closed-loop poles and
    the cross-check."""

    trace: Trace
    metrics: StepMetrics
    verdict: Verdict
    linear_metrics: StepMetrics | None
    poles: linear.PoleSummary | None
    check: CrossCheck
    linear_response: linear.LinearResponse | None
    #: the attitude law that flew, one line (mpbft_mj.gnc.controllers.describe)
    controller: str = ""

    @property
    def passed(self) -> bool:  # type: ignore[override]
        return bool(self.verdict.overall)

    @property
    def gimbal_limit_rad(self) -> float:
        return math.radians(self.scenario.controller.gimbal_limit_deg)

    def plot(self, out_dir: "Path | str | None" = None):
        """The pitch response (a matplotlib Figure: pitch, command, linear model, settling band),
        which a notebook shows; with ``out_dir``, both figures are written there as
        ``pitch.png`` and ``error_control.png`` (returns their paths then)."""
        from ..sinks.plots import flight_figures, plot_flight

        if out_dir is not None:
            from ..files import ensure_folder

            return plot_flight(self, ensure_folder(out_dir))
        return flight_figures(self)["pitch_plot"]

    def to_json(self) -> dict[str, Any]:
        s = self.scenario
        th = s.thresholds
        out: dict[str, Any] = {"scenario": s.name, "complete": self.trace.complete, "stop_reason": self.trace.stop_reason}
        m = self.metrics.as_dict()
        out.update({k: m[k] for k in METRIC_KEYS})
        out["metric_reference"] = self.metrics.reference
        out["peak_actuator_demand_rad"] = self.metrics.peak_actuator_demand_rad
        out["gimbal_limit_rad"] = self.gimbal_limit_rad
        out["gimbal_limit_exceeded"] = self.verdict.gimbal_ok is False
        out["thresholds"] = {
            "rise_time_s": {"max": th.rise_time_s},
            "settling_time_s": {"max": th.settling_time_s, "band": th.settling_band},
            "overshoot_pct": {"max": th.overshoot_pct},
            "steady_state_error_deg": {"max": th.steady_state_error_deg},
            "damping_ratio": {"min": th.damping_ratio_min},
        }
        v = self.verdict.as_dict()
        out["passed"] = {k: v[k] for k in ("rise_time_s", "settling_time_s", "overshoot_pct",
                                            "steady_state_error_deg", "damping_ratio", "overall")}
        out["controller"] = {"type": s.controller.type, "description": self.controller}
        if "sil_link" in self.trace.events:
            out["sil_link"] = self.trace.events["sil_link"]
        if self.linear_metrics is None or self.poles is None:
            out["linear_model"] = None
        else:
            lm = self.linear_metrics.as_dict()
            out["linear_model"] = {
                "metrics": {k: lm[k] for k in METRIC_KEYS},
                "dominant_pole": _complex(self.poles.dominant_pole),
                "dominant_damping_ratio": self.poles.dominant_damping_ratio,
                "dominant_natural_frequency_rad_s": self.poles.dominant_natural_frequency_rad_s,
                "least_damped_ratio": self.poles.least_damped_ratio,
                "poles": [_complex(p) for p in self.poles.poles],
                "stable": self.poles.stable,
            }
        out["cross_check"] = self.check.as_dict()
        coupling = cross_coupling_deg(self.trace)
        if coupling is not None:  # 6-DOF: the stepped axis and how far the others moved
            out["axis"] = s.command.axis
            out["cross_coupling_deg"] = coupling
        out["parameters"] = s.to_dict()
        out["wall_time_s"] = self.trace.wall_time_s
        out["software"] = software_versions()
        return out


def _complex(z: complex) -> list[float]:
    return [float(z.real), float(z.imag)]


def evaluate(trace: Trace) -> FlightTestResult:
    """Score a (complete) trace and cross-check it against the linear model."""
    s = trace.scenario
    angle, u = stepped_axis(trace)
    scored = score(s, trace.t_s, angle, u)
    metrics, verdict = scored.metrics, scored.verdict
    check, ref = cross_check(trace)
    lin_metrics = None if ref is None else score_trace(s, ref.t_s, ref.theta_rad, None if u is None else ref.u_rad)
    poles = None
    if linear.has_linear_loop(s):
        poles = _POLES_AHEAD.pop(s, None) or linear.pole_summary(linear.closed_loop_poles(s))
    return FlightTestResult(trace, metrics, verdict, lin_metrics, poles, check, ref, controller_description(trace))


def controller_description(trace: Trace) -> str:
    """The attitude law that flew the trace, one line (a Python class's own ``describe()`` too,
    when the flight recorded it)."""
    from ..gnc.controllers import describe

    return trace.events.get("controller") or describe(trace.scenario.controller)


# --------------------------------------------------------------------------------------------
# presentation


