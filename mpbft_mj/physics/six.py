"""The 6-DOF vehicle (a free rigid body; with the physical thrust-force gimbal a nozzle on two
hinges driven by servos, :mod:`mpbft_mj.physics.model6`) in MuJoCo's callbacks, compiled, for every
vehicle of a batch: its passive forces (:mod:`mpbft_mj.physics.forces`) at every evaluation, and
its control sample (the attitude quaternion, body rates, position and velocity into the flight
computer's measurement; the gimbal pitch and yaw, the roll torque and the thrust applied to the
chosen gimbal): ``passive_vehicle``, ``measure``, ``command`` and ``park``, called by the
callbacks' shell (:mod:`.callbacks`). The shared machinery (the sample's clock, stops, mass, first
contact) is :mod:`.plant`'s; :mod:`.planar` is the same for the planar vehicle.
"""

from __future__ import annotations

import math

from ..compiled import law, layout
from ..gnc import computer as gc
from ..gnc.laws import maximum, minimum
from . import air, forces
from .contact import feet_contact, watch_touchdown
from .mass import set_vehicle_mass
from .plant import (BLOCK, CH, PARK_ALTITUDE_M, REASON_ENDED, VP, VS, cols_of, computer_of, ctrl_of, density_of,
                    dist_of, feet_body_of, feet_of, ix_of, qfrc_of, qpos_of, pre_sample_all, qvel_of, record, stop,
                    trace_of, vp_of, vs_of, wind_p_of, wind_s_of, xmat_of)
from .sampling import period_ended, record_attitude, record_computer, sense, stops_here

#: a 6-DOF vehicle's indices: its free joint's positions and degrees of freedom, the body and the
#: nozzle's body (the body's own with the ideal torque), the gimbal actuators (pitch, yaw), the
#: roll actuator, the nozzle's pitch hinge and both hinges' dofs (-1 with the ideal torque)
IX = layout("IX", ("qpos", "dof", "body", "nozzle_body", "g_pitch", "g_yaw", "roll", "g_qpos0", "g_qpos1",
                   "g_dof0", "g_dof1"))


@law
def _state(qpos, qvel, ix):
    a, b = ix[IX.qpos], ix[IX.dof]
    return (qpos[a + 3], qpos[a + 4], qpos[a + 5], qpos[a + 6], qvel[b + 3], qvel[b + 4], qvel[b + 5],
            qpos[a], qpos[a + 1], qpos[a + 2], qvel[b], qvel[b + 1], qvel[b + 2])


@law
def six_forces(vp, vs, ix, qpos, qvel, xmat, dist, table, t_stage):
    """The passive generalised force on the free joint, added to MuJoCo's own: the force in the
    world frame and the torques about the body's x and y (none about its long axis)."""
    w, x, y, z, wx, wy, _, px, py, pz, vx, vy, vz = _state(qpos, qvel, ix)
    ideal = vp[VP.ideal] != 0.0
    ib, inz = ix[IX.body], ix[IX.nozzle_body]
    body_r = xmat[9 * ib:9 * ib + 9]
    nozzle_r = body_r if ideal else xmat[9 * inz:9 * inz + 9]
    damping = vp[VP.damping]
    tx = -damping * wx
    ty = -damping * wy
    if ideal:  # Eq. 4 in 3-D: T l (z_b x z_w), z_w in body axes = the rotation's third row
        tl = vs[VS.thrust_arm_n_m]
        tx = tx - tl * (2.0 * (y * z + w * x))
        ty = ty + tl * (2.0 * (x * z - w * y))
    if vp[VP.n_dist] > 0:  # about the pitch axis (-y)
        held = vs[VS.dist_held]
        ty = ty - (held + forces.ramps_n_m(dist, int(vp[VP.n_dist]), t_stage) if vp[VP.has_ramps] != 0.0 else held)
    density = air.density(table, pz + vp[VP.site_elevation_m])
    windy = vp[VP.windy] != 0.0
    own = forces.to_body(body_r, vx, vy, vz)
    rel = forces.to_body(body_r, vx - vs[VS.air_x], vy - vs[VS.air_y], vz - vs[VS.air_z]) if windy else own
    drag = vp[VP.drag] != 0.0
    nx, ny, mx, my = forces.six_normal_force(rel, own, density, vp[VP.half_s], vp[VP.slope], vp[VP.cross], windy,
                                             drag, vp[VP.still_air] != 0.0)
    nz = -vp[VP.half_cd_a] * density * rel[2] * abs(rel[2]) if drag else 0.0
    thrust = vs[VS.thrust_n]
    fx = fy = fz = 0.0
    if ideal:
        nz = nz + thrust
    else:  # the thrust along the nozzle at the gimbal point; the normal force at the vehicle's CoM
        fx, fy, fz, ux, uy = forces.thrust_force(body_r, nozzle_r, False, thrust, vp[VP.gimbal_z_m])
        tx, ty = tx + ux, ty + uy
        c0 = vp[VP.c0_m]
        tx, ty = tx + c0 * ny, ty - c0 * nx
    gx = body_r[0] * nx + body_r[1] * ny + body_r[2] * nz
    gy = body_r[3] * nx + body_r[4] * ny + body_r[5] * nz
    gz = body_r[6] * nx + body_r[7] * ny + body_r[8] * nz
    if not ideal:
        gx, gy, gz = gx + fx, gy + fy, gz + fz
    if windy:  # the part the wind changes, at the centre of pressure cop below the centre of mass
        cop = vp[VP.cop_m]
        tx, ty = tx + cop * my, ty - cop * mx
    return gx, gy, gz, tx, ty


@law
def _apply_forces(vs, ix, qfrc, f):
    b = ix[IX.dof]
    for j in range(5):
        qfrc[b + j] = vs[VS.native_0 + j] + f[j]


@law
def passive_vehicle(blk, i, stage, t_stage):
    """Vehicle ``i``'s passive forces at this evaluation (``stage`` 0 also takes the step's start,
    :func:`step_start`; -2: the first evaluation of a step whose start was taken before it, and
    -1 an evaluation done again: forces only)."""
    qfrc, ix, vs = qfrc_of(blk), ix_of(blk)[i], vs_of(blk)[i]
    b = ix[IX.dof]
    if stage == 0:
        step_start(blk, i, t_stage)
    for j in range(6):
        vs[VS.native_0 + j] = qfrc[b + j]
    _apply_forces(vs, ix, qfrc, six_forces(vp_of(blk)[i], vs, ix, qpos_of(blk), qvel_of(blk), xmat_of(blk),
                                           dist_of(blk)[i], density_of(blk), t_stage))


@law
def step_start(blk, i, t_stage):
    """Vehicle ``i`` at the start of a physics step (``blk[BLOCK.step]``, at ``t_stage``): the air
    over the step from the state at its start, the disturbance held over it, and the contact watch."""
    qpos, qvel = qpos_of(blk), qvel_of(blk)
    ix, vp, vs = ix_of(blk)[i], vp_of(blk)[i], vs_of(blk)[i]
    a, b = ix[IX.qpos], ix[IX.dof]
    t0 = blk[BLOCK.step] * vp[VP.h_s]
    if vp[VP.windy] != 0.0:
        cb = computer_of(blk)
        noise, cursor = gc.noise_of(cb)[i], gc.cursor_of(cb)[i]
        vs[VS.air_x], vs[VS.air_y], vs[VS.air_z] = air.air_velocity_3d(
            wind_p_of(blk)[i], wind_s_of(blk)[i], noise[gc.DRYDEN_UW], cursor[3:4], noise[gc.DRYDEN_V],
            cursor[4:5], vp[VP.h_s], t0, qpos[a + 2], qvel[b], qvel[b + 1], qvel[b + 2])
    if vp[VP.n_dist] > 0:
        vs[VS.dist_held] = forces.jumps_n_m(dist_of(blk)[i], int(vp[VP.n_dist]), t0)
    watch_touchdown(blk, vp, vs, feet_of(blk)[i], feet_body_of(blk)[i], qpos[a:a + 7], qvel[b:b + 6], t_stage,
                    blk[BLOCK.step])


@law
def pitch_of(w, x, y, z):
    """Pitch (about -y, the package's first Euler angle) of a quaternion: ``atan2(-R[0, 2], R[2, 2])``."""
    return math.atan2(-2.0 * (x * z + w * y), 1.0 - 2.0 * (x * x + y * y))


@law
def tilt_deg(x, y):
    """The long axis' tilt from the vertical of a unit quaternion, deg."""
    return math.degrees(math.acos(maximum(-1.0, minimum(1.0, 1.0 - 2.0 * (x * x + y * y)))))


@law
def rotation(w, x, y, z):
    """The rotation matrix of a unit quaternion, row-major (MuJoCo's ``mju_quat2Mat`` formula)."""
    ww, xx, yy, zz = w * w, x * x, y * y, z * z
    return (ww + xx - yy - zz, 2.0 * (x * y - w * z), 2.0 * (x * z + w * y),
            2.0 * (x * y + w * z), ww - xx + yy - zz, 2.0 * (y * z - w * x),
            2.0 * (x * z - w * y), 2.0 * (y * z + w * x), ww - xx - yy + zz)


@law
def pre_sample(blk, k):
    """:func:`mpbft_mj.physics.plant.pre_sample_all` with this kind's measurement; how many still fly."""
    return pre_sample_all(blk, k, measure)


@law
def _com(vp, w, x, y, z, px, py, pz):
    """The vehicle's centre of mass: ``c0`` below the body's frame origin along the long axis."""
    c0 = vp[VP.c0_m]
    if c0 == 0.0:
        return px, py, pz
    return px - c0 * 2.0 * (x * z + w * y), py - c0 * 2.0 * (y * z - w * x), pz - c0 * (1.0 - 2.0 * (x * x + y * y))


@law
def measure(blk, i, k):
    """Vehicle ``i``'s state at sample ``k`` into the computer's measurement row and what its
    software sees (:func:`mpbft_mj.physics.planar.measure`'s 6-DOF twin)."""
    qpos, qvel = qpos_of(blk), qvel_of(blk)
    row_ix, row_p, row_s = ix_of(blk)[i], vp_of(blk)[i], vs_of(blk)[i]
    t = k * row_p[VP.period_s]
    w, x, y, z, wx, wy, wz, px, py, pz, vx, vy, vz = _state(qpos, qvel, row_ix)
    th = pitch_of(w, x, y, z)
    q = -wy
    period_ended(row_p, row_s, k, t, tilt_deg(x, y))
    tilt_cos = 1.0 - 2.0 * (x * x + y * y)  # the body axis' vertical component
    rate = math.sqrt(wx * wx + wy * wy + wz * wz)
    if stops_here(row_p, row_s, tilt_cos > 0.0 and rate < row_p[VP.q_max_rad_s], t, th, q, vz, pz):
        return False
    cx, cy, cz = _com(row_p, w, x, y, z, px, py, pz)
    m = gc.meas_of(computer_of(blk))[i]
    m[gc.MEAS.qw], m[gc.MEAS.qx], m[gc.MEAS.qy], m[gc.MEAS.qz] = w, x, y, z
    m[gc.MEAS.wx_rad_s], m[gc.MEAS.wy_rad_s], m[gc.MEAS.wz_rad_s] = wx, wy, wz
    m[gc.MEAS.x_m], m[gc.MEAS.y_m], m[gc.MEAS.z_m] = cx, cy, cz
    m[gc.MEAS.vx_m_s], m[gc.MEAS.vy_m_s] = vx, vy
    sense(blk, i, k, t, th, q, vz, pz)
    return True


@law
def command(blk, i, k, t_stage):
    """Vehicle ``i``'s command at sample ``k`` applied to the chosen gimbal (``ctrl``; this first
    evaluation's passive forces with the thrust just decided), its row recorded, the burning
    body's mass set for the period (True then, as :func:`mpbft_mj.physics.planar.command`)."""
    qpos, qvel, qfrc, ctrl = qpos_of(blk), qvel_of(blk), qfrc_of(blk), ctrl_of(blk)
    row_ix, row_p, row_s = ix_of(blk)[i], vp_of(blk)[i], vs_of(blk)[i]
    t = k * row_p[VP.period_s]
    w, x, y, z, wx, wy, wz, px, py, pz, vx, vy, vz = _state(qpos, qvel, row_ix)
    th, q = pitch_of(w, x, y, z), -wy
    cx, cy, cz = _com(row_p, w, x, y, z, px, py, pz)
    cb = computer_of(blk)
    gc.command_vehicle(cb, i, t)
    c = gc.cmd_of(cb)[i]
    delta, delta_yaw, thrust = c[gc.CMD.gimbal_pitch_rad], c[gc.CMD.gimbal_yaw_rad], c[gc.CMD.thrust_n]
    limit_roll = row_p[VP.roll_limit_n_m]
    roll = minimum(maximum(c[gc.CMD.roll_torque_n_m], -limit_roll), limit_roll)
    row_s[VS.thrust_n] = thrust
    row_s[VS.thrust_arm_n_m] = thrust * row_p[VP.arm_m]
    scale = thrust / row_p[VP.thrust_nominal_n]
    limit = row_p[VP.gimbal_limit_rad]
    if row_p[VP.ideal] != 0.0:
        ctrl[row_ix[IX.g_pitch]] = row_p[VP.k_delta] * delta * scale
        ctrl[row_ix[IX.g_yaw]] = row_p[VP.k_delta] * delta_yaw * scale
        nozzle = limit if delta > limit else (-limit if delta < -limit else delta)
        moment = row_p[VP.k_delta] * delta * scale
    else:  # the servos' targets (MuJoCo clamps them to the travel) and the thrust along the nozzle
        ctrl[row_ix[IX.g_pitch]] = delta
        ctrl[row_ix[IX.g_yaw]] = delta_yaw
        nozzle = qpos[row_ix[IX.g_qpos0]]
        moment = thrust * -row_p[VP.gimbal_z_m] * math.sin(nozzle)
    ctrl[row_ix[IX.roll]] = roll
    if blk[BLOCK.before] == 0:  # (taken before the step, its first evaluation computes the forces itself)
        _apply_forces(row_s, row_ix, qfrc, six_forces(row_p, row_s, row_ix, qpos, qvel, xmat_of(blk), dist_of(blk)[i],
                                                      density_of(blk), t_stage))
    _record(blk, i, k, t, th, q, w, x, y, z, wx, wz, cx, cy, cz, pz, vx, vy, vz, delta, delta_yaw, nozzle, moment, roll,
            thrust, c)
    row_s[VS.rows] = k + 1
    if 0.0 <= row_s[VS.settle_k] <= k:
        stop(row_s, REASON_ENDED, t, th, q, vz)
    elif row_p[VP.isp_g0] > 0.0:
        set_vehicle_mass(blk, i, row_ix[IX.body], row_ix[IX.dof])
        return True
    return False


@law
def _record(blk, i, k, t, th, q, w, x, y, z, wx, wz, cx, cy, cz, pz, vx, vy, vz, delta, delta_yaw, nozzle, moment, roll,
            thrust, c):
    """Sample ``k``'s row: every channel of :data:`mpbft_mj.trace.CHANNELS`."""
    vp, vs = vp_of(blk)[i], vs_of(blk)[i]
    tr, cols, table = trace_of(blk)[i], cols_of(blk), density_of(blk)
    aero = 0.0
    if vp[VP.windy] != 0.0:  # the normal force's pitch moment (about -y) at the sample
        r = rotation(w, x, y, z)
        rel = forces.to_body(r, vx - vs[VS.air_x], vy - vs[VS.air_y], vz - vs[VS.air_z])
        own = forces.to_body(r, vx, vy, vz)
        rho = air.density(table, pz + vp[VP.site_elevation_m])
        _, _, mx, _ = forces.six_normal_force(rel, own, rho, vp[VP.half_s], vp[VP.slope], vp[VP.cross], True,
                                              vp[VP.drag] != 0.0, vp[VP.still_air] != 0.0)
        aero = vp[VP.cop_m] * mx
    psi = math.asin(minimum(maximum(2.0 * (w * x - y * z), -1.0), 1.0))
    phi = math.atan2(2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z))
    record(tr, cols, k, CH.t_s, t)
    record(tr, cols, k, CH.theta_rad, th)
    record(tr, cols, k, CH.q_rad_s, q)
    record(tr, cols, k, CH.moment_n_m, moment)
    record(tr, cols, k, CH.altitude_m, cz)
    record(tr, cols, k, CH.vz_m_s, vz)
    record(tr, cols, k, CH.delta_rad, delta)
    record(tr, cols, k, CH.nozzle_rad, nozzle)
    record(tr, cols, k, CH.thrust_n, thrust)
    record(tr, cols, k, CH.mass_kg, vs[VS.mass_kg])
    record(tr, cols, k, CH.wind_x_m_s, vs[VS.air_x] + 0.0)
    record(tr, cols, k, CH.wind_z_m_s, vs[VS.air_z] + 0.0)
    record(tr, cols, k, CH.aero_moment_n_m, aero)
    record(tr, cols, k, CH.psi_rad, psi)
    record(tr, cols, k, CH.phi_rad, phi)
    record(tr, cols, k, CH.yaw_rate_rad_s, wx)
    record(tr, cols, k, CH.roll_rate_rad_s, wz)
    record(tr, cols, k, CH.roll_torque_n_m, roll)
    record(tr, cols, k, CH.x_m, cx)
    record(tr, cols, k, CH.y_m, cy)
    record(tr, cols, k, CH.vx_m_s, vx)
    record(tr, cols, k, CH.vy_m_s, vy)
    record(tr, cols, k, CH.wind_y_m_s, vs[VS.air_y] + 0.0)
    record(tr, cols, k, CH.delta_yaw_rad, delta_yaw)
    record_computer(blk, i, tr, cols, k, c)
    record_attitude(blk, i, k, ix_of(blk)[i, IX.body])


@law
def park(blk, i):
    """A stopped vehicle held upright at rest, high above the ground, its nozzle centred, its
    gimbal and roll commands off (its thrust is off already: it has no passive forces), its feet
    out of contact detection."""
    qpos, qvel, ctrl, ix = qpos_of(blk), qvel_of(blk), ctrl_of(blk), ix_of(blk)[i]
    a, b = ix[IX.qpos], ix[IX.dof]
    qpos[a + 2] = PARK_ALTITUDE_M
    qpos[a + 3], qpos[a + 4], qpos[a + 5], qpos[a + 6] = 1.0, 0.0, 0.0, 0.0
    for j in range(6):
        qvel[b + j] = 0.0
    for g in (IX.g_qpos0, IX.g_qpos1):
        if ix[g] >= 0:
            qpos[ix[g]] = 0.0
    for g in (IX.g_dof0, IX.g_dof1):
        if ix[g] >= 0:
            qvel[ix[g]] = 0.0
    ctrl[ix[IX.roll]] = 0.0
    ctrl[ix[IX.g_pitch]] = 0.0
    ctrl[ix[IX.g_yaw]] = 0.0
    feet_contact(blk, i, False)
