"""The six-degree-of-freedom vehicle (``assets/rocket6.xml``): a free rigid body with a two-axis
gimbaled nozzle and a roll-torque actuator, compiled from validated parameters.

This is the plant of issue 14's 6-DOF flights. Two gimbal models (:data:`GIMBALS`):

``"thrust-force"``
    The physical nozzle: a body with mass and inertia hung from the gimbal point by two hinges in
    series (pitch, then yaw in the pitched frame), each driven by a position servo to the delivered
    gimbal angle. The thrust is a force of ``ctrl`` newtons along the nozzle's axis at the gimbal
    point, so the control moment ``T l sin(delta)``, the side force ``T sin(delta)`` and the
    nozzle's reaction on the body when it slews (tail-wags-dog) come from MuJoCo's geometry.
``"ideal-torque"``
    The paper's model: no nozzle body; the thrust acts along the body axis at the gimbal point and
    the gimbal is a pure torque about the pitch (-y) and yaw (+x) axes, ``k_delta`` N m per rad.

Axes (as the planar model's): body z along the long axis, nose up; pitch is rotation about -y,
yaw about +x, roll about +z. MuJoCo's free joint carries position (world frame, m), the attitude
quaternion (w, x, y, z, body to world), linear velocity (world, m/s) and angular velocity (body
frame, rad/s).

The vehicle's mass properties are those of the whole vehicle (body plus nozzle) at zero gimbal
angle: the body's own mass and inertia are what remains once the nozzle's are taken out, so the
total mass and the composite centre of mass are the parameters' whichever gimbal model is built.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import mujoco
import numpy as np

from ..assets import asset_path
from ..config import INTEGRATORS, SIX_DOF_INTEGRATORS
from ..config.vehicle6 import Legs6, Vehicle6
from ..errors import ConfigError

#: The gimbal models (``[simulation] gimbal`` in issue 14's scenario tables).
GIMBALS = ("ideal-torque", "thrust-force")


@dataclass(frozen=True)
class Rocket6Model:
    """The compiled 6-DOF model and where its parts are.

    ``qpos[qpos_adr:+7]`` is the free joint (position, quaternion), ``qvel[dof_adr:+6]`` its
    velocities (linear in the world frame, angular in the body frame). With the thrust-force
    gimbal, ``gimbal_qpos``/``gimbal_dof`` are the (pitch, yaw) hinges; with the ideal torque they
    are empty. The body's frame origin is the body's own centre of mass (``body_cg_z_m`` above the
    whole vehicle's), exactly the vehicle's CoM with the ideal torque (no nozzle body)."""

    model: mujoco.MjModel
    vehicle: Vehicle6
    gimbal: str
    body_id: int
    nozzle_body_id: int | None
    qpos_adr: int
    dof_adr: int
    gimbal_qpos: tuple[int, ...]
    gimbal_dof: tuple[int, ...]
    #: the thrust motor (ctrl in N), or None where built without it (``thrust_motor=False``: the
    #: caller applies the thrust itself, as the engine does)
    thrust_actuator: int | None
    gimbal_actuators: tuple[int, int]  # (pitch, yaw): servo targets (rad) or torques (N m)
    roll_actuator: int
    #: the gimbal point in the body's frame, m
    gimbal_pos_m: tuple[float, float, float]
    #: the feet's centres in the body's frame (empty: built without the ground), m
    feet_pos_m: tuple[tuple[float, float, float], ...] = ()
    #: the feet's geoms (the contact geoms) and their radius, m
    geom_ids: tuple[int, ...] = ()
    foot_radius_m: float = 0.0


def _check_options(gimbal: str, physics_dt_s: float, integrator: str, gravity_m_s2: float) -> None:
    if gimbal not in GIMBALS:
        raise ConfigError(f"gimbal = {gimbal!r}: must be one of {', '.join(map(repr, GIMBALS))}")
    if integrator not in SIX_DOF_INTEGRATORS:
        raise ConfigError(f"integrator = {integrator!r}: must be one of {', '.join(map(repr, SIX_DOF_INTEGRATORS))}")
    if not (isinstance(physics_dt_s, (int, float)) and math.isfinite(physics_dt_s) and 0.0 < physics_dt_s <= 0.1):
        raise ConfigError(f"physics_dt_s = {physics_dt_s!r}: must be within (0, 0.1] s")
    if not (isinstance(gravity_m_s2, (int, float)) and math.isfinite(gravity_m_s2) and 0.0 <= gravity_m_s2 <= 100.0):
        raise ConfigError(f"gravity_m_s2 = {gravity_m_s2!r}: must be within [0, 100] m/s^2")


def _vehicle_spec(vehicle: Vehicle6, gimbal: str, thrust_motor: bool = True) -> tuple[mujoco.MjSpec, float]:
    """The vehicle's spec with every number set, the other gimbal model's elements deleted (and
    the thrust motor, without ``thrust_motor``), and the gimbal point's height in the body frame."""
    spec = mujoco.MjSpec.from_file(str(asset_path("rocket6.xml")))
    physical = gimbal == "thrust-force"
    rocket = spec.body("rocket")
    rocket.explicitinertial = True
    rocket.ipos = [0.0, 0.0, 0.0]
    l_arm = vehicle.moment_arm_m
    if physical:
        # the body frame sits at the body's own CoM: the gimbal is that much further below it
        z_gimbal = -l_arm - vehicle.body_cg_z_m()
        rocket.mass = vehicle.body_mass_kg()
        rocket.inertia = list(vehicle.body_inertia_kg_m2())
        nozzle = spec.body("nozzle")
        nozzle.pos = [0.0, 0.0, z_gimbal]
        nozzle.explicitinertial = True
        nozzle.mass = vehicle.nozzle_mass_kg
        nozzle.ipos = [0.0, 0.0, -vehicle.nozzle_cg_below_gimbal_m]
        nozzle.inertia = [vehicle.nozzle_inertia_transverse_kg_m2, vehicle.nozzle_inertia_transverse_kg_m2,
                          vehicle.nozzle_inertia_roll_kg_m2]
        spec.geom("nozzle").pos = [0.0, 0.0, -vehicle.nozzle_cg_below_gimbal_m]
        lim = vehicle.gimbal_limit_rad
        i_g = vehicle.nozzle_inertia_about_gimbal_kg_m2()
        w, zeta = vehicle.servo_natural_frequency_rad_s, vehicle.servo_damping_ratio
        for name in ("gimbal_pitch", "gimbal_yaw"):
            # The travel is the servo's: its target is clamped to +/- the limit (ctrlrange). No
            # joint-limit constraint: a constraint would couple the vehicles of a batch through
            # MuJoCo's one constraint solve (at rounding level), and the servo (damping ratio 0.8
            # by default) overshoots a target on the limit by under 2 % of the step.
            spec.joint(name).limited = 0
            act = spec.actuator(name)
            # position servo: torque = kp (target - angle) - kv rate, kp = I w^2, kv = 2 zeta w I
            act.gainprm[0] = i_g * w * w
            act.biasprm[1] = -i_g * w * w
            act.biasprm[2] = -2.0 * zeta * w * i_g
            act.ctrlrange = [-lim, lim]
            act.ctrllimited = 1
        for name in ("thrust_body", "torque_pitch", "torque_yaw"):
            spec.delete(spec.actuator(name))
    else:
        z_gimbal = -l_arm
        rocket.mass = vehicle.mass_kg
        rocket.inertia = [vehicle.inertia_transverse_kg_m2, vehicle.inertia_transverse_kg_m2,
                          vehicle.inertia_roll_kg_m2]
        for name in ("thrust", "gimbal_pitch", "gimbal_yaw"):
            spec.delete(spec.actuator(name))
        spec.delete(spec.body("nozzle"))
    spec.site("gimbal").pos = [0.0, 0.0, z_gimbal]
    if not thrust_motor:
        spec.delete(spec.actuator("thrust" if physical else "thrust_body"))
    roll = spec.actuator("roll")
    roll.ctrlrange = [-vehicle.roll_torque_limit_n_m, vehicle.roll_torque_limit_n_m]
    roll.ctrllimited = 1
    return spec, float(z_gimbal)


def build6(vehicle: Vehicle6 | None = None, *, gimbal: str = "thrust-force", physics_dt_s: float = 0.001,
           integrator: str = "RK4", gravity_m_s2: float = 9.80665, thrust_motor: bool = True) -> Rocket6Model:
    """Compile the 6-DOF vehicle with the chosen gimbal model (:data:`GIMBALS`)."""
    return build_many6([Vehicle6() if vehicle is None else vehicle], gimbal=gimbal, physics_dt_s=physics_dt_s,
                       integrator=integrator, gravity_m_s2=gravity_m_s2, thrust_motor=thrust_motor)[0]


def _add_feet(spec: mujoco.MjSpec, legs: Legs6, z_gimbal: float) -> tuple[tuple[float, float, float], ...]:
    """The contact feet on the body (spheres, the planar model's friction), and their centres."""
    rocket = spec.body("rocket")
    z = z_gimbal - legs.depth_below_gimbal_m
    out = []
    for i in range(legs.count):
        phi = 2.0 * math.pi * (i + 0.5) / legs.count
        pos = (legs.span_m * math.cos(phi), legs.span_m * math.sin(phi), z)
        foot = rocket.add_geom(name=f"foot{i}")
        foot.type = mujoco.mjtGeom.mjGEOM_SPHERE
        foot.size = [legs.foot_radius_m, 0.0, 0.0]
        foot.pos = list(pos)
        foot.contype, foot.conaffinity = 0, 2  # meets the ground (3, 1), never another vehicle's feet
        foot.friction = [0.8, 0.01, 0.001]
        foot.density = 0.0
        out.append(pos)
    return tuple(out)


def build_many6(vehicles: list[Vehicle6], *, gimbal: str, physics_dt_s: float, integrator: str,
                gravity_m_s2: float, thrust_motor: bool = True,
                legs: "Sequence[Legs6] | None" = None) -> list[Rocket6Model]:
    """Compile one model holding a 6-DOF vehicle per entry of ``vehicles`` (each its own
    kinematic tree hanging from the world by its free joint: MuJoCo's arithmetic for one does not
    depend on the others), and their indices. Vehicle 0 keeps the plain names, the others are
    prefixed ``v<i>/``. ``thrust_motor=False`` leaves the thrust motors out (see
    ``assets/rocket6.xml``: the caller applies the thrust, :func:`thrust_forces`).

    Without ``legs`` there is no ground, no contact and no constraint at all (nothing couples the
    vehicles of a batch). With ``legs`` (one per vehicle) the model has the ground plane at height 0
    and each vehicle its contact feet; the constraint solver then runs to convergence (tolerance 0)
    on sparse Jacobians, as the planar model's (:func:`mpbft_mj.physics.model._set_options`), so that a
    vehicle's contact forces do not depend on the others in the model beyond rounding."""
    if not vehicles:
        raise ConfigError("build_many6 needs at least one vehicle")
    if legs is not None and len(legs) != len(vehicles):
        raise ConfigError(f"build_many6: {len(legs)} sets of legs for {len(vehicles)} vehicles")
    _check_options(gimbal, physics_dt_s, integrator, gravity_m_s2)

    def options(sp: mujoco.MjSpec) -> None:  # every vehicle's spec the same (attaching compares them)
        sp.option.timestep = float(physics_dt_s)
        sp.option.integrator = getattr(mujoco.mjtIntegrator, INTEGRATORS[integrator][0])
        sp.option.gravity = [0.0, 0.0, -float(gravity_m_s2)]
        if legs is None:
            sp.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
            sp.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
        else:
            sp.option.jacobian = mujoco.mjtJacobian.mjJAC_SPARSE
            sp.option.tolerance = 0.0

    spec, z0 = _vehicle_spec(vehicles[0], gimbal, thrust_motor)
    options(spec)
    z_gimbals = [z0]
    feet = [_add_feet(spec, legs[0], z0)] if legs is not None else [()]
    if legs is not None:
        ground = spec.worldbody.add_geom(name="ground")
        ground.type = mujoco.mjtGeom.mjGEOM_PLANE
        ground.size = [0.0, 0.0, 1.0]
        ground.contype, ground.conaffinity = 3, 1
        ground.friction = [0.8, 0.01, 0.001]
    for i, v in enumerate(vehicles[1:], start=1):
        child, z = _vehicle_spec(v, gimbal, thrust_motor)
        options(child)
        z_gimbals.append(z)
        feet.append(_add_feet(child, legs[i], z) if legs is not None else ())
        spec.worldbody.add_frame().attach_body(child.body("rocket"), f"v{i}/", "")
    spec.nuserdata = 2  # the compiled laws' slots (mpbft_mj.physics.abi)
    model = spec.compile()
    m = model
    physical = gimbal == "thrust-force"
    out = []
    for i, v in enumerate(vehicles):
        p = "" if i == 0 else f"v{i}/"

        def act(name: str) -> int:
            return int(m.actuator(p + name).id)

        jfree = m.joint(p + "free")
        if physical:
            joints = [m.joint(p + n) for n in ("gimbal_pitch", "gimbal_yaw")]
            gq = tuple(int(j.qposadr[0]) for j in joints)
            gd = tuple(int(j.dofadr[0]) for j in joints)
            nozzle_id = int(m.body(p + "nozzle").id)
            thrust, gimbals = act("thrust") if thrust_motor else None, (act("gimbal_pitch"), act("gimbal_yaw"))
        else:
            gq = gd = ()
            nozzle_id = None
            thrust, gimbals = act("thrust_body") if thrust_motor else None, (act("torque_pitch"), act("torque_yaw"))
        out.append(Rocket6Model(model=model, vehicle=v, gimbal=gimbal, body_id=int(m.body(p + "rocket").id),
                                nozzle_body_id=nozzle_id, qpos_adr=int(jfree.qposadr[0]), dof_adr=int(jfree.dofadr[0]),
                                gimbal_qpos=gq, gimbal_dof=gd, thrust_actuator=thrust, gimbal_actuators=gimbals,
                                roll_actuator=act("roll"), gimbal_pos_m=(0.0, 0.0, z_gimbals[i]),
                                feet_pos_m=feet[i],
                                geom_ids=tuple(int(m.geom(f"{p}foot{j}").id) for j in range(len(feet[i]))),
                                foot_radius_m=legs[i].foot_radius_m if legs is not None else 0.0))
    return out


def thrust_forces(body_r: Any, nozzle_r: Any, thrust_n: Any, gimbal_z_m: Any) -> tuple[tuple, tuple | None]:
    """The thrust's generalised force on the free joint, as the thrust motor's site transmission
    gives it: ``((force x, y, z in the world frame), (torque about the body's x, y) or None)``.

    The thrust ``T`` acts along the nozzle frame's z axis at the gimbal point ``(0, 0, gimbal_z_m)``
    of the body frame, which lies on both gimbal hinges (so they feel none of it). ``body_r``,
    ``nozzle_r``: the frames' rotation matrices, row-major (MuJoCo's ``xmat``), nine numbers or nine
    lanes; with the ideal torque pass the body's for both (the thrust along the body axis: its line
    passes through the origin, no moment). The torque in body axes is
    ``(0, 0, z_g) x (R^T F) = (-z_g (R^T F)_y, z_g (R^T F)_x, 0)``."""
    fx, fy, fz = thrust_n * nozzle_r[2], thrust_n * nozzle_r[5], thrust_n * nozzle_r[8]
    if nozzle_r is body_r:
        return (fx, fy, fz), None
    bx = body_r[0] * fx + body_r[3] * fy + body_r[6] * fz
    by = body_r[1] * fx + body_r[4] * fy + body_r[7] * fz
    return (fx, fy, fz), (-gimbal_z_m * by, gimbal_z_m * bx)


def whole_vehicle_cg_m(rocket: Rocket6Model, data: mujoco.MjData) -> np.ndarray:
    """The whole vehicle's centre of mass in the world frame (``mj_forward`` or a step first), m."""
    return np.array(data.subtree_com[rocket.body_id])


def attitude_euler_rad(quat_wxyz: np.ndarray) -> tuple[float, float, float]:
    """(pitch, yaw, roll) of a body-to-world quaternion, in this package's axes: the rotation
    ``R = R_pitch(-y) R_yaw(+x) R_roll(+z)`` applied in that order (pitch first, about the world's
    -y; yaw about the pitched frame's x; roll about the body's long axis). For a vehicle turned in
    the pitch plane only, pitch is the planar model's ``theta``."""
    w, x, y, z = (float(v) for v in quat_wxyz)
    r = np.empty((3, 3))
    mujoco.mju_quat2Mat(r.reshape(-1), np.array([w, x, y, z]))
    # R = Ry(-theta) Rx(psi) Rz(phi); its third column is Ry(-theta) Rx(psi) e_z
    #   = (-sin(theta) cos(psi), -sin(psi), cos(theta) cos(psi))
    psi = math.asin(max(-1.0, min(1.0, -r[1, 2])))
    theta = math.atan2(-r[0, 2], r[2, 2])
    # the second row is (Rx(psi) Rz(phi))'s: (cos(psi) sin(phi), cos(psi) cos(phi), -sin(psi))
    phi = math.atan2(r[1, 0], r[1, 1])
    return theta, psi, phi
