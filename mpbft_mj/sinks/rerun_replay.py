"""Reading a flight recording back with Rerun's own reader (``rerun.chunk.RrdReader``)."""

from __future__ import annotations

import json
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from ..errors import ConfigError, RecordingError
from ..config import Scenario
from ..trace import BY_NAME, PLANAR_CHANNELS, channels_for, csv_header
from .rerun_sink import METRICS_JSON_ENTITY, POSE_ENTITY, SCENARIO_JSON_ENTITY, STATUS_ENTITY, TIMELINE


@dataclass(frozen=True)
class RecordedFlight:
    """What a recording holds, as arrays on the recorded sample times.

    Attributes:
        path: the file.
        scenario: the scenario the flight was flown with.
        t_s: sample times, s.
        series: entity path -> values (in the unit the entity name says).
        quat_xyzw: recorded body orientation, (n, 4), Rerun order.
        translation_m: recorded CoM position, (n, 3).
        metrics: the ``metrics.json`` stored in the recording (None if it has none).
        status: ``{"complete": ..., "stop_reason": ..., "samples": ...}``.
    """

    path: Path
    scenario: Scenario
    t_s: np.ndarray
    series: dict[str, np.ndarray]
    quat_xyzw: np.ndarray
    translation_m: np.ndarray
    metrics: dict[str, Any] | None
    status: dict[str, Any]

    def csv_table(self) -> tuple[list[str], np.ndarray]:
        """The same header and columns as ``trace.csv``."""
        dof = self.scenario.sim.dof
        return list(csv_header(dof)), np.column_stack([self.t_s, *(self.series[c.entity] for c in channels_for(dof))])

    def channel(self, name: str) -> np.ndarray:
        """A channel in its SI unit (``"theta_rad"``), from its recorded series."""
        c = BY_NAME[name]
        if c.entity not in self.series:  # a 6-DOF channel of a planar recording
            return np.full(len(self.t_s), np.nan)
        return self.series[c.entity] / c.scale


def _column(batch: pa.RecordBatch, suffix: str) -> pa.Array | None:
    for name in batch.schema.names:
        if name.endswith(suffix):
            return batch.column(name)
    return None


def _floats(arr: pa.Array) -> np.ndarray:
    """All leaf values of a (nested) list array, as float64."""
    while pa.types.is_list(arr.type) or pa.types.is_fixed_size_list(arr.type) or pa.types.is_large_list(arr.type):
        arr = arr.flatten()
    return _numbers(arr).astype(float, copy=False)  # already this function's own array


def _numbers(arr: pa.Array) -> np.ndarray:
    """A numeric Arrow array's values in numpy. Read straight from its buffer where it is integer
    or floating and has no nulls (every recording this package writes): pyarrow's ``to_numpy``
    imports pandas (0.3 s here) inside a shim that drops a Ctrl-C landing in that import (the
    replay then ran on to exit 0). Anything else goes to ``to_numpy``, with the import held."""
    kind = "f" if pa.types.is_floating(arr.type) else "i" if pa.types.is_signed_integer(arr.type) else (
        "u" if pa.types.is_unsigned_integer(arr.type) else None)
    if kind is not None and arr.null_count == 0:
        dtype = np.dtype(f"{kind}{arr.type.bit_width // 8}")
        return np.frombuffer(arr.buffers()[1], dtype=dtype, count=len(arr), offset=arr.offset * dtype.itemsize).copy()
    from ..interrupts import import_whole

    import_whole("pandas")  # what to_numpy imports, whole
    return arr.to_numpy(zero_copy_only=False)


def read_recording(path: str | Path) -> RecordedFlight:
    """Read a flight recording; raises :class:`RecordingError` with one line on any problem."""
    path = Path(path)
    if not path.exists():
        raise RecordingError(f"recording {str(path)!r} does not exist")
    if not path.is_file():
        raise RecordingError(f"recording {str(path)!r} is not a file")
    scalars, poses, texts = _sort_chunks(_read_chunks(path))
    scenario = _recorded_scenario(path, scalars, poses, texts)
    needed = [c.entity for c in PLANAR_CHANNELS]
    if scenario.sim.dof == 6:
        six = [c.entity for c in channels_for(6) if c.six_dof]
        absent = [e for e in six if e not in scalars]
        if absent:
            raise RecordingError(f"recording {str(path)!r} is a 6-DOF flight without {', '.join(absent[:4])}")
        needed += six
    t_ref, _ = _merge(scalars[needed[0]])
    series = {}
    for entity in needed:
        t, v = _merge(scalars[entity])
        if not np.array_equal(t, t_ref):
            raise RecordingError(f"recording {str(path)!r}: {entity} has {len(t)} samples, expected {len(t_ref)}")
        series[entity] = v
    tp, order = _merge_index([p[0] for p in poses])
    quat = np.concatenate([p[1] for p in poses])[order]
    trans = np.concatenate([p[2] for p in poses])[order]
    if not np.array_equal(tp, t_ref):
        raise RecordingError(f"recording {str(path)!r}: {POSE_ENTITY} has {len(tp)} samples, expected {len(t_ref)}")
    metrics = json.loads(texts[METRICS_JSON_ENTITY]) if METRICS_JSON_ENTITY in texts else None
    status = json.loads(texts[STATUS_ENTITY]) if STATUS_ENTITY in texts else {"complete": False, "stop_reason": "no status"}
    return RecordedFlight(path, scenario, _sample_times_s(t_ref, scenario.sim.control_period_s), series, quat, trans,
                          metrics, status)


def _read_chunks(path: Path) -> list:
    """The recording's chunks (Rerun's reader), or one line saying why they cannot be had."""
    from rerun.chunk import RrdReader

    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            reader = RrdReader(path)
            chunks = list(reader.stream())
        if any("no footer" in str(w.message) for w in caught):
            raise RecordingError(f"recording {str(path)!r} is truncated or was not closed (no footer)")
    except RecordingError:
        raise
    except Exception as exc:  # noqa: BLE001 - Rerun raises RuntimeError/ValueError/OSError variants
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise RecordingError(f"recording {str(path)!r} is not a readable .rrd file: {msg}") from None
    return chunks


def _sort_chunks(chunks: list) -> tuple[dict, list, dict]:
    """The chunks by kind: scalar series by entity (``(t_ns, values)`` pieces), the pose pieces
    (``(t_ns, quaternions, translations)``) and the text documents (the last of each entity)."""
    scalars: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    poses: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    texts: dict[str, str] = {}
    for chunk in chunks:
        entity = str(chunk.entity_path).lstrip("/")
        batch = chunk.to_record_batch()
        if batch.num_rows == 0:
            continue
        text = _column(batch, "TextDocument:text")
        if text is not None:
            while pa.types.is_list(text.type) or pa.types.is_large_list(text.type):
                text = text.flatten()
            texts[entity] = str(text[len(text) - 1].as_py())
            continue
        times = _column(batch, TIMELINE)
        if times is None:
            continue
        t_ns = _numbers(times.cast(pa.int64()))
        values = _column(batch, "Scalars:scalars")
        if values is not None:
            scalars.setdefault(entity, []).append((t_ns, _floats(values)))
            continue
        if entity == POSE_ENTITY:
            q = _column(batch, "Transform3D:quaternion")
            tr = _column(batch, "Transform3D:translation")
            if q is not None and tr is not None:
                poses.append((t_ns, _floats(q).reshape(-1, 4), _floats(tr).reshape(-1, 3)))
    return scalars, poses, texts


def _status(texts: dict) -> dict | None:
    """The recording's run status (``complete``, ``stop_reason``, ``samples``), if it has a readable one."""
    try:
        status = json.loads(texts[STATUS_ENTITY]) if STATUS_ENTITY in texts else None
    except ValueError:
        return None
    return status if isinstance(status, dict) else None


def _recorded_scenario(path: Path, scalars: dict, poses: list, texts: dict) -> Scenario:
    """The recording's scenario, once it is known to be a flight recording (the planar channels,
    the scenario and the pose present)."""
    missing = [c.entity for c in PLANAR_CHANNELS if c.entity not in scalars]  # 6-DOF channels: checked after
    status = _status(texts)
    if missing and SCENARIO_JSON_ENTITY in texts and status is not None and status.get("samples") == 0:
        # a flight test's recording of a run stopped before its first sample: nothing to replay
        raise RecordingError(f"recording {str(path)!r} holds no samples: the run stopped before its first one "
                             f"({status.get('stop_reason') or 'no reason recorded'})")
    if SCENARIO_JSON_ENTITY not in texts:
        missing.append(SCENARIO_JSON_ENTITY)
    if not poses:
        missing.append(POSE_ENTITY)
    if missing:
        raise RecordingError(
            f"recording {str(path)!r} is not an mpbft flight recording: missing {', '.join(missing[:4])}"
            + (f" and {len(missing) - 4} more" if len(missing) > 4 else "")
        )
    try:
        return Scenario.from_dict(json.loads(texts[SCENARIO_JSON_ENTITY]), source=str(path))
    except (json.JSONDecodeError, ConfigError) as exc:
        raise RecordingError(f"recording {str(path)!r}: its scenario cannot be read back: {exc}") from None


def _sample_times_s(t_ns: np.ndarray, period_s: float) -> np.ndarray:
    """The flight's sample times, s, from the recording's timeline (integer nanoseconds). The
    engine's samples are at ``k * period`` exactly, which the timeline holds only to the
    nanosecond (2.094 s is 2093999999 ns): each time within a nanosecond of ``k * period`` is that
    float again, so ``replay --csv`` writes what ``trace.csv`` has; any other time stays as recorded."""
    t_ns = np.asarray(t_ns, dtype=np.int64)
    k = np.round(t_ns / (period_s * 1e9))
    exact = k * period_s
    on_grid = np.abs(exact * 1e9 - t_ns) <= 1.0
    return np.where(on_grid, exact, t_ns.astype(float) / 1e9)


def _merge_index(times: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    t = np.concatenate(times)
    order = np.argsort(t, kind="stable")
    return t[order], order


def _merge(parts: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    t, order = _merge_index([p[0] for p in parts])
    return t, np.concatenate([p[1] for p in parts])[order]


#: the recorded angle and gimbal command of each stepped axis (roll's command is a torque: none)
_AXIS_CHANNELS = {"pitch": ("theta_rad", "u_rad"), "yaw": ("psi_rad", "u_yaw_rad"), "roll": ("phi_rad", None)}


def replay_metrics(flight: RecordedFlight):
    """The requirements metrics recomputed from the recorded angle and command of the axis the
    command stepped (pitch, or a 6-DOF vehicle's yaw or roll: as the flight was scored), with the
    same code that scored the flight, and the verdict against the recorded scenario's thresholds."""
    from ..evaluation.scoring import score

    angle, command = _AXIS_CHANNELS[flight.scenario.command.axis]
    scored = score(flight.scenario, flight.t_s, flight.channel(angle),
                   None if command is None else flight.channel(command))
    return scored.metrics, scored.verdict


def format_replay_metrics(flight: RecordedFlight) -> str:
    """:func:`replay_report`'s text."""
    return replay_report(flight)[0]


def replay_report(flight: RecordedFlight) -> tuple[str, bool]:
    """The requirements table recomputed from the recording beside the one stored in it, and
    whether they differ (a metric that is not the same to 1e-6 of its value)."""
    from tabulate import tabulate

    from ..evaluation.metrics import METRIC_KEYS

    if flight.scenario.mode != "pitch-step":
        stored = flight.metrics or {}
        td = stored.get("touchdown")
        lines = [f"recording of a {flight.scenario.mode} flight: it is scored on events (first ground contact) "
                 "that come from MuJoCo's contact data, not from the recorded series, so the scores are the stored ones:",
                 f"passed: {stored.get('passed', {}).get('overall')}; reasons: {stored.get('reasons')}"]
        if td:
            lines.append("touchdown: " + ", ".join(f"{k} = {v:.4g}" for k, v in td.items()))
        return "\n".join(lines), False
    if not flight.status.get("complete", False):
        head = f"recording of an INCOMPLETE run ({flight.status.get('stop_reason')}); metrics of the recorded part:\n"
    else:
        head = ""
    metrics, verdict = replay_metrics(flight)
    stored = flight.metrics or {}
    vd = verdict.as_dict()
    rows, differ = [], False
    for key in METRIC_KEYS:
        new, old = getattr(metrics, key), stored.get(key)
        if new is None or old is None:
            same = "yes" if new is None and old is None else ("-" if key not in stored else "NO")
        else:
            same = "yes" if abs(new - old) <= 1e-6 * max(abs(old), 1e-12) + 1e-12 else f"NO ({new - old:+.3g})"
        differ = differ or (key in stored and same.startswith("NO"))
        rows.append([key, "null" if new is None else f"{new:.6g}", "-" if key not in stored else ("null" if old is None else f"{old:.6g}"),
                     same, {True: "PASS", False: "FAIL"}.get(vd.get(key), "")])
    table = tabulate(rows, headers=["metric", "recomputed from recording", "stored in recording", "match", "verdict"])
    axis = flight.scenario.command.axis
    head = head + (f"recomputed on the stepped axis: {axis}\n" if flight.scenario.sim.dof == 6 else "")
    tail = "\nMISMATCH: the recomputed metrics differ from those stored in the recording" if differ else ""
    return f"{head}{table}\noverall: {'PASS' if verdict.overall else 'FAIL'}{tail}", differ
