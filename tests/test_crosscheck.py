"""The MuJoCo flight against the linear model, over the whole run (issue 2, acceptance 1).

* ``linearized`` + RK4: the trace equals the exact sampled-data model (ZOH plant, the PID's own
  difference equations) to integration error; RK4 at 1 ms leaves ~1e-11 deg, we require 1e-4.
* against the continuous-time closed loop (Eq. 14) the sample-and-hold of a 1 kHz controller alone
  shifts the response by a few hundredths of a degree: we require 0.05 deg at the default rates and
  0.01 deg at 5 kHz.
* the nonlinear ``sin(theta)`` adds under 0.005 deg on a 5 deg step.
"""

from __future__ import annotations

import numpy as np
import pytest

from mpbft_mj.evaluation.pitch_step import cross_check, evaluate
from mpbft_mj.config import Scenario
from mpbft_mj.engine import fly

from conftest import scenario_with

CASES = {
    "paper gains": {},
    "stiffer PID": {"controller": {"kp": 20.0, "ki": 4.0, "kd": 6.0}},
    "soft PID, derivative on measurement": {"controller": {"kp": 5.0, "ki": 1.5, "kd": 2.0, "derivative_on": "measurement"}},
    "+20 % inertia": {"vehicle": {"inertia_yy_kg_m2": 5100.0}},
    "+15 % damping, tilted start": {"vehicle": {"pitch_damping_n_m_s_rad": 212.75}, "initial": {"pitch_deg": 2.0, "pitch_rate_deg_s": -1.0}},
}


@pytest.mark.parametrize("name", list(CASES))
def test_linearized_flight_matches_the_exact_sampled_data_model(name):
    s = scenario_with(**CASES[name], simulation={"linearized": True})
    check, _ = cross_check(fly(s))
    assert check.samples == 20001
    assert check.sampled_data_max_abs_error_deg < 1e-4
    assert check.max_abs_error_deg < 0.05


@pytest.mark.parametrize("name", list(CASES))
def test_nonlinear_flight_stays_within_the_bench_tolerances(name):
    s = scenario_with(**CASES[name])
    lin = cross_check(fly(scenario_with(s, simulation={"linearized": True})))[0]
    nonlin = cross_check(fly(s))[0]
    assert nonlin.max_abs_error_deg < 0.05
    # what the sin() nonlinearity adds on top of the sampled-data difference
    assert nonlin.sampled_data_max_abs_error_deg - lin.sampled_data_max_abs_error_deg < 0.005


@pytest.mark.slow
def test_faster_control_shrinks_the_sample_and_hold_difference():
    s1 = scenario_with(simulation={"linearized": True, "duration_s": 10.0})
    s5 = scenario_with(simulation={"linearized": True, "duration_s": 10.0, "physics_dt_s": 0.0002, "control_period_s": 0.0002})
    e1 = cross_check(fly(s1))[0].max_abs_error_deg
    e5 = cross_check(fly(s5))[0].max_abs_error_deg
    assert 0.01 < e1 < 0.05
    assert e5 < 0.01
    assert e5 < e1 / 4  # first order in the sample period


def test_the_continuous_time_difference_is_the_sample_and_hold_and_halves_with_the_period():
    # A much stiffer PID (derivative kick 39 rad) differs from Eq. 14 by ~0.09 deg at 1 kHz; that is
    # the controller's zero-order hold, not an integration error: it is first order in the period
    # while the sampled-data error stays at rounding.
    c = {"kp": 40.0, "ki": 8.0, "kd": 9.0, "derivative_filter_s": 0.02}
    errs = []
    for dt in (0.001, 0.0005):
        s = scenario_with(controller=c, simulation={"linearized": True, "duration_s": 4.0, "physics_dt_s": dt, "control_period_s": dt})
        check = cross_check(fly(s))[0]
        assert check.sampled_data_max_abs_error_deg < 1e-4
        errs.append(check.max_abs_error_deg)
    assert errs[0] / errs[1] == pytest.approx(2.0, rel=0.05)


def test_control_slower_than_physics_is_still_exact():
    # 4 physics steps per control sample: the controller must update once per period, not per step
    s = scenario_with(simulation={"linearized": True, "physics_dt_s": 0.0005, "control_period_s": 0.002, "duration_s": 8.0})
    tr = fly(s)
    assert np.allclose(np.diff(tr.t_s), 0.002)
    assert cross_check(tr)[0].sampled_data_max_abs_error_deg < 1e-4


def test_paper_gains_are_reported_as_the_model_flies_them():
    # The paper claims settling in 3.87 s and 0.014 deg error; its model does neither.
    r = evaluate(fly(Scenario()))
    assert r.metrics.settling_time_s is None and not r.verdict.settling_time_s
    assert r.metrics.steady_state_error_deg == pytest.approx(1.31, abs=0.03)
    assert 17.0 < r.metrics.overshoot_pct < 19.0
    assert not r.verdict.overall
    assert r.verdict.gimbal_ok is False  # the derivative kick asks for ~10 rad
    assert r.metrics.peak_actuator_demand_rad == pytest.approx(12.5 * np.radians(5) + 5.2 * np.radians(5) / 0.05, rel=1e-9)
