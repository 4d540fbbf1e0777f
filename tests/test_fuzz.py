"""Property-based fuzzing (hypothesis) of every input file and flag, through the real command line.

The shipped scenario, campaign and robustness files are mutated (values replaced by hostile ones:
huge, tiny, negative, non-finite, wrong types, deep nesting, tables where numbers belong and the
other way round, unknown and deleted keys) and flown by every command; flags get hostile values
too. For every input the command must:

* exit 0 (done), 1 (a flight that stopped, said in one line) or 2 (bad input: exactly one line on
  stderr naming it), never anything else (70 is the package's own "internal error");
* never print a traceback, never hang (a watchdog alarm fails the example after ``HANG_S``);
* leave the earlier results in the output folder intact unless ``--overwrite`` was given and the
  run went ahead.

Profiles: ``make test`` runs a fast, derandomised one (``MPBFT_FUZZ_EXAMPLES``, default 24 per
test); the long one is ``MPBFT_FUZZ_EXAMPLES=2000 MPBFT_FUZZ_RANDOM=1 pytest tests/test_fuzz.py``
(README, "Testing").
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import os
import signal
import tomllib
from pathlib import Path
from typing import Any

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, event, given, reject, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from mpbft_mj.assets import scenario_path  # noqa: E402
from mpbft_mj.cli import main  # noqa: E402

EXAMPLES = int(os.environ.get("MPBFT_FUZZ_EXAMPLES", "24"))
HANG_S = 120
SETTINGS = settings(max_examples=EXAMPLES, deadline=None, derandomize=not os.environ.get("MPBFT_FUZZ_RANDOM"),
                    database=None, suppress_health_check=list(HealthCheck), print_blob=True)
SENTINEL = '{"earlier": "results"}\n'


class Hang(BaseException):
    """Raised by the watchdog: the command did not finish in HANG_S."""


# --------------------------------------------------------------------------------------------
# TOML out (tomllib only reads): inline tables and arrays can nest to any depth


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string of printable BMP text is a TOML basic string
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def to_toml(data: dict[str, Any]) -> str:
    return "\n".join(f"{json.dumps(str(k))} = {_toml_value(v)}" for k, v in data.items()) + "\n"


# --------------------------------------------------------------------------------------------
# what is mutated

def _load(name: str, **tweaks: Any) -> dict[str, Any]:
    data = tomllib.loads(scenario_path(name).read_text())
    for path, value in tweaks.items():
        section, key = path.split(".")
        data.setdefault(section, {})[key] = value
    return data


# short flights keep the fast profile fast; the mutations may change these too
BASES = {
    "pitch-step": ("scenario", _load("pitch-step", **{"simulation.duration_s": 3.0})),
    "windy-pitch-step": ("scenario", _load("windy-pitch-step", **{"simulation.duration_s": 3.0})),
    "six-dof": ("scenario", _load("six-dof", **{"simulation.duration_s": 3.0})),
    "landing": ("scenario", _load("landing")),
    "launch": ("scenario", _load("launch")),
    "monte-carlo": ("campaign", _load("monte-carlo", **{"simulation.duration_s": 6.0})),  # its disturbance is at 5 s
    "landing-monte-carlo": ("campaign", _load("landing-monte-carlo")),
    "robustness": ("robustness", {
        **_load("pitch-step", **{"simulation.duration_s": 3.0}),
        "case": [{"name": "heavy", "scale": {"vehicle.inertia_yy_kg_m2": 1.2}},
                 {"name": "stiff", "set": {"controller.kp": 20.0}},
                 {"name": "kicked", "disturbance": [{"kind": "pulse", "start_s": 1.5, "magnitude_n_m": 50.0,
                                                     "duration_s": 0.1}]}],
    }),
}

HOSTILE_NUMBERS = [0, -1, 1, 2, -0.0, 0.5, 3.0, 1e308, -1e308, 1e-300, 5e-324, math.inf, -math.inf, math.nan,
                   2**63 - 1, 2**64, -(2**63), 2**32, 2**32 - 1, 1e9, 1e10, 0.0010000001, 1e-6, 89.999, 90.0, 1e6]
HOSTILE_OTHER = ["", " ", "x" * 300, "pitch-step", "RK4", "none", "\u00e9\u00e8", "a/b", "..", True, False, [], [1, 2],
                 {}, {"a": 1}, [[[[[[1]]]]]], {"a": {"b": {"c": {"d": {}}}}}]


def _deep(n: int) -> Any:
    v: Any = 1
    for i in range(n):
        v = [v] if i % 2 else {"x": v}
    return v


hostile = st.one_of(st.sampled_from(HOSTILE_NUMBERS), st.sampled_from(HOSTILE_OTHER).map(copy.deepcopy),
                    st.integers(min_value=5, max_value=400).map(_deep),
                    st.floats(allow_nan=True, allow_infinity=True),
                    st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=12))


def _leaves(data: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix] if prefix else []
    if isinstance(data, dict):
        for k, v in data.items():
            out += _leaves(v, prefix + (k,))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            out += _leaves(v, prefix + (i,))
    return out


def _set(data: Any, path: tuple, value: Any, delete: bool = False) -> None:
    for p in path[:-1]:
        data = data[p]
    if delete:
        del data[path[-1]]
    else:
        data[path[-1]] = value


@st.composite
def mutated(draw, kinds: tuple[str, ...]) -> tuple[str, str, dict]:
    name = draw(st.sampled_from([n for n, (k, _) in BASES.items() if k in kinds]))
    kind, base = BASES[name]
    data = json.loads(json.dumps(base))
    for _ in range(draw(st.integers(min_value=1, max_value=3))):
        leaves = _leaves(data)
        action = draw(st.sampled_from(["replace", "replace", "perturb", "perturb", "perturb", "delete", "unknown", "wrap"]))
        if action == "unknown" or not leaves:
            target = draw(st.sampled_from([()] + [p for p in leaves if isinstance(_get(data, p), dict)]))
            _get(data, target)[draw(st.sampled_from(["bogus", "Duration_s", "kp ", "seed"]))] = draw(hostile)
            continue
        path = draw(st.sampled_from(leaves))
        if action == "delete":
            _set(data, path, None, delete=True)
        elif action == "wrap":
            _set(data, path, [_get(data, path)])
        elif action == "perturb":  # odd but often valid: the flight itself gets exercised
            old = _get(data, path)
            if isinstance(old, (int, float)) and not isinstance(old, bool):
                factor = draw(st.sampled_from([0.0, 0.01, 0.5, 0.9, 1.1, 2.0, 10.0, 100.0, -1.0]))
                _set(data, path, type(old)(old * factor) if isinstance(old, float) else int(old * factor))
            else:
                _set(data, path, draw(hostile))
        else:
            _set(data, path, draw(hostile))
    return name, kind, data


def _get(data: Any, path: tuple) -> Any:
    for p in path:
        data = data[p]
    return data


# --------------------------------------------------------------------------------------------
# running a command


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()

    def alarm(_signum, _frame):
        raise Hang(f"no answer within {HANG_S} s: {argv}")

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(HANG_S)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main(argv)
            except SystemExit as exc:  # argparse
                code = exc.code if isinstance(exc.code, int) else 2
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    return code, out.getvalue(), err.getvalue()


def check(code: int, err: str, argv: list[str]) -> None:
    lines = [line for line in err.splitlines() if line.strip()]
    with contextlib.suppress(hypothesis.errors.InvalidArgument):  # outside a hypothesis test
        event(f"{argv[0]} exit {code}")
    assert "Traceback" not in err, (argv, err)
    assert code in (0, 1, 2), (code, argv, err)
    if code == 2:
        assert len(lines) == 1 and "error" in lines[0], (argv, err)
    if code == 1:
        assert len(lines) == 1 and ("stopped" in lines[0] or "diverged" in lines[0] or "MuJoCo" in lines[0]), (argv, err)


def _prepared_out(tmp: Path, earlier: bool) -> Path:
    out = tmp / "out"
    if earlier:
        out.mkdir()
        (out / "metrics.json").write_text(SENTINEL)
    return out


def _command(kind: str, config: Path, out: Path, overwrite: bool) -> list[str]:
    extra = ["--overwrite"] if overwrite else []
    if kind == "scenario":
        return ["flight-test", "--config", str(config), "--no-plots", "--out", str(out), *extra]
    if kind == "campaign":
        return ["monte-carlo", "--config", str(config), "--runs", "3", "--workers", "1", "--json", "--out", str(out),
                *extra]
    return ["robustness", "--config", str(config), "--cases", "paper", "--no-recordings", "--json", "--out", str(out),
            *extra]


@SETTINGS
@given(case=mutated(("scenario", "campaign", "robustness")), earlier=st.sampled_from([False, False, False, True]),
       overwrite=st.booleans())
def test_mutated_input_files_never_crash_hang_or_lose_results(tmp_path_factory, case, earlier, overwrite):
    name, kind, data = case
    tmp = tmp_path_factory.mktemp("fuzz")
    config = tmp / f"{name}.toml"
    try:
        text = to_toml(data)
    except RecursionError:
        reject()  # too deep for the test's own TOML writer: not an input for the bench
    config.write_text(text, encoding="utf-8")
    out = _prepared_out(tmp, earlier)
    argv = _command(kind, config, out, overwrite)
    code, _stdout, err = run_cli(argv)
    check(code, err, argv)
    if earlier and (not overwrite or code == 2):
        assert (out / "metrics.json").read_text() == SENTINEL, (argv, err)
    if kind == "scenario" and code in (0, 1):
        metrics = json.loads((out / "metrics.json").read_text())  # a whole, readable result set
        assert metrics["complete"] is (code == 0)
    if kind == "scenario" and code == 2 and not earlier:
        assert not out.exists() or not any(out.iterdir()), (argv, err)  # refused before writing anything
    # the linear model of the same file: same rules
    if kind == "scenario":
        argv = ["linear", "--config", str(config), "--json"]
        code, _stdout, err = run_cli(argv)
        check(code, err, argv)


FLAG_VALUES = ["", "-1", "0", "1", "2", "3.5", "1e9", "1e308", "inf", "-inf", "nan", "4294967296", "99999999999999999999",
               "x", "a" * 300, "/nonexistent/dir/file", "127.0.0.1:1", "[::1]:70000", "xn--ab-.com", "\u00e9", "..", "-"]

FLAGS = {
    "flight-test": ["--duration", "--kp", "--ki", "--kd", "--integrator", "--scenario", "--config", "--out",
                    "--flightgear", "--realtime-factor", "--connect"],
    "monte-carlo": ["--runs", "--seed", "--batch-size", "--workers", "--rerun-sample", "--config", "--out",
                    "--scheduler", "--sil", "--sil-timeout", "--sil-client"],
    "linear": ["--kp", "--ki", "--kd", "--scenario", "--config"],
    "replay": ["--csv"],
    "flightgear-command": ["--port", "--telnet-port", "--scenario", "--time-of-day"],
    "flightgear-model": ["--out", "--scenario"],
    "robustness": ["--kp", "--cases", "--set", "--config", "--out"],
}


@SETTINGS
@given(command=st.sampled_from(sorted(FLAGS)), data=st.data())
def test_hostile_flag_values_are_one_line_errors_or_run(tmp_path_factory, command, data):
    tmp = tmp_path_factory.mktemp("flags") / "cwd" / "here"
    tmp.mkdir(parents=True)
    flags = data.draw(st.lists(st.sampled_from(FLAGS[command]), min_size=1, max_size=2, unique=True))
    argv = [command]
    if command == "replay":
        argv.append(data.draw(st.sampled_from(["", str(tmp / "missing.rrd"), str(tmp)])))
    if command == "monte-carlo" and "--runs" not in flags:
        argv += ["--runs", "2", "--workers", "1"]
    if command in ("flight-test",) and "--duration" not in flags:
        argv += ["--duration", "2"]
    for flag in flags:
        argv += [flag, data.draw(st.sampled_from(FLAG_VALUES))]
    if "--out" not in flags and command in ("flight-test", "monte-carlo", "robustness", "flightgear-model"):
        argv += ["--out", str(tmp / "out")]
    if command == "robustness" and "--cases" not in flags:
        argv += ["--cases", "paper", "--no-recordings"]
    if command == "flight-test" and "--flightgear" in flags:
        argv += ["--realtime-factor", "1000"] if "--realtime-factor" not in flags else []
    cwd = os.getcwd()
    os.chdir(tmp)  # relative paths among the hostile values ('x', '..', '-') land in the temporary folder
    try:
        code, _stdout, err = run_cli(argv)
    finally:
        os.chdir(cwd)
    check(code, err, argv)


def test_tune_refuses_bad_flags_before_searching(tmp_path):
    for flag, value in (("--margin", "nan"), ("--margin", "0.7"), ("--seed", "-1"), ("--seed", "4294967296"),
                        ("--gimbal-limit-deg", "inf"), ("--config", str(tmp_path / "missing.toml"))):
        code, _out, err = run_cli(["tune", flag, value, "--out", str(tmp_path / "o")])
        check(code, err, [flag, value])
        assert code == 2
