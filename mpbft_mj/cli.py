"""``mpbft``: the command line. Every error the user can cause becomes one line and exit code 2."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from typing import Sequence

from .config import INTEGRATORS
from .errors import CompiledLawsError, ConfigError, LinkError, MpbftError, OutputError, RecordingError

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
EXIT_REQUIREMENTS = 3  # --check: the flight flew, and a requirement failed
EXIT_INTERNAL = 70  # EX_SOFTWARE: a bug in the package, never the user's input
EXIT_UNAVAILABLE = 69  # EX_UNAVAILABLE: the compiled flight laws cannot run here (MuJoCo's layout, numba)


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (and exit 2)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def _float(text: str) -> float:
    """A number as typed (NaN and inf pass here, so that validation names the field they went to)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    return value


#: the flags that set one scenario field each, and that field (a --set of the same field contradicts them)
_FLAG_FIELDS = (("kp", "--kp", "controller.kp"), ("ki", "--ki", "controller.ki"), ("kd", "--kd", "controller.kd"),
                ("duration", "--duration", "simulation.duration_s"),
                ("integrator", "--integrator", "simulation.integrator"),
                ("linearized", "--linearized", "simulation.linearized"),
                ("sil", "--sil", "controller.sil_address"), ("sil", "--sil", "controller.type"),
                ("sil_realtime", "--sil-realtime", "controller.sil_mode"),
                ("sil_timeout", "--sil-timeout", "controller.sil_timeout_s"))


def _load_scenario(args: argparse.Namespace):
    from .assets import scenario_path
    from .config import Scenario

    if getattr(args, "config", None) and getattr(args, "scenario", None):
        raise ConfigError("give either --config FILE or --scenario NAME, not both")
    path = args.config if getattr(args, "config", None) else (
        scenario_path(args.scenario) if getattr(args, "scenario", None) else None)
    scenario = Scenario.from_toml(path) if path is not None else Scenario()
    changes: dict = {}
    for flag, key in (("kp", "controller.kp"), ("ki", "controller.ki"), ("kd", "controller.kd"),
                      ("duration", "simulation.duration_s"), ("integrator", "simulation.integrator")):
        if getattr(args, flag, None) is not None:
            changes[key] = getattr(args, flag)
    if getattr(args, "linearized", False):
        changes["simulation.linearized"] = True
    if getattr(args, "sil", None):  # the flight computer over UDP: the external law at that address
        from .sil import parse_address

        parse_address(args.sil)
        changes.update({"controller.type": "external", "controller.sil_address": args.sil})
    if getattr(args, "sil_realtime", False):
        if not getattr(args, "sil", None):
            raise ConfigError("--sil-realtime needs --sil HOST:PORT")
        changes["controller.sil_mode"] = "realtime"
    if getattr(args, "sil_timeout", None) is not None:
        if not getattr(args, "sil", None):
            raise ConfigError("--sil-timeout needs --sil HOST:PORT")
        changes["controller.sil_timeout_s"] = args.sil_timeout
    sets = _canonical_sets(scenario, getattr(args, "set_values", None) or [])
    for attr, flag, key in _FLAG_FIELDS:  # a flag and a --set of the same field: which one was meant?
        if key in sets and getattr(args, attr, None) not in (None, False):
            given = getattr(args, attr)
            shown = f"{flag} {given}" if not isinstance(given, bool) else flag
            raise ConfigError(f"{shown} and --set {sets[key][0]}={sets[key][1]!r} both set {key}: give one of them")
    changes.update({key: value for key, (_, value) in sets.items()})  # --set KEY=VALUE
    scenario = scenario.with_values(changes, where="command line") if changes else scenario
    _inert(args, scenario.inert_settings({**(_file_values(path) if path is not None else {}), **changes}))
    return scenario


def _file_values(path) -> dict:
    """A scenario file's ``TABLE.FIELD`` values as written (read again; the file was valid)."""
    from .config import read_toml

    return {f"{table}.{name}": value for table, fields in read_toml(path, "scenario file").items()
            if isinstance(fields, dict) for name, value in fields.items()}


def _canonical_sets(scenario, values: list) -> dict:
    """``--set`` values by the field's one name (``sim.duration_s`` is ``simulation.duration_s``):
    ``{canonical key: (key as given, value)}``; the same field set twice to two values is refused."""
    out: dict = {}
    for key, value in values:
        canonical = scenario.canonical_key(key, where="--set")
        if canonical in out and out[canonical][1] != value:
            raise ConfigError(f"--set {out[canonical][0]}={out[canonical][1]!r} and --set {key}={value!r} both set "
                              f"{canonical}: give one of them")
        out[canonical] = (key, value)
    return out


def _inert(args: argparse.Namespace, lines: list[str]) -> None:
    """Settings that change nothing: one warning line each on stderr, or, with ``--strict``,
    the first as the command's error (exit 2)."""
    if not lines:
        return
    if getattr(args, "strict", False):
        raise ConfigError(lines[0] + (f" (and {len(lines) - 1} more)" if len(lines) > 1 else "") + " (--strict)")
    for line in dict.fromkeys(lines):
        print(f"mpbft: warning: {line}", file=sys.stderr)


def _key_value(text: str) -> tuple[str, object]:
    """``--set TABLE.FIELD=VALUE``: the value in TOML syntax (``20``, ``true``, ``"light"``), or a bare word."""
    import tomllib

    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"{text!r}: expected TABLE.FIELD=VALUE, e.g. controller.kp=20")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except (tomllib.TOMLDecodeError, RecursionError):
        value = raw.strip()
    return key.strip(), value


class _SetAction(argparse.Action):
    """Collects repeated ``--set KEY=VALUE`` as ``(key, value)`` pairs on ``set_values``, in order
    (:func:`_canonical_sets` refuses one field set twice)."""

    def __call__(self, parser, namespace, value, option_string=None):
        namespace.set_values = [*(getattr(namespace, "set_values", None) or []), value]


def _positive_float(text: str) -> float:
    value = _float(text)
    if not (value > 0 and value == value and value != float("inf")):
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive number")
    return value


def _add_sil_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--sil", metavar="HOST:PORT",
                   help="fly the flight computer of another process over UDP, in lockstep: the bench listens on "
                        "HOST:PORT and talks to the sender of the first hello (README: Software in the loop)")
    p.add_argument("--sil-realtime", action="store_true",
                   help="with --sil: pace to the wall clock instead of lockstep; a reply that misses its period holds "
                        "the last command (controller.sil_realtime_factor sets the pace)")
    p.add_argument("--sil-timeout", type=_positive_float, default=None, metavar="S",
                   help="with --sil: seconds to wait for each reply (default 5); none ends the flight with the reason")


def _add_flightgear_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--flightgear", nargs="?", const="127.0.0.1:5502", metavar="HOST:PORT",
                   help="stream to FlightGear's native-FDM socket at 50 Hz, paced to wall clock (default 127.0.0.1:5502)")
    p.add_argument("--realtime-factor", type=_positive_float, default=1.0, metavar="X",
                   help="pacing: simulated seconds per wall-clock second (default 1)")


def _add_scenario_args(p: argparse.ArgumentParser, *, gains: bool = True) -> None:
    from .assets import builtin_scenarios

    p.add_argument("--config", metavar="FILE.toml", help="scenario file (see assets/scenarios/)")
    p.add_argument("--scenario", metavar="NAME", help="built-in scenario: " + ", ".join(builtin_scenarios()))
    p.add_argument("--set", dest="set_values", action=_SetAction, type=_key_value, metavar="TABLE.FIELD=VALUE",
                   help="change one field of the scenario (repeatable), e.g. --set controller.kp=20 --set "
                        "wind.turbulence=light")
    _add_strict_arg(p)
    if gains:
        _add_gain_args(p, "the scenario")


def _add_strict_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--strict", action="store_true",
                   help="a setting that changes nothing (a field of a disabled table, a controller field the law "
                        "does not read) is an error (exit 2) instead of a warning")


def _add_gain_args(p: argparse.ArgumentParser, overrides: str) -> None:
    p.add_argument("--kp", type=_float, help=f"proportional gain (overrides {overrides})")
    p.add_argument("--ki", type=_float, help="integral gain")
    p.add_argument("--kd", type=_float, help="derivative gain")


# --------------------------------------------------------------------------------------------
# commands


def cmd_flight_test(args: argparse.Namespace) -> int:
    from .files import prepare_out_dir
    from .flighttest import format_report
    from .runner import RecordingOptions, run_flight_test

    scenario = _load_scenario(args)
    if args.connect:
        from .telemetry.rerun_sink import normalise_address

        normalise_address(args.connect)  # a bad address is an input error, before flying
    stream = None
    if args.flightgear:
        from .telemetry.flightgear import FlightGearStream

        stream = FlightGearStream(args.flightgear, scenario, realtime_factor=args.realtime_factor)
    elif args.realtime_factor != 1.0:
        raise ConfigError("--realtime-factor needs --flightgear (runs are not paced otherwise)")
    recording = RecordingOptions(spawn=args.spawn, connect=args.connect)
    if recording.enabled:  # the Rerun SDK (about 0.3 s of imports) before the folder exists, so that a
        from .telemetry import rerun_sink  # noqa: F401 - Ctrl-C meanwhile is not lost in an import
    try:
        out_dir = prepare_out_dir(args.out, overwrite=args.overwrite)  # refused before flying
        outcome = run_flight_test(
            scenario, out_dir, plots=not args.no_plots,
            recording=recording, flightgear=stream,
            progress=True if args.progress else None,
        )
    except KeyboardInterrupt:
        # Ctrl-C in the instant between creating the folder and starting the run: say so there too
        from .runner import interrupted_before_flight

        folder = Path(args.out) if args.out else None
        if folder is not None and folder.is_dir() and not (folder / "metrics.json").exists():
            interrupted_before_flight(scenario, folder)
        raise
    finally:
        if stream is not None:
            stream.close()
            print(stream.stats.summary(), file=sys.stderr)
    if outcome.error is not None:
        if args.json:  # a JSON document whatever happened: the incomplete metrics.json
            print(outcome.paths["metrics"].read_text(encoding="utf-8"), end="")
        if isinstance(outcome.error, KeyboardInterrupt):
            print(f"mpbft: interrupted; partial results in {out_dir}", file=sys.stderr)
            return EXIT_INTERRUPTED
        print(f"mpbft: flight stopped: {_one_line(outcome.error)}; partial results in {out_dir}", file=sys.stderr)
        return EXIT_FAILED
    result = outcome.result
    passed = result.passed if hasattr(result, "passed") else result.verdict.overall
    if args.json:
        print(json.dumps(result.to_json(), indent=2))
    elif scenario.mode != "pitch-step":
        from .vertical import format_vertical

        print(format_vertical(result))
    else:
        print(format_report(result))
        print()
        print(f"results in {out_dir}/: " + ", ".join(p.name for p in outcome.paths.values()))
    if scenario.mode != "pitch-step" and not args.json:
        print(f"\nresults in {out_dir}/: " + ", ".join(p.name for p in outcome.paths.values()))
    if args.check and not passed:
        return EXIT_REQUIREMENTS
    return EXIT_OK


def cmd_replay(args: argparse.Namespace) -> int:
    from .telemetry.rerun_replay import read_recording

    flight = read_recording(args.recording)
    did = False
    if args.csv is not None:
        from .flighttest import write_csv_table

        if not args.csv.strip():
            raise ConfigError("--csv '': give the path of the CSV file to write")
        header, data = flight.csv_table()
        write_csv_table(header, data, Path(args.csv))
        print(f"wrote {len(data)} samples to {args.csv}")
        did = True
    if args.metrics:
        from .telemetry.rerun_replay import format_replay_metrics

        print(format_replay_metrics(flight))
        did = True
    if args.spawn:
        import subprocess

        subprocess.Popen([sys.executable, "-m", "rerun", str(flight.path)], start_new_session=True)
        print(f"opened {flight.path} in the Rerun viewer")
        did = True
    if args.flightgear:
        from .telemetry.flightgear import SIX_DOF_CHANNELS, FlightGearStream, samples_from_arrays

        from .runner import _stream_progress

        stream = FlightGearStream(args.flightgear, flight.scenario, realtime_factor=args.realtime_factor)
        ch = flight.channel
        shown = _stream_progress(stream, flight.scenario)  # on a terminal: where, at what pace, simulated time
        period = flight.scenario.sim.control_period_s
        try:
            for sample in samples_from_arrays(
                flight.t_s, ch("theta_rad"), ch("q_rad_s"), ch("altitude_m"), ch("vz_m_s"), ch("nozzle_rad"),
                ch("thrust_n"), period_s=stream.period_s,
                six_dof={c: ch(c) for c in SIX_DOF_CHANNELS.values()} if flight.scenario.sim.dof == 6 else None,
            ):
                stream.send(sample)
                shown(int(round(sample.t_s / period)), sample.t_s)
        except KeyboardInterrupt:
            print("mpbft: replay interrupted", file=sys.stderr)
        finally:
            shown.close()  # type: ignore[attr-defined]
            stream.close()
        print(stream.stats.summary())
        did = True
    if not did:
        st = flight.status
        print(f"{flight.path}: scenario '{flight.scenario.name}', {len(flight.t_s)} samples, "
              f"t = {flight.t_s[0]:g} to {flight.t_s[-1]:g} s, "
              + ("complete" if st.get("complete") else f"INCOMPLETE ({st.get('stop_reason')})")
              + "; use --metrics, --csv OUT.csv, --spawn or --flightgear")
    return EXIT_OK


def cmd_flightgear_command(args: argparse.Namespace) -> int:
    import shlex

    from .telemetry.flightgear import TESTED_FLIGHTGEAR_VERSIONS, fgfs_command

    if not 0 < args.port < 65536:
        raise ConfigError(f"--port {args.port}: must be within 1-65535")
    if args.telnet_port is not None and not 0 < args.telnet_port < 65536:
        raise ConfigError(f"--telnet-port {args.telnet_port}: must be within 1-65535")
    cmd = fgfs_command(_load_scenario(args), port=args.port, telnet_port=args.telnet_port, time_of_day=args.time_of_day,
                       headless_extras=args.headless)
    print(" ".join(shlex.quote(c) for c in cmd))
    print("# then: mpbft flight-test --flightgear 127.0.0.1:%d  (or: mpbft replay RUN.rrd --flightgear)" % args.port,
          file=sys.stderr)
    print("# tested with FlightGear " + "; ".join(TESTED_FLIGHTGEAR_VERSIONS), file=sys.stderr)
    return EXIT_OK


def cmd_flightgear_model(args: argparse.Namespace) -> int:
    from .assets import assets_dir
    from .telemetry.fg_model import write_aircraft

    out = args.out if args.out is not None else assets_dir() / "flightgear"
    files = write_aircraft(_load_scenario(args), out)
    print("wrote " + ", ".join(str(p) for p in files.values()))
    return EXIT_OK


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
    _refuse_old_set(args.old_set)
    from .campaigns import robustness as rb
    from .campaigns import stress as st
    from .files import deferred_interrupt, prepare_out_dir
    from .paper import format_table3
    from .config import Scenario

    if args.cases == "link":  # the link-fault cases of an external flight computer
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
    if args.sil:
        raise ConfigError("--sil is for --cases link (the other sets fly the scenario's own controller)")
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
    out_dir = prepare_out_dir(args.out, overwrite=args.overwrite)
    results: list = []
    extra: dict = {}
    sweeps: list[st.SweepResult] = []
    paths = None
    try:
        try:
            rb.run_cases(cases, out_dir, recordings=not args.no_recordings, into=results)
        except LinkError as exc:
            return _set_stopped_by_link(exc, results, out_dir)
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
            return EXIT_INTERRUPTED
        with deferred_interrupt():
            if sweeps:
                extra["stress_sweeps"] = st.sweeps_json(sweeps)
            rb.write_outputs(results, out_dir, extra={"complete": False, "stop_reason": "KeyboardInterrupt",
                                                      "cases_planned": [c.name for c in cases], **extra})
        print(f"mpbft: interrupted; {len(results)} of {len(cases)} case(s) flown, results so far in {out_dir}/ "
              "(robustness.json says complete: false)", file=sys.stderr)
        return EXIT_INTERRUPTED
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
    if failed:
        return EXIT_REQUIREMENTS
    return EXIT_OK


def _set_stopped_by_link(exc: LinkError, results: list, out_dir: Path) -> int:
    """A robustness set whose external flight computer went silent: what was flown is written
    (``complete: false``, the reason), one line says so, exit 1."""
    from .campaigns import robustness as rb
    from .files import deferred_interrupt

    with deferred_interrupt():
        rb.write_outputs(results, out_dir, extra={"complete": False, "stop_reason": f"LinkError: {exc}"})
    done = sum(r.result is not None for r in results)
    print(f"mpbft: the set stopped: {exc} (start the flight computer with --serve before the set); {done} case(s) "
          f"flown before it are in {out_dir}/", file=sys.stderr)
    return EXIT_FAILED


def _campaign(args: argparse.Namespace):
    """The campaign the command line asks for, and how it was launched (``--sil-client``):
    from ``--config``/``--runs``/``--seed``/``--batch-size``/``--sil*``, or, with ``--resume``
    (and ``--rerun-sample K`` given only ``--out``), from what the campaign's folder records; an
    option given then that contradicts the folder is refused, naming both values."""
    from .campaigns import montecarlo as mc

    changes: dict = {}
    if args.sil:  # the flight computer over UDP, one client per worker (ports from PORT up)
        from .sil import parse_address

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


def cmd_monte_carlo(args: argparse.Namespace) -> int:
    from .campaigns import montecarlo as mc
    from .files import prepare_out_dir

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
    from .files import deferred_interrupt
    from .flighttest import write_json

    whole = False
    clients = _sil_clients(sil_client, addresses, out_dir)
    try:
        with clients:
            path = mc.run_campaign(campaign, out_dir, workers=args.workers, scheduler=args.scheduler,
                                   resume=args.resume, overwrite=args.overwrite, progress=not args.json,
                                   options=options, threads=args.threads)
        import pyarrow.parquet as pq

        table = pq.read_table(path)
        summary = mc.summarise(campaign, table)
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
    from .sil import ClientProcesses

    return ClientProcesses(command, addresses, log_dir)


def _sil_help(addresses: list[str] | None, clients) -> str:
    """What a user needs when a campaign's flight computer went silent."""
    from .sil import ClientProcesses

    if isinstance(clients, ClientProcesses):
        return f"--sil-client: {clients.describe()}; their output is in sil-client-<j>.log"
    where = ", ".join(addresses or [])
    return f"one client per worker, started with --serve, must answer at {where}"


def _rerun_sample(args: argparse.Namespace, campaign, sil_client: str | None) -> int:
    """``monte-carlo --rerun-sample K``: sample K again, alone. Its row is recomputed by the
    campaign's own path (so it equals the row in results.parquet exactly) and written as
    ``row.json``; the flight is also flown with every output (recording, trace, plots)."""
    from .campaigns import montecarlo as mc
    from .files import prepare_out_dir
    from .flighttest import format_report, write_json
    from .runner import run_flight_test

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
        outcome = run_flight_test(scenario.replace(name=f"sample-{k}"), out_dir)
    print(f"sample {k} of seed {campaign.seed}: " + ", ".join(f"{p} = {v:.6g}" for p, v in values.items()))
    if outcome.result is None:
        print(f"flight stopped: {outcome.error}")
    elif scenario.mode == "pitch-step":
        print(format_report(outcome.result))
    else:
        from .vertical import format_vertical

        print(format_vertical(outcome.result))
    stored = campaign_dir / "results.parquet"
    if stored.is_file():
        print(mc.compare_with_stored_row(stored, row))
    print(f"results in {out_dir}/ (row.json, run.rrd, metrics.json, trace.csv, plots)")
    return EXIT_OK


def cmd_tune(args: argparse.Namespace) -> int:
    import math

    from .campaigns import robustness as rb
    from .campaigns import tune as tn
    from .files import deferred_interrupt, prepare_out_dir
    from .flighttest import write_json

    cases = rb.load_cases(args.config) if args.config else rb.paper_cases()
    modes = {"error": ["error"], "measurement": ["measurement"], "both": ["error", "measurement"],
             None: None}[args.derivative]
    if not 0.0 <= args.margin < 0.5:
        raise ConfigError(f"--margin {args.margin}: must be within [0, 0.5)")
    from .config import MAX_SEED

    if not 0 <= args.seed <= MAX_SEED:
        raise ConfigError(f"--seed {args.seed}: must be within 0..{MAX_SEED}")
    limit = math.radians(args.gimbal_limit_deg) if args.gimbal_limit_deg is not None else None
    tn.check_cases(cases)  # refused in one line before any folder or work
    _inert(args, [f"case {c.name!r}: {line}" for c in cases for line in c.scenario.inert_settings()])
    out_dir = prepare_out_dir(args.out, overwrite=args.overwrite)
    summary: dict = {"complete": False, "stop_reason": "KeyboardInterrupt", "stage": "searching gains on the linear model"}
    tuned: list = []
    paper: list = []
    try:
        print("searching gains on the linear model ...", file=sys.stderr)
        result = tn.tune(cases, cost=args.cost, margin=args.margin, gimbal_limit_rad=limit, derivative_modes=modes,
                         tune_filter=args.tune_filter, seed=args.seed)
        summary.update({
            "stage": "verifying in MuJoCo",
            "gains": {"kp": result.gains.kp, "ki": result.gains.ki, "kd": result.gains.kd,
                      "derivative_filter_s": result.gains.derivative_filter_s,
                      "derivative_on": result.gains.derivative_on},
            "cost": args.cost, "linear_cost": result.evaluation.cost, "linear_feasible": result.feasible,
            "binding": result.evaluation.binding, "by_mode": result.by_mode, "evaluations": result.evaluations,
            "gimbal_limit_rad": limit,
        })
        print("verifying in MuJoCo on every case ...", file=sys.stderr)
        tn.verify(cases, result.gains, out_dir / "tuned", into=tuned)
        rb.run_cases(cases, out_dir / "paper-gains", recordings=False, into=paper)
    except KeyboardInterrupt:
        with deferred_interrupt():
            summary.update({"verified_in_mujoco": rb.to_json(tuned), "paper_gains_in_mujoco": rb.to_json(paper)})
            write_json(summary, out_dir / "tune.json")
        print(f"mpbft: interrupted while {summary['stage']}; what is known is in {out_dir}/tune.json "
              "(complete: false)", file=sys.stderr)
        return EXIT_INTERRUPTED
    summary.update({"complete": True, "stop_reason": None, "verified_in_mujoco": rb.to_json(tuned),
                    "paper_gains_in_mujoco": rb.to_json(paper),
                    "all_cases_pass_in_mujoco": all(tn.passes(r, limit) for r in tuned)})
    del summary["stage"]
    with deferred_interrupt():
        tn.write_tuned(out_dir, cases, result.gains, tuned, paper)
        write_json(summary, out_dir / "tune.json")
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(tn.format_comparison(tuned, paper, result, gimbal_limit_rad=limit))
        print(f"\nresults in {out_dir}/: tune.json, tuned.toml (fly it again: mpbft flight-test --config "
              f"{out_dir}/tuned.toml), tuned_vs_paper.png, tuned/<case>/ (run.rrd, metrics.json, trace.csv)")
    return EXIT_OK


def cmd_linear(args: argparse.Namespace) -> int:
    from .linear import describe, format_description

    scenario = _load_scenario(args)
    kind = scenario.controller.type
    if kind in ("python", "external"):
        raise ConfigError(f"mpbft linear: controller.type = {kind!r} has no linear model (a nonlinear or external "
                          "law); the plant's is the same as for the PID: run it without the controller change")
    six_own = scenario.sim.dof == 6 and (scenario.sim.gimbal != "ideal-torque" or scenario.command.axis == "roll")
    if six_own:  # a 6-DOF loop with a plant of its own: the physical gimbal's, or the roll loop's
        import numpy as np

        from . import linear
        from .controllers import describe as describe_law

        # the roll loop is the roll PID's under a state-space law too; the physical gimbal's, the PID's only
        if not linear.has_linear_loop(scenario) or (kind != "pid" and scenario.command.axis != "roll"):
            raise ConfigError("mpbft linear: the 6-DOF vehicle's physical gimbal has a linear model for the built-in "
                              "PID only (without ramp disturbances); the roll loop for the PID or a state-space law")
        if args.plots:
            raise ConfigError("mpbft linear --plots draws the paper's plant; the 6-DOF vehicle's physical gimbal and "
                              "roll loop have their poles printed, not these plots yet")
        if scenario.command.axis == "roll":
            what = (f"roll loop: the roll PID (Kp {scenario.controller.roll_kp:g}, Ki {scenario.controller.roll_ki:g}, "
                    f"Kd {scenario.controller.roll_kd:g} N m per rad) on the roll inertia "
                    f"{scenario.vehicle.roll_inertia_kg_m2():.5g} kg m^2 (linear.roll_response)")
            plant = None
        else:
            what = ("physical thrust-force gimbal: the body and the nozzle linearised at small angles, its servo, the "
                    "damping and the nozzle's reaction (linear.gimbal_plant), x = [theta, q, delta, delta_rate]")
            plant = linear.gimbal_plant(scenario)
        poles = linear.pole_summary(linear.closed_loop_poles(scenario))
        desc = {"controller": describe_law(scenario.controller), "model": what,
                "closed_loop_poles": [[z.real, z.imag] for z in poles.poles], "stable": poles.stable}
        if plant is not None:
            desc["plant"] = {"A": np.asarray(plant.A).tolist(), "B": np.asarray(plant.B).tolist()}
        if not args.json:
            print(f"{desc['controller']}\n{what}")
            if plant is not None:
                print("  A = " + "; ".join("[" + ", ".join(f"{v:.6g}" for v in row) + "]" for row in desc["plant"]["A"]))
                print("  B (delta, m_dist) = " + "; ".join("[" + ", ".join(f"{v:.6g}" for v in row) + "]"
                                                          for row in desc["plant"]["B"]))
            print("closed-loop poles: " + ", ".join(f"{z.real:.4g}{z.imag:+.4g}j" for z in poles.poles)
                  + f" ({'stable' if poles.stable else 'UNSTABLE'}); least damped zeta {poles.least_damped_ratio:.3g}")
    elif kind == "statespace":  # the PID's transfer functions and Routh tables do not apply: poles and margins do
        from . import linear
        from .controllers import describe as describe_law

        poles = linear.pole_summary(linear.closed_loop_poles(scenario))
        desc = {"controller": describe_law(scenario.controller),
                "closed_loop_poles": [[z.real, z.imag] for z in poles.poles], "stable": poles.stable}
        if linear.has_continuous_loop(scenario):
            m = linear.margins(scenario)
            desc["margins"] = {"gain_margin_db": m.gain_margin_db, "phase_margin_deg": m.phase_margin_deg,
                               "gain_crossover_rad_s": m.gain_crossover_rad_s}
        if not args.json:
            print(f"{desc['controller']}\nclosed-loop poles: " + ", ".join(f"{z.real:.4g}{z.imag:+.4g}j" for z in poles.poles)
                  + f" ({'stable' if poles.stable else 'UNSTABLE'}; from the exact sampled-data loop as ln(z)/T when "
                  "the controller is discrete)")
            if "margins" in desc:
                mm = desc["margins"]
                gm = ("infinite (the phase never crosses -180 deg)" if mm["gain_margin_db"] is None else
                      f"{mm['gain_margin_db']:.3g} dB")
                print(f"loop margins: gain margin {gm}; phase margin {mm['phase_margin_deg']:.4g} deg at "
                      f"{mm['gain_crossover_rad_s']:.4g} rad/s")
    else:
        desc = describe(scenario)
        if not args.json:
            print(format_description(desc))
    from . import describing

    if describing.applies(scenario):  # what the actuator's limits can sustain (harmonic balance)
        desc["describing_function"] = describing.to_json(scenario)
        if not args.json:
            print(describing.summary(scenario))
    if args.json:
        print(json.dumps(desc, indent=2))
    if args.plots:
        from .files import prepare_out_dir
        from .linear_plots import write_linear_plots

        out_dir = prepare_out_dir(args.out, overwrite=args.overwrite)
        paths = write_linear_plots(scenario, out_dir)
        print(f"plots in {out_dir}/: {', '.join(p.name for p in paths.values())}", file=sys.stderr if args.json else sys.stdout)
    return EXIT_OK


def cmd_paper(args: argparse.Namespace) -> int:
    from .evaluation import evaluate
    from .paper import format_table2
    from .config import Scenario
    from .engine import fly

    result = evaluate(fly(Scenario()))
    print("Paper Table 2 (claims) beside this simulation of the paper's own model and gains\n")
    print(format_table2(result))
    return EXIT_OK


def cmd_bench(args: argparse.Namespace) -> int:
    from .bench import format_bench, run_bench

    if not 1 <= args.repeats <= 100:
        raise ConfigError(f"--repeats {args.repeats}: must be within 1..100")
    say = (lambda text: print(text + " ...", file=sys.stderr, flush=True)) if sys.stderr.isatty() else None
    results = run_bench(_load_scenario(args), repeats=args.repeats, flightgear_timing_s=0.0 if args.quick else 10.5,
                        campaign_runs=0 if args.quick else 1000, say=say)
    print(json.dumps(results, indent=2) if args.json else format_bench(results))
    return EXIT_OK


# --------------------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = _Parser(prog="mpbft", description="Virtual flight-test bench for reusable-rocket attitude control.")
    parser.add_argument("--version", action="version", version=f"mpbft-mj {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("flight-test", help="fly a scenario, score it, cross-check it, write results")
    _add_scenario_args(p)
    p.add_argument("--duration", type=_float, metavar="S", help="simulated time, s")
    p.add_argument("--integrator", choices=tuple(INTEGRATORS), help="MuJoCo integrator")
    p.add_argument("--linearized", action="store_true", help="use theta for sin(theta) (exact linear comparison)")
    p.add_argument("--out", metavar="DIR", help="output folder (default runs/<timestamp>/)")
    p.add_argument("--overwrite", action="store_true", help="replace the results already in --out (refused otherwise)")
    p.add_argument("--json", action="store_true", help="print metrics.json instead of the table")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--check", action="store_true",
                   help=f"exit {EXIT_REQUIREMENTS} when a requirement fails (for CI gates; without it a FAIL exits 0)")
    p.add_argument("--progress", action="store_true",
                   help="a bar of simulated time on stderr for a long flight even when stderr is not a terminal")
    p.add_argument("--spawn", action="store_true", help="open the Rerun viewer and stream the flight live")
    p.add_argument("--connect", metavar="ADDR", help="stream live to a running Rerun viewer (HOST:PORT or URL)")
    _add_flightgear_args(p)
    _add_sil_args(p)
    p.set_defaults(func=cmd_flight_test)

    p = sub.add_parser("replay", help="read a flight recording (run.rrd) back")
    p.add_argument("recording", metavar="RUN.rrd")
    p.add_argument("--metrics", action="store_true", help="recompute the requirements table from the recording")
    p.add_argument("--csv", metavar="OUT.csv", help="export the recorded series (trace.csv columns)")
    p.add_argument("--spawn", action="store_true", help="open the recording in the Rerun viewer")
    _add_flightgear_args(p)
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser("flightgear-command", help="print the fgfs command line that shows our stream")
    _add_scenario_args(p, gains=False)
    p.add_argument("--port", type=int, default=5502, help="UDP port FlightGear listens on (default 5502)")
    p.add_argument("--telnet-port", type=int, default=None, help="also open FlightGear's telnet property server")
    p.add_argument("--time-of-day", default="noon", choices=("real", "dawn", "morning", "noon", "afternoon", "dusk",
                                                             "evening", "midnight"))
    p.add_argument("--headless", action="store_true", help="add the flags for a headless run (no sound, no splash)")
    p.set_defaults(func=cmd_flightgear_command)

    p = sub.add_parser("flightgear-model", help="regenerate the FlightGear aircraft from the MJCF geometry")
    _add_scenario_args(p, gains=False)
    p.add_argument("--out", metavar="DIR", help="folder for mpbft-rocket/ (default assets/flightgear)")
    p.set_defaults(func=cmd_flightgear_model)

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
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_monte_carlo)

    p = sub.add_parser("tune", help="search PID gains that meet every requirement on the robustness set")
    p.add_argument("--config", metavar="FILE.toml", help="robustness file (default: the paper's four cases)")
    _add_strict_arg(p)
    p.add_argument("--cost", default="itae", choices=("itae", "iae"), help="minimised: the sum over the cases")
    p.add_argument("--margin", type=_float, default=0.05, help="thresholds tightened by this fraction in the search")
    p.add_argument("--gimbal-limit-deg", type=_positive_float, default=None, help="also require peak |u| below this")
    p.add_argument("--derivative", choices=("error", "measurement", "both"), default=None,
                   help="derivative mode(s) to search (default: the scenario's)")
    p.add_argument("--tune-filter", action="store_true", help="also search the derivative filter time constant")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", metavar="DIR")
    p.add_argument("--overwrite", action="store_true", help="replace the results already in --out (refused otherwise)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_tune)

    p = sub.add_parser("linear", help="the analytic linear model: matrices, transfer functions, Routh, poles, margins")
    _add_scenario_args(p)
    p.add_argument("--json", action="store_true")
    p.add_argument("--plots", action="store_true",
                   help="also draw bode.png (margins marked), root_locus.png (Kp swept), nyquist.png and step.png "
                        "(the linear model beside MuJoCo)")
    p.add_argument("--out", metavar="DIR", help="with --plots: output folder (default runs/<timestamp>/)")
    p.add_argument("--overwrite", action="store_true", help="replace the plots already in --out")
    p.set_defaults(func=cmd_linear)

    p = sub.add_parser("paper", help="the paper's Table 2 claims beside this simulation and the linear model")
    p.set_defaults(func=cmd_paper)

    p = sub.add_parser("bench", help="simulation speed against a plain mj_step loop, in one run")
    _add_scenario_args(p, gains=False)
    p.add_argument("--repeats", type=int, default=3, help="best of N (default 3)")
    p.add_argument("--quick", action="store_true", help="skip the 10 s paced FlightGear timing and the campaign")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_bench)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    try:
        return _main(argv)
    finally:
        _forget_handled_interrupt()


def _forget_handled_interrupt() -> None:
    """Clear CPython's record of an unhandled Ctrl-C, which is stale once :func:`main` returns.

    CPython (3.11) sets that record whenever a ``KeyboardInterrupt`` leaves code run by
    ``exec``/``eval`` of a string (a dataclass or named tuple being made during a lazy import does
    this), even if the interrupt is then caught; at exit it kills the process with SIGINT (status
    -2, no traceback) instead of the exit code :func:`main` returned. The next string run by
    ``exec`` resets it."""
    exec("None")  # noqa: S102 - a constant: nothing but the interpreter's bookkeeping runs


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ConfigError, OutputError, RecordingError) as exc:
        print(f"mpbft: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except CompiledLawsError as exc:
        print(f"mpbft: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_UNAVAILABLE
    except MpbftError as exc:
        print(f"mpbft: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print("mpbft: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as exc:  # a file or socket the package did not wrap: still one line, still an input problem
        from .files import describe_os_error

        where = f" {exc.filename!r}" if getattr(exc, "filename", None) else ""
        print(f"mpbft: error:{where} {describe_os_error(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except Exception as exc:  # noqa: BLE001 - a bug: one line for the user, the traceback on request
        if os.environ.get("MPBFT_DEBUG"):
            raise
        print(f"mpbft: internal error: {type(exc).__name__}: {_one_line(exc)} (a bug: please report it; "
              "MPBFT_DEBUG=1 shows the traceback)", file=sys.stderr)
        return EXIT_INTERNAL


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text if len(text) <= 600 else text[:580] + " ..."


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
