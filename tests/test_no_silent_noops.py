"""No silent no-ops (issue 25): a setting that changes nothing says so (or, --strict, is refused), two
values for one field are refused naming both, and a pitch-step flight that reaches the ground
stops there with the reason."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import mpbft_mj as mp
from mpbft_mj.cli import main
from mpbft_mj.engine import GROUND_STOP, Engine

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("setting, table", [("wind.speed_m_s=10", "wind"), ("actuator.rate_limit_deg_s=20", "actuator"),
                                            ("sensor.noise_deg=0.1", "sensor")])
def test_a_field_of_a_disabled_table_warns_once_and_strict_refuses_it(setting, table, tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["flight-test", "--set", setting, "--duration", "2", "--no-plots", "--json", "--out", str(out)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mpbft: warning: ") and f"[{table}] is disabled" in err[0]
    assert f"{table}.enabled = true" in err[0] and setting.split("=")[0] in err[0]
    assert (out / "metrics.json").exists()  # the flight flew: a warning, not an error
    strict = tmp_path / "s"
    assert main(["flight-test", "--set", setting, "--strict", "--out", str(strict)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--strict" in err[0] and not strict.exists()


def test_a_scenario_file_with_a_disabled_tables_field_warns(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text("[wind]\nenabled = false\nspeed_m_s = 6.0\n[actuator]\nlag_time_constant_s = 0.05\n")
    assert main(["linear", "--config", str(f)]) == 0
    err = capsys.readouterr().err
    assert "wind.speed_m_s = 6.0 is set, but [wind] is disabled" in err
    assert "actuator.lag_time_constant_s = 0.05 is set, but [actuator] is disabled" in err


def test_a_controller_field_the_law_does_not_read_warns(capsys):
    ss = ["--set", "controller.type='statespace'", "--set", "controller.num=[1.0]", "--set", "controller.den=[1.0, 1.0]"]
    assert main(["linear", "--kp", "20", *ss]) == 0
    assert "controller.kp = 20.0 is set, but controller.type = 'statespace' does not read it" in capsys.readouterr().err
    assert main(["linear", "--set", "controller.roll_kp=100"]) == 0  # the planar vehicle has no roll loop
    assert "the roll loop flies on the 6-DOF vehicle only" in capsys.readouterr().err


@pytest.mark.parametrize("argv, needle", [
    (["--kp", "30", "--set", "controller.kp=20"], "--kp 30.0 and --set controller.kp=20 both set controller.kp"),
    (["--set", "controller.kd=1", "--kd", "2"], "--kd 2.0 and --set controller.kd=1 both set controller.kd"),
    (["--set", "controller.kp=20", "--set", "controller.kp=30"], "--set controller.kp=20 and --set controller.kp=30 both"),
    (["--duration", "4", "--set", "sim.duration_s=3"], "both set simulation.duration_s"),
    (["--set", "sim.duration_s=3", "--set", "simulation.duration_s=4"], "both set simulation.duration_s"),
])
def test_two_values_for_one_field_are_refused_naming_both(argv, needle, tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["flight-test", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1
    assert not out.exists() or not any(out.iterdir())


def test_dispersing_a_field_that_changes_nothing_is_refused(tmp_path, capsys):
    f = tmp_path / "mc.toml"
    f.write_text('[[dispersion]]\nparameter = "wind.speed_m_s"\ndistribution = "uniform"\nlow = 0.0\nhigh = 10.0\n')
    assert main(["monte-carlo", "--config", str(f), "--runs", "4", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "dispersing it would change nothing: [wind] is disabled" in err


def test_the_shipped_scenarios_and_examples_set_nothing_that_is_inert(capsys):
    files = sorted((ROOT / "assets" / "scenarios").glob("*.toml")) + sorted((ROOT / "scripts").rglob("*.toml"))
    assert len(files) >= 10
    for f in files:
        data = mp.config.read_toml(f, "file")
        data.pop("dispersion", None), data.pop("case", None)
        sc = mp.Scenario.from_dict(data, source=str(f))
        given = {f"{t}.{k}": v for t, fields in data.items() if isinstance(fields, dict) for k, v in fields.items()}
        assert sc.inert_settings(given) == [], f


def test_the_python_api_warns_of_an_inert_setting():
    sc = mp.load_scenario("pitch-step").with_values({"wind.speed_m_s": 8.0, "simulation.duration_s": 1.5})
    with pytest.warns(mp.InertSettingWarning, match=r"\[wind\] is disabled"):
        mp.fly(sc)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mp.fly(mp.load_scenario("pitch-step").with_values({"simulation.duration_s": 1.5}))


def _low(altitude_m: float, **more):
    return mp.load_scenario("pitch-step").with_values({"initial.altitude_m": altitude_m, **more})


def test_a_pitch_step_that_reaches_the_ground_stops_there_with_the_speed_it_flew_in_at(tmp_path, capsys):
    with pytest.raises(mp.SimulationDiverged, match=GROUND_STOP) as exc:
        mp.fly(_low(200.0))
    tr = exc.value.trace
    assert not tr.complete and tr.stop_reason.startswith(GROUND_STOP)
    # the run ends at the first sample at or below the ground (the trace holds the samples before
    # it, as for a diverged flight). The vehicle flies in free of contact (pitch steps never touch
    # the ground), so the speed is the free flight's: the last recorded speed one period on.
    from mpbft_mj.physics.model import build

    foot = build(_low(200.0)).foot_depth_m
    period = tr.scenario.sim.control_period_s
    assert 0.0 < tr.altitude_m[-1] - foot < abs(tr.vz_m_s[-1]) * period
    t_hit = float(tr.stop_reason.split("t = ")[1].split(" s,")[0])
    speed = float(tr.stop_reason.split(" s, ")[1].split(" m/s")[0])
    assert t_hit == pytest.approx(tr.t_s[-1] + period, abs=1e-9)
    accel = (tr.vz_m_s[-1] - tr.vz_m_s[-2]) / period
    assert speed == pytest.approx(abs(tr.vz_m_s[-1] + accel * period), rel=1e-4) and speed > 30.0
    # the command line: exit 1, the reason on one line, the partial results written
    out = tmp_path / "o"
    assert main(["flight-test", "--set", "initial.altitude_m=200", "--no-plots", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "hit the ground at t = " in err and "m/s down" in err
    m = json.loads((out / "metrics.json").read_text())
    assert m["complete"] is False and m["stop_reason"].startswith(GROUND_STOP)


def test_a_pitch_step_stops_at_the_ground_alike_alone_and_in_a_batch_with_landings():
    flights = [_low(200.0), _low(150.0), mp.load_scenario("pitch-step").with_values({"simulation.duration_s": 6.0}),
               mp.load_scenario("landing").with_values({"initial.altitude_m": 60.0, "initial.vertical_speed_m_s": -10.0,
                                                         "simulation.duration_s": 6.0})]
    flights = [f.with_values({"simulation.duration_s": 6.0}) for f in flights]
    batch = Engine(flights).run()
    for sc, tr in zip(flights[:3], batch):
        alone = Engine([sc]).run()[0]
        assert tr.stop_reason == alone.stop_reason and len(tr) == len(alone)
        np.testing.assert_array_equal(tr.theta_rad, alone.theta_rad)
        np.testing.assert_array_equal(tr.vz_m_s, alone.vz_m_s)
    assert [t.complete for t in batch[:3]] == [False, False, True]
    assert all(t.stop_reason.startswith(GROUND_STOP) for t in batch[:2])
