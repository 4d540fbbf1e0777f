"""The 6-DOF landing guidance (mpbft_mj.gnc.guidance): the compiled law against its documented
equations, guided landings against the issue's targets (still air, a crosswind from several
directions with light turbulence, an offset start, a noisy sensor and a lagging servo), the
position loop's linear model (python-control) against a flown small-offset response, the bad
inputs it refuses, and a landing campaign's report (dispersion, Clopper-Pearson statements,
sensitivity) against numpy and scipy computed here."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import mpbft_mj as mp
from mpbft_mj.assets import scenario_path
from mpbft_mj.errors import ConfigError
from mpbft_mj.evaluation import evaluate
from mpbft_mj.gnc import guidance as G


def _guided(name="landing", **values):
    return mp.load_scenario(name).with_values({"simulation.dof": 6, **values})


def _touchdown(scenario):
    tr = mp.fly(scenario)
    return tr, evaluate(tr), tr.events["touchdown"]


# -- the law, against its equations -------------------------------------------------------------

def test_the_guidance_law_is_its_documented_equations_in_the_linear_range():
    s = _guided(**{"simulation.drag": False, "guidance.max_tilt_rate_deg_s": 1e6})  # no rate limit here
    p, st = G.guidance_params(s), np.zeros(len(G.GD_S))
    x, vx, thrust, mass = 2.0, 0.3, 24000.0, 2400.0
    theta, psi = G.guide(p, st, 0.0, x, 0.0, vx, 0.0, -5.0, thrust, mass, 1.2, 100.0, 0.0, 0.0, False)
    g = s.guidance
    a = g.velocity_gain_1_s * (-g.position_gain_1_s * x - vx)  # the integral starts empty
    tau = a / (thrust / mass)  # no aerodynamics: G = T / m
    assert st[G.GD_S.ax_m_s2] == pytest.approx(a, rel=1e-12)
    assert theta == pytest.approx(math.atan2(-tau, math.sqrt(1 - tau * tau)), rel=1e-12) and psi == 0.0
    # the next sample integrates the held speed error over the interval (zero-order hold)
    ev = -g.position_gain_1_s * x - vx
    G.guide(p, st, 0.01, x, 0.0, vx, 0.0, -5.0, thrust, mass, 1.2, 100.0, 0.0, 0.0, False)
    assert st[G.GD_S.int_x_m] == pytest.approx(0.01 * ev, rel=1e-12)


def test_the_guidance_limits_the_tilt_and_the_speed_it_commands():
    s = _guided(**{"guidance.tilt_limit_deg": 10.0, "guidance.max_tilt_rate_deg_s": 1e6})
    p, st = G.guidance_params(s), np.zeros(len(G.GD_S))
    s = s.with_values({"simulation.drag": False})
    p = G.guidance_params(s)
    mass = 2400.0  # the thrust its weight: G = g, the acceleration's limit g tan(10 deg) a tilt of 10 deg
    theta, psi = G.guide(p, st, 0.0, 500.0, -300.0, 0.0, 0.0, -5.0, mass * s.sim.gravity_m_s2, mass, 1.2, 100.0, 0.0, 0.0, False)
    n_z = math.cos(theta) * math.cos(psi)  # the commanded long axis' vertical component
    assert math.degrees(math.acos(n_z)) == pytest.approx(10.0, abs=1e-9)
    assert st[G.GD_S.limited] == 1.0


def test_the_descent_profile_is_the_least_of_the_cap_the_braking_curve_and_the_final_approach():
    for h in (0.0, 3.0, 50.0, 300.0, 2000.0):
        v = G.profile_speed_m_s(h, 60.0, 1.0, 7.0, 2.5)
        assert v == pytest.approx(min(60.0, math.sqrt(1.0 + 2 * 2.5 * h), 1.0 + h / 7.0), rel=1e-14)


# -- landings, flown ------------------------------------------------------------------------------

def test_a_guided_landing_in_still_air_comes_down_on_the_pad():
    tr, r, td = _touchdown(_guided())
    assert r.passed and td["position_error_m"] < 0.5
    assert "guid" in json.dumps(tr.scenario.to_dict()["guidance"]) or tr.scenario.guidance.mode == "auto"


WIND_8 = {"wind.enabled": True, "wind.speed_m_s": 8.0, "wind.turbulence": "light"}


@pytest.mark.parametrize("direction", [0.0, 135.0])
def test_the_landing_in_an_8_m_s_crosswind_with_light_turbulence_makes_the_pad(direction):
    # The landing's own start (1500 m, 60 m/s), turbulence seed 0. Measured 0.51 m, 0.09 m/s,
    # 2.1 deg, 1.16 m/s in every direction: the vehicle drifts at speed (its gimbal cannot hold the
    # tilt against the wind's moment there), comes back lower down and holds at 10 m until it is
    # over the pad.
    _, r, td = _touchdown(_guided(**WIND_8, **{"wind.direction_deg": direction}))
    assert td["position_error_m"] <= 2.0 and td["lateral_speed_m_s"] <= 0.5
    assert td["tilt_deg"] <= 3.0 and abs(td["vertical_speed_m_s"]) <= 2.0 and r.passed


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(1, 13))
def test_the_crosswind_landing_makes_the_pad_whatever_the_turbulence_seed(seed):
    # Other turbulence seeds drift further at speed: with seed 4 the vehicle was 248 m downwind at
    # 56 m altitude. With a 20 s hold, a 1.5 m radius and 0.5 m/s, 10 of seeds 0-59 missed a target
    # (seeds 4 and 12 touched down 8-9 m off, sliding at 7 m/s); with the defaults (40 s, 1.0 m,
    # 0.3 m/s) none of the 60 did: worst 1.75 m, 0.48 m/s, 2.90 deg (the terminal limit), 1.16 m/s.
    _, r, td = _touchdown(_guided(**WIND_8, **{"wind.direction_deg": 30.0 * seed, "wind.seed": seed}))
    assert td["position_error_m"] <= 2.0 and td["lateral_speed_m_s"] <= 0.5
    assert td["tilt_deg"] <= 3.0 and abs(td["vertical_speed_m_s"]) <= 2.0 and r.passed


def test_the_same_from_40_m_off_moving_at_4_m_s_makes_the_pad():
    # measured 1.01 m (90 deg), 1.06 m (225 deg); seeds 0-59 from 200 deg: at most 1.16 m
    _, r, td = _touchdown(_guided(**WIND_8, **{"wind.direction_deg": 90.0, "initial.x_m": 40.0,
                                              "initial.vy_m_s": 4.0}))
    assert td["position_error_m"] <= 2.0 and r.passed


def test_a_guided_landing_from_40_m_off_moving_at_4_m_s_makes_the_pad_in_still_air():
    _, r, td = _touchdown(_guided(**{"initial.x_m": 40.0, "initial.vy_m_s": 4.0}))
    assert td["position_error_m"] <= 0.5 and r.passed


def test_a_guided_landing_through_a_rate_limited_servo_and_a_noisy_sensor_makes_the_pad_in_still_air():
    s = _guided(**{"actuator.enabled": True, "actuator.lag_time_constant_s": 0.02, "actuator.rate_limit_deg_s": 150.0,
                   "actuator.position_limit_deg": 10.0, "sensor.enabled": True, "sensor.noise_deg": 0.05,
                   "sensor.rate_noise_deg_s": 0.1})
    _, r, td = _touchdown(s)
    assert td["position_error_m"] <= 3.0 and r.passed


def test_the_shipped_pad_landing_passes():
    _, r, td = _touchdown(mp.load_scenario("pad-landing"))
    assert r.passed and td["position_error_m"] <= 2.0


# -- the position loop's linear model, against a flown small offset --------------------------------

def test_the_position_loop_margins_and_response_match_a_flown_small_offset():
    from mpbft_mj.linear import guidance as lg

    # Low and slow (aerodynamics small), 2 m off: no limit is reached, the loop is linear. The
    # linear attitude loop is the paper's at the nominal thrust (vehicle.thrust_n), so the flight
    # keeps its thrust near that: the nominal set to the weight, constant mass, and a descent on
    # the slow final approach from its start (thrust 1.02-1.05 of the weight). The derivative acts
    # on the measurement: on the error, the guidance's first command is a step whose derivative
    # kick the linear loop has and the flown PID, whose filter starts at the first error, has not.
    mass, g = 2500.0, 9.81
    s = _guided(**{"initial.altitude_m": 400.0, "initial.vertical_speed_m_s": -(1.0 + 400.0 / 30.0),
                   "initial.pitch_deg": 0.0, "initial.x_m": 2.0, "engine.descent_time_constant_s": 30.0,
                   "engine.isp_s": 0.0, "vehicle.mass_kg": mass, "vehicle.thrust_n": mass * g,
                   "controller.derivative_on": "measurement", "guidance.max_tilt_rate_deg_s": 1e4})
    m = lg.margins(s)
    assert m.phase_margin_deg is not None and m.phase_margin_deg > 35.0  # measured 42.4 deg (trim and all)
    assert all(p.real < 0 for p in m.poles)
    tr = mp.fly(s)
    t = tr.t_s[tr.t_s < 30.0]
    flown = tr.x_m[: t.size] - s.touchdown.pad_x_m
    linear = lg.offset_response_m(s, 2.0, t)
    # What remains is the drag and the normal force, which the guidance's inversion models to first
    # order only: measured 1.8 cm (0.9 % of the offset) at worst, 1 mm with the drag off. Bound 2.5 %.
    assert np.max(np.abs(flown - linear)) < 0.025 * 2.0
    # and the same loop's attitude: the flown pitch against T(s) driven by the flown reference
    import control

    from mpbft_mj.linear.model import reference_loop_tf

    n = t.size
    th = control.forced_response(reference_loop_tf(s), T=t, U=tr.theta_ref_rad[:n]).outputs  # the PID's own loop
    assert np.degrees(np.max(np.abs(np.asarray(th).reshape(-1) - tr.theta_rad[:n]))) < 0.05  # measured 0.022 deg


def test_mpbft_linear_prints_the_guidance_margins(capsys):
    from mpbft_mj.cli import main

    assert main(["linear", "--scenario", "landing", "--set", "simulation.dof=6", "--json"]) == 0
    desc = json.loads(capsys.readouterr().out)
    assert desc["guidance"]["stable"] and desc["guidance"]["phase_margin_deg"] > 45.0


# -- bad input ------------------------------------------------------------------------------------

@pytest.mark.parametrize("values, match", [
    ({"guidance.tilt_limit_deg": 0.0}, "tilt_limit_deg"),
    ({"guidance.tilt_limit_deg": 46.0}, r"\(0, 45\]"),
    ({"simulation.dof": 3, "initial.x_m": 1.0}, "simulation.dof"),
])
def test_bad_guidance_inputs_are_one_line_errors(values, match):
    with pytest.raises(ConfigError, match=match):
        mp.load_scenario("landing").with_values(values)


def test_guidance_asked_of_the_planar_vehicle_is_refused():
    with pytest.raises(ConfigError, match="simulation.dof = 6"):
        mp.load_scenario("landing").with_values({"guidance.mode": "on"})
    with pytest.raises(ConfigError, match="x_m = 3.0 needs simulation.dof = 6"):
        mp.load_scenario("landing").with_values({"initial.x_m": 3.0})


def test_an_offset_beyond_reach_is_refused_before_any_folder_exists(tmp_path, capsys):
    from mpbft_mj.cli import main

    out = tmp_path / "o"
    code = main(["flight-test", "--scenario", "landing", "--set", "simulation.dof=6", "--set", "initial.x_m=900",
                 "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "beyond its reach" in err[0] and not out.exists()


# -- the campaign's report -------------------------------------------------------------------------

def test_clopper_pearson_and_the_success_run_count_against_scipy():
    from scipy import stats

    from mpbft_mj.campaigns.landing_report import clopper_pearson_lower, samples_at_zero_failures

    assert clopper_pearson_lower(37, 40) == pytest.approx(stats.beta.ppf(0.10, 37, 4), rel=1e-12)
    assert clopper_pearson_lower(40, 40) == pytest.approx(0.1 ** (1 / 40), rel=1e-12)  # closed form at n of n
    assert samples_at_zero_failures(0.99) == 230  # ln 0.1 / ln 0.99 = 229.1


def test_the_dispersion_statistics_against_numpy():
    from scipy import stats

    from mpbft_mj.campaigns.landing_report import dispersion

    rng = np.random.default_rng(3)
    pts = rng.multivariate_normal([1.0, -0.5], [[4.0, 1.5], [1.5, 1.0]], size=400)
    rows = [{"td_x_m": x, "td_y_m": y} for x, y in pts]
    d = dispersion(rows, 0.0, 0.0)
    miss = np.hypot(pts[:, 0], pts[:, 1])
    assert d["cep50_m"] == pytest.approx(np.quantile(miss, 0.5)) and d["cep90_m"] == pytest.approx(np.quantile(miss, 0.9))
    lam = np.linalg.eigvalsh(np.cov(pts.T, ddof=1))
    e95 = next(e for e in d["ellipses"] if e["probability"] == 0.95)
    assert e95["semi_major_m"] == pytest.approx(math.sqrt(lam[1] * stats.chi2.ppf(0.95, 2)), rel=1e-12)
    # the 95 % ellipse holds about 95 % of the points (400 samples: within 3 %)
    c, (major, minor) = np.array([d["center_x_m"], d["center_y_m"]]), (e95["semi_major_m"], e95["semi_minor_m"])
    a = math.radians(e95["angle_deg"])
    rot = np.array([[math.cos(a), math.sin(a)], [-math.sin(a), math.cos(a)]])
    u = (pts - c) @ rot.T
    inside = np.mean((u[:, 0] / major) ** 2 + (u[:, 1] / minor) ** 2 <= 1.0)
    assert abs(inside - 0.95) < 0.03


def test_a_landing_campaign_writes_the_landing_report(tmp_path, capsys):
    import pyarrow.parquet as pq

    from mpbft_mj.cli import main

    out = tmp_path / "mc"
    code = main(["monte-carlo", "--runs", "16", "--seed", "2", "--workers", "1", "--config",
                 str(scenario_path("pad-landing-monte-carlo")), "--out", str(out)])
    text = capsys.readouterr().out
    assert code in (0, 3)
    table = pq.read_table(out / "results.parquet")
    cols = set(table.column_names)
    assert {"td_x_m", "td_y_m", "td_position_error_m", "pass:position", "pass:tilt", "pass:touchdown"} <= cols
    assert not any(c in cols for c in ("itae_deg_s2", "overshoot_pct", "pass:rise_time_s"))  # no pitch-step column
    s = json.loads((out / "summary.json").read_text())
    d = s["dispersion"]
    assert {"cep50_m", "cep90_m", "center_x_m", "center_y_m", "ellipses"} <= set(d)
    assert [e["probability"] for e in d["ellipses"]] == [0.5, 0.95, 0.99]
    assert s["key_metric"] != "td_vertical_speed_m_s"
    assert "Clopper-Pearson" in text and "with 90% confidence" in text and "R^2" in text
    assert (out / "dispersion.png").stat().st_size > 10_000


# -- a user's class in the guidance role --------------------------------------------------------

def test_a_users_python_class_can_fly_the_landing_guidance_and_set_the_thrust():
    # scripts/controllers/pad_lander.py: its own position loop, attitude PD and thrust (a fourth
    # value); measured 0.30 m from the pad in a 4 m/s crosswind from 20 m off.
    from pathlib import Path

    import mpbft_mj as mp

    path = Path(__file__).resolve().parents[1] / "scripts" / "controllers" / "pad_lander.toml"
    s = mp.Scenario.from_toml(path)
    assert not s.guidance.active(s)  # a user's class takes the role itself
    tr = mp.fly(s)
    r = evaluate(tr)
    assert r.passed and tr.events["touchdown"]["position_error_m"] < 1.0
    assert np.nanmax(tr.thrust_n) <= s.engine.max_thrust_n and np.nanmin(tr.thrust_n[tr.thrust_n > 0]) >= s.engine.min_thrust_n


@pytest.mark.parametrize("returned, ok", [((0.0, 0.0, 0.0), True), ((0.0, 0.0, 0.0, 20000.0), True),
                                          ({"u_pitch_rad": 0.0, "u_yaw_rad": 0.0, "roll_torque_n_m": 0.0,
                                            "thrust_n": 20000.0}, True),
                                          ((0.0, 0.0, 0.0, math.inf), False), ((0.0, 0.0), False)])
def test_a_6dof_class_may_return_a_fourth_value_the_thrust(returned, ok):
    from mpbft_mj.errors import SimulationDiverged
    from mpbft_mj.gnc.controllers import AttitudeReference, python_command3

    class Law:
        def step(self, t_s, m, ref):
            return returned

    if ok:
        cmd, thrust = python_command3(Law(), 0.0, None, AttitudeReference(0.0, 0.0, 0.0))
        assert tuple(cmd) == (0.0, 0.0, 0.0) and (math.isnan(thrust) if len(returned) == 3 else thrust == 20000.0)
    else:
        with pytest.raises(SimulationDiverged, match="the Python controller returned"):
            python_command3(Law(), 0.0, None, AttitudeReference(0.0, 0.0, 0.0))


# -- a 6-DOF step on yaw or roll: the plots, the report and replay use the stepped axis --------------

@pytest.mark.parametrize("axis, symbol", [("yaw", "psi"), ("roll", "phi")])
def test_a_yaw_or_roll_step_is_reported_and_replayed_on_its_axis(tmp_path, capsys, axis, symbol):
    import json as _json

    from mpbft_mj.cli import main
    from mpbft_mj.sinks import rerun_replay

    out = tmp_path / axis
    assert main(["flight-test", "--set", "simulation.dof=6", "--set", f"command.axis={axis}", "--set",
                 "simulation.duration_s=4", "--out", str(out)]) in (0, 3)
    report = capsys.readouterr().out
    assert f"max |{symbol}_MuJoCo - {symbol}_linear|" in report
    assert main(["replay", "--metrics", str(out / "run.rrd")]) == 0
    text = capsys.readouterr().out
    assert f"recomputed on the stepped axis: {axis}" in text and "MISMATCH" not in text
    stored = _json.loads((out / "metrics.json").read_text())
    flight = rerun_replay.read_recording(out / "run.rrd")
    metrics, _ = rerun_replay.replay_metrics(flight)
    assert metrics.overshoot_pct == pytest.approx(stored["overshoot_pct"], rel=1e-9)
    # a recording whose stored metrics do not match what it holds: said, and a non-zero exit
    flight.metrics["overshoot_pct"] = stored["overshoot_pct"] + 1.0
    text, differ = rerun_replay.replay_report(flight)
    assert differ and "MISMATCH" in text


def test_replay_exits_non_zero_when_the_recording_contradicts_its_metrics(tmp_path, capsys, monkeypatch):
    from mpbft_mj.cli import main
    from mpbft_mj.sinks import rerun_replay

    out = tmp_path / "yaw"
    assert main(["flight-test", "--set", "simulation.dof=6", "--set", "command.axis=yaw", "--set",
                 "simulation.duration_s=3", "--out", str(out), "--no-plots"]) in (0, 3)
    real = rerun_replay.read_recording

    def tampered(path):
        flight = real(path)
        flight.metrics["steady_state_error_deg"] = 99.0
        return flight

    monkeypatch.setattr(rerun_replay, "read_recording", tampered)
    capsys.readouterr()
    assert main(["replay", "--metrics", str(out / "run.rrd")]) == 1
    assert "differ from the ones stored" in capsys.readouterr().err


# -- stopping a campaign once its success rate is known well enough -----------------------------

def test_a_campaign_stops_once_the_success_interval_is_narrow_and_says_so(tmp_path, capsys):
    import pyarrow.parquet as pq

    from mpbft_mj.campaigns.montecarlo import success_interval_90
    from mpbft_mj.cli import main

    lo, hi = success_interval_90(20, 20)
    assert lo == pytest.approx(0.05 ** (1 / 20), rel=1e-12) and hi == 1.0
    f = tmp_path / "mc.toml"
    f.write_text('mode = "landing"\n[simulation]\ndof = 6\nduration_s = 20.0\n[initial]\naltitude_m = 40.0\n'
                 'vertical_speed_m_s = -8.0\n[command]\nstep_deg = 0.0\n[engine]\nthrottle = "vertical-speed"\n'
                 '[touchdown]\nsettle_s = 0.5\n'
                 '[[dispersion]]\nparameter = "initial.x_m"\ndistribution = "uniform"\nlow = -3.0\nhigh = 3.0\n')
    out = tmp_path / "mc"
    code = main(["monte-carlo", "--config", str(f), "--runs", "40", "--batch-size", "10", "--workers", "1",
                 "--stop-ci-width", "0.2", "--out", str(out)])
    text = capsys.readouterr().out
    assert code == 0
    rows = pq.read_table(out / "results.parquet").num_rows
    # all pass: the interval after 10 is (0.741, 1), 0.259 wide; after 20 (0.861, 1), 0.139 wide
    assert rows == 20 and "stopped after 20 of 40 samples" in text
    s = json.loads((out / "summary.json").read_text())
    assert s["stopped_early"]["samples"] == 20 and s["runs"] == 20
    assert main(["monte-carlo", "--runs", "4", "--stop-ci-width", "1.5", "--out", str(tmp_path / "x")]) == 2


def test_the_commanded_tilt_moves_at_most_at_its_rate_limit_from_the_vertical():
    s = _guided(**{"guidance.max_tilt_rate_deg_s": 10.0, "simulation.drag": False, "guidance.attitude_trim_gain_1_s": 0.0})
    p, st = G.guidance_params(s), np.zeros(len(G.GD_S))
    period, mass = s.sim.control_period_s, 2400.0
    tilts = []
    for k in range(400):  # far off the pad: the command wants the whole 15 deg at once
        theta, psi = G.guide(p, st, k * period, 300.0, 0.0, 0.0, 0.0, -5.0, mass * 9.81, mass, 1.2, 100.0, 0.0, 0.0, False)
        tilts.append(math.degrees(math.acos(math.cos(theta) * math.cos(psi))))
    rates = np.diff(tilts) / period
    assert tilts[0] == pytest.approx(10.0 * period, rel=1e-6) and np.max(rates) <= 10.0 * (1 + 1e-6)
    assert tilts[-1] == pytest.approx(min(15.0, 10.0 * 400 * period), rel=1e-3)


def test_the_terminal_tilt_limit_holds_below_its_height_and_blends_above():
    s = _guided(**{"guidance.tilt_limit_deg": 15.0, "guidance.terminal_tilt_limit_deg": 2.0,
                   "guidance.terminal_height_m": 4.0})
    p = G.guidance_params(s)
    deg = [math.degrees(G.tilt_limit_rad(p, h)) for h in (0.0, 4.0, 6.0, 8.0, 50.0)]
    assert deg == pytest.approx([2.0, 2.0, 8.5, 15.0, 15.0], rel=1e-12)


def test_the_hold_keeps_the_feet_above_its_height_until_over_the_pad_or_for_its_longest():
    s = _guided()
    p, st = G.guidance_params(s), np.zeros(len(G.GD_S))
    st[G.GD_S.hold_start_s] = -1.0
    g = s.guidance
    full = s.vehicle.mass_kg
    assert G.vertical_reference(p, st, 0.0, 15.0, 5.0, 0.0, full) == pytest.approx(-0.5 * (15.0 - g.hold_height_m))
    assert G.vertical_reference(p, st, 1.0, 8.0, 5.0, 0.0, full) == pytest.approx(1.0)  # below it: back up, <= 1 m/s
    assert st[G.GD_S.cleared] == 0.0
    v = G.vertical_reference(p, st, 2.0, 12.0, 0.9, 0.2, full)  # over the pad and slow: cleared, the profile again
    assert st[G.GD_S.cleared] == 1.0 and v == pytest.approx(-G.profile_speed_m_s(12.0, 60.0, 1.0, 7.0, 2.5))
    assert st[G.GD_S.stopped] == 0.0


def _holding(s, t_s=30.0, moving_m_s=5.0):
    p, st = G.guidance_params(s), np.zeros(len(G.GD_S))
    st[G.GD_S.hold_start_s] = -1.0
    G.vertical_reference(p, st, t_s, 12.0, 50.0, moving_m_s, s.vehicle.mass_kg)
    return p, st


def test_a_hold_that_runs_out_away_from_the_pad_stops_the_vehicle_where_it_is_then_comes_down():
    s = _guided()
    full, g = s.vehicle.mass_kg, s.guidance
    p, st = _holding(s)
    G.vertical_reference(p, st, 30.0 + g.hold_max_s - 0.01, 12.0, 50.0, 5.0, full)
    assert st[G.GD_S.stopped] == 0.0  # still waiting for the pad
    G.vertical_reference(p, st, 30.0 + g.hold_max_s, 12.0, 50.0, 5.0, full)
    assert st[G.GD_S.stopped] == 1.0 and st[G.GD_S.cleared] == 0.0  # gave up: stopping, still held
    # the position loop commands no speed now: the acceleration asked is k_v (0 - v) and the integral's
    st[G.GD_S.started] = 0.0
    G.guide(p, st, 70.0, 50.0, 0.0, 2.0, 0.0, -0.1, 20000.0, full, 1.2, 12.0, 0.0, 0.0, False)
    assert st[G.GD_S.ev_x_m_s] == pytest.approx(-2.0) and st[G.GD_S.ev_y_m_s] == 0.0
    G.vertical_reference(p, st, 71.0, 12.0, 50.0, 0.2, full)  # slow: it comes down off the pad
    assert st[G.GD_S.cleared] == 1.0
    p, st = _holding(s)
    G.vertical_reference(p, st, 30.0 + g.hold_max_s, 12.0, 50.0, 5.0, full)
    G.vertical_reference(p, st, 30.0 + 1.25 * g.hold_max_s, 12.0, 50.0, 5.0, full)  # never slow: a quarter more
    assert st[G.GD_S.cleared] == 1.0


def test_a_hold_gives_up_on_the_pad_when_the_propellant_left_is_the_descents_reserve():
    s = _guided()
    e, g = s.engine, s.guidance
    dry = s.vehicle.mass_kg - e.propellant_kg
    reserve_s = G.hold_descent_s(g.hold_height_m, e.touchdown_speed_m_s, e.descent_time_constant_s) + g.hold_max_s / 4
    assert reserve_s == pytest.approx(7.0 * math.log(1.0 + 10.0 / 7.0) + 10.0)
    p = G.guidance_params(s)
    burn = lambda m: m * s.sim.gravity_m_s2 / (e.isp_s * 9.80665)  # noqa: E731 - kg/s hovering
    edge = dry + burn(dry + 60.0) * reserve_s  # about: solved below to 1e-9 kg
    for _ in range(50):
        edge = dry + burn(edge) * reserve_s
    assert not G.propellant_short(p, edge + 1e-6)
    assert G.propellant_short(p, edge - 1e-6)
    p, st = _holding(s, t_s=30.0)
    G.vertical_reference(p, st, 31.0, 12.0, 50.0, 5.0, edge - 1e-6)  # a second into the hold, short: gives up
    assert st[G.GD_S.stopped] == 1.0
    constant = G.guidance_params(_guided(**{"engine.isp_s": 0.0}))  # a constant mass is never short
    assert not G.propellant_short(constant, 1.0)


def test_a_vehicle_that_cannot_make_the_pad_in_its_hold_lands_off_it_upright_and_slow():
    # Seed 4 drifts 248 m downwind at speed. With a 20 s hold it used to run out of hold coming back
    # and touch down 9 m off sliding at 7 m/s (a tip-over); now it stops where it is: measured 52.9 m
    # off, 0.07 m/s, 2.7 deg.
    tr, r, td = _touchdown(_guided(**WIND_8, **{"wind.direction_deg": 45.0, "wind.seed": 4,
                                                "guidance.hold_max_s": 20.0}))
    assert td["position_error_m"] > 3.0 and not r.passed  # off the pad, and the report says so
    assert td["lateral_speed_m_s"] <= 0.5 and td["tilt_deg"] <= 3.0 and abs(td["vertical_speed_m_s"]) <= 2.0
