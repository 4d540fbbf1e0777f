"""One evaluation path: ``evaluate(trace) -> result`` for every kind of flight.

A pitch step is scored against its requirements and cross-checked against the linear model
(:class:`~mpbft_mj.flighttest.FlightTestResult`); a landing on its touchdown and a launch on its
lift-off and pitch-over (:class:`~mpbft_mj.vertical.VerticalResult`). Every caller (the flight test,
robustness, Monte Carlo, stress, tune, replay, notebooks) asks this function, so a landing trace
always gets landing results.
"""

from __future__ import annotations

from typing import Any

from .errors import ConfigError


def evaluate(trace: Any) -> Any:
    """Score ``trace`` by its scenario's mode: a FlightTestResult (pitch step) or a VerticalResult
    (landing, launch); both have ``to_json()``, ``passed`` and ``scenario``."""
    mode = trace.scenario.mode
    if mode == "pitch-step":
        from .flighttest import evaluate as evaluate_pitch_step

        if len(trace) < 3:
            raise ConfigError(f"the trace holds {len(trace)} sample(s): too few to score a pitch step")
        return evaluate_pitch_step(trace)
    if mode in ("landing", "launch"):
        from .vertical import evaluate_vertical

        return evaluate_vertical(trace)
    raise ConfigError(f"scenario mode {mode!r}: no evaluation for it (pitch-step, landing, launch)")
