"""The records that cross the seam between the plant and the flight software: the
:class:`Measurement` a law is given at each control sample and the :class:`Command` the flight
computer decides (SI units, world frame z up). Shaped for the 6-DOF vehicle; the planar one fills
the pitch subset. No MuJoCo here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol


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
        theta_ref_rad, psi_ref_rad, phi_ref_rad: the commanded pitch, yaw and roll at this
            sample, rad (yaw and roll 0 for the planar vehicle).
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
    theta_ref_rad: float = 0.0
    psi_ref_rad: float = 0.0
    phi_ref_rad: float = 0.0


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


class AttitudeLaw(Protocol):
    """The one interface of an attitude law that Python samples once per control period: a
    user's class (:class:`~mpbft_mj.gnc.controllers.PythonLaw` adapts its documented
    ``step(t_s, measurement, reference)``), an external flight computer
    (:class:`~mpbft_mj.gnc.controllers.ExternalLaw`), and the built-in PID and state-space laws
    through their handles (:class:`~mpbft_mj.gnc.handles.PID`,
    :class:`~mpbft_mj.gnc.handles.StateSpaceLaw`), which call the compiled law the flight
    computer flies inside MuJoCo.

    The flight computer then takes the command through the same actuator and throttle as the
    built-in laws (:mod:`mpbft_mj.gnc.computer`).
    """

    def reset(self) -> None:
        """Forget all state (called before each flight)."""

    def step(self, t_s: float, measurement: Measurement) -> Command:
        """The command at sample time ``t_s`` (s) for ``measurement`` (as the flight software sees
        it, with the commanded attitude): ``u_rad`` (the pitch gimbal command before the actuator,
        rad), ``u_yaw_rad`` (rad) and ``roll_torque_n_m`` (N m) for the 6-DOF vehicle, ``thrust_n``
        (N; NaN: the bench's throttle law decides), and an external computer's link
        (``link_round_trip_s``, s; ``link_status``; NaN otherwise)."""
