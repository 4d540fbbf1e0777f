"""``[vehicle]`` (mass, inertia, the paper's Table 1 coefficients) and ``[geometry]`` (the drawn and simulated shape).

Part of :mod:`mpbft_mj.config` (units and sign conventions: its docstring).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from ..errors import ConfigError
from .fields import _check_fields, _positive, brief


@dataclass(frozen=True)
class Vehicle:
    """Rigid-body parameters of the rocket, the paper's Table 1.

    Attributes:
        mass_kg: vehicle mass during the landing phase, kg.
        inertia_yy_kg_m2: moment of inertia about the pitch axis through the centre of mass, kg m^2.
        thrust_n: landing-burn thrust, N, acting along the vertical.
        moment_arm_m: distance from the centre of mass to the thrust application point, m.
            With the thrust, it sets the restoring moment ``-T l sin(theta)`` (paper Eq. 4).
        pitch_damping_n_m_s_rad: rotational damping ``C_q``; moment ``-C_q q``, N m s/rad (Eq. 5).
        control_effectiveness_n_m_rad: ``k_delta``, moment per radian of gimbal deflection, N m/rad.
        reference_area_m2: aerodynamic reference (cross-section) area, m^2.
        drag_coefficient: axial drag coefficient ``C_D``, dimensionless (Eq. 2).
        inertia_roll_kg_m2: moment of inertia about the long axis, kg m^2 (6-DOF; the planar model
            only needs it physical). Omitted: a solid cylinder of the body radius, capped below
            2 ``inertia_yy_kg_m2`` (:meth:`roll_inertia_kg_m2`).
        nozzle_mass_kg: the gimbaled nozzle of the 6-DOF ``gimbal = "thrust-force"`` model, kg
            (the mass properties above are the whole vehicle's, nozzle included).
        nozzle_cg_below_gimbal_m: how far the nozzle's centre of mass hangs below the gimbal point, m.
        nozzle_inertia_transverse_kg_m2: the nozzle's inertia about a transverse axis through its
            own centre of mass, kg m^2.
        nozzle_inertia_roll_kg_m2: the nozzle's inertia about its own axis, kg m^2.
        gimbal_servo_frequency_rad_s: natural frequency of the position servos that turn that
            nozzle, with its inertia about the gimbal point, rad/s.
        gimbal_servo_damping_ratio: those servos' damping ratio.
        roll_torque_limit_n_m: the 6-DOF roll actuator's limit (reaction-control thrusters lumped
            into one torque), +/- N m.
    """

    _section = "vehicle"
    mass_kg: float = 2500.0
    inertia_yy_kg_m2: float = 4250.0
    thrust_n: float = 32000.0
    moment_arm_m: float = 1.8
    pitch_damping_n_m_s_rad: float = 185.0
    control_effectiveness_n_m_rad: float = 11500.0
    reference_area_m2: float = 12.6
    drag_coefficient: float = 0.45
    inertia_roll_kg_m2: float | None = None
    nozzle_mass_kg: float = 60.0
    nozzle_cg_below_gimbal_m: float = 0.45
    nozzle_inertia_transverse_kg_m2: float = 4.5
    nozzle_inertia_roll_kg_m2: float = 2.7
    gimbal_servo_frequency_rad_s: float = 60.0
    gimbal_servo_damping_ratio: float = 0.8
    roll_torque_limit_n_m: float = 2000.0

    _optional = ("inertia_roll_kg_m2",)

    def __post_init__(self) -> None:
        _check_fields(self, {f.name: _positive for f in fields(self)})
        roll = self.roll_inertia_kg_m2()
        if roll >= 2.0 * self.inertia_yy_kg_m2:
            raise ConfigError(f"vehicle.inertia_roll_kg_m2 = {brief(roll)}: must be below 2 x inertia_yy_kg_m2 = "
                              f"{brief(2.0 * self.inertia_yy_kg_m2)} (a rigid body's triangle inequality)")

    def roll_inertia_kg_m2(self) -> float:
        """The inertia about the long axis: the field, or a solid cylinder's ``m r^2 / 2`` capped at
        1.9 ``inertia_yy_kg_m2`` when it is omitted, kg m^2."""
        if self.inertia_roll_kg_m2 is not None:
            return self.inertia_roll_kg_m2
        return min(0.5 * self.mass_kg * self.radius_m**2, 1.9 * self.inertia_yy_kg_m2)

    @property
    def restoring_stiffness_n_m_rad(self) -> float:
        """``T l``, the small-angle restoring stiffness, N m/rad."""
        return self.thrust_n * self.moment_arm_m

    @property
    def radius_m(self) -> float:
        """Body radius implied by the reference area, m."""
        return math.sqrt(self.reference_area_m2 / math.pi)


@dataclass(frozen=True)
class Geometry:
    """Visual and contact geometry of the vehicle; it does not change the dynamics.

    The mass properties come only from :class:`Vehicle`. The body radius comes from the reference
    area; the centre of mass sits ``Vehicle.moment_arm_m`` above the nozzle's gimbal point.

    Attributes:
        body_length_m: length of the cylindrical body, m.
        nose_length_m: length of the nose cone (drawn as a capsule end), m.
        nozzle_length_m: length of the engine nozzle below the gimbal point, m.
        leg_count: number of landing legs (0 for none); each ends in a contact foot.
        leg_span_m: radial distance of the feet from the vehicle axis, m (> body radius).
        foot_clearance_m: how far the feet reach below the nozzle exit, m.
    """

    _section = "geometry"
    body_length_m: float = 7.0
    nose_length_m: float = 1.5
    nozzle_length_m: float = 0.9
    leg_count: int = 4
    leg_span_m: float = 3.4
    foot_clearance_m: float = 0.3

    def __post_init__(self) -> None:
        _check_fields(
            self,
            {
                "body_length_m": _positive,
                "nose_length_m": _positive,
                "nozzle_length_m": _positive,
                "leg_span_m": _positive,
                "foot_clearance_m": _positive,
            },
        )
        if isinstance(self.leg_count, bool) or not isinstance(self.leg_count, int) or not (
            0 <= self.leg_count <= 8
        ):
            raise ConfigError(f"geometry.leg_count = {brief(self.leg_count)}: must be an integer 0..8")


# --------------------------------------------------------------------------------------------
# the controller

