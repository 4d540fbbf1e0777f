"""The command line: outputs of a flight test, and bad input as one line + exit 2."""

from __future__ import annotations

import argparse
import csv
import json
import math

import pytest

from mpbft_mj.cli import main
from mpbft_mj.evaluation.metrics import METRIC_KEYS


def run_cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_flight_test_writes_metrics_trace_and_plots(tmp_path, capsys):
    code, out, err = run_cli(capsys, "flight-test", "--out", str(tmp_path), "--duration", "6")
    assert code == 0, err
    assert "rise time" in out and "cross-check" in out and str(tmp_path) in out
    with open(tmp_path / "trace.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:8] == ["t_s", "theta_deg", "theta_ref_deg", "q_deg_s", "u_rad", "moment_nm", "altitude_m", "vz_m_s"]
    assert "nozzle_rad" in rows[0] and "mass_kg" in rows[0]  # every recorded channel
    assert len(rows) == 1 + 6001
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    for key in METRIC_KEYS + ("thresholds", "passed", "cross_check", "parameters"):
        assert key in metrics
    assert metrics["cross_check"]["max_abs_error_deg"] < 0.05
    assert metrics["passed"]["overall"] is False and metrics["settling_time_s"] is None
    assert metrics["gimbal_limit_exceeded"] is True
    # the trace and metrics agree: steady-state error is the last row's command minus pitch
    last = [float(x) for x in rows[-1]]
    assert metrics["steady_state_error_deg"] == pytest.approx(abs(last[2] - last[1]), rel=1e-12)
    assert (tmp_path / "pitch.png").stat().st_size > 10_000
    assert (tmp_path / "error_control.png").stat().st_size > 10_000


def test_json_output_and_gain_overrides(tmp_path, capsys):
    code, out, _ = run_cli(capsys, "flight-test", "--out", str(tmp_path), "--duration", "4", "--kp", "20",
                           "--ki", "4", "--kd", "6", "--json", "--no-plots")
    assert code == 0
    data = json.loads(out)
    assert data["parameters"]["controller"]["kp"] == 20.0
    assert not (tmp_path / "pitch.png").exists()


def _one_line_error(code, err, *needles):
    assert code == 2
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    for n in needles:
        assert n in lines[0], lines[0]
    assert "Traceback" not in err


@pytest.mark.parametrize(
    "toml, needles",
    [
        ("[vehicle]\ninertia_yy_kg_m2 = -4250.0\n", ("inertia_yy_kg_m2", "-4250", "> 0")),
        ("[vehicle]\nmass = 2500.0\n", ("'mass'", "mass_kg")),
        ("[simulation]\nphysics_dt_s = 0.001\ncontrol_period_s = 0.0025\n", ("control_period_s", "whole multiple")),
        ("[controller]\nderivative_on = 'setpoint'\n", ("derivative_on", "error, measurement")),
        ("[simulation\n", ("not valid TOML",)),
    ],
)
def test_bad_scenario_files_are_one_line_errors(tmp_path, capsys, toml, needles):
    f = tmp_path / "bad.toml"
    f.write_text(toml)
    code, _, err = run_cli(capsys, "flight-test", "--config", str(f), "--out", str(tmp_path / "o"))
    _one_line_error(code, err, *needles)
    assert not (tmp_path / "o").exists()  # nothing written for bad input


def test_nan_gain_is_a_one_line_error(tmp_path, capsys):
    code, _, err = run_cli(capsys, "flight-test", "--kp", "nan", "--out", str(tmp_path / "o"))
    _one_line_error(code, err, "kp", "nan", "finite")


def test_unwritable_output_folder_is_a_one_line_error(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    code, _, err = run_cli(capsys, "flight-test", "--out", str(blocker / "sub"))
    _one_line_error(code, err, "output folder", str(blocker / "sub"))


def test_missing_config_and_bad_arguments_are_one_line_errors(tmp_path, capsys):
    code, _, err = run_cli(capsys, "flight-test", "--config", str(tmp_path / "none.toml"))
    _one_line_error(code, err, "does not exist")
    with pytest.raises(SystemExit) as info:
        main(["flight-test", "--kp", "twelve"])
    _, err = capsys.readouterr()
    _one_line_error(info.value.code, err, "--kp", "twelve")


def test_diverging_flight_keeps_its_partial_results(tmp_path, capsys):
    code, _, err = run_cli(capsys, "flight-test", "--kp", "2000", "--out", str(tmp_path), "--duration", "6")
    assert code == 1 and len(err.strip().splitlines()) == 1 and "partial results" in err
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["complete"] is False and "left the" in metrics["stop_reason"]
    rows = (tmp_path / "trace.csv").read_text().splitlines()
    assert len(rows) - 1 == metrics["samples_recorded"] > 1000


def test_linear_command_prints_the_model(capsys):
    code, out, _ = run_cli(capsys, "linear")
    assert code == 0
    assert "4250 s^3 + 59985 s^2 + 201350 s + 920" in out
    assert "Routh-Hurwitz: stable" in out and "phase margin" in out
    code, out, _ = run_cli(capsys, "linear", "--json")
    data = json.loads(out)
    assert data["state_space"]["A"][1][0] == pytest.approx(-57600 / 4250)
    assert not math.isnan(data["margins"]["phase_margin_deg"])


def test_paper_command_shows_claims_beside_computed_values(capsys):
    code, out, _ = run_cli(capsys, "paper")
    assert code == 0
    assert "paper claims" in out and "not reproduced" in out
    assert "3.87" in out  # the claim, quoted as a claim


def test_check_gives_a_documented_exit_code_when_a_requirement_fails(tmp_path, capsys):
    from mpbft_mj.commands.common import EXIT_REQUIREMENTS

    # the paper's gains fail their own requirements: 0 without --check (make run), 3 with it
    assert main(["flight-test", "--duration", "3", "--no-plots", "--out", str(tmp_path / "a")]) == 0
    assert main(["flight-test", "--duration", "3", "--no-plots", "--out", str(tmp_path / "b"), "--check"]) == EXIT_REQUIREMENTS == 3
    capsys.readouterr()
    f = tmp_path / "rb.toml"
    f.write_text("[simulation]\nduration_s = 6.0\n")  # the paper's disturbance case acts at 5 s
    assert main(["robustness", "--config", str(f), "--cases", "paper", "--no-recordings", "--json", "--check",
                 "--out", str(tmp_path / "c")]) == 3


def test_json_is_a_document_also_when_the_flight_stops(tmp_path, capsys):
    code = main(["flight-test", "--set", "controller.kd=1e9", "--set", "controller.derivative_filter_s=0.001",
                 "--duration", "3", "--json", "--out", str(tmp_path / "o")])
    out, err = capsys.readouterr()
    assert code == 1 and len(err.strip().splitlines()) == 1
    doc = json.loads(out)
    assert doc["complete"] is False and "MuJoCo" in doc["stop_reason"]


def test_linear_says_an_infinite_gain_margin_once_and_paper_gives_units(capsys):
    assert main(["linear"]) == 0
    out = capsys.readouterr().out
    assert out.count("infinite") == 1 and "gain margin: infinite (the phase never crosses -180 deg)" in out
    assert main(["paper"]) == 0
    out = capsys.readouterr().out
    assert "18.13 %" in out and "1.314 deg" in out and "rad/s" in out and "0.5025 rad" in out


def test_the_readme_commands_table_lists_every_option():
    from pathlib import Path

    from mpbft_mj.cli import build_parser

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    rows = [line for line in readme.splitlines() if line.startswith("| `mpbft ")]
    sub = next(a for a in build_parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    for name, parser in sub.choices.items():
        text = " ".join(r for r in rows if r.startswith(f"| `mpbft {name}"))
        assert text, f"mpbft {name} has no row in the README's commands table"
        missing = [o for a in parser._actions for o in a.option_strings if o.startswith("--") and o != "--help"
                   and a.help != argparse.SUPPRESS and o not in text]  # a hidden option only refuses, with a hint
        assert not missing, f"mpbft {name}: {missing} not in the README's commands table"


def test_a_long_flight_shows_its_simulated_time_when_asked(tmp_path, capsys):
    # A bar of simulated time on stderr for a flight of LONG_FLIGHT_STEPS or more (on a terminal
    # by itself; --progress asks for it anywhere); stdout keeps the report alone.
    from mpbft_mj.runner import LONG_FLIGHT_STEPS

    duration = LONG_FLIGHT_STEPS / 1000.0  # the default 1 kHz physics
    assert main(["flight-test", "--duration", f"{duration:g}", "--no-plots", "--progress",
                 "--out", str(tmp_path / "a")]) == 0
    out, err = capsys.readouterr()
    assert "sim s" in err and "sim s" not in out
    assert main(["flight-test", "--duration", f"{duration:g}", "--no-plots", "--out", str(tmp_path / "b")]) == 0
    assert "sim s" not in capsys.readouterr().err  # not a terminal, not asked: quiet
