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

from ..compiled import build_once, f64, law, layout
from ..gnc import computer as gc
from . import air, forces
from .contact import after_touchdown, feet_contact, watch_touchdown
from .mass import available, deplete, remass, set_vehicle_mass
from .plant import (BLOCK, CH, PARK_ALTITUDE_M, REASON_DIVERGED, REASON_ENDED, REASON_GROUND, VP, VS, cols_of,
                    computer_of, ctrl_of, density_of, dist_of, feet_body_of, feet_of, header, ix_of, qfrc_of, qpos_of,
                    quat_of, qvel_of, record, stage_of, stop, trace_of, vp_of, vs_of, wind_p_of, wind_s_of, xquat_of)

#: a planar vehicle's indices: the slide's and the hinge's positions and degrees of freedom, the
#: thrust and gimbal actuators, the body
IX = layout("IX", ("z_qpos", "th_qpos", "z_dof", "th_dof", "ctrl_thrust", "ctrl_tvc", "body"))


@law
def _passive_vehicle(blk, i, stage, t_stage):
    """Vehicle ``i``'s passive forces at this evaluation (``stage`` 0: the step's first, which also
    takes the air over the step, the held disturbance and the watch for a landing's first contact;
    -1: an evaluation done again, forces only)."""
    qpos, qvel, qfrc = qpos_of(blk), qvel_of(blk), qfrc_of(blk)
    ix, vp, vs = ix_of(blk)[i], vp_of(blk)[i], vs_of(blk)[i]
    iz, ith, izd, ithd = ix[IX.z_qpos], ix[IX.th_qpos], ix[IX.z_dof], ix[IX.th_dof]
    z, th, vz, q = qpos[iz], qpos[ith], qvel[izd], qvel[ithd]
    windy = vp[VP.windy] != 0.0
    dist = dist_of(blk)[i]
    if stage == 0:
        step = blk[BLOCK.step]
        t0 = step * vp[VP.h_s]  # the step's start on the grid
        if windy:  # the air over this step, from the state at its start
            cb = computer_of(blk)
            vs[VS.air_x], vs[VS.air_z] = air.air_velocity_planar(wind_p_of(blk)[i], wind_s_of(blk)[i],
                                                                 gc.noise_of(cb)[i, gc.DRYDEN_UW],
                                                                 gc.cursor_of(cb)[i, 3:4], vp[VP.h_s], t0, z, vz)
        if vp[VP.n_dist] > 0:
            vs[VS.dist_held] = forces.jumps_n_m(dist, int(vp[VP.n_dist]), t0)
        vs[VS.native_0], vs[VS.native_1] = qfrc[izd], qfrc[ithd]
        watch_touchdown(blk, vp, vs, feet_of(blk)[i], feet_body_of(blk)[i], qpos[iz:iz + 2], qvel[izd:izd + 2],
                        t_stage, step)
    table = density_of(blk)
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
    """The compiled ``(passive, control)`` callbacks for this MuJoCo's ``mjData`` layout
    (:func:`mpbft_mj.physics.abi.data_layout`; the offsets are constants of the compiled code, one
    cached build per layout), the same objects for every flight. Compiled the first time in two
    processes at once (:func:`mpbft_mj.compiled.build_once`)."""
    jobs = (lambda: make_passive(time_offset, userdata_offset), lambda: make_control(time_offset, userdata_offset))
    return build_once("planar", jobs)


def make_passive(time_offset: int, userdata_offset: int):
    """MuJoCo's ``mjcb_passive`` for this layout."""
    t_off, ud_off = time_offset, userdata_offset

    @cfunc(types.void(types.intp, types.intp), cache=True, error_model="numpy")
    def passive(m, d):
        blk = header(d, ud_off)
        if blk.shape[0] == 0:
            return
        stage = -1 if blk[BLOCK.repeat] != 0 else stage_of(blk)  # -1: an evaluation done again (remass)
        t_stage = f64(d + t_off, 1)[0]
        vs = vs_of(blk)
        for i in range(blk[BLOCK.n]):
            if vs[i, VS.active] != 0.0:
                _passive_vehicle(blk, i, stage, t_stage)

    return passive


def make_control(time_offset: int, userdata_offset: int):
    """MuJoCo's ``mjcb_control`` for this layout."""
    t_off, ud_off = time_offset, userdata_offset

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

    return control


@law
def sample_all(blk, k, t_stage):
    """Sample ``k`` of every vehicle of the block (the first evaluation of its step); a vehicle
    whose command Python decided (:func:`pre_sample`) was measured there already."""
    vs = vs_of(blk)
    for i in range(blk[BLOCK.n]):
        if vs[i, VS.active] == 0.0:
            park(blk, i)
            continue
        if vs[i, VS.sampled_k] != k and not measure(blk, i, k):
            continue
        if command(blk, i, k, t_stage):
            blk[BLOCK.remass] = 1


@law
def pre_sample(blk, k):
    """Sample ``k``'s measurement of the vehicles whose command Python decides (a user's class,
    an external flight computer), before the step: their rows of the computer's ``meas`` and
    ``seen`` are then what the law is given. Returns how many still fly."""
    vs, cfg = vs_of(blk), gc.cfg_of(computer_of(blk))
    flying = 0
    for i in range(blk[BLOCK.n]):
        if vs[i, VS.active] != 0.0 and cfg[i, gc.CFG.law] == gc.LAW_PROVIDED:
            if measure(blk, i, k):
                vs[i, VS.sampled_k] = k
                flying += 1
    return flying


@law
def measure(blk, i, k):
    """Vehicle ``i``'s state at sample ``k`` into the computer's measurement row and what its
    software sees, after the period that ended (its propellant, a landing's run after touchdown);
    False when it stops here (out of its envelope, or a pitch step at the ground)."""
    qpos, qvel = qpos_of(blk), qvel_of(blk)
    row_ix, row_p, row_s = ix_of(blk)[i], vp_of(blk)[i], vs_of(blk)[i]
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
    cb = computer_of(blk)
    m = gc.meas_of(cb)[i]
    m[gc.MEAS.t_s], m[gc.MEAS.theta_rad], m[gc.MEAS.q_rad_s] = t, th, q
    m[gc.MEAS.qw], m[gc.MEAS.z_m], m[gc.MEAS.vz_m_s] = 1.0, z, vz
    m[gc.MEAS.height_feet_m] = z - row_p[VP.foot_depth_m]
    m[gc.MEAS.mass_kg], m[gc.MEAS.thrust_n] = row_s[VS.mass_kg], row_s[VS.thrust_n]
    m[gc.MEAS.rho_kg_m3] = air.density(density_of(blk), z + row_p[VP.site_elevation_m])
    m[gc.MEAS.available] = 1.0 if available(row_p, row_s) else 0.0
    gc.sense_vehicle(cb, i, k)
    return True


@law
def command(blk, i, k, t_stage):
    """Vehicle ``i``'s command at sample ``k`` applied (``ctrl``; this first evaluation's hinge
    force with the thrust just decided, so the step starts with it), its row recorded, the
    burning body's mass set for the period (True then: the caller has the evaluation's mass-dependent
    stages done again, :func:`mpbft_mj.physics.mass.remass`); a landing's run may end with this sample."""
    qpos, qvel, qfrc, ctrl = qpos_of(blk), qvel_of(blk), qfrc_of(blk), ctrl_of(blk)
    row_ix, row_p, row_s = ix_of(blk)[i], vp_of(blk)[i], vs_of(blk)[i]
    t = k * row_p[VP.period_s]
    ith, iz, ithd, izd = row_ix[IX.th_qpos], row_ix[IX.z_qpos], row_ix[IX.th_dof], row_ix[IX.z_dof]
    th, z, q, vz = qpos[ith], qpos[iz], qvel[ithd], qvel[izd]
    cb = computer_of(blk)
    gc.command_vehicle(cb, i, t)
    c = gc.cmd_of(cb)[i]
    delta, thrust = c[gc.CMD.gimbal_pitch_rad], c[gc.CMD.thrust_n]
    row_s[VS.thrust_n] = thrust
    row_s[VS.thrust_arm_n_m] = thrust * row_p[VP.arm_m]  # T l of the restoring moment, held with the thrust
    scale = thrust / row_p[VP.thrust_nominal_n]  # the gimbal moment scales with the thrust it deflects
    ctrl[row_ix[IX.ctrl_tvc]] = delta * scale
    ctrl[row_ix[IX.ctrl_thrust]] = thrust
    table = density_of(blk)
    pitch_force(row_p, row_s, qfrc, ithd, th, q, z, vz, table, dist_of(blk)[i], t_stage, row_s[VS.native_1])
    _record(blk, i, k, t, th, q, z, vz, delta, thrust, scale, c)
    row_s[VS.rows] = k + 1
    if 0.0 <= row_s[VS.settle_k] <= k:  # a landing's run ends with this sample
        stop(row_s, REASON_ENDED, t, th, q, vz)
    elif row_p[VP.isp_g0] > 0.0:
        set_vehicle_mass(blk, i, row_ix[IX.body], row_ix[IX.z_dof])
        return True
    return False


@law
def _record(blk, i, k, t, th, q, z, vz, delta, thrust, scale, c):
    """Sample ``k``'s row: every channel of :data:`mpbft_mj.trace.CHANNELS` the planar vehicle has."""
    vp, vs = vp_of(blk)[i], vs_of(blk)[i]
    seen = gc.seen_of(computer_of(blk))[i]
    tr, cols = trace_of(blk)[i], cols_of(blk)
    limit = vp[VP.gimbal_limit_rad]
    nozzle = limit if delta > limit else (-limit if delta < -limit else delta)
    aero = 0.0
    if vp[VP.windy] != 0.0:
        rho = air.density(density_of(blk), z + vp[VP.site_elevation_m])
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
    quat = quat_of(blk)[i]
    if quat.shape[0] > 0:
        xquat, body = xquat_of(blk), ix_of(blk)[i, IX.body]
        for j in range(4):
            quat[k, j] = xquat[4 * body + j]


@law
def park(blk, i):
    """A stopped vehicle held upright, at rest and unpowered, high above the ground, its feet out of
    contact detection."""
    qpos, qvel, ctrl, ix = qpos_of(blk), qvel_of(blk), ctrl_of(blk), ix_of(blk)[i]
    qpos[ix[IX.z_qpos]] = PARK_ALTITUDE_M
    qpos[ix[IX.th_qpos]] = 0.0
    qvel[ix[IX.z_dof]] = 0.0
    qvel[ix[IX.th_dof]] = 0.0
    ctrl[ix[IX.ctrl_thrust]] = 0.0
    ctrl[ix[IX.ctrl_tvc]] = 0.0
    feet_contact(blk, i, False)
