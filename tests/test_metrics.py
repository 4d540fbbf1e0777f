"""Step metrics against closed forms and python-control.

Tolerances: times to one sample (the responses are sampled at DT), amplitudes to 0.5 %.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from scipy.optimize import brentq

from mpbft_mj.evaluation.metrics import judge, step_metrics
from mpbft_mj.config import Thresholds

DT = 0.001
ZETA, WN = 0.45, 3.0
WD = WN * math.sqrt(1 - ZETA**2)


def second_order(t):
    """Unit-step response of wn^2 / (s^2 + 2 zeta wn s + wn^2), closed form."""
    return 1.0 - np.exp(-ZETA * WN * t) * (np.cos(WD * t) + ZETA / math.sqrt(1 - ZETA**2) * np.sin(WD * t))


def sampled(amplitude=5.0, t0=1.0, t_end=20.0, base=0.0):
    t = np.arange(0.0, t_end + DT / 2, DT)
    tau = np.clip(t - t0, 0.0, None)
    return t, base + amplitude * np.where(t >= t0 - 1e-12, second_order(tau), 0.0)


def test_second_order_overshoot_peak_and_rise_time_match_the_closed_form():
    t, y = sampled()
    m = step_metrics(t, y, step_time_s=1.0, initial_deg=0.0, step_deg=5.0)
    mp = math.exp(-math.pi * ZETA / math.sqrt(1 - ZETA**2))
    assert m.overshoot_pct == pytest.approx(100 * mp, rel=5e-3)
    assert m.peak_time_s == pytest.approx(math.pi / WD, abs=DT)
    t10 = brentq(lambda x: second_order(x) - 0.1, 1e-6, math.pi / WD)
    t90 = brentq(lambda x: second_order(x) - 0.9, 1e-6, math.pi / WD)
    assert m.rise_time_s == pytest.approx(t90 - t10, abs=DT)
    # the overshoot-based estimates invert the same formulas
    assert m.damping_ratio == pytest.approx(ZETA, rel=5e-3)
    assert m.natural_frequency_rad_s == pytest.approx(WN, rel=5e-3)


def test_settling_time_is_the_last_exit_from_the_band():
    t, y = sampled()
    m = step_metrics(t, y, step_time_s=1.0, initial_deg=0.0, step_deg=5.0, band=0.02)
    # independent: scan the closed form finely for the last time |y - 1| > 0.02
    tf = np.arange(0.0, 19.0, 1e-5)
    last = tf[np.nonzero(np.abs(second_order(tf) - 1.0) > 0.02)[0][-1]]
    assert m.settling_time_s == pytest.approx(last, abs=DT)


def test_negative_steps_and_offsets_score_the_same():
    t, y = sampled(amplitude=-3.0, base=2.0)
    m = step_metrics(t, y, step_time_s=1.0, initial_deg=2.0, step_deg=-3.0)
    ref = step_metrics(*sampled(amplitude=3.0), step_time_s=1.0, initial_deg=0.0, step_deg=3.0)
    assert m.overshoot_pct == pytest.approx(ref.overshoot_pct, rel=1e-9)
    assert m.rise_time_s == pytest.approx(ref.rise_time_s, abs=1e-12)


def test_never_settling_and_never_rising_are_reported_as_none():
    t = np.arange(0.0, 10.0, DT)
    y = np.where(t >= 1.0, 4.0, 0.0)  # stops at 80 % of a 5 deg step
    m = step_metrics(t, y, step_time_s=1.0, initial_deg=0.0, step_deg=5.0)
    assert m.rise_time_s is None and m.settling_time_s is None
    assert m.steady_state_error_deg == pytest.approx(1.0)
    v = judge(m, Thresholds())
    assert not v.rise_time_s and not v.settling_time_s and not v.overall


def test_iae_itae_of_a_first_order_error_match_the_closed_form():
    tau, a = 0.4, 5.0
    t = np.arange(0.0, 12.0 + DT / 2, DT)
    y = np.where(t >= 1.0, a * (1 - np.exp(-(t - 1.0) / tau)), 0.0)
    m = step_metrics(t, y, step_time_s=1.0, initial_deg=0.0, step_deg=a)
    T = 11.0
    iae = a * tau * (1 - math.exp(-T / tau))
    itae = a * tau**2 * (1 - math.exp(-T / tau) * (1 + T / tau))
    assert m.iae_deg_s == pytest.approx(iae, rel=1e-5)  # trapezoid error ~ dt^2/12 * y''
    assert m.itae_deg_s2 == pytest.approx(itae, rel=1e-5)
    assert m.overshoot_pct == 0.0 and m.damping_ratio is None


def test_rms_of_a_held_signal_is_exact():
    t = np.arange(0.0, 3.0 + DT / 2, DT)
    y = np.where(t >= 1.0, 1.0, 0.0)
    u = np.where(t >= 2.0, 2.0, 1.0)  # held 1 over [1, 2), 2 over [2, 3)
    m = step_metrics(t, y, step_time_s=1.0, initial_deg=0.0, step_deg=1.0, u_rad=u, moment_n_m=10 * u)
    assert m.u_rms_rad == pytest.approx(math.sqrt((1 + 4) / 2), rel=1e-9)
    assert m.control_moment_rms_nm == pytest.approx(10 * math.sqrt(2.5), rel=1e-9)
    assert m.peak_actuator_demand_rad == 2.0


def test_final_value_semantics_match_python_control_step_info():
    # A response that settles short of the command: stepinfo semantics (relative to the final value).
    sys = control.tf([0.8 * WN**2], [1, 2 * ZETA * WN, WN**2])
    t = np.arange(0.0, 20.0 + DT / 2, DT)
    resp = control.step_response(sys, t)
    y = np.asarray(resp.outputs).ravel()
    info = control.step_info(y, t, SettlingTimeThreshold=0.02, final_output=float(control.dcgain(sys)))
    m = step_metrics(t, y, step_time_s=0.0, initial_deg=0.0, step_deg=1.0, reference="final")
    assert m.rise_time_s == pytest.approx(info["RiseTime"], abs=DT)  # python-control does not interpolate
    assert m.settling_time_s == pytest.approx(info["SettlingTime"], abs=DT)
    assert m.overshoot_pct == pytest.approx(info["Overshoot"], rel=5e-3)
    assert m.peak_time_s == pytest.approx(info["PeakTime"], abs=DT)
    # relative to the command instead, the same data peaks below the command and never settles
    cmd = step_metrics(t, y, step_time_s=0.0, initial_deg=0.0, step_deg=1.0)
    assert cmd.overshoot_pct == 0.0 and cmd.settling_time_s is None
    assert cmd.steady_state_error_deg == pytest.approx(0.2, rel=1e-6)


def test_judge_applies_each_threshold():
    t, y = sampled()
    m = step_metrics(t, y, step_time_s=1.0, initial_deg=0.0, step_deg=5.0)
    v = judge(m, Thresholds(overshoot_pct=10.0), gimbal_limit_rad=0.1)
    assert v.overshoot_pct is False  # 20.5 % overshoot
    assert v.rise_time_s and v.settling_time_s and v.steady_state_error_deg
    assert v.damping_ratio is False  # 0.45 < 0.5
    assert v.overall is False and v.gimbal_ok is None  # no u given
