"""One batch of a campaign, flown: its samples drawn from their own seeds, flown side by side
(:func:`mpbft_mj.engine.fly_many`), each flight scored into one row of the results table. This
is what a worker process or a Dask worker runs.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Mapping, Sequence
import numpy as np
from ..errors import LinkError, MpbftError
from ..evaluation.metrics import METRIC_KEYS
from ..config import Scenario
from .campaign import Campaign, campaign_from_json
from .folder import envelope_stride


def _row(campaign: Campaign, i: int, values: Mapping[str, float]) -> dict[str, Any]:
    row: dict[str, Any] = {"sample": i}
    row.update({f"in:{k}": float(v) for k, v in values.items()})
    return row


def _score(row: dict[str, Any], scenario: Scenario, t_s: np.ndarray, theta: np.ndarray, u: np.ndarray) -> None:
    from .. import linear
    from ..evaluation.scoring import score

    scored = score(scenario, t_s, theta, u)
    m, v = scored.metrics, scored.verdict
    for key in METRIC_KEYS:
        row[key] = getattr(m, key)
    row["peak_actuator_demand_rad"] = m.peak_actuator_demand_rad
    for key in ("rise_time_s", "settling_time_s", "overshoot_pct", "steady_state_error_deg", "damping_ratio"):
        row[f"pass:{key}"] = getattr(v, key)
    row["passed"] = v.overall
    if not linear.has_linear_loop(scenario):  # a user's Python controller: no linear model
        row["linear_stable"], row["linear_slowest_pole_real"] = None, None
        return
    poles = linear.closed_loop_poles(scenario)  # the servo too, when the actuator has one
    row["linear_stable"] = bool(np.all(poles.real < 0))
    row["linear_slowest_pole_real"] = float(np.max(poles.real))


def _score_vertical(row: dict[str, Any], trace) -> None:
    """Landing/launch samples: the touchdown (or pitch-over) scores of :mod:`mpbft_mj.evaluation.vertical`."""
    from ..evaluation import evaluate

    r = evaluate(trace)
    td = r.touchdown or {}
    row["td_vertical_speed_m_s"] = td.get("vertical_speed_m_s")
    row["td_lateral_speed_m_s"] = td.get("lateral_speed_m_s")
    row["td_tilt_deg"] = td.get("tilt_deg")
    row["td_tilt_rate_deg_s"] = td.get("tilt_rate_deg_s")
    row["td_sink_rate_m_s"] = -td["vertical_speed_m_s"] if td else None
    six = trace.scenario.sim.dof == 6
    if six:  # where it came down
        row["td_position_error_m"] = td.get("position_error_m")
        row["td_x_m"], row["td_y_m"] = td.get("x_m"), td.get("y_m")
    row["propellant_used_kg"] = r.flight["propellant_used_kg"]
    row["outcome"] = "; ".join(r.reasons) if r.reasons else "ok"
    if trace.scenario.mode == "landing":
        from .landing_report import criterion_passes

        row.update({f"pass:{c}": ok for c, ok in criterion_passes(r, six).items()})
    if r.pitch_metrics is not None:
        for key in METRIC_KEYS:
            row[key] = getattr(r.pitch_metrics, key)
    row["passed"] = r.passed


#: what the scoring of a sample reads (the engine records only these in a campaign: a batch of 250
#: full 20 s traces would hold 800 MB)
SCORED_CHANNELS = ("t_s", "theta_rad", "theta_ref_rad", "u_rad", "altitude_m", "vz_m_s", "thrust_n", "mass_kg")


PITCH_STEP_CHANNELS = ("t_s", "theta_rad", "u_rad")


#: a 6-DOF vehicle's step may be on its yaw or roll axis (mpbft_mj.evaluation.pitch_step.stepped_axis)
SIX_DOF_STEP_CHANNELS = PITCH_STEP_CHANNELS + ("psi_rad", "u_yaw_rad", "phi_rad")


def _failed(row: dict[str, Any], status: str, error: str) -> dict[str, Any]:
    row["status"], row["error"] = status, error
    row["passed"] = False
    return row


def _claim_address(queue) -> None:
    """Worker-process initializer: take one flight computer's address off the queue."""
    from . import workers

    workers.SIL_ADDRESS[0] = queue.get()


class _Report:
    """Where a batch reports its progress: ``target(batch, vehicle_samples)`` in this process, or
    ``target.put((batch, vehicle_samples))`` on a queue from a worker process (picklable)."""

    def __init__(self, target: Any, batch: int) -> None:
        self.target, self.batch = target, batch

    def __call__(self, vehicle_samples: int) -> None:
        if callable(self.target):
            self.target(self.batch, vehicle_samples)
        else:
            self.target.put((self.batch, vehicle_samples))


def run_batch(campaign_json: dict[str, Any], indices: Sequence[int], seeds: Sequence[np.random.SeedSequence],
              progress: Callable[[int], None] | None = None,
              emit: Callable[[dict[str, Any]], None] | None = None, stop: Any = None) -> list[dict[str, Any]]:
    """Fly samples ``indices`` (their seeds given) and return one row each. Never raises for a
    sample: invalid inputs, divergence and exceptions become rows with a status and an error;
    only a silent external flight computer (:class:`~mpbft_mj.errors.LinkError`) stops the batch,
    since every later sample would wait for the same link. ``progress(n)`` is told of every ``n``
    vehicle-samples flown (:func:`mpbft_mj.engine.fly_many`); it changes nothing in the rows.
    ``emit(row)`` is given each sample's row as soon as it is final (an invalid sample's at once,
    a flown one's when its vehicle's run ends, while the rest of the batch may still fly), so a
    campaign that is interrupted keeps every sample that finished; a row emitted again (its batch
    flown again one vehicle at a time) replaces the earlier one. A pitch-step row also carries
    ``_theta_deg``, its pitch history decimated for the envelope plot (keys starting with ``_``
    are not table columns). ``stop`` (a ``threading.Event``): set by another thread to end the
    batch at its next chunk (:class:`~mpbft_mj.errors.Stopped`)."""
    from ..engine import batch_key, fly_many

    campaign = campaign_from_json(campaign_json)
    rows: dict[int, dict[str, Any]] = {}
    inputs: dict[int, dict[str, Any]] = {}  # each sample's row before it is flown: its inputs
    flyable: list[tuple[int, Scenario]] = []
    from .workers import SIL_ADDRESS

    address = SIL_ADDRESS[0] if campaign.base.controller.type == "external" else None
    for i, seed in zip(indices, seeds):
        values = campaign.sample_values(i, seed)
        inputs[i] = _row(campaign, i, values)
        row = rows[i] = dict(inputs[i])
        try:
            scenario = campaign.sample_scenario(i, seed)[1]
            if address is not None:  # this worker's own flight computer
                scenario = scenario.replace(controller=dataclasses.replace(scenario.controller, sil_address=address))
            flyable.append((i, scenario))
        except MpbftError as exc:
            _failed(row, "invalid", str(exc))
            if emit is not None:
                emit(row)
    # every sample flies in the one engine, those sharing the simulation options side by side in
    # one model (a vehicle's trace does not depend on its batch: tests/test_engine.py)
    flyable.sort(key=lambda item: (repr(batch_key(item[1])), item[0]))

    def finished(j: int, tr: Any) -> None:  # flyable[j]'s trace is final: its row
        i, scenario = flyable[j]
        rows[i] = _flown_row(dict(inputs[i]), scenario, tr)
        if emit is not None:
            emit(rows[i])

    try:
        channels = (SCORED_CHANNELS if not all(sc.mode == "pitch-step" for _, sc in flyable) else
                    SIX_DOF_STEP_CHANNELS if campaign.base.sim.dof == 6 else PITCH_STEP_CHANNELS)
        fly_many([sc for _, sc in flyable], batch_size=max(len(flyable), 1), channels=channels,
                 progress=progress, on_done=finished, stop=stop)
    except LinkError:
        raise
    except Exception:  # noqa: BLE001 - isolate the culprit: fly this batch one by one
        for j, (i, scenario) in enumerate(flyable):
            try:
                tr = fly_many([scenario], stop=stop)[0]
            except LinkError:
                raise
            except Exception as exc:  # noqa: BLE001 - a failed sample is a result, not a crash
                kind = "diverged" if type(exc).__name__ == "SimulationDiverged" else "error"
                rows[i] = _failed(dict(inputs[i]), kind, f"{type(exc).__name__}: {exc}")
                if emit is not None:
                    emit(rows[i])
                continue
            finished(j, tr)
    return [rows[i] for i in sorted(rows)]


def _flown_row(row: dict[str, Any], scenario: Scenario, tr: Any) -> dict[str, Any]:
    """A flown sample's row from its final trace (scores, or the reason it did not score)."""
    try:
        if not tr.complete and (tr.stop_reason or "").startswith("LinkError: "):
            raise LinkError(tr.stop_reason.removeprefix("LinkError: "))  # the link, not the sample
        if not tr.complete:
            from ..engine import GROUND_STOP

            reason = tr.stop_reason or ""
            return _failed(row, "ground" if reason.startswith(GROUND_STOP) else "diverged", reason)
        if scenario.mode == "pitch-step":
            from ..evaluation.pitch_step import stepped_axis

            angle, u = stepped_axis(tr)  # pitch, or a 6-DOF vehicle's yaw or roll
            _score(row, scenario, tr.t_s, angle, u)
            row["_theta_deg"] = np.degrees(angle[::envelope_stride(scenario)]).tolist()  # the envelope's
        else:
            _score_vertical(row, tr)
        row["status"], row["error"] = "ok", None
    except LinkError:
        raise
    except Exception as exc:  # noqa: BLE001 - a failed sample is a result, not a crash
        kind = "diverged" if type(exc).__name__ == "SimulationDiverged" else "error"
        _failed(row, kind, f"{type(exc).__name__}: {exc}")
    return row
