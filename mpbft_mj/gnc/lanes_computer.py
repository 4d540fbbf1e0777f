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

import bisect
import math
from dataclasses import dataclass, replace
from typing import Any, Sequence

import numpy as np

from ..command import reference_samples_rad
from ..controller import PID, roll_config
from ..controllers import (AttitudeReference, ExternalLaw, StateSpaceLaw, describe as describe_law, python_command,
                          python_command3, python_law)
from ..errors import ConfigError
from ..devices import Actuator, Sensor
from ..lanes import backend, clip, lane
from ..params import Scenario


@dataclass(slots=True)
class Measurement:
    """The vehicle's state at a control sample, as the plant has it (SI units, world frame z up).

    Attributes:
        t_s: sample time, s.
        theta_rad, q_rad_s: pitch (nose-up +, about body y) and pitch rate.
        psi_rad, phi_rad: 6-DOF: yaw (about body x) and roll (about the long axis), rad (0 for
            the planar vehicle). As a user's law is given them (with ``theta_rad``): the angles the
            built-in PID sees, each axis' reference plus that axis' part of the attitude's
            deviation from the reference attitude, sensor model applied.
        quat_wxyz: body orientation, w first (the planar vehicle: a rotation about y).
        omega_body_rad_s: body angular rates about x, y, z, rad/s (a user's 6-DOF law: as the
            sensor model delivers them; ``-omega_y`` is the pitch rate).
        position_m: CoM position (x downrange, y left, z up above the ground), m.
        velocity_m_s: CoM velocity, m/s.
        height_feet_m: height of the vehicle's lowest contact point above the pad, m.
        mass_kg: vehicle mass, kg.
        engine_available: False once the engine cannot or may not burn (propellant gone, cut off).
        thrust_n: the engine thrust decided at the previous sample (what the flight software
            knows of its engine), N.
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
    thrust_n: float = 0.0
    psi_rad: float = 0.0
    phi_rad: float = 0.0


@dataclass(slots=True)
class Command:
    """What the flight computer decided at a sample, held over the control period.

    Attributes:
        gimbal_pitch_rad: the gimbal angle the actuator delivers (pitch plane), rad.
        gimbal_yaw_rad: the same in the yaw plane, rad (0 for the planar vehicle).
        roll_torque_n_m: roll control torque, N m (0 for the planar vehicle).
        thrust_n: engine thrust, N.
        u_rad: the attitude law's output before the actuator, rad.
        u_yaw_rad: the yaw loop's output before the actuator (6-DOF), rad.
        theta_ref_rad, theta_meas_rad: the reference and the pitch the software saw, rad.
        psi_ref_rad, phi_ref_rad: the yaw and roll references (6-DOF), rad.
        p_term_rad, i_term_rad, d_term_rad: the PID's terms, rad (NaN for other laws).
        link_round_trip_s, link_status: an external flight computer's link at this sample (the
            round trip, s, and 0 answered in its period / 2 not answered in it); NaN without one.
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
    link_round_trip_s: float = math.nan
    link_status: float = math.nan
    psi_ref_rad: float = 0.0
    phi_ref_rad: float = 0.0
    u_yaw_rad: float = 0.0


class FlightComputer:
    """The built-in flight software: sensor -> PID -> actuator, and the throttle law, for one
    scenario or for several vehicles at once (one scenario each).

    Every field of :class:`Measurement` and :class:`Command` is a lane (:mod:`mpbft_mj.lanes`): a
    float for one vehicle, an array of ``N`` for ``N``; vectors are tuples of lanes. The PID, the
    throttle law and the sensor and actuator models are one object each over the lanes of the
    vehicles they serve; a state-space law, a user's Python class or an external flight computer
    is one object per vehicle.

    Call :meth:`reset` before a flight and :meth:`step` once per control period, with the sample
    index ``k`` (time ``k * control_period_s``, shared by every vehicle); simulation time is the
    only clock.
    """

    def __init__(self, scenario: "Scenario | Sequence[Scenario]") -> None:
        scenarios = [scenario] if isinstance(scenario, Scenario) else list(scenario)
        self.scenarios = scenarios
        self.scenario = scenarios[0]
        n = self.n = len(scenarios)
        self.xp = backend(n)
        period = scenarios[0].sim.control_period_s
        self.pid = PID([s.controller for s in scenarios] if n > 1 else scenarios[0].controller)
        #: 6-DOF: the yaw loop (the pitch gains: an axisymmetric vehicle) and the roll loop (its own
        #: gains, to a torque, clamped at the roll actuator's limit with the PID's anti-windup)
        self.six = scenarios[0].sim.dof == 6
        if self.six:
            configs = [s.controller for s in scenarios]
            rolls = [roll_config(c, s.vehicle.roll_torque_limit_n_m) for c, s in zip(configs, scenarios)]
            self.yaw_pid = PID(configs if n > 1 else configs[0])
            self.roll_pid = PID(rolls if n > 1 else rolls[0])
            #: which axis each vehicle's command steps (the others are held at 0)
            self._steps = {a: lane([s.command.axis == a for s in scenarios], bool) for a in ("pitch", "yaw", "roll")}
        #: the vehicles flown by another law than the PID, and that law (one object each)
        self._pid_lanes = np.array([s.controller.type == "pid" for s in scenarios])
        self.laws: list[tuple[int, str, object]] = []
        for i, s in enumerate(scenarios):
            if s.controller.type == "statespace":  # (6-DOF: the law on pitch and on yaw, each its own state)
                law = StateSpaceLaw(s.controller, period)
                self.laws.append((i, "statespace", (law, StateSpaceLaw(s.controller, period)) if self.six else law))
            elif s.controller.type == "python":
                self.laws.append((i, "python", python_law(s.controller)))
            elif s.controller.type == "external":
                if n > 1:
                    raise ConfigError("controller.type = 'external' flies one vehicle at a time (one flight computer "
                                      "per link); campaigns with an external flight computer are not supported yet")
                self.laws.append((i, "external", ExternalLaw(s, period)))
        #: the external flight computer, when one flies (it flies alone)
        self.external = next((law for _, kind, law in self.laws if kind == "external"), None)
        #: the vehicles with an actuator / sensor model, and those models over their lanes
        self.with_actuator = [i for i, s in enumerate(scenarios) if s.actuator.enabled]
        self.with_sensor = [i for i, s in enumerate(scenarios) if s.sensor.enabled]
        self.actuator = _device(Actuator, [scenarios[i].actuator for i in self.with_actuator], period)
        #: 6-DOF: the yaw gimbal's servo, the same model as the pitch one's (a unit of its own)
        self.actuator_yaw = _device(Actuator, [scenarios[i].actuator for i in self.with_actuator], period) \
            if self.six else None
        self.sensor = _device(Sensor, [scenarios[i].sensor for i in self.with_sensor], period)
        #: 6-DOF: the yaw and roll axes' sensors, the same model with noise streams of their own
        sensed = [scenarios[i].sensor for i in self.with_sensor]
        self.sensor_yaw, self.sensor_roll = (
            (None, None) if not (self.six and sensed) else
            tuple(Sensor(sensed[0] if len(sensed) == 1 else sensed, period, stream=j) for j in (1, 2)))
        self._k_step = lane([int(math.ceil(s.command.step_time_s / period - 1e-9)) for s in scenarios], int)
        self._ref_before = lane([math.radians(s.command.initial_deg) for s in scenarios])
        self._ref_after = lane([math.radians(s.command.initial_deg + s.command.step_deg) for s in scenarios])
        # several vehicles: the steps' samples in order; how many lie at or before k says which
        # vehicles have stepped (k >= k_step lane by lane), so the step lane is recomputed only then
        self._k_sorted = sorted(int(x) for x in np.atleast_1d(self._k_step))
        self._stepped: tuple[int, Any] = (-1, None)  # (steps at or before the sample, the step lane)
        # command profiles: each profiled vehicle's reference at every sample, computed once
        self._profile_table = [(i, reference_samples_rad(s.command, np.arange(s.sim.n_samples), period).tolist())
                               for i, s in enumerate(scenarios) if s.command.profile]
        self._throttled = lane([s.engine.throttle == "vertical-speed" for s in scenarios], bool)
        self._any_throttled = any(s.engine.throttle == "vertical-speed" for s in scenarios)
        self._landing = lane([s.mode == "landing" for s in scenarios], bool)
        self._thrust_fixed = lane([s.vehicle.thrust_n for s in scenarios])
        e = [s.engine for s in scenarios]
        self._g = lane([s.sim.gravity_m_s2 for s in scenarios])
        self._gain = lane([x.speed_gain_1_s for x in e])
        self._max_descent = lane([x.max_descent_speed_m_s for x in e])
        self._touchdown_speed = lane([x.touchdown_speed_m_s for x in e])
        self._descent_tc = lane([x.descent_time_constant_s for x in e])
        self._climb = lane([x.climb_rate_m_s for x in e])
        self._min_thrust = lane([x.min_thrust_n for x in e])
        self._max_thrust = lane([x.max_thrust_n for x in e])
        self.command = Command()
        self._ref_key: Any = None  # the references of the cached quaternion (several vehicles: their steps taken)
        self._ref_quat: tuple = ()

    def reset(self) -> None:
        self.pid.reset()
        if self.six:
            self.yaw_pid.reset()
            self.roll_pid.reset()
        for _, _, law in self.laws:
            for one in (law if isinstance(law, tuple) else (law,)):
                one.reset()  # type: ignore[attr-defined]
        for device in (self.actuator, self.actuator_yaw, self.sensor, self.sensor_yaw, self.sensor_roll):
            if device is not None:
                device.reset()
        self.command = Command()

    def reference_rad(self, k: int):
        """The commanded pitch at sample ``k``: the step, applied at the first sample at or after
        ``step_time_s``, or the profile (:func:`mpbft_mj.command.reference_samples_rad`)."""
        if self.n == 1:
            ref = self._ref_after if k >= self._k_step else self._ref_before
        else:
            count = bisect.bisect_right(self._k_sorted, k)
            if count != self._stepped[0]:
                lane_ = np.where(k >= self._k_step, self._ref_after, self._ref_before)
                lane_.flags.writeable = False  # shared by the samples until the next step
                self._stepped = (count, lane_)
            ref = self._stepped[1]
        if not self._profile_table:
            return ref
        if self.n == 1:
            return self._profile_table[0][1][k] if k < len(self._profile_table[0][1]) else self._profile_table[0][1][-1]
        ref = np.array(ref, dtype=float)
        for i, table in self._profile_table:
            ref[i] = table[min(k, len(table) - 1)]
        return ref

    def _saturation(self, actuator: Any) -> Any:
        """An actuator's saturation over every vehicle's lane (0 where a vehicle has no actuator
        model), for its PID's anti-windup."""
        sat = actuator.saturated
        if self.n > 1 and len(self.with_actuator) < self.n:
            ext = np.zeros(self.n)
            ext[self.with_actuator] = sat
            sat = ext
        return sat

    def step(self, k: int, m: Measurement) -> Command:
        """The command for control period ``k`` (starting at ``m.t_s``) from the measurement."""
        c, pid = self.command, self.pid
        t = m.t_s
        ref = self.reference_rad(k)
        th_meas, q_meas = m.theta_rad, m.q_rad_s
        if self.sensor is not None and not self.six:
            th_meas, q_meas = _through(self.sensor.measure, self.with_sensor, self.n, m.theta_rad, m.q_rad_s)
        if self.six:  # three axes from the quaternion error (each loop sees its reference + its deviation)
            xp, on = self.xp, self._steps
            ref_yaw, ref_roll = xp.where(on["yaw"], ref, 0.0), xp.where(on["roll"], ref, 0.0)
            ref = xp.where(on["pitch"], ref, 0.0)
            # the reference attitude's quaternion: recomputed only when a reference moves (several
            # vehicles without a profile: each holds its reference before and after its own step)
            if self.n == 1:
                key = (ref, ref_yaw, ref_roll)
            else:
                key = None if self._profile_table else self._stepped[0]  # (reference_rad(k) counted the steps taken)
            if key is None or key != self._ref_key:
                self._ref_key, self._ref_quat = key, reference_quat_wxyz(xp, ref, ref_yaw, ref_roll)
            rq = self._ref_quat
            d_pitch, d_yaw, d_roll = quaternion_deviation_rad(xp, m.quat_wxyz, rq)
            th_meas, yaw_meas, roll_meas = ref + d_pitch, ref_yaw + d_yaw, ref_roll + d_roll
            wx_meas, _, wz_meas = m.omega_body_rad_s
            if self.sensor is not None:  # each axis' attitude (reference + deviation) and body rate measured
                th_meas, q_meas = _through(self.sensor.measure, self.with_sensor, self.n, th_meas, m.q_rad_s)
                yaw_meas, wx_meas = _through(self.sensor_yaw.measure, self.with_sensor, self.n, yaw_meas, wx_meas)
                roll_meas, wz_meas = _through(self.sensor_roll.measure, self.with_sensor, self.n, roll_meas, wz_meas)
            u_yaw = self.yaw_pid.update(t, yaw_meas, ref_yaw)
            roll_torque = self.roll_pid.update(t, roll_meas, ref_roll)
            u = pid.update(t, th_meas, ref)
            if self.laws:
                seen = replace(m, theta_rad=th_meas, q_rad_s=q_meas, psi_rad=yaw_meas, phi_rad=roll_meas,
                               omega_body_rad_s=(wx_meas, -q_meas, wz_meas))
                u, u_yaw, roll_torque = self._other_laws6(t, seen, (ref, ref_yaw, ref_roll), (u, u_yaw, roll_torque))
            c.u_yaw_rad = c.gimbal_yaw_rad = u_yaw
            if self.actuator_yaw is not None:  # the yaw gimbal through its servo, as the pitch one below
                c.gimbal_yaw_rad = _through(lambda x: self.actuator_yaw.update(t, x), self.with_actuator, self.n, u_yaw)
                self.yaw_pid.external_saturation = self._saturation(self.actuator_yaw)
            c.roll_torque_n_m = roll_torque
            c.psi_ref_rad, c.phi_ref_rad = ref_yaw, ref_roll
        else:
            u = pid.update(t, th_meas, ref)
            if self.laws:
                u = self._other_laws(t, m, th_meas, q_meas, ref, u)
        delta = u
        if self.actuator is not None:
            delta = _through(lambda x: self.actuator.update(t, x), self.with_actuator, self.n, u)
            pid.external_saturation = self._saturation(self.actuator)
        c.thrust_n = self._thrust(m)
        ext = self.external
        if ext is not None and math.isfinite(ext.thrust_n):  # [engine] throttle = "flight-computer": its replies'
            e = self.scenario.engine
            c.thrust_n = min(max(ext.thrust_n, e.min_thrust_n), e.max_thrust_n) if m.engine_available else 0.0
        c.gimbal_pitch_rad = delta
        c.u_rad = u
        c.theta_ref_rad = ref
        c.theta_meas_rad = th_meas
        c.p_term_rad, c.i_term_rad, c.d_term_rad = pid.p_term, pid.i_term, pid.d_term
        if ext is not None:
            c.link_round_trip_s, c.link_status = ext.last_round_trip_s, ext.last_status
        if self.laws:  # a vehicle flown by another law has no PID terms
            if self.n == 1:
                c.p_term_rad = c.i_term_rad = c.d_term_rad = math.nan
            else:
                c.p_term_rad, c.i_term_rad, c.d_term_rad = (np.where(self._pid_lanes, x, math.nan) for x in
                                                            (pid.p_term, pid.i_term, pid.d_term))
        return c

    def _other_laws(self, t: float, m: Measurement, th_meas, q_meas, ref, u_pid):
        """The command of the vehicles whose law is not the PID (each its own object)."""
        if self.n == 1:
            i, kind, law = self.laws[0]
            if kind == "statespace":
                return law.step(ref - th_meas)  # type: ignore[attr-defined]
            if kind == "external":
                return law.step(t, replace(m, theta_rad=th_meas, q_rad_s=q_meas), ref)  # type: ignore[attr-defined]
            return python_command(law, t, replace(m, theta_rad=th_meas, q_rad_s=q_meas), ref)
        u = np.array(u_pid, dtype=float)
        for i, kind, law in self.laws:
            if kind == "statespace":
                u[i] = law.step(float(ref[i]) - float(th_meas[i]))  # type: ignore[attr-defined]
            else:
                u[i] = python_command(law, t, _vehicle_measurement(m, i, float(th_meas[i]), float(q_meas[i])), float(ref[i]))
        return u

    def _other_laws6(self, t: float, seen: Measurement, refs: tuple, pid_out: tuple) -> tuple:
        """6-DOF: the three commands ``(u_pitch, u_yaw, roll_torque)`` of the vehicles whose law is
        not the PID (``seen``: the measurement as the flight software sees it; ``refs``: the three
        references): a state-space law on pitch and on yaw (roll: the roll PID's), a Python class
        or an external flight computer on all three."""
        if self.n == 1:
            _, kind, law = self.laws[0]
            return self._law6(kind, law, t, seen, AttitudeReference(*refs), pid_out)
        out = tuple(np.array(x, dtype=float) for x in pid_out)
        for i, kind, law in self.laws:
            one = _vehicle_measurement(seen, i)
            cmd = self._law6(kind, law, t, one, AttitudeReference(*(float(r[i]) for r in refs)),
                             tuple(float(x[i]) for x in pid_out))
            for arr, v in zip(out, cmd, strict=True):
                arr[i] = v
        return out

    @staticmethod
    def _law6(kind: str, law: Any, t: float, seen: Measurement, ref: AttitudeReference, pid_out: tuple) -> tuple:
        if kind == "statespace":
            pitch, yaw = law
            return (pitch.step(ref.theta_rad - seen.theta_rad), yaw.step(ref.psi_rad - seen.psi_rad), pid_out[2])
        if kind == "external":
            return tuple(law.step(t, seen, ref))
        return tuple(python_command3(law, t, seen, ref))

    def close(self, *, complete: bool = True) -> None:
        """End the flight for the laws that hold a resource (an external flight computer's link);
        ``complete``: the flight ran to its planned end."""
        if self.external is not None:
            self.external.close(complete=complete)

    def link_stats(self) -> dict | None:
        """What happened on an external flight computer's link (None without one)."""
        if self.external is None:
            return None
        out = self.external.link.stats.as_dict()
        if self.external.injects_faults:
            out["injected_faults"] = dict(self.external.faults)
        return out

    def describe(self, i: int = 0) -> str:
        """One line naming vehicle ``i``'s attitude law."""
        c = self.scenarios[i].controller
        if self.six and c.type in ("pid", "statespace"):  # the law on pitch and yaw, and the roll PID
            roll = f"roll: PID Kp={c.roll_kp:g} Ki={c.roll_ki:g} Kd={c.roll_kd:g} N m per rad"
            return f"{describe_law(c)}, on pitch and on yaw; {roll}"
        for j, kind, law in self.laws:
            if j == i and kind == "python":
                own = getattr(law, "describe", None)
                return f"{describe_law(self.scenarios[i].controller)}: {own()}" if callable(own) else \
                    describe_law(self.scenarios[i].controller)
        return describe_law(self.scenarios[i].controller)

    def _thrust(self, m: Measurement):
        """The throttle law: the scenario's fixed thrust, or the vertical-speed loop
        ``T = m (g + k (v_ref - v))`` within the engine's limits (landing profile or climb rate);
        0 where the engine is not available."""
        xp = self.xp
        if not self._any_throttled:
            return xp.where(m.engine_available, self._thrust_fixed, 0.0)
        vz = m.velocity_m_s[2]
        # the descent profile: slower as the feet near the ground
        h_feet = xp.maximum(m.height_feet_m, 0.0)
        v_land = -xp.minimum(self._max_descent, self._touchdown_speed + h_feet / self._descent_tc)
        v_ref = xp.where(self._landing, v_land, self._climb)
        law = clip(xp, m.mass_kg * (self._g + self._gain * (v_ref - vz)), self._min_thrust, self._max_thrust)
        return xp.where(m.engine_available, xp.where(self._throttled, law, self._thrust_fixed), 0.0)


def _qmul(p, q):
    """The quaternion product ``p q`` (w first), component by component over lanes."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return (pw * qw - px * qx - py * qy - pz * qz, pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx, pw * qz + px * qy - py * qx + pz * qw)


def reference_quat_wxyz(xp, theta_rad, psi_rad=0.0, phi_rad=0.0):
    """The attitude of pitch ``theta``, yaw ``psi`` and roll ``phi`` (the package's Euler angles:
    pitch about -y, then yaw about the pitched x, then roll about the body's long axis)."""
    zero = 0.0 * theta_rad
    qp = (xp.cos(0.5 * theta_rad), zero, -xp.sin(0.5 * theta_rad), zero)
    qy = (xp.cos(0.5 * psi_rad), xp.sin(0.5 * psi_rad), zero, zero)
    qr = (xp.cos(0.5 * phi_rad), zero, zero, xp.sin(0.5 * phi_rad))
    return _qmul(_qmul(qp, qy), qr)


def attitude_deviation_rad(xp, quat_wxyz, theta_ref_rad, psi_ref_rad=0.0, phi_ref_rad=0.0):
    """The attitude's deviation from the reference ``(pitch, yaw, roll)`` as ``(pitch, yaw,
    roll)`` angles, rad: the rotation vector of ``q_ref^-1 q`` (the shortest rotation from the
    reference to the attitude, in the reference's axes) on the package's axes (pitch about -y, yaw
    about +x, roll about +z). In the pitch plane the pitch deviation is ``theta - theta_ref`` and
    the others 0; at small angles each is that axis' angle error. Over lanes (``xp``): each
    quaternion component a lane."""
    return quaternion_deviation_rad(xp, quat_wxyz, reference_quat_wxyz(xp, theta_ref_rad, psi_ref_rad, phi_ref_rad))


def quaternion_deviation_rad(xp, quat_wxyz, ref_quat_wxyz):
    """:func:`attitude_deviation_rad` from the reference attitude's quaternion."""
    rw, rx, ry, rz = ref_quat_wxyz
    we, ex, ey, ez = _qmul((rw, -rx, -ry, -rz), quat_wxyz)
    sign = xp.where(we < 0.0, -1.0, 1.0)  # the shorter way round
    we, ex, ey, ez = we * sign, ex * sign, ey * sign, ez * sign
    n = xp.sqrt(ex * ex + ey * ey + ez * ez)
    k = xp.where(n > 0.0, 2.0 * xp.atan2(n, we) / xp.where(n > 0.0, n, 1.0), 2.0)
    return -k * ey, k * ex, k * ez


def _vehicle_measurement(m: Measurement, i: int, theta_rad: float | None = None,
                         q_rad_s: float | None = None) -> Measurement:
    """Vehicle ``i``'s measurement as floats (what a per-vehicle law is given), with its pitch and
    pitch rate replaced where given."""
    def f(x):
        return float(x[i]) if isinstance(x, np.ndarray) else x

    return Measurement(t_s=m.t_s, theta_rad=f(m.theta_rad) if theta_rad is None else theta_rad,
                       q_rad_s=f(m.q_rad_s) if q_rad_s is None else q_rad_s,
                       quat_wxyz=tuple(f(x) for x in m.quat_wxyz), omega_body_rad_s=tuple(f(x) for x in m.omega_body_rad_s),
                       position_m=tuple(f(x) for x in m.position_m), velocity_m_s=tuple(f(x) for x in m.velocity_m_s),
                       height_feet_m=f(m.height_feet_m), mass_kg=f(m.mass_kg), engine_available=bool(f(m.engine_available)),
                       thrust_n=f(m.thrust_n), psi_rad=f(m.psi_rad), phi_rad=f(m.phi_rad))


def _device(kind: type, cfgs: list, period_s: float):
    """One device model over the lanes of the vehicles that have one (floats for a single one)."""
    if not cfgs:
        return None
    return kind(cfgs[0] if len(cfgs) == 1 else cfgs, period_s)


def _through(f, vehicles: list[int], n: int, *lanes_in):
    """``f`` on the lanes of ``vehicles`` (the others pass through): floats when one vehicle has
    the device, arrays when several do."""
    if n == 1:
        return f(*lanes_in)
    if len(vehicles) == n:
        return f(*lanes_in)
    if len(vehicles) == 1:
        i = vehicles[0]
        out = f(*(float(x[i]) for x in lanes_in))
        outs = out if isinstance(out, tuple) else (out,)
        full = [np.array(x, dtype=float) for x in lanes_in[:len(outs)]]
        for arr, v in zip(full, outs):
            arr[i] = v
        return tuple(full) if isinstance(out, tuple) else full[0]
    out = f(*(x[vehicles] for x in lanes_in))
    outs = out if isinstance(out, tuple) else (out,)
    full = [np.array(x, dtype=float) for x in lanes_in[:len(outs)]]
    for arr, v in zip(full, outs):
        arr[vehicles] = v
    return tuple(full) if isinstance(out, tuple) else full[0]
