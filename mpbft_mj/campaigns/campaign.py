"""A Monte Carlo campaign's definition: the base scenario, its dispersions (each a distribution
of one scenario field), the runs, the seed and the batch size, read from a campaign file and
written into its folder (``campaign.json``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping
import numpy as np
from ..errors import ConfigError
from ..config import MAX_SEED, Scenario, brief, read_toml


DISTRIBUTIONS = ("normal", "uniform", "truncnormal")


#: the largest campaign (its seeds and its table must fit in memory), and the largest batch
MAX_RUNS = 1_000_000


MAX_BATCH = 10_000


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


def campaign_from_json(data: dict[str, Any]) -> Campaign:
    base = Scenario.from_dict(data["base"])
    disps = tuple(Dispersion(**d) for d in data["dispersions"])
    return Campaign(base, disps, data["runs"], data["seed"], data["batch_size"])
