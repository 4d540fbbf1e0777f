"""``mpbft robustness``: a robustness set (the paper's Table 3 cases, the fidelity cases and their
severity sweeps, or an external flight computer's link faults).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from ..errors import ConfigError, LinkError
from .common import (EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, EXIT_REQUIREMENTS, _add_gain_args, _add_strict_arg,
                     _file_values, _inert)


def _refuse_old_set(old: str | None) -> None:
    """``robustness --set`` was the case set's name before it became ``--cases``."""
    if old is None:
        return
    if old in ("all", "paper", "fidelity", "link"):
        raise ConfigError(f"robustness --set {old}: the case set is now --cases {old} (--set is TABLE.FIELD=VALUE "
                          "in the other commands)")
    raise ConfigError(f"robustness --set {old!r}: robustness takes no --set; the cases are --cases "
                      "all|paper|fidelity|link, and the base scenario's fields are the --config file's tables")


def cmd_robustness(args: argparse.Namespace) -> int:
    """Build the set, fly it (and the sweeps), score it, write and print it."""
    _refuse_old_set(args.old_set)
    if args.cases == "link":
        return _link_cases(args)
    if args.sil:
        raise ConfigError("--sil is for --cases link (the other sets fly the scenario's own controller)")
    base, cases, fidelity = _build_set(args)
    from ..files import prepare_out_dir

    out_dir = prepare_out_dir(args.out, overwrite=args.overwrite)
    results: list = []
    extra: dict = {}
    sweeps: list = []
    stopped, paths = _fly_set(args, base, cases, fidelity, out_dir, results, extra, sweeps)
    if stopped is not None:
        return stopped
    return _report_set(args, results, extra, sweeps, out_dir, paths)


def _link_cases(args: argparse.Namespace) -> int:
    """The link-fault cases of an external flight computer (``--cases link --sil HOST:PORT``)."""
    from ..campaigns import robustness as rb
    from ..config import Scenario
    from ..files import deferred_interrupt, prepare_out_dir

    if not args.sil:
        raise ConfigError("--cases link flies an external flight computer: give --sil HOST:PORT (and start it there, "
                          "e.g. python scripts/sil/pid_client.py HOST:PORT --serve)")
    base = rb.load_set(args.config, cases=False)[0] if args.config else Scenario()
    cases = rb.link_cases(base, args.sil)
    out_dir = prepare_out_dir(args.out, overwrite=args.overwrite)
    results: list = []
    try:
        rb.run_cases(cases, out_dir, recordings=not args.no_recordings, into=results)
    except KeyboardInterrupt:
        with deferred_interrupt():
            rb.write_outputs(results, out_dir, extra={"complete": False, "stop_reason": "KeyboardInterrupt"})
        print(f"mpbft: interrupted; the cases flown are in {out_dir}/", file=sys.stderr)
        return EXIT_INTERRUPTED
    except LinkError as exc:
        return _set_stopped_by_link(exc, results, out_dir)
    with deferred_interrupt():
        rb.write_outputs(results, out_dir, extra={"complete": True})
    if args.json:
        print(json.dumps(rb.to_json(results), indent=2))
    else:
        print(rb.format_table(results))
        print(f"\nresults in {out_dir}/: robustness.json, overlay.png, one folder per case")
    return EXIT_REQUIREMENTS if args.check and not all(r.passed for r in results) else EXIT_OK


def _build_set(args: argparse.Namespace) -> tuple:
    """The base scenario, every case to fly and the fidelity cases among them (refused with one
    line where a setting would change nothing)."""
    from ..campaigns import robustness as rb
    from ..config import Scenario

    wants_cases = args.cases != "fidelity"
    if args.config:
        base, cases = rb.load_set(args.config, cases=wants_cases)
    else:
        base = Scenario()
        cases = rb.paper_cases() if wants_cases else []
    gains = dict(kp=args.kp, ki=args.ki, kd=args.kd)
    base = base.with_gains(**gains)
    cases = [rb.Case(c.name, c.scenario.with_gains(**gains)) for c in cases]
    fidelity = rb.fidelity_cases(base) if args.cases != "paper" else []
    if args.cases == "fidelity":
        cases = fidelity
    elif args.cases == "all":
        cases = cases + fidelity
    rb.check_folders(cases)
    _inert(args, (base.inert_settings(_file_values(args.config)) if args.config else base.inert_settings())
           + [f"case {c.name!r}: {line}" for c in cases for line in c.scenario.inert_settings()
              if line not in base.inert_settings()])
    return base, cases, fidelity


def _fly_set(args: argparse.Namespace, base, cases: list, fidelity: list, out_dir: Path, results: list, extra: dict,
             sweeps: list) -> tuple[int | None, dict | None]:
    """Fly the cases (and the fidelity cases' sweeps) into ``results``, ``extra`` and ``sweeps``,
    and write the set: (None, the files written), or (the exit code, None) where it stopped early
    (its results so far written)."""
    from ..campaigns import robustness as rb
    from ..campaigns import stress as st
    from ..files import deferred_interrupt

    paths = None
    try:
        try:
            rb.run_cases(cases, out_dir, recordings=not args.no_recordings, into=results)
        except LinkError as exc:
            return _set_stopped_by_link(exc, results, out_dir), None
        if fidelity:
            calm = st.verdicts(base)
            extra["fidelity_cases"] = rb.fidelity_verdicts(results, calm, {c.name for c in fidelity})
            extra["base_verdicts"] = calm
            if not args.no_sweep:
                progress = None if args.json else (lambda line: print("  sweep: " + line, file=sys.stderr, flush=True))
                for stress in st.builtin_stresses(base):
                    sweeps.append(st.sweep(base, stress, progress=progress))
                extra["stress_sweeps"] = st.sweeps_json(sweeps)
        with deferred_interrupt():
            paths = rb.write_outputs(results, out_dir, extra={"complete": True, **extra})
    except KeyboardInterrupt:
        if paths is not None:  # Ctrl-C came while the whole set was being written: it was finished first
            print(f"mpbft: interrupted; the results were complete and are in {out_dir}/", file=sys.stderr)
            return EXIT_INTERRUPTED, None
        with deferred_interrupt():
            if sweeps:
                extra["stress_sweeps"] = st.sweeps_json(sweeps)
            rb.write_outputs(results, out_dir, extra={"complete": False, "stop_reason": "KeyboardInterrupt",
                                                      "cases_planned": [c.name for c in cases], **extra})
        print(f"mpbft: interrupted; {len(results)} of {len(cases)} case(s) flown, results so far in {out_dir}/ "
              "(robustness.json says complete: false)", file=sys.stderr)
        return EXIT_INTERRUPTED, None
    return None, paths


def _report_set(args: argparse.Namespace, results: list, extra: dict, sweeps: list, out_dir: Path, paths: dict) -> int:
    """Print the set's table, fidelity verdicts, sweeps and the paper's Table 3 view."""
    from ..campaigns import robustness as rb
    from ..campaigns import stress as st
    from ..sinks.paper import format_table3

    failed = args.check and not all(r.passed for r in results)
    if args.json:
        print(json.dumps({**rb.to_json(results), **extra}, indent=2))
        return EXIT_REQUIREMENTS if failed else EXIT_OK
    print(rb.format_table(results))
    if "fidelity_cases" in extra:
        print("\nFidelity cases: requirements each one fails that hold without it (" + ", ".join(
            f"{st.REQUIREMENT_NAMES[k]} {'ok' if ok else 'FAIL'}" for k, ok in extra["base_verdicts"].items()) + " without):")
        for name, entry in extra["fidelity_cases"].items():
            broken = ", ".join(st.REQUIREMENT_NAMES[k] for k in entry["newly_failed"]) or "none"
            print(f"  {name}: {broken}")
    if sweeps:
        print()
        print(st.format_sweeps(sweeps))
    if args.cases != "fidelity":
        print("\nThe paper's Table 3 (claims / this simulation):")
        print(format_table3(results))
    print(f"\nresults in {out_dir}/: {paths['json'].name}, {paths['overlay'].name}, one folder per case")
    return EXIT_REQUIREMENTS if failed else EXIT_OK


def _set_stopped_by_link(exc: LinkError, results: list, out_dir: Path) -> int:
    """A robustness set whose external flight computer went silent: what was flown is written
    (``complete: false``, the reason), one line says so, exit 1."""
    from ..campaigns import robustness as rb
    from ..files import deferred_interrupt

    with deferred_interrupt():
        rb.write_outputs(results, out_dir, extra={"complete": False, "stop_reason": f"LinkError: {exc}"})
    done = sum(r.result is not None for r in results)
    print(f"mpbft: the set stopped: {exc} (start the flight computer with --serve before the set); {done} case(s) "
          f"flown before it are in {out_dir}/", file=sys.stderr)
    return EXIT_FAILED


def add_parsers(sub: Any) -> None:
    """Declare robustness on the subparsers ``sub``."""
    _parser_robustness(sub)


def _parser_robustness(sub: Any) -> None:
    """``mpbft robustness``'s options."""
    p = sub.add_parser("robustness", help="fly a robustness set: the paper's Table 3 cases and the fidelity cases "
                                          "(servo lag, rate limit, sensor noise, gust), with what each breaks first")
    p.add_argument("--config", metavar="FILE.toml", help="base scenario tables plus [[case]] entries")
    p.add_argument("--sil", metavar="HOST:PORT",
                   help="with --cases link: the external flight computer's address (start it with --serve)")
    p.add_argument("--cases", choices=("all", "paper", "fidelity", "link"), default="all",
                   help="paper: the file's cases (default the paper's four); fidelity: the four fidelity cases and their "
                        "sweeps; all (default): both; link: an external flight computer (--sil) on a clean link and "
                        "with each seeded link fault (loss, duplicates, jitter, delay)")
    p.add_argument("--set", dest="old_set", metavar="...", help=argparse.SUPPRESS)  # refused with a hint
    _add_gain_args(p, "the file, in every case")
    p.add_argument("--no-sweep", action="store_true",
                   help="skip the severity sweeps that find where each requirement breaks (about 3 min of flights)")
    p.add_argument("--out", metavar="DIR", help="output folder (default runs/<timestamp>/)")
    p.add_argument("--overwrite", action="store_true", help="replace the results already in --out (refused otherwise)")
    p.add_argument("--json", action="store_true")
    _add_strict_arg(p)
    p.add_argument("--no-recordings", action="store_true", help="skip the run.rrd of each case")
    p.add_argument("--check", action="store_true",
                   help=f"exit {EXIT_REQUIREMENTS} when a case fails a requirement (for CI gates)")
    p.set_defaults(func=cmd_robustness)
