"""``mpbft flight-test``, ``replay``, ``flightgear-command`` and ``flightgear-model``: one flight,
its recording, and FlightGear.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from ..config import INTEGRATORS
from ..errors import ConfigError, InterruptedAfterWriting
from .common import (EXIT_FAILED, EXIT_OK, EXIT_REQUIREMENTS, _add_flightgear_args,
                     _add_scenario_args, _add_sil_args, _float, _interrupted_with_results, _load_scenario, _one_line)


def cmd_flight_test(args: argparse.Namespace) -> int:
    from ..files import prepare_out_dir
    from ..runner import RecordingOptions, recording_beside, run_flight_test
    from ..sinks.report import format_report

    scenario = _load_scenario(args)
    from ..gnc.guidance import check_reach

    check_reach(scenario)  # a guided landing that cannot make the pad: refused before a folder exists
    connect = args.connect
    if connect:
        from ..sinks.rerun_sink import normalise_address, viewer_unreachable

        problem = viewer_unreachable(normalise_address(connect))  # a bad address is an input error, before flying
        if problem:  # the flight and its files go on; the live view would only wait for nothing, then fail
            line = f"--connect {connect}: no Rerun viewer answers ({problem})"
            if getattr(args, "strict", False):
                raise ConfigError(f"{line} (--strict)")
            print(f"mpbft: warning: {line}; flying without the live view (run.rrd is written as always)", file=sys.stderr)
            connect = None
    stream = None
    if args.flightgear:
        from ..sinks.flightgear import FlightGearStream

        stream = FlightGearStream(args.flightgear, scenario, realtime_factor=args.realtime_factor)
    elif args.realtime_factor != 1.0:
        raise ConfigError("--realtime-factor needs --flightgear (runs are not paced otherwise)")
    recording = RecordingOptions(spawn=args.spawn, connect=connect)
    if recording.enabled and not recording_beside(recording):
        # the Rerun SDK (about 0.3 s of imports) before the folder exists, so that a Ctrl-C meanwhile
        # is not lost in an import (encoded beside the flight, the recording imports it in its own process)
        from ..sinks import rerun_sink  # noqa: F401
    out_dir, interrupted = None, False
    try:
        out_dir = prepare_out_dir(args.out, overwrite=args.overwrite)  # refused before flying
        outcome = run_flight_test(
            scenario, out_dir, plots=not args.no_plots,
            recording=recording, flightgear=stream,
            progress=True if args.progress else None,
        )
    except InterruptedAfterWriting as exc:  # Ctrl-C while the set was written: it was finished first
        outcome, interrupted = exc.outcome, True
    except KeyboardInterrupt:
        return _interrupted_before_the_run(args, scenario, out_dir)
    finally:
        if stream is not None:
            stream.close()
            print(stream.stats.summary(), file=sys.stderr)
    if interrupted or outcome.error is not None:
        if args.json:  # a JSON document whatever happened: the metrics.json written (incomplete, or whole)
            print(outcome.paths["metrics"].read_text(encoding="utf-8"), end="")
        if interrupted or isinstance(outcome.error, KeyboardInterrupt):
            return _interrupted_with_results(outcome.result is not None, out_dir)
        print(f"mpbft: flight stopped: {_one_line(outcome.error)}; partial results in {out_dir}", file=sys.stderr)
        return EXIT_FAILED
    result = outcome.result
    passed = result.passed if hasattr(result, "passed") else result.verdict.overall
    if args.json:
        print(json.dumps(result.to_json(), indent=2))
    elif scenario.mode != "pitch-step":
        from ..sinks.report import format_vertical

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


def _interrupted_before_the_run(args: argparse.Namespace, scenario: Any, out_dir: Path | None) -> int:
    """Ctrl-C in the instant between creating the folder and starting the run: the folder gets the
    set of a run that had not started, and the one line names it (raised again where no folder is
    known yet, or where it holds an earlier set that the run had not yet replaced)."""
    from ..runner import interrupted_before_flight

    folder = out_dir if out_dir is not None else Path(args.out) if args.out else None
    if folder is None or not folder.is_dir() or (folder / "metrics.json").exists():
        raise KeyboardInterrupt
    _empty, paths = interrupted_before_flight(scenario, folder)
    if args.json:
        print(paths["metrics"].read_text(encoding="utf-8"), end="")
    return _interrupted_with_results(False, folder)


def cmd_replay(args: argparse.Namespace) -> int:
    from ..sinks.rerun_replay import read_recording

    flight = read_recording(args.recording)
    did = mismatch = False
    if args.csv is not None:
        from ..sinks.report import write_csv_table

        if not args.csv.strip():
            raise ConfigError("--csv '': give the path of the CSV file to write")
        header, data = flight.csv_table()
        write_csv_table(header, data, Path(args.csv))
        print(f"wrote {len(data)} samples to {args.csv}")
        did = True
    if args.metrics:
        from ..sinks.rerun_replay import replay_report

        text, differ = replay_report(flight)
        print(text)
        if differ:  # the recording does not hold what its own metrics say: exit non-zero (after the rest)
            mismatch = True
        did = True
    if args.spawn:
        import subprocess

        subprocess.Popen([sys.executable, "-m", "rerun", str(flight.path)], start_new_session=True)
        print(f"opened {flight.path} in the Rerun viewer")
        did = True
    if args.flightgear:
        from ..runner import _stream_progress
        from ..sinks.flightgear import SIX_DOF_CHANNELS, FlightGearStream, samples_from_arrays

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
    if mismatch:
        print(f"mpbft: {flight.path}: the metrics recomputed from the recording differ from the ones stored in it",
              file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


def cmd_flightgear_command(args: argparse.Namespace) -> int:
    import shlex

    from ..sinks.flightgear import TESTED_FLIGHTGEAR_VERSIONS, fgfs_command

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
    from ..assets import assets_dir
    from ..physics.model import build, vehicle_drawing
    from ..sinks.fg_model import write_aircraft

    out = args.out if args.out is not None else assets_dir() / "flightgear"
    scenario = _load_scenario(args)
    files = write_aircraft(scenario, out, vehicle_drawing(build(scenario)))
    print("wrote " + ", ".join(str(p) for p in files.values()))
    return EXIT_OK


def add_parsers(sub: Any) -> None:
    """Declare flight-test, replay, flightgear-command, flightgear-model on the subparsers ``sub``."""
    _parser_flight_test(sub)
    _parser_replay(sub)
    _parser_flightgear_command(sub)
    _parser_flightgear_model(sub)


def _parser_flight_test(sub: Any) -> None:
    """``mpbft flight-test``'s options."""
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


def _parser_replay(sub: Any) -> None:
    """``mpbft replay``'s options."""
    p = sub.add_parser("replay", help="read a flight recording (run.rrd) back")
    p.add_argument("recording", metavar="RUN.rrd")
    p.add_argument("--metrics", action="store_true", help="recompute the requirements table from the recording")
    p.add_argument("--csv", metavar="OUT.csv", help="export the recorded series (trace.csv columns)")
    p.add_argument("--spawn", action="store_true", help="open the recording in the Rerun viewer")
    _add_flightgear_args(p)
    p.set_defaults(func=cmd_replay)


def _parser_flightgear_command(sub: Any) -> None:
    """``mpbft flightgear-command``'s options."""
    p = sub.add_parser("flightgear-command", help="print the fgfs command line that shows our stream")
    _add_scenario_args(p, gains=False)
    p.add_argument("--port", type=int, default=5502, help="UDP port FlightGear listens on (default 5502)")
    p.add_argument("--telnet-port", type=int, default=None, help="also open FlightGear's telnet property server")
    p.add_argument("--time-of-day", default="noon", choices=("real", "dawn", "morning", "noon", "afternoon", "dusk",
                                                             "evening", "midnight"))
    p.add_argument("--headless", action="store_true", help="add the flags for a headless run (no sound, no splash)")
    p.set_defaults(func=cmd_flightgear_command)


def _parser_flightgear_model(sub: Any) -> None:
    """``mpbft flightgear-model``'s options."""
    p = sub.add_parser("flightgear-model", help="regenerate the FlightGear aircraft from the MJCF geometry")
    _add_scenario_args(p, gains=False)
    p.add_argument("--out", metavar="DIR", help="folder for mpbft-rocket/ (default assets/flightgear)")
    p.set_defaults(func=cmd_flightgear_model)
