"""The flight computer: everything that decides a command, outside the physics (no MuJoCo import).

The seam between the simulated vehicle and the software that flies it. Each control period the
engine fills a :class:`Measurement` from the plant's state and calls
:meth:`FlightComputer.step`, which returns the :class:`Command` the engine holds over the period's
physics steps. Inside: the sensor model (what the software sees), the attitude law (the PID of the
paper's Eq. 8-10 and 13), the actuator model (what the gimbal delivers) and, beside them, the
throttle law (vertical speed). A user's own controller will replace the attitude law here.

The records are shaped for a 6-DOF vehicle from the start (attitude quaternion, body rates,
position and velocity as 3-vectors; gimbal pitch and yaw, roll torque, thrust); the planar vehicle
fills the pitch subset. They are mutable and reused: one of each per flight, updated in place each
period (the control period runs 1000 times a simulated second, so allocation shows).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .controller import PID
from .devices import Actuator, Sensor
from .params import Scenario


@dataclass(slots=True)
class Measurement:
    """The vehicle's state at a control sample, as the plant has it (SI units, world frame z up).

    Attributes:
        t_s: sample time, s.
        theta_rad, q_rad_s: pitch (nose-up +, about body y) and pitch rate.
        quat_wxyz: body orientation, w first (the planar vehicle: a rotation about y).
        omega_body_rad_s: body angular rates (p, q, r), rad/s.
        position_m: CoM position (x downrange, y left, z up above the ground), m.
        velocity_m_s: CoM velocity, m/s.
        height_feet_m: height of the vehicle's lowest contact point above the pad, m.
        mass_kg: vehicle mass, kg.
        engine_available: False once the engine cannot or may not burn (propellant gone, cut off).
    """

    t_s: float = 0.0
    theta_rad: float = 0.0
    q_rad_s: float = 0.0
    quat_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    omega_body_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    position_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    velocity_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    height_feet_m: float = 0.0
    mass_kg: float = 0.0
    engine_available: bool = True


@dataclass(slots=True)
class Command:
    """What the flight computer decided at a sample, held over the control period.

    Attributes:
        gimbal_pitch_rad: the gimbal angle the actuator delivers (pitch plane), rad.
        gimbal_yaw_rad: the same in the yaw plane, rad (0 for the planar vehicle).
        roll_torque_n_m: roll control torque, N m (0 for the planar vehicle).
        thrust_n: engine thrust, N.
        u_rad: the attitude law's output before the actuator, rad.
        theta_ref_rad, theta_meas_rad: the reference and the pitch the software saw, rad.
        p_term_rad, i_term_rad, d_term_rad: the PID's terms, rad (0 for other laws).
    """

    gimbal_pitch_rad: float = 0.0
    gimbal_yaw_rad: float = 0.0
    roll_torque_n_m: float = 0.0
    thrust_n: float = 0.0
    u_rad: float = 0.0
    theta_ref_rad: float = 0.0
    theta_meas_rad: float = 0.0
    p_term_rad: float = 0.0
    i_term_rad: float = 0.0
    d_term_rad: float = 0.0


@dataclass
class FlightComputer:
    """The built-in flight software for ``scenario``: sensor -> PID -> actuator, and the throttle law.

    Call :meth:`reset` before a flight and :meth:`step` once per control period, with the sample
    index ``k`` (time ``k * control_period_s``); simulation time is the only clock.
    """

    scenario: Scenario
    command: Command = field(default_factory=Command)

    def __post_init__(self) -> None:
        s = self.scenario
        period = s.sim.control_period_s
        self.pid = PID(s.controller)
        self.actuator = Actuator(s.actuator, period) if s.actuator.enabled else None
        self.sensor = Sensor(s.sensor, period) if s.sensor.enabled else None
        self._k_step = int(math.ceil(s.command.step_time_s / period - 1e-9))
        self._ref_before = math.radians(s.command.initial_deg)
        self._ref_after = math.radians(s.command.initial_deg + s.command.step_deg)
        eng = s.engine
        self._throttled = eng.throttle == "vertical-speed"
        self._landing = s.mode == "landing"
        self._g = s.sim.gravity_m_s2

    def reset(self) -> None:
        self.pid.reset()
        for device in (self.actuator, self.sensor):
            if device is not None:
                device.reset()
        self.command = Command()

    def reference_rad(self, k: int) -> float:
        """The commanded pitch at sample ``k``: the step, applied at the first sample at or after
        ``step_time_s``."""
        return self._ref_after if k >= self._k_step else self._ref_before

    def step(self, k: int, m: Measurement) -> Command:
        """The command for control period ``k`` (starting at ``m.t_s``) from the measurement."""
        c, pid, actuator, sensor = self.command, self.pid, self.actuator, self.sensor
        t = m.t_s
        ref = self._ref_after if k >= self._k_step else self._ref_before
        th_meas = m.theta_rad if sensor is None else sensor.measure(m.theta_rad, m.q_rad_s)[0]
        u = pid.update(t, th_meas, ref)
        if actuator is None:
            delta = u
        else:
            delta = actuator.update(t, u)
            pid.external_saturation = actuator.saturated
        c.thrust_n = self._thrust(m)
        c.gimbal_pitch_rad = delta
        c.u_rad = u
        c.theta_ref_rad = ref
        c.theta_meas_rad = th_meas
        c.p_term_rad, c.i_term_rad, c.d_term_rad = pid.p_term, pid.i_term, pid.d_term
        return c

    def _thrust(self, m: Measurement) -> float:
        """The throttle law: the scenario's fixed thrust, or the vertical-speed loop
        ``T = m (g + k (v_ref - v))`` within the engine's limits (landing profile or climb rate)."""
        s = self.scenario
        if not m.engine_available:
            return 0.0
        if not self._throttled:
            return s.vehicle.thrust_n
        eng = s.engine
        vz = m.velocity_m_s[2]
        if self._landing:  # the descent profile: slower as the feet near the ground
            h_feet = max(m.height_feet_m, 0.0)
            v_ref = -min(eng.max_descent_speed_m_s, eng.touchdown_speed_m_s + h_feet / eng.descent_time_constant_s)
        else:
            v_ref = eng.climb_rate_m_s
        return min(max(m.mass_kg * (self._g + eng.speed_gain_1_s * (v_ref - vz)), eng.min_thrust_n), eng.max_thrust_n)
