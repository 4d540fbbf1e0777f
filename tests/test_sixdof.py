"""The 6-DOF plant (mpbft_mj.physics.model6, assets/rocket6.xml) against closed forms and an independent
integration: its mass properties, the gimbal geometry's force and moment, torque-free precession,
conservation of energy and angular momentum, the nozzle's reaction on the body, and a scipy
integration of the same rigid-body equations (quaternion kinematics)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from mpbft_mj.errors import ConfigError
from mpbft_mj.physics.model6 import GIMBALS, attitude_euler_rad, build6, whole_vehicle_cg_m
from mpbft_mj.config.vehicle6 import Legs6, Vehicle6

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
    from mpbft_mj.physics.model import pitch_quaternion_wxyz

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


# -- 6-DOF flights in the one engine ------------------------------------------------------------

import mpbft_mj as mp  # noqa: E402
from mpbft_mj.engine import Engine  # noqa: E402
from mpbft_mj.trace import NAMES  # noqa: E402


def _six(gimbal="ideal-torque", **extra):
    return mp.load_scenario("pitch-step").with_values({"simulation.dof": 6, "simulation.gimbal": gimbal, **extra})


def test_the_6dof_vehicle_with_the_ideal_torque_flies_the_planar_models_pitch_step():
    # Issue 14 (a): in the pitch plane, with the paper's ideal gimbal torque, the free rigid body
    # is the planar model (the same Eq. 3-5: thrust moment -T l sin(theta), damping, k_delta delta;
    # the thrust along the body axis moves the vehicle downrange, which no pitch term sees). Bound:
    # 1e-6 deg (the issue's); measured 3e-14 deg: the free joint integrates a quaternion where the
    # hinge integrates an angle, and the attitude error is the quaternion's (rounding only).
    from mpbft_mj.engine import Flight
    from mpbft_mj.config import Disturbance

    base = mp.load_scenario("pitch-step").with_values({"initial.pitch_deg": 1.5, "initial.pitch_rate_deg_s": -4.0})
    base = base.replace(disturbances=(Disturbance("step", 6.0, 400.0), Disturbance("pulse", 9.0, -900.0, 0.4),
                                      Disturbance("ramp", 12.0, 300.0, 1.0)))
    planar = mp.fly(base)
    six = Flight(base.with_values({"simulation.dof": 6})).run()
    assert type(Engine([base.with_values({"simulation.dof": 6})]).plant.kind).__name__ == "SixKind"
    for name in ("theta_rad", "q_rad_s", "u_rad", "delta_rad", "moment_n_m"):
        err = np.max(np.abs(getattr(six, name) - getattr(planar, name)))
        assert err <= math.radians(1e-6) * max(1.0, float(np.max(np.abs(getattr(planar, name))))), (name, err)
    q = six.quat_wxyz
    assert np.all(q[:, 1] == 0.0) and np.all(q[:, 3] == 0.0)  # no yaw, no roll: the other loops hold 0 exactly


@pytest.mark.parametrize("gimbal", GIMBALS)
def test_6dof_vehicles_fly_a_batch_exactly_as_each_flies_alone(gimbal):
    # Each vehicle's laws run on its own rows: a dispersed batch (one vehicle diverging, stopped alone;
    # three in 3-D wind) gives every vehicle the trace it has alone, bit for bit.
    rng = np.random.default_rng(4)
    scenarios = []
    for i in range(8):
        values = {"controller.kp": rng.uniform(6.0, 20.0), "vehicle.inertia_yy_kg_m2": rng.normal(4250.0, 200.0),
                  "initial.pitch_deg": rng.normal(0.0, 1.0), "vehicle.nozzle_mass_kg": rng.uniform(30.0, 90.0),
                  "controller.roll_kp": rng.uniform(2000.0, 9000.0), "simulation.duration_s": 3.0}
        if i == 5:  # diverges at 2.68 s with the ideal torque (as the planar model does); stopped alone
            values.update({"controller.kp": 3000.0, "vehicle.inertia_yy_kg_m2": 4250.0, "initial.pitch_deg": 0.0})
        if i in (4, 7):  # two with a noisy, delayed sensor on all three axes
            values.update({"sensor.enabled": True, "sensor.noise_deg": 0.02, "sensor.delay_s": 0.004,
                           "sensor.seed": i})
        if i in (3, 7):  # two with an actuator model (a lag and a rate limit) on both gimbal axes
            values.update({"actuator.enabled": True, "actuator.lag_time_constant_s": rng.uniform(0.01, 0.05),
                           "actuator.rate_limit_deg_s": 30.0})
        if i in (1, 2, 6):  # three in wind of their own (the others in still air), one of them turbulent
            values.update({"wind.enabled": True, "wind.speed_m_s": rng.uniform(-8.0, 8.0),
                           "wind.direction_deg": rng.uniform(0.0, 360.0),
                           "wind.turbulence": "moderate" if i == 2 else "none", "wind.seed": i})
        scenarios.append(_six(gimbal, **values))
    batch = Engine(scenarios).run()
    for i, s in enumerate(scenarios):
        alone = Engine([s]).run()[0]
        for name in NAMES + ("quat_wxyz",):
            assert np.array_equal(getattr(batch[i], name), getattr(alone, name), equal_nan=True), (i, name)
        assert batch[i].complete == alone.complete and batch[i].stop_reason == alone.stop_reason
    if gimbal == "ideal-torque":
        assert not batch[5].complete and sum(t.complete for t in batch) == 7


@pytest.mark.parametrize("values, message", [
    ({"simulation.linearized": True}, "linearized"),
    ({"simulation.integrator": "implicit"}, "integrator"),
])
def test_what_the_6dof_vehicle_does_not_fly_yet_is_refused_in_one_line(values, message, tmp_path, capsys):
    from mpbft_mj.cli import main

    with pytest.raises(ConfigError, match=message):
        mp.fly(_six(**values))
    args = ["flight-test", "--set", "simulation.dof=6", "--out", str(tmp_path / "o")]
    for k, v in values.items():
        args += ["--set", f"{k}={'true' if v is True else repr(v).replace(chr(39), chr(34))}"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "not flown by the 6-DOF vehicle yet" in err and len(err.strip().splitlines()) == 1
    with pytest.raises(ConfigError, match="needs simulation.dof = 6"):
        mp.load_scenario("pitch-step").with_values({"simulation.gimbal": "thrust-force"})
    with pytest.raises(ConfigError, match="simulation.dof"):
        mp.load_scenario("pitch-step").with_values({"simulation.dof": 3})


def test_a_6dof_flight_test_writes_every_result_and_says_which_model_flew(tmp_path, capsys):
    # The flight test of a 6-DOF vehicle: the report names it; the physical gimbal is cross-checked
    # against its own linear model (linear.gimbal_plant), and the report says what that leaves out:
    # with the paper's gains the servo's target reaches the gimbal's travel, so the gap is large.
    import json

    from mpbft_mj.cli import main

    assert main(["flight-test", "--set", "simulation.dof=6", "--set", 'simulation.gimbal="thrust-force"',
                 "--duration", "4", "--out", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    assert "6-DOF (thrust-force gimbal)" in out and "gimbal travel" in out and "cross-coupling" in out
    metrics = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert metrics["complete"] is True and metrics["cross_check"]["sampled_data_max_abs_error_deg"] > 1.0
    assert (tmp_path / "o" / "run.rrd").stat().st_size > 0 and (tmp_path / "o" / "trace.csv").is_file()


def test_a_6dof_trace_records_yaw_roll_and_position_and_its_recording_replays_them(tmp_path):
    # trace.csv and the Rerun recording of a 6-DOF flight carry its own channels (yaw, roll, their
    # commands and rates, the yaw gimbal command, the roll torque, horizontal position and speed);
    # the recording reads back to trace.csv's table; the Euler angles are the quaternion's.
    import csv

    from mpbft_mj.physics.model6 import attitude_euler_rad
    from mpbft_mj.runner import run_flight_test
    from mpbft_mj.sinks.rerun_replay import read_recording
    from mpbft_mj.trace import csv_header

    s = _six("thrust-force", **{"simulation.duration_s": 3.0, "initial.pitch_deg": 2.0})
    outcome = run_flight_test(s, tmp_path, plots=False)
    assert outcome.error is None
    with open(tmp_path / "trace.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    header, data = rows[0], np.array(rows[1:], dtype=float)
    assert header == list(csv_header(6)) and {"psi_deg", "phi_deg", "x_m", "y_m", "roll_torque_nm"} <= set(header)
    rec = read_recording(tmp_path / "run.rrd")
    rheader, rdata = rec.csv_table()
    assert rheader == header
    np.testing.assert_array_equal(rdata[:, 1:], data[:, 1:])  # NaN (no SIL link) equal to NaN
    tr = outcome.trace
    angles = np.array([attitude_euler_rad(q) for q in tr.quat_wxyz[::50]])
    assert np.allclose(angles[:, 0], tr.theta_rad[::50], atol=1e-12)
    assert np.allclose(angles[:, 1], tr.psi_rad[::50], atol=1e-12)
    assert np.allclose(angles[:, 2], tr.phi_rad[::50], atol=1e-12)
    assert abs(tr.x_m[-1]) > 0.1  # the tilted thrust moves it downrange
    planar = mp.fly(mp.load_scenario("pitch-step").with_values({"simulation.duration_s": 2.0}))
    assert np.isnan(planar.psi_rad).all() and "psi_deg" not in planar.csv_table()[0]


def test_yaw_and_roll_steps_match_their_own_linear_models_and_the_coupling_is_reported(tmp_path):
    # Issue 14 (e). Yaw, with the ideal torque, is the pitch loop's plant and gains (Eq. 4's moment
    # in 3-D, the damping, k_delta): a 0.5 deg yaw step equals the pitch loop's exact sampled-data
    # model to 1e-5 deg (the sin(psi) of the thrust moment against the linear psi: measured
    # 1.4e-6 deg). Roll is the bare roll inertia under the roll PID: the exact sampled-data roll
    # loop (linear.roll_response) equals it to rounding (bound 1e-9 deg; RK4 integrates a double
    # integrator under a held torque exactly); the continuous loop differs by the sample-and-hold
    # (measured 0.0017 deg). The axes not stepped stay at 0 (symmetry: the cross-coupling is 0 and
    # metrics.json reports it); the roll torque stays inside its limit here, so the model holds.
    import json

    from mpbft_mj import linear
    from mpbft_mj.runner import run_flight_test

    base = {"command.step_deg": 0.5, "simulation.duration_s": 6.0}
    yaw = _six(**base, **{"command.axis": "yaw"})
    ty = mp.fly(yaw)
    ry = linear.response(yaw, sampled_data=True, t_s=ty.t_s)
    assert np.max(np.abs(np.degrees(ty.psi_rad - ry.theta_rad))) < 1e-5
    roll = _six(**base, **{"command.axis": "roll"})
    tr = mp.fly(roll)
    assert np.max(np.abs(tr.roll_torque_n_m)) < roll.vehicle.roll_torque_limit_n_m
    rr_ = linear.roll_response(roll, sampled_data=True, t_s=tr.t_s)
    assert np.max(np.abs(np.degrees(tr.phi_rad - rr_.theta_rad))) < 1e-9
    rc = linear.roll_response(roll, sampled_data=False, t_s=tr.t_s)
    assert np.max(np.abs(np.degrees(tr.phi_rad - rc.theta_rad))) < 0.005
    outcome = run_flight_test(roll, tmp_path, plots=False)
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["axis"] == "roll" and m["cross_coupling_deg"] == {"pitch": 0.0, "yaw": 0.0}
    assert m["cross_check"]["sampled_data_max_abs_error_deg"] < 1e-9
    assert outcome.result.metrics.rise_time_s is not None  # scored on the roll axis
    # with the physical gimbal the Cardan hinges couple the axes at second order: reported, finite
    t6 = mp.fly(_six("thrust-force", **{"command.step_deg": 5.0, "simulation.duration_s": 4.0, "command.axis": "yaw"}))
    from mpbft_mj.evaluation.pitch_step import cross_coupling_deg

    c = cross_coupling_deg(t6)
    assert set(c) == {"pitch", "roll"} and all(np.isfinite(v) for v in c.values())
    with pytest.raises(ConfigError, match="needs simulation.dof = 6"):
        mp.load_scenario("pitch-step").with_values({"command.axis": "yaw"})


def test_a_6dof_monte_carlo_campaign_disperses_the_new_parameters_the_same_with_any_workers(tmp_path):
    # A campaign of 6-DOF yaw steps with the physical gimbal, dispersing the nozzle, its servo and
    # the roll gain: scored on the stepped axis, the same table with one worker and with two, and
    # a sample flown again alone equals its row.
    import pyarrow.parquet as pq

    from mpbft_mj.campaigns import montecarlo as mc

    f = tmp_path / "mc6.toml"
    f.write_text('[simulation]\ndof = 6\ngimbal = "thrust-force"\nduration_s = 3.0\n[command]\naxis = "yaw"\n'
                 '[[dispersion]]\nparameter = "vehicle.nozzle_mass_kg"\ndistribution = "uniform"\nlow = 30.0\nhigh = 90.0\n'
                 '[[dispersion]]\nparameter = "vehicle.gimbal_servo_frequency_rad_s"\ndistribution = "normal"\n'
                 'mean = 60.0\nstd = 5.0\n'
                 '[[dispersion]]\nparameter = "controller.roll_kp"\ndistribution = "uniform"\nlow = 4000.0\nhigh = 9000.0\n')
    camp = mc.load_campaign(f, runs=6, seed=1, batch_size=3)
    tables = []
    for w in (1, 2):
        (tmp_path / f"w{w}").mkdir()
        tables.append(pq.read_table(mc.run_campaign(camp, tmp_path / f"w{w}", workers=w, progress=False)))
    assert tables[0].equals(tables[1])
    rows = tables[0].to_pylist()
    assert all(r["status"] == "ok" and r["rise_time_s"] is not None for r in rows)
    # the physical gimbal's own linear loop (linear.gimbal_plant) is judged for every sample: with the
    # paper's gains its nozzle-body mode (22 rad/s, damping ratio 0.006 nominally) goes unstable for
    # some of the dispersed nozzles and servos
    assert all(isinstance(r["linear_stable"], bool) for r in rows) and any(r["linear_stable"] for r in rows)  # the physical gimbal's own linear loop (linear.gimbal_plant)
    again = {k: v for k, v in mc.run_batch(camp.to_json(), [4], [camp.seeds()[4]])[0].items() if not k.startswith("_")}
    assert again == rows[4]


def test_the_physical_gimbal_pitch_response_agrees_with_its_derived_linear_model_within_the_small_angle_bound():
    # Issue 14 (b). linear.gimbal_plant: the two-body (body and nozzle) pitch plane linearised at
    # small angles with the thrust along the nozzle, the servo, the damping and the nozzle's
    # reaction. What it leaves out is of second order in the angles relative to the response: the
    # largest term is the thrust's cos(delta) ~ 1 - delta^2/2, so |theta_MuJoCo - theta_linear| <=
    # delta_max^2 / 2 * theta_max (delta the hinge angle). Measured: 0.055 delta_max^2 theta_max at
    # three step sizes, i.e. the difference scales as the cube of the step (a second-order
    # relative term, nothing first order left). Gains gentle enough that the servo's target never
    # reaches the travel (the clamp is not linear), drag off (it acts at the body's frame origin).
    from mpbft_mj import linear

    ratios = []
    for step in (0.5, 0.25, 0.125):
        s = _six("thrust-force", **{"simulation.duration_s": 6.0, "simulation.drag": False, "controller.kp": 2.0,
                                    "controller.kd": 0.8, "controller.ki": 0.1, "command.step_deg": step})
        tr = mp.fly(s)
        assert np.max(np.abs(tr.u_rad)) < math.radians(s.controller.gimbal_limit_deg)
        lin = linear.gimbal_response(s, sampled_data=True, t_s=tr.t_s)
        err = np.max(np.abs(tr.theta_rad - lin.theta_rad))
        d_max, th_max = np.max(np.abs(tr.nozzle_rad)), np.max(np.abs(tr.theta_rad))
        assert err <= 0.5 * d_max**2 * th_max, (step, err)
        ratios.append(err / (d_max**2 * th_max))
    assert max(ratios) / min(ratios) < 1.01  # third order in the step: the model has every first-order term
    # the flight test cross-checks a physical-gimbal flight against this model and lists what it leaves out
    s = _six("thrust-force", **{"simulation.duration_s": 4.0, "controller.kp": 2.0, "controller.kd": 0.8,
                                "controller.ki": 0.1, "command.step_deg": 0.5})
    r = mp.evaluate(mp.fly(s))
    assert r.check.sampled_data_max_abs_error_deg < 0.005 and r.poles is not None and r.poles.stable
    assert any("gimbal travel" in g for g in r.check.not_modelled) and any("drag" in g for g in r.check.not_modelled)


def test_linear_and_tune_describe_or_refuse_the_6dof_plants_that_are_not_the_papers(tmp_path, capsys):
    # `mpbft linear` prints the physical gimbal's own plant and loop poles (and the roll loop's);
    # its plots and `mpbft tune` work on the paper's plant, so they refuse those in one line,
    # before writing anything. The 6-DOF ideal torque is the paper's plant: tune and linear run.
    import json

    from mpbft_mj import linear
    from mpbft_mj.cli import main

    assert main(["linear", "--scenario", "six-dof", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert "gimbal_plant" in d["model"] and d["stable"] is True and len(d["plant"]["A"]) == 4
    poles = sorted(complex(*p).real for p in d["closed_loop_poles"])
    assert np.allclose(poles, sorted(linear.closed_loop_poles(mp.load_scenario("six-dof")).real))
    assert main(["linear", "--scenario", "six-dof", "--set", 'command.axis="roll"', "--json"]) == 0
    assert "roll loop" in json.loads(capsys.readouterr().out)["model"]
    assert main(["linear", "--scenario", "six-dof", "--plots", "--out", str(tmp_path / "p")]) == 2
    err = capsys.readouterr().err
    assert "--plots" in err and len(err.strip().splitlines()) == 1 and not (tmp_path / "p").exists()
    f = tmp_path / "set.toml"
    f.write_text('[simulation]\ndof = 6\ngimbal = "thrust-force"\nduration_s = 12.0\n')
    assert main(["tune", "--config", str(f), "--out", str(tmp_path / "t")]) == 2
    err = capsys.readouterr().err
    assert "paper's linear plant" in err and len(err.strip().splitlines()) == 1 and not (tmp_path / "t").exists()


def test_planar_and_6dof_vehicles_never_share_a_model_and_an_iterator_is_refused():
    planar, six = mp.load_scenario("pitch-step"), _six()
    for pair in ([planar, six], [six, planar]):
        with pytest.raises(ConfigError, match="share simulation.dof"):
            Engine(pair)
    with pytest.raises(ConfigError, match="list of scenarios"):
        Engine(iter([six]))
    from mpbft_mj.engine import fly_many

    traces = fly_many([planar, six, planar])  # fly_many keeps them in separate models, in order
    assert [t.scenario.sim.dof for t in traces] == [2, 6, 2]
    assert np.isnan(traces[0].psi_rad).all() and not np.isnan(traces[1].psi_rad).any()


def test_flightgear_sees_a_6dof_flights_heading_and_roll_live_and_in_replay(tmp_path):
    # Issue 14, item 6: a yaw step with a roll step beside it, streamed live and then replayed from
    # its recording; both send the same attitude (float32), and FlightGear's heading and roll follow
    # the flight's attitude. FlightGear's body axes are the vehicle's turned by C = diag(1, -1, -1), and
    # its aircraft stands along the vehicle's long axis, so its x (forward) is the vehicle's horizontal x:
    # the package's yaw (a turn about that x: a sideways lean) is FlightGear's roll, phi = +psi, and the
    # package's roll (about the long axis, z up) turns FlightGear's heading the other way, psi = heading
    # - phi (C turns z up into z down); to second order in the angles, which are small here.
    from conftest import drain_packets, udp_receiver

    from mpbft_mj.cli import main
    from mpbft_mj.runner import run_flight_test
    from mpbft_mj.sinks import flightgear as fg

    s = _six(**{"command.axis": "yaw", "command.step_deg": 2.0, "simulation.duration_s": 3.0,
                "command.step_time_s": 0.5, "initial.pitch_deg": 1.0, "site.heading_deg": 90.0})

    rx, port = udp_receiver()
    stream = fg.FlightGearStream(f"127.0.0.1:{port}", s, realtime_factor=None)
    (tmp_path / "live").mkdir()
    outcome = run_flight_test(s, tmp_path / "live", plots=False, flightgear=stream)
    stream.close()
    live = drain_packets(rx)
    tr = outcome.trace
    assert len(live) == 150
    psi_end, phi_end = tr.psi_rad[-1], tr.phi_rad[-1]
    assert math.degrees(psi_end) > 1.0  # the yaw step was flown
    last = live[-1]
    assert last["phi_rad"] == pytest.approx(psi_end, abs=1e-3)
    assert last["psi_rad"] == pytest.approx(math.radians(90.0) - phi_end, abs=1e-3)
    assert last["theta_rad"] == pytest.approx(tr.theta_rad[-1], abs=2e-3)
    rx, port = udp_receiver()
    assert main(["replay", str(tmp_path / "live" / "run.rrd"), "--flightgear", f"127.0.0.1:{port}",
                 "--realtime-factor", "50"]) == 0
    replayed = drain_packets(rx)
    # Both against the packets of the trace's own rows: live sends the newest row after every 20 ms
    # (rows 19, 39, ...), the replay one row per 20 ms from t = 0 (rows 0, 20, ...).
    ch = {c: getattr(tr, c) for c in fg.SIX_DOF_CHANNELS.values()}
    every_row = list(fg.samples_from_arrays(tr.t_s, tr.theta_rad, tr.q_rad_s, tr.altitude_m, tr.vz_m_s,
                                            tr.nozzle_rad, tr.thrust_n, period_s=1e-9, six_dof=ch))
    builder = fg.PacketBuilder(s)
    assert len(replayed) == 151
    for got, rows in ((live, range(19, len(tr.t_s), 20)), (replayed, range(0, len(tr.t_s), 20))):
        for packet, i in zip(got, rows, strict=True):
            want = fg.decode(builder.packet(every_row[i]))
            for name in ("phi_rad", "theta_rad", "psi_rad", "latitude_rad", "longitude_rad", "rudder_norm",
                         "v_body_v_ft_s", "phidot_rad_s", "psidot_rad_s"):
                assert packet[name] == pytest.approx(want[name], abs=1e-6), (name, i)


@pytest.mark.parametrize("gimbal", GIMBALS)
def test_the_engines_thrust_is_the_thrust_motors_force(gimbal):
    # The engine builds without the thrust motors (their site transmissions cost each vehicle as
    # much as the model has degrees of freedom) and applies model6.thrust_forces from the body's
    # and the nozzle's frames. Against the MJCF's own motor (MuJoCo's site transmission), at
    # tumbled attitudes and deflected nozzles: the same generalised force to rounding, and none on
    # the gimbal hinges.
    from mpbft_mj.physics.model6 import thrust_forces

    rng = np.random.default_rng(3)
    with_motor = build6(gimbal=gimbal)
    m = with_motor.model
    d = mujoco.MjData(m)
    thrust = 27000.0
    for _ in range(5):
        q = rng.normal(size=4)
        d.qpos[with_motor.qpos_adr + 3:with_motor.qpos_adr + 7] = q / np.linalg.norm(q)
        for a in with_motor.gimbal_qpos:
            d.qpos[a] = rng.uniform(-0.15, 0.15)
            d.ctrl[with_motor.gimbal_actuators[with_motor.gimbal_qpos.index(a)]] = d.qpos[a]  # servos at rest
        d.ctrl[with_motor.thrust_actuator] = thrust
        mujoco.mj_forward(m, d)
        body = d.xmat[with_motor.body_id].tolist()
        nozzle = body if gimbal == "ideal-torque" else d.xmat[with_motor.nozzle_body_id].tolist()
        force, moment = thrust_forces(body, nozzle, thrust, with_motor.gimbal_pos_m[2])
        want = d.qfrc_actuator[with_motor.dof_adr:with_motor.dof_adr + 6]
        assert np.allclose(force, want[:3], rtol=0, atol=1e-10 * thrust)
        got_moment = [0.0, 0.0] if moment is None else moment
        assert np.allclose([*got_moment, 0.0], want[3:], rtol=0, atol=1e-10 * thrust)
        assert np.allclose(d.qfrc_actuator[list(with_motor.gimbal_dof)], 0.0, atol=1e-9)
    without = build6(gimbal=gimbal, thrust_motor=False)
    assert without.thrust_actuator is None and without.model.nu == m.nu - 1


def test_a_crosswind_flight_is_the_downrange_one_turned_a_quarter_turn():
    # Issue 14, item 3. The vehicle is axisymmetric and, with the ideal torque, so is its control
    # (yaw flies the pitch gains and torque): a flight with the wind towards 90 deg (crossrange)
    # and a yaw step is the flight with the wind downrange and a pitch step, turned by Rz(90 deg):
    # the same trajectory turned ((x, y) -> (-y, x)) and the attitude conjugated. Steady wind, a
    # gust and Dryden turbulence (u along the wind, v across it, w), the normal force of the
    # crossflow at the centre of pressure. Measured: 2e-14 m and 3e-16 rad (rounding); bounds 1e-9.
    from scipy.spatial.transform import Rotation

    wind = {"simulation.duration_s": 6.0, "wind.enabled": True, "wind.speed_m_s": 7.0, "wind.turbulence": "moderate",
            "wind.seed": 4, "wind.gust_amplitude_m_s": 3.0, "wind.gust_start_s": 2.0, "command.step_deg": 2.0}
    a = mp.fly(_six(**wind))
    b = mp.fly(_six(**wind, **{"wind.direction_deg": 90.0, "command.axis": "yaw"}))
    assert a.complete and b.complete
    assert np.max(np.abs(b.x_m + a.y_m)) < 1e-9 and np.max(np.abs(b.y_m - a.x_m)) < 1e-9
    assert np.max(np.abs(b.wind_x_m_s + a.wind_y_m_s)) < 1e-9 and np.max(np.abs(b.wind_y_m_s - a.wind_x_m_s)) < 1e-9
    qa = Rotation.from_quat(np.asarray(a.quat_wxyz)[:, [1, 2, 3, 0]])
    qb = Rotation.from_quat(np.asarray(b.quat_wxyz)[:, [1, 2, 3, 0]])
    rz = Rotation.from_euler("z", 90.0, degrees=True)
    assert np.max(((rz * qa * rz.inv()).inv() * qb).magnitude()) < 1e-9
    # the wind does something: it blows the vehicle downwind and the lateral turbulence yaws it
    assert a.x_m[-1] > 5.0 and np.max(np.abs(np.degrees(a.psi_rad))) > 0.01
    assert np.max(np.abs(a.aero_moment_n_m)) > 100.0


def test_6dof_wind_on_without_any_wind_is_the_still_air_flight_exactly():
    # N(v - 0) - N(v) = 0 and the drag's velocity through the air is the velocity: bit for bit
    still = mp.fly(_six("thrust-force", **{"simulation.duration_s": 3.0}))
    calm = mp.fly(_six("thrust-force", **{"simulation.duration_s": 3.0, "wind.enabled": True}))
    for name in NAMES + ("quat_wxyz",):
        assert np.array_equal(getattr(still, name), getattr(calm, name), equal_nan=True), name


# -- landing on a pad (issue 14, item 4) --------------------------------------------------------


def _landing6(gimbal="ideal-torque", **extra):
    """The paper's landing flown by the free body, held vertical (the landing guidance off: these
    tests are of the plant; the guidance's are in tests/test_guidance.py)."""
    return mp.load_scenario("landing").with_values({"simulation.dof": 6, "simulation.gimbal": gimbal,
                                                    "guidance.mode": "off", **extra})


def test_a_6dof_engine_off_impact_tilted_and_drifting_is_scored_at_first_contact_against_the_closed_form():
    # No propellant, no drag, a constant tilt and rates of zero, moving sideways: free fall (a
    # parabola, gravity only) until the lowest foot touches the ground. The lowest foot is at
    # depth D = -z_f cos(tilt) + span sin(tilt) below the body's origin (the foot on the downhill
    # side, for 4 feet at 45 deg from the tilt plane: span / sqrt 2 along it), reached at
    # h(t) = D + r; the touchdown's time, sink rate, horizontal position and tilt from it. The
    # Hermite interpolant in the tangent space of a parabola (and a rigid attitude) is exact: only
    # rounding and the 1e-12 bisection are left.
    s = _landing6(**{"engine.propellant_kg": 0.0, "initial.altitude_m": 60.0, "initial.vertical_speed_m_s": -30.0,
                     "initial.pitch_deg": 4.0, "simulation.drag": False, "simulation.duration_s": 10.0})
    tr = mp.fly(s)
    td = tr.events["touchdown"]
    from mpbft_mj.engine import Engine

    h = Engine([s]).rockets[0]
    tilt = math.radians(4.0)
    span = s.geometry.leg_span_m * math.cos(math.pi / 4)  # the feet at 45, 135, ... deg from +x
    depth = -h.feet_z_m * math.cos(tilt) + span * math.sin(tilt) + Legs6().foot_radius_m
    g, v0, h0 = s.sim.gravity_m_s2, s.initial.vertical_speed_m_s, s.initial.altitude_m
    t_closed = (-v0 - math.sqrt(v0**2 + 2 * g * (h0 - depth))) / -g
    assert td["time_s"] == pytest.approx(t_closed, abs=1e-6)
    assert td["vertical_speed_m_s"] == pytest.approx(v0 - g * t_closed, abs=1e-6)
    assert td["tilt_deg"] == pytest.approx(4.0, abs=1e-9) and td["tilt_rate_deg_s"] == pytest.approx(0.0, abs=1e-9)
    # the feet's centre, on the axis at the feet's height, is where it started: no sideways motion yet
    assert td["x_m"] == pytest.approx(h.feet_z_m * -math.sin(tilt), abs=1e-9)
    assert td["position_error_m"] == pytest.approx(abs(td["x_m"]), abs=1e-12)


def test_a_6dof_landing_in_the_pitch_plane_is_the_planar_landing_but_for_the_tilted_thrust():
    # The paper's landing flown by the free body (ideal torque) and by the planar model. They are
    # not the same plant: the planar model keeps all of the thrust vertical and has no sideways
    # motion; the free body's thrust is along its tilted axis (3 deg at the start: 0.14 % less
    # vertical thrust, and a sideways push that the crossflow drag damps) and its drag axial.
    # The throttle law closes the vertical gap: measured 1.7e-4 deg of pitch and 3 mm of height
    # until touchdown, 5e-5 s and 1.4e-8 m/s at touchdown; the bounds are about ten times those.
    planar = mp.fly(mp.load_scenario("landing"))
    six = mp.fly(_landing6())
    k = int(44.0 / planar.scenario.sim.control_period_s)
    assert np.degrees(np.max(np.abs(six.theta_rad[:k] - planar.theta_rad[:k]))) < 2.5e-3
    assert np.max(np.abs(six.altitude_m[:k] - planar.altitude_m[:k])) < 0.04
    a, b = six.events["touchdown"], planar.events["touchdown"]
    assert a["time_s"] == pytest.approx(b["time_s"], abs=1e-3)
    assert a["vertical_speed_m_s"] == pytest.approx(b["vertical_speed_m_s"], abs=1e-6)
    assert abs(a["tilt_deg"]) == pytest.approx(abs(b["tilt_deg"]), abs=1e-4)
    assert six.events["end"] == planar.events["end"] if "end" in planar.events else "end" not in six.events


def test_a_6dof_landing_is_scored_against_the_pad_and_its_report_says_so(tmp_path, capsys):
    # A steady crosswind (towards +y) blows the descending vehicle crossrange; the touchdown is
    # scored at the feet's centre against the pad, and passes when the pad is where it came down.
    import json

    from mpbft_mj.cli import main
    from mpbft_mj.evaluation import evaluate

    windy = {"wind.enabled": True, "wind.speed_m_s": 3.0, "wind.direction_deg": 90.0, "initial.altitude_m": 150.0,
             "initial.vertical_speed_m_s": -15.0, "simulation.duration_s": 40.0}
    tr = mp.fly(_landing6(**windy))
    td = tr.events["touchdown"]
    assert td["y_m"] > 15.0 and abs(td["x_m"]) < 0.2 * td["y_m"]  # downwind
    assert td["position_error_m"] == pytest.approx(math.hypot(td["x_m"], td["y_m"]), rel=1e-12)
    r = evaluate(tr)
    assert not r.passed and r.checks["position"] is False and any("from the pad" in x for x in r.reasons)
    moved = _landing6(**windy, **{"touchdown.pad_x_m": td["x_m"], "touchdown.pad_y_m": td["y_m"] - 3.0})
    r2 = evaluate(mp.fly(moved))
    assert r2.checks["position"] and r2.touchdown["position_error_m"] == pytest.approx(3.0, abs=1e-9)
    out = tmp_path / "o"
    args = ["flight-test", "--scenario", "landing", "--out", str(out), "--no-plots"]
    for key, value in {"simulation.dof": 6, "guidance.mode": "off", **windy}.items():
        args += ["--set", f"{key}={'true' if value is True else value}"]
    assert main(args) in (0, 3)
    report = capsys.readouterr().out
    assert "distance from the pad" in report
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["touchdown"]["position_error_m"] == pytest.approx(td["position_error_m"], rel=1e-12)
    with pytest.raises(ConfigError, match="touchdown.pad_x_m"):
        mp.load_scenario("landing").with_values({"touchdown.pad_x_m": 5.0})


def test_6dof_landings_fly_a_batch_as_each_flies_alone():
    # Contact couples the vehicles of a batch through MuJoCo's one constraint solve; converged to
    # rounding (tolerance 0, sparse Jacobians: model6.build_many6), each vehicle's landing is its
    # own: measured 3e-14 of each channel's scale, bound 1e-12 (the planar engine's).
    from mpbft_mj.engine import fly_many

    rng = np.random.default_rng(8)
    ss = [_landing6(gimbal, **{"initial.pitch_deg": float(rng.normal(0.0, 2.0)), "initial.altitude_m": 25.0,
                               "initial.vertical_speed_m_s": -8.0, "simulation.duration_s": 14.0,
                               "touchdown.settle_s": 1.0,
                               "wind.enabled": bool(i % 2), "wind.speed_m_s": 3.0,
                               "wind.direction_deg": float(rng.uniform(0.0, 360.0))})
          for i, gimbal in enumerate(["ideal-torque"] * 3)]
    batch = fly_many(ss)
    for tr, s in zip(batch, ss):
        alone = mp.fly(s)
        assert "touchdown" in tr.events and tr.complete
        for name in NAMES[1:]:
            a, b = np.asarray(getattr(tr, name)), np.asarray(getattr(alone, name))
            scale = max(1.0, float(np.nanmax(np.abs(b)))) if np.isfinite(b).any() else 1.0
            assert np.nanmax(np.abs(a - b), initial=0.0) <= 1e-12 * scale, name
        for key, value in alone.events["touchdown"].items():
            assert tr.events["touchdown"][key] == pytest.approx(value, rel=1e-12, abs=1e-12), key


def test_a_6dof_landing_campaign_scores_the_distance_from_the_pad(tmp_path):
    import pyarrow.parquet as pq

    from mpbft_mj.cli import main

    f = tmp_path / "mc.toml"
    f.write_text('mode = "landing"\n[simulation]\ndof = 6\nduration_s = 14.0\n[initial]\naltitude_m = 25.0\n'
                 'vertical_speed_m_s = -8.0\npitch_deg = 2.0\n[command]\nstep_deg = 0.0\n[engine]\n'
                 'throttle = "vertical-speed"\nisp_s = 280.0\npropellant_kg = 700.0\n[wind]\nenabled = true\n'
                 '[touchdown]\nsettle_s = 1.0\n[guidance]\nmode = "off"\n'
                 '[[dispersion]]\nparameter = "wind.direction_deg"\ndistribution = "uniform"\nlow = 0.0\nhigh = 360.0\n'
                 '[[dispersion]]\nparameter = "wind.speed_m_s"\ndistribution = "uniform"\nlow = 0.0\nhigh = 4.0\n')
    out = tmp_path / "mc"
    assert main(["monte-carlo", "--config", str(f), "--runs", "4", "--workers", "1", "--json", "--out", str(out)]) in (0, 3)
    rows = pq.read_table(out / "results.parquet").to_pylist()
    assert len(rows) == 4 and all(r["td_position_error_m"] is not None for r in rows)
    assert max(r["td_position_error_m"] for r in rows) > 1.0  # unguided, the wind blows them off the pad


def test_a_command_profile_flies_the_stepped_axis_as_the_planar_model_flies_pitch():
    # The flight computer's reference (step or profile) drives the stepped axis: with the ideal
    # torque a pitch profile is the planar model's flight (measured 6e-15 deg), and a yaw profile
    # is the same flight about the yaw axis (the pitch loop's plant and gains). Bound 1e-9 deg.
    base = mp.load_scenario("pitch-step").with_values({
        "simulation.duration_s": 8.0, "command.profile": [[0.0, 0.0], [1.0, 0.0], [3.0, 2.0], [6.0, 1.0]]})
    planar, pitch, yaw = _pitch_and_yaw_fly_the_planar_flight(base)
    assert np.array_equal(yaw.psi_ref_rad, planar.theta_ref_rad) and np.all(yaw.theta_ref_rad == 0.0)


def test_a_6dof_launch_stands_on_its_feet_lifts_off_and_pitches_over_downrange():
    # Issue 14, item 4: the launch from the pad, its pitch programme the command (a step here, or a
    # profile). With the ideal torque, until the pitch-over the free body on its feet is the planar
    # launch exactly (measured 0: vertical thrust, no tilt); after it the tilted thrust carries the
    # vehicle downrange (-x for a positive pitch), which the planar model cannot. The physical
    # gimbal's vehicle stands with its centre of mass at the same height (its body's origin is
    # above it) and lifts off too.
    from mpbft_mj.evaluation import evaluate

    launch = mp.load_scenario("launch")
    planar = mp.fly(launch)
    six = mp.fly(launch.with_values({"simulation.dof": 6}))
    k = int(7.9 / launch.sim.control_period_s)
    assert np.max(np.abs(six.altitude_m[:k] - planar.altitude_m[:k])) < 1e-9
    assert np.max(np.abs(six.theta_rad[:k] - planar.theta_rad[:k])) < 1e-12
    assert six.complete and six.x_m[-1] < -10.0 and abs(six.y_m[-1]) < 1e-9
    assert evaluate(six).flight["lift_off_s"] is not None
    physical = mp.fly(launch.with_values({"simulation.dof": 6, "simulation.gimbal": "thrust-force"}))
    assert physical.complete and physical.altitude_m[0] == pytest.approx(launch.initial.altitude_m, abs=1e-12)
    assert physical.altitude_m[-1] > 500.0 and evaluate(physical).flight["lift_off_s"] is not None


def test_both_gimbal_axes_fly_through_the_actuator_model():
    # Each gimbal axis has a servo of its own with the [actuator] model (lag, rate limit, delay
    # here). With the ideal torque a pitch step is the planar flight with the same actuator, and a
    # yaw step the same flight about yaw (measured 7e-14 deg; bound 1e-9); the yaw gimbal's
    # command and its delivered angle are recorded apart. With the physical gimbal the delivered
    # angle is the MuJoCo servo's target: the nozzle follows it, behind the actuator's lag.
    base = mp.load_scenario("pitch-step").with_values({
        "simulation.duration_s": 6.0, "actuator.enabled": True, "actuator.lag_time_constant_s": 0.05,
        "actuator.rate_limit_deg_s": 20.0, "actuator.delay_s": 0.01})
    planar, pitch, yaw = _pitch_and_yaw_fly_the_planar_flight(base)
    assert np.max(np.abs(yaw.delta_yaw_rad - planar.delta_rad)) < 1e-9
    assert np.max(np.abs(yaw.u_yaw_rad - planar.u_rad)) < 1e-9
    assert np.max(np.abs(yaw.u_yaw_rad - yaw.delta_yaw_rad)) > 1e-3  # the actuator is in the loop
    s = mp.load_scenario("six-dof").with_values({"actuator.enabled": True, "actuator.lag_time_constant_s": 0.05,
                                                 "actuator.rate_limit_deg_s": 20.0})
    tr = mp.fly(s)
    assert tr.complete and abs(math.degrees(tr.theta_rad[-1]) - 0.5) < 0.05
    lag = np.max(np.abs(tr.delta_rad - tr.u_rad))
    follow = np.max(np.abs(tr.nozzle_rad - tr.delta_rad))
    assert lag > 1e-3 and follow < 0.5 * lag


def test_the_physical_gimbal_linear_model_carries_the_actuator_model_too():
    # gimbal_response through the actuator's delay and servo (the planar closed loop's chain): a
    # lag of 50 ms and a delay of 4 ms, drag off: the flight stays within the small-angle bound
    # of the test above (measured 7e-6 deg of a 0.5 deg step); without the actuator in the model
    # the gap would be the lag's whole effect (0.07 deg).
    from mpbft_mj import linear

    s = _six("thrust-force", **{"simulation.duration_s": 6.0, "simulation.drag": False, "controller.kp": 2.0,
                                "controller.kd": 0.8, "controller.ki": 0.1, "command.step_deg": 0.5,
                                "actuator.enabled": True, "actuator.lag_time_constant_s": 0.05, "actuator.delay_s": 0.004})
    tr = mp.fly(s)
    lin = linear.gimbal_response(s, sampled_data=True, t_s=tr.t_s)
    d_max, th_max = np.max(np.abs(tr.nozzle_rad)), np.max(np.abs(tr.theta_rad))
    assert np.max(np.abs(tr.theta_rad - lin.theta_rad)) <= 0.5 * d_max**2 * th_max
    bare = linear.gimbal_response(s.with_values({"actuator.enabled": False}), sampled_data=True, t_s=tr.t_s)
    assert np.degrees(np.max(np.abs(tr.theta_rad - bare.theta_rad))) > 0.01


def test_all_three_axes_are_measured_through_the_sensor_model():
    # The sensor model measures each axis' attitude (its reference plus the quaternion error's
    # deviation) and body rate. Without noise or bias (a lag, a sample period and a delay) the
    # other axes stay at 0 and a pitch or a yaw step is the planar flight with that sensor
    # (measured 3e-14 deg; bound 1e-9). Noise comes from a stream of its own per axis (the seed's
    # spawned children for yaw and roll): the axes' measurement errors are uncorrelated, and the
    # pitch axis' is the planar sensor's for the same seed.
    base = mp.load_scenario("pitch-step").with_values({
        "simulation.duration_s": 6.0, "sensor.enabled": True, "sensor.delay_s": 0.005,
        "sensor.sample_period_s": 0.002, "sensor.lag_s": 0.01})
    planar, pitch, yaw = _pitch_and_yaw_fly_the_planar_flight(base)
    assert np.all(pitch.phi_rad == 0.0) and np.all(pitch.psi_rad == 0.0)
    from mpbft_mj.gnc.handles import Sensor
    from mpbft_mj.config import SensorConfig

    cfg = SensorConfig(enabled=True, noise_deg=1.0, seed=11)
    axes = [Sensor(cfg, 0.001, stream=j) for j in (0, 1, 2)]
    errors = np.array([[a.measure(0.0, 0.0)[0] for a in axes] for _ in range(20000)])
    assert np.max(np.abs(np.corrcoef(errors.T) - np.eye(3))) < 0.03  # 3 sigma of 1/sqrt(20000) is 0.02
    plain = Sensor(cfg, 0.001)
    assert [plain.measure(0.0, 0.0)[0] for _ in range(5)] == list(errors[:5, 0])
    noisy = mp.fly(base.with_values({"simulation.dof": 6, "sensor.noise_deg": 0.05, "sensor.seed": 3}))
    assert np.max(np.abs(np.degrees(noisy.psi_rad))) > 1e-3 and np.max(np.abs(np.degrees(noisy.phi_rad))) > 1e-3


def _pitch_and_yaw_fly_the_planar_flight(base):
    """``base`` flown by the planar model, and by the 6-DOF vehicle (ideal torque) stepped in pitch
    and in yaw; both of the latter are the planar flight on their axis to 1e-9 deg."""
    planar = mp.fly(base)
    pitch = mp.fly(base.with_values({"simulation.dof": 6}))
    yaw = mp.fly(base.with_values({"simulation.dof": 6, "command.axis": "yaw"}))
    assert np.degrees(np.max(np.abs(pitch.theta_rad - planar.theta_rad))) < 1e-9
    assert np.degrees(np.max(np.abs(yaw.psi_rad - planar.theta_rad))) < 1e-9
    return planar, pitch, yaw
