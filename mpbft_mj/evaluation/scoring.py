"""The one scoring call of a pitch response, for every mode and caller (the flight test, the
launch's pitch-over, robustness, Monte Carlo, stress sweeps, tune, replay): the metrics of
:mod:`.metrics` on the command's reference, judged against the scenario's requirements with the
gimbal limit always applied.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import linear
from ..config import Scenario
from .metrics import StepMetrics, Verdict, judge, step_metrics, tracking_metrics


def score_trace(scenario: Scenario, t_s: np.ndarray, theta_rad: np.ndarray, u_rad: np.ndarray | None) -> StepMetrics:
    """Metrics of a pitch response for ``scenario``'s command (MuJoCo trace or linear model)."""
    c = scenario.command
    u = None if u_rad is None else np.asarray(u_rad)
    if c.profile:  # a command profile: scored by its tracking error
        ref = np.degrees(linear.reference_samples(scenario, t_s))
        return tracking_metrics(t_s, np.degrees(theta_rad), ref, u_rad=u,
                                moment_n_m=None if u is None else u * scenario.vehicle.control_effectiveness_n_m_rad)
    return step_metrics(
        t_s, np.degrees(theta_rad),
        step_time_s=c.step_time_s, initial_deg=c.initial_deg, step_deg=c.step_deg,
        u_rad=u, moment_n_m=None if u is None else u * scenario.vehicle.control_effectiveness_n_m_rad,
        band=scenario.thresholds.settling_band, reference=scenario.thresholds.reference,
    )


@dataclass(frozen=True)
class Score:
    """A pitch response scored: its metrics and their verdict against the requirements."""

    metrics: StepMetrics
    verdict: Verdict


def score(scenario: Scenario, t_s: np.ndarray, theta_rad: np.ndarray, u_rad: np.ndarray | None) -> Score:
    """Score a pitch response (``theta_rad`` at ``t_s``, s; the gimbal command ``u_rad``, rad, or
    None where there is none) for ``scenario``'s command, against its requirements, with the gimbal
    limit (``controller.gimbal_limit_deg``) always applied."""
    metrics = score_trace(scenario, t_s, theta_rad, u_rad)
    limit = math.radians(scenario.controller.gimbal_limit_deg)
    return Score(metrics, judge(metrics, scenario.thresholds, gimbal_limit_rad=limit))
