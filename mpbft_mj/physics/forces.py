"""The package's passive forces, compiled: what MuJoCo's ``mjcb_passive`` adds to ``qfrc_passive``
at every evaluation of the dynamics (four a step under RK4), beside MuJoCo's own.

Planar vehicle (a vertical slide and a pitch hinge through the centre of mass), the paper's
Eq. 2-5: the restoring moment ``-T l sin(theta)`` (``T`` the thrust decided at the last sample;
``theta`` with ``linearized``), the damping ``-C_q q``, the disturbance torques, the wind's normal
force moment at the centre of pressure, and the drag ``-1/2 rho w |w| C_D A`` on the slide with
``w`` the vertical speed through the air.

6-DOF vehicle (a free body, and with the physical gimbal a nozzle on two hinges): the thrust along
the nozzle at the gimbal point (the physical gimbal) or along the body axis with the paper's
moment in three dimensions ``T l (z_b x z_w)`` (the ideal torque), the damping on the pitch and
yaw rates, the disturbance torques about the pitch axis, the axial drag and the crossflow's normal
force at the centre of mass, and the part of it the wind changes at the centre of pressure.

The disturbances: steps and pulses held over each physics step at their value at the step's
start (RK4's last stage sits at ``t + h``: a jump there belongs to the next step; 1e-9 s puts an
onset on the grid at its step), ramps at the stage's time.
"""

from __future__ import annotations

import math

from ..compiled import law
from ..gnc.laws import minimum
from . import air

#: a disturbance slot: ``(start_s, magnitude_n_m, duration_s, kind)`` with kind 0 step, 1 pulse, 2 ramp
DIST_STEP, DIST_PULSE, DIST_RAMP = 0.0, 1.0, 2.0


@law
def jumps_n_m(dist, n, step_start_s):
    """The steps' and pulses' torque held over the physics step starting at ``step_start_s``, N m."""
    t = step_start_s + 1e-9
    total = 0.0
    for j in range(n):
        kind = dist[j, 3]
        if kind == DIST_RAMP:
            continue
        start, mag, dur = dist[j, 0], dist[j, 1], dist[j, 2]
        total = total + (0.0 if t < start else (0.0 if (kind == DIST_PULSE and t >= start + dur) else mag))
    return total


@law
def ramps_n_m(dist, n, t_s):
    """The ramps' torque at the stage time ``t_s``, N m."""
    ramp = 0.0
    for j in range(n):
        if dist[j, 3] != DIST_RAMP:
            continue
        start, mag, dur = dist[j, 0], dist[j, 1], dist[j, 2]
        ramp = ramp + (0.0 if t_s < start else mag * minimum(1.0, (t_s - start) / dur))
    return ramp


@law
def planar_aero_n_m(theta_rad, vz_m_s, wx_m_s, wz_m_s, rho, half_s, slope, cross, cop, still_air_moment):
    """The planar wind moment, N m: what the wind changes of the normal force's moment (all of it
    with ``still_air_moment``)."""
    m = air.normal_force_moment_n_m(theta_rad, 0.0 - wx_m_s, vz_m_s - wz_m_s, rho, half_s, slope, cross, cop)
    if still_air_moment:
        return m
    return m - air.normal_force_moment_n_m(theta_rad, 0.0, vz_m_s, rho, half_s, slope, cross, cop)


@law
def planar_pitch_n_m(native, thrust_arm_n_m, damping, linearized, theta_rad, q_rad_s):
    """MuJoCo's own generalised force on the hinge plus Eq. 3-5: the restoring moment of the
    actual thrust and the damping, N m."""
    return native - thrust_arm_n_m * (theta_rad if linearized else math.sin(theta_rad)) - damping * q_rad_s


@law
def planar_drag_n(native, half_cd_a, rho, w_m_s):
    """MuJoCo's own force on the slide plus Eq. 2's drag opposing the vertical velocity through
    the air, N."""
    return native - half_cd_a * rho * w_m_s * abs(w_m_s)


@law
def thrust_force(body_r, nozzle_r, ideal, thrust_n, gimbal_z_m):
    """The thrust's generalised force on the free joint, as a thrust motor on the gimbal point
    would give it: the force in the world frame and the torque about the body's x and y. The
    thrust acts along the nozzle's z (the body's with the ideal torque: its line passes through
    the origin, no torque) at ``(0, 0, gimbal_z_m)`` of the body frame: ``(0, 0, z_g) x (R^T F)``."""
    fx, fy, fz = thrust_n * nozzle_r[2], thrust_n * nozzle_r[5], thrust_n * nozzle_r[8]
    if ideal:
        return fx, fy, fz, 0.0, 0.0
    bx = body_r[0] * fx + body_r[3] * fy + body_r[6] * fz
    by = body_r[1] * fx + body_r[4] * fy + body_r[7] * fz
    return fx, fy, fz, -gimbal_z_m * by, gimbal_z_m * bx


@law
def to_body(r, vx, vy, vz):
    """A world vector in body axes, ``R^T v`` (``r`` row-major, MuJoCo's ``xmat``)."""
    return (r[0] * vx + r[3] * vy + r[6] * vz, r[1] * vx + r[4] * vy + r[7] * vz,
            r[2] * vx + r[5] * vy + r[8] * vz)


@law
def six_normal_force(rel, own, rho, half_s, slope, cross, windy, drag, still_air_moment):
    """The 6-DOF crossflow's normal force ``((N_x, N_y) at the centre of mass, (M_x, M_y) the part
    the wind changes at the centre of pressure)``, body axes, N, from the velocity through the air
    ``rel`` and the vehicle's own ``own`` (both body axes). The vehicle's own crossflow through
    still air is drag on its sideways motion (with ``drag``) and acts at the centre of mass; of the
    wind only what it changes, ``N(v - w) - N(v)``, at the centre of pressure (all of ``N(v - w)``
    with ``still_air_moment``)."""
    if not windy:
        if not drag:
            return 0.0, 0.0, 0.0, 0.0
        ox, oy = air.normal_force_body(own[0], own[1], own[2], rho, half_s, slope, cross)
        return ox, oy, 0.0, 0.0
    ox, oy = air.normal_force_body(own[0], own[1], own[2], rho, half_s, slope, cross)
    nx, ny = air.normal_force_body(rel[0], rel[1], rel[2], rho, half_s, slope, cross)
    mx, my = (nx, ny) if still_air_moment else (nx - ox, ny - oy)
    if drag:  # the vehicle's own crossflow at the centre of mass (0 more where the wind's acts whole at the CoP)
        return (mx + (0.0 if still_air_moment else ox)), (my + (0.0 if still_air_moment else oy)), mx, my
    return mx, my, mx, my
