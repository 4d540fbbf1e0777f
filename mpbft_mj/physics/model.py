"""Builds the MuJoCo model of the rocket from the parameter objects, in one place.

``assets/scene.xml`` (which includes ``assets/rocket.xml``) gives the structure: bodies, joints,
actuators, sensors, materials. :func:`build` loads it with :class:`mujoco.MjSpec` and sets every
physical number (mass, inertia, actuator gear, integrator, gravity) and every geometry size from the
validated :class:`~mpbft_mj.config.Scenario`, then compiles. Consumers that draw the vehicle (the
Rerun sink, the FlightGear model) read the compiled model's geoms, so there is one geometry.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import mujoco
import numpy as np

from ..assets import asset_path
from ..errors import ConfigError
from ..config import INTEGRATORS, Geometry, Scenario, SimOptions, Vehicle
from ..trace import Shape, VehicleDrawing

@dataclass(frozen=True)
class RocketModel:
    """A compiled model and the named indices the simulator needs.

    Attributes:
        model: the compiled :class:`mujoco.MjModel`.
        altitude_qpos, pitch_qpos: indices into ``qpos`` of the slide (m) and hinge (rad) joints.
        altitude_dof, pitch_dof: indices into ``qvel``/``qfrc_*`` of the same joints.
        thrust_actuator, tvc_actuator: actuator ids (thrust in N; gimbal deflection in rad).
        body_id: id of the rocket body.
        gimbal_offset_m: height of the gimbal point below the centre of mass, m (the moment arm).
        bounding_radius_m: radius of a sphere about the CoM that holds every geom, m. While the
            CoM is higher than this above the ground no contact is possible.
        foot_depth_m: how far the lowest point of the vehicle (feet, or nozzle without legs) is
            below the CoM when the vehicle stands vertical, m: the CoM height when it stands on the pad.
        geom_ids: ids of the vehicle's geoms (for contact detection).
    """

    model: mujoco.MjModel
    altitude_qpos: int
    pitch_qpos: int
    altitude_dof: int
    pitch_dof: int
    thrust_actuator: int
    tvc_actuator: int
    body_id: int
    gimbal_offset_m: float
    bounding_radius_m: float
    foot_depth_m: float
    geom_ids: tuple[int, ...]


def _set_geometry(spec: mujoco.MjSpec, radius_m: float, moment_arm_m: float, geometry: Geometry) -> None:
    r = radius_m
    z_gimbal = -moment_arm_m  # the thrust acts at the gimbal point, l below the CoM
    z_top = z_gimbal + geometry.body_length_m
    body = spec.geom("body")
    body.size = [r, geometry.body_length_m / 2.0, 0.0]
    body.pos = [0.0, 0.0, z_gimbal + geometry.body_length_m / 2.0]
    nose = spec.geom("nose")
    nose.size = [r, r, geometry.nose_length_m]
    nose.pos = [0.0, 0.0, z_top]
    band = spec.geom("band")
    band.size = [r * 1.01, 0.08 * geometry.body_length_m / 2.0, 0.0]
    band.pos = [0.0, 0.0, z_gimbal + 0.8 * geometry.body_length_m]
    nozzle = spec.geom("nozzle")  # at zero gimbal angle, hanging from the gimbal point
    nozzle.size = [0.35 * r, geometry.nozzle_length_m / 2.0, 0.0]
    nozzle.pos = [0.0, 0.0, z_gimbal - geometry.nozzle_length_m / 2.0]
    spec.site("gimbal").pos = [0.0, 0.0, z_gimbal]
    spec.site("nose").pos = [0.0, 0.0, z_top + geometry.nose_length_m]

    _add_legs(spec, r, moment_arm_m, geometry, visual=True)


def _add_legs(spec: mujoco.MjSpec, radius_m: float, moment_arm_m: float, geometry: Geometry, *, visual: bool) -> None:
    """The landing legs (drawn capsules, with ``visual``) and their feet (contact spheres, in the
    collision filter of :func:`_scene_spec`), each leg followed by its foot."""
    r = radius_m
    z_gimbal = -moment_arm_m
    rocket = spec.body("rocket")
    z_foot = z_gimbal - geometry.nozzle_length_m - geometry.foot_clearance_m
    z_attach = z_gimbal + 0.3 * geometry.body_length_m
    for i in range(geometry.leg_count):
        phi = 2.0 * math.pi * (i + 0.5) / geometry.leg_count
        c, s = math.cos(phi), math.sin(phi)
        if visual:
            leg = rocket.add_geom(name=f"leg{i}", default=spec.find_default("visual"))
            leg.type = mujoco.mjtGeom.mjGEOM_CAPSULE
            leg.fromto = [r * c, r * s, z_attach, geometry.leg_span_m * c, geometry.leg_span_m * s, z_foot]
            leg.size = [0.08 * r, 0.0, 0.0]
            leg.material = "leg"
        foot = rocket.add_geom(name=f"foot{i}", default=spec.find_default("foot"))
        foot.pos = [geometry.leg_span_m * c, geometry.leg_span_m * s, z_foot]
        foot.contype, foot.conaffinity = 0, 2


def _vehicle_spec(scenario: Scenario) -> mujoco.MjSpec:
    """The scene (ground, light) with one rocket, every number and geometry size set from ``scenario``."""
    v = scenario.vehicle
    _check_shape(v.radius_m, scenario.geometry)
    spec = _scene_spec(scenario.sim)
    _set_geometry(spec, v.radius_m, v.moment_arm_m, scenario.geometry)
    _set_vehicle_numbers(spec, v)
    return spec


def _check_shape(radius_m: float, geometry: Geometry) -> None:
    if geometry.leg_count and geometry.leg_span_m <= radius_m:
        raise ConfigError(
            f"geometry.leg_span_m = {geometry.leg_span_m!r} must exceed the body radius "
            f"{radius_m:.3f} m implied by vehicle.reference_area_m2"
        )


def _scene_spec(sim: SimOptions) -> mujoco.MjSpec:
    """``assets/scene.xml`` with the simulation options and the collision filter: the ground
    (contype 3) meets every vehicle's contact geoms (contype 0, conaffinity 2, :func:`_add_legs`);
    two vehicles' geoms (0 & 2 both ways) never meet, so vehicles flown side by side in one model
    cannot touch each other."""
    spec = mujoco.MjSpec.from_file(str(asset_path("scene.xml")))
    _set_options(spec, sim)
    spec.geom("ground").contype = 3
    spec.geom("ground").conaffinity = 1
    if any(g.name != "ground" and (g.contype or g.conaffinity) for g in spec.geoms):
        raise RuntimeError("assets/scene.xml: a contact geom other than the ground and the feet")  # pragma: no cover
    return spec


def _set_vehicle_numbers(spec: mujoco.MjSpec, vehicle: Vehicle) -> None:
    """The rocket body's mass and inertia about its CoM and the actuators' gears, from ``vehicle``."""
    rocket = spec.body("rocket")
    rocket.explicitinertial = True
    rocket.mass = vehicle.mass_kg
    rocket.ipos = [0.0, 0.0, 0.0]
    rocket.inertia = [vehicle.inertia_yy_kg_m2, vehicle.inertia_yy_kg_m2, vehicle.roll_inertia_kg_m2()]
    spec.actuator("tvc").gear[0] = vehicle.control_effectiveness_n_m_rad
    spec.actuator("thrust").gear[0] = 1.0


@functools.lru_cache(maxsize=4)
def _bare_child(sim: SimOptions) -> mujoco.MjSpec:
    """The scene stripped to its physics (:func:`_strip_to_physics`, no textures or materials):
    the rocket body with its joints and actuators and no geom. A template, never modified."""
    spec = _scene_spec(sim)
    _strip_to_physics(spec)
    _drop_appearance(spec)
    return spec


def _physics_child(scenario: Scenario, contact: bool) -> mujoco.MjSpec:
    """A vehicle to attach to a model without drawing (``build_many(visual=False)``): what
    :func:`_vehicle_spec` then :func:`_strip_to_physics` and :func:`_drop_appearance` give (the
    same compiled model, ``tests/test_engine.py``), built from a copy of one stripped template (a
    spec shaped and then stripped costs ~6 ms a vehicle, a copy 0.05 ms) with its feet (with
    ``contact``) and numbers."""
    v = scenario.vehicle
    _check_shape(v.radius_m, scenario.geometry)
    spec = _bare_child(scenario.sim).copy()
    if contact:
        _add_legs(spec, v.radius_m, v.moment_arm_m, scenario.geometry, visual=False)
    _set_vehicle_numbers(spec, v)
    return spec


def _drop_contact_geoms(spec: mujoco.MjSpec) -> None:
    """Remove the vehicle's contact geoms (the feet: massless), the ground kept."""
    for g in list(spec.geoms):
        if g.name != "ground" and (g.contype or g.conaffinity):
            spec.delete(g)


def vehicle_prefix(i: int) -> str:
    """Name prefix of vehicle ``i`` in a model of several (vehicle 0 keeps the plain names)."""
    return "" if i == 0 else f"v{i}/"


def build(scenario: Scenario) -> RocketModel:
    """Compile the MuJoCo model for ``scenario`` (one vehicle: :func:`build_many` of one).

    Must be called with no Python MuJoCo callback installed (compiling with one installed fails).
    """
    return build_many([scenario])[0]


def _strip_to_physics(spec: mujoco.MjSpec) -> None:
    """Remove what only drawing needs: visual geoms (no mass, no contact), sites and sensors.
    The dynamics are unchanged (``tests/test_engine.py``: the same vehicle flies bit-identically
    with and without them); MuJoCo's step costs about a third less."""
    for g in list(spec.geoms):
        if g.name != "ground" and not (g.contype or g.conaffinity):
            spec.delete(g)
    for x in list(spec.sensors) + list(spec.sites):
        spec.delete(x)


def _drop_appearance(spec: mujoco.MjSpec) -> None:
    """Remove textures and materials (and the geoms' references to them): appearance only."""
    for g in spec.geoms:
        g.material = ""
    for x in list(spec.textures) + list(spec.materials):
        spec.delete(x)


def build_many(scenarios: "list[Scenario] | tuple[Scenario, ...]", *, visual: bool = True,
               contact: bool = True) -> list[RocketModel]:
    """Compile one model holding a rocket for each scenario, and their indices (each a
    :class:`RocketModel` on the shared ``model``).

    Every vehicle is its own kinematic tree (its slide and hinge hang from the world), so MuJoCo's
    arithmetic for one does not depend on the others, and the collision filter keeps them from
    touching each other; only the ground is shared. Vehicle 0 is the scene's own rocket, the
    others are attached copies (names prefixed ``v<i>/``). The simulation options (rates,
    integrator, gravity) are the first scenario's; the caller checks that they agree.

    ``visual=False`` leaves out what only drawing needs (:func:`_strip_to_physics`);
    ``contact=False`` also the contact geoms (the feet: massless, so the flight is the same while
    clear of the ground; their kinematics are a third of a contact-free step). Such a model's
    ``bounding_radius_m`` and ``foot_depth_m`` are still those of the whole vehicle, and its
    ``geom_ids`` are empty: the engine flies it only while no vehicle can reach the ground.
    """
    if not scenarios:
        raise ConfigError("build_many needs at least one scenario")

    spec = _vehicle_spec(scenarios[0])
    if not visual:
        _strip_to_physics(spec)
        if not contact:
            _drop_contact_geoms(spec)
    for i, scenario in enumerate(scenarios[1:], start=1):
        child = _vehicle_spec(scenario) if visual else _physics_child(scenario, contact)
        spec.worldbody.add_frame().attach_body(child.body("rocket"), vehicle_prefix(i), "")
    spec.nuserdata = 2  # the compiled laws' slots (mpbft_mj.physics.abi)
    model = spec.compile()
    extents = None if contact else [_extents(s.vehicle.radius_m, s.vehicle.moment_arm_m, s.geometry) for s in scenarios]
    out = []
    for i, scenario in enumerate(scenarios):
        p = vehicle_prefix(i)
        body_id = int(model.body(p + "rocket").id)
        out.append(RocketModel(
            model=model,
            altitude_qpos=int(model.joint(p + "altitude").qposadr[0]),
            pitch_qpos=int(model.joint(p + "pitch").qposadr[0]),
            altitude_dof=int(model.joint(p + "altitude").dofadr[0]),
            pitch_dof=int(model.joint(p + "pitch").dofadr[0]),
            thrust_actuator=int(model.actuator(p + "thrust").id),
            tvc_actuator=int(model.actuator(p + "tvc").id),
            body_id=body_id,
            gimbal_offset_m=scenario.vehicle.moment_arm_m,
            bounding_radius_m=_bounding_radius_m(model, body_id) if extents is None else extents[i][0],
            foot_depth_m=_foot_depth_m(model, body_id) if extents is None else extents[i][1],
            geom_ids=tuple(_vehicle_geoms(model, body_id)),
        ))
    return out


@functools.lru_cache(maxsize=256)
def _extents(radius_m: float, moment_arm_m: float, geometry: Geometry) -> tuple[float, float]:
    """``(bounding_radius_m, foot_depth_m)`` of the whole vehicle of this shape (its contact geoms
    included; mass and inertia move no geom). Compiled alone from a copy of one template without
    the scene's textures (a dispersed campaign compiles one such model per sample: 1.5 ms, against
    5 ms loading and compiling the whole scene)."""
    _check_shape(radius_m, geometry)
    spec = _extents_template().copy()
    _set_geometry(spec, radius_m, moment_arm_m, geometry)
    model = spec.compile()
    body = int(model.body("rocket").id)
    return _bounding_radius_m(model, body), _foot_depth_m(model, body)


@functools.lru_cache(maxsize=1)
def _extents_template() -> mujoco.MjSpec:
    """The scene without textures (the materials kept, untextured): geometry only. Never modified."""
    spec = _scene_spec(SimOptions())
    for x in list(spec.textures):
        spec.delete(x)
    for material in spec.materials:
        material.textures = [""] * len(material.textures)
    return spec


def _vehicle_geoms(model: mujoco.MjModel, body_id: int) -> dict[int, np.ndarray]:
    """The geoms of the rocket and the bodies hinged to it, each with its centre in the rocket's
    frame at zero gimbal angle (child bodies compile with their frame unrotated), m."""
    out = {}
    for g in range(model.ngeom):
        b = int(model.geom_bodyid[g])
        if model.body_rootid[b] != body_id:
            continue
        pos = model.geom_pos[g].copy()
        while b != body_id:
            pos += model.body_pos[b]
            b = int(model.body_parentid[b])
        out[g] = pos
    return out


def nozzle_angle_rad(delta_rad, gimbal_limit_rad: float):
    """The angle the drawn nozzle turns to for a delivered gimbal angle: ``delta``
    clipped to the gimbal's mechanical limit (the ideal actuator may deliver more, as the paper's
    linear moment does; a nozzle cannot turn further)."""
    return np.clip(delta_rad, -gimbal_limit_rad, gimbal_limit_rad)


def nozzle_quat_wxyz(angle_rad: float) -> tuple[float, float, float, float]:
    """The drawn nozzle's orientation about the gimbal point, in the rocket frame: a turn of
    ``angle`` about +y (what the sinks apply to the nozzle geom). A positive angle (nose-up moment)
    swings the exhaust towards -x, pushing the tail towards +x."""
    half = 0.5 * angle_rad
    return (math.cos(half), 0.0, math.sin(half), 0.0)


def _foot_depth_m(model: mujoco.MjModel, body_id: int) -> float:
    """Depth of the lowest contact geom (or any geom) below the CoM at pitch 0 (spheres and
    cylinders; enough for the feet and the nozzle)."""
    mine = _vehicle_geoms(model, body_id)
    contact = [g for g in mine if model.geom_contype[g] or model.geom_conaffinity[g]] or list(mine)
    lows = []
    for g in contact:
        z, size = mine[g][2], model.geom_size[g]
        t = int(model.geom_type[g])
        extent = size[0] if t == int(mujoco.mjtGeom.mjGEOM_SPHERE) else (
            size[1] if t == int(mujoco.mjtGeom.mjGEOM_CYLINDER) else model.geom_rbound[g])
        lows.append(z - extent)
    return float(-min(lows))


def _bounding_radius_m(model: mujoco.MjModel, body_id: int) -> float:
    mine = _vehicle_geoms(model, body_id)
    reach = [float(np.linalg.norm(pos)) + float(model.geom_rbound[g]) for g, pos in mine.items()]
    return max(reach, default=0.0)


def _set_options(spec: mujoco.MjSpec, sim: SimOptions) -> None:
    spec.option.timestep = sim.physics_dt_s
    spec.option.integrator = getattr(mujoco.mjtIntegrator, INTEGRATORS[sim.integrator][0])
    spec.option.gravity = [0.0, 0.0, -sim.gravity_m_s2]
    # Sparse constraint Jacobians whatever the size: MuJoCo's default ("auto") switches to sparse
    # at 60 degrees of freedom, i.e. between 29 and 30 vehicles in one model, and the two paths
    # round the contact forces differently (1e-17); one path keeps N = 1 and N = 200 identical.
    spec.option.jacobian = mujoco.mjtJacobian.mjJAC_SPARSE
    # The Newton constraint solver iterates until a step improves nothing (no early stop). Its
    # stopping test scales the improvement by the whole model's size (1 / (meaninertia * nv)), so
    # with the default tolerance (1e-8) a vehicle's contact forces depended on how many vehicles
    # shared the model: launches flown in a batch of 200 drifted 3.4e-8 from the same launch alone.
    # Converged to rounding, each vehicle's forces are its own (N = 1 and N = 200 agree to 1e-15,
    # ``tests/test_engine.py``); the nominal landing moves by 1e-8 of its pitch rate after touchdown.
    spec.option.tolerance = 0.0


def pitch_quaternion_wxyz(theta_rad: np.ndarray) -> np.ndarray:
    """Body orientation (MuJoCo order w, x, y, z) of the slide + hinge model at pitch ``theta``.

    The hinge axis is -y, so the quaternion is ``(cos(theta/2), 0, -sin(theta/2), 0)``. Used by
    tests as an independent check of the orientation MuJoCo reports.
    """
    theta_rad = np.asarray(theta_rad, dtype=float)
    half = 0.5 * theta_rad
    zeros = np.zeros_like(half)
    return np.stack([np.cos(half), zeros, -np.sin(half), zeros], axis=-1)


_KINDS = {
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): "ellipsoid",
    int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
    int(mujoco.mjtGeom.mjGEOM_BOX): "box",
}


def vehicle_drawing(rocket: RocketModel) -> VehicleDrawing:
    """What the sinks draw of ``rocket``: its shapes, gimbal point and size (physics computes it
    once per flight; the sinks never see the model)."""
    return VehicleDrawing(tuple(vehicle_shapes(rocket)), float(rocket.gimbal_offset_m), float(rocket.bounding_radius_m))


def vehicle_shapes(rocket: RocketModel) -> list[Shape]:
    """The vehicle's geoms from the compiled model, so every view draws the MJCF's geometry
    (positions in the rocket's frame, the nozzle at zero gimbal angle)."""
    m = rocket.model
    shapes = []
    for g, pos in _vehicle_geoms(m, rocket.body_id).items():
        kind = _KINDS.get(int(m.geom_type[g]))
        if kind is None:
            continue
        mat = m.geom_matid[g]
        rgba = m.mat_rgba[mat] if mat >= 0 else m.geom_rgba[g]
        shapes.append(Shape(
            name=m.geom(g).name, kind=kind,
            size_m=tuple(float(x) for x in m.geom_size[g]),
            pos_m=tuple(float(x) for x in pos),
            quat_wxyz=tuple(float(x) for x in m.geom_quat[g]),
            rgba=tuple(float(x) for x in rgba),
        ))
    return shapes
