"""The run loop: determinism, callback hygiene, divergence, the model itself, vertical dynamics."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mpbft_mj.physics import atmosphere
from mpbft_mj.physics import air
from mpbft_mj.errors import SimulationDiverged
from mpbft_mj.physics.model import build, pitch_quaternion_wxyz
from mpbft_mj.config import Scenario
from mpbft_mj.engine import fly

from conftest import scenario_with


def test_a_run_is_deterministic():
    s = scenario_with(simulation={"duration_s": 3.0})
    a, b = fly(s), fly(s)
    for name in ("theta_rad", "q_rad_s", "u_rad", "altitude_m", "vz_m_s", "quat_wxyz"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_one_row_per_control_sample_with_the_end_included():
    tr = fly(scenario_with(simulation={"duration_s": 2.0, "physics_dt_s": 0.0005, "control_period_s": 0.002}))
    assert len(tr) == 1001 and tr.t_s[0] == 0.0 and tr.t_s[-1] == pytest.approx(2.0)
    assert tr.complete and tr.stop_reason is None
    # the command steps at the first sample at/after 1 s
    assert tr.theta_ref_rad[tr.t_s < 1.0 - 1e-9].max() == 0.0
    assert np.all(tr.theta_ref_rad[tr.t_s >= 1.0 - 1e-9] == pytest.approx(math.radians(5.0)))


@pytest.mark.parametrize("integrator", ["RK4", "Euler", "implicitfast"])
def test_controller_updates_once_per_period_whatever_the_integrator(integrator):
    # With a pure integral controller on a constant error, u = Ki * e * t at each sample. RK4 calls
    # mjcb_control four times a step: if it updated on each call the integral would run 4x fast.
    s = scenario_with(controller={"kp": 0.0, "ki": 1.0, "kd": 0.0},
                      vehicle={"control_effectiveness_n_m_rad": 1e-9},  # keep the vehicle still
                      command={"step_time_s": 0.0}, simulation={"integrator": integrator, "duration_s": 1.0})
    tr = fly(s)
    expected = math.radians(5.0) * tr.t_s
    np.testing.assert_allclose(tr.u_rad, expected, rtol=1e-6, atol=1e-12)


def test_callbacks_are_removed_after_a_run_and_after_a_failed_run():
    fly(scenario_with(simulation={"duration_s": 1.5}))
    assert mujoco.get_mjcb_control() is None and mujoco.get_mjcb_passive() is None
    with pytest.raises(SimulationDiverged):
        fly(scenario_with(controller={"kp": 2000.0}, simulation={"duration_s": 5.0}))
    assert mujoco.get_mjcb_control() is None and mujoco.get_mjcb_passive() is None


def test_unstable_loop_stops_with_a_clear_error_and_keeps_the_partial_trace():
    # kp = 2000 makes the 1 kHz sampled loop unstable: pitch grows until it leaves (-90, 90) deg.
    with pytest.raises(SimulationDiverged, match="left the") as info:
        fly(scenario_with(controller={"kp": 2000.0}, simulation={"duration_s": 5.0}))
    tr = info.value.trace
    assert not tr.complete and "SimulationDiverged" in tr.stop_reason
    assert 1000 < len(tr) < 5001 and np.all(np.isfinite(tr.theta_rad))


def test_mujoco_reset_on_a_bad_state_is_an_error_not_a_silent_restart():
    # A 1 g vehicle under 1e9 N: accelerations past MuJoCo's limit (1e10), so MuJoCo warns (bad
    # qacc) and resets the data. The loop must raise instead of continuing from the reset state.
    s = scenario_with(vehicle={"thrust_n": 1e9, "mass_kg": 1e-3, "inertia_yy_kg_m2": 1e-3}, engine={"propellant_kg": 0.0},
                      initial={"pitch_deg": 1.0}, simulation={"duration_s": 1.5})
    with pytest.raises(SimulationDiverged, match="MuJoCo|diverged"):
        fly(s)


def test_model_mass_matrix_is_the_vehicle_mass_and_pitch_inertia():
    s = scenario_with(vehicle={"mass_kg": 3100.0, "inertia_yy_kg_m2": 5100.0})
    r = build(s)
    d = mujoco.MjData(r.model)
    d.qpos[r.pitch_qpos] = 0.3
    mujoco.mj_forward(r.model, d)
    full = np.zeros((r.model.nv, r.model.nv))
    mujoco.mj_fullM(r.model, d, full)
    np.testing.assert_allclose(np.diag(full)[[r.altitude_dof, r.pitch_dof]], [3100.0, 5100.0], rtol=1e-12)
    assert abs(full[r.altitude_dof, r.pitch_dof]) < 1e-9  # hinge through the CoM: decoupled


def test_recorded_orientation_is_the_hinge_rotation_nose_up_positive():
    tr = fly(scenario_with(simulation={"duration_s": 2.0}))
    np.testing.assert_allclose(tr.quat_wxyz, pitch_quaternion_wxyz(tr.theta_rad), atol=1e-12)
    # positive pitch tilts the nose (body +z) towards -x (nose-up about the vehicle's right, -y)
    k = int(np.argmax(tr.theta_rad))
    w, x, y, z = tr.quat_wxyz[k]
    nose_x = 2 * (x * z + w * y)  # x component of R @ [0, 0, 1]
    assert tr.theta_rad[k] > 0 and nose_x == pytest.approx(-math.sin(tr.theta_rad[k]), abs=1e-12)


def test_a_model_test_that_fails_on_any_mujoco_warning():
    r = build(Scenario())
    d = mujoco.MjData(r.model)
    d.qpos[r.altitude_qpos] = 100.0
    for _ in range(100):
        mujoco.mj_step(r.model, d)
    assert all(d.warning[i].number == 0 for i in range(len(d.warning)))


# -- atmosphere and vertical dynamics -------------------------------------------------------------


@pytest.mark.parametrize("h_m, rho", [(0.0, 1.2250), (5000.0, 0.73643), (11000.0, 0.36480), (20000.0, 0.088910)])
def test_density_matches_published_us76_values_at_geometric_altitudes(h_m, rho):
    # U.S. Standard Atmosphere 1976 tables (geometric altitude), to 0.1 %
    assert atmosphere.density_kg_m3(h_m) == pytest.approx(rho, rel=1e-3)
    assert air.density_lookup()(h_m) == pytest.approx(rho, rel=1e-3)


def test_density_lookup_matches_the_library_between_grid_points():
    rng = np.random.default_rng(3)
    rho = air.density_lookup()
    for h in rng.uniform(0.0, 85_000.0, 300):
        assert rho(h) == pytest.approx(atmosphere.density_kg_m3(h), rel=1e-6)


def test_constant_thrust_without_drag_matches_the_closed_form_of_eq1():
    s = scenario_with(simulation={"drag": False, "duration_s": 10.0})
    tr = fly(s)
    a = s.vehicle.thrust_n / s.vehicle.mass_kg - s.sim.gravity_m_s2
    h0, v0 = s.initial.altitude_m, s.initial.vertical_speed_m_s
    # constant acceleration: RK4 is exact up to rounding
    np.testing.assert_allclose(tr.vz_m_s, v0 + a * tr.t_s, atol=1e-9)
    np.testing.assert_allclose(tr.altitude_m, h0 + v0 * tr.t_s + 0.5 * a * tr.t_s**2, atol=1e-8)


def test_vertical_motion_with_drag_matches_an_independent_scipy_integration():
    s = Scenario()
    tr = fly(s)
    v = s.vehicle

    def rhs(_t, x):
        h, vz = x
        drag = 0.5 * atmosphere.density_kg_m3(h + s.site.elevation_m) * vz * abs(vz) * v.drag_coefficient * v.reference_area_m2
        return [vz, (v.thrust_n - v.mass_kg * s.sim.gravity_m_s2 - drag) / v.mass_kg]

    sol = solve_ivp(rhs, (0.0, s.sim.duration_s), [s.initial.altitude_m, s.initial.vertical_speed_m_s],
                    t_eval=tr.t_s[::100], rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(tr.vz_m_s[::100], sol.y[1], rtol=1e-3, atol=1e-3)
    np.testing.assert_allclose(tr.altitude_m[::100], sol.y[0], rtol=1e-6)
    assert tr.vz_m_s[0] == -60.0 and tr.vz_m_s[-1] > tr.vz_m_s[0]  # the landing burn slows the descent


def test_contact_is_on_near_the_ground_and_the_vehicle_rests_on_its_feet():
    # Released just above the pad in a landing (a pitch step never touches the ground: it stops
    # there): it settles on the four feet, whose lowest point is 1.8 + 0.9 + 0.3 + 0.15 = 3.15 m
    # below the CoM (MuJoCo's soft contact sinks a little), and stands until its run ends.
    from mpbft_mj.assets import scenario_path

    s = scenario_with(Scenario.from_toml(scenario_path("landing")), initial={"altitude_m": 3.5,
                      "vertical_speed_m_s": -1.0, "pitch_deg": 0.0}, simulation={"duration_s": 6.0})
    tr = fly(s)
    assert "touchdown" in tr.events and tr.t_s[-1] > tr.events["touchdown"]["time_s"] + 2.5
    assert tr.altitude_m[-1] == pytest.approx(3.15, abs=0.06)
    assert abs(tr.vz_m_s[-1]) < 0.05


def test_a_mujoco_warning_stops_the_flight_in_the_control_period_it_happens(tmp_path, capsys):
    # Kd = 1e9 with a 1 ms filter: the derivative kick at the 1 s step (9e10 rad) is a control MuJoCo
    # calls "huge" (beyond 1e10) and zeroes (mjWARN_BADCTRL). Checked every control period, the
    # flight stops there: the partial trace ends at the sample of the step, and the reason is one
    # line. MuJoCo itself prints nothing.
    s = scenario_with(controller={"kd": 1e9, "derivative_filter_s": 1e-3}, simulation={"duration_s": 3.0})
    with pytest.raises(SimulationDiverged) as info:
        fly(s)
    tr = info.value.trace
    assert tr.t_s[-1] == pytest.approx(1.0) and not tr.complete
    assert "CTRL" in str(info.value) and "\n" not in str(info.value)
    out = capsys.readouterr()
    assert "WARNING" not in out.out + out.err
    assert mujoco.get_mju_user_warning() is None  # the warning handler is removed again
