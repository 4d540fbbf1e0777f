"""The analytic linear model (paper Eq. 6-16) with python-control, and its responses.

Signals: ``delta`` (gimbal deflection, rad) and ``m_dist`` (disturbance torque, N m) into the plant;
``theta`` (rad) and ``q`` (rad/s) out. The controller takes ``r`` and ``theta`` and gives ``delta``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np

from ..gnc.controllers import roll_config
from ..config import ControllerConfig, Scenario, Vehicle
from .records import LinearResponse, _sample_times, reference_samples
from .routh import characteristic_polynomial


# --------------------------------------------------------------------------------------------
# plant and controller


def plant_matrices(vehicle: Vehicle) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``A, B, C, D`` of Eq. 7, state ``[theta, q]``, input ``u = delta`` (rad)."""
    i = vehicle.inertia_yy_kg_m2
    a = np.array([[0.0, 1.0], [-vehicle.restoring_stiffness_n_m_rad / i, -vehicle.pitch_damping_n_m_s_rad / i]])
    b = np.array([[0.0], [vehicle.control_effectiveness_n_m_rad / i]])
    c = np.array([[1.0, 0.0]])
    d = np.array([[0.0]])
    return a, b, c, d


def plant(vehicle: Vehicle) -> control.StateSpace:
    """The pitch plant with the disturbance input: inputs ``delta, m_dist``; outputs ``theta, q``."""
    a, b, _, _ = plant_matrices(vehicle)
    b2 = np.hstack([b, [[0.0], [1.0 / vehicle.inertia_yy_kg_m2]]])
    return control.ss(
        a, b2, np.eye(2), np.zeros((2, 2)),
        inputs=["delta", "m_dist"], outputs=["theta", "q"], states=["theta", "q"], name="plant",
    )


def plant_tf(vehicle: Vehicle) -> control.TransferFunction:
    """``G_p(s) = k_delta / (I_yy s^2 + C_q s + T l)`` (Eq. 11-12)."""
    return control.tf(
        [vehicle.control_effectiveness_n_m_rad],
        [vehicle.inertia_yy_kg_m2, vehicle.pitch_damping_n_m_s_rad, vehicle.restoring_stiffness_n_m_rad],
    )


def controller_tf(ctrl: ControllerConfig, *, ideal: bool = False) -> control.TransferFunction:
    """``G_c(s) = Kp + Ki/s + Kd s/(tau_f s + 1)`` (Eq. 13); ``ideal`` drops the filter."""
    s = control.tf("s")
    deriv = ctrl.kd * s if ideal else ctrl.kd * s / (ctrl.derivative_filter_s * s + 1)
    return ctrl.kp + ctrl.ki / s + deriv


def _statespace_controller(ctrl: ControllerConfig, sample_period_s: float | None) -> control.StateSpace:
    """The state-space controller with inputs ``r, theta`` (its input is ``e = r - theta``) and
    output ``delta``: continuous, or the discrete matrices the flight uses at ``sample_period_s``."""
    from ..gnc.controllers import continuous_matrices, discrete_matrices

    if sample_period_s is None:
        if ctrl.discrete:
            raise ValueError("a controller given in discrete time has no continuous-time loop")
        a, b, c, d = continuous_matrices(ctrl)
    else:
        a, b, c, d = discrete_matrices(ctrl, sample_period_s)
    n = a.shape[0]
    b2 = np.hstack([b, -b]) if n else np.zeros((0, 2))
    d2 = np.hstack([d, -d])
    states = [f"x{i}" for i in range(n)]
    kw = {} if sample_period_s is None else {"dt": sample_period_s}
    return control.ss(a, b2, c if n else np.zeros((1, 0)), d2, inputs=["r", "theta"], outputs=["delta"],
                      states=states, name="controller", **kw)


def controller(ctrl: ControllerConfig) -> control.StateSpace:
    """The PID as a state-space system with inputs ``r, theta`` and output ``delta``.

    States ``[integral, filter]``: ``S' = r - theta``; ``tau f' = z - f`` with ``z = r - theta``
    (derivative on error) or ``z = -theta`` (on measurement);
    ``delta = Kp (r - theta) + Ki S + Kd (z - f) / tau``. Output limits are not modelled.
    """
    tau = ctrl.derivative_filter_s
    # z as a row over the inputs [r, theta]
    z = np.array([0.0, -1.0]) if ctrl.derivative_on == "measurement" else np.array([1.0, -1.0])
    a = np.array([[0.0, 0.0], [0.0, -1.0 / tau]])
    b = np.vstack([[1.0, -1.0], z / tau])
    c = np.array([[ctrl.ki, -ctrl.kd / tau]])
    d = (ctrl.kp * np.array([1.0, -1.0]) + ctrl.kd * z / tau).reshape(1, 2)
    return control.ss(a, b, c, d, inputs=["r", "theta"], outputs=["delta"], states=["integral", "filter"],
                      name="pid")


def _response_plant(vehicle: Vehicle) -> control.StateSpace:
    """The plant for responses, with the disturbance split into a piecewise-constant part
    ``m_dist`` and a ramp part held in a state ``m_ramp`` driven by its piecewise-constant rate
    ``m_dist_rate``: with every input piecewise constant, a zero-order-hold discretisation is exact
    for steps, pulses and ramps whose corners lie on the sample grid."""
    i = vehicle.inertia_yy_kg_m2
    a = np.array([
        [0.0, 1.0, 0.0],
        [-vehicle.restoring_stiffness_n_m_rad / i, -vehicle.pitch_damping_n_m_s_rad / i, 1.0 / i],
        [0.0, 0.0, 0.0],
    ])
    b = np.array([[0.0, 0.0, 0.0], [vehicle.control_effectiveness_n_m_rad / i, 1.0 / i, 0.0], [0.0, 0.0, 1.0]])
    c = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    return control.ss(a, b, c, np.zeros((2, 3)), inputs=["delta", "m_dist", "m_dist_rate"], outputs=["theta", "q"],
                      states=["theta", "q", "m_ramp"], name="plant")


def closed_loop(scenario: Scenario, *, sample_period_s: float | None = None,
                for_response: bool = False) -> control.StateSpace:
    """The closed pitch loop: inputs ``r, m_dist``; outputs ``theta, q, delta``.

    States ``[theta, q, integral, filter]``. With ``sample_period_s`` it is the exact sampled-data
    loop: plant discretised with a zero-order hold on ``delta`` and ``m_dist``, controller the
    ZOH-equivalent difference equations of :func:`mpbft_mj.gnc.laws.pid_update`. ``for_response`` adds
    the ramp-disturbance input ``m_dist_rate`` and state ``m_ramp`` (see :func:`_response_plant`);
    that state's integrator is not a mode of the loop, so poles come from the loop without it.
    """
    p = _response_plant(scenario.vehicle) if for_response else plant(scenario.vehicle)
    kind = scenario.controller.type
    if kind not in ("pid", "statespace"):
        raise ValueError(f"controller.type = {kind!r} has no linear model")
    if sample_period_s is not None:
        p = control.c2d(p, sample_period_s, "zoh")
    if kind == "statespace":
        c = _statespace_controller(scenario.controller, sample_period_s)
    else:
        c = controller(scenario.controller)
        if sample_period_s is not None:
            c = control.c2d(c, sample_period_s, "zoh")
    systems = [p, *_law_to_plant(scenario, c, sample_period_s)]
    inputs = ["r", "m_dist", "m_dist_rate"] if for_response else ["r", "m_dist"]
    return control.interconnect(
        systems, inplist=inputs, outlist=["theta", "q", "delta"],
        inputs=inputs, outputs=["theta", "q", "delta"], name="closed_loop",
    )


def _law_to_plant(scenario: Scenario, c: control.StateSpace, sample_period_s: float | None) -> list:
    """The attitude law ``c`` (inputs ``r, theta``) and the actuator model after it: controller ->
    [delay line] -> [servo] -> the plant's input, the last stage's output named ``delta``."""
    servo_sys = servo(scenario, sample_period_s)
    d = delay_frames(scenario) if sample_period_s is not None else 0
    sig = "delta" if servo_sys is None and d == 0 else "u"
    systems = [_renamed(c, ["r", "theta"], [sig])]
    if d:
        out = "delta" if servo_sys is None else "u_delayed"
        systems.append(_delay_line(d, sample_period_s, sig, out))
        sig = out
    if servo_sys is not None:
        systems.append(_renamed(servo_sys, [sig], ["delta"]))
    return systems


def delay_frames(scenario: Scenario) -> int:
    """Whole control periods of transport delay between the attitude law and the servo (the
    actuator model's ``delay_s``): exact in the sampled-data loop as a delay line, left out of the
    continuous one."""
    a = scenario.actuator
    return int(round(a.delay_s / scenario.sim.control_period_s)) if a.enabled and a.delay_s > 0 else 0


def _delay_line(d: int, period_s: float, inp: str, out: str) -> control.StateSpace:
    """``y[k] = u[k - d]`` (0 for the first ``d`` samples): a shift register of ``d`` states."""
    a = np.eye(d, k=-1)
    b = np.zeros((d, 1))
    b[0, 0] = 1.0
    c = np.zeros((1, d))
    c[0, -1] = 1.0
    return control.ss(a, b, c, np.zeros((1, 1)), dt=period_s, inputs=[inp], outputs=[out],
                      states=[f"delay{i + 1}" for i in range(d)], name="delay")


def _renamed(sys: control.StateSpace, inputs: list[str], outputs: list[str]) -> control.StateSpace:
    return control.ss(sys.A, sys.B, sys.C, sys.D, inputs=inputs, outputs=outputs, states=sys.state_labels,
                      name=sys.name, dt=sys.dt)


def servo(scenario: Scenario, sample_period_s: float | None = None) -> control.StateSpace | None:
    """The linear part of the actuator model (first-order lag or second-order servo), input ``u``,
    output ``delta``; None for the ideal actuator. Sampled: the difference equations of
    :func:`mpbft_mj.gnc.devices.actuator_update` (the output of a period is the state reached at its end).
    Limits, deadband, backlash, bias, delay and failures are not linear and not in this model."""
    a = scenario.actuator
    if not a.enabled or (a.lag_time_constant_s <= 0 and a.natural_frequency_rad_s <= 0):
        return None
    names = dict(inputs=["u"], outputs=["delta"], name="servo")
    if a.natural_frequency_rad_s > 0:
        wn, z = a.natural_frequency_rad_s, a.damping_ratio
        A, B = np.array([[0.0, 1.0], [-wn * wn, -2 * z * wn]]), np.array([[0.0], [wn * wn]])
        states = ["servo_delta", "servo_rate"]
    else:
        A, B = np.array([[-1.0 / a.lag_time_constant_s]]), np.array([[1.0 / a.lag_time_constant_s]])
        states = ["servo_delta"]
    C, D = np.eye(len(states))[:1], np.zeros((1, 1))
    if sample_period_s is None:
        return control.ss(A, B, C, D, states=states, **names)
    from ..gnc.servo import servo_matrices

    ad, bd, cm, dm = servo_matrices(a, sample_period_s)
    return control.ss(ad, bd, cm, dm, dt=sample_period_s, states=states, **names)


def reference_loop_tf(scenario: Scenario) -> control.TransferFunction:
    """``theta/r``: ``T(s) = G_c G_p / (1 + G_c G_p)`` for derivative on error (Eq. 14), or
    ``G_pi G_p / (1 + G_c G_p)`` for derivative on measurement."""
    gp = plant_tf(scenario.vehicle)
    gc = controller_tf(scenario.controller)
    if scenario.controller.derivative_on == "measurement":
        s = control.tf("s")
        gpi = scenario.controller.kp + scenario.controller.ki / s
        return control.minreal(gpi * gp / (1 + gc * gp), verbose=False)
    return control.feedback(gc * gp, 1)


# --------------------------------------------------------------------------------------------
# Routh-Hurwitz


# --------------------------------------------------------------------------------------------
# poles, damping, margins


def closed_loop_poles(scenario: Scenario) -> np.ndarray:
    """The poles of the continuous closed loop (plant, PID with its derivative filter, and the
    servo when the actuator model has one; a 6-DOF roll step's: the roll loop's): the one place
    every report, case and campaign row takes them from. Without a servo they are the roots of :func:`characteristic_polynomial`
    (the same loop, and a hundred times cheaper than building it); with one, the eigenvalues of
    :func:`closed_loop`, which includes the servo's states."""
    c = scenario.controller
    if scenario.sim.dof == 6 and scenario.sim.gimbal != "ideal-torque" and scenario.command.axis != "roll":
        return np.asarray(_gimbal_loop(scenario, None).poles())  # the physical gimbal's loop
    if scenario.sim.dof == 6 and scenario.command.axis == "roll" and c.type in ("pid", "statespace"):  # the roll PID's
        ctrl = roll_config(c)
        s = control.tf("s")
        loop = controller_tf(ctrl) / (scenario.vehicle.roll_inertia_kg_m2() * s * s)
        return np.asarray(control.feedback(loop, 1).poles())
    if c.type == "statespace":
        if c.discrete:  # the sampled-data loop's poles, as continuous-time equivalents ln(z) / T
            period = scenario.sim.control_period_s
            z = closed_loop(scenario, sample_period_s=period).poles().astype(complex)
            return np.log(z) / period
        return closed_loop(scenario).poles()
    if c.type != "pid":
        raise ValueError(f"controller.type = {c.type!r} has no linear model")
    if servo(scenario) is None:
        return np.roots(characteristic_polynomial(scenario.vehicle, scenario.controller, ideal=False))
    return closed_loop(scenario).poles()


@dataclass(frozen=True)
class Margins:
    """Loop-gain margins of ``L = G_c G_p`` (None where the phase or gain never crosses)."""

    gain_margin: float | None
    gain_margin_db: float | None
    phase_margin_deg: float | None
    phase_crossover_rad_s: float | None
    gain_crossover_rad_s: float | None


def loop_tf(scenario: Scenario) -> control.TransferFunction:
    """The continuous loop gain ``L = Gc Gp`` (the PID of Eq. 13, or a continuous state-space
    controller from the pitch error)."""
    if scenario.controller.type == "statespace":
        c = _statespace_controller(scenario.controller, None)
        gc = control.ss2tf(control.ss(c.A, c.B[:, :1], c.C, c.D[:, :1]))
    elif scenario.controller.type == "pid":
        gc = controller_tf(scenario.controller)
    else:
        raise ValueError(f"controller.type = {scenario.controller.type!r} has no linear model")
    return gc * plant_tf(scenario.vehicle)


def margins(scenario: Scenario) -> Margins:
    gm, pm, wpc, wgc = control.margin(loop_tf(scenario))

    def clean(x: float) -> float | None:
        x = float(x)
        return x if math.isfinite(x) else None

    gm_c = clean(gm)
    return Margins(
        gain_margin=gm_c,
        gain_margin_db=20.0 * math.log10(gm_c) if gm_c and gm_c > 0 else None,
        phase_margin_deg=clean(pm),
        phase_crossover_rad_s=clean(wpc),
        gain_crossover_rad_s=clean(wgc),
    )


# --------------------------------------------------------------------------------------------
# responses on a flight's time grid


def initial_state(scenario: Scenario, *, sampled: bool = False) -> np.ndarray:
    """Initial state ``[theta, q, m_ramp, integral, filter]`` of the response loop, matching the
    PID's start-up (the filter starts at its first input, so there is no start-up kick)."""
    th0 = math.radians(scenario.initial.pitch_deg)
    q0 = math.radians(scenario.initial.pitch_rate_deg_s)
    r0 = math.radians(scenario.command.initial_deg)
    sv = servo(scenario)
    # the servo's states, after the delay line's (zeros: the actuator starts from rest)
    servo_states = np.zeros((0 if sv is None else sv.nstates) + (delay_frames(scenario) if sampled else 0))
    if scenario.controller.type == "statespace":  # flown from x = 0
        from ..gnc.controllers import continuous_matrices

        n = continuous_matrices(scenario.controller)[0].shape[0]
        return np.concatenate([[th0, q0, 0.0], np.zeros(n), servo_states])
    z0 = -th0 if scenario.controller.derivative_on == "measurement" else r0 - th0
    return np.concatenate([[th0, q0, 0.0, 0.0, z0], servo_states])


def disturbance_samples(scenario: Scenario, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(m_dist, m_dist_rate)`` on the sample grid: the steps and pulses (N m) and the slope of the
    ramps (N m/s) over each interval. Onsets count from the sample they fall on (as in the sim)."""
    t = np.asarray(t_s, dtype=float) + 1e-9
    pwc = np.zeros_like(t)
    rate = np.zeros_like(t)
    for d in scenario.disturbances:
        if d.kind == "ramp":
            rate += np.where((t >= d.start_s) & (t < d.start_s + d.duration_s), d.magnitude_n_m / d.duration_s, 0.0)
        else:
            pwc += d.torque_samples(t)
    return pwc, rate


def response(scenario: Scenario, *, sampled_data: bool, t_s: np.ndarray | None = None) -> LinearResponse:
    """The linear model's response to the scenario's command on the control-sample grid.

    ``sampled_data=False``: the continuous-time loop (Eq. 14), exact at the sample instants (the
    command is piecewise constant with its jumps on the grid, so the ZOH discretisation of the
    continuous loop on that grid is exact). ``sampled_data=True``: the exact sampled-data loop of
    the 1-sample-hold controller and plant. Output limits and the nonlinear ``sin`` are not modelled.
    """
    period = scenario.sim.control_period_s
    t_s = _sample_times(scenario, t_s)
    if sampled_data:
        loop = closed_loop(scenario, sample_period_s=period, for_response=True)
    else:
        loop = control.c2d(closed_loop(scenario, for_response=True), period, "zoh")
    r = reference_samples(scenario, t_s)
    u_in = np.vstack([r, *disturbance_samples(scenario, t_s)])
    return _respond(loop, u_in, initial_state(scenario, sampled=sampled_data), t_s)


def gimbal_plant(scenario: Scenario) -> control.StateSpace:
    """The pitch (or, by symmetry, yaw) plant of the 6-DOF vehicle's physical thrust-force gimbal,
    linearised at small angles about a steady climb at constant thrust ``T``: inputs ``delta``
    (the servo's target, rad) and ``m_dist`` (a disturbance torque about the pitch axis, N m);
    outputs ``theta, q``; states ``[theta, q, delta, delta_rate]`` (``delta`` the nozzle's hinge
    angle).

    Two rigid bodies joined at the gimbal: the body (mass ``m_b``, inertia ``I_b`` about its own
    centre of mass, the gimbal a distance ``a`` below it) and the nozzle (``m_n``, ``I_n``, its
    centre of mass ``c`` below the gimbal); ``mu = m_b m_n / m``. Newton-Euler on each, the joint's
    horizontal reaction eliminated, gives with ``J_b = I_b + mu a^2``, ``J_n = I_n + mu c^2``,
    ``J_c = mu a c``, ``k = a m_b T / m`` (the thrust's moment about the whole vehicle's centre of
    mass per radian of hinge angle) and the servo torque ``tau = K (delta_cmd - delta) - D
    delta'`` (``K = I_g w^2``, ``D = 2 zeta w I_g``, ``I_g`` the nozzle's inertia about the gimbal)::

        (J_b + J_c) theta'' - J_c delta'' = tau - C_q theta' + k delta + m_dist
        (J_n + J_c) theta'' - J_n delta'' = -tau

    (pitch ``theta`` about -y; gravity exerts no moment on the pair). Left out: terms of second
    order in the angles (``sin(delta) = delta``, the thrust's vertical part ``T cos(delta) = T``),
    the drag (applied at the body's frame origin, ``m_n (a + c) / m`` from the centre of mass), and
    the servo target's clamp at the gimbal's travel (:func:`mpbft_mj.physics.model6.build_many6`)."""
    from ..config.vehicle6 import Vehicle6

    v6 = Vehicle6.from_scenario(scenario)
    mb, mn, m = v6.body_mass_kg(), v6.nozzle_mass_kg, v6.mass_kg
    mu = mb * mn / m
    a, c = v6.moment_arm_m + v6.body_cg_z_m(), v6.nozzle_cg_below_gimbal_m
    jb, jn, jc = v6.body_inertia_kg_m2()[1] + mu * a * a, v6.nozzle_inertia_transverse_kg_m2 + mu * c * c, mu * a * c
    k = a * mb * scenario.vehicle.thrust_n / m
    ig, w, zeta = v6.nozzle_inertia_about_gimbal_kg_m2(), v6.servo_natural_frequency_rad_s, v6.servo_damping_ratio
    kk, dd = ig * w * w, 2.0 * zeta * w * ig
    cq = scenario.vehicle.pitch_damping_n_m_s_rad
    mass = np.array([[jb + jc, -jc], [jn + jc, -jn]])
    # right-hand sides over the state [theta, q, delta, delta_rate] and the inputs [delta_cmd, m_dist]
    rhs_x = np.array([[0.0, -cq, k - kk, -dd], [0.0, 0.0, kk, dd]])
    rhs_u = np.array([[kk, 1.0], [-kk, 0.0]])
    ax, au = np.linalg.solve(mass, rhs_x), np.linalg.solve(mass, rhs_u)
    a_mat = np.array([[0.0, 1.0, 0.0, 0.0], ax[0], [0.0, 0.0, 0.0, 1.0], ax[1]])
    b_mat = np.array([[0.0, 0.0], au[0], [0.0, 0.0], au[1]])
    return control.ss(a_mat, b_mat, np.eye(4)[:2], np.zeros((2, 2)), inputs=["delta", "m_dist"],
                      outputs=["theta", "q"], states=["theta", "q", "nozzle", "nozzle_rate"], name="gimbal_plant")


def _gimbal_loop(scenario: Scenario, sample_period_s: float | None) -> control.StateSpace:
    """The PID on :func:`gimbal_plant`, through the actuator model's linear part (its delay and
    servo, as :func:`closed_loop`'s): inputs ``r, m_dist``; outputs ``theta, q, delta``; states the
    plant's four, the PID's two, then the delay's and the servo's."""
    p, k = gimbal_plant(scenario), controller(scenario.controller)
    if sample_period_s is not None:
        p, k = control.c2d(p, sample_period_s, "zoh"), control.c2d(k, sample_period_s, "zoh")
    return control.interconnect([p, *_law_to_plant(scenario, k, sample_period_s)], inplist=["r", "m_dist"],
                                outlist=["theta", "q", "delta"], inputs=["r", "m_dist"],
                                outputs=["theta", "q", "delta"], name="gimbal_loop")


def gimbal_response(scenario: Scenario, *, sampled_data: bool, t_s: np.ndarray | None = None) -> LinearResponse:
    """The physical gimbal's linear pitch response to the command (and the steps and pulses of
    the disturbances; ramps are not in it), as :func:`response`."""
    period = scenario.sim.control_period_s
    t_s = _sample_times(scenario, t_s)
    loop = _gimbal_loop(scenario, period) if sampled_data else control.c2d(_gimbal_loop(scenario, None), period, "zoh")
    r = reference_samples(scenario, t_s)
    u_in = np.vstack([r, disturbance_samples(scenario, t_s)[0]])
    th0, q0 = math.radians(scenario.initial.pitch_deg), math.radians(scenario.initial.pitch_rate_deg_s)
    z0 = -th0 if scenario.controller.derivative_on == "measurement" else math.radians(scenario.command.initial_deg) - th0
    x0 = np.zeros(loop.nstates)  # the plant's [theta, q, nozzle, rate], the PID's [integral, filter], the actuator's
    x0[[0, 1, 5]] = th0, q0, z0
    return _respond(loop, u_in, x0, t_s)


def roll_response(scenario: Scenario, *, sampled_data: bool, t_s: np.ndarray | None = None) -> LinearResponse:
    """The 6-DOF roll loop's linear response to a roll command (``command.axis = "roll"``): the
    roll PID (:func:`mpbft_mj.gnc.controllers.roll_config`) on the bare roll inertia, ``I_roll phi'' = torque``
    (no damping, no restoring moment: the vehicle's own roll dynamics, about its axis of symmetry).
    ``u_rad`` is the torque, N m. The roll torque limit is not modelled. As :func:`response`:
    ``sampled_data`` the exact sampled-data loop, otherwise the continuous one."""
    period = scenario.sim.control_period_s
    t_s = _sample_times(scenario, t_s)
    i = scenario.vehicle.roll_inertia_kg_m2()
    p = control.ss([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0 / i]], np.eye(2), np.zeros((2, 1)),
                   inputs=["delta"], outputs=["theta", "q"], states=["theta", "q"], name="roll")
    ctrl = roll_config(scenario.controller)
    k = controller(ctrl)
    if sampled_data:
        p, k = control.c2d(p, period, "zoh"), control.c2d(k, period, "zoh")
    loop = control.interconnect([p, k], inplist=["r"], outlist=["theta", "q", "delta"], inputs=["r"],
                                outputs=["theta", "q", "delta"], name="roll_loop")
    if not sampled_data:
        loop = control.c2d(loop, period, "zoh")
    r = reference_samples(scenario, t_s)[None, :]
    r0 = math.radians(scenario.command.initial_deg)
    z0 = 0.0 if ctrl.derivative_on == "measurement" else r0  # the PID's filter starts at its first input
    return _respond(loop, r, np.array([0.0, 0.0, 0.0, z0]), t_s)


def _respond(loop: control.StateSpace, u_in: np.ndarray, x0: np.ndarray, t_s: np.ndarray) -> LinearResponse:
    """A discrete loop with outputs ``theta, q, delta`` driven from ``x0`` by ``u_in``. An unstable
    loop's response grows without bound: past float64's range it is inf or nan, the true answer
    in floating point, without numpy's overflow warnings on the user's terminal."""
    with np.errstate(over="ignore", invalid="ignore"):
        x = _simulate_discrete(loop, u_in, x0)
        y = loop.C @ x + loop.D @ u_in
    return LinearResponse(t_s=t_s, theta_rad=y[0], q_rad_s=y[1], u_rad=y[2])


def _simulate_discrete(sys: control.StateSpace, u: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """States of ``x[k+1] = A x[k] + B u[k]`` at every sample (``scipy.signal.dlsim`` would do the
    same; the loop is explicit so the recursion is visible)."""
    a, b = np.asarray(sys.A), np.asarray(sys.B)
    n = u.shape[1]
    x = np.empty((n, a.shape[0]))  # one contiguous row per sample: the loop's views are cheap
    x[0] = x0
    bu = np.ascontiguousarray((b @ u).T)
    dot = a.dot  # the same product as ``a @ x[k]`` (the same bits), a third less per-call overhead
    for k in range(n - 1):
        x[k + 1] = dot(x[k]) + bu[k]
    return x.T


# --------------------------------------------------------------------------------------------
# the `mpbft linear` report


# --------------------------------------------------------------------------------------------
# the public linear model of a scenario (mpbft_mj.linear_model)


