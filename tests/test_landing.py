"""Launch and landing flights (issue 6): vertical dynamics, mass depletion, throttle, touchdown."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mpbft_mj.physics import atmosphere
from mpbft_mj.assets import scenario_path
from mpbft_mj.campaigns import montecarlo as mc
from mpbft_mj.cli import main
from mpbft_mj.errors import ConfigError
from mpbft_mj.config import STANDARD_GRAVITY_M_S2, Scenario
from mpbft_mj.engine import fly
from mpbft_mj.evaluation.vertical import evaluate_vertical

from conftest import scenario_with


def landing(**sections) -> Scenario:
    return scenario_with(Scenario.from_toml(scenario_path("landing")), **sections)


def test_ballistic_fall_with_drag_matches_an_independent_scipy_integration():
    # No propellant: the engine never lights, the vehicle falls with drag (Eq. 1 with T = 0).
    s = scenario_with(engine={"isp_s": 300.0, "propellant_kg": 0.0}, initial={"altitude_m": 3000.0, "vertical_speed_m_s": 0.0},
                      simulation={"duration_s": 15.0})
    tr = fly(s)
    assert np.all(tr.thrust_n == 0.0)
    v = s.vehicle

    def rhs(_t, x):
        drag = 0.5 * atmosphere.density_kg_m3(x[0] + s.site.elevation_m) * x[1] * abs(x[1]) * v.drag_coefficient * v.reference_area_m2
        return [x[1], -s.sim.gravity_m_s2 - drag / v.mass_kg]

    sol = solve_ivp(rhs, (0, 15.0), [3000.0, 0.0], t_eval=tr.t_s[::250], rtol=1e-11, atol=1e-11)
    np.testing.assert_allclose(tr.vz_m_s[::250][1:], sol.y[1][1:], rtol=1e-3)
    assert tr.vz_m_s[-1] < -50.0


def test_constant_thrust_with_mass_depletion_follows_the_rocket_equation():
    # Drag off, thrust held, Isp 250 s: v = v0 - g t + Isp g0 ln(m0/m), h from its integral. The
    # body carries its mid-period mass over each 1 ms control period: exact to O(dt^2) per period.
    isp = 250.0
    s = scenario_with(engine={"isp_s": isp, "propellant_kg": 800.0}, simulation={"drag": False, "duration_s": 20.0})
    tr = fly(s)
    c = isp * STANDARD_GRAVITY_M_S2
    mdot = s.vehicle.thrust_n / c
    t = tr.t_s
    m = s.vehicle.mass_kg - mdot * t
    np.testing.assert_allclose(tr.mass_kg, m, rtol=1e-12)
    g, v0, h0 = s.sim.gravity_m_s2, s.initial.vertical_speed_m_s, s.initial.altitude_m
    v = v0 - g * t + c * np.log(s.vehicle.mass_kg / m)
    h = h0 + v0 * t - 0.5 * g * t**2 + c * (t + (m / mdot) * np.log(m / s.vehicle.mass_kg))
    np.testing.assert_allclose(tr.vz_m_s, v, atol=1e-6)
    np.testing.assert_allclose(tr.altitude_m, h, atol=1e-5)


def test_default_landing_touches_down_within_the_limits():
    tr = fly(landing())
    r = evaluate_vertical(tr)
    assert r.passed, r.reasons
    td = r.touchdown
    lim = landing().touchdown
    assert abs(td["vertical_speed_m_s"]) <= lim.max_vertical_speed_m_s and abs(td["tilt_deg"]) <= lim.max_tilt_deg
    # touched down on the feet: the CoM rests at the foot depth
    assert tr.altitude_m[-1] == pytest.approx(3.15, abs=0.06)
    # the engine stops at the first control sample after the contact instant
    dt = tr.scenario.sim.control_period_s
    assert tr.thrust_n[-1] == 0.0 and 0.0 <= tr.events["engine_cutoff_s"] - td["time_s"] <= dt + 1e-12
    assert 0 < td["propellant_used_kg"] < 700.0
    # the mass at contact; the engine burns on to the end of that control period, then stops
    mass_at_contact = landing().vehicle.mass_kg - td["propellant_used_kg"]
    burn_per_period = dt * tr.thrust_n.max() / (landing().engine.isp_s * STANDARD_GRAVITY_M_S2)
    assert 0.0 <= mass_at_contact - tr.mass_kg[-1] <= burn_per_period


def test_pitch_terms_follow_the_actual_thrust():
    # With the throttle moving, the restoring moment is -T(t) l sin(theta) and the control moment
    # k_delta u T(t)/T_nominal: the recorded moment column says so.
    tr = fly(landing(simulation={"duration_s": 20.0}))
    s = tr.scenario
    np.testing.assert_allclose(tr.moment_n_m, s.vehicle.control_effectiveness_n_m_rad * tr.u_rad * tr.thrust_n / s.vehicle.thrust_n)
    assert tr.thrust_n.std() > 1000.0


@pytest.mark.parametrize("sections, needle", [
    ({"engine": {"max_thrust_n": 26000.0}}, "hit too hard"),
    ({"engine": {"propellant_kg": 60.0}}, "ran out of propellant"),
    ({"simulation": {"duration_s": 20.0}}, "never reached the ground"),
    ({"disturbance": 25000.0}, "tilted"),  # a steady 25 kN m torque holds it ~6 deg off vertical
])
def test_failed_landings_end_cleanly_with_the_reason(tmp_path, sections, needle):
    from mpbft_mj.config import Disturbance
    from mpbft_mj.runner import run_flight_test

    torque = sections.pop("disturbance", None)
    s = landing(**sections)
    if torque is not None:
        s = s.replace(disturbances=(Disturbance("step", 0.0, torque),))
    outcome = run_flight_test(s, tmp_path, plots=False)
    assert outcome.error is None
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["passed"]["overall"] is False
    assert any(needle in r for r in metrics["reasons"]), metrics["reasons"]
    from mpbft_mj.sinks.rerun_replay import read_recording

    assert read_recording(tmp_path / "run.rrd").status["complete"] is True


def test_tipping_over_is_detected_after_touchdown():
    # After a good touchdown the engine is off: a strong gust-like torque (150 kN m, more than the
    # ~60 kN m the legs' footprint can hold against) pushes the vehicle over on its legs.
    from mpbft_mj.config import Disturbance

    calm = fly(landing())
    t_td = calm.events["touchdown"]["time_s"]
    s = landing(touchdown={"settle_s": 5.0}).replace(disturbances=(Disturbance("step", t_td + 0.5, 150000.0),))
    tr = fly(s)
    r = evaluate_vertical(tr)
    assert tr.complete and "tipped_over_s" in tr.events and tr.events["tipped_over_s"] > t_td
    assert not r.passed and any("tipped over" in x for x in r.reasons)
    assert r.checks["vertical_speed"]  # the touchdown itself was fine


def test_launch_lifts_off_climbs_and_pitches_over(tmp_path, capsys):
    code = main(["flight-test", "--scenario", "launch", "--out", str(tmp_path)])
    assert code == 0
    out = capsys.readouterr().out
    assert "lift-off" in out and "pitch-over" in out
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["flight"]["altitude_max_m"] > 500.0 and m["flight"]["lift_off_s"] < 1.0
    assert m["pitch_over"]["rise_time_s"] is not None
    assert m["cross_check"]["max_abs_error_deg"] is None


def test_landing_cli_and_recording_show_thrust_and_mass(tmp_path, capsys):
    assert main(["flight-test", "--scenario", "landing", "--out", str(tmp_path), "--no-plots"]) == 0
    assert "touchdown" in capsys.readouterr().out
    from mpbft_mj.sinks.rerun_replay import read_recording

    rec = read_recording(tmp_path / "run.rrd")
    assert rec.series["plots/thrust/thrust_n"].max() > 20000.0
    assert rec.series["plots/mass/mass_kg"][-1] < rec.series["plots/mass/mass_kg"][0]


def test_landing_mode_needs_the_throttle():
    with pytest.raises(ConfigError, match="vertical-speed"):
        Scenario(mode="landing")


def test_a_small_landing_campaign_reports_touchdowns(tmp_path):
    camp = mc.load_campaign(scenario_path("landing-monte-carlo"), runs=4, seed=1, batch_size=4)
    rows = mc.run_batch(camp.to_json(), list(range(4)), camp.seeds())
    table = mc.rows_to_table(camp, rows)
    assert table.num_rows == 4
    for r in table.to_pylist():
        assert r["status"] == "ok" and r["outcome"]
        assert r["td_vertical_speed_m_s"] is None or r["td_vertical_speed_m_s"] < 0


def test_robustness_sets_refuse_landings_and_replay_shows_the_stored_touchdown(tmp_path, capsys):
    f = tmp_path / "rb.toml"
    f.write_text('mode = "landing"\n[engine]\nthrottle = "vertical-speed"\n')
    code = main(["robustness", "--config", str(f), "--out", str(tmp_path / "o")])
    assert code == 2 and "pitch steps" in capsys.readouterr().err
    assert main(["flight-test", "--scenario", "landing", "--out", str(tmp_path / "l"), "--no-plots",
                 "--duration", "60"]) == 0
    capsys.readouterr()
    assert main(["replay", str(tmp_path / "l" / "run.rrd"), "--metrics"]) == 0
    out = capsys.readouterr().out
    assert "touchdown" in out and "passed: True" in out


def _impact(tr) -> dict:
    assert "touchdown" in tr.events, "the vehicle never touched the ground"
    return tr.events["touchdown"]


def test_engine_off_impact_speed_is_scored_at_first_contact_against_the_closed_form():
    # No propellant, no drag, upright: free fall from h0 at v0 until the feet (foot_depth below the
    # CoM) reach the ground: v = -sqrt(v0^2 + 2 g (h0 - foot_depth)) exactly. The contact force
    # must not have braked the reported speed (before the fix it was read after the contact step).
    s = landing(engine={"propellant_kg": 0.0}, initial={"altitude_m": 60.0, "vertical_speed_m_s": -30.0, "pitch_deg": 0.0},
                simulation={"drag": False, "duration_s": 10.0})
    tr = fly(s)
    from mpbft_mj.physics.model import build

    depth = build(s).foot_depth_m
    g, v0, h0 = s.sim.gravity_m_s2, s.initial.vertical_speed_m_s, s.initial.altitude_m
    v_closed = -math.sqrt(v0**2 + 2 * g * (h0 - depth))
    t_closed = (-v0 - math.sqrt(v0**2 + 2 * g * (h0 - depth))) / -g
    td = _impact(tr)
    # 1e-3 m/s is the bound; the Hermite interpolant over a 1 ms step of a parabola is exact,
    # so only round-off and the 1e-12 bisection remain.
    assert td["vertical_speed_m_s"] == pytest.approx(v_closed, abs=1e-3)
    assert td["time_s"] == pytest.approx(t_closed, abs=1e-6)


def test_engine_off_impact_with_drag_matches_scipy_at_first_contact():
    # Drag on (US76 density, as the bench), no thrust: scipy integrates Eq. 1 to the event at which
    # the feet reach the ground (85 m/s class impact from 400 m).
    s = landing(engine={"propellant_kg": 0.0}, initial={"altitude_m": 400.0, "vertical_speed_m_s": -60.0, "pitch_deg": 0.0},
                simulation={"duration_s": 20.0})
    tr = fly(s)
    from mpbft_mj.physics.model import build

    depth = build(s).foot_depth_m
    v = s.vehicle

    def rhs(_t, x):
        rho = atmosphere.density_kg_m3(x[0] + s.site.elevation_m)
        return [x[1], -s.sim.gravity_m_s2 - 0.5 * rho * x[1] * abs(x[1]) * v.drag_coefficient * v.reference_area_m2 / v.mass_kg]

    def ground(_t, x):
        return x[0] - depth

    ground.terminal, ground.direction = True, -1
    sol = solve_ivp(rhs, (0, 20.0), [400.0, -60.0], events=ground, rtol=1e-12, atol=1e-12)
    td = _impact(tr)
    assert td["vertical_speed_m_s"] == pytest.approx(sol.y_events[0][0][1], abs=1e-3)
    assert td["time_s"] == pytest.approx(sol.t_events[0][0], abs=1e-5)
    assert td["vertical_speed_m_s"] < -60.0


def test_powered_impact_with_mass_depletion_matches_scipy_at_first_contact():
    # The throttle law asks for more than max_thrust_n all the way down (the vehicle sinks faster
    # than the profile), so the thrust is max_thrust_n, constant; the mass falls by T/(Isp g0).
    # scipy integrates the same equations (no drag) to the contact event. The bench carries the
    # mid-period mass over each 1 ms control period: second order, far below 1e-3 m/s here.
    isp, thrust = 250.0, 20000.0
    s = landing(engine={"isp_s": isp, "max_thrust_n": thrust, "min_thrust_n": thrust - 1.0, "propellant_kg": 700.0},
                initial={"altitude_m": 100.0, "vertical_speed_m_s": -40.0, "pitch_deg": 0.0},
                simulation={"drag": False, "duration_s": 10.0})
    tr = fly(s)
    td = _impact(tr)
    k_td = int(np.searchsorted(tr.t_s, td["time_s"]))
    assert np.all(tr.thrust_n[:k_td] == thrust)
    from mpbft_mj.physics.model import build

    depth = build(s).foot_depth_m
    c = isp * STANDARD_GRAVITY_M_S2

    def rhs(_t, x):
        return [x[1], thrust / x[2] - s.sim.gravity_m_s2, -thrust / c]

    def ground(_t, x):
        return x[0] - depth

    ground.terminal, ground.direction = True, -1
    sol = solve_ivp(rhs, (0, 10.0), [100.0, -40.0, s.vehicle.mass_kg], events=ground, rtol=1e-12, atol=1e-12)
    assert td["vertical_speed_m_s"] == pytest.approx(sol.y_events[0][0][1], abs=1e-3)
    assert td["time_s"] == pytest.approx(sol.t_events[0][0], abs=1e-5)


def test_a_hard_landing_over_the_limit_fails():
    # The case: touchdown_speed_m_s = 2.65 hits at about 3.05 m/s, over the 3 m/s limit; read
    # after the contact step it was 2.80 m/s and passed.
    s = landing(engine={"touchdown_speed_m_s": 2.65})
    r = evaluate_vertical(fly(s))
    assert abs(r.touchdown["vertical_speed_m_s"]) > 3.0
    assert not r.checks["vertical_speed"] and not r.passed


def test_one_evaluate_for_every_mode():
    import mpbft_mj as mp

    landing_result = mp.evaluate(mp.fly(mp.load_scenario("landing")))
    assert landing_result.touchdown is not None and "touchdown" in landing_result.to_json()
    step = mp.evaluate(mp.fly(mp.load_scenario("pitch-step").with_values({"simulation.duration_s": 3.0})))
    assert step.metrics.rise_time_s is not None and step.check.max_abs_error_deg < 0.05
