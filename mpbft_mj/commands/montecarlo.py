"""``mpbft monte-carlo``: a campaign of dispersed flights (new, resumed, or one sample flown
again), on local workers or Dask, with external flight computers if asked.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

from ..errors import ConfigError, InterruptedAfterWriting, LinkError
from .common import (EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, EXIT_REQUIREMENTS, _add_strict_arg, _file_values, _inert,
                     _interrupted_with_results, _positive_float)


def _campaign(args: argparse.Namespace):
    """The campaign the command line asks for, and how it was launched (``--sil-client``):
    from ``--config``/``--runs``/``--seed``/``--batch-size``/``--sil*``, or, with ``--resume``
    (and ``--rerun-sample K`` given only ``--out``), from what the campaign's folder records; an
    option given then that contradicts the folder is refused, naming both values."""
    from ..campaigns import montecarlo as mc

    changes: dict = {}
    if args.sil:  # the flight computer over UDP, one client per worker (ports from PORT up)
        from ..gnc.sil import parse_address

        parse_address(args.sil)
        changes.update({"controller.type": "external", "controller.sil_address": args.sil})
    for flag in ("sil_timeout", "sil_client"):
        if getattr(args, flag) is not None and not args.sil and not args.resume:
            raise ConfigError(f"--{flag.replace('_', '-')} needs --sil HOST:PORT")
    if args.sil_timeout is not None:
        changes["controller.sil_timeout_s"] = args.sil_timeout
    from_folder = args.resume or (args.rerun_sample is not None and args.runs is None and args.out is not None
                                  and (Path(args.out) / mc.CAMPAIGN_FILE).is_file())
    if not from_folder:
        if args.runs is None:
            raise ConfigError("--runs N is needed (or --resume --out DIR to continue a campaign)")
        campaign = mc.load_campaign(args.config, runs=args.runs, seed=0 if args.seed is None else args.seed,
                                    batch_size=args.batch_size, workers=None if args.scheduler else args.workers,
                                    changes=changes)
        _inert(args, campaign.base.inert_settings(_file_values(args.config) if args.config else None))
        return campaign, ({"sil_client": args.sil_client} if args.sil_client is not None else {})
    if not args.out:
        raise ConfigError("--resume needs --out DIR (the folder of the campaign to continue)")
    stored = mc.stored_campaign(Path(args.out))
    options = dict(stored.get("options") or {})
    campaign = mc.campaign_from_json(stored)
    where = f"the campaign in {args.out!r}"
    for flag, given, held in (("--runs", args.runs, campaign.runs), ("--seed", args.seed, campaign.seed),
                              ("--batch-size", args.batch_size, campaign.batch_size),
                              ("--sil-client", args.sil_client, options.get("sil_client"))):
        if given is not None and given != held:
            raise ConfigError(f"{flag} {given!r} contradicts {where} ({flag} {held!r} there); leave it out to "
                              "continue the campaign as it was started")
    ctrl = campaign.base.controller
    if args.sil and (ctrl.type != "external" or ctrl.sil_address != args.sil):
        held = ctrl.sil_address if ctrl.type == "external" else "none: it flies its own controller"
        raise ConfigError(f"--sil {args.sil!r} contradicts {where} (--sil {held!r} there)")
    if args.sil_timeout is not None and (ctrl.type != "external" or ctrl.sil_timeout_s != args.sil_timeout):
        raise ConfigError(f"--sil-timeout {args.sil_timeout:g} contradicts {where} (--sil-timeout "
                          f"{ctrl.sil_timeout_s:g} there)")
    if args.config:  # the same file (and --sil) must describe the same campaign
        again = mc.load_campaign(args.config, runs=campaign.runs, seed=campaign.seed, batch_size=campaign.batch_size,
                                 changes=changes or ({"controller.type": "external", "controller.sil_address":
                                                      ctrl.sil_address, "controller.sil_timeout_s": ctrl.sil_timeout_s}
                                                     if ctrl.type == "external" else None))
        diff = mc.campaign_differences(campaign, again)
        if diff:
            raise ConfigError(f"--config {args.config!r} contradicts {where}: " + "; ".join(diff[:3])
                              + (f"; and {len(diff) - 3} more" if len(diff) > 3 else ""))
    return campaign, options


def _check_options(args: argparse.Namespace) -> None:
    """The options that contradict each other or are out of range: one line each."""
    if not 1 <= args.workers <= 256:
        raise ConfigError(f"--workers {args.workers}: must be within 1..256")
    if not 1 <= args.threads <= 64:
        raise ConfigError(f"--threads {args.threads}: must be within 1..64")
    if args.threads > 1 and args.scheduler:
        raise ConfigError(f"--threads {args.threads} is for local workers; a Dask worker's threads are its own "
                          "(dask worker --nthreads N)")
    if args.resume and args.overwrite:
        raise ConfigError("give --resume (continue the campaign in --out) or --overwrite (replace it), not both")
    if args.resume and args.rerun_sample is not None:
        raise ConfigError("give --resume (continue the campaign) or --rerun-sample K (fly one sample again), not both")
    if args.stop_ci_width is not None and not 0.0 < args.stop_ci_width < 1.0:
        raise ConfigError(f"--stop-ci-width {args.stop_ci_width:g}: the width of the success rate's 90 % interval, "
                          "valid: within (0, 1), e.g. 0.02")


def _note_early_stop(args: argparse.Namespace, campaign, table, summary: dict) -> None:
    """A campaign stopped by ``--stop-ci-width``: said, and recorded in its summary."""
    from ..campaigns.montecarlo import success_interval_90

    if table.num_rows >= campaign.runs:
        return
    lo, hi = success_interval_90(summary["passed"], table.num_rows)
    summary["stopped_early"] = {"samples": table.num_rows, "runs": campaign.runs, "width": args.stop_ci_width,
                                "interval_90_clopper_pearson": [lo, hi]}
    print(f"stopped after {table.num_rows} of {campaign.runs} samples: the success rate's 90 % interval "
          f"({lo:.2%} - {hi:.2%}, Clopper-Pearson) is narrower than {args.stop_ci_width:g}",
          file=sys.stderr if args.json else sys.stdout)


def cmd_monte_carlo(args: argparse.Namespace) -> int:
    from ..campaigns import montecarlo as mc
    from ..files import prepare_out_dir

    _check_options(args)
    campaign, options = _campaign(args)
    sil_client = options.get("sil_client")
    if sil_client is not None and campaign.base.controller.type != "external":
        raise ConfigError("--sil-client starts external flight computers: the campaign's controller.type is "
                          f"{campaign.base.controller.type!r}")
    if args.rerun_sample is not None:
        return _rerun_sample(args, campaign, sil_client)
    if args.threads > 1 and campaign.base.controller.type == "external":
        raise ConfigError(f"--threads {args.threads}: an external flight computer serves one flight at a time per "
                          "worker (--workers W for W clients)")
    addresses = mc.sil_addresses(campaign, args.workers, args.scheduler)  # refused before any folder is made
    out_dir = prepare_out_dir(args.out, overwrite=args.overwrite, reuse=args.resume)
    from ..files import deferred_interrupt
    from ..sinks.report import write_json

    whole = False
    clients = _sil_clients(sil_client, addresses, out_dir)
    try:
        with clients:
            path = mc.run_campaign(campaign, out_dir, workers=args.workers, scheduler=args.scheduler,
                                   resume=args.resume, overwrite=args.overwrite, progress=not args.json,
                                   options=options, threads=args.threads, stop_width=args.stop_ci_width)
        import pyarrow.parquet as pq

        table = pq.read_table(path)
        summary = mc.summarise(campaign, table)
        _note_early_stop(args, campaign, table, summary)
        figures = mc.plots(campaign, table, summary, out_dir)
        with deferred_interrupt():
            write_json({"complete": True, **summary}, out_dir / "summary.json")  # last: the set is whole
            whole = True
    except (KeyboardInterrupt, LinkError) as exc:
        if whole:  # Ctrl-C came as the last file was written: the campaign is complete
            print(f"mpbft: interrupted; the campaign was complete and is in {out_dir}/", file=sys.stderr)
            return EXIT_INTERRUPTED
        reason = "KeyboardInterrupt" if isinstance(exc, KeyboardInterrupt) else f"LinkError: {exc}"
        with deferred_interrupt():
            whole_batches, in_flight = mc.flights_kept(campaign, out_dir)
            hint = f"mpbft monte-carlo --resume --out {out_dir}"
            (out_dir / "results.parquet").unlink(missing_ok=True)  # only a whole campaign has one
            write_json({"complete": False, "stop_reason": reason, "runs": campaign.runs,
                        "flights_done": whole_batches + in_flight, "flights_in_unfinished_batches": in_flight,
                        "batches_done": len(mc.finished_batches(campaign, out_dir)), "continue_with": hint},
                       out_dir / "summary.json")
        kept = (f"{whole_batches + in_flight} of {campaign.runs} flights kept in {out_dir}/parts"
                + (f" ({in_flight} of them from batches still flying)" if in_flight else ""))
        if isinstance(exc, KeyboardInterrupt):
            print(f"mpbft: interrupted; {kept}; continue with {hint}", file=sys.stderr)
            return EXIT_INTERRUPTED
        print(f"mpbft: the campaign stopped: {exc} ({_sil_help(addresses, clients)}); {kept}; continue with {hint}",
              file=sys.stderr)
        return EXIT_FAILED
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(mc.format_summary(summary))
        print(f"\nresults in {out_dir}/: results.parquet, summary.json, " + ", ".join(p.name for p in figures.values()))
    if args.check and not all(bool(x) for x in table.column("passed").to_pylist()):
        return EXIT_REQUIREMENTS
    return EXIT_OK


def _sil_clients(command: str | None, addresses: list[str] | None, log_dir: Path):
    """The ``--sil-client`` processes (one per address, logs in ``log_dir``), or a context that does
    nothing."""
    import contextlib

    if command is None or not addresses:
        return contextlib.nullcontext()
    from ..gnc.sil import ClientProcesses

    return ClientProcesses(command, addresses, log_dir)


def _sil_help(addresses: list[str] | None, clients) -> str:
    """What a user needs when a campaign's flight computer went silent."""
    from ..gnc.sil import ClientProcesses

    if isinstance(clients, ClientProcesses):
        return f"--sil-client: {clients.describe()}; their output is in sil-client-<j>.log"
    where = ", ".join(addresses or [])
    return f"one client per worker, started with --serve, must answer at {where}"


def _rerun_sample(args: argparse.Namespace, campaign, sil_client: str | None) -> int:
    """``monte-carlo --rerun-sample K``: sample K again, alone. Its row is recomputed by the
    campaign's own path (so it equals the row in results.parquet exactly) and written as
    ``row.json``; the flight is also flown with every output (recording, trace, plots)."""
    from ..campaigns import montecarlo as mc
    from ..files import prepare_out_dir
    from ..runner import run_flight_test
    from ..sinks.report import format_report, write_json

    k = args.rerun_sample
    if not 0 <= k < campaign.runs:
        raise ConfigError(f"--rerun-sample {k}: must be within 0..{campaign.runs - 1} for --runs {campaign.runs}")
    values, scenario = campaign.sample_scenario(k)
    campaign_dir = Path(args.out or "runs/monte-carlo")
    out_dir = prepare_out_dir(campaign_dir / f"sample-{k}", overwrite=True)  # a re-flight replaces its own folder
    addresses = mc.sil_addresses(campaign, 1)  # flown here: the first worker's flight computer
    clients = _sil_clients(sil_client, addresses, out_dir)
    with clients:
        try:
            row = {key: v for key, v in mc.run_batch(campaign.to_json(), [k], [campaign.seeds()[k]])[0].items()
                   if not key.startswith("_")}  # the table's columns (not the envelope's pitch history)
        except LinkError as exc:
            raise LinkError(f"{exc} ({_sil_help(addresses, clients)})") from None
        write_json(row, out_dir / "row.json")
        try:
            outcome = run_flight_test(scenario.replace(name=f"sample-{k}"), out_dir)
        except InterruptedAfterWriting as exc:  # Ctrl-C as its set was written: finished first
            return _interrupted_with_results(exc.outcome.result is not None, out_dir)
    if isinstance(outcome.error, KeyboardInterrupt):  # not "flight stopped: " and exit 0
        return _interrupted_with_results(False, out_dir)
    print(f"sample {k} of seed {campaign.seed}: " + ", ".join(f"{p} = {v:.6g}" for p, v in values.items()))
    if outcome.result is None:
        print(f"flight stopped: {outcome.error}")
    elif scenario.mode == "pitch-step":
        print(format_report(outcome.result))
    else:
        from ..sinks.report import format_vertical

        print(format_vertical(outcome.result))
    stored = campaign_dir / "results.parquet"
    if stored.is_file():
        print(mc.compare_with_stored_row(stored, row))
    print(f"results in {out_dir}/ (row.json, run.rrd, metrics.json, trace.csv, plots)")
    return EXIT_OK


def add_parsers(sub: Any) -> None:
    """Declare monte-carlo on the subparsers ``sub``."""
    _parser_monte_carlo(sub)


def _parser_monte_carlo(sub: Any) -> None:
    """``mpbft monte-carlo``'s options."""
    p = sub.add_parser("monte-carlo", help="a Monte Carlo campaign of dispersed flights")
    p.add_argument("--runs", type=int, metavar="N", help="samples to fly (needed unless --resume)")
    p.add_argument("--seed", type=int, default=None, metavar="S", help="the campaign's seed (default 0)")
    p.add_argument("--config", metavar="FILE.toml", help="base scenario + [[dispersion]] (default assets/scenarios/monte-carlo.toml)")
    p.add_argument("--workers", type=int, default=max(1, min(2, os.cpu_count() or 1)), metavar="W",
                   help="local worker processes (default: the cores, at most 2)")
    p.add_argument("--threads", type=int, default=1, metavar="T",
                   help="batches each local worker flies at once, one thread each (default 1); the results do not "
                        "depend on it")
    p.add_argument("--scheduler", metavar="ADDR", help="a Dask distributed scheduler (tcp://host:8786) instead of local workers")
    p.add_argument("--batch-size", type=int, default=None, metavar="B",
                   help="samples flown side by side per batch (default: the runs shared by the workers, at most 500 "
                        "for pitch steps and 250 for landings and launches, a whole number per worker); the results do not "
                        "depend on it, and --resume keeps the campaign's own")
    p.add_argument("--out", metavar="DIR", help="output folder (default runs/<timestamp>/)")
    p.add_argument("--overwrite", action="store_true", help="replace the results already in --out (refused otherwise)")
    p.add_argument("--resume", action="store_true",
                   help="continue the interrupted campaign in --out DIR from what its folder records (runs, seed, "
                        "config, batch size, SIL options): --resume --out DIR is all it needs; an option given that "
                        "contradicts the folder is refused")
    p.add_argument("--rerun-sample", type=int, metavar="K",
                   help="fly sample K alone, with its recording (with --out DIR alone: the campaign in that folder)")
    p.add_argument("--sil", metavar="HOST:PORT",
                   help="fly an external flight computer (lockstep): worker j listens on PORT+j, one client each "
                        "(started with --serve, or by --sil-client)")
    p.add_argument("--sil-timeout", type=_positive_float, metavar="S",
                   help="with --sil: seconds to wait for each reply (and the hello); a silent client stops the campaign")
    _add_strict_arg(p)
    p.add_argument("--sil-client", metavar="CMD",
                   help="with --sil: start one flight computer per worker with this command, {address} replaced by "
                        "its HOST:PORT (e.g. 'python scripts/sil/pid_client.py {address} --serve'), stop them after")
    p.add_argument("--check", action="store_true",
                   help=f"exit {EXIT_REQUIREMENTS} when a sample fails a requirement (for CI gates)")
    p.add_argument("--stop-ci-width", type=float, default=None, metavar="W",
                   help="stop once the success rate's 90 %% interval (Clopper-Pearson, over the first batches in a "
                        "row) is narrower than W (0-1); --resume goes on to --runs")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_monte_carlo)
