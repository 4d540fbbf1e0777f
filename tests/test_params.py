"""Parameter objects: the paper's Table 1 defaults, validation, and the 1:1 TOML mapping."""

from __future__ import annotations

import math
import re

import dataclasses

import pytest

from mpbft_mj.assets import scenario_path
from mpbft_mj.errors import ConfigError
from mpbft_mj.config import ControllerConfig, Scenario, SimOptions, Vehicle


def test_vehicle_defaults_are_table1_of_the_paper():
    v = Vehicle()
    assert (v.mass_kg, v.inertia_yy_kg_m2, v.thrust_n, v.moment_arm_m) == (2500, 4250, 32000, 1.8)
    assert (v.pitch_damping_n_m_s_rad, v.control_effectiveness_n_m_rad) == (185, 11500)
    assert (v.reference_area_m2, v.drag_coefficient) == (12.6, 0.45)
    assert v.restoring_stiffness_n_m_rad == pytest.approx(57600.0)


def test_parameters_are_frozen():
    with pytest.raises(AttributeError):
        Vehicle().mass_kg = 1.0  # type: ignore[misc]


@pytest.mark.parametrize("bad", [0.0, -4250.0, math.nan, math.inf, "4250", True])
def test_vehicle_rejects_non_physical_values_with_the_name_and_value(bad):
    with pytest.raises(ConfigError, match="inertia_yy_kg_m2"):
        Vehicle(inertia_yy_kg_m2=bad)


@pytest.mark.parametrize("field", ["kp", "ki", "kd"])
def test_gains_reject_nan_and_negative(field):
    with pytest.raises(ConfigError, match=field):
        ControllerConfig(**{field: math.nan})
    with pytest.raises(ConfigError, match=field):
        ControllerConfig(**{field: -1.0})


def test_control_period_must_be_a_whole_multiple_of_the_physics_step():
    SimOptions(physics_dt_s=0.001, control_period_s=0.004)
    with pytest.raises(ConfigError, match="whole multiple"):
        SimOptions(physics_dt_s=0.001, control_period_s=0.0015)
    with pytest.raises(ConfigError, match="whole multiple"):
        SimOptions(physics_dt_s=0.002, control_period_s=0.001)


def test_builtin_scenario_file_maps_onto_the_defaults():
    s = Scenario.from_toml(scenario_path("pitch-step"))
    d = Scenario()
    assert (s.vehicle, s.controller, s.initial, s.command, s.sim, s.thresholds) == (
        d.vehicle, d.controller, d.initial, d.command, d.sim, d.thresholds)


def test_dict_round_trip():
    s = Scenario().with_gains(kp=20.0)
    again = Scenario.from_dict(s.to_dict())
    assert again == s


def test_unknown_key_is_an_error_that_lists_the_valid_ones(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("[vehicle]\nmass = 2500\n")
    with pytest.raises(ConfigError, match=r"unknown key\(s\) 'mass' in \[vehicle\].*mass_kg"):
        Scenario.from_toml(f)
    f.write_text("[vehicel]\nmass_kg = 2500\n")
    with pytest.raises(ConfigError, match="unknown table"):
        Scenario.from_toml(f)


def test_bad_toml_and_missing_file_are_config_errors(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("[vehicle\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        Scenario.from_toml(f)
    with pytest.raises(ConfigError, match="does not exist"):
        Scenario.from_toml(tmp_path / "nope.toml")


def test_unknown_builtin_scenario_lists_the_known_ones():
    with pytest.raises(ConfigError, match="pitch-step"):
        scenario_path("no-such-scenario")


def test_a_step_too_late_to_score_is_an_error():
    from mpbft_mj.config import PitchCommand

    with pytest.raises(ConfigError, match="step_time_s"):
        Scenario(command=PitchCommand(step_time_s=20.0))


@pytest.mark.parametrize("tables, needle", [
    ({"controller": {"kd": 1e308}}, "controller.kd = 1e+308: must be within +/-1e+09"),
    ({"vehicle": {"mass_kg": 2**70}}, "vehicle.mass_kg"),
    ({"simulation": {"physics_dt_s": 1e-300}}, "physics_dt_s = 1e-300: must be within [1e-06, 0.05] s"),
    ({"simulation": {"duration_s": 1e9}}, "at most 1,000,000 samples"),
    ({"simulation": {"control_period_s": 0.0010000001}}, "not a whole multiple of physics_dt_s"),
    ({"simulation": {"duration_s": 20.00001}}, "not a whole number of control periods"),
    ({"actuator": {"enabled": True, "delay_s": 1e6}}, "actuator.delay_s = 1000000.0 is longer than the run"),
    ({"actuator": {"enabled": True, "failure": "stuck", "failure_time_s": 30.0}}, "the failure would never happen"),
    ({"wind": {"enabled": True, "gust_amplitude_m_s": 5.0, "gust_start_s": 25.0}}, "the gust would never blow"),
    ({"disturbance": [{"kind": "step", "start_s": 20.0, "magnitude_n_m": 5.0}]}, "it would never act"),
    ({"sensor": {"enabled": True, "seed": 2**32}}, "sensor.seed = 4294967296: must be an integer within 0..4294967295"),
    ({"wind": {"seed": -1}}, "wind.seed = -1"),
    ({"initial": {"altitude_m": 90000.0}}, "beyond the atmosphere model"),
    ({"command": {"step_deg": 0.0}}, "needs a step to score"),
    ({"vehicle": 5}, "[vehicle] must be a table, got 5"),
    ({"vehicle": [1, 2]}, "[vehicle] must be a table"),
    ({"disturbance": "x"}, "must be an array of tables"),
    ({"controller": {"kp": [[[[[[[[1]]]]]]]]}}, "controller.kp = [[[[...]]]]: expected a number"),
    ({"name": ""}, "scenario.name"),
    ({"name": "a\nb"}, "printable"),
])
def test_hostile_values_are_refused_with_the_field_and_the_limit(tables, needle):
    with pytest.raises(ConfigError) as info:
        Scenario.from_dict(tables)
    assert needle in str(info.value) and "\n" not in str(info.value)


def test_a_deeply_nested_toml_file_is_one_error(tmp_path):
    f = tmp_path / "deep.toml"
    f.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
    with pytest.raises(ConfigError, match="deep.toml"):
        Scenario.from_toml(f)


def test_negative_zero_is_normalised():
    assert math.copysign(1.0, Scenario.from_dict({"initial": {"pitch_rate_deg_s": -0.0}}).initial.pitch_rate_deg_s) == 1.0


def test_with_values_sets_fields_by_their_toml_path_and_validates_once():
    s = Scenario().with_values({"controller.kp": 20, "simulation.duration_s": 5.0, "requirements.overshoot_pct": 12.0,
                                "wind.enabled": True, "wind.speed_m_s": 8.0, "name": "x"})
    assert (s.controller.kp, s.sim.duration_s, s.thresholds.overshoot_pct, s.wind.speed_m_s, s.name) == (20.0, 5.0, 12.0,
                                                                                                         8.0, "x")
    assert s.value("simulation.duration_s") == 5.0 and s.value("controller.kp") == 20.0
    d = Scenario.from_dict({"disturbance": [{"kind": "step", "start_s": 5.0, "magnitude_n_m": 5.0}]})
    assert d.with_values({"disturbance.0.start_s": 3.0}).disturbances[0].start_s == 3.0
    assert Scenario().with_values({}) == Scenario()
    for bad, needle in (({"controller.kpp": 1}, "has no field 'kpp'; valid: kp"), ({"rocket.kp": 1}, "TABLE.FIELD"),
                        ({"disturbance.0.start_s": 1}, "has 0 disturbance(s)"), ({"controller.kp": -1}, "controller.kp"),
                        ({"actuator.lag_s": 0.1}, "renamed: use lag_time_constant_s")):
        with pytest.raises(ConfigError, match=re.escape(needle)):
            Scenario().with_values(bad)


def test_cli_set_changes_any_field(tmp_path, capsys):
    import json

    from mpbft_mj.cli import main

    assert main(["flight-test", "--set", "controller.kp=20", "--set", "simulation.duration_s=3", "--set",
                 "wind.enabled=true", "--set", "wind.turbulence=light", "--no-plots", "--json",
                 "--out", str(tmp_path / "o")]) == 0
    p = json.loads(capsys.readouterr().out)["parameters"]
    assert (p["controller"]["kp"], p["simulation"]["duration_s"], p["wind"]["turbulence"]) == (20.0, 3.0, "light")
    assert main(["flight-test", "--set", "controller.kpp=1", "--out", str(tmp_path / "p")]) == 2
    assert "has no field 'kpp'" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["pitch-step", "landing", "launch", "windy-pitch-step", "six-dof"])
def test_a_scenario_written_as_toml_reads_back_equal(name, tmp_path):
    import mpbft_mj as mp

    s = mp.load_scenario(name).with_values({"controller.type": "statespace", "controller.num": [1.0, 2.0],
                                            "controller.den": [1.0, 3.0], "command.profile": [[0.0, 0.0], [2.0, 3.0]]})
    f = tmp_path / "s.toml"
    f.write_text(s.to_toml())
    assert Scenario.from_toml(f) == s


def test_the_reference_file_lists_every_key_at_its_default():
    import re

    from mpbft_mj.assets import scenario_path
    from mpbft_mj.config import _SECTIONS, reference_toml

    path = scenario_path("all-keys")
    text = path.read_text()
    assert text == reference_toml(), "assets/scenarios/all-keys.toml is stale: regenerate it from params.reference_toml()"
    assert Scenario.from_toml(path) == Scenario()
    for section, (_attr, klass) in _SECTIONS.items():
        for f in dataclasses.fields(klass):
            if not f.name.startswith("_"):
                assert re.search(rf"^#? ?{f.name} = ", text, re.M), f"{section}.{f.name} missing"
