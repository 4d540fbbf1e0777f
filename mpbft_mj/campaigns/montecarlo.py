"""Monte Carlo campaigns: running one (:func:`run_campaign`: new or resumed, on local worker
processes, threads or Dask), from its rooms: the definition (:mod:`.campaign`), a batch flown and
scored (:mod:`.batches`), the folder and its tables (:mod:`.folder`), the summary (:mod:`.summary`).

Random numbers: sample ``i`` draws from ``np.random.default_rng(SeedSequence(seed).spawn(N)[i])``,
one value per dispersion in the order they are declared, so sample ``i`` is the same whatever the
worker count, the scheduler or the batch it is flown in. Samples are flown in fixed batches of
consecutive indices (flown side by side by :mod:`mpbft_mj.engine`), each batch's rows written to ``parts/`` as soon
as it is done; ``--resume`` skips the batches already there, and the final ``results.parquet`` is
assembled sorted by sample, so an interrupted-and-resumed campaign gives the same bytes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Mapping

from ..errors import ConfigError
from ..files import deferred_interrupt
# the campaign's rooms, named here too (``montecarlo.load_campaign`` and the rest: the API's one door)
from .batches import _Report, run_batch
from .campaign import (DEFAULT_BATCH, SCHEDULER_TIMEOUT_S, Campaign, apply_values, campaign_from_json,
                       default_batch_size, load_campaign)
from .folder import (_PART, CAMPAIGN_FILE, _store_batch, _store_partials, campaign_differences,
                     compare_with_stored_row, finished_batches, flights_kept, prepare, rows_to_table, stored_campaign,
                     write_table)
from .summary import format_summary, plots, summarise

__all__ = ["Campaign", "CAMPAIGN_FILE", "Converged", "DEFAULT_BATCH", "apply_values", "campaign_differences", "campaign_from_json",
           "compare_with_stored_row", "default_batch_size", "finished_batches", "flights_kept", "format_summary",
           "load_campaign", "plots", "rows_to_table", "run_batch", "run_campaign", "sil_addresses", "stored_campaign",
           "success_interval_90", "summarise"]


def sil_addresses(campaign: Campaign, workers: int, scheduler: str | None = None) -> list[str] | None:
    """With an external flight computer: the address each local worker listens on, one client
    each (worker ``j`` at the campaign's port + ``j``); None for in-process laws. Refused with a
    Dask ``scheduler`` (its workers could not reach local clients)."""
    if campaign.base.controller.type != "external":
        return None
    if scheduler:
        raise ConfigError("--scheduler: an external flight computer flies with local workers (--workers W, one client "
                          "each on the ports from --sil); a Dask cluster's workers could not reach the clients")
    from ..gnc.sil import worker_addresses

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
                 options: Mapping[str, Any] | None = None, threads: int = 1,
                 stop_width: float | None = None) -> Path:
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
    same bytes for any count of workers and threads.

    ``stop_width``: stop once the success rate's two-sided 90 % Clopper-Pearson interval, over the
    first batches done in a row (batch 0, 1, ...: the same samples for any count of workers), is
    narrower than this; ``results.parquet`` then holds those batches' samples, the rows of any
    later batch already flown stay in ``parts/`` (``--resume`` goes on to all ``runs``)."""
    from . import workers as pool

    addresses = sil_addresses(campaign, workers, scheduler)
    client = _connect(scheduler) if scheduler else None  # first: a refused scheduler leaves nothing behind
    try:
        done, partial = prepare(campaign, out_dir, resume=resume, overwrite=overwrite, options=options)
    except BaseException:
        if client is not None:
            client.close()
        raise
    flights = _Flights(campaign, out_dir, done, partial, progress, stop_width)
    tasks = flights.tasks()
    cj = campaign.to_json()
    advance = None if flights.bar.disable else flights.advance
    converged = flights.converged()  # a resumed campaign that had already converged
    try:
        if converged is not None:
            raise converged
        if client is not None:
            try:
                pool.fly_dask(client, run_batch, cj, tasks, on_row=flights.on_row, on_done=flights.on_done)
            finally:
                client.close()
        elif workers <= 1:
            _fly_here(cj, tasks, addresses, flights.on_row, advance, flights.on_done, threads=threads)
        else:
            pool.fly_local(run_batch, cj, tasks, workers=workers, addresses=addresses, on_row=flights.on_row,
                           on_progress=advance, on_done=flights.on_done, threads=threads)
    except Converged as stop:
        with deferred_interrupt():
            _store_partials(campaign, out_dir, flights.kept)
        flights.bar.close()
        return _assemble(campaign, out_dir, batches=stop.batches)
    except BaseException:
        with deferred_interrupt():  # a second Ctrl-C still leaves a consistent folder
            _store_partials(campaign, out_dir, flights.kept)
        raise
    finally:
        flights.bar.close()
    return _assemble(campaign, out_dir)


class Converged(Exception):
    """The success rate's interval is narrow enough after ``batches`` (the first, in a row)."""

    def __init__(self, batches: int, samples: int, passed: int, interval: tuple[float, float]) -> None:
        super().__init__(f"stopped after {samples} samples: the success rate's 90 % interval "
                         f"{interval[0]:.2%} - {interval[1]:.2%}")
        self.batches, self.samples, self.passed, self.interval = batches, samples, passed, interval


def success_interval_90(passed: int, n: int) -> tuple[float, float]:
    """The two-sided 90 % Clopper-Pearson interval of a success rate (scipy's beta quantiles)."""
    from scipy import stats

    lo = 0.0 if passed == 0 else float(stats.beta.ppf(0.05, passed, n - passed + 1))
    hi = 1.0 if passed == n else float(stats.beta.ppf(0.95, passed + 1, n - passed))
    return lo, hi


class _Flights:
    """A campaign's flights as they finish: the rows kept of the batches still flying, each batch
    stored when its last row came, and the progress bar (which, within a batch, follows the
    flights' simulated time: a batch of 100 landings takes about a minute; the workers report
    vehicle-samples flown, counted here as fractions of a flight, and a finished batch is then
    credited exactly)."""

    def __init__(self, campaign: Campaign, out_dir: Path, done: set, partial: dict, progress: bool,
                 stop_width: float | None = None) -> None:
        import sys

        from tqdm import tqdm

        self.campaign, self.out_dir, self.done, self.partial = campaign, out_dir, done, partial
        self.batches, self.seeds = campaign.batches(), campaign.seeds()
        self.kept: dict[int, dict[int, dict[str, Any]]] = {b: {r["sample"]: r for r in rows} for b, rows in partial.items()}
        initial = sum(len(self.batches[b]) for b in done) + sum(map(len, self.kept.values()))
        self.bar = tqdm(total=campaign.runs, initial=initial, unit="flight", desc="Monte Carlo",
                        disable=not progress or not sys.stderr.isatty(), leave=True,
                        bar_format="{l_bar}{bar}| {n:.0f}/{total} flights [{elapsed}<{remaining}]")
        self.per_flight = max(1, campaign.base.sim.n_samples)
        self.credited: dict[int, float] = {}
        self.stop_width = stop_width
        self.tally: dict[int, tuple[int, int]] = {}  # batch -> (passed, samples), of the batches stored

    def converged(self) -> Converged | None:
        """:class:`Converged` once the first batches done in a row give a narrow enough interval."""
        if self.stop_width is None:
            return None
        passed = n = 0
        for b in range(len(self.batches)):
            if b not in self.tally:
                if b not in self.done:
                    return None
                import pyarrow.parquet as pq

                flags = pq.read_table(self.out_dir / "parts" / _PART.format(b), columns=["passed"]).column(0).to_pylist()
                self.tally[b] = (sum(1 for f in flags if f), len(flags))
            passed, n = passed + self.tally[b][0], n + self.tally[b][1]
            lo, hi = success_interval_90(passed, n)
            if hi - lo < self.stop_width and b + 1 < len(self.batches):
                return Converged(b + 1, n, passed, (lo, hi))
        return None

    def tasks(self) -> list[tuple[int, list[int], list]]:
        """The batches to fly: ``(batch, samples, their seeds)``.

        Only vehicles that never touch the ground fly bit for bit the same in any batch: MuJoCo's
        contact solver couples the islands of one step by rounding. So a pitch-step batch that an
        interrupt stopped flies only its samples not kept; a landing or launch batch flies all its
        samples again, side by side as before (the same bits), the kept rows standing until then."""
        any_batch = self.campaign.base.mode == "pitch-step"
        out = []
        for b in range(len(self.batches)):
            if b in self.done:
                continue
            rest = [i for i in self.batches[b] if i not in self.kept.get(b, {}) or not any_batch]
            if rest:
                out.append((b, rest, [self.seeds[i] for i in rest]))
            else:  # every sample had finished when the batch was interrupted
                self.on_done(b)
        return out

    def advance(self, b: int, vehicle_samples: int) -> None:
        left = len(self.batches[b]) - len(self.partial.get(b, ())) - self.credited.get(b, 0.0)
        step = min(vehicle_samples / self.per_flight, left)
        if step > 0.0:
            self.credited[b] = self.credited.get(b, 0.0) + step
            self.bar.update(step)

    def on_row(self, b: int, row: dict[str, Any]) -> None:
        self.kept.setdefault(b, {})[row["sample"]] = row

    def on_done(self, b: int) -> None:
        rows = [self.kept[b][i] for i in self.batches[b]]  # every sample of the batch (a KeyError is a bug)
        _store_batch(self.campaign, self.out_dir, b, rows)
        del self.kept[b]
        self.bar.update(len(self.batches[b]) - len(self.partial.get(b, ())) - self.credited.pop(b, 0.0))
        self.tally[b] = (sum(1 for r in rows if r["passed"]), len(rows))
        stop = self.converged()
        if stop is not None:
            raise stop


def _assemble(campaign: Campaign, out_dir: Path, batches: int | None = None) -> Path:
    """``results.parquet``: every batch's rows (the first ``batches`` of them), sorted by sample."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    count = len(campaign.batches()) if batches is None else batches
    parts = [out_dir / "parts" / _PART.format(b) for b in range(count)]  # ours only, every batch
    table = pa.concat_tables([pq.read_table(p) for p in parts]).sort_by("sample")
    table = rows_to_table(campaign, table.to_pylist())
    path = out_dir / "results.parquet"
    write_table(table, path)
    return path


def _fly_here(cj: dict[str, Any], tasks: list, addresses: list[str] | None, on_row: Callable, advance: Callable | None,
              on_done: Callable, *, threads: int = 1) -> None:
    """The batches flown in this process (one worker): one after another, or ``threads`` at once."""
    from .workers import SIL_ADDRESS

    SIL_ADDRESS[0] = addresses[0] if addresses else None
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
        SIL_ADDRESS[0] = None


# --------------------------------------------------------------------------------------------
# summary


