"""Actuator and sensor models (issue 7): each element against its closed form, the
sensor's statistics, the loop with a servo lag against the linear model, and off = ideal exactly."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mpbft_mj.gnc.handles import Actuator, Sensor
from mpbft_mj.evaluation.pitch_step import cross_check
from mpbft_mj.config import ActuatorConfig, SensorConfig
from mpbft_mj.engine import fly

from conftest import scenario_with

T = 0.001


def drive(cfg: ActuatorConfig, u: np.ndarray) -> np.ndarray:
    act = Actuator(cfg, T)
    return np.array([act.update(k * T, float(x)) for k, x in enumerate(u)])


def test_first_order_lag_step_is_the_exponential_averaged_over_each_period():
    tau = 0.03
    out = drive(ActuatorConfig(enabled=True, lag_time_constant_s=tau), np.ones(300))
    k = np.arange(300)
    # the angle held over period k is the average of 1 - exp(-t/tau) over [kT, (k+1)T]
    avg = 1.0 - tau / T * (np.exp(-k * T / tau) - np.exp(-(k + 1) * T / tau))
    np.testing.assert_allclose(out, avg, atol=1e-12)


def test_second_order_servo_settles_to_the_command_with_the_expected_overshoot():
    wn, z = 40.0, 0.5
    out = drive(ActuatorConfig(enabled=True, natural_frequency_rad_s=wn, damping_ratio=z), np.ones(2000))
    mp = math.exp(-math.pi * z / math.sqrt(1 - z * z))
    assert out.max() == pytest.approx(1 + mp, rel=2e-3)  # period averages flatten the peak a little
    assert out[-1] == pytest.approx(1.0, abs=1e-9)


def test_rate_limit_gives_the_ramp_slope():
    out = drive(ActuatorConfig(enabled=True, rate_limit_deg_s=30.0), np.full(1000, math.radians(10.0)))
    slope = np.diff(out[:200]) / T
    np.testing.assert_allclose(slope, math.radians(30.0), rtol=1e-9)
    assert out[-1] == pytest.approx(math.radians(10.0))


def test_deadband_and_position_limit_maps():
    d = math.radians(1.0)
    cfg = ActuatorConfig(enabled=True, deadband_width_deg=2.0, position_limit_deg=5.0)  # +/- 1 deg
    u = np.radians(np.linspace(-10, 10, 401))
    out = np.array([Actuator(cfg, T).update(0.0, float(x)) for x in u])
    expected = np.clip(np.sign(u) * np.maximum(np.abs(u) - d, 0.0), -math.radians(5.0), math.radians(5.0))
    np.testing.assert_allclose(out, expected, atol=1e-15)


def test_backlash_is_a_hysteresis_loop():
    play = math.radians(2.0)
    u = np.radians(np.concatenate([np.linspace(0, 5, 51), np.linspace(5, -5, 101), np.linspace(-5, 5, 101)]))
    out = drive(ActuatorConfig(enabled=True, hysteresis_width_deg=2.0), u)
    up = np.diff(u) > 0
    # on the way up the output trails the input by half the play, on the way down it leads
    np.testing.assert_allclose(out[1:][up & (np.arange(len(u) - 1) > 170)], u[1:][up & (np.arange(len(u) - 1) > 170)] - play / 2, atol=1e-12)
    down = (np.diff(u) < 0) & (np.arange(len(u) - 1) > 75) & (np.arange(len(u) - 1) < 150)
    np.testing.assert_allclose(out[1:][down], u[1:][down] + play / 2, atol=1e-12)


def test_delay_shifts_a_step_and_bias_offsets_it():
    out = drive(ActuatorConfig(enabled=True, delay_s=0.025, bias_deg=0.5), np.r_[np.zeros(10), np.ones(90)])
    b = math.radians(0.5)
    assert np.all(out[:35] == b) and np.all(out[35:] == 1.0 + b)


@pytest.mark.parametrize("mode, final", [("zero", 0.0), ("hardover", math.radians(5.0)), ("stuck", None)])
def test_failure_modes(mode, final):
    cfg = ActuatorConfig(enabled=True, position_limit_deg=5.0, failure=mode, failure_time_s=0.05)
    u = np.full(100, math.radians(2.0))
    out = drive(cfg, u)
    assert out[49] == pytest.approx(math.radians(2.0))
    if final is None:
        assert np.all(out[50:] == out[49])
    else:
        assert out[-1] == pytest.approx(final)


def test_sensor_noise_statistics_seed_and_flat_spectrum():
    cfg = SensorConfig(enabled=True, noise_deg=0.2, seed=42)
    s = Sensor(cfg, T)
    n = 2**16
    x = np.degrees([s.measure(0.0, 0.0)[0] for _ in range(n)])
    assert abs(x.mean()) < 4 * 0.2 / math.sqrt(n)  # mean within 4 standard errors
    assert x.std() == pytest.approx(0.2, rel=0.02)
    s.reset()
    assert np.degrees(s.measure(0.0, 0.0)[0]) == x[0]  # same seed, same noise
    # white: the periodogram is flat up to the sample rate (band averages within 10 % of each other)
    p = np.abs(np.fft.rfft(x)) ** 2
    bands = [p[1 + i * len(p) // 8: (i + 1) * len(p) // 8].mean() for i in range(8)]
    assert max(bands) / min(bands) < 1.1


def test_sensor_noise_is_the_seeded_stream_drawn_one_at_a_time():
    # The sensor draws its normals in blocks (speed); the values must be those of drawing each
    # one when needed: drift (after the first sample), then pitch and rate noise, per sample.
    cfg = SensorConfig(enabled=True, noise_deg=0.2, rate_noise_deg_s=0.3, drift_deg_sqrt_s=0.1, seed=9)
    s = Sensor(cfg, T)
    got = [s.measure(0.0, 0.0) for _ in range(5000)]  # more than one block of 4096 normals
    rng = np.random.default_rng(np.random.SeedSequence(9))
    drift, want, f = 0.0, [], None
    for k in range(5000):
        if k:
            drift += math.radians(0.1) * math.sqrt(T) * rng.standard_normal()
        n1, n2 = rng.standard_normal(2)
        # the sensor's own arithmetic: true value + bias + drift + noise (true value and biases
        # 0), then its (here unit-gain) filter step f + 1 (x - f)
        x = (0.0 + 0.0 + drift + math.radians(0.2) * n1, 0.0 + 0.0 + math.radians(0.3) * n2)
        f = x if f is None else (f[0] + 1.0 * (x[0] - f[0]), f[1] + 1.0 * (x[1] - f[1]))
        want.append(f)
    assert got == want


def test_sensor_quantisation_bias_and_sample_rate():
    s = Sensor(SensorConfig(enabled=True, quantisation_deg=0.1, bias_deg=0.03, sample_period_s=0.005), T)
    vals = [s.measure(math.radians(1.234 + 0.001 * k), 0.0)[0] for k in range(20)]
    deg = np.degrees(vals)
    np.testing.assert_allclose(deg / 0.1, np.round(deg / 0.1), atol=1e-9)  # on the 0.1 deg grid
    assert len(set(vals[0:5])) == 1 and len(set(vals[5:10])) == 1  # holds between its samples
    assert deg[0] == pytest.approx(1.3)  # 1.234 + 0.03 rounded


def test_sensor_drift_variance_grows_linearly_in_time():
    sigma = 0.5
    ends = {1.0: [], 4.0: []}
    for seed in range(300):
        s = Sensor(SensorConfig(enabled=True, drift_deg_sqrt_s=sigma, sample_period_s=0.01, seed=seed), T)
        vals = [s.measure(0.0, 0.0)[0] for _ in range(4001)]
        ends[1.0].append(math.degrees(vals[1000]))
        ends[4.0].append(math.degrees(vals[4000]))
    v1, v4 = np.var(ends[1.0]), np.var(ends[4.0])
    assert v1 == pytest.approx(sigma**2 * 1.0, rel=0.2)
    assert v4 / v1 == pytest.approx(4.0, rel=0.25)


@pytest.mark.parametrize("lag_s, continuous_tol_deg", [(0.005, 0.05), (0.01, 0.05), (0.02, 0.06)])
def test_in_the_loop_servo_lag_matches_the_linear_models(lag_s, continuous_tol_deg):
    """Against the exact sampled-data loop with the servo: 1e-11 deg (the bench's 1e-4). Against
    python-control's continuous loop with the lag: the controller's sample-and-hold difference
    (0.042 deg without a servo) grows as the lag eats phase margin: measured 0.0451 / 0.0474 /
    0.0507 deg at 5 / 10 / 20 ms, so within the bench's 0.05 deg up to about 15 ms."""
    s = scenario_with(actuator={"enabled": True, "lag_time_constant_s": lag_s}, simulation={"linearized": True})
    check = cross_check(fly(s))[0]
    assert check.sampled_data_max_abs_error_deg < 1e-4
    assert check.max_abs_error_deg < continuous_tol_deg


def test_devices_off_reproduce_the_ideal_flight_exactly():
    ideal = fly(scenario_with(simulation={"duration_s": 5.0}))
    off = fly(scenario_with(simulation={"duration_s": 5.0}, actuator={"enabled": False, "lag_time_constant_s": 0.1},
                            sensor={"enabled": False, "noise_deg": 1.0}))
    for name in ("theta_rad", "u_rad", "altitude_m", "moment_n_m"):
        np.testing.assert_array_equal(getattr(ideal, name), getattr(off, name))
    np.testing.assert_array_equal(ideal.delta_rad, ideal.u_rad)
    np.testing.assert_array_equal(ideal.theta_meas_rad, ideal.theta_rad)


def test_controller_sees_only_the_measurement_and_both_are_recorded():
    tr = fly(scenario_with(sensor={"enabled": True, "noise_deg": 0.05, "seed": 3}, simulation={"duration_s": 3.0}))
    assert np.std(np.degrees(tr.theta_meas_rad - tr.theta_rad)) == pytest.approx(0.05, rel=0.1)
    # the P term is computed from the measured pitch
    np.testing.assert_allclose(tr.p_term_rad, 12.5 * (tr.theta_ref_rad - tr.theta_meas_rad), rtol=1e-12, atol=1e-15)


def test_position_limited_actuator_winds_up_the_integral_no_further():
    s = scenario_with(controller={"kp": 2.0, "ki": 5.0, "kd": 0.0}, actuator={"enabled": True, "position_limit_deg": 0.5},
                      simulation={"duration_s": 6.0})
    tr = fly(s)
    assert np.max(np.abs(tr.delta_rad)) <= math.radians(0.5) + 1e-15
    assert np.max(np.abs(tr.u_rad)) < 0.2  # without anti-windup the integral would grow far beyond


def test_campaign_samples_with_a_sensor_fly_alone_with_their_own_noise(tmp_path):
    from mpbft_mj.campaigns import montecarlo as mc

    f = tmp_path / "mc.toml"
    f.write_text("""
[simulation]
duration_s = 3.0
[sensor]
enabled = true
noise_deg = 0.05
[actuator]
enabled = true
lag_time_constant_s = 0.02
[[dispersion]]
parameter = "actuator.lag_time_constant_s"
distribution = "uniform"
low = 0.01
high = 0.03
""")
    camp = mc.load_campaign(f, runs=3, seed=5)
    rows = mc.run_batch(camp.to_json(), [0, 1, 2], camp.seeds())
    again = mc.run_batch(camp.to_json(), [2], [camp.seeds()[2]])
    assert all(r["status"] == "ok" for r in rows)
    assert len({r["itae_deg_s2"] for r in rows}) == 3
    assert again[0]["itae_deg_s2"] == rows[2]["itae_deg_s2"]  # sample i is the same alone or in a batch


@pytest.mark.parametrize("lag_s", [0.0, 0.02])
def test_an_actuator_delay_is_exact_in_the_sampled_data_model(lag_s):
    # The delay (whole control periods before the servo) is a delay line in the sampled-data
    # loop: with the linearized plant MuJoCo equals it to integration error (bound 1e-9 deg).
    from mpbft_mj import linear

    s = scenario_with(simulation={"duration_s": 4.0, "linearized": True},
                      actuator={"enabled": True, "delay_s": 0.004, "lag_time_constant_s": lag_s})
    tr = fly(s)
    model = linear.response(s, sampled_data=True, t_s=tr.t_s)
    assert np.max(np.abs(np.degrees(tr.theta_rad - model.theta_rad))) <= 1e-9
