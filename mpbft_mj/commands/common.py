"""What every command shares: the exit codes, the one-line usage errors, the scenario options
(``--config``, ``--scenario``, ``--set``, the gains, ``--strict``) and how they make the scenario.
"""

from __future__ import annotations

import argparse
import sys

from ..errors import ConfigError

EXIT_OK = 0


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
    from ..assets import scenario_path
    from ..config import Scenario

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
        from ..gnc.sil import parse_address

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
    from ..config import read_toml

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
    from ..assets import builtin_scenarios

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


EXIT_FAILED = 1  # the run failed (an error that is not the input's)


EXIT_USAGE = 2  # bad input: one line naming the bad value


EXIT_INTERRUPTED = 130  # Ctrl-C


def _one_line(exc: BaseException) -> str:
    """An error's text on one line (at most about 600 characters)."""
    text = " ".join(str(exc).split())
    return text if len(text) <= 600 else text[:580] + " ..."


def _interrupted_with_results(whole: bool, out_dir) -> int:
    """A flight test's Ctrl-C on stderr, naming the folder of the set it left (whole: it came as the
    set was written, which was finished first; else partial); the exit code."""
    where = f"the results were complete and are in {out_dir}/" if whole else f"partial results in {out_dir}"
    print(f"mpbft: interrupted; {where}", file=sys.stderr)
    return EXIT_INTERRUPTED
