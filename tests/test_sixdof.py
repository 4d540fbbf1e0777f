"""The 6-DOF plant (mpbft_mj.model6, assets/rocket6.xml) against closed forms and an independent
integration: its mass properties, the gimbal geometry's force and moment, torque-free precession,
conservation of energy and angular momentum, the nozzle's reaction on the body, and a scipy
integration of the same rigid-body equations (quaternion kinematics)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from mpbft_mj.errors import ConfigError
from mpbft_mj.model6 import GIMBALS, Vehicle6, attitude_euler_rad, build6, whole_vehicle_cg_m

V = Vehicle6()


def _data(rocket, altitude_m=100.0):
    d = mujoco.MjData(rocket.model)
    d.qpos[rocket.qpos_adr + 2] = altitude_m
    mujoco.mj_forward(rocket.model, d)
    return d


def _quat_mat(q):
    r = np.zeros(9)
    mujoco.mju_quat2Mat(r, np.asarray(q, dtype=float))
    return r.reshape(3, 3)


@pytest.mark.parametrize("gimbal", GIMBALS)
def test_the_whole_vehicle_has_the_parameters_mass_properties(gimbal):
    # Total mass, centre of mass and inertia about it, from MuJoCo's own composite-body algorithm
    # (the free joint's block of the mass matrix is about the body frame's origin; shifted to the
    # composite centre of mass by the parallel-axis theorem).
    r = build6(gimbal=gimbal)
    d = _data(r)
    m = r.model
    assert math.isclose(float(m.body_subtreemass[r.body_id]), V.mass_kg, rel_tol=1e-12)
    origin = d.xpos[r.body_id]
    cg = whole_vehicle_cg_m(r, d)
    offset = cg - origin
    want = 0.0 if gimbal == "ideal-torque" else -V.body_cg_z_m()
    assert np.allclose(offset, [0.0, 0.0, want], atol=1e-12)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    rot = full[r.dof_adr + 3:r.dof_adr + 6, r.dof_adr + 3:r.dof_adr + 6]
    about_cg = rot - V.mass_kg * (np.dot(offset, offset) * np.eye(3) - np.outer(offset, offset))
    assert np.allclose(np.diag(about_cg), [V.inertia_transverse_kg_m2, V.inertia_transverse_kg_m2, V.inertia_roll_kg_m2],
                       rtol=1e-12)
    assert np.allclose(about_cg - np.diag(np.diag(about_cg)), 0.0, atol=1e-9)


@pytest.mark.parametrize("delta_pitch, delta_yaw", [(0.02, 0.0), (0.0, -0.03), (0.05, 0.04)])
def test_the_thrust_force_at_the_gimbal_gives_the_derived_force_and_moment(delta_pitch, delta_yaw):
    # Thrust T along the nozzle axis at the gimbal point, l_g below the body frame's origin. The
    # nozzle turned by +delta_p about +y, then +delta_y about its own -x, points along
    #   n = Ry(dp) Rx(-dy) e_z = (sin dp cos dy, sin dy, cos dp cos dy),
    # so the force is T n and the moment about the origin r_g x T n, r_g = (0, 0, -l_g):
    #   (-l_g T sin dy, l_g T sin dp cos dy, 0)... with signs: about -y (pitch) l_g T sin dp cos dy
    #   (nose up for dp > 0), about +x (yaw) l_g T sin dy. Closed form; MuJoCo must agree to rounding.
    r = build6(gimbal="thrust-force")
    m = r.model
    d = mujoco.MjData(m)
    d.qpos[r.qpos_adr + 2] = 100.0
    d.qpos[r.gimbal_qpos[0]], d.qpos[r.gimbal_qpos[1]] = delta_pitch, delta_yaw
    thrust = 30000.0
    d.ctrl[r.thrust_actuator] = thrust
    d.ctrl[r.gimbal_actuators[0]], d.ctrl[r.gimbal_actuators[1]] = delta_pitch, delta_yaw  # servos at rest
    mujoco.mj_forward(m, d)
    l_g = -r.gimbal_pos_m[2]
    n = np.array([math.sin(delta_pitch) * math.cos(delta_yaw), math.sin(delta_yaw),
                  math.cos(delta_pitch) * math.cos(delta_yaw)])
    f = d.qfrc_actuator[r.dof_adr:r.dof_adr + 3]
    tau = d.qfrc_actuator[r.dof_adr + 3:r.dof_adr + 6]
    assert np.allclose(f, thrust * n, rtol=0, atol=1e-9 * thrust)
    assert np.allclose(tau, np.cross([0.0, 0.0, -l_g], thrust * n), rtol=0, atol=1e-9 * thrust)
    assert math.isclose(-tau[1], l_g * thrust * n[0], rel_tol=1e-12, abs_tol=1e-9)  # pitch moment about -y
    assert math.isclose(tau[0], l_g * thrust * math.sin(delta_yaw), rel_tol=1e-12, abs_tol=1e-9)  # yaw about +x
    # the thrust passes through both hinge axes: no moment on the gimbal (the servos are at rest)
    assert np.allclose(d.qfrc_actuator[list(r.gimbal_dof)], 0.0, atol=1e-9)


def test_the_ideal_torque_model_applies_the_gimbal_and_roll_torques_as_given():
    r = build6(gimbal="ideal-torque")
    d = _data(r)
    d.ctrl[r.thrust_actuator] = 30000.0
    d.ctrl[r.gimbal_actuators[0]], d.ctrl[r.gimbal_actuators[1]], d.ctrl[r.roll_actuator] = 700.0, -300.0, 120.0
    mujoco.mj_forward(r.model, d)
    assert np.allclose(d.qfrc_actuator[r.dof_adr:r.dof_adr + 6], [0, 0, 30000.0, -300.0, -700.0, 120.0], atol=1e-9)


def test_the_roll_torque_and_the_gimbal_travel_are_limited():
    r = build6(gimbal="thrust-force")
    d = _data(r)
    d.ctrl[r.roll_actuator] = 10 * V.roll_torque_limit_n_m
    d.ctrl[r.gimbal_actuators[0]] = 1.0  # far beyond the travel
    mujoco.mj_forward(r.model, d)
    assert math.isclose(d.actuator_force[r.roll_actuator], V.roll_torque_limit_n_m)
    for _ in range(2000):
        mujoco.mj_step(r.model, d)
    assert abs(d.qpos[r.gimbal_qpos[0]] - V.gimbal_limit_rad) < 1e-3


def test_torque_free_motion_of_an_axisymmetric_body_precesses_as_the_closed_form():
    # Euler's equations with I_x = I_y = I_t, no torque: w_z stays, and the transverse rate turns in
    # the body frame at lambda = (I_z - I_t) w_z / I_t: (w_x, w_y) = A (cos(lambda t), sin(lambda t)).
    # RK4 at 1 ms over 20 s: a global error of order (lambda h)^4 lambda t, far below the bound.
    r = build6(gimbal="ideal-torque", gravity_m_s2=0.0)
    m, d = r.model, _data(r)
    wx0, wz = 0.3, 2.0
    d.qvel[r.dof_adr + 3:r.dof_adr + 6] = [wx0, 0.0, wz]
    lam = (V.inertia_roll_kg_m2 - V.inertia_transverse_kg_m2) * wz / V.inertia_transverse_kg_m2
    worst = 0.0
    for k in range(1, 20001):
        mujoco.mj_step(m, d)
        if k % 500 == 0:
            t = k * m.opt.timestep
            want = [wx0 * math.cos(lam * t), wx0 * math.sin(lam * t), wz]
            worst = max(worst, float(np.max(np.abs(d.qvel[r.dof_adr + 3:r.dof_adr + 6] - want))))
    assert worst < 1e-9, worst


@pytest.mark.parametrize("inertia", [(V.inertia_transverse_kg_m2, V.inertia_roll_kg_m2), (4000.0, 1000.0)])
def test_a_tumbling_rigid_body_keeps_its_energy_and_angular_momentum(inertia):
    # No forces: the rotational kinetic energy 1/2 w.I.w (body frame) and the angular momentum in
    # the world frame R I w stay constant; RK4 at 1 ms keeps both to 1e-10 relative over 20 s.
    v = Vehicle6(inertia_transverse_kg_m2=inertia[0], inertia_roll_kg_m2=inertia[1])
    r = build6(v, gimbal="ideal-torque", gravity_m_s2=0.0)
    m, d = r.model, _data(r)
    d.qvel[r.dof_adr + 3:r.dof_adr + 6] = [0.4, -0.7, 1.3]
    i_body = np.diag([inertia[0], inertia[0], inertia[1]])

    def energy_and_momentum():
        w = d.qvel[r.dof_adr + 3:r.dof_adr + 6]
        return 0.5 * w @ i_body @ w, _quat_mat(d.qpos[r.qpos_adr + 3:r.qpos_adr + 7]) @ i_body @ w

    e0, h0 = energy_and_momentum()
    for _ in range(20000):
        mujoco.mj_step(m, d)
    e1, h1 = energy_and_momentum()
    assert abs(e1 - e0) <= 1e-10 * e0
    assert np.linalg.norm(h1 - h0) <= 1e-10 * np.linalg.norm(h0)


def test_a_slewing_nozzle_turns_the_body_the_other_way_and_the_momentum_stays_zero():
    # Tail-wags-dog: the servos' torques are internal, so with no thrust and no gravity the whole
    # vehicle's angular momentum about its centre of mass stays zero while the nozzle swings to a
    # new angle delta about +y, and the body turns the other way. Small angles, two bodies (body
    # CoM to gimbal a, gimbal to nozzle CoM c, reduced mass mu = m_b m_n / m): zero momentum
    #   beta' (I_b + mu a (a + c)) + nu' (I_n + mu c (a + c)) = 0,  nu = beta + delta,
    # so the body's pitch (about -y, theta = -beta) settles at
    #   theta = delta (I_n + mu c (a + c)) / I_t,   I_t = I_b + I_n + mu (a + c)^2,
    # the whole vehicle's inertia. The neglected terms are second order: relative error ~ delta^2.
    r = build6(gimbal="thrust-force", gravity_m_s2=0.0)
    m, d = r.model, _data(r)
    target = 0.02
    d.ctrl[r.gimbal_actuators[0]] = target
    peak = 0.0
    for _ in range(600):
        mujoco.mj_step(m, d)
        peak = max(peak, float(np.linalg.norm(d.subtree_angmom[r.body_id])))
    assert peak < 1e-9 * V.inertia_transverse_kg_m2
    theta_body, psi, phi = attitude_euler_rad(d.qpos[r.qpos_adr + 3:r.qpos_adr + 7])
    delta = d.qpos[r.gimbal_qpos[0]]
    assert abs(delta - target) < 1e-6  # the servo has arrived
    mu = V.nozzle_mass_kg * V.body_mass_kg() / V.mass_kg
    a, c = -r.gimbal_pos_m[2], V.nozzle_cg_below_gimbal_m
    want = delta * (V.nozzle_inertia_transverse_kg_m2 + mu * c * (a + c)) / V.inertia_transverse_kg_m2
    assert abs(theta_body / want - 1.0) < delta**2, (theta_body, want)
    assert abs(psi) < 1e-12 and abs(phi) < 1e-12  # stays in the pitch plane


def _rigid_rhs(m_kg, i_body, thrust_n, torque_body, g):
    """Newton-Euler for a rigid body with body-fixed thrust along z and body torques; state
    (position 3, velocity 3, quaternion wxyz 4, body rates 3)."""
    i_inv = np.linalg.inv(i_body)

    def f(_t, s):
        q = s[6:10] / np.linalg.norm(s[6:10])
        w = s[10:13]
        rot = _quat_mat(q)
        acc = rot @ np.array([0.0, 0.0, thrust_n]) / m_kg + np.array([0.0, 0.0, -g])
        qw, qx, qy, qz = q
        wx, wy, wz = w
        dq = 0.5 * np.array([-qx * wx - qy * wy - qz * wz, qw * wx + qy * wz - qz * wy,
                             qw * wy - qx * wz + qz * wx, qw * wz + qx * wy - qy * wx])
        dw = i_inv @ (torque_body - np.cross(w, i_body @ w))
        return np.concatenate([s[3:6], acc, dq, dw])

    return f


def test_an_independent_integration_of_the_rigid_body_equations_agrees():
    # The ideal-torque vehicle under gravity, a constant thrust along its axis (through the CoM's
    # line: no moment) and constant pitch, yaw and roll torques, tumbling from a spin: MuJoCo (RK4,
    # 1 ms) against scipy's DOP853 (rtol 1e-12) on Newton-Euler with quaternion kinematics, 5 s.
    from scipy.integrate import solve_ivp

    r = build6(gimbal="ideal-torque")
    m, d = r.model, _data(r, altitude_m=50.0)
    w0 = np.array([0.05, -0.1, 0.8])
    d.qvel[r.dof_adr + 3:r.dof_adr + 6] = w0
    d.qvel[r.dof_adr:r.dof_adr + 3] = [1.0, -2.0, 3.0]
    thrust, mp_, my_, mr_ = 26000.0, 400.0, -250.0, 60.0
    d.ctrl[r.thrust_actuator] = thrust
    d.ctrl[r.gimbal_actuators[0]], d.ctrl[r.gimbal_actuators[1]], d.ctrl[r.roll_actuator] = mp_, my_, mr_
    s0 = np.concatenate([d.qpos[:3], d.qvel[:3], d.qpos[3:7], w0])
    for _ in range(5000):
        mujoco.mj_step(m, d)
    i_body = np.diag([V.inertia_transverse_kg_m2, V.inertia_transverse_kg_m2, V.inertia_roll_kg_m2])
    torque = np.array([my_, -mp_, mr_])  # yaw about +x, pitch about -y, roll about +z
    sol = solve_ivp(_rigid_rhs(V.mass_kg, i_body, thrust, torque, 9.80665), (0.0, 5.0), s0, method="DOP853",
                    rtol=1e-12, atol=1e-12)
    ref = sol.y[:, -1]
    q_ref = ref[6:10] / np.linalg.norm(ref[6:10])
    assert np.max(np.abs(d.qpos[:3] - ref[:3])) < 1e-6
    assert np.max(np.abs(d.qvel[:3] - ref[3:6])) < 1e-6
    q = np.array(d.qpos[3:7])
    assert min(np.max(np.abs(q - q_ref)), np.max(np.abs(q + q_ref))) < 1e-6
    assert np.max(np.abs(d.qvel[3:6] - ref[10:13])) < 1e-6


def test_euler_angles_of_a_pitch_only_attitude_are_the_planar_pitch():
    from mpbft_mj.model import pitch_quaternion_wxyz

    for theta in (-1.2, -0.3, 0.0, 0.4, 1.4):
        got = attitude_euler_rad(pitch_quaternion_wxyz(theta))
        assert np.allclose(got, (theta, 0.0, 0.0), atol=1e-15)


@pytest.mark.parametrize("values, message", [
    ({"mass_kg": float("nan")}, "mass_kg"),
    ({"nozzle_mass_kg": 2000.0}, "nozzle_mass_kg"),
    ({"inertia_roll_kg_m2": 9000.0}, "triangle inequality"),
    ({"gimbal_limit_rad": 2.0}, "pi/2"),
    ({"inertia_transverse_kg_m2": 1.0}, "body alone would have none"),
])
def test_bad_vehicle_parameters_are_one_line_errors(values, message):
    with pytest.raises(ConfigError, match=message):
        Vehicle6(**values)


def test_bad_build_options_are_one_line_errors():
    for kwargs, message in (({"gimbal": "magic"}, "gimbal"), ({"integrator": "rk45"}, "integrator"),
                            ({"physics_dt_s": 0.0}, "physics_dt_s"), ({"gravity_m_s2": -1.0}, "gravity")):
        with pytest.raises(ConfigError, match=message):
            build6(**kwargs)
