"""The planar vehicle (the paper's model: a vertical slide and a pitch hinge through the centre of
mass) in MuJoCo's callbacks, compiled: its passive forces at every evaluation and its control
sample, for every vehicle of a batch.

:func:`passive_vehicle` is a vehicle's part of MuJoCo's ``mjcb_passive`` (:mod:`.callbacks` has
the shell): the air over the step and the held disturbance at each step's first evaluation, the
watch for a landing's first contact, and the forces of :mod:`mpbft_mj.physics.forces`.
:func:`measure`, :func:`command` and :func:`park` are a vehicle's part of ``mjcb_control``: at the
first evaluation of a sample's step they read its state into the flight computer's measurement
row, stop a vehicle outside its envelope or (pitch steps) at the ground, run the flight computer
(:mod:`mpbft_mj.gnc.computer`), apply its command (``ctrl``; the thrust's restoring moment in this
evaluation's passive forces too, so the step starts with it), record the sample's row, and set
the burning body's mass for the period (then MuJoCo's position and velocity stages of this
evaluation run again with it, :func:`~.mass.remass`). The command holds over the period: MuJoCo
calls ``mjcb_control`` at every evaluation, and it acts only at a sample. A batch of burning
vehicles takes the sample just before the step (:func:`.callbacks.before_sample`): the step start
(:func:`step_start`) and the sample then run there, and the step's first evaluation computes the
forces with the new command itself.
"""

from __future__ import annotations

import math

from ..compiled import law, layout
from ..gnc import computer as gc
from . import air, forces
from .contact import feet_contact, watch_touchdown
from .mass import set_vehicle_mass
from .plant import (BLOCK, CH, PARK_ALTITUDE_M, REASON_ENDED, VP, VS, cols_of, computer_of, ctrl_of, density_of,
                    dist_of, feet_body_of, feet_of, ix_of, qfrc_of, qpos_of, pre_sample_all, qvel_of, record, stop,
                    trace_of, vp_of, vs_of, wind_p_of, wind_s_of)
from .sampling import period_ended, record_attitude, record_computer, sense, stops_here

#: a planar vehicle's indices: the slide's and the hinge's positions and degrees of freedom, the
#: thrust and gimbal actuators, the body
IX = layout("IX", ("z_qpos", "th_qpos", "z_dof", "th_dof", "ctrl_thrust", "ctrl_tvc", "body"))


@law
def passive_vehicle(blk, i, stage, t_stage):
    """Vehicle ``i``'s passive forces at this evaluation (``stage`` 0: the step's first, which also
    takes the step's start (:func:`step_start`) and MuJoCo's own forces of it; -2: the first of a
    step whose start was taken before it (:func:`mpbft_mj.physics.callbacks.before_sample`), which
    takes MuJoCo's own forces only; -1: an evaluation done again, forces only)."""
    qpos, qvel, qfrc = qpos_of(blk), qvel_of(blk), qfrc_of(blk)
    ix, vp, vs = ix_of(blk)[i], vp_of(blk)[i], vs_of(blk)[i]
    iz, ith, izd, ithd = ix[IX.z_qpos], ix[IX.th_qpos], ix[IX.z_dof], ix[IX.th_dof]
    z, th, vz, q = qpos[iz], qpos[ith], qvel[izd], qvel[ithd]
    if stage == 0 or stage == -2:
        vs[VS.native_0], vs[VS.native_1] = qfrc[izd], qfrc[ithd]
    if stage == 0:
        step_start(blk, i, t_stage)
    table = density_of(blk)
    pitch_force(vp, vs, qfrc, ithd, th, q, z, vz, table, dist_of(blk)[i], t_stage, qfrc[ithd])
    if vp[VP.drag] != 0.0:
        rho = air.density(table, z + vp[VP.site_elevation_m])
        w = vz - vs[VS.air_z] if vp[VP.windy] != 0.0 else vz
        qfrc[izd] = forces.planar_drag_n(qfrc[izd], vp[VP.half_cd_a], rho, w)


@law
def step_start(blk, i, t_stage):
    """Vehicle ``i`` at the start of a physics step (``blk[BLOCK.step]``, at ``t_stage``): the air
    over the step from the state at its start, the disturbance held over it, and the watch for a
    landing's first contact."""
    qpos, qvel, ix, vp, vs = qpos_of(blk), qvel_of(blk), ix_of(blk)[i], vp_of(blk)[i], vs_of(blk)[i]
    iz, izd = ix[IX.z_qpos], ix[IX.z_dof]
    t0 = blk[BLOCK.step] * vp[VP.h_s]  # the step's start on the grid
    if vp[VP.windy] != 0.0:
        cb = computer_of(blk)
        vs[VS.air_x], vs[VS.air_z] = air.air_velocity_planar(wind_p_of(blk)[i], wind_s_of(blk)[i],
                                                             gc.noise_of(cb)[i, gc.DRYDEN_UW], gc.cursor_of(cb)[i, 3:4],
                                                             vp[VP.h_s], t0, qpos[iz], qvel[izd])
    if vp[VP.n_dist] > 0:
        vs[VS.dist_held] = forces.jumps_n_m(dist_of(blk)[i], int(vp[VP.n_dist]), t0)
    watch_touchdown(blk, vp, vs, feet_of(blk)[i], feet_body_of(blk)[i], qpos[iz:iz + 2], qvel[izd:izd + 2], t_stage,
                    blk[BLOCK.step])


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


@law
def pre_sample(blk, k):
    """:func:`mpbft_mj.physics.plant.pre_sample_all` with this kind's measurement; how many still fly."""
    return pre_sample_all(blk, k, measure)


@law
def measure(blk, i, k):
    """Vehicle ``i``'s state at sample ``k`` into the computer's measurement row and what its
    software sees, after the period that ended (its propellant, a landing's run after touchdown);
    False when it stops here (out of its envelope, or a pitch step at the ground)."""
    qpos, qvel = qpos_of(blk), qvel_of(blk)
    row_ix, row_p, row_s = ix_of(blk)[i], vp_of(blk)[i], vs_of(blk)[i]
    t = k * row_p[VP.period_s]
    th, z, q, vz = qpos[row_ix[IX.th_qpos]], qpos[row_ix[IX.z_qpos]], qvel[row_ix[IX.th_dof]], qvel[row_ix[IX.z_dof]]
    period_ended(row_p, row_s, k, t, abs(math.degrees(th)))
    if stops_here(row_p, row_s, abs(th) < 0.5 * math.pi and abs(q) < row_p[VP.q_max_rad_s], t, th, q, vz, z):
        return False
    m = gc.meas_of(computer_of(blk))[i]
    m[gc.MEAS.qw], m[gc.MEAS.z_m] = 1.0, z
    sense(blk, i, k, t, th, q, vz, z)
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
    if blk[BLOCK.before] == 0:  # (taken before the step, its first evaluation computes the forces itself)
        pitch_force(row_p, row_s, qfrc, ithd, th, q, z, vz, density_of(blk), dist_of(blk)[i], t_stage,
                    row_s[VS.native_1])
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
    record(tr, cols, k, CH.q_rad_s, q)
    record(tr, cols, k, CH.moment_n_m, vp[VP.k_delta] * delta * scale)
    record(tr, cols, k, CH.altitude_m, z)
    record(tr, cols, k, CH.vz_m_s, vz)
    record(tr, cols, k, CH.delta_rad, delta)
    record(tr, cols, k, CH.nozzle_rad, nozzle)
    record(tr, cols, k, CH.thrust_n, thrust)
    record(tr, cols, k, CH.mass_kg, vs[VS.mass_kg])
    record(tr, cols, k, CH.wind_x_m_s, vs[VS.air_x])
    record(tr, cols, k, CH.wind_z_m_s, vs[VS.air_z])
    record(tr, cols, k, CH.aero_moment_n_m, aero)
    record_computer(blk, i, tr, cols, k, c)
    record_attitude(blk, i, k, ix_of(blk)[i, IX.body])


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
