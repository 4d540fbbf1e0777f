"""Wind (issue 7): the Dryden generator against its analytic spectra and intensities, the steady
profiles and the 1-cos gust against their closed forms, the normal-force moment's sign and size,
the wind's moment in the loop against the linear model driven by it, the drawn nozzle, and wind
off (or on with no wind) = the still-air flight exactly."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from scipy.signal import welch

from mpbft_mj import linear
from mpbft_mj.errors import ConfigError
from mpbft_mj.physics.model import build, nozzle_quat_wxyz
from mpbft_mj.config import Scenario, WindConfig
from mpbft_mj.engine import Flight, fly
from mpbft_mj.physics.wind import (FT_M, KT_M_S, DrydenTurbulence, Wind, dryden_scales, gust_m_s, psd_u, psd_w,
                           steady_speed_m_s)

from conftest import scenario_with


def _generate(intensity: str, height_m: float, airspeed, n: int, dt: float, seed: int = 3) -> np.ndarray:
    gen = DrydenTurbulence(intensity, scale=1.0, seed=seed, dt_s=dt, n_steps=n)
    speeds = np.broadcast_to(np.asarray(airspeed, dtype=float), (n,))
    return np.array([gen.step(height_m, float(v)) for v in speeds])


@pytest.fixture(scope="module")
def moderate_record():
    """2^20 steps of 5 ms (87 min) of moderate turbulence at 15 m, 40 m/s: about 2200 correlation
    times of u (L_u/V = 2.3 s) and 14000 of w (0.375 s)."""
    dt, n = 0.005, 2**20
    return dt, _generate("moderate", 15.0, 40.0, n, dt)


def test_dryden_psd_matches_the_analytic_spectra_over_the_band(moderate_record):
    dt, rec = moderate_record
    s_u, s_w, l_u, l_w = dryden_scales("moderate", 15.0)
    f, p_u = welch(rec[:, 0], fs=1 / dt, nperseg=2**14)
    _, p_w = welch(rec[:, 1], fs=1 / dt, nperseg=2**14)
    omega = 2 * np.pi * f
    # Welch gives the one-sided PSD per Hz; the Dryden forms are per rad/s: divide by 2 pi.
    # Band 0.03-10 Hz (a twentieth of the sample rate, where aliasing of the sampled process adds
    # under 1 %); in each of six log bands ~130 averaged segments times the bins give a few %
    # scatter, so 10 % is a real test of the shape (a wrong L or a first-order w would miss by 30 %+).
    edges = [0.03, 0.1, 0.3, 1.0, 3.0, 10.0]
    for lo, hi in zip(edges[:-1], edges[1:]):
        m = (f >= lo) & (f < hi)
        ratio_u = (p_u[m] / (2 * np.pi)).mean() / psd_u(omega[m], s_u, l_u, 40.0).mean()
        ratio_w = (p_w[m] / (2 * np.pi)).mean() / psd_w(omega[m], s_w, l_w, 40.0).mean()
        assert ratio_u == pytest.approx(1.0, abs=0.10), (lo, hi, ratio_u)
        assert ratio_w == pytest.approx(1.0, abs=0.10), (lo, hi, ratio_w)


def test_dryden_variance_is_the_chosen_intensity(moderate_record):
    _, rec = moderate_record
    s_u, s_w, _, _ = dryden_scales("moderate", 15.0)
    # the sample variance of a record of N correlation times scatters by about sqrt(2/N): 3 % for
    # u's 2200, 1.2 % for w's 14000; tolerances are 3 sigma
    assert rec[:, 0].std() == pytest.approx(s_u, rel=0.09)
    assert rec[:, 1].std() == pytest.approx(s_w, rel=0.036)
    assert abs(rec[:, 0].mean()) < 0.1 * s_u and abs(rec[:, 1].mean()) < 0.05 * s_w


def test_dryden_variance_survives_a_change_of_airspeed():
    """The filter state is scale-free in T = L/V: halving the time scale mid-run does not jump the
    variance. 2 x 2^18 steps of 5 ms, w only (its correlation time is short enough)."""
    n, dt = 2**19, 0.005
    speeds = np.where(np.arange(n) < n // 2, 15.0, 60.0)
    rec = _generate("severe", 15.0, speeds, n, dt)
    _, s_w, _, _ = dryden_scales("severe", 15.0)
    for half in (rec[: n // 2, 1], rec[n // 2:, 1]):
        assert half.std() == pytest.approx(s_w, rel=0.06)


def test_dryden_intensities_follow_mil_f_8785c():
    # low altitude, h = 20 ft: sigma_w = 0.1 W20, L_w = h, sigma_u / sigma_w = 1/(0.177+0.000823 h)^0.4
    for name, w20_kt in (("light", 15.0), ("moderate", 30.0), ("severe", 45.0)):
        s_u, s_w, l_u, l_w = dryden_scales(name, 20 * FT_M)
        assert s_w == pytest.approx(0.1 * w20_kt * KT_M_S, rel=1e-12)
        assert l_w == pytest.approx(20 * FT_M, rel=1e-12)
        assert s_u / s_w == pytest.approx((0.177 + 0.000823 * 20) ** -0.4, rel=1e-12)
        assert l_u == pytest.approx(20 * FT_M / (0.177 + 0.000823 * 20) ** 1.2, rel=1e-12)
    # the interpolation zone joins both models without a jump
    for name in ("light", "moderate", "severe"):
        for h_ft in (1000.0, 2000.0):
            below, above = dryden_scales(name, (h_ft - 1e-6) * FT_M), dryden_scales(name, (h_ft + 1e-6) * FT_M)
            np.testing.assert_allclose(below, above, rtol=1e-5)
    # above 2000 ft the scale length is 1750 ft, and severe is stronger than light
    assert dryden_scales("moderate", 3000.0)[2] == pytest.approx(1750 * FT_M)
    assert dryden_scales("severe", 3000.0)[0] > dryden_scales("moderate", 3000.0)[0] > dryden_scales("light", 3000.0)[0]


def test_same_seed_same_turbulence_other_seed_other():
    a = _generate("light", 30.0, 20.0, 2000, 0.001, seed=5)
    b = _generate("light", 30.0, 20.0, 2000, 0.001, seed=5)
    c = _generate("light", 30.0, 20.0, 2000, 0.001, seed=6)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)


def test_steady_profiles_and_gust_closed_forms():
    power = WindConfig(enabled=True, speed_m_s=8.0, reference_height_m=10.0, profile="power", shear_exponent=0.2)
    assert steady_speed_m_s(power, 40.0) == pytest.approx(8.0 * 4.0**0.2, rel=1e-14)
    log = WindConfig(enabled=True, speed_m_s=8.0, reference_height_m=10.0, profile="log", roughness_length_m=0.05)
    assert steady_speed_m_s(log, 100.0) == pytest.approx(8.0 * math.log(2000.0) / math.log(200.0), rel=1e-14)
    assert steady_speed_m_s(log, 0.01) == 0.0
    assert steady_speed_m_s(WindConfig(enabled=True, speed_m_s=-3.0), 900.0) == -3.0
    gust = WindConfig(enabled=True, gust_amplitude_m_s=6.0, gust_start_s=2.0, gust_duration_s=1.5)
    assert gust_m_s(gust, 1.999) == 0.0 and gust_m_s(gust, 3.501) == 0.0
    assert gust_m_s(gust, 2.75) == pytest.approx(6.0, rel=1e-14)  # the peak at mid-length
    t = np.linspace(2.0, 3.5, 30001)
    area = np.trapezoid([gust_m_s(gust, x) for x in t], t)
    assert area == pytest.approx(6.0 * 1.5 / 2.0, rel=1e-8)


def test_normal_force_moment_sign_and_size():
    cfg = WindConfig(enabled=True, cop_offset_m=1.5, normal_force_slope_per_rad=2.0, crossflow_drag_coefficient=1.2)
    wind = Wind(cfg, reference_area_m2=12.6, dt_s=0.001, n_steps=1)
    rho = 1.2
    # vertical, at rest, wind 10 m/s towards +x: pure crossflow, |N| = 1/2 rho S C_dc W^2 pushing +x;
    # with the centre of pressure below the CoM the nose turns into the wind (towards -x): nose-up.
    m = wind.pitch_moment_n_m(0.0, 0.0, 10.0, 0.0, rho)
    assert m == pytest.approx(1.5 * 0.5 * rho * 12.6 * 1.2 * 100.0, rel=1e-14)
    assert m > 0
    assert wind.pitch_moment_n_m(0.0, 0.0, -10.0, 0.0, rho) == pytest.approx(-m, rel=1e-14)
    # descending at 50 m/s in a 5 m/s crosswind: the linear term C_N_alpha sin a |cos a| joins in
    va, vn = -50.0, -5.0
    expect = 1.5 * (-0.5 * rho * 12.6 * vn * (2.0 * abs(va) + 1.2 * abs(vn)))
    assert wind.pitch_moment_n_m(0.0, -50.0, 5.0, 0.0, rho) == pytest.approx(expect, rel=1e-14)
    # by default only what the wind changes: no wind, no moment, whatever the motion
    assert wind.pitch_moment_n_m(0.1, -50.0, 0.0, 0.0, rho) == 0.0
    full = Wind(WindConfig(enabled=True, still_air_moment=True), reference_area_m2=12.6, dt_s=0.001, n_steps=1)
    assert full.pitch_moment_n_m(0.1, -50.0, 0.0, 0.0, rho) != 0.0


def test_wind_on_without_any_wind_is_the_still_air_flight_exactly():
    base = scenario_with(simulation={"duration_s": 4.0})
    calm = fly(base)
    on = fly(base.replace(wind=WindConfig(enabled=True)))
    for name in ("theta_rad", "q_rad_s", "u_rad", "altitude_m", "vz_m_s"):
        assert np.array_equal(getattr(calm, name), getattr(on, name)), name
    assert not on.aero_moment_n_m.any()


def test_gust_moment_in_the_loop_matches_the_linear_model_driven_by_it():
    """A 1-cos crosswind gust during the step. The wind's moment depends on the state, so it is
    taken from the MuJoCo trace (held over each 1 ms step, as the loop holds the air) and fed to the
    exact sampled-data linear loop as its disturbance input. What remains is the moment's variation
    within a step (theta moves by q dt while the moment is held): measured 5.1e-5 deg against a
    1.16 deg effect of the gust."""
    s = scenario_with(simulation={"duration_s": 6.0, "linearized": True},
                      wind={"enabled": True, "gust_amplitude_m_s": 8.0, "gust_start_s": 2.0, "gust_duration_s": 1.0})
    tr = fly(s)
    assert np.abs(tr.aero_moment_n_m).max() > 1000.0  # a real push: 5.6 kN m at the peak
    loop = linear.closed_loop(s, sample_period_s=s.sim.control_period_s, for_response=True)
    r = linear.reference_samples(s, tr.t_s)
    u_in = np.vstack([r, tr.aero_moment_n_m, np.zeros_like(r)])
    x = linear._simulate_discrete(loop, u_in, linear.initial_state(s))
    theta_lin = (loop.C @ x + loop.D @ u_in)[0]
    gap = np.degrees(np.abs(tr.theta_rad - theta_lin)).max()
    effect = np.degrees(np.abs(tr.theta_rad - fly(s.replace(wind=WindConfig())).theta_rad)).max()
    assert effect > 0.05  # the gust moves the vehicle visibly ...
    assert gap < 2e-4  # ... and the linear loop driven by the gust's moment moves it the same way


def test_turbulent_flight_is_seeded_and_recorded():
    s = scenario_with(simulation={"duration_s": 3.0}, wind={"enabled": True, "speed_m_s": 5.0, "turbulence": "moderate", "seed": 11})
    a, b = fly(s), fly(s)
    assert np.array_equal(a.theta_rad, b.theta_rad) and np.array_equal(a.wind_x_m_s, b.wind_x_m_s)
    c = fly(scenario_with(s, wind={"seed": 12}))
    assert not np.array_equal(a.wind_x_m_s, c.wind_x_m_s)
    assert a.wind_x_m_s.std() > 0.5 and a.wind_z_m_s.std() > 0.5  # moderate at 1500 m: sigma 3.2 m/s


def test_drawn_nozzle_follows_the_delivered_angle():
    """The trace's nozzle angle is the delivered gimbal angle clipped to the gimbal limit; the
    sinks turn the MJCF's nozzle geom about the gimbal point by it (model.nozzle_quat_wxyz)."""
    s = scenario_with(simulation={"duration_s": 1.5}, actuator={"enabled": True, "lag_time_constant_s": 0.05})
    tr = Flight(s).run()
    limit = math.radians(s.controller.gimbal_limit_deg)
    assert np.abs(tr.delta_rad).max() > limit  # the demand exceeds the limit: clipping is exercised
    np.testing.assert_array_equal(tr.nozzle_rad, np.clip(tr.delta_rad, -limit, limit))
    # with the lag the nozzle trails the command
    k = int(round(1.0 / s.sim.control_period_s)) + 5
    assert abs(tr.nozzle_rad[k]) < abs(tr.u_rad[k])
    # a positive angle swings the nozzle exit towards -x (the exhaust side of a nose-up moment):
    # the exit point, below the gimbal, turned about +y by the drawn quaternion
    m = build(s).model
    g = m.geom("nozzle").id
    exit_rel = np.array([0.0, 0.0, m.geom_pos[g][2] - m.geom_size[g][1] + s.vehicle.moment_arm_m])
    assert exit_rel[2] < 0  # the exit hangs below the gimbal point
    turned = np.empty(3)
    mujoco.mju_rotVecQuat(turned, exit_rel, np.array(nozzle_quat_wxyz(0.1)))
    assert turned[0] < 0
    assert int(m.geom_bodyid[g]) == m.body("rocket").id  # a geom of the rocket, not a body of its own


@pytest.mark.parametrize("table, message", [
    ({"profile": "cubic"}, "wind.profile = 'cubic': must be one of uniform, power, log"),
    ({"turbulence": "extreme"}, "wind.turbulence = 'extreme': must be one of none, light, moderate, severe"),
    ({"gust_duration_s": 0.0}, "wind.gust_duration_s = 0.0: must be > 0"),
    ({"seed": -1}, "wind.seed = -1: must be an integer within 0..4294967295"),
    ({"profile": "log", "reference_height_m": 0.01}, "must exceed wind.roughness_length_m"),
])
def test_bad_wind_tables_are_one_line_errors(table, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        Scenario.from_dict({"wind": table})


def test_campaign_disperses_wind_and_gives_each_sample_its_own_turbulence(tmp_path):
    from mpbft_mj.campaigns import montecarlo as mc

    f = tmp_path / "mc.toml"
    f.write_text("""
[simulation]
duration_s = 2.0
[wind]
enabled = true
turbulence = "light"
[[dispersion]]
parameter = "wind.speed_m_s"
distribution = "normal"
mean = 0.0
std = 3.0
[[dispersion]]
parameter = "wind.cop_offset_m"
distribution = "uniform"
low = 0.5
high = 1.5
""")
    camp = mc.load_campaign(f, runs=3, seed=9)
    rows = mc.run_batch(camp.to_json(), [0, 1, 2], camp.seeds())
    again = mc.run_batch(camp.to_json(), [1], [camp.seeds()[1]])
    assert all(r["status"] == "ok" for r in rows)
    assert len({r["itae_deg_s2"] for r in rows}) == 3
    assert again[0]["itae_deg_s2"] == rows[1]["itae_deg_s2"]  # sample i is the same alone or in a batch
    assert len({r["in:wind.speed_m_s"] for r in rows}) == 3


def test_lateral_dryden_v_has_the_w_form_spectrum_with_l_u_and_leaves_u_and_w_alone():
    """The 6-DOF vehicle's lateral component: MIL-F-8785C's Phi_v (the w form) with L_v = L_u and
    sigma_v = sigma_u, from a stream of its own, so that u and w are bit for bit the planar ones.
    2^19 steps of 5 ms at 15 m, 40 m/s: ~1100 correlation times of v (L_u/V = 2.3 s); the variance
    scatters by ~sqrt(2/1100) = 4 %, 3 sigma 13 %; the PSD in log bands as the test above (12 %)."""
    dt, n = 0.005, 2**19
    plain = DrydenTurbulence("moderate", scale=1.0, seed=5, dt_s=dt, n_steps=n)
    three = DrydenTurbulence("moderate", scale=1.0, seed=5, dt_s=dt, n_steps=n, lateral=True)
    uw = np.array([plain.step(15.0, 40.0) for _ in range(n)])
    uvw = np.array([three.step(15.0, 40.0) for _ in range(n)])
    np.testing.assert_array_equal(uvw[:, [0, 2]], uw)
    s_u, _, l_u, _ = dryden_scales("moderate", 15.0)
    v = uvw[:, 1]
    assert v.std() == pytest.approx(s_u, rel=0.13) and abs(v.mean()) < 0.12 * s_u
    assert abs(np.corrcoef(v, uw[:, 0])[0, 1]) < 0.05 and abs(np.corrcoef(v, uw[:, 1])[0, 1]) < 0.05
    f, p_v = welch(v, fs=1 / dt, nperseg=2**14)
    omega = 2 * np.pi * f
    for lo, hi in zip([0.03, 0.1, 0.3, 1.0], [0.1, 0.3, 1.0, 3.0]):
        m = (f >= lo) & (f < hi)
        ratio = (p_v[m] / (2 * np.pi)).mean() / psd_w(omega[m], s_u, l_u, 40.0).mean()
        assert ratio == pytest.approx(1.0, abs=0.12), (lo, hi, ratio)


def test_the_3d_wind_blows_towards_its_direction_and_the_planar_model_refuses_one():
    from mpbft_mj.physics.wind import Wind

    cfg = WindConfig(enabled=True, speed_m_s=6.0, direction_deg=30.0, gust_amplitude_m_s=2.0, gust_start_s=0.0,
                     gust_duration_s=2.0)
    w = Wind(cfg, reference_area_m2=1.0, dt_s=0.01, n_steps=10, lateral=True)
    wx, wy, wz = w.sample3(1.0, 50.0, (0.0, 0.0, 0.0))  # the gust at its peak: 6 + 2 m/s along 30 deg
    assert (wx, wy, wz) == pytest.approx((8.0 * math.cos(math.radians(30)), 8.0 * math.sin(math.radians(30)), 0.0))
    with pytest.raises(ConfigError, match="wind.direction_deg = 30.0 needs simulation.dof = 6"):
        Scenario().with_values({"wind.enabled": True, "wind.direction_deg": 30.0})


def test_the_3d_normal_force_is_the_planar_one_in_the_pitch_plane_and_turns_with_the_body():
    """normal_force_body_n against normal_force_moment_n_m (the planar force, moment / cop) for
    velocities in the pitch plane, and its axial symmetry: rolling the body and the crossflow
    together turns the force with them and keeps its size."""
    from scipy.spatial.transform import Rotation

    from mpbft_mj.physics.wind import normal_force_body_n, normal_force_moment_n_m

    rng = np.random.default_rng(1)
    for _ in range(20):
        th = rng.uniform(-0.5, 0.5)
        vx, vz = rng.normal(scale=20.0, size=2)
        r = Rotation.from_euler("y", -th).as_matrix().reshape(-1).tolist()  # the package's pitch
        nx, ny = normal_force_body_n(r, vx, 0.0, vz, 1.1, 0.6, 2.0, 1.2)
        planar = normal_force_moment_n_m(th, vx, vz, 1.1, 0.6, 2.0, 1.2, 1.0)
        assert nx == pytest.approx(planar, rel=1e-12, abs=1e-12) and ny == 0.0
        roll = rng.uniform(-np.pi, np.pi)
        rolled = (Rotation.from_euler("y", -th) * Rotation.from_euler("z", roll)).as_matrix()
        nx2, ny2 = normal_force_body_n(rolled.reshape(-1).tolist(), vx, 0.0, vz, 1.1, 0.6, 2.0, 1.2)
        # the same force in the world, seen from the rolled body axes
        assert np.hypot(nx2, ny2) == pytest.approx(abs(nx), rel=1e-12, abs=1e-12)
        world = rolled @ np.array([nx2, ny2, 0.0])
        plain = Rotation.from_euler("y", -th).as_matrix() @ np.array([nx, 0.0, 0.0])
        assert world == pytest.approx(plain, abs=1e-9)


def test_a_batch_with_one_turbulent_vehicle_among_windy_ones_flies_each_as_alone():
    # Found with the 6-DOF wind: two windy vehicles of which only one turbulent made the Dryden
    # lanes floats while the wind's were arrays (a TypeError in the batch). Each flies as alone.
    from mpbft_mj.engine import fly_many
    from mpbft_mj.trace import PLANAR_NAMES

    b = Scenario().with_values({"simulation.duration_s": 2.0})
    ss = [b.with_values({"wind.enabled": True, "wind.speed_m_s": 3.0}),
          b.with_values({"wind.enabled": True, "wind.turbulence": "light", "wind.seed": 2}), b]
    for tr, s in zip(fly_many(ss), ss):
        alone = fly(s)
        for name in PLANAR_NAMES:
            assert np.array_equal(getattr(tr, name), getattr(alone, name), equal_nan=True), name
