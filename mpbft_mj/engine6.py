"""The engine's laws for the 6-DOF vehicle (``[simulation] dof = 6``, :mod:`mpbft_mj.model6`).

The loop is :class:`mpbft_mj.engine.Engine`'s, unchanged: the clock, the control sample before
each period's first ``mj_step``, the passive forces at every stage, the per-vehicle stops,
MuJoCo's warnings. What differs is the plant's side of the seam, here: reading the free body's
state into the flight computer's :class:`~mpbft_mj.gnc.Measurement` (attitude quaternion, body
rates, position and velocity as 3-vectors), applying its :class:`~mpbft_mj.gnc.Command` (gimbal
pitch and yaw, roll torque, thrust) to the chosen gimbal model, and the passive forces over lanes:

* the thrust, along the nozzle (the thrust-force gimbal) or the body axis (ideal torque) at the
  gimbal point, from MuJoCo's frames of the body and the nozzle (:func:`mpbft_mj.model6.thrust_forces`:
  the force the MJCF's thrust motor gives, without the motor's site transmission, whose cost grows
  with the number of vehicles in the model);
* the paper's thrust moment (Eq. 4) for the ideal-torque gimbal, in three dimensions:
  ``T l (z_b x z_w)`` (body axis crossed with the vertical, so ``-T l sin(theta)`` about the pitch
  axis in the pitch plane). The physical thrust-force gimbal has none: its thrust acts along the
  nozzle at the gimbal point and MuJoCo's geometry gives every moment it makes;
* the paper's damping ``-C_q`` on the pitch and yaw rates (none in roll);
* the disturbance torques about the pitch axis;
* the axial drag along the long axis, ``-1/2 rho v_a |v_a| C_D A`` with ``v_a`` the velocity
  through the air along the body's z (Eq. 2's drag, which the planar model applies vertically), at
  the centre of mass;
* with ``[wind]``: the air's velocity in three dimensions (:meth:`mpbft_mj.wind.Wind.sample3`:
  the steady wind towards ``direction_deg``, the gust, Dryden ``u``, ``v``, ``w``) and the normal
  force of the crossflow (:func:`mpbft_mj.wind.normal_force_body_n`, angle of attack and sideslip
  together) at the centre of pressure, as a force and its moment (by default what the wind
  changes, ``N(v - w) - N(v)``, as the planar model's moment).

What the 6-DOF vehicle flies so far: attitude steps and profiles on any axis (``[command] axis``) and
landings on a pad (the ground and the legs' feet in the model, the throttle law and the burning
engine, touchdown scored where the feet come down), with the built-in three-axis PID (the
quaternion attitude error, :func:`mpbft_mj.gnc.attitude_deviation_rad`), the actuator model on
both gimbal axes and the sensor model on all three, in still air or wind; launches too. Other laws
are refused with a one-line error naming what is not flown yet, never flown silently without it.

The crossflow's normal force and the axial drag act at the vehicle's centre of mass (the body's
frame origin with the ideal torque; with the physical gimbal the body is the vehicle less its
nozzle, so its origin is the body's own centre of mass, a little above, and the moment of the
offset is added), the part of the normal force the wind changes at the centre of pressure.
"""

from __future__ import annotations

import functools
import math
import struct
from typing import Any, Callable, Sequence

import mujoco
import numpy as np

from .engine import PARK_ALTITUDE_M, Engine, Flight, ROW
from .errors import ConfigError
from .gnc import Measurement
from .lanes import lane
from .model6 import Legs6, Rocket6Model, Vehicle6, build_many6, thrust_forces
from .params import Scenario
from .wind import normal_force_of_body_velocity, to_body
from .trace import CHANNELS, NAMES

_INTEGRATOR_NAMES = {"RK4": "rk4", "Euler": "euler", "implicitfast": "implicitfast"}


def unsupported(scenario: Scenario) -> list[str]:
    """What ``scenario`` asks of the 6-DOF vehicle that it does not fly yet (empty: it flies)."""
    s = scenario
    out = []
    if s.mode not in ("pitch-step", "landing", "launch"):
        out.append(f"mode = {s.mode!r}")
    if s.sim.linearized:
        out.append("simulation.linearized = true")
    if s.sim.integrator not in _INTEGRATOR_NAMES:
        out.append(f"simulation.integrator = {s.sim.integrator!r} (RK4, Euler or implicitfast)")
    return out


def check_flyable(scenarios: Sequence[Scenario]) -> None:
    for i, s in enumerate(scenarios):
        missing = unsupported(s)
        if missing:
            which = "" if len(scenarios) == 1 else f" (vehicle {i})"
            raise ConfigError(f"simulation.dof = 6{which}: not flown by the 6-DOF vehicle yet: {'; '.join(missing)}")


class _Handle:
    """A 6-DOF vehicle's indices under the names the shared loop reads (altitude, the pitch
    axis' degree of freedom, the body), beside the model's own (:class:`Rocket6Model`)."""

    def __init__(self, r: Rocket6Model, scenario: Scenario) -> None:
        self.six = r
        self.model = r.model
        self.body_id = r.body_id
        self.altitude_qpos = r.qpos_adr + 2
        self.altitude_dof = r.dof_adr + 2
        self.pitch_dof = r.dof_adr + 4  # the body-y rate (pitch is about -y)
        g = scenario.geometry
        z_gimbal = r.gimbal_pos_m[2]
        #: the vehicle's centre of mass below the body's frame origin (0 with the ideal torque; the
        #: physical gimbal's body is the vehicle less its nozzle, its origin the body's own CoM), m
        self.com_below_origin_m = -z_gimbal - scenario.vehicle.moment_arm_m
        # the feet's centre on the axis, in the body's frame, and the depth of their lowest point
        legs = g.leg_count > 0
        self.feet_z_m = z_gimbal - g.nozzle_length_m - (g.foot_clearance_m if legs else 0.0)
        self.foot_depth_m = -self.feet_z_m + (Legs6.foot_radius_m if legs else 0.0)
        self.geom_ids = r.geom_ids
        # the vehicle's reach from its frame's origin (nose tip, nozzle exit or a foot), m
        top = g.body_length_m - scenario.vehicle.moment_arm_m + g.nose_length_m + abs(z_gimbal + scenario.vehicle.moment_arm_m)
        feet = math.hypot(g.leg_span_m, self.foot_depth_m) if g.leg_count else self.foot_depth_m
        self.bounding_radius_m = max(top, feet, -z_gimbal + g.nozzle_length_m) + scenario.vehicle.radius_m
        self.gimbal_offset_m = scenario.vehicle.moment_arm_m


class Engine6(Engine):
    """:class:`~mpbft_mj.engine.Engine` flying 6-DOF vehicles (see the module)."""

    def _build(self, scenarios: list[Scenario], rockets: Any, contact: bool | None = None) -> tuple[list, bool]:
        """The 6-DOF vehicles, with the ground and their feet for landings (``contact``: always, or
        never; by default for any landing), else without (a pitch step is flown clear of the
        ground; should a vehicle come within reach of it, the flight is flown again with them)."""
        # ``rockets`` may be the planar model a caller compiled to draw the vehicle: not flown here
        if any(s.sim.dof != 6 for s in scenarios):  # (the batch key keeps dof shared; a direct caller may not)
            raise ConfigError("vehicles flown in one model must share simulation.dof")
        check_flyable(scenarios)
        if contact is None:
            contact = any(s.mode != "pitch-step" for s in scenarios)
        if contact:
            legless = [i for i, s in enumerate(scenarios) if s.geometry.leg_count < 3]
            if legless:
                raise ConfigError(f"geometry.leg_count = {scenarios[legless[0]].geometry.leg_count}: a 6-DOF vehicle "
                                  "that reaches the ground needs at least 3 legs to stand on")
        sim = scenarios[0].sim
        built = build_many6([Vehicle6.from_scenario(s) for s in scenarios], gimbal=sim.gimbal,
                            physics_dt_s=sim.physics_dt_s, integrator=_INTEGRATOR_NAMES[sim.integrator],
                            gravity_m_s2=sim.gravity_m_s2, thrust_motor=False,  # the thrust: _make_passive
                            legs=[Legs6.from_scenario(s) for s in scenarios] if contact else None)
        return [_Handle(r, s) for r, s in zip(built, scenarios)], contact

    def _mass_dofs(self, r: Any) -> tuple[int, ...]:
        return tuple(range(r.six.dof_adr, r.six.dof_adr + 6))  # the free joint's

    @functools.cached_property
    def _nozzle_mass(self) -> Any:
        """The physical gimbal's nozzle mass over lanes (0 with the ideal torque), kg."""
        return self._vehicle_lane(lambda s: s.vehicle.nozzle_mass_kg if s.sim.gimbal == "thrust-force" else 0.0)

    def _body_mass_kg(self, vehicle_mass_kg: Any) -> Any:
        # with the physical gimbal the nozzle is a body of its own, its mass fixed
        return vehicle_mass_kg - self._nozzle_mass

    def _tilt_deg(self, i: int) -> float:
        a = self.rockets[i].six.qpos_adr
        _, x, y, _ = self.data.qpos[a + 3:a + 7].tolist()
        return _tilt_deg(x, y)

    def _hermite(self, q0: np.ndarray, v0: np.ndarray, q1: np.ndarray, v1: np.ndarray,
                 h: float) -> tuple[Callable[[float], np.ndarray], Callable[[float], np.ndarray]]:
        """The step's Hermite interpolant in the tangent space at ``q0`` (the free joint's
        quaternion is not its velocity's integral coordinate by coordinate): the step's
        displacement ``D`` (``mj_differentiatePos``), the displacement at ``x`` interpolated as the
        planar positions are from 0 to ``D``, and the position there by ``mj_integratePos``."""
        m = self.model
        disp = np.empty(m.nv)
        mujoco.mj_differentiatePos(m, disp, 1.0, q0, q1)

        def pos(x: float) -> np.ndarray:
            h10, h01, h11 = x**3 - 2 * x**2 + x, -2 * x**3 + 3 * x**2, x**3 - x**2
            q = q0.copy()
            mujoco.mj_integratePos(m, q, h10 * h * v0 + h01 * disp + h11 * h * v1, 1.0)
            return q

        def vel(x: float) -> np.ndarray:
            d10, d01, d11 = 3 * x**2 - 4 * x + 1, -6 * x**2 + 6 * x, 3 * x**2 - 2 * x
            return d01 * disp / h + d10 * v0 + d11 * v1

        return pos, vel

    def _touchdown_state(self, i: int, qc: np.ndarray, vc: np.ndarray) -> dict[str, float]:
        """The 6-DOF touchdown: the feet's centre (on the axis, at the feet's height) moving at
        ``v + R (omega x r)``; the tilt of the long axis from the vertical and its rate (the
        transverse body rate); where the feet's centre is, and its distance from the pad."""
        h, s = self.rockets[i], self.scenarios[i]
        r = h.six
        a, b = r.qpos_adr, r.dof_adr
        w, x, y, z = (float(c) for c in qc[a + 3:a + 7])
        rot = np.array(_rotation(w, x, y, z)).reshape(3, 3)
        omega = np.asarray(vc[b + 3:b + 6], dtype=float)
        foot = np.array([0.0, 0.0, h.feet_z_m])
        v_feet = np.asarray(vc[b:b + 3], dtype=float) + rot @ np.cross(omega, foot)
        p_feet = np.asarray(qc[a:a + 3], dtype=float) + rot @ foot
        td = s.touchdown
        return {
            "vertical_speed_m_s": float(vc[b + 2]),
            "lateral_speed_m_s": float(math.hypot(v_feet[0], v_feet[1])),
            "tilt_deg": _tilt_deg(x, y),
            "tilt_rate_deg_s": math.degrees(math.hypot(omega[0], omega[1])),
            "position_error_m": float(math.hypot(p_feet[0] - td.pad_x_m, p_feet[1] - td.pad_y_m)),
            "x_m": float(p_feet[0]),
            "y_m": float(p_feet[1]),
        }

    def _initial_state(self) -> None:
        d = self.data
        for h, s in zip(self.rockets, self.scenarios):
            r = h.six
            a, v = r.qpos_adr, r.dof_adr
            # the vehicle's centre of mass at the initial altitude: the body's frame origin is c0 above
            # it along the long axis (c0 = 0 with the ideal torque)
            theta = math.radians(s.initial.pitch_deg)
            c0 = h.com_below_origin_m
            if c0:
                d.qpos[a] = -c0 * math.sin(theta)  # the long axis leans towards -x for a positive pitch
            d.qpos[a + 2] = s.initial.altitude_m + c0 * math.cos(theta)
            half = 0.5 * theta
            d.qpos[a + 3:a + 7] = [math.cos(half), 0.0, -math.sin(half), 0.0]  # about -y
            d.qvel[v + 2] = s.initial.vertical_speed_m_s
            d.qvel[v + 4] = -math.radians(s.initial.pitch_rate_deg_s)

    # -- the plant as lanes ------------------------------------------------------------------------

    def _lanes(self, base: Callable[[Rocket6Model], int], offset: int) -> Any:
        idx = [base(h.six) + offset for h in self.rockets]
        return idx[0] if self.n == 1 else np.array(idx)

    def _state(self) -> Callable[[], tuple]:
        """``state() -> (quat (w, x, y, z), body rates (x, y, z), position (3), velocity (3))``,
        each component a lane (copies)."""
        d = self.data
        qpos, qvel = d.qpos, d.qvel
        qi = [self._lanes(lambda r: r.qpos_adr, j) for j in range(7)]
        vi = [self._lanes(lambda r: r.dof_adr, j) for j in range(6)]
        if self.n == 1:
            a, b = qi[0], vi[0]

            def state() -> tuple:
                p = qpos[a:a + 7].tolist()  # Python floats, the same values as item() gives
                u = qvel[b:b + 6].tolist()
                return (p[3], p[4], p[5], p[6]), (u[3], u[4], u[5]), (p[0], p[1], p[2]), (u[0], u[1], u[2])
        else:
            q_all, v_all = np.stack(qi), np.stack(vi)  # (7, N) and (6, N): one gather each

            def state() -> tuple:
                p, u = qpos[q_all], qvel[v_all]
                return (p[3], p[4], p[5], p[6]), (u[3], u[4], u[5]), (p[0], p[1], p[2]), (u[0], u[1], u[2])
        return state

    def _accessors(self) -> tuple[Callable, ...]:
        state = self._state()
        xp = self.xp

        def read() -> tuple:
            (w, x, y, z), (_, wy, _), pos, vel = state()
            return _pitch(xp, w, x, y, z), -wy, pos[2], vel[2]

        d = self.data
        qpos, qvel = d.qpos, d.qvel
        if self.n > 1:  # the loop's look at the heights alone (each period): two gathers, no pitch
            iz, ivz = self._lanes(lambda r: r.qpos_adr, 2), self._lanes(lambda r: r.dof_adr, 2)

            def peek_many() -> tuple:
                return None, None, qpos[iz], qvel[ivz]

            return read, peek_many
        h = self.rockets[0].six
        iz, ivz = h.qpos_adr + 2, h.dof_adr + 2

        def peek() -> tuple:  # the loop's look at the height alone (each period): two reads
            return None, None, qpos.item(iz), qvel.item(ivz)

        return read, peek

    # -- the laws over lanes -----------------------------------------------------------------------

    def _make_passive(self) -> Callable[[int, int], None]:
        xp, v = self.xp, self._vehicle_lane
        address, data = self.model._address, self.data
        state = self._state()
        damping = v(lambda s: s.vehicle.pitch_damping_n_m_s_rad)
        sim = self.scenarios[0].sim
        ideal = sim.gimbal == "ideal-torque"
        drag_on = sim.drag
        half_cd_a = v(lambda s: 0.5 * s.vehicle.drag_coefficient * s.vehicle.reference_area_m2)
        rho = self._rho
        m_dist = self._disturbance_law()
        has_dist = m_dist is not None
        quat_due, take_quat = self._quat_due, self._quat_taker()
        ibody = self._index("body_id")
        qfrc = self.data.qfrc_passive
        fi = [self._lanes(lambda r: r.dof_adr, j) for j in range(6)]

        one = self.n == 1
        f_all = None if one else np.stack(fi[:5])  # (5, N)
        buf = None if one else np.empty(f_all.shape)  # the five forces' lanes, filled at each evaluation
        xmat = self.data.xmat
        inozzle = ibody if ideal else self._lanes(lambda r: r.nozzle_body_id, 0)
        z_gimbal = lane([h.six.gimbal_pos_m[2] for h in self.rockets])
        aero = self._normal_force()
        windy = bool(self.windy)
        zero = 0.0 * damping
        # the vehicle's centre of mass below the body's frame origin (0 with the ideal torque), m
        c0 = lane([h.com_below_origin_m for h in self.rockets])

        def frames() -> tuple:
            """The body's and the nozzle's rotation matrices (row-major, nine lanes each)."""
            if one:
                body = xmat[ibody].tolist()
                return body, (body if ideal else xmat[inozzle].tolist())
            body = xmat[ibody].T
            return body, (body if ideal else xmat[inozzle].T)

        def forces(t_stage: float) -> tuple:
            """``(force x, y, z, torque about +x, torque about +y)`` on the free joint: the force in
            the world frame, the torques in the body's."""
            (w, x, y, z), (wx, wy, _), pos, vel = state()
            body_r, nozzle_r = frames()
            # body-frame torques: about +x (yaw), +y (minus pitch); none about +z (roll)
            tx = -damping * wx
            ty = -damping * wy
            if ideal:  # Eq. 4 in 3-D: T l (z_b x z_w), z_w in body axes = the rotation's third row
                tl = self._thrust_arm
                tx = tx - tl * (2.0 * (y * z + w * x))
                ty = ty + tl * (2.0 * (x * z - w * y))
            if has_dist:  # about the pitch axis (-y)
                ty = ty - m_dist(t_stage)
            density = rho(pos[2])
            if windy:  # the velocity through the air, in body axes (and the vehicle's own, for the wind's part)
                rel = to_body(body_r, vel[0] - self._air_x, vel[1] - self._air_y, vel[2] - self._air_z)
                own = to_body(body_r, *vel)
            else:
                rel = own = to_body(body_r, *vel)
            (nx, ny), moment, cop = aero(rel, own, density)  # the crossflow's normal force (body x, y)
            # along the long axis: the axial drag, and with the ideal torque the thrust
            nz = -half_cd_a * density * rel[2] * xp.abs(rel[2]) if drag_on else zero
            if ideal:
                nz = nz + self._thrust
            else:  # the thrust along the nozzle, at the gimbal point
                (fx, fy, fz), (ux, uy) = thrust_forces(body_r, nozzle_r, self._thrust, z_gimbal)
                tx, ty = tx + ux, ty + uy
                # all of the normal force at the vehicle's centre of mass, c0 below the body's frame origin
                # (the physical gimbal's body is the vehicle less its nozzle): (0, 0, -c0) x (nx, ny, 0)
                tx, ty = tx + c0 * ny, ty - c0 * nx
            # the body-axis force in the world frame, R (nx, ny, nz)
            gx = body_r[0] * nx + body_r[1] * ny + body_r[2] * nz
            gy = body_r[3] * nx + body_r[4] * ny + body_r[5] * nz
            gz = body_r[6] * nx + body_r[7] * ny + body_r[8] * nz
            if not ideal:
                gx, gy, gz = gx + fx, gy + fy, gz + fz
            if windy:  # the part the wind changes, at the centre of pressure cop below the centre of mass
                mx, my = moment
                tx, ty = tx + cop * my, ty - cop * mx
            return (gx, gy, gz), tx, ty

        if one:
            return self._passive_one(forces)

        def passive(m: int, d: int) -> None:
            if m != address:
                return
            if quat_due[0] is not None:
                take_quat()
            force, tx, ty = forces(data.time)
            # one gather and one scatter (each vehicle's indices are its own)
            buf[0], buf[1], buf[2], buf[3], buf[4] = force[0], force[1], force[2], tx, ty
            qfrc[f_all] = qfrc[f_all] + buf

        return passive

    def _passive_one(self, forces: Callable[[float], tuple]) -> Callable[[int, int], None]:
        """One vehicle's passive forces: ``forces``' laws written out over Python floats in one
        function (the physics calls it at every RK4 stage, so each call and look-up shows), the
        same arithmetic in the same order, so the same bits. ``forces`` flies what this does not
        write out (a disturbance, wind)."""
        address, d, sc = self.model._address, self.data, self.scenarios[0]
        sim, veh = sc.sim, sc.vehicle
        ideal, drag_on = sim.gimbal == "ideal-torque", sim.drag
        if self._disturbance_law() is not None or self.windy:
            fused = None
        else:
            fused = True
        quat_due, take_quat = self._quat_due, self._quat_taker()
        h = self.rockets[0]
        ibody = h.body_id
        inozzle = ibody if ideal else h.six.nozzle_body_id
        a, first = h.six.qpos_adr, h.six.dof_adr
        qpos, qvel, qfrc, xmat = d.qpos, d.qvel, d.qfrc_passive, d.xmat
        damping = float(veh.pitch_damping_n_m_s_rad)
        half_cd_a = float(0.5 * veh.drag_coefficient * veh.reference_area_m2)
        half_s = float(0.5 * veh.reference_area_m2)
        slope, cross = float(sc.wind.normal_force_slope_per_rad), float(sc.wind.crossflow_drag_coefficient)
        z_g = float(h.six.gimbal_pos_m[2])
        c0 = float(h.com_below_origin_m)
        rho = self._rho
        sqrt = math.sqrt
        this = self
        # views of MuJoCo's arrays, made once (each is read or written at every RK4 stage)
        pos_v, vel_v, body_v = qpos[a:a + 7], qvel[first:first + 6], xmat[ibody]
        axis_v, frc_v = xmat[inozzle, 2::3], qfrc[first:first + 6]  # the nozzle's axis in the world
        # the six forces written in one call into MjData's own buffer (the bits of a numpy write)
        pack_forces, frc_bytes = struct.Struct("=6d").pack_into, memoryview(frc_v).cast("B")

        def passive(m: int, dd: int) -> None:
            if m != address:
                return
            if quat_due[0] is not None:
                take_quat()
            if fused is None:
                (gx, gy, gz), tx, ty = forces(d.time)
            else:
                _, _, pz, w, x, y, z = pos_v.tolist()
                vx, vy, vz, u3, u4, _ = vel_v.tolist()
                r0, r1, r2, r3, r4, r5, r6, r7, r8 = body_v.tolist()
                tx = -damping * u3
                ty = -damping * u4
                if ideal:
                    tl = this._thrust_arm
                    tx = tx - tl * (2.0 * (y * z + w * x))
                    ty = ty + tl * (2.0 * (x * z - w * y))
                density = rho(pz)
                bx = r0 * vx + r3 * vy + r6 * vz
                by = r1 * vx + r4 * vy + r7 * vz
                bz = r2 * vx + r5 * vy + r8 * vz
                if drag_on:  # the vehicle's own crossflow (still air) at the centre of mass, the axial drag
                    k = -half_s * density * (slope * abs(bz) + cross * sqrt(bx * bx + by * by))
                    nx, ny = k * bx, k * by
                    nz = -half_cd_a * density * bz * abs(bz)
                else:
                    nx = ny = nz = 0.0
                thrust = this._thrust
                if ideal:
                    nz = nz + thrust
                else:  # the thrust along the nozzle at the gimbal point; the normal force at the CoM
                    n2, n5, n8 = axis_v.tolist()
                    fx, fy, fz = thrust * n2, thrust * n5, thrust * n8
                    ax = r0 * fx + r3 * fy + r6 * fz
                    ay = r1 * fx + r4 * fy + r7 * fz
                    tx, ty = tx + -z_g * ay, ty + z_g * ax
                    tx, ty = tx + c0 * ny, ty - c0 * nx
                gx = r0 * nx + r1 * ny + r2 * nz
                gy = r3 * nx + r4 * ny + r5 * nz
                gz = r6 * nx + r7 * ny + r8 * nz
                if not ideal:
                    gx, gy, gz = gx + fx, gy + fy, gz + fz
            # added to what MuJoCo has there (0 here): the same sums as element by element
            f0, f1, f2, f3, f4, f5 = frc_v.tolist()
            pack_forces(frc_bytes, 0, f0 + gx, f1 + gy, f2 + gz, f3 + tx, f4 + ty, f5)

        return passive

    def _normal_force(self) -> Callable[..., Any]:
        """``aero(through the air, own velocity, rho) -> ((N_x, N_y), (M_x, M_y), cop)`` over
        lanes, both velocities in body axes: the normal force of the crossflow (body axes), applied
        as a force, and the part of it that acts at the centre of pressure ``cop`` below the centre
        of mass.

        The vehicle's own crossflow through still air, ``N(v)``, is drag on its sideways motion
        (with ``simulation.drag``, as the axial drag), but the paper's plant has no static
        aerodynamic moment: so it acts at the centre of mass, and of the wind only what it changes,
        ``N(v - w) - N(v)``, acts at the centre of pressure (the planar model's moment).
        ``still_air_moment = true`` puts all of ``N(v - w)`` at the centre of pressure. Wind enabled
        with no wind is the still-air flight."""
        xp, v = self.xp, self._vehicle_lane
        windy = v(lambda s: s.wind.enabled, bool)
        any_windy = bool(self.windy)
        drag = self.scenarios[0].sim.drag  # shared by a batch (the simulation options)
        half_s = v(lambda s: 0.5 * s.vehicle.reference_area_m2)
        slope = v(lambda s: s.wind.normal_force_slope_per_rad)
        cross = v(lambda s: s.wind.crossflow_drag_coefficient)
        cop = v(lambda s: s.wind.cop_offset_m)
        at_cop = v(lambda s: s.wind.enabled and s.wind.still_air_moment, bool)
        own_at_cg = xp.logical_not(at_cop)
        zero = 0.0 * half_s
        nothing = ((zero, zero), (zero, zero), cop)

        def aero(rel: tuple, own: tuple, rho: Any) -> tuple:
            if not any_windy:
                if not drag:
                    return nothing
                return normal_force_of_body_velocity(xp, *own, rho, half_s, slope, cross), (zero, zero), cop
            ox, oy = normal_force_of_body_velocity(xp, *own, rho, half_s, slope, cross)
            nx, ny = normal_force_of_body_velocity(xp, *rel, rho, half_s, slope, cross)
            wx, wy = xp.where(at_cop, nx, nx - ox), xp.where(at_cop, ny, ny - oy)  # at the centre of pressure
            mx, my = xp.where(windy, wx, 0.0), xp.where(windy, wy, 0.0)
            if drag:  # the vehicle's own crossflow at the centre of mass
                return (mx + xp.where(own_at_cg, ox, 0.0), my + xp.where(own_at_cg, oy, 0.0)), (mx, my), cop
            return (mx, my), (mx, my), cop

        return aero

    _AIR = ("_air_x", "_air_y", "_air_z")

    def _wind_values(self, t_s: float) -> tuple:
        """The windy vehicles' air velocity in three dimensions, each from its own height and
        velocity at the step's start."""
        d = self.data
        if len(self.windy) == 1:
            r = self.rockets[self.windy[0]].six
            u = d.qvel[r.dof_adr:r.dof_adr + 3].tolist()
            return self.wind.sample3(t_s, d.qpos.item(r.qpos_adr + 2), (u[0], u[1], u[2]))
        vx = [self.rockets[i].six.dof_adr for i in self.windy]
        return self.wind.sample3(t_s, d.qpos[self._windy_z], (d.qvel[vx], d.qvel[[j + 1 for j in vx]],
                                                              d.qvel[self._windy_vz]))

    def _make_control(self) -> Callable[[], None]:
        xp, n, v = self.xp, self.n, self._vehicle_lane
        d = self.data
        ctrl = d.ctrl
        state = self._state()
        sim = self.scenarios[0].sim
        period = sim.control_period_s
        ideal = sim.gimbal == "ideal-torque"
        k_delta = v(lambda s: s.vehicle.control_effectiveness_n_m_rad)
        arm = v(lambda s: s.vehicle.moment_arm_m)
        thrust_nominal = v(lambda s: s.vehicle.thrust_n)
        foot = lane([h.foot_depth_m for h in self.rockets])
        # the vehicle's centre of mass below the body's frame origin (the physical gimbal's), m
        c0 = lane([h.com_below_origin_m for h in self.rockets])
        offset = sim.gimbal == "thrust-force"
        q_max = v(lambda s: math.radians(s.sim.max_pitch_rate_deg_s))
        limit = v(lambda s: math.radians(s.controller.gimbal_limit_deg))
        roll_limit = v(lambda s: s.vehicle.roll_torque_limit_n_m)
        computer = self.computer
        meas = Measurement()
        cols = self.recorder.cols
        col = [(j, cols[name]) for j, name in enumerate(ROW6) if name in cols]
        table = self.recorder.table if self.recorder.channels == ROW6 else None  # the row is the table's
        rows = self.recorder.rows
        quat_due = self._quat_due
        roll_act = self._lanes(lambda r: r.roll_actuator, 0)
        g_pitch = self._lanes(lambda r: r.gimbal_actuators[0], 0)
        g_yaw = self._lanes(lambda r: r.gimbal_actuators[1], 0)
        g_qpos = self._lanes(lambda r: r.gimbal_qpos[0], 0) if not ideal else None
        l_g = None if ideal else lane([-h.six.gimbal_pos_m[2] for h in self.rockets])
        zero = 0.0 * limit
        aero = self._normal_force()
        rho = self._rho
        available = self._engine_available()

        def control() -> None:
            k = self._k
            t = k * period
            (w, x, y, z), (wx, wy, wz), pos, vel = state()
            th = _pitch(xp, w, x, y, z)
            q = -wy
            tilt_cos = 1.0 - 2.0 * (x * x + y * y)  # the body axis' vertical component
            rate = xp.sqrt(wx * wx + wy * wy + wz * wz)
            active = self._stop_outside(k, t, (tilt_cos > 0.0) & (rate < q_max), th, q)
            active = self._stop_on_ground(t, pos[2] - foot, vel[2], active)
            meas.t_s, meas.theta_rad, meas.q_rad_s, meas.mass_kg, meas.thrust_n = t, th, q, self._mass, self._thrust
            meas.quat_wxyz, meas.omega_body_rad_s = (w, x, y, z), (wx, wy, wz)
            if offset:  # the vehicle's centre of mass, c0 below the body's origin along the long axis
                com = (pos[0] - c0 * 2.0 * (x * z + w * y), pos[1] - c0 * 2.0 * (y * z - w * x), pos[2] - c0 * tilt_cos)
            else:
                com = pos
            meas.position_m, meas.velocity_m_s, meas.height_feet_m = com, vel, pos[2] - foot
            meas.engine_available = available(active)
            cmd = computer.step(k, meas)
            delta, delta_yaw, thrust = cmd.gimbal_pitch_rad, cmd.gimbal_yaw_rad, cmd.thrust_n
            roll = xp.minimum(xp.maximum(cmd.roll_torque_n_m, -roll_limit), roll_limit)
            if n > 1:  # a stopped vehicle is parked: no command, no thrust
                delta, delta_yaw, roll, thrust = (xp.where(active, c, 0.0) for c in (delta, delta_yaw, roll, thrust))
            self._thrust = thrust
            self._thrust_arm = thrust * arm
            scale = thrust / thrust_nominal
            if ideal:
                ctrl[g_pitch] = k_delta * delta * scale
                ctrl[g_yaw] = k_delta * delta_yaw * scale
                nozzle = xp.where(delta > limit, limit, xp.where(delta < -limit, -limit, delta))
                moment = k_delta * delta * scale
            else:  # the servos' targets (MuJoCo clamps them to the travel) and the thrust along the nozzle
                ctrl[g_pitch] = delta
                ctrl[g_yaw] = delta_yaw
                nozzle = d.qpos.item(g_qpos) if n == 1 else d.qpos[g_qpos]
                moment = thrust * l_g * xp.sin(nozzle)
            ctrl[roll_act] = roll
            # yaw and roll: the package's Euler angles (pitch first, then yaw, then roll)
            psi = xp.asin(xp.minimum(xp.maximum(2.0 * (w * x - y * z), -1.0), 1.0))
            phi = xp.atan2(2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z))
            aero_moment = zero
            if self.windy:  # the normal force's pitch moment (about -y) at the sample
                r = _rotation(w, x, y, z)
                air = to_body(r, vel[0] - self._air_x, vel[1] - self._air_y, vel[2] - self._air_z)
                _, (mx, _), cop = aero(air, to_body(r, *vel), rho(pos[2]))
                aero_moment = cop * mx
            row = (t, th, cmd.theta_ref_rad, q, cmd.u_rad, moment, com[2], vel[2], cmd.theta_meas_rad, delta, nozzle,
                   cmd.p_term_rad, cmd.i_term_rad, cmd.d_term_rad, thrust, self._mass, self._air_x + zero,
                   self._air_z + zero, aero_moment, cmd.link_round_trip_s, cmd.link_status,
                   psi, cmd.psi_ref_rad, phi, cmd.phi_ref_rad, wx, wz, cmd.u_yaw_rad, roll, com[0], com[1], vel[0],
                   vel[1], self._air_y + zero, delta_yaw)
            if table is not None:
                table[k] = row
            else:
                for j, c in col:
                    c[k] = row[j]
            quat_due[0] = k
            if n == 1:
                rows[0] = k + 1
            else:
                rows[active] = k + 1

        return control

    def _park_targets(self, rockets: list) -> tuple[tuple[np.ndarray, np.ndarray, Any], ...]:
        """The parked 6-DOF vehicles' targets (:meth:`Engine._hold_parked`): the body at the
        parking height, upright (the unit quaternion) and at rest, the nozzle's hinges centred
        and at rest, roll torque and gimbal commands off (their thrust is already 0)."""
        d, six = self.data, [h.six for h in rockets]
        return ((d.qpos, np.array([r.qpos_adr + 2 for r in six]), PARK_ALTITUDE_M),
                (d.qpos, np.array([[r.qpos_adr + 3 + j for j in range(4)] for r in six]), (1.0, 0.0, 0.0, 0.0)),
                (d.qpos, np.array([g for r in six for g in r.gimbal_qpos], dtype=int), 0.0),
                (d.qvel, np.array([r.dof_adr + j for r in six for j in range(6)] + [g for r in six for g in r.gimbal_dof]), 0.0),
                (d.ctrl, np.array([a for r in six for a in (r.roll_actuator, *r.gimbal_actuators)]), 0.0))


#: the row the 6-DOF control sample writes: the planar engine's, then the 6-DOF channels
ROW6 = ROW + tuple(c.name for c in CHANNELS if c.six_dof)
if ROW6[len(ROW):] != ("psi_rad", "psi_ref_rad", "phi_rad", "phi_ref_rad", "yaw_rate_rad_s", "roll_rate_rad_s",
                       "u_yaw_rad", "roll_torque_n_m", "x_m", "y_m", "vx_m_s", "vy_m_s", "wind_y_m_s", "delta_yaw_rad"):
    raise RuntimeError("mpbft_mj.trace's 6-DOF channels changed: update the 6-DOF engine's row")  # pragma: no cover
if ROW6 != NAMES:  # the 6-DOF channels come after every planar one in the table
    raise RuntimeError("mpbft_mj.trace.NAMES changed: update the 6-DOF engine's row")  # pragma: no cover


class Flight6(Flight, Engine6):
    """One 6-DOF flight (:class:`~mpbft_mj.engine.Flight` with the 6-DOF laws)."""


def _tilt_deg(x: float, y: float) -> float:
    """The long axis' tilt from the vertical of a unit quaternion ``(w, x, y, z)``, deg (its
    vertical component is ``1 - 2 (x^2 + y^2)``)."""
    return math.degrees(math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (x * x + y * y)))))


def _rotation(w: Any, x: Any, y: Any, z: Any) -> tuple:
    """The rotation matrix of a unit quaternion, row-major, nine lanes (MuJoCo's ``mju_quat2Mat``
    formula; for a record between steps, where MuJoCo's ``xmat`` is a stage's, not the state's)."""
    ww, xx, yy, zz = w * w, x * x, y * y, z * z
    return (ww + xx - yy - zz, 2.0 * (x * y - w * z), 2.0 * (x * z + w * y),
            2.0 * (x * y + w * z), ww - xx + yy - zz, 2.0 * (y * z - w * x),
            2.0 * (x * z - w * y), 2.0 * (y * z + w * x), ww - xx - yy + zz)


def _pitch(xp: Any, w: Any, x: Any, y: Any, z: Any) -> Any:
    """Pitch (about -y, the package's first Euler angle, :func:`mpbft_mj.model6.attitude_euler_rad`)
    of a quaternion over lanes: ``atan2(-R[0, 2], R[2, 2])``."""
    return xp.atan2(-2.0 * (x * z + w * y), 1.0 - 2.0 * (x * x + y * y))


#: the 6-DOF class for each engine class (:meth:`mpbft_mj.engine.Engine.__new__`)
SIX_DOF = {Engine: Engine6, Flight: Flight6}
