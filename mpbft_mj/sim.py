"""The run loop: MuJoCo steps the rocket, the PID runs in ``mjcb_control``, the package's passive
forces (pitch restoring moment, pitch damping, drag) in ``mjcb_passive``.

Only this module knows time, and the only clock is the count of physics steps. The controller
samples once per control period: the loop raises a flag before the first ``mj_step`` of each period
and the control callback acts only on the call that finds it raised, i.e. the first callback of that
step, which (under RK4 as under the one-stage integrators) sees the true state at the sample time.
The other calls (RK4's later stages, the other physics steps of the period) hold the output.

The callbacks are process-global in MuJoCo: they are installed after the model is compiled, guard on
``model is self.model``, and are always removed in a ``finally``.
"""

from __future__ import annotations

import math
import time
from typing import Callable

import mujoco
import numpy as np

from . import atmosphere
from .gnc import FlightComputer, Measurement
from .errors import SimulationDiverged
from .model import RocketModel, build, nozzle_quat_wxyz
from .params import STANDARD_GRAVITY_M_S2, Scenario
from .trace import NAMES, Trace, from_columns
from .wind import Wind

class _Recorder:
    """Columns appended once per control sample (Python lists: the cheapest append), one per
    :data:`mpbft_mj.trace.NAMES` entry, and the body quaternion."""

    def __init__(self) -> None:
        self.cols: dict[str, list[float]] = {k: [] for k in NAMES}
        self.quat: list[list[float]] = []

    def trace(self, scenario: Scenario, *, complete: bool, stop_reason: str | None, start: int = 0) -> Trace:
        """Rows ``start:`` of what was recorded (a row is complete once its quaternion is in)."""
        return from_columns(scenario, self.cols, self.quat, complete=complete, stop_reason=stop_reason, start=start,
                            stop=len(self.quat))


class Flight:
    """One flight of ``scenario``: owns the compiled model, the data and the controller.

    Args:
        scenario: what to fly.
        rocket: an already compiled model for this scenario (built when omitted).
        on_sample: optional ``f(k, t_s)`` called by the loop after each control period, outside
            the physics; used by sinks that follow a run as it grows (e.g. a real-time pacer).
    """

    def __init__(
        self,
        scenario: Scenario,
        *,
        rocket: RocketModel | None = None,
        on_sample: Callable[[int, float], None] | None = None,
    ) -> None:
        self.scenario = scenario
        self.rocket = rocket if rocket is not None else build(scenario)
        self.model = self.rocket.model
        self.data = mujoco.MjData(self.model)
        #: the flight software: sensor, attitude law, actuator and throttle law (mpbft_mj.gnc)
        self.computer = FlightComputer(scenario)
        sim = scenario.sim
        self.wind = Wind(scenario.wind, reference_area_m2=scenario.vehicle.reference_area_m2,
                         dt_s=sim.physics_dt_s, n_steps=sim.n_samples * sim.substeps) if scenario.wind.enabled else None
        self._air = [0.0, 0.0]  # the air's velocity (w_x, w_z) over the current physics step, m/s
        self._rho = atmosphere.density_lookup(offset_m=scenario.site.elevation_m)  # kg/m^3 at a CoM height
        self.recorder = _Recorder()
        self.on_sample = on_sample
        self._due_flag = [False]  # a list cell: the cheapest flag a closure can read
        self._step_start = [0.0]  # start time of the current physics step (for held disturbances)
        self._k = 0

    # -- state -----------------------------------------------------------------------------

    def _initialise(self) -> None:
        r, s, d = self.rocket, self.scenario, self.data
        mujoco.mj_resetData(self.model, d)
        d.qpos[r.altitude_qpos] = s.initial.altitude_m
        d.qvel[r.altitude_dof] = s.initial.vertical_speed_m_s
        d.qpos[r.pitch_qpos] = math.radians(s.initial.pitch_deg)
        d.qvel[r.pitch_dof] = math.radians(s.initial.pitch_rate_deg_s)
        d.ctrl[r.thrust_actuator] = s.vehicle.thrust_n
        self.computer.reset()
        if self.wind is not None:
            self.wind.reset()
        self._air[0] = self._air[1] = 0.0
        self.model.body_quat[self.rocket.nozzle_body_id] = nozzle_quat_wxyz(0.0)
        self.recorder = _Recorder()
        self._k = 0
        self.events: dict = {}
        self._thrust = [s.vehicle.thrust_n]  # thrust decided at the last sample, N
        self._mass = [s.vehicle.mass_kg]  # mass now, kg
        self._engine_off = [False]

    # -- callbacks ---------------------------------------------------------------------------

    def _make_passive(self) -> Callable[[mujoco.MjModel, mujoco.MjData], None]:
        s, r = self.scenario, self.rocket
        model, d = self.model, self.data
        qpos, qvel, qfrc = d.qpos, d.qvel, d.qfrc_passive
        ip, iv, iz, izv = r.pitch_qpos, r.pitch_dof, r.altitude_qpos, r.altitude_dof
        arm = s.vehicle.moment_arm_m
        thrust_now = self._thrust
        damping = s.vehicle.pitch_damping_n_m_s_rad
        linear = s.sim.linearized
        sin = math.sin
        drag_on = s.sim.drag
        half_cd_a = 0.5 * s.vehicle.drag_coefficient * s.vehicle.reference_area_m2
        rho = self._rho
        # Disturbance torque. Steps and pulses are held over each physics step at their value at the
        # step's start (RK4's last stage sits at t+h: a jump there belongs to the next step); ramps,
        # continuous, are evaluated at the stage time. 1e-9 s puts an onset on the grid at its step.
        disturbances = tuple(s.disturbances)
        jumps = tuple(dist for dist in disturbances if dist.kind != "ramp")
        ramps = tuple(dist for dist in disturbances if dist.kind == "ramp")
        step_start = self._step_start
        wind, air = self.wind, self._air
        aero = wind.pitch_moment_n_m if wind is not None else None

        def m_dist(t_stage: float) -> float:
            t0 = step_start[0] + 1e-9
            return sum(dist.torque_n_m(t0) for dist in jumps) + sum(dist.torque_n_m(t_stage) for dist in ramps)

        def passive(m: mujoco.MjModel, _d: mujoco.MjData) -> None:
            if m is not model:
                return
            # .item() returns Python floats: scalar arithmetic on them is several times cheaper
            # than on numpy scalars, and this runs at every RK4 stage.
            th = qpos.item(ip)
            # Eq. 3-5: restoring moment -T l sin(theta) (T the actual thrust) and damping -C_q q.
            qfrc[iv] = qfrc.item(iv) - thrust_now[0] * arm * (th if linear else sin(th)) - damping * qvel.item(iv)
            if disturbances:
                qfrc[iv] = qfrc.item(iv) + m_dist(_d.time)
            if aero is not None:  # the wind's normal force at the centre of pressure
                qfrc[iv] = qfrc.item(iv) + aero(th, qvel.item(izv), air[0], air[1], rho(qpos.item(iz)))
            if drag_on:
                # Eq. 2, drag opposing the vertical velocity through the air: -1/2 rho V|V| C_D A.
                v = qvel.item(izv) - air[1]
                qfrc[izv] = qfrc.item(izv) - half_cd_a * rho(qpos.item(iz)) * v * abs(v)

        return passive

    def _make_control(self) -> Callable[[mujoco.MjModel, mujoco.MjData], None]:
        """The control callback: on the first call of each control period, sample the plant into
        the flight computer's :class:`~mpbft_mj.gnc.Measurement`, take its command, apply it and
        record the row; every other call holds the command (sample-and-hold)."""
        s, r = self.scenario, self.rocket
        model, d = self.model, self.data
        qpos, qvel, ctrl, xquat = d.qpos, d.qvel, d.ctrl, d.xquat
        ip, iv, iz, izv = r.pitch_qpos, r.pitch_dof, r.altitude_qpos, r.altitude_dof
        itvc, ithr, ibody = r.tvc_actuator, r.thrust_actuator, r.body_id
        period = s.sim.control_period_s
        k_delta = s.vehicle.control_effectiveness_n_m_rad
        thrust_nominal = s.vehicle.thrust_n
        foot = r.foot_depth_m
        thrust_cell, mass_cell, off = self._thrust, self._mass, self._engine_off
        propellant_floor = s.vehicle.mass_kg - s.engine.propellant_kg
        q_max = math.radians(s.sim.max_pitch_rate_deg_s)
        half_pi = 0.5 * math.pi
        computer = self.computer
        m = Measurement()
        c = self.recorder.cols
        t_col, th_col, ref_col, q_col = c["t_s"], c["theta_rad"], c["theta_ref_rad"], c["q_rad_s"]
        u_col, m_col, h_col, v_col = c["u_rad"], c["moment_n_m"], c["altitude_m"], c["vz_m_s"]
        p_col, i_col, d_col, f_col = c["p_term_rad"], c["i_term_rad"], c["d_term_rad"], c["thrust_n"]
        mass_col, delta_col, meas_col = c["mass_kg"], c["delta_rad"], c["theta_meas_rad"]
        noz_col, wx_col, wz_col, aero_col = c["nozzle_rad"], c["wind_x_m_s"], c["wind_z_m_s"], c["aero_moment_n_m"]
        body_quat, inozzle = model.body_quat, r.nozzle_body_id
        limit = math.radians(s.controller.gimbal_limit_deg)
        nozzle_now = [0.0]
        wind, air = self.wind, self._air
        rho = self._rho
        quat = self.recorder.quat

        due = self._due_flag

        def control(mdl: mujoco.MjModel, _d: mujoco.MjData) -> None:
            if mdl is not model or not due[0]:
                return
            due[0] = False
            k = self._k
            t = k * period
            th = qpos.item(ip)
            q = qvel.item(iv)
            if not (-half_pi < th < half_pi and -q_max < q < q_max):
                raise SimulationDiverged(
                    f"pitch {math.degrees(th):.6g} deg, rate {math.degrees(q):.6g} deg/s at t={t:.4f} s: "
                    "the vehicle left the (-90, 90) deg envelope or the state diverged"
                )
            mass = mass_cell[0]
            z, vz = qpos.item(iz), qvel.item(izv)
            m.t_s, m.theta_rad, m.q_rad_s, m.mass_kg = t, th, q, mass
            m.position_m, m.velocity_m_s, m.height_feet_m = (0.0, 0.0, z), (0.0, 0.0, vz), z - foot
            m.engine_available = not (off[0] or mass <= propellant_floor + 1e-9)
            cmd = computer.step(k, m)
            delta, thrust = cmd.gimbal_pitch_rad, cmd.thrust_n
            thrust_cell[0] = thrust
            # the gimbal moment scales with the thrust it deflects: k_delta at the nominal thrust
            ctrl[itvc] = delta * (thrust / thrust_nominal)
            ctrl[ithr] = thrust
            # the hinged nozzle follows the delivered angle (as far as it can turn)
            nozzle = delta if -limit <= delta <= limit else (limit if delta > 0 else -limit)
            if nozzle != nozzle_now[0]:
                nozzle_now[0] = nozzle
                body_quat[inozzle] = nozzle_quat_wxyz(nozzle)
            t_col.append(t)
            th_col.append(th)
            ref_col.append(cmd.theta_ref_rad)
            q_col.append(q)
            u_col.append(cmd.u_rad)
            m_col.append(k_delta * delta * (thrust / thrust_nominal))
            h_col.append(z)
            v_col.append(vz)
            p_col.append(cmd.p_term_rad)
            i_col.append(cmd.i_term_rad)
            d_col.append(cmd.d_term_rad)
            f_col.append(thrust)
            mass_col.append(mass)
            delta_col.append(delta)
            meas_col.append(cmd.theta_meas_rad)
            noz_col.append(nozzle)
            wx_col.append(air[0])
            wz_col.append(air[1])
            aero_col.append(0.0 if wind is None else wind.pitch_moment_n_m(th, vz, air[0], air[1], rho(z)))
            quat.append(xquat[ibody].tolist())

        return control

    def snapshot(self, start: int = 0) -> Trace:
        """Rows ``start:`` recorded so far, for sinks that follow a run as it grows."""
        return self.recorder.trace(self.scenario, complete=False, stop_reason="running", start=start)

    # -- the loop ----------------------------------------------------------------------------

    def run(self) -> Trace:
        """Fly the whole scenario and return its trace.

        Raises:
            SimulationDiverged: on a non-finite or runaway state or a MuJoCo warning; the
                exception's ``trace`` attribute holds the samples recorded up to then.
            KeyboardInterrupt: passed through, with ``trace`` attached likewise.
        """
        self._initialise()
        passive = self._make_passive()
        control = self._make_control()
        model, d = self.model, self.data
        sim = self.scenario.sim
        n, sub, period, h = sim.n_samples, sim.substeps, sim.control_period_s, sim.physics_dt_s
        step, forward = mujoco.mj_step, mujoco.mj_forward
        on_sample = self.on_sample
        due = self._due_flag
        wind, air = self.wind, self._air
        step_start, track_step = self._step_start, bool(self.scenario.disturbances) or wind is not None
        # Contact detection costs about a third of a plain RK4 step; it is switched on only once
        # the vehicle's bounding sphere can reach the ground within the next control period.
        qpos, qvel = d.qpos, d.qvel
        iz, izv, reach = self.rocket.altitude_qpos, self.rocket.altitude_dof, self.rocket.bounding_radius_m
        no_contact = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        flags0 = model.opt.disableflags

        def near_ground() -> bool:
            return qpos.item(iz) - reach < 1.0 + 4.0 * period * abs(qvel.item(izv))

        contact_off = not flags0 & no_contact and not near_ground()
        # Mass depletion (Eq. 1's instantaneous mass): over each control period the body carries its
        # mid-period mass, from the thrust last decided (exact for a constant thrust, second order
        # otherwise); the pitch inertia scales with the mass.
        sc = self.scenario
        body = self.rocket.body_id
        mass0, inertia0 = float(model.body_mass[body]), model.body_inertia[body].copy()
        # MuJoCo keeps the diagonal mass of a "simple" body (joints through its CoM) in dof_M0,
        # computed when compiling: a changing mass must update it too, or qM stays the old one.
        dofs = [self.rocket.altitude_dof, self.rocket.pitch_dof]
        m0_diag = model.dof_M0[dofs].copy()
        isp_g0 = sc.engine.isp_s * STANDARD_GRAVITY_M_S2
        floor = sc.vehicle.mass_kg - sc.engine.propellant_kg
        thrust_cell, mass_cell = self._thrust, self._mass
        landing = sc.mode == "landing"
        full_state = mujoco.mjtState.mjSTATE_INTEGRATION
        before = np.empty(mujoco.mj_stateSize(model, full_state))  # the state at the start of a watched step
        stop_k: int | None = None
        events = self.events
        wall0 = time.perf_counter()
        warned = MujocoWarnings()
        try:
            # inside the try: whatever interrupts from here on, the finally puts everything back
            mujoco.set_mjcb_passive(passive)
            mujoco.set_mjcb_control(control)
            warned.install()
            if contact_off:
                model.opt.disableflags = flags0 | no_contact
            for k in range(n):
                self._k = k
                due[0] = True
                if k == n - 1 or (stop_k is not None and k >= stop_k):
                    forward(model, d)  # evaluates the controller at the final state, records it
                    break
                if isp_g0 > 0.0:
                    m_mid = max(mass_cell[0] - 0.5 * period * thrust_cell[0] / isp_g0, floor)
                    model.body_mass[body] = m_mid
                    model.body_inertia[body] = inertia0 * (m_mid / mass0)
                    model.dof_M0[dofs] = m0_diag * (m_mid / mass0)
                watch = landing and not contact_off and "touchdown" not in events
                if track_step or watch:
                    for j in range(sub):
                        t_step = step_start[0] = (k * sub + j) * h
                        if wind is not None:  # the air over this step, from the state at its start
                            air[0], air[1] = wind.sample(t_step, qpos.item(iz), qvel.item(izv))
                        if watch:
                            mujoco.mj_getState(model, d, before, full_state)
                        step(model, d)
                        if watch and self._contact_gap_m(d.qpos) <= 0.0:
                            self._first_contact(before, k, stop_k)
                            watch = False
                else:
                    for _ in range(sub):
                        step(model, d)
                expected = (k + 1) * period
                if abs(d.time - expected) > 0.25 * h:
                    raise SimulationDiverged(_warning_text(d, expected, warned.first))
                if warned.first is not None:  # checked every control period, as dm_control does
                    raise SimulationDiverged(warned.message(k * period))
                if isp_g0 > 0.0 and mass_cell[0] > floor:
                    mass_cell[0] = max(mass_cell[0] - period * thrust_cell[0] / isp_g0, floor)
                    if mass_cell[0] <= floor:
                        events["propellant_exhausted_s"] = expected
                if contact_off and near_ground():
                    model.opt.disableflags = flags0
                    contact_off = False
                if landing and not contact_off:
                    stop_k = self._after_touchdown(k, expected, stop_k)
                if on_sample is not None:
                    on_sample(k, expected)
            if warned.first is not None:  # a warning in the final evaluation
                raise SimulationDiverged(warned.message((n - 1) * period))
        except BaseException as exc:
            reason = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
            trace = self.recorder.trace(self.scenario, complete=False, stop_reason=reason)
            trace.wall_time_s = time.perf_counter() - wall0
            trace.events = dict(self.events)
            exc.trace = trace  # type: ignore[attr-defined]
            raise
        finally:
            warned.remove()
            mujoco.set_mjcb_control(None)
            mujoco.set_mjcb_passive(None)
            model.opt.disableflags = flags0
            model.body_mass[body] = mass0
            model.body_inertia[body] = inertia0
            model.dof_M0[dofs] = m0_diag
            model.body_quat[self.rocket.nozzle_body_id] = nozzle_quat_wxyz(0.0)
        trace = self.recorder.trace(self.scenario, complete=True, stop_reason=None)
        trace.wall_time_s = time.perf_counter() - wall0
        trace.events = dict(self.events)
        return trace

    # -- touchdown ---------------------------------------------------------------------------

    def _contact_pairs(self) -> tuple[mujoco.MjData, tuple[tuple[int, int], ...]]:
        """A scratch MjData for kinematics, and the (ground geom, vehicle geom) pairs that can collide."""
        if not hasattr(self, "_scratch"):
            m = self.model
            mine = [g for g in self.rocket.geom_ids if m.geom_contype[g] or m.geom_conaffinity[g]]
            ground = [g for g in range(m.ngeom) if m.geom_bodyid[g] == 0 and (m.geom_contype[g] or m.geom_conaffinity[g])]
            pairs = tuple((a, b) for a in ground for b in mine
                          if (m.geom_contype[a] & m.geom_conaffinity[b]) or (m.geom_contype[b] & m.geom_conaffinity[a]))
            self._scratch = mujoco.MjData(m)
            self._pairs = pairs
        return self._scratch, self._pairs

    def _contact_gap_m(self, qpos: np.ndarray) -> float:
        """The smallest signed distance between the vehicle's contact geoms and the ground at the
        configuration ``qpos``, m (negative: they overlap). Kinematics only, on a scratch MjData."""
        scratch, pairs = self._contact_pairs()
        scratch.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, scratch)
        return min((mujoco.mj_geomDistance(self.model, scratch, a, b, 10.0, None) for a, b in pairs), default=10.0)

    def _first_contact(self, before: np.ndarray, k: int, stop_k: int | None) -> None:
        """Record the state at the moment of first contact, within the physics step that just ended.

        The step that crossed the ground may already carry contact forces (RK4's later stages see
        the feet below the ground), so the state after it is not the impact state. The step is flown
        again from its start with contact disabled, which gives the free-flight end state; the
        motion over the step is the cubic Hermite interpolant of the two ends (positions and
        velocities: fourth-order accurate in the step), and the contact instant is the root of the
        ground gap along it (bisection to 1e-12 of a step). Then the real state is put back, so the
        flight itself is unchanged.
        """
        m, d, r, s = self.model, self.data, self.rocket, self.scenario
        kind = mujoco.mjtState.mjSTATE_INTEGRATION
        after = np.empty_like(before)
        mujoco.mj_getState(m, d, after, kind)
        mujoco.mj_setState(m, d, before, kind)
        q0, v0, t0 = d.qpos.copy(), d.qvel.copy(), float(d.time)
        flags = m.opt.disableflags
        m.opt.disableflags = flags | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        try:
            mujoco.mj_step(m, d)
        finally:
            m.opt.disableflags = flags
        q1, v1, h = d.qpos.copy(), d.qvel.copy(), float(d.time) - t0
        mujoco.mj_setState(m, d, after, kind)

        def pos(x: float) -> np.ndarray:
            h00, h10, h01, h11 = 2 * x**3 - 3 * x**2 + 1, x**3 - 2 * x**2 + x, -2 * x**3 + 3 * x**2, x**3 - x**2
            return h00 * q0 + h10 * h * v0 + h01 * q1 + h11 * h * v1

        def vel(x: float) -> np.ndarray:
            d00, d10, d01, d11 = 6 * x**2 - 6 * x, 3 * x**2 - 4 * x + 1, -6 * x**2 + 6 * x, 3 * x**2 - 2 * x
            return (d00 * q0 + d01 * q1) / h + d10 * v0 + d11 * v1

        lo, hi = 0.0, 1.0
        if self._contact_gap_m(q0) <= 0.0:  # already touching at the start of the step
            hi = 0.0
        else:
            while hi - lo > 1e-12:
                mid = 0.5 * (lo + hi)
                if self._contact_gap_m(pos(mid)) > 0.0:
                    lo = mid
                else:
                    hi = mid
        qc, vc = pos(hi), vel(hi)
        t_c = t0 + hi * h
        theta, q = float(qc[r.pitch_qpos]), float(vc[r.pitch_dof])
        isp_g0 = s.engine.isp_s * STANDARD_GRAVITY_M_S2
        burnt = (t_c - k * s.sim.control_period_s) * self._thrust[0] / isp_g0 if isp_g0 > 0 else 0.0
        mass = max(self._mass[0] - burnt, s.vehicle.mass_kg - s.engine.propellant_kg)  # at the contact instant
        self.events["touchdown"] = {
            "time_s": t_c,
            "vertical_speed_m_s": float(vc[r.altitude_dof]),
            # planar model: the CoM does not move sideways; the feet do, by q times their lever arm
            "lateral_speed_m_s": abs(q) * r.foot_depth_m,
            "tilt_deg": math.degrees(theta),
            "tilt_rate_deg_s": math.degrees(q),
            "mass_kg": mass,
            "propellant_used_kg": s.vehicle.mass_kg - mass,
        }

    def _after_touchdown(self, k: int, t_s: float, stop_k: int | None) -> int | None:
        """Landing, after each control period: once the first contact is recorded, cut the engine
        and end the run ``settle_s`` later, or at once if the vehicle tips over. Returns the sample
        to stop at."""
        s, td = self.scenario, self.scenario.touchdown
        if "touchdown" not in self.events:
            return stop_k
        if stop_k is None:
            if s.engine.cutoff_at_touchdown and "engine_cutoff_s" not in self.events:
                self._engine_off[0] = True
                self.events["engine_cutoff_s"] = t_s
            return k + 1 + int(round(td.settle_s / s.sim.control_period_s))
        theta = self.data.qpos.item(self.rocket.pitch_qpos)
        if abs(math.degrees(theta)) > td.tip_over_deg and "tipped_over_s" not in self.events:
            self.events["tipped_over_s"] = t_s
            self.events["end"] = "tipped over"
            return k + 1
        return stop_k


_WARNINGS = tuple(
    (name, int(value)) for name, value in mujoco.mjtWarning.__members__.items() if name != "mjNWARNING"
)


class MujocoWarnings:
    """Catches MuJoCo's warnings while a flight runs (``mju_user_warning``, process-global like the
    callbacks: installed by the run loop, always removed in its ``finally``). MuJoCo then neither
    prints them nor writes ``MUJOCO_LOG.TXT``; the loop checks ``first`` after every control period
    and stops the flight at the first one (a bad control is zeroed by MuJoCo, a diverged state reset:
    neither may go on silently)."""

    def __init__(self) -> None:
        self.first: str | None = None
        self.count = 0
        self._previous = None

    def _catch(self, text: str) -> None:  # called from C: must not raise
        self.count += 1
        if self.first is None:
            self.first = " ".join(str(text).split())  # one line

    def install(self) -> None:
        self._previous = mujoco.get_mju_user_warning()
        mujoco.set_mju_user_warning(self._catch)

    def remove(self) -> None:
        mujoco.set_mju_user_warning(self._previous)

    def message(self, t_s: float) -> str:
        more = f" ({self.count - 1} more after it)" if self.count > 1 else ""
        return f"MuJoCo warned in the control period from t={t_s:.4f} s: {self.first}{more}; the flight stopped there"


def _active_warnings(d: mujoco.MjData) -> list[str]:
    return [f"{name} ({d.warning[i].number} times)" for name, i in _WARNINGS if d.warning[i].number > 0]


def _warning_text(d: mujoco.MjData, expected_time_s: float, first: str | None = None) -> str:
    what = ", ".join(_active_warnings(d)) or "none recorded"
    return (
        f"MuJoCo reset the simulation near t={expected_time_s:.4f} s (time now {d.time:.4f} s): "
        f"the state diverged; MuJoCo warnings: {what}" + (f" (first: {first})" if first else "")
    )


def fly(scenario: Scenario, *, rocket: RocketModel | None = None) -> Trace:
    """Fly ``scenario`` once and return the :class:`Trace` (see :class:`Flight`)."""
    return Flight(scenario, rocket=rocket).run()


def linearize_mujoco(scenario: Scenario, *, eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time ``A`` (2x2) and ``B`` (2x1) of the MuJoCo pitch dynamics about
    ``theta = q = delta = 0``, by central differences of ``qacc`` from ``mj_forward`` with the
    package's passive forces installed. Independent of :mod:`mpbft_mj.linear`, so the two can be
    compared.
    """
    flight = Flight(scenario)
    m, d, r = flight.model, flight.data, flight.rocket
    flight._initialise()
    passive = flight._make_passive()

    def pitch_accel(theta: float, q: float, delta: float) -> float:
        d.qpos[r.pitch_qpos] = theta
        d.qvel[r.pitch_dof] = q
        d.ctrl[r.tvc_actuator] = delta
        mujoco.mj_forward(m, d)
        return float(d.qacc[r.pitch_dof])

    mujoco.set_mjcb_passive(passive)
    try:
        cols = []
        for i in range(3):
            plus, minus = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
            plus[i], minus[i] = eps, -eps
            cols.append((pitch_accel(*plus) - pitch_accel(*minus)) / (2 * eps))
    finally:
        mujoco.set_mjcb_passive(None)
    a = np.array([[0.0, 1.0], [cols[0], cols[1]]])
    b = np.array([[0.0], [cols[2]]])
    return a, b
