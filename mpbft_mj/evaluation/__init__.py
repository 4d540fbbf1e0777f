"""evaluation/: a flight's trace scored, one path for every kind of flight: ``evaluate(trace) ->
Result``.

A pitch step is scored against its requirements and cross-checked against the linear model
(:class:`~.pitch_step.FlightTestResult`); a landing on its touchdown and a launch on its lift-off
and pitch-over (:class:`~.vertical.VerticalResult`); both are :class:`~.results.Result`. Every
pitch response, whoever asks (the flight test, the launch, robustness, Monte Carlo, stress, tune,
replay), is scored by :func:`.scoring.score`, with the gimbal limit always applied; the metrics'
definitions are :mod:`.metrics`.

evaluation may import :mod:`mpbft_mj.config`, :mod:`mpbft_mj.trace`, the linear reference
(:mod:`mpbft_mj.linear`), :mod:`mpbft_mj.gnc` (a law's description) and
:mod:`mpbft_mj.background`; never the physics or the engine (it reads the trace they wrote). A
result draws itself through :mod:`mpbft_mj.sinks` only when asked (``result.plot()``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..errors import ConfigError
from .results import Result

if TYPE_CHECKING:
    from ..trace import Trace

__all__ = ["Result", "evaluate"]


def evaluate(trace: "Trace") -> Result:
    """Score ``trace`` by its scenario's mode: a
    :class:`~.pitch_step.FlightTestResult` (pitch step) or a :class:`~.vertical.VerticalResult`
    (landing, launch)."""
    mode = trace.scenario.mode
    if mode == "pitch-step":
        from .pitch_step import evaluate as evaluate_pitch_step

        if len(trace) < 3:
            raise ConfigError(f"the trace holds {len(trace)} sample(s): too few to score a pitch step")
        return evaluate_pitch_step(trace)
    if mode in ("landing", "launch"):
        from .vertical import evaluate_vertical

        return evaluate_vertical(trace)
    raise ConfigError(f"scenario mode {mode!r}: no evaluation for it (pitch-step, landing, launch)")
