"""The PID object against closed forms and against python-control's ZOH discretisation."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from mpbft_mj import linear
from mpbft_mj.gnc.handles import PID
from mpbft_mj.errors import ConfigError
from mpbft_mj.config import ControllerConfig

DT = 0.001


def run(pid: PID, setpoints, measurements, dt=DT):
    return np.array([pid.update(k * dt, y, r) for k, (r, y) in enumerate(zip(setpoints, measurements))])


def test_derivative_kick_decays_exactly_as_the_filter_equation_says():
    # Eq. 9 with a step A in e at t=0+: d/dt(e_f) = (A/tau) exp(-t/tau). The filter state is advanced
    # by its exact solution, so at every sample the D term equals the closed form to rounding.
    cfg = ControllerConfig(kp=0.0, ki=0.0, kd=5.2, derivative_filter_s=0.05)
    pid = PID(cfg)
    a = math.radians(5.0)
    n = 400
    u = run(pid, [0.0] + [a] * (n - 1), [0.0] * n)
    t = np.arange(n - 1) * DT
    expected = 5.2 * a / 0.05 * np.exp(-t / 0.05)
    np.testing.assert_allclose(u[1:], expected, rtol=1e-12, atol=1e-15)
    assert u[1] == pytest.approx(9.0757, abs=1e-3)  # the 9.1 rad kick Kd*A/tau


def test_integral_of_a_constant_error_is_a_ramp():
    pid = PID(ControllerConfig(kp=0.0, ki=0.08, kd=0.0))
    n = 1000
    u = run(pid, [1.0] * n, [0.0] * n)
    # S_k = k dt e (the interval before sample k is integrated when sample k arrives)
    np.testing.assert_allclose(u, 0.08 * np.arange(n) * DT, rtol=1e-12, atol=1e-15)


def test_terms_are_exposed_and_sum_to_the_output():
    pid = PID(ControllerConfig())
    for k in range(50):
        u = pid.update(k * DT, 0.01 * k, 0.0873)
        assert pid.p_term + pid.i_term + pid.d_term == pytest.approx(u, rel=1e-15)
        assert pid.p_term == pytest.approx(12.5 * (0.0873 - 0.01 * k))


def test_derivative_on_measurement_has_no_setpoint_kick():
    pid = PID(ControllerConfig(kp=0.0, ki=0.0, kd=5.2, derivative_on="measurement"))
    u = run(pid, [0.0] + [0.1] * 10, [0.0] * 11)
    assert np.all(u == 0.0)


def test_difference_equations_are_the_zoh_discretisation_of_the_continuous_pid():
    # python-control's c2d(..., 'zoh') of the continuous controller is an independent derivation of
    # the same difference equations: outputs agree to rounding for any input sequence.
    rng = np.random.default_rng(7)
    for mode in ("error", "measurement"):
        cfg = ControllerConfig(kp=3.0, ki=0.7, kd=1.1, derivative_filter_s=0.02, derivative_on=mode)
        r = rng.normal(size=300)
        y = rng.normal(size=300)
        ours = run(PID(cfg), r, y)
        cd = control.c2d(linear.controller(cfg), DT, "zoh")
        z0 = -y[0] if mode == "measurement" else r[0] - y[0]
        resp = control.forced_response(cd, np.arange(300) * DT, np.vstack([r, y]), initial_state=[0.0, z0])
        np.testing.assert_allclose(ours, np.asarray(resp.outputs).ravel(), rtol=1e-9, atol=1e-12)


def test_output_limit_clamps_and_stops_integration_while_saturated():
    cfg = ControllerConfig(kp=1.0, ki=10.0, kd=0.0, output_limit_rad=0.5)
    pid = PID(cfg)
    u = run(pid, [1.0] * 2000, [0.0] * 2000)
    assert np.max(u) == 0.5
    # Without anti-windup S would reach 2 s * 1 rad; with it, integration stops once saturated
    # (kp*e alone already exceeds the limit, so S never grows past the first interval).
    assert pid.integral <= DT + 1e-15
    assert pid.saturated
    # and the output leaves saturation as soon as the error reverses
    assert pid.update(2.0, 1.0, 0.0) == pytest.approx(max(-0.5, -1.0 + 10.0 * pid.integral))


def test_time_must_advance():
    pid = PID(ControllerConfig())
    pid.update(0.0, 0.0, 0.0)
    with pytest.raises(ConfigError, match="not after"):
        pid.update(0.0, 0.0, 0.0)
