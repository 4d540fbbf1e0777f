"""The vehicle kinds on the Python side: what the compiled laws of :mod:`.planar` and :mod:`.six`
need built before a flight (the MuJoCo model of a batch, each vehicle's indices, feet and
parameters, its initial state) and what Python does with a vehicle's state (the contact masks,
the first contact's interpolation and record). :class:`~mpbft_mj.physics.batch.Batch` holds one
kind object; :class:`PlanarKind` and :class:`SixKind` have the same methods.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import mujoco
import numpy as np

from ..config import SIX_DOF_INTEGRATORS
from ..errors import ConfigError
from ..config.vehicle6 import Legs6
from . import callbacks, planar, six
from .plant import VP

# -- the planar kind, on the Python side ---------------------------------------------------------------

class PlanarKind:
    """The planar vehicles of a batch: their compiled model (the ground and the feet where a
    vehicle may reach the ground: a single flight, any landing or launch), indices and feet."""

    def __init__(self, scenarios) -> None:
        from .model import build_many

        self.scenarios = scenarios
        feet = len(scenarios) == 1 or any(s.mode != "pitch-step" for s in scenarios)
        self.rockets = build_many(scenarios, visual=len(scenarios) == 1, contact=feet)
        self.model = self.rockets[0].model
        m = self.model
        self.indices = [[r.altitude_qpos, r.pitch_qpos, r.altitude_dof, r.pitch_dof, r.thrust_actuator,
                         r.tvc_actuator, r.body_id] for r in self.rockets]
        for r in self.rockets:
            if (r.pitch_qpos, r.pitch_dof) != (r.altitude_qpos + 1, r.altitude_dof + 1):
                raise RuntimeError("unexpected layout of a vehicle's joints")  # pragma: no cover
        self.compiled_masks = (m.geom_conaffinity.copy(), m.body_conaffinity.copy())
        self.feet = [[g for g in r.geom_ids if m.geom_contype[g] or m.geom_conaffinity[g]] for r in self.rockets]

    def callbacks(self, time_offset: int, userdata_offset: int):
        return callbacks.compiled("planar", time_offset, userdata_offset)

    @staticmethod
    def pre_sample(block, k: int) -> int:
        return planar.pre_sample(block, k)

    def vehicle_params(self, i: int, s, p) -> None:
        m, r = self.model, self.rockets[i]
        body = r.body_id
        p[VP.body_mass0_kg] = m.body_mass[body]
        p[VP.inertia0_x], p[VP.inertia0_y], p[VP.inertia0_z] = m.body_inertia[body]
        p[VP.m0_0], p[VP.m0_1] = m.dof_M0[r.altitude_dof], m.dof_M0[r.pitch_dof]
        p[VP.n_mass_dofs] = 2
        feet = self.feet[i]
        if feet:
            p[VP.foot_radius_m] = m.geom_size[feet[0], 0]
            p[VP.foot_mask] = self.compiled_masks[0][feet[0]]
            p[VP.body_mask] = self.compiled_masks[1][int(m.geom_bodyid[feet[0]])]

    def initial_state(self, d) -> None:
        for r, s in zip(self.rockets, self.scenarios):
            d.qpos[r.altitude_qpos] = s.initial.altitude_m
            d.qvel[r.altitude_dof] = s.initial.vertical_speed_m_s
            d.qpos[r.pitch_qpos] = math.radians(s.initial.pitch_deg)
            d.qvel[r.pitch_dof] = math.radians(s.initial.pitch_rate_deg_s)
            d.ctrl[r.thrust_actuator] = s.vehicle.thrust_n

    def contact_masks(self, batch, on) -> None:
        """Each vehicle's feet in contact detection (``on``) or out of it, its bodies likewise."""
        m = self.model
        geom0, body0 = self.compiled_masks
        for i, feet in enumerate(self.feet):
            for g in feet:
                m.geom_conaffinity[g] = geom0[g] if on[i] else 0
                b = int(m.geom_bodyid[g])
                m.body_conaffinity[b] = body0[b] if on[i] else 0

    def restore(self, batch) -> None:
        """The model as compiled (its masses and contact masks: the laws change them as they fly)."""
        m = self.model
        m.geom_conaffinity[:], m.body_conaffinity[:] = self.compiled_masks
        for i, r in enumerate(self.rockets):
            p = batch.vp[i]
            m.body_mass[r.body_id] = p[VP.body_mass0_kg]
            m.body_inertia[r.body_id] = (p[VP.inertia0_x], p[VP.inertia0_y], p[VP.inertia0_z])
            m.dof_M0[r.altitude_dof], m.dof_M0[r.pitch_dof] = p[VP.m0_0], p[VP.m0_1]

    def touchdown_state(self, i: int, qc: np.ndarray, vc: np.ndarray) -> dict:
        """The touchdown record's state at the contact instant (the vehicle's own positions and
        velocities then: slide, hinge)."""
        r = self.rockets[i]
        theta, q = float(qc[1]), float(vc[1])
        return {
            "vertical_speed_m_s": float(vc[0]),
            # planar model: the CoM does not move sideways; the feet do, by q times their lever arm
            "lateral_speed_m_s": abs(q) * r.foot_depth_m,
            "tilt_deg": math.degrees(theta),
            "tilt_rate_deg_s": math.degrees(q),
        }

    #: the sizes of a vehicle's own positions and velocities (slide, hinge)
    segment_sizes = (2, 2)

    def qpos_segment(self, i: int) -> slice:
        a = self.rockets[i].altitude_qpos
        return slice(a, a + 2)

    def hermite(self, i: int, q0, v0, q1, v1, h: float):
        """``pos(x)``, ``vel(x)``: the cubic Hermite interpolant of a step of length ``h`` from
        ``(q0, v0)`` to ``(q1, v1)`` at the fraction ``x`` of it (the planar positions are their
        velocities' integrals, coordinate by coordinate)."""
        def pos(x: float):
            h00, h10, h01, h11 = 2 * x**3 - 3 * x**2 + 1, x**3 - 2 * x**2 + x, -2 * x**3 + 3 * x**2, x**3 - x**2
            return h00 * q0 + h10 * h * v0 + h01 * q1 + h11 * h * v1

        def vel(x: float):
            d00, d10, d01, d11 = 6 * x**2 - 6 * x, 3 * x**2 - 4 * x + 1, -6 * x**2 + 6 * x, 3 * x**2 - 2 * x
            return (d00 * q0 + d01 * q1) / h + d10 * v0 + d11 * v1

        return pos, vel

    def gap_m(self, i: int, qseg, scratch: dict) -> float:
        """Vehicle ``i``'s smallest signed distance to the ground with its own positions ``qseg``, m
        (negative: overlapping), from MuJoCo's ``mj_geomDistance`` on a scratch data (kinematics only)."""
        return contact_gap_m(self, i, qseg, scratch)


def contact_gap_m(kind, i: int, qseg, scratch: dict) -> float:
    """:meth:`Kind.gap_m` for either vehicle kind (``kind.qpos_segment(i)``: where its positions are)."""
    m = kind.model
    if "data" not in scratch:
        scratch["data"] = mujoco.MjData(m)
        scratch["pairs"] = {}
    if i not in scratch["pairs"]:
        contype, conaffinity = m.geom_contype, kind.compiled_masks[0]
        ground = [g for g in range(m.ngeom) if m.geom_bodyid[g] == 0 and (contype[g] or conaffinity[g])]
        mine = kind.feet[i]
        scratch["pairs"][i] = tuple((a, b) for a in ground for b in mine
                                    if (contype[a] & conaffinity[b]) or (contype[b] & conaffinity[a]))
    d = scratch["data"]
    d.qpos[:] = m.qpos0
    d.qpos[kind.qpos_segment(i)] = qseg
    mujoco.mj_kinematics(m, d)
    dist = mujoco.mj_geomDistance
    return min((dist(m, d, a, b, 10.0, None) for a, b in scratch["pairs"][i]), default=10.0)


# -- the 6-DOF kind, on the Python side -------------------------------------------------------------------



def unsupported(scenario: Any) -> list[str]:
    """What ``scenario`` asks of the 6-DOF vehicle that it does not fly yet (empty: it flies)."""
    s = scenario
    out = []
    if s.mode not in ("pitch-step", "landing", "launch"):
        out.append(f"mode = {s.mode!r}")
    if s.sim.linearized:
        out.append("simulation.linearized = true")
    if s.sim.integrator not in SIX_DOF_INTEGRATORS:
        out.append(f"simulation.integrator = {s.sim.integrator!r} ({', '.join(SIX_DOF_INTEGRATORS)})")
    return out


def check_flyable(scenarios: Sequence[Any]) -> None:
    for i, s in enumerate(scenarios):
        missing = unsupported(s)
        if missing:
            which = "" if len(scenarios) == 1 else f" (vehicle {i})"
            raise ConfigError(f"simulation.dof = 6{which}: not flown by the 6-DOF vehicle yet: {'; '.join(missing)}")


class Handle:
    """A 6-DOF vehicle's indices under the names the shared loop reads (altitude, the pitch
    axis' degree of freedom, the body), beside the model's own (:class:`Any`)."""

    def __init__(self, r: Any, scenario: Any) -> None:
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


class SixKind:
    """The 6-DOF vehicles of a batch: their compiled model (the ground and their feet for landings
    and launches; a pitch step is flown clear of the ground), indices and feet."""

    #: the sizes of a vehicle's own positions and velocities (the free joint's)
    segment_sizes = (7, 6)

    def __init__(self, scenarios) -> None:
        from ..config.vehicle6 import Legs6, Vehicle6
        from .model6 import build_many6

        if any(s.sim.dof != 6 for s in scenarios):
            raise ConfigError("vehicles flown in one model must share simulation.dof")
        check_flyable(scenarios)
        contact = any(s.mode != "pitch-step" for s in scenarios)
        if contact:
            legless = [i for i, s in enumerate(scenarios) if s.geometry.leg_count < 3]
            if legless:
                raise ConfigError(f"geometry.leg_count = {scenarios[legless[0]].geometry.leg_count}: a 6-DOF vehicle "
                                  "that reaches the ground needs at least 3 legs to stand on")
        sim = scenarios[0].sim
        built = build_many6([Vehicle6.from_scenario(s) for s in scenarios], gimbal=sim.gimbal,
                            physics_dt_s=sim.physics_dt_s, integrator=sim.integrator,
                            gravity_m_s2=sim.gravity_m_s2, thrust_motor=False,
                            legs=[Legs6.from_scenario(s) for s in scenarios] if contact else None)
        self.scenarios = scenarios
        self.rockets = [Handle(r, s) for r, s in zip(built, scenarios)]
        self.model = built[0].model
        m = self.model
        ideal = sim.gimbal == "ideal-torque"
        self.indices = []
        for h in self.rockets:
            r = h.six
            gq = list(r.gimbal_qpos) + [-1, -1]
            gd = list(r.gimbal_dof) + [-1, -1]
            self.indices.append([r.qpos_adr, r.dof_adr, r.body_id, r.body_id if ideal else r.nozzle_body_id,
                                 r.gimbal_actuators[0], r.gimbal_actuators[1], r.roll_actuator, gq[0], gq[1], gd[0],
                                 gd[1]])
        self.compiled_masks = (m.geom_conaffinity.copy(), m.body_conaffinity.copy())
        self.feet = [list(h.six.geom_ids) for h in self.rockets]

    def callbacks(self, time_offset: int, userdata_offset: int):
        return callbacks.compiled("six", time_offset, userdata_offset)

    @staticmethod
    def pre_sample(block, k: int) -> int:
        return six.pre_sample(block, k)

    def vehicle_params(self, i: int, s, p) -> None:
        m, h = self.model, self.rockets[i]
        r = h.six
        body = r.body_id
        p[VP.body_mass0_kg] = m.body_mass[body]
        p[VP.inertia0_x], p[VP.inertia0_y], p[VP.inertia0_z] = m.body_inertia[body]
        for j in range(6):
            p[VP.m0_0 + j] = m.dof_M0[r.dof_adr + j]
        p[VP.n_mass_dofs] = 6
        p[VP.foot_depth_m], p[VP.reach_m] = h.foot_depth_m, h.bounding_radius_m
        ideal = s.sim.gimbal == "ideal-torque"
        p[VP.ideal] = float(ideal)
        p[VP.nozzle_mass_kg] = 0.0 if ideal else s.vehicle.nozzle_mass_kg
        p[VP.c0_m] = h.com_below_origin_m
        p[VP.gimbal_z_m] = r.gimbal_pos_m[2]
        p[VP.roll_limit_n_m] = s.vehicle.roll_torque_limit_n_m
        feet = self.feet[i]
        if feet:
            p[VP.foot_radius_m] = r.foot_radius_m
            p[VP.foot_mask] = self.compiled_masks[0][feet[0]]
            p[VP.body_mask] = self.compiled_masks[1][int(m.geom_bodyid[feet[0]])]

    def initial_state(self, d) -> None:
        for h, s in zip(self.rockets, self.scenarios):
            r = h.six
            a, v = r.qpos_adr, r.dof_adr
            # the centre of mass at the initial altitude: the body's frame origin is c0 above it along
            # the long axis (c0 = 0 with the ideal torque)
            theta = math.radians(s.initial.pitch_deg)
            c0 = h.com_below_origin_m
            # where the centre of mass starts (initial.x_m, y_m: the touchdown's frame, the default pad's at 0, 0)
            x0, y0 = s.initial.x_m, s.initial.y_m
            d.qpos[a] = x0 - c0 * math.sin(theta)  # the long axis leans towards -x for a positive pitch
            d.qpos[a + 1] = y0
            d.qpos[a + 2] = s.initial.altitude_m + c0 * math.cos(theta)
            half = 0.5 * theta
            d.qpos[a + 3:a + 7] = [math.cos(half), 0.0, -math.sin(half), 0.0]  # about -y
            d.qvel[v], d.qvel[v + 1] = s.initial.vx_m_s, s.initial.vy_m_s
            d.qvel[v + 2] = s.initial.vertical_speed_m_s
            d.qvel[v + 4] = -math.radians(s.initial.pitch_rate_deg_s)

    def contact_masks(self, batch, on) -> None:
        PlanarKind.contact_masks(self, batch, on)

    def restore(self, batch) -> None:
        m = self.model
        m.geom_conaffinity[:], m.body_conaffinity[:] = self.compiled_masks
        for i, h in enumerate(self.rockets):
            r, p = h.six, batch.vp[i]
            m.body_mass[r.body_id] = p[VP.body_mass0_kg]
            m.body_inertia[r.body_id] = (p[VP.inertia0_x], p[VP.inertia0_y], p[VP.inertia0_z])
            for j in range(6):
                m.dof_M0[r.dof_adr + j] = p[VP.m0_0 + j]

    def qpos_segment(self, i: int) -> slice:
        a = self.rockets[i].six.qpos_adr
        return slice(a, a + 7)

    def hermite(self, i: int, q0, v0, q1, v1, h: float):
        """The free step's Hermite interpolant in the tangent space at ``q0`` (the free joint's
        quaternion is not its velocity's integral coordinate by coordinate): the displacement of
        the step ``D`` (``mj_differentiatePos``), interpolated as the planar positions are, and
        the position by ``mj_integratePos``; on the vehicle's own free joint."""
        m = _free_joint_model()
        disp = np.empty(6)
        mujoco.mj_differentiatePos(m, disp, 1.0, q0, q1)

        def pos(x: float):
            h10, h01, h11 = x**3 - 2 * x**2 + x, -2 * x**3 + 3 * x**2, x**3 - x**2
            q = q0.copy()
            mujoco.mj_integratePos(m, q, h10 * h * v0 + h01 * disp + h11 * h * v1, 1.0)
            return q

        def vel(x: float):
            d10, d01, d11 = 3 * x**2 - 4 * x + 1, -6 * x**2 + 6 * x, 3 * x**2 - 2 * x
            return d01 * disp / h + d10 * v0 + d11 * v1

        return pos, vel

    def gap_m(self, i: int, qseg, scratch: dict) -> float:
        return contact_gap_m(self, i, qseg, scratch)

    def touchdown_state(self, i: int, qc, vc) -> dict:
        """The 6-DOF touchdown: the feet's centre (on the axis, at the feet's height) moving at
        ``v + R (omega x r)``; the tilt of the long axis and its rate; where the feet came down,
        and their distance from the pad (``qc``, ``vc``: the free joint's positions and velocities)."""
        h, s = self.rockets[i], self.scenarios[i]
        w, x, y, z = (float(c) for c in qc[3:7])
        rot = np.array(six.rotation(w, x, y, z)).reshape(3, 3)
        omega = np.asarray(vc[3:6], dtype=float)
        foot = np.array([0.0, 0.0, h.feet_z_m])
        v_feet = np.asarray(vc[0:3], dtype=float) + rot @ np.cross(omega, foot)
        p_feet = np.asarray(qc[0:3], dtype=float) + rot @ foot
        td = s.touchdown
        return {
            "vertical_speed_m_s": float(vc[2]),
            "lateral_speed_m_s": float(math.hypot(v_feet[0], v_feet[1])),
            "tilt_deg": float(six.tilt_deg(x, y)),
            "tilt_rate_deg_s": math.degrees(math.hypot(omega[0], omega[1])),
            "position_error_m": float(math.hypot(p_feet[0] - td.pad_x_m, p_feet[1] - td.pad_y_m)),
            "x_m": float(p_feet[0]),
            "y_m": float(p_feet[1]),
        }


_FREE: list = []


def _free_joint_model():
    """A model of one free joint (for MuJoCo's position arithmetic on a vehicle's own free joint)."""
    if not _FREE:
        spec = mujoco.MjSpec()
        spec.worldbody.add_body().add_freejoint()
        spec.body("world").first_body().add_geom(size=[0.1, 0.1, 0.1])
        _FREE.append(spec.compile())
    return _FREE[0]
