"""Robustness sets and gain tuning (issue 5): computed tables, linear agreement, MuJoCo verification."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mpbft_mj import linear
from mpbft_mj.campaigns import robustness as rb
from mpbft_mj.campaigns import tune as tn
from mpbft_mj.cli import main
from mpbft_mj.errors import ConfigError
from mpbft_mj.config import Disturbance, Scenario

from conftest import scenario_with


@pytest.fixture(scope="module")
def paper_set(tmp_path_factory):
    out = tmp_path_factory.mktemp("rb")
    return rb.run_cases(rb.paper_cases(), out, recordings=False), out


def test_paper_set_is_computed_and_every_case_agrees_with_the_linear_model(paper_set):
    results, _ = paper_set
    assert [r.case.name for r in results] == ["nominal", "+20% I_yy", "+15% C_q", "step disturbance 5 N m at 5 s"]
    for r in results:
        assert r.result is not None and r.poles.stable
        assert r.result.check.max_abs_error_deg < 0.05
        assert r.result.check.sampled_data_max_abs_error_deg < 0.005  # what remains is the nonlinear sin()
    # the perturbations really are in the flights
    assert results[1].case.scenario.vehicle.inertia_yy_kg_m2 == pytest.approx(5100.0)
    assert results[2].case.scenario.vehicle.pitch_damping_n_m_s_rad == pytest.approx(212.75)
    # +20 % inertia slows the response: lower overshoot than nominal for these gains
    assert results[1].result.metrics.overshoot_pct < results[0].result.metrics.overshoot_pct


def test_disturbance_case_reports_what_the_5_nm_torque_really_does(paper_set):
    results, _ = paper_set
    d = results[3].disturbance
    # 5 N m against a 57,600 N m/rad restoring stiffness: ~5/57600 rad at steady state
    expected = np.degrees(5.0 / (57600.0 + 12.5 * 11500.0))  # with the controller's proportional stiffness
    assert 0.2 * expected < d["disturbance_effect_deg"] < 5 * expected
    assert d["disturbance_effect_deg"] < 0.01
    assert d["peak_deviation_deg"] > 1.0  # the response had not settled before 5 s anyway
    assert d["recovery_time_s"] is None and not results[3].passed


def test_robustness_outputs_and_the_table3_view(paper_set, tmp_path, capsys):
    results, out = paper_set
    paths = rb.write_outputs(results, out)
    data = json.loads(paths["json"].read_text())
    assert len(data["cases"]) == 4 and data["all_passed"] is False
    assert all(c["linear_stable"] for c in data["cases"]) and data["cases"][3]["recovered"] is False
    assert paths["overlay"].stat().st_size > 10_000
    from mpbft_mj.sinks.paper import format_table3

    text = format_table3(results)
    assert "8.2 / 18.1" in text and "not reproduced" in text


def test_user_cases_from_toml(tmp_path):
    f = tmp_path / "rb.toml"
    f.write_text("""
[simulation]
duration_s = 4.0
[[case]]
name = "heavy"
scale = { "vehicle.inertia_yy_kg_m2" = 1.5 }
[[case]]
name = "stiff gains"
set = { "controller.kp" = 20.0, "controller.ki" = 4.0 }
[[case]]
name = "pulse and ramp"
[[case.disturbance]]
kind = "pulse"
start_s = 2.0
magnitude_n_m = 2000.0
duration_s = 0.5
[[case.disturbance]]
kind = "ramp"
start_s = 3.0
magnitude_n_m = -500.0
duration_s = 0.5
""")
    cases = rb.load_cases(f)
    assert [c.name for c in cases] == ["heavy", "stiff gains", "pulse and ramp"]
    assert cases[0].scenario.vehicle.inertia_yy_kg_m2 == pytest.approx(6375.0)
    assert cases[1].scenario.controller.kp == 20.0
    assert [d.kind for d in cases[2].scenario.disturbances] == ["pulse", "ramp"]
    results = rb.run_cases(cases, tmp_path / "o", recordings=False)
    for r in results:
        assert r.result.check.max_abs_error_deg < 0.05
    assert results[2].disturbance["disturbance_effect_deg"] > 0.01


@pytest.mark.parametrize("text, needle", [
    ('[[case]]\nname = "x"\nscale = { "vehicle.inertia" = 1.2 }\n', "inertia"),
    ('[[case]]\nname = "x"\nscale = { "vehicle.mass_kg" = "big" }\n', "finite number"),
    ('[[case]]\nname = "x"\nset = { "rocket.kp" = 1.0 }\n', "TABLE.FIELD"),
    ('[[case]]\nscale = { "vehicle.mass_kg" = 1.1 }\n', "name"),
    ('[[case]]\nname = "x"\n[[case.disturbance]]\nkind = "pulse"\nstart_s = 1.0\nmagnitude_n_m = 1.0\n', "duration"),
])
def test_bad_robustness_files_are_one_line_errors(tmp_path, capsys, text, needle):
    f = tmp_path / "rb.toml"
    f.write_text(text)
    code = main(["robustness", "--config", str(f), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1, err


def test_fast_sampled_data_model_equals_python_control():
    # tune's hand-assembled discrete loop and closed-form response against linear.closed_loop
    # (python-control interconnect + c2d) and its simulation: agreement to rounding.
    for s in (Scenario(), scenario_with(controller={"kp": 20.0, "ki": 4.0, "kd": 6.0, "derivative_on": "measurement"},
                                        initial={"pitch_deg": 1.0}).replace(
            disturbances=(Disturbance("step", 5.0, 500.0), Disturbance("pulse", 3.0, -900.0, 0.4)))):
        A, B, C, D = tn.sampled_loop(s)
        ref = linear.closed_loop(s, sample_period_s=s.sim.control_period_s)
        np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A)), np.sort_complex(ref.poles()), rtol=1e-9, atol=1e-12)
        theta, u = tn.fast_response(s, A, B, C, D, tn.Grid.of(s))
        lr = linear.response(s, sampled_data=True)
        np.testing.assert_allclose(theta, lr.theta_rad, atol=1e-11)
        np.testing.assert_allclose(u, lr.u_rad, atol=1e-10)


@pytest.mark.slow
def test_tune_finds_gains_that_pass_every_paper_case_in_mujoco(tmp_path):
    cases = rb.paper_cases()
    result = tn.tune(cases)
    assert result.feasible
    verified = tn.verify(cases, result.gains, tmp_path, recordings=False)
    # the verdict that counts is MuJoCo's, not the optimiser's
    assert all(tn.passes(r, None) for r in verified), tn.format_comparison(verified, [], result)
    for r in verified:
        m = r.result.metrics
        th = r.case.scenario.thresholds
        assert m.overshoot_pct < th.overshoot_pct and m.settling_time_s < th.settling_time_s
        assert m.steady_state_error_deg < th.steady_state_error_deg and m.rise_time_s < th.rise_time_s


def test_infeasible_requirements_say_which_binds():
    # a 10 deg gimbal limit on a 5 deg step with derivative on error: the proportional kick alone
    # needs Kp < 2, far too soft for the thresholds
    cases = rb.paper_cases()[:1]
    result = tn.tune(cases, gimbal_limit_rad=np.radians(10.0), maxiter=8, popsize=6, polish_evals=0)
    assert not result.feasible
    assert result.evaluation.binding and any("nominal" in b for b in result.evaluation.binding)


def test_unknown_cost_is_an_error():
    with pytest.raises(ConfigError, match="cost"):
        tn.tune(rb.paper_cases(), cost="ise")


def test_tune_writes_its_gains_as_a_scenario_to_fly_again(tmp_path):
    from mpbft_mj.engine import fly
    from mpbft_mj.config import Scenario

    cases = [rb.Case(c.name, c.scenario.with_values({"simulation.duration_s": 4.0})) for c in rb.paper_cases()[:1]]
    result = tn.tune(cases, maxiter=4, popsize=5, polish_evals=0)
    tuned, paper = [], []
    tn.verify(cases, result.gains, tmp_path / "tuned", into=tuned)
    rb.run_cases(cases, tmp_path / "paper", recordings=False, into=paper)
    paths = tn.write_tuned(tmp_path, cases, result.gains, tuned, paper)
    again = Scenario.from_toml(paths["toml"])
    assert (again.controller.kp, again.controller.ki, again.controller.kd) == (result.gains.kp, result.gains.ki, result.gains.kd)
    assert again.replace(name=cases[0].scenario.name).vehicle == cases[0].scenario.vehicle
    # flown again from the file, it is the verified flight
    assert (fly(again).theta_rad == tuned[0].result.trace.theta_rad).all()
    assert paths["plot"].stat().st_size > 0
