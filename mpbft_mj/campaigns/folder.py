"""A campaign's folder: the results table (``results.parquet``), the batches written as they finish
(``parts/``), the envelopes, ``campaign.json``, and what resuming an interrupted campaign reads
back (and refuses, where the options contradict the folder).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Iterable, Mapping
import numpy as np
from ..errors import ConfigError, MpbftError
from ..files import deferred_interrupt, remove_results, write_json, writing
from ..evaluation.metrics import METRIC_KEYS
from ..config import Scenario
from .campaign import Campaign, campaign_from_json


CAMPAIGN_FILE = "campaign.json"


def _schema(campaign: Campaign):
    """The results table's columns: the sample, its inputs and status; a pitch step's metrics and
    verdicts (a launch's pitch-over too); a landing's touchdown, one ``pass:<criterion>`` column
    per touchdown criterion (:data:`.landing_report.LANDING_CRITERIA`) and no pitch-step column."""
    import pyarrow as pa

    fields = [pa.field("sample", pa.int64())]
    fields += [pa.field(f"in:{d.parameter}", pa.float64()) for d in campaign.dispersions]
    fields += [pa.field("status", pa.string()), pa.field("error", pa.string())]
    if campaign.base.mode == "landing":
        from .landing_report import criteria

        six = campaign.base.sim.dof == 6
        fields += [pa.field("passed", pa.bool_())]
        fields += [pa.field(k, pa.float64()) for k in ("td_vertical_speed_m_s", "td_sink_rate_m_s",
                                                       "td_lateral_speed_m_s", "td_tilt_deg", "td_tilt_rate_deg_s")]
        if six:
            fields += [pa.field(k, pa.float64()) for k in ("td_x_m", "td_y_m", "td_position_error_m")]
        fields += [pa.field("propellant_used_kg", pa.float64())]
        fields += [pa.field(f"pass:{c}", pa.bool_()) for c in criteria(six)]
        return pa.schema(fields + [pa.field("outcome", pa.string())])
    fields += [pa.field(k, pa.float64()) for k in METRIC_KEYS]
    fields += [pa.field("peak_actuator_demand_rad", pa.float64())]
    fields += [pa.field(f"pass:{k}", pa.bool_()) for k in ("rise_time_s", "settling_time_s", "overshoot_pct",
                                                           "steady_state_error_deg", "damping_ratio")]
    fields += [pa.field("passed", pa.bool_()), pa.field("linear_stable", pa.bool_()),
               pa.field("linear_slowest_pole_real", pa.float64())]
    if campaign.base.mode != "pitch-step":
        fields += [pa.field(k, pa.float64()) for k in ("td_vertical_speed_m_s", "td_lateral_speed_m_s", "td_tilt_deg",
                                                       "td_tilt_rate_deg_s", "propellant_used_kg")]
        if campaign.base.sim.dof == 6:
            fields += [pa.field("td_position_error_m", pa.float64())]
        fields += [pa.field("outcome", pa.string())]
    return pa.schema(fields)


def rows_to_table(campaign: Campaign, rows: Iterable[dict[str, Any]]):
    import pyarrow as pa

    schema = _schema(campaign)
    rows = sorted(rows, key=lambda r: r["sample"])
    cols = {f.name: [r.get(f.name) for r in rows] for f in schema}
    return pa.Table.from_pydict(cols, schema=schema)


def write_table(table, path: Path) -> None:
    """Deterministic Parquet (same table, same bytes): fixed row groups, no timestamps."""
    import pyarrow.parquet as pq

    writing(path, lambda tmp: pq.write_table(table, tmp, compression="zstd", row_group_size=100_000,
                                              write_statistics=True))


_PART = "batch-{:05d}.parquet"


#: each batch's pitch histories, decimated, for the envelope plot (not part of the results table)
_ENVELOPE = "envelope-{:05d}.npz"


#: the samples of a batch that an interrupt stopped, which had finished (their rows and envelopes)
_PARTIAL = "batch-{:05d}.partial.parquet"


_PARTIAL_ENVELOPE = "envelope-{:05d}.partial.npz"


#: what a campaign writes into its folder (replaced by --overwrite)
CAMPAIGN_OUTPUTS = (CAMPAIGN_FILE, "results.parquet", "summary.json", "histograms.png", "scatter.png", "envelope.png",
                    "dispersion.png")


#: the most points of a flight the envelope keeps
ENVELOPE_POINTS = 500


def envelope_stride(scenario: Scenario) -> int:
    """Every how many control samples the envelope keeps one (at most :data:`ENVELOPE_POINTS`)."""
    return max(1, -(-scenario.sim.n_samples // ENVELOPE_POINTS))


def _store_envelope(rows: list[dict[str, Any]], path: Path) -> None:
    """A batch's decimated pitch histories, written atomically (a batch none of whose samples
    flew to the end still gets its file, with no rows, so that a missing file means unwritten)."""
    keep = sorted((r for r in rows if r.get("_theta_deg") is not None), key=lambda r: r["sample"])
    n = max((len(r["_theta_deg"]) for r in keep), default=0)
    theta = np.full((len(keep), n), np.nan)
    for j, r in enumerate(keep):
        theta[j, :len(r["_theta_deg"])] = r["_theta_deg"]
    samples = np.array([r["sample"] for r in keep], dtype=np.int64)

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as f:
            np.savez(f, samples=samples, theta_deg=theta)

    writing(path, write)


def _load_envelope(path: Path) -> tuple[np.ndarray, np.ndarray] | None:
    """A batch's envelope file: ``(samples, theta_deg)`` (samples x points), or None where the
    file is missing or damaged."""
    try:
        with np.load(path) as z:
            theta = np.asarray(z["theta_deg"], dtype=float)
            samples = np.asarray(z["samples"])
    except Exception:  # noqa: BLE001 - a truncated or foreign file is as good as none
        return None
    return (samples, theta) if theta.ndim == 2 and samples.shape == (theta.shape[0],) else None


def _read_envelope(path: Path) -> np.ndarray | None:
    """A batch's envelope block (samples x points), or None where the file is missing or damaged."""
    got = _load_envelope(path)
    return None if got is None else got[1]


def _differences(a: Any, b: Any, where: str = "") -> list[str]:
    """Paths where two JSON-shaped values differ (for a refused resume)."""
    if isinstance(a, dict) and isinstance(b, dict):
        out: list[str] = []
        for k in sorted(set(a) | set(b), key=str):
            out += _differences(a.get(k), b.get(k), f"{where}.{k}" if where else str(k))
        return out
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        out = []
        for i, (x, y) in enumerate(zip(a, b)):
            out += _differences(x, y, f"{where}.{i}")
        return out
    return [] if a == b else [f"{where} ({a!r} in the folder, {b!r} now)"]


def campaign_differences(stored: Campaign, now: Campaign) -> list[str]:
    """Where campaign ``now`` differs from ``stored`` (the one in a folder): ``path (A in the
    folder, B now)`` each."""
    return _differences(json.loads(json.dumps(stored.to_json())), json.loads(json.dumps(now.to_json())))


def stored_campaign(out_dir: Path) -> dict[str, Any]:
    """The campaign recorded in ``out_dir`` (its ``campaign.json``: what ``--resume`` continues),
    or a one-line ConfigError when there is none or it cannot be read."""
    meta = Path(out_dir) / CAMPAIGN_FILE
    if not meta.is_file():
        raise ConfigError(f"--resume: {str(out_dir)!r} holds no campaign to resume ({CAMPAIGN_FILE} missing)")
    try:
        stored = json.loads(meta.read_text(encoding="utf-8"))
        campaign_from_json(stored)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError, MpbftError) as exc:
        raise ConfigError(f"--resume: {str(meta)!r} is damaged ({' '.join(str(exc).split())}); start the campaign "
                          "again with --overwrite") from None
    return stored


def _set_aside(path: Path) -> None:
    """A part that cannot be used: renamed ``*.damaged`` (its batch is flown again)."""
    if path.exists():
        path.replace(path.with_name(path.name + ".damaged"))


def prepare(campaign: Campaign, out_dir: Path, *, resume: bool, overwrite: bool = False,
            options: Mapping[str, Any] | None = None) -> tuple[set[int], dict[int, list[dict[str, Any]]]]:
    """Write (or check, on resume) ``campaign.json``; return the batches already done, and the
    rows of the samples that had finished in batches an interrupt stopped (batch -> rows).

    ``options`` (how the campaign was started, e.g. its ``--sil-client``) are recorded beside the
    campaign for ``--resume``; they do not change a result, so they are not compared here.
    On resume, a part that cannot be read (truncated by a kill, say) is set aside as
    ``*.damaged`` and its batch flown again, and so is a step campaign's part whose envelope
    file is missing or unreadable (the envelope plot must hold every batch); files that are not
    parts are left alone."""
    import pyarrow.parquet as pq

    meta = out_dir / CAMPAIGN_FILE
    parts = out_dir / "parts"
    wanted = json.loads(json.dumps(campaign.to_json()))
    if resume:
        stored = stored_campaign(out_dir)
        stored.pop("options", None)
        if stored != wanted:
            diff = _differences(stored, wanted)  # (refused before, by the command line, with the option named)
            shown = "; ".join(diff[:3]) + (f"; and {len(diff) - 3} more" if len(diff) > 3 else "")
            raise ConfigError(f"--resume: the campaign in {str(out_dir)!r} differs: {shown or 'in its layout'}")
    else:
        if overwrite:
            remove_results(out_dir, CAMPAIGN_OUTPUTS)
            if parts.is_dir():
                for p in [*parts.glob("batch-*.parquet*"), *parts.glob("envelope-*.npz*")]:
                    p.unlink()
        elif meta.exists():
            raise ConfigError(f"{str(out_dir)!r} already holds a campaign: use --resume, --overwrite or another --out")
        write_json({**campaign.to_json(), "options": dict(options or {})}, meta)
    try:
        parts.mkdir(exist_ok=True)
    except OSError as exc:
        from ..files import output_error

        raise output_error(parts, exc, "create") from None
    done: set[int] = set()
    partial: dict[int, list[dict[str, Any]]] = {}
    steps = campaign.base.mode == "pitch-step"
    for b, batch in enumerate(campaign.batches()):
        p = parts / _PART.format(b)
        if p.exists():
            try:
                rows = pq.read_table(p).num_rows
            except Exception:  # noqa: BLE001 - any unreadable part is flown again
                rows = -1
            envelope = parts / _ENVELOPE.format(b)
            if rows == len(batch) and steps and _read_envelope(envelope) is None:
                rows = -1
                _set_aside(envelope)
            if rows == len(batch):
                done.add(b)
                continue
            _set_aside(p)
        got = _read_partial(parts, b, batch, steps)
        if got:
            partial[b] = got
    return done, partial


def _read_partial(parts: Path, b: int, batch: range, steps: bool) -> list[dict[str, Any]] | None:
    """The finished samples' rows of batch ``b`` that an interrupt stopped (their envelopes as
    ``_theta_deg``), or None (none, or a damaged file, which is set aside)."""
    import pyarrow.parquet as pq

    path, env_path = parts / _PARTIAL.format(b), parts / _PARTIAL_ENVELOPE.format(b)
    if not path.exists():
        return None
    try:
        rows = pq.read_table(path).to_pylist()
    except Exception:  # noqa: BLE001 - unreadable: its samples are flown again
        rows = None
    samples = [r.get("sample") for r in rows or []]
    envelope = _load_envelope(env_path) if steps else None
    if rows is None or len(set(samples)) != len(samples) or not set(samples) <= set(batch) or (steps and envelope is None):
        _set_aside(path)
        _set_aside(env_path)
        return None
    if envelope is not None:
        by_sample = {int(s): theta for s, theta in zip(*envelope)}
        for r in rows:
            theta = by_sample.get(r["sample"])
            if theta is not None:
                r["_theta_deg"] = theta[:len(theta) - int(np.argmax(~np.isnan(theta[::-1])))].tolist() \
                    if np.isnan(theta[-1]) else theta.tolist()
    return rows


def finished_batches(campaign: Campaign, out_dir: Path) -> list[int]:
    """The batches whose part file is in ``out_dir/parts`` (by name; :func:`prepare` checks them)."""
    return [b for b in range(len(campaign.batches())) if (out_dir / "parts" / _PART.format(b)).is_file()]


def flights_kept(campaign: Campaign, out_dir: Path) -> tuple[int, int]:
    """How many samples' rows ``out_dir/parts`` holds: ``(in finished batches, in batches an
    interrupt stopped)``."""
    import pyarrow.parquet as pq

    whole = sum(len(campaign.batches()[b]) for b in finished_batches(campaign, out_dir))
    partial = 0
    for b in range(len(campaign.batches())):
        p = out_dir / "parts" / _PARTIAL.format(b)
        if p.is_file() and not (out_dir / "parts" / _PART.format(b)).is_file():
            try:
                partial += pq.read_metadata(p).num_rows
            except Exception:  # noqa: BLE001 - a damaged one is flown again: nothing kept
                pass
    return whole, partial


def compare_with_stored_row(results: Path, row: dict[str, Any]) -> str:
    """One line: does ``row`` equal the row of the same sample in ``results`` (a results.parquet)?"""
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(results)
    except Exception as exc:  # noqa: BLE001
        return f"(could not read {str(results)!r} to compare: {' '.join(str(exc).split())})"
    stored = [r for r in table.to_pylist() if r.get("sample") == row["sample"]]
    if not stored:
        return f"sample {row['sample']} is not in {str(results)!r}"
    diff = [k for k in row if k in stored[0] and not _same(stored[0][k], row[k])]
    if not diff:
        return f"equals its row in {str(results)!r} exactly ({len(row)} columns)"
    return f"DIFFERS from its row in {str(results)!r} in: {', '.join(diff)} (another campaign file, seed or version?)"


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def _store_batch(campaign: Campaign, out_dir: Path, b: int, rows: list[dict[str, Any]]) -> None:
    """A finished batch's files (Ctrl-C held off until they are whole; the part last: its presence
    marks the batch done), and its partial files, if any, gone."""
    parts = out_dir / "parts"
    with deferred_interrupt():
        if campaign.base.mode == "pitch-step":
            _store_envelope(rows, parts / _ENVELOPE.format(b))
        write_table(rows_to_table(campaign, rows), parts / _PART.format(b))
        (parts / _PARTIAL.format(b)).unlink(missing_ok=True)
        (parts / _PARTIAL_ENVELOPE.format(b)).unlink(missing_ok=True)


def _store_partials(campaign: Campaign, out_dir: Path, kept: Mapping[int, Mapping[int, dict[str, Any]]]) -> None:
    """The rows of the samples that finished in batches that did not (the envelope first: the
    partial part marks them kept)."""
    parts = out_dir / "parts"
    for b, by_sample in sorted(kept.items()):
        if not by_sample:
            continue
        rows = [by_sample[i] for i in sorted(by_sample)]
        if campaign.base.mode == "pitch-step":
            _store_envelope(rows, parts / _PARTIAL_ENVELOPE.format(b))
        write_table(rows_to_table(campaign, rows), parts / _PARTIAL.format(b))
