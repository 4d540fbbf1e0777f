"""Monte Carlo campaigns: dispersed flights, results table, summary, resume, Dask.

Random numbers: sample ``i`` draws from ``np.random.default_rng(SeedSequence(seed).spawn(N)[i])``,
one value per dispersion in the order they are declared, so sample ``i`` is the same whatever the
worker count, the scheduler or the batch it is flown in. Samples are flown in fixed batches of
consecutive indices (flown side by side by :mod:`mpbft_mj.engine`), each batch's rows written to ``parts/`` as soon
as it is done; ``--resume`` skips the batches already there, and the final ``results.parquet`` is
assembled sorted by sample, so an interrupted-and-resumed campaign gives the same bytes.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from ..errors import ConfigError, LinkError, MpbftError
from ..files import deferred_interrupt, save_figure, write_json, writing
from ..metrics import METRIC_KEYS, judge
from ..config import MAX_SEED, Scenario, brief, read_toml

DISTRIBUTIONS = ("normal", "uniform", "truncnormal")
#: the largest campaign (its seeds and its table must fit in memory), and the largest batch
MAX_RUNS = 1_000_000
MAX_BATCH = 10_000
CAMPAIGN_FILE = "campaign.json"


@dataclass(frozen=True)
class Dispersion:
    """A parameter drawn from a distribution.

    Attributes:
        parameter: ``section.field`` (``vehicle.inertia_yy_kg_m2``, ``controller.kp``,
            ``initial.pitch_deg``, ...) or ``disturbance.N.field`` for the N-th disturbance.
        distribution: ``normal`` (mean, std), ``uniform`` (low, high) or ``truncnormal``
            (mean, std, truncated to [low, high]).
    """

    parameter: str
    distribution: str
    mean: float | None = None
    std: float | None = None
    low: float | None = None
    high: float | None = None

    def draw(self, rng: np.random.Generator) -> float:
        if self.distribution == "normal":
            return float(rng.normal(self.mean, self.std))
        if self.distribution == "uniform":
            return float(rng.uniform(self.low, self.high))
        # truncated normal by inversion of the CDF: one uniform draw per sample, always
        from scipy.stats import truncnorm

        a, b = (self.low - self.mean) / self.std, (self.high - self.mean) / self.std
        return float(truncnorm.ppf(rng.uniform(), a, b, loc=self.mean, scale=self.std))


def _num(where: str, key: str, value: Any) -> float:
    from ..config import MAX_MAGNITUDE

    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where}: {key} = {brief(value)}: expected a finite number")
    try:
        x = float(value)
    except OverflowError:
        x = math.inf
    if not math.isfinite(x) or abs(x) > MAX_MAGNITUDE:
        raise ConfigError(f"{where}: {key} = {brief(value)}: expected a finite number within +/-{MAX_MAGNITUDE:g}")
    return x + 0.0  # -0.0 -> 0.0 (numpy refuses a normal of scale -0.0)


def parse_dispersion(raw: Mapping[str, Any], base: Scenario, where: str) -> Dispersion:
    if not isinstance(raw, Mapping):
        raise ConfigError(f"{where}: must be a table (parameter = ..., distribution = ...), got {brief(raw)}")
    unknown = sorted(map(str, set(raw) - {"parameter", "distribution", "mean", "std", "low", "high"}))
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(map(brief, unknown))}; valid: parameter, distribution, "
                          "mean, std, low, high")
    param = raw.get("parameter")
    if not isinstance(param, str) or not param:
        raise ConfigError(f"{where}: needs parameter = 'section.field', got {brief(param)}")
    dist = raw.get("distribution")
    if not isinstance(dist, str) or dist not in DISTRIBUTIONS:
        raise ConfigError(f"{where}: distribution = {brief(dist)}: must be one of {', '.join(DISTRIBUTIONS)}")
    need = {"normal": ("mean", "std"), "uniform": ("low", "high"), "truncnormal": ("mean", "std", "low", "high")}[dist]
    vals = {}
    for key in need:
        if key not in raw:
            raise ConfigError(f"{where}: a {dist} dispersion needs {', '.join(need)}")
        vals[key] = _num(where, key, raw[key])
    extra = sorted(set(raw) - set(need) - {"parameter", "distribution"})
    if extra:
        raise ConfigError(f"{where}: {', '.join(extra)} not used by a {dist} dispersion (it takes {', '.join(need)})")
    if "std" in vals and vals["std"] < 0:
        raise ConfigError(f"{where}: std = {vals['std']!r}: must be >= 0")
    if dist == "truncnormal" and vals["std"] <= 0:
        raise ConfigError(f"{where}: std = {vals['std']!r}: a truncnormal needs std > 0 (use low = high bounds of a "
                          "uniform, or a normal with std = 0, for a constant)")
    if "low" in vals and not vals["low"] < vals["high"]:
        raise ConfigError(f"{where}: empty range low = {vals['low']!r}, high = {vals['high']!r}: need low < high")
    if dist == "truncnormal":
        from scipy.stats import norm

        a, b = (vals["low"] - vals["mean"]) / vals["std"], (vals["high"] - vals["mean"]) / vals["std"]
        if not norm.cdf(b) - norm.cdf(a) > 1e-12 and not norm.sf(a) - norm.sf(b) > 1e-12:
            raise ConfigError(f"{where}: [low, high] = [{vals['low']!r}, {vals['high']!r}] lies more than 7 std from the "
                              f"mean {vals['mean']!r}: the truncated normal has (numerically) no mass there")
    d = Dispersion(param, dist, **vals)
    apply_values(base, {param: d.mean if d.mean is not None else d.low}, where=where)  # the path must exist
    why = base.inert_reason(param)
    if why is not None:
        raise ConfigError(f"{where}: parameter = {param!r}: dispersing it would change nothing: {why}")
    return d


def apply_values(base: Scenario, values: Mapping[str, float], *, where: str = "sample") -> Scenario:
    """``base`` with each ``parameter -> value`` set (:meth:`Scenario.with_values` paths)."""
    return base.with_values(values, where=where)


@dataclass(frozen=True)
class Campaign:
    """A base scenario, its dispersions, and the sampling plan."""

    base: Scenario
    dispersions: tuple[Dispersion, ...]
    runs: int
    seed: int
    batch_size: int = 250

    def __post_init__(self) -> None:
        if isinstance(self.runs, bool) or not isinstance(self.runs, int) or not 0 < self.runs <= MAX_RUNS:
            raise ConfigError(f"--runs {brief(self.runs)}: must be an integer within 1..{MAX_RUNS:,}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not 0 <= self.seed <= MAX_SEED:
            raise ConfigError(f"--seed {brief(self.seed)}: must be an integer within 0..{MAX_SEED}")
        if isinstance(self.batch_size, bool) or not isinstance(self.batch_size, int) or not 0 < self.batch_size <= MAX_BATCH:
            raise ConfigError(f"--batch-size {brief(self.batch_size)}: must be an integer within 1..{MAX_BATCH:,}")
        names = [d.parameter for d in self.dispersions]
        if len(set(names)) != len(names):
            raise ConfigError(f"dispersions: each parameter may be dispersed once, got {names}")

    def to_json(self) -> dict[str, Any]:
        return {"base": self.base.to_dict(), "dispersions": [dataclasses.asdict(d) for d in self.dispersions],
                "runs": self.runs, "seed": self.seed, "batch_size": self.batch_size}

    def seeds(self) -> list[np.random.SeedSequence]:
        return np.random.SeedSequence(self.seed).spawn(self.runs)

    def sample_values(self, i: int, seed: np.random.SeedSequence | None = None) -> dict[str, float]:
        rng = np.random.default_rng(seed if seed is not None else self.seeds()[i])
        return {d.parameter: d.draw(rng) for d in self.dispersions}

    def sample_scenario(self, i: int, seed: np.random.SeedSequence | None = None) -> tuple[dict[str, float], Scenario]:
        """Sample ``i``: its drawn values and the scenario it flies, with its own sensor-noise and
        turbulence seeds derived from its seed (the one place that builds a sample, so a sample
        re-flown alone is the sample of the campaign). Raises ConfigError for invalid values."""
        seed = seed if seed is not None else self.seeds()[i]
        values = self.sample_values(i, seed)
        scenario = apply_values(self.base, values, where=f"sample {i}")
        if scenario.sensor.enabled:  # each sample its own noise, from its own seed
            noise_seed = int(np.random.SeedSequence(seed.entropy, spawn_key=seed.spawn_key + (1,)).generate_state(1)[0])
            scenario = scenario.with_values({"sensor.seed": noise_seed})
        if scenario.wind.enabled:  # and its own turbulence
            turb_seed = int(np.random.SeedSequence(seed.entropy, spawn_key=seed.spawn_key + (2,)).generate_state(1)[0])
            scenario = scenario.with_values({"wind.seed": turb_seed})
        return values, scenario

    def batches(self) -> list[range]:
        return [range(s, min(s + self.batch_size, self.runs)) for s in range(0, self.runs, self.batch_size)]


#: how long a campaign tries to reach a Dask scheduler (Dask retries a refused connection until then), s
SCHEDULER_TIMEOUT_S = 20.0

#: the largest default batch: pitch steps (three channels of 20 s recorded per vehicle) and
#: landings and launches (eight channels, flights of up to 90 s). Memory: a batch of 250 dispersed
#: landings holds about 1.4 GB at its peak (measured), so a worker's batch stays below 1.5 GB.
DEFAULT_BATCH = {"pitch-step": 500, "other": 250}


def default_batch_size(mode: str, runs: int, workers: int | None) -> int:
    """Samples flown side by side per batch when not given: the runs cut into batches of at most
    :data:`DEFAULT_BATCH` (memory), as few as can be, and a whole number of them per worker (so
    that every worker flies, and none waits for another's extra batch: 1500 pitch steps on 2
    workers fly as 4 batches of 375, not 3 of 500). The per-step cost of the laws over
    arrays hardly grows with the batch (a batch of 250 landings costs 0.7x the time of 2.5 of 100),
    nor does MuJoCo's per vehicle (planar or 6-DOF), so fewer, larger batches fly faster."""
    cap = DEFAULT_BATCH["pitch-step" if mode == "pitch-step" else "other"]
    if workers is None or workers < 1:
        return cap
    rounds = -(-runs // (workers * cap))  # batches each worker flies
    return max(1, -(-runs // (workers * rounds)))


def load_campaign(path: str | Path | None, *, runs: int, seed: int, batch_size: int | None = None,
                  workers: int | None = None, changes: Mapping[str, Any] | None = None) -> Campaign:
    """A campaign file: the base scenario's tables plus ``[[dispersion]]`` entries; ``changes``
    (:meth:`Scenario.with_values` paths, e.g. from ``--sil``) are applied to the base first. The
    default batch (samples flown side by side in one model) is :func:`default_batch_size`; results
    do not depend on it."""
    from ..assets import scenario_path

    path = Path(path) if path is not None else scenario_path("monte-carlo")
    data = read_toml(path, "campaign file")
    raw = data.pop("dispersion", [])
    base = Scenario.from_dict(data, source=str(path))
    if changes:
        base = base.with_values(changes, where="command line")
    if isinstance(raw, Mapping):
        raw = [raw]
    if not isinstance(raw, list):
        raise ConfigError(f"{path}: [[dispersion]] must be an array of tables, got {brief(raw)}")
    disps = tuple(parse_dispersion(r, base, f"{path}: dispersion {i + 1}") for i, r in enumerate(raw))
    if base.controller.type == "external":
        if not base.controller.sil_address:
            raise ConfigError(f"{path}: controller.type = 'external' needs controller.sil_address = 'HOST:PORT' "
                              "(or --sil HOST:PORT): the address the first worker listens on")
        if base.controller.sil_mode != "lockstep":
            raise ConfigError(f"{path}: controller.sil_mode = {base.controller.sil_mode!r}: a Monte Carlo campaign "
                              "flies its external flight computer in lockstep (a real-time flight is not reproducible, "
                              "so its row could not be flown again); fly real time with flight-test --sil-realtime")
    if batch_size is None:
        batch_size = default_batch_size(base.mode, runs if isinstance(runs, int) and runs > 0 else 1, workers)
    return Campaign(base, disps, runs, seed, batch_size)


# --------------------------------------------------------------------------------------------
# flying a batch (runs in worker processes: module-level, picklable arguments)


def _row(campaign: Campaign, i: int, values: Mapping[str, float]) -> dict[str, Any]:
    row: dict[str, Any] = {"sample": i}
    row.update({f"in:{k}": float(v) for k, v in values.items()})
    return row


def _score(row: dict[str, Any], scenario: Scenario, t_s: np.ndarray, theta: np.ndarray, u: np.ndarray) -> None:
    from .. import linear
    from ..flighttest import score_trace

    m = score_trace(scenario, t_s, theta, u)
    v = judge(m, scenario.thresholds, gimbal_limit_rad=math.radians(scenario.controller.gimbal_limit_deg))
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
    """Landing/launch samples: the touchdown (or pitch-over) scores of :mod:`mpbft_mj.vertical`."""
    from ..evaluation import evaluate

    r = evaluate(trace)
    td = r.touchdown or {}
    row["td_vertical_speed_m_s"] = td.get("vertical_speed_m_s")
    row["td_lateral_speed_m_s"] = td.get("lateral_speed_m_s")
    row["td_tilt_deg"] = td.get("tilt_deg")
    row["td_tilt_rate_deg_s"] = td.get("tilt_rate_deg_s")
    if trace.scenario.sim.dof == 6:  # where it came down
        row["td_position_error_m"] = td.get("position_error_m")
    row["propellant_used_kg"] = r.flight["propellant_used_kg"]
    row["outcome"] = "; ".join(r.reasons) if r.reasons else "ok"
    if r.pitch_metrics is not None:
        for key in METRIC_KEYS:
            row[key] = getattr(r.pitch_metrics, key)
    row["passed"] = r.passed


#: what the scoring of a sample reads (the engine records only these in a campaign: a batch of 250
#: full 20 s traces would hold 800 MB)
SCORED_CHANNELS = ("t_s", "theta_rad", "theta_ref_rad", "u_rad", "altitude_m", "vz_m_s", "thrust_n", "mass_kg")
PITCH_STEP_CHANNELS = ("t_s", "theta_rad", "u_rad")
#: a 6-DOF vehicle's step may be on its yaw or roll axis (mpbft_mj.flighttest.stepped_axis)
SIX_DOF_STEP_CHANNELS = PITCH_STEP_CHANNELS + ("psi_rad", "u_yaw_rad", "phi_rad")


def _failed(row: dict[str, Any], status: str, error: str) -> dict[str, Any]:
    row["status"], row["error"] = status, error
    row["passed"] = False
    return row


#: The address this worker's external flight computer talks to (set per worker process by
#: :func:`run_campaign`; None: the campaign file's own ``controller.sil_address``).
_WORKER_SIL_ADDRESS: str | None = None


def _claim_address(queue) -> None:
    """Worker-process initializer: take one flight computer's address off the queue."""
    global _WORKER_SIL_ADDRESS
    _WORKER_SIL_ADDRESS = queue.get()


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
    address = _WORKER_SIL_ADDRESS if campaign.base.controller.type == "external" else None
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
            from ..flighttest import stepped_axis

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


def campaign_from_json(data: dict[str, Any]) -> Campaign:
    base = Scenario.from_dict(data["base"])
    disps = tuple(Dispersion(**d) for d in data["dispersions"])
    return Campaign(base, disps, data["runs"], data["seed"], data["batch_size"])


# --------------------------------------------------------------------------------------------
# the results table


def _schema(campaign: Campaign):
    import pyarrow as pa

    fields = [pa.field("sample", pa.int64())]
    fields += [pa.field(f"in:{d.parameter}", pa.float64()) for d in campaign.dispersions]
    fields += [pa.field("status", pa.string()), pa.field("error", pa.string())]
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


# --------------------------------------------------------------------------------------------
# running a campaign


_PART = "batch-{:05d}.parquet"
#: each batch's pitch histories, decimated, for the envelope plot (not part of the results table)
_ENVELOPE = "envelope-{:05d}.npz"
#: the samples of a batch that an interrupt stopped, which had finished (their rows and envelopes)
_PARTIAL = "batch-{:05d}.partial.parquet"
_PARTIAL_ENVELOPE = "envelope-{:05d}.partial.npz"
#: what a campaign writes into its folder (replaced by --overwrite)
CAMPAIGN_OUTPUTS = (CAMPAIGN_FILE, "results.parquet", "summary.json", "histograms.png", "scatter.png", "envelope.png")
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
            for name in CAMPAIGN_OUTPUTS:
                (out_dir / name).unlink(missing_ok=True)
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


def sil_addresses(campaign: Campaign, workers: int, scheduler: str | None = None) -> list[str] | None:
    """With an external flight computer: the address each local worker listens on, one client
    each (worker ``j`` at the campaign's port + ``j``); None for in-process laws. Refused with a
    Dask ``scheduler`` (its workers could not reach local clients)."""
    if campaign.base.controller.type != "external":
        return None
    if scheduler:
        raise ConfigError("--scheduler: an external flight computer flies with local workers (--workers W, one client "
                          "each on the ports from --sil); a Dask cluster's workers could not reach the clients")
    from ..sil import worker_addresses

    return worker_addresses(campaign.base.controller.sil_address or "", max(1, workers))


def _connect(scheduler: str):
    from dask.distributed import Client

    try:
        return Client(scheduler, timeout=SCHEDULER_TIMEOUT_S)
    except Exception as exc:  # noqa: BLE001 - OSError, TimeoutError, ValueError, a bad address...
        raise ConfigError(f"--scheduler {scheduler!r}: cannot connect to a Dask scheduler "
                          f"({' '.join(str(exc).split()) or type(exc).__name__})") from None


def run_campaign(campaign: Campaign, out_dir: Path, *, workers: int = 1, scheduler: str | None = None,
                 resume: bool = False, overwrite: bool = False, progress: bool = True,
                 options: Mapping[str, Any] | None = None, threads: int = 1) -> Path:
    """Fly every sample not done yet (locally or on Dask), then assemble ``results.parquet``.

    Each sample's row is kept as soon as it is final: a batch's rows go to ``parts/`` when the
    batch is done, and when the campaign is interrupted (Ctrl-C, a silent flight computer, any
    error) the rows of the samples that had finished in the batches still flying go there too
    (``*.partial.*``), after the workers have been stopped; ``resume`` flies only the rest.
    With an external flight computer each local worker flies its samples one after another
    against its own client (:func:`sil_addresses`; clients started with ``--serve``); a client
    that does not answer stops the campaign with :class:`~mpbft_mj.errors.LinkError`.
    ``threads``: batches each local worker flies at once, each in a thread (MuJoCo's step and the
    compiled laws run without the GIL); the batches are the campaign's own, so the table is the
    same bytes for any count of workers and threads."""
    import sys

    import pyarrow.parquet as pq
    from tqdm import tqdm

    from . import workers as pool

    addresses = sil_addresses(campaign, workers, scheduler)
    client = _connect(scheduler) if scheduler else None  # first: a refused scheduler leaves nothing behind
    try:
        done, partial = prepare(campaign, out_dir, resume=resume, overwrite=overwrite, options=options)
    except BaseException:
        if client is not None:
            client.close()
        raise
    batches, seeds = campaign.batches(), campaign.seeds()
    kept: dict[int, dict[int, dict[str, Any]]] = {b: {r["sample"]: r for r in rows} for b, rows in partial.items()}
    bar = tqdm(total=campaign.runs, initial=sum(len(batches[b]) for b in done) + sum(map(len, kept.values())),
               unit="flight", desc="Monte Carlo", disable=not progress or not sys.stderr.isatty(), leave=True,
               bar_format="{l_bar}{bar}| {n:.0f}/{total} flights [{elapsed}<{remaining}]")
    # Within a batch the bar follows the flights' simulated time (a batch of 100 landings takes
    # about a minute): the workers report vehicle-samples flown, counted here as fractions of a
    # flight; a finished batch is then credited exactly.
    per_flight = max(1, campaign.base.sim.n_samples)
    credited: dict[int, float] = {}

    def advance(b: int, vehicle_samples: int) -> None:
        step = min(vehicle_samples / per_flight, len(batches[b]) - len(partial.get(b, ())) - credited.get(b, 0.0))
        if step > 0.0:
            credited[b] = credited.get(b, 0.0) + step
            bar.update(step)

    def on_row(b: int, row: dict[str, Any]) -> None:
        kept.setdefault(b, {})[row["sample"]] = row

    def on_done(b: int) -> None:
        rows = [kept[b][i] for i in batches[b]]  # every sample of the batch (a KeyError is a bug)
        _store_batch(campaign, out_dir, b, rows)
        del kept[b]
        bar.update(len(batches[b]) - len(partial.get(b, ())) - credited.pop(b, 0.0))

    tasks = []
    # Only vehicles that never touch the ground fly bit for bit the same in any batch: MuJoCo's
    # contact solver couples the islands of one step by rounding. So a pitch-step batch that an
    # interrupt stopped flies only its samples not kept; a landing or launch batch flies all its
    # samples again, side by side as before (the same bits), the kept rows standing until then.
    any_batch = campaign.base.mode == "pitch-step"
    for b in range(len(batches)):
        if b in done:
            continue
        rest = [i for i in batches[b] if i not in kept.get(b, {}) or not any_batch]
        if rest:
            tasks.append((b, rest, [seeds[i] for i in rest]))
        else:  # every sample had finished when the batch was interrupted
            on_done(b)
    cj = campaign.to_json()
    try:
        if client is not None:
            try:
                pool.fly_dask(client, run_batch, cj, tasks, on_row=on_row, on_done=on_done)
            finally:
                client.close()
        elif workers <= 1:
            _fly_here(cj, tasks, addresses, on_row, None if bar.disable else advance, on_done, threads=threads)
        else:
            pool.fly_local(run_batch, cj, tasks, workers=workers, addresses=addresses, on_row=on_row,
                           on_progress=None if bar.disable else advance, on_done=on_done, threads=threads)
    except BaseException:
        with deferred_interrupt():  # a second Ctrl-C still leaves a consistent folder
            _store_partials(campaign, out_dir, kept)
        raise
    finally:
        bar.close()
    import pyarrow as pa

    parts = [out_dir / "parts" / _PART.format(b) for b in range(len(batches))]  # ours only, every batch
    table = pa.concat_tables([pq.read_table(p) for p in parts]).sort_by("sample")
    table = rows_to_table(campaign, table.to_pylist())
    path = out_dir / "results.parquet"
    write_table(table, path)
    return path


def _fly_here(cj: dict[str, Any], tasks: list, addresses: list[str] | None, on_row: Callable, advance: Callable | None,
              on_done: Callable, *, threads: int = 1) -> None:
    """The batches flown in this process (one worker): one after another, or ``threads`` at once."""
    global _WORKER_SIL_ADDRESS
    _WORKER_SIL_ADDRESS = addresses[0] if addresses else None
    try:
        if threads <= 1:
            for b, indices, sample_seeds in tasks:
                run_batch(cj, indices, sample_seeds, progress=None if advance is None else _Report(advance, b),
                          emit=lambda row, b=b: on_row(b, row))
                on_done(b)
            return
        from .workers import fly_threads

        fly_threads(run_batch, cj, tasks, threads=threads, on_row=on_row, on_progress=advance, on_done=on_done)
    finally:
        _WORKER_SIL_ADDRESS = None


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


# --------------------------------------------------------------------------------------------
# summary


def summarise(campaign: Campaign, table) -> dict[str, Any]:
    from scipy import stats

    rows = table.to_pylist()
    n = len(rows)
    passes = sum(1 for r in rows if r["passed"])
    ci = stats.binomtest(passes, n).proportion_ci(confidence_level=0.95, method="wilson")
    status: dict[str, int] = {}
    for r in rows:
        status[r["status"]] = status.get(r["status"], 0) + 1
    pct = {}
    keys = METRIC_KEYS + ("peak_actuator_demand_rad",)
    if campaign.base.mode == "landing":  # the touchdown is what a landing is scored on
        keys = ("td_vertical_speed_m_s", "td_lateral_speed_m_s", "td_tilt_deg", "td_tilt_rate_deg_s", "propellant_used_kg")
        if campaign.base.sim.dof == 6:
            keys += ("td_position_error_m",)
    for key in keys:
        vals = np.array([r.get(key) for r in rows if r.get(key) is not None], dtype=float)
        pct[key] = {"n": int(vals.size), "missing": n - int(vals.size)}
        if vals.size:
            for p in (5, 50, 95, 99):
                pct[key][f"p{p}"] = float(np.percentile(vals, p))
    landing = campaign.base.mode == "landing"
    key_metric = "td_vertical_speed_m_s" if landing else "itae_deg_s2"
    infl = influence(campaign, rows, key_metric)
    ok_rows = [r for r in rows if r["status"] == "ok"]
    if landing:
        worst = sorted(ok_rows, key=lambda r: (r[key_metric] if r[key_metric] is not None else -1e9))[:5]
    else:
        worst = sorted(ok_rows, key=lambda r: -(r["itae_deg_s2"] or 0.0))[:5]
    failures = [r for r in rows if r["status"] != "ok" or (landing and not r["passed"])][:10]
    outcomes: dict[str, int] = {}
    for r in rows:
        if "outcome" in r:
            outcomes[r["outcome"] or r["status"]] = outcomes.get(r["outcome"] or r["status"], 0) + 1
    return {
        "runs": n, "seed": campaign.seed, "passed": passes, "pass_rate": passes / n,
        "pass_rate_ci95_wilson": [float(ci.low), float(ci.high)], "status": status,
        "percentiles": pct, "key_metric": key_metric, "influence_on_itae": infl, "outcomes": outcomes,
        "worst_by_itae": [{k: r.get(k) for k in ("sample", key_metric, "overshoot_pct", "steady_state_error_deg",
                                                  "settling_time_s", "outcome", "passed")} for r in worst],
        "failures": [{"sample": r["sample"], "status": r["status"], "error": r["error"] or r.get("outcome"),
                      "inputs": {k[3:]: v for k, v in r.items() if k.startswith("in:")}} for r in failures],
    }


def influence(campaign: Campaign, rows: list[dict[str, Any]], metric: str) -> list[dict[str, Any]]:
    """Spearman rank correlation of each dispersed input with ``metric`` (over samples that have it)."""
    from scipy import stats

    out = []
    for d in campaign.dispersions:
        pairs = [(r[f"in:{d.parameter}"], r[metric]) for r in rows if r.get(metric) is not None]
        if len(pairs) < 3:
            continue
        x, y = np.array(pairs).T
        if np.ptp(x) == 0 or np.ptp(y) == 0:
            rho = 0.0
        else:
            rho = float(stats.spearmanr(x, y).statistic)
        out.append({"parameter": d.parameter, "spearman_rho": rho})
    return sorted(out, key=lambda e: -abs(e["spearman_rho"]))


def format_summary(s: dict[str, Any]) -> str:
    from tabulate import tabulate

    lo, hi = s["pass_rate_ci95_wilson"]
    lines = [f"{s['runs']} dispersed flights (seed {s['seed']}): {s['passed']} passed every requirement, "
             f"pass rate {s['pass_rate']:.1%} (95 % CI {lo:.1%} - {hi:.1%}, Wilson); status: "
             + ", ".join(f"{k} {v}" for k, v in sorted(s["status"].items())), ""]
    rows = []
    for key, p in s["percentiles"].items():
        if p["n"]:
            rows.append([key, p["n"], *(f"{p[f'p{q}']:.4g}" for q in (5, 50, 95, 99))])
        else:
            rows.append([key, 0, "-", "-", "-", "-"])
    lines.append(tabulate(rows, headers=["metric", "samples", "p5", "p50", "p95", "p99"]))
    key = s["key_metric"]
    if s["influence_on_itae"]:
        top = s["influence_on_itae"][0]
        lines.append(f"\nmost influential on {key}: {top['parameter']} (Spearman rho {top['spearman_rho']:+.3f})")
    if s["worst_by_itae"]:
        lines.append(f"worst samples by {key}: " + ", ".join(
            f"#{w['sample']} ({w[key]:.4g})" for w in s["worst_by_itae"] if w[key] is not None))
    if s["outcomes"]:
        lines.append("outcomes: " + "; ".join(f"{v} x {k}" for k, v in sorted(s["outcomes"].items(), key=lambda kv: -kv[1])))
    for f in s["failures"]:
        lines.append(f"failed sample #{f['sample']} ({f['status']}): {f['error']}")
    return "\n".join(lines)


def _histogram_labels(base: Scenario) -> dict[str, tuple[str, float | None, str]]:
    """Each histogram's axis label (quantity and unit), its requirement (None: reported only)
    and what a missing value means."""
    th, td = base.thresholds, base.touchdown
    return {
        "overshoot_pct": ("overshoot (%)", th.overshoot_pct, "no value"),
        "settling_time_s": (f"settling time, {th.settling_band:.0%} band (s)", th.settling_time_s, "never settled"),
        "steady_state_error_deg": ("steady-state error (deg)", th.steady_state_error_deg, "no value"),
        "rise_time_s": ("rise time, 10-90 % (s)", th.rise_time_s, "never rose to 90 %"),
        "itae_deg_s2": ("ITAE (deg s^2)", None, "no value"),
        "peak_actuator_demand_rad": ("peak gimbal demand (rad)", math.radians(base.controller.gimbal_limit_deg), "no value"),
        "td_vertical_speed_m_s": ("touchdown vertical speed (m/s, up +)", None, "no touchdown"),
        "td_lateral_speed_m_s": ("touchdown lateral speed (m/s)", td.max_lateral_speed_m_s, "no touchdown"),
        "td_tilt_deg": ("touchdown tilt (deg)", None, "no touchdown"),
        "td_tilt_rate_deg_s": ("touchdown tilt rate (deg/s)", None, "no touchdown"),
        "td_position_error_m": ("touchdown distance from the pad (m)", td.max_position_error_m, "no touchdown"),
        "propellant_used_kg": ("propellant used (kg)", None, "no value"),
    }


def _envelope_plot(campaign: Campaign, out_dir: Path) -> Path | None:
    """Pitch against time: the campaign's min-max and 5-95 % bands, the nominal flight over them."""
    from ..plots import figure

    from ..engine import fly

    if campaign.base.mode != "pitch-step":
        return None
    # this campaign's batches only (a stale file of another campaign is never drawn)
    blocks = [b for b in (_read_envelope(out_dir / "parts" / _ENVELOPE.format(i))
                          for i in range(len(campaign.batches()))) if b is not None and b.size]
    if not blocks:
        return None
    n = max(b.shape[1] for b in blocks)
    theta = np.vstack([np.pad(b, ((0, 0), (0, n - b.shape[1])), constant_values=np.nan) for b in blocks])
    stride = envelope_stride(campaign.base)
    t = np.arange(n) * stride * campaign.base.sim.control_period_s
    with np.errstate(all="ignore"):
        lo, hi = np.nanmin(theta, axis=0), np.nanmax(theta, axis=0)
        p5, p95 = np.nanpercentile(theta, 5, axis=0), np.nanpercentile(theta, 95, axis=0)
    fig = figure((9, 5))
    ax = fig.add_subplot()
    ax.fill_between(t, lo, hi, color="tab:blue", alpha=0.15, label="min-max")
    ax.fill_between(t, p5, p95, color="tab:blue", alpha=0.35, label="5-95 %")
    try:
        nominal = fly(campaign.base)
        ax.plot(nominal.t_s, nominal.theta_deg, color="k", lw=1.2, label="nominal (undispersed)")
        ax.plot(nominal.t_s, nominal.theta_ref_deg, "k--", lw=0.8, label="command")
    except Exception:  # noqa: BLE001 - a nominal that does not fly is drawn as absent, the bands stay
        pass
    ax.set_xlabel("time (s)")
    ax.set_ylabel("pitch (deg)")
    ax.set_title(f"Pitch envelope of {theta.shape[0]} flights (kept every {stride * campaign.base.sim.control_period_s:g} s)")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    path = out_dir / "envelope.png"
    save_figure(fig, path, dpi=100)
    return path


def plots(campaign: Campaign, table, summary: dict[str, Any], out_dir: Path) -> dict[str, Path]:
    from ..plots import figure

    rows = table.to_pylist()
    paths = {"histograms": out_dir / "histograms.png"}
    keys = ("overshoot_pct", "settling_time_s", "steady_state_error_deg", "rise_time_s", "itae_deg_s2",
            "peak_actuator_demand_rad")
    if campaign.base.mode == "landing":
        keys = ("td_vertical_speed_m_s", "td_lateral_speed_m_s", "td_tilt_deg", "td_tilt_rate_deg_s",
                "propellant_used_kg") + tuple(f"in:{d.parameter}" for d in campaign.dispersions[:1])
    fig = figure((12, 7))
    labels = _histogram_labels(campaign.base)
    for n, key in enumerate(keys):
        ax = fig.add_subplot(2, 3, n + 1)
        vals = np.array([r.get(key) for r in rows if r.get(key) is not None], dtype=float)
        vals = vals[np.isfinite(vals)]
        label, limit, never = labels.get(key, (key, None, "none"))
        if vals.size:  # bins over the values and the limit together, so neither is a sliver
            lo, hi = float(vals.min()), float(vals.max())
            if limit is not None:
                lo, hi = min(lo, limit), max(hi, limit)
            if hi <= lo:
                lo, hi = lo - 0.5 * (abs(lo) or 1.0), hi + 0.5 * (abs(hi) or 1.0)
            ax.hist(vals, bins=np.linspace(lo, hi, 41), color="tab:blue", alpha=0.8)
        if limit is not None:  # the requirement, and how many samples fail it
            over = int(np.sum(vals >= limit))
            ax.axvline(limit, color="tab:red", ls="--", lw=1.2, label=f"limit {limit:.4g} ({over} at or beyond)")
            ax.legend(fontsize=7, loc="upper right")
        flown = sum(1 for r in rows if r.get("status") == "ok")
        missing = sum(1 for r in rows if r.get("status") == "ok" and r.get(key) is None)
        if missing:  # e.g. never settled: a count, not an empty panel
            ax.text(0.02, 0.95, f"{missing} of {flown} flights: {never}", transform=ax.transAxes, fontsize=8,
                    va="top", color="tab:red")
        ax.set_xlabel(label, fontsize=9)
        ax.set_ylabel("flights", fontsize=9)
        ax.grid(alpha=0.3)
    fig.suptitle(f"Monte Carlo, {len(rows)} flights")
    save_figure(fig, paths["histograms"], dpi=100)
    env = _envelope_plot(campaign, out_dir)
    if env is not None:
        paths["envelope"] = env
    infl = summary["influence_on_itae"]
    key = summary["key_metric"]
    if infl:
        param = infl[0]["parameter"]
        paths["scatter"] = out_dir / "scatter.png"
        fig = figure((7, 5))
        ax = fig.add_subplot()
        for ok, color, label in ((True, "tab:green", "passed"), (False, "tab:red", "failed")):
            pts = [(r[f"in:{param}"], r[key]) for r in rows if r[key] is not None and bool(r["passed"]) == ok]
            if pts:
                x, y = np.array(pts).T
                ax.scatter(x, y, s=8, color=color, label=label)
        ax.set_xlabel(param)
        ax.set_ylabel(key)
        ax.set_title(f"most influential parameter (Spearman rho {infl[0]['spearman_rho']:+.2f})")
        ax.grid(alpha=0.3)
        ax.legend()
        save_figure(fig, paths["scatter"], dpi=100)
    return paths
