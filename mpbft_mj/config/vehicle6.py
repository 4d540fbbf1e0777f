"""The 6-DOF vehicle's parameters as its model and its linear reference take them: the whole
vehicle's mass properties split between the body and the gimbaled nozzle, and the landing legs,
from a validated scenario (:meth:`Vehicle6.from_scenario`) or given directly (their own checks
then apply). No MuJoCo here: the 6-DOF model (:mod:`mpbft_mj.physics.model6`) and the linear
reference (:mod:`mpbft_mj.linear`) both read it.

Part of :mod:`mpbft_mj.config`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from ..errors import ConfigError


#: the scenario's name of each :class:`Vehicle6` field (``vehicle.*`` unless said)
SCENARIO_NAMES = {
    "mass_kg": "vehicle.mass_kg", "inertia_transverse_kg_m2": "vehicle.inertia_yy_kg_m2",
    "inertia_roll_kg_m2": "vehicle.inertia_roll_kg_m2", "moment_arm_m": "vehicle.moment_arm_m",
    "nozzle_mass_kg": "vehicle.nozzle_mass_kg", "nozzle_cg_below_gimbal_m": "vehicle.nozzle_cg_below_gimbal_m",
    "nozzle_inertia_transverse_kg_m2": "vehicle.nozzle_inertia_transverse_kg_m2",
    "nozzle_inertia_roll_kg_m2": "vehicle.nozzle_inertia_roll_kg_m2",
    "servo_natural_frequency_rad_s": "vehicle.gimbal_servo_frequency_rad_s",
    "servo_damping_ratio": "vehicle.gimbal_servo_damping_ratio", "gimbal_limit_rad": "controller.gimbal_limit_deg",
    "control_effectiveness_n_m_rad": "vehicle.control_effectiveness_n_m_rad",
    "roll_torque_limit_n_m": "vehicle.roll_torque_limit_n_m",
}


@dataclass(frozen=True)
class Vehicle6:
    """Mass properties, geometry and actuator limits of the 6-DOF vehicle.

    Attributes:
        mass_kg: total mass, nozzle included, kg.
        inertia_transverse_kg_m2: the whole vehicle's moment of inertia about a transverse axis
            (pitch or yaw) through its centre of mass, nozzle included at zero gimbal angle, kg m^2.
        inertia_roll_kg_m2: the whole vehicle's moment of inertia about its long axis, kg m^2.
        moment_arm_m: distance from the centre of mass down to the gimbal point, m.
        nozzle_mass_kg: the gimbaled nozzle's mass (thrust-force model), kg.
        nozzle_cg_below_gimbal_m: how far the nozzle's centre of mass hangs below the gimbal point, m.
        nozzle_inertia_transverse_kg_m2: the nozzle's inertia about a transverse axis through its
            own centre of mass, kg m^2.
        nozzle_inertia_roll_kg_m2: the nozzle's inertia about its own axis, kg m^2.
        servo_natural_frequency_rad_s: the gimbal position servos' natural frequency with the
            nozzle's inertia about the gimbal point, rad/s.
        servo_damping_ratio: the servos' damping ratio, dimensionless.
        gimbal_limit_rad: each gimbal hinge's travel, +/- rad (a joint limit in MuJoCo).
        control_effectiveness_n_m_rad: ``k_delta`` of the ideal-torque model, N m per rad.
        roll_torque_limit_n_m: the roll actuator's limit, +/- N m.
    """

    mass_kg: float = 2500.0
    inertia_transverse_kg_m2: float = 4250.0
    inertia_roll_kg_m2: float = 850.0
    moment_arm_m: float = 1.8
    nozzle_mass_kg: float = 60.0
    nozzle_cg_below_gimbal_m: float = 0.45
    nozzle_inertia_transverse_kg_m2: float = 4.5
    nozzle_inertia_roll_kg_m2: float = 2.7
    servo_natural_frequency_rad_s: float = 60.0
    servo_damping_ratio: float = 0.8
    gimbal_limit_rad: float = math.radians(10.0)
    control_effectiveness_n_m_rad: float = 11500.0
    roll_torque_limit_n_m: float = 500.0

    def __post_init__(self) -> None:
        self.check()

    def check(self, names: dict[str, str] | None = None) -> None:
        """Refuse a vehicle that cannot be built (ConfigError, one line); ``names``: what each field
        is called where the values came from (a scenario's ``vehicle.*`` keys), so the message names
        the value the user gave."""
        def name(f: str) -> str:
            return (names or {}).get(f, f"vehicle6.{f}")

        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not v > 0.0:
                raise ConfigError(f"{name(f.name)} = {v!r}: must be a finite number > 0")
        if not self.nozzle_mass_kg < 0.5 * self.mass_kg:
            raise ConfigError(f"{name('nozzle_mass_kg')} = {self.nozzle_mass_kg!r}: must be below half of "
                              f"{name('mass_kg')} = {self.mass_kg!r}")
        if not self.gimbal_limit_rad < 0.5 * math.pi:
            if names:  # the scenario gives it in degrees
                raise ConfigError(f"{name('gimbal_limit_rad')} = {math.degrees(self.gimbal_limit_rad)!r}: the 6-DOF "
                                  "gimbal's hinges must travel less than 90 deg")
            raise ConfigError(f"{name('gimbal_limit_rad')} = {self.gimbal_limit_rad!r}: must be below pi/2")
        body = self.body_inertia_kg_m2()
        if min(body) <= 0.0:
            raise ConfigError(f"{name('nozzle_inertia_transverse_kg_m2')} = {self.nozzle_inertia_transverse_kg_m2!r}: "
                              f"the nozzle's inertia about the centre of mass exceeds the vehicle's "
                              f"({name('inertia_transverse_kg_m2')} = {self.inertia_transverse_kg_m2!r}, "
                              f"{name('inertia_roll_kg_m2')} = {self.inertia_roll_kg_m2!r}): the body alone would "
                              "have none left")
        t, _, r = body
        if r >= 2.0 * t:
            raise ConfigError(f"{name('inertia_roll_kg_m2')} = {self.inertia_roll_kg_m2!r}: with the transverse "
                              "inertia it breaks the triangle inequality of a rigid body (roll < 2 x transverse)")

    @classmethod
    def from_scenario(cls, scenario) -> "Vehicle6":
        """The 6-DOF vehicle of a scenario's ``[vehicle]`` table (and its controller's gimbal limit),
        checked once, where the scenario is validated (:meth:`mpbft_mj.config.Scenario`), under the
        scenario's own names."""
        v = scenario.vehicle
        self = cls.__new__(cls)
        values = dict(mass_kg=v.mass_kg, inertia_transverse_kg_m2=v.inertia_yy_kg_m2,
                      inertia_roll_kg_m2=v.roll_inertia_kg_m2(), moment_arm_m=v.moment_arm_m,
                      nozzle_mass_kg=v.nozzle_mass_kg, nozzle_cg_below_gimbal_m=v.nozzle_cg_below_gimbal_m,
                      nozzle_inertia_transverse_kg_m2=v.nozzle_inertia_transverse_kg_m2,
                      nozzle_inertia_roll_kg_m2=v.nozzle_inertia_roll_kg_m2,
                      servo_natural_frequency_rad_s=v.gimbal_servo_frequency_rad_s,
                      servo_damping_ratio=v.gimbal_servo_damping_ratio,
                      gimbal_limit_rad=math.radians(scenario.controller.gimbal_limit_deg),
                      control_effectiveness_n_m_rad=v.control_effectiveness_n_m_rad,
                      roll_torque_limit_n_m=v.roll_torque_limit_n_m)
        for key, value in values.items():
            object.__setattr__(self, key, value)
        return self

    def check_scenario(self) -> None:
        """:meth:`check` under the scenario's names (``vehicle.*``, ``controller.gimbal_limit_deg``)."""
        self.check(SCENARIO_NAMES)

    # -- the mass properties split between body and nozzle (zero gimbal angle) ----------------

    def nozzle_cg_z_m(self) -> float:
        """The nozzle's centre of mass in the vehicle's frame (origin at the whole vehicle's CoM), m."""
        return -self.moment_arm_m - self.nozzle_cg_below_gimbal_m

    def body_mass_kg(self) -> float:
        return self.mass_kg - self.nozzle_mass_kg

    def body_cg_z_m(self) -> float:
        """The body's own centre of mass above the whole vehicle's, m (the nozzle hangs below)."""
        return -self.nozzle_mass_kg * self.nozzle_cg_z_m() / self.body_mass_kg()

    def body_inertia_kg_m2(self) -> tuple[float, float, float]:
        """The body's own inertia (x, y, z) about its own centre of mass: the whole vehicle's less
        the nozzle's (parallel-axis theorem both ways), kg m^2."""
        mn, zn = self.nozzle_mass_kg, self.nozzle_cg_z_m()
        mb, zb = self.body_mass_kg(), self.body_cg_z_m()
        t = self.inertia_transverse_kg_m2 - (self.nozzle_inertia_transverse_kg_m2 + mn * zn**2) - mb * zb**2
        r = self.inertia_roll_kg_m2 - self.nozzle_inertia_roll_kg_m2
        return t, t, r

    def nozzle_inertia_about_gimbal_kg_m2(self) -> float:
        """The nozzle's inertia about a gimbal hinge (through the gimbal point), kg m^2."""
        return self.nozzle_inertia_transverse_kg_m2 + self.nozzle_mass_kg * self.nozzle_cg_below_gimbal_m**2


@dataclass(frozen=True)
class Legs6:
    """The landing legs' contact feet, for a model with the ground (landings).

    Attributes:
        count: number of feet (>= 3), evenly around the long axis (the first at half a spacing
            from +x, as the planar model's).
        span_m: radial distance of the feet from the axis, m.
        depth_below_gimbal_m: how far the feet's centres are below the gimbal point, m (the
            nozzle's length and the feet's clearance below its exit).
        foot_radius_m: the feet's contact spheres' radius, m.
    """

    count: int = 4
    span_m: float = 3.4
    depth_below_gimbal_m: float = 1.2
    foot_radius_m: float = 0.15

    def __post_init__(self) -> None:
        if isinstance(self.count, bool) or not isinstance(self.count, int) or self.count < 3:
            raise ConfigError(f"legs6.count = {self.count!r}: a vehicle standing on the ground needs at least 3 feet")
        for name in ("span_m", "depth_below_gimbal_m", "foot_radius_m"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not v > 0.0:
                raise ConfigError(f"legs6.{name} = {v!r}: must be a finite number > 0")

    @classmethod
    def from_scenario(cls, scenario) -> "Legs6":
        g = scenario.geometry
        return cls(count=g.leg_count, span_m=g.leg_span_m, depth_below_gimbal_m=g.nozzle_length_m + g.foot_clearance_m)
