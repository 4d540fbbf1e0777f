"""The planar vehicle (the paper's model: a vertical slide and a pitch hinge through the centre of
mass) in MuJoCo's callbacks, compiled: its passive forces at every evaluation and its control
sample, for every vehicle of a batch.

:func:`passive` is MuJoCo's ``mjcb_passive``: the stage count, and per flying vehicle the air over
the step and the held disturbance at each step's first evaluation, the watch for a landing's first
contact, and the forces of :mod:`mpbft_mj.physics.forces`. :func:`control` is ``mjcb_control``: at
the first evaluation of a sample's step it reads each vehicle's state into the flight computer's
measurement row, stops the vehicles outside their envelope or (pitch steps) at the ground, runs
the flight computer (:func:`mpbft_mj.gnc.computer.sample`), applies its command (``ctrl``; the
thrust's restoring moment in this evaluation's passive forces too, so the step starts with it),
records the sample's row, and sets the burning body's mass for the period (then MuJoCo's position
and velocity stages of this evaluation run again with it, :func:`~.plant.remass`). The command holds over
the period: MuJoCo calls ``mjcb_control`` at every evaluation, and it acts only at a sample.
"""

from __future__ import annotations

import functools
import math

from numba import cfunc, types

from ..compiled import f64, f64_2d, i32, i64, law, layout
from ..gnc import computer as gc
from . import air, forces
from .plant import (BLOCK, CH, PARK_ALTITUDE_M, REASON_DIVERGED, REASON_ENDED, REASON_GROUND, VP, VS, _f64_3d,
                    _i64_2d, after_touchdown, available, computer_arrays, contact, deplete, header,
                    mid_period_mass, record, remass, set_body_mass, stage_of, stop, watch_touchdown)

#: a planar vehicle's indices: the slide's and the hinge's positions and degrees of freedom, the
#: thrust and gimbal actuators, the body
IX = layout("IX", ("z_qpos", "th_qpos", "z_dof", "th_dof", "ctrl_thrust", "ctrl_tvc", "body"))


@law
def _passive_vehicle(blk, t_stage, stage, i, qpos, qvel, qfrc, ix, vp, vs, wind_p, wind_s, dist, table, noise,
                     cursor, feet, feet_body):
    iz, ith, izd, ithd = ix[IX.z_qpos], ix[IX.th_qpos], ix[IX.z_dof], ix[IX.th_dof]
    z, th, vz, q = qpos[iz], qpos[ith], qvel[izd], qvel[ithd]
    windy = vp[VP.windy] != 0.0
    if stage == 0:
        step = blk[BLOCK.step]
        t0 = step * vp[VP.h_s]  # the step's start on the grid
        if windy:  # the air over this step, from the state at its start
            vs[VS.air_x], vs[VS.air_z] = air.air_velocity_planar(wind_p, wind_s, noise[gc.DRYDEN_UW], cursor[3:4],
                                                                 vp[VP.h_s], t0, z, vz)
        if vp[VP.n_dist] > 0:
            vs[VS.dist_held] = forces.jumps_n_m(dist, int(vp[VP.n_dist]), t0)
        vs[VS.native_0], vs[VS.native_1] = qfrc[izd], qfrc[ithd]
        watch_touchdown(blk, vp, vs, feet, feet_body, qpos[iz:iz + 2], qvel[izd:izd + 2], t_stage, step)
    pitch_force(vp, vs, qfrc, ithd, th, q, z, vz, table, dist, t_stage, qfrc[ithd])
    if vp[VP.drag] != 0.0:
        rho = air.density(table, z + vp[VP.site_elevation_m])
        w = vz - vs[VS.air_z] if windy else vz
        qfrc[izd] = forces.planar_drag_n(qfrc[izd], vp[VP.half_cd_a], rho, w)


@law
def pitch_force(vp, vs, qfrc, ithd, th, q, z, vz, table, dist, t_stage, native):
    """The hinge's generalised force: ``native`` (MuJoCo's own) plus the restoring moment, the
    damping, the disturbances and the wind's moment."""
    f = forces.planar_pitch_n_m(native, vs[VS.thrust_arm_n_m], vp[VP.damping], vp[VP.linearized] != 0.0, th, q)
    if vp[VP.n_dist] > 0:
        held = vs[VS.dist_held]
        f = f + (held + forces.ramps_n_m(dist, int(vp[VP.n_dist]), t_stage) if vp[VP.has_ramps] != 0.0 else held)
    if vp[VP.windy] != 0.0:
        rho = air.density(table, z + vp[VP.site_elevation_m])
        f = f + forces.planar_aero_n_m(th, vz, vs[VS.air_x], vs[VS.air_z], rho, vp[VP.half_s], vp[VP.slope],
                                       vp[VP.cross], vp[VP.cop_m], vp[VP.still_air] != 0.0)
    qfrc[ithd] = f


@functools.lru_cache(maxsize=None)
def _callbacks(time_offset: int, userdata_offset: int):
    """:func:`make_callbacks`, once per layout (the same objects for every flight)."""
    return make_callbacks(time_offset, userdata_offset)


def make_callbacks(time_offset: int, userdata_offset: int):
    """The planar vehicle's compiled ``(passive, control)`` callbacks for this MuJoCo's ``mjData``
    layout (:func:`mpbft_mj.physics.abi.data_layout`; the offsets are constants of the compiled
    code, one cached build per layout)."""
    t_off, ud_off = time_offset, userdata_offset

    @cfunc(types.void(types.intp, types.intp), cache=True, error_model="numpy")
    def passive(m, d):
        blk = header(d, ud_off)
        if blk.shape[0] == 0:
            return
        stage = -1 if blk[BLOCK.repeat] != 0 else stage_of(blk)  # -1: an evaluation done again (remass)
        t_stage = f64(d + t_off, 1)[0]
        n = blk[BLOCK.n]
        qpos, qvel = f64(blk[BLOCK.qpos], blk[BLOCK.nq]), f64(blk[BLOCK.qvel], blk[BLOCK.nv])
        qfrc = f64(blk[BLOCK.qfrc], blk[BLOCK.nv])
        ix = _i64_2d(blk[BLOCK.ix], n, blk[BLOCK.nix])
        vp, vs = f64_2d(blk[BLOCK.vp], n, len(VP)), f64_2d(blk[BLOCK.vs], n, len(VS))
        wind_p, wind_s = f64_2d(blk[BLOCK.wind_p], n, len(air.WIND_P)), f64_2d(blk[BLOCK.wind_s], n, len(air.WIND_S))
        dist = _f64_3d(blk[BLOCK.dist], n, blk[BLOCK.maxdist], 4)
        table = f64(blk[BLOCK.density], blk[BLOCK.ndensity])
        noise = _f64_3d(blk[BLOCK.c_noise], n, gc.NOISE_STREAMS, blk[BLOCK.noise_cap])
        cursor = _i64_2d(blk[BLOCK.c_cursor], n, gc.NOISE_STREAMS)
        feet, feet_body = _i64_2d(blk[BLOCK.feet], n, blk[BLOCK.maxfeet]), _i64_2d(blk[BLOCK.feet_body], n,
                                                                                  blk[BLOCK.maxfeet])
        for i in range(n):
            if vs[i, VS.active] != 0.0:
                _passive_vehicle(blk, t_stage, stage, i, qpos, qvel, qfrc, ix[i], vp[i], vs[i], wind_p[i], wind_s[i],
                                 dist[i], table, noise[i], cursor[i], feet[i], feet_body[i])

    @cfunc(types.void(types.intp, types.intp), cache=True, error_model="numpy")
    def control(m, d):
        blk = header(d, ud_off)
        if blk.shape[0] == 0 or blk[BLOCK.cur_stage] != 0:
            return
        step, sub = blk[BLOCK.step], blk[BLOCK.substeps]
        if step % sub != 0 or step // sub >= blk[BLOCK.n_samples]:
            return
        sample_all(blk, step // sub, f64(d + t_off, 1)[0])
        remass(blk, m, d)

    return passive, control


@law
def views(blk):
    """The block's arrays the control sample works on, as one tuple."""
    n = blk[BLOCK.n]
    return (f64(blk[BLOCK.qpos], blk[BLOCK.nq]), f64(blk[BLOCK.qvel], blk[BLOCK.nv]),
            f64(blk[BLOCK.qfrc], blk[BLOCK.nv]), f64(blk[BLOCK.ctrl], blk[BLOCK.nu]),
            f64(blk[BLOCK.xquat], 4 * blk[BLOCK.nbody]), _i64_2d(blk[BLOCK.ix], n, blk[BLOCK.nix]),
            f64_2d(blk[BLOCK.vp], n, len(VP)), f64_2d(blk[BLOCK.vs], n, len(VS)),
            _f64_3d(blk[BLOCK.dist], n, blk[BLOCK.maxdist], 4), f64(blk[BLOCK.density], blk[BLOCK.ndensity]),
            _f64_3d(blk[BLOCK.trace], n, blk[BLOCK.n_samples], blk[BLOCK.ncols]),
            _f64_3d(blk[BLOCK.quat], n, blk[BLOCK.n_samples] if blk[BLOCK.record_quat] != 0 else 0, 4),
            i64(blk[BLOCK.cols], len(CH)), _i64_2d(blk[BLOCK.feet], n, blk[BLOCK.maxfeet]),
            _i64_2d(blk[BLOCK.feet_body], n, blk[BLOCK.maxfeet]), f64(blk[BLOCK.body_mass], blk[BLOCK.nbody]),
            f64(blk[BLOCK.body_inertia], 3 * blk[BLOCK.nbody]), f64(blk[BLOCK.dof_m0], blk[BLOCK.nv]),
            i32(blk[BLOCK.geom_conaffinity], blk[BLOCK.ngeom]), i32(blk[BLOCK.body_conaffinity], blk[BLOCK.nbody]),
            computer_arrays(blk))


@law
def sample_all(blk, k, t_stage):
    """Sample ``k`` of every vehicle of the block (the first evaluation of its step); a vehicle
    whose command Python decided (:func:`pre_sample`) was measured there already."""
    v = views(blk)
    vs = v[7]
    for i in range(blk[BLOCK.n]):
        if vs[i, VS.active] == 0.0:
            qpos, qvel, _, ctrl, _, ix, vp, _, _, _, _, _, _, feet, feet_body, _, _, _, geom_aff, body_aff, _ = v
            park(qpos, qvel, ctrl, ix[i])
            contact(vp[i], feet[i], feet_body[i], False, geom_aff, body_aff)
            continue
        if vs[i, VS.sampled_k] != k and not measure(v, i, k):
            continue
        if command(v, i, k, t_stage):
            blk[BLOCK.remass] = 1


@law
def pre_sample(blk, k):
    """Sample ``k``'s measurement of the vehicles whose command Python decides (a user's class,
    an external flight computer), before the step: their rows of the computer's ``meas`` and
    ``seen`` are then what the law is given. Returns how many still fly."""
    v = views(blk)
    vs, cfg = v[7], v[20][0]
    flying = 0
    for i in range(blk[BLOCK.n]):
        if vs[i, VS.active] != 0.0 and cfg[i, gc.CFG.law] == gc.LAW_PROVIDED:
            if measure(v, i, k):
                vs[i, VS.sampled_k] = k
                flying += 1
    return flying


@law
def measure(v, i, k):
    """Vehicle ``i``'s state at sample ``k`` into the computer's measurement row and what its
    software sees, after the period that ended (its propellant, a landing's run after touchdown);
    False when it stops here (out of its envelope, or a pitch step at the ground)."""
    qpos, qvel, _, _, _, ix, vp, vs, _, _, _, _, _, _, _, _, _, _, _, _, comp = v
    row_ix, row_p, row_s = ix[i], vp[i], vs[i]
    t = k * row_p[VP.period_s]
    th, z, q, vz = qpos[row_ix[IX.th_qpos]], qpos[row_ix[IX.z_qpos]], qvel[row_ix[IX.th_dof]], qvel[row_ix[IX.z_dof]]
    if k > 0:  # the period that just ended: its propellant, and a landing's run after touchdown
        deplete(row_p, row_s, t)
        after_touchdown(row_p, row_s, k, t, abs(math.degrees(th)))
    if not (abs(th) < 0.5 * math.pi and abs(q) < row_p[VP.q_max_rad_s]):
        stop(row_s, REASON_DIVERGED, t, th, q, vz)
        return False
    if row_p[VP.pitch_step] != 0.0 and z - row_p[VP.foot_depth_m] <= 0.0:
        stop(row_s, REASON_GROUND, t, th, q, vz)
        return False
    m = comp[14][i]
    m[gc.MEAS.t_s], m[gc.MEAS.theta_rad], m[gc.MEAS.q_rad_s] = t, th, q
    m[gc.MEAS.qw], m[gc.MEAS.z_m], m[gc.MEAS.vz_m_s] = 1.0, z, vz
    m[gc.MEAS.height_feet_m] = z - row_p[VP.foot_depth_m]
    m[gc.MEAS.mass_kg], m[gc.MEAS.thrust_n] = row_s[VS.mass_kg], row_s[VS.thrust_n]
    m[gc.MEAS.available] = 1.0 if available(row_p, row_s) else 0.0
    gc.sense_vehicle(comp, i, k)
    return True


@law
def command(v, i, k, t_stage):
    """Vehicle ``i``'s command at sample ``k`` applied (``ctrl``; this first evaluation's hinge
    force with the thrust just decided, so the step starts with it), its row recorded, the
    burning body's mass set for the period (True then: the caller has the evaluation's mass-dependent
    stages done again, :func:`mpbft_mj.physics.plant.remass`); a landing's run may end with this sample."""
    (qpos, qvel, qfrc, ctrl, xquat, ix, vp, vs, dist, table, trace, quat, cols, _, _, body_mass, body_inertia, dof_m0,
     _, _, comp) = v
    row_ix, row_p, row_s = ix[i], vp[i], vs[i]
    t = k * row_p[VP.period_s]
    ith, iz, ithd, izd = row_ix[IX.th_qpos], row_ix[IX.z_qpos], row_ix[IX.th_dof], row_ix[IX.z_dof]
    th, z, q, vz = qpos[ith], qpos[iz], qvel[ithd], qvel[izd]
    gc.command_vehicle(comp, i, t)
    c = comp[16][i]
    delta, thrust = c[gc.CMD.gimbal_pitch_rad], c[gc.CMD.thrust_n]
    row_s[VS.thrust_n] = thrust
    row_s[VS.thrust_arm_n_m] = thrust * row_p[VP.arm_m]  # T l of the restoring moment, held with the thrust
    scale = thrust / row_p[VP.thrust_nominal_n]  # the gimbal moment scales with the thrust it deflects
    ctrl[row_ix[IX.ctrl_tvc]] = delta * scale
    ctrl[row_ix[IX.ctrl_thrust]] = thrust
    pitch_force(row_p, row_s, qfrc, ithd, th, q, z, vz, table, dist[i], t_stage, row_s[VS.native_1])
    _record(trace[i], cols, quat[i], k, t, th, q, z, vz, delta, thrust, scale, row_p, row_s, comp[15][i], c, table,
            xquat, row_ix[IX.body], quat.shape[1] > 0)
    row_s[VS.rows] = k + 1
    if 0.0 <= row_s[VS.settle_k] <= k:  # a landing's run ends with this sample
        stop(row_s, REASON_ENDED, t, th, q, vz)
    elif row_p[VP.isp_g0] > 0.0:
        set_body_mass(row_p, body_mass, body_inertia, dof_m0, row_ix[IX.body], row_ix[IX.z_dof:IX.th_dof + 1],
                      mid_period_mass(row_p, row_s))
        return True
    return False


@law
def _record(tr, cols, quat, k, t, th, q, z, vz, delta, thrust, scale, vp, vs, seen, c, table, xquat, body,
            record_quat):
    """Sample ``k``'s row: every channel of :data:`mpbft_mj.trace.CHANNELS` the planar vehicle has."""
    limit = vp[VP.gimbal_limit_rad]
    nozzle = limit if delta > limit else (-limit if delta < -limit else delta)
    aero = 0.0
    if vp[VP.windy] != 0.0:
        rho = air.density(table, z + vp[VP.site_elevation_m])
        aero = forces.planar_aero_n_m(th, vz, vs[VS.air_x], vs[VS.air_z], rho, vp[VP.half_s], vp[VP.slope],
                                      vp[VP.cross], vp[VP.cop_m], vp[VP.still_air] != 0.0)
    record(tr, cols, k, CH.t_s, t)
    record(tr, cols, k, CH.theta_rad, th)
    record(tr, cols, k, CH.theta_ref_rad, seen[gc.SEEN.ref_pitch_rad])
    record(tr, cols, k, CH.q_rad_s, q)
    record(tr, cols, k, CH.u_rad, c[gc.CMD.u_rad])
    record(tr, cols, k, CH.moment_n_m, vp[VP.k_delta] * delta * scale)
    record(tr, cols, k, CH.altitude_m, z)
    record(tr, cols, k, CH.vz_m_s, vz)
    record(tr, cols, k, CH.theta_meas_rad, seen[gc.SEEN.theta_rad])
    record(tr, cols, k, CH.delta_rad, delta)
    record(tr, cols, k, CH.nozzle_rad, nozzle)
    record(tr, cols, k, CH.p_term_rad, c[gc.CMD.p_term_rad])
    record(tr, cols, k, CH.i_term_rad, c[gc.CMD.i_term_rad])
    record(tr, cols, k, CH.d_term_rad, c[gc.CMD.d_term_rad])
    record(tr, cols, k, CH.thrust_n, thrust)
    record(tr, cols, k, CH.mass_kg, vs[VS.mass_kg])
    record(tr, cols, k, CH.wind_x_m_s, vs[VS.air_x])
    record(tr, cols, k, CH.wind_z_m_s, vs[VS.air_z])
    record(tr, cols, k, CH.aero_moment_n_m, aero)
    record(tr, cols, k, CH.link_round_trip_s, c[gc.CMD.link_round_trip_s])
    record(tr, cols, k, CH.link_status, c[gc.CMD.link_status])
    if record_quat:
        for j in range(4):
            quat[k, j] = xquat[4 * body + j]


@law
def park(qpos, qvel, ctrl, ix):
    """A stopped vehicle held upright, at rest and unpowered, high above the ground."""
    qpos[ix[IX.z_qpos]] = PARK_ALTITUDE_M
    qpos[ix[IX.th_qpos]] = 0.0
    qvel[ix[IX.z_dof]] = 0.0
    qvel[ix[IX.th_dof]] = 0.0
    ctrl[ix[IX.ctrl_thrust]] = 0.0
    ctrl[ix[IX.ctrl_tvc]] = 0.0
