"""The plant's compiled side: the block of addresses a flight's ``MjData`` carries, and what both
vehicle kinds share inside MuJoCo's callbacks (the stage count, the sample, the stops, the mass
of a burning vehicle, the first contact of a landing, the trace's rows, parking).

The block is an int64 array (columns :data:`BLOCK`): sizes, the addresses of MuJoCo's arrays
(``qpos``, ``qvel``, ``ctrl``, ``qfrc_passive``, ``xmat``, ``geom_xpos``; the model's masses,
inertias and contact masks), of the plant's arrays (:data:`VP` parameters and :data:`VS` state per
vehicle, indices, feet, wind, disturbances, the density table, the trace table and its column
map) and of the flight computer's (:data:`mpbft_mj.gnc.computer.ARRAYS`), and the callbacks'
counters. :func:`view` turns it into arrays.

Time: the callbacks count the physics steps (``next_step``, set by the loop before each chunk of
steps, counts on) and, under RK4, the four evaluations of each step (``stage``, 0 at the first
one, which is the state at the step's start). A control sample is the first evaluation of the
step starting at ``k * substeps``: the sample time is ``k * control_period_s`` exactly.
"""

from __future__ import annotations

import numpy as np

from ..compiled import call_model_data, f64, f64_2d, i32, i64, law, layout
from ..gnc import computer as gc
from ..gnc import devices as gd
from ..gnc import laws as gl
from ..trace import NAMES

#: the trace's channels, by name, as the compiled code writes them (their columns are ``cols[CH.x]``)
CH = layout("CH", NAMES)

#: the block: sizes, counters, and the addresses of every array the callbacks read
BLOCK = layout("BLOCK", (
    "n", "stages", "substeps", "n_samples", "ncols", "kind",
    "stage", "cur_stage", "next_step", "step", "time_offset", "repeat", "remass", "fn_fwd_position", "fn_fwd_velocity",
    "qpos", "qvel", "ctrl", "qfrc", "xmat", "xquat", "geom_xpos", "nq", "nv", "nu", "nbody", "ngeom",
    "body_mass", "body_inertia", "dof_m0", "geom_conaffinity", "body_conaffinity",
    "ix", "nix", "vp", "vs", "feet", "feet_body", "maxfeet", "wind_p", "wind_s", "dist", "maxdist",
    "density", "ndensity", "trace", "quat", "cols", "record_quat",
    *(f"c_{name}" for name in gc.ARRAYS), "act_len", "sen_len", "noise_cap", "refs_len",
))

#: a vehicle's plant parameters (both kinds; the 6-DOF ones at the end)
VP = layout("VP", (
    "period_s", "h_s", "damping", "half_cd_a", "thrust_nominal_n", "k_delta", "arm_m", "foot_depth_m", "reach_m",
    "gimbal_limit_rad", "q_max_rad_s", "site_elevation_m", "linearized", "drag", "windy", "half_s", "slope", "cross",
    "cop_m", "still_air", "isp_g0", "floor_kg", "body_mass0_kg", "inertia0_x", "inertia0_y", "inertia0_z",
    *(f"m0_{j}" for j in range(6)), "n_mass_dofs", "landing", "launch", "pitch_step", "cutoff", "settle_periods",
    "tip_over_deg", "n_dist", "has_ramps", "foot_radius_m", "foot_mask", "body_mask", "nozzle_mass_kg", "c0_m",
    "gimbal_z_m", "ideal", "roll_limit_n_m", "feet_z_m",
))
#: a vehicle's plant state. ``reason``: 0 flying (or flew to the end), 1 left the envelope, 2 hit
#: the ground (a pitch step), 3 its landing run ended; ``pend_*``: a first contact Python records
#: after the chunk (the free step's start and end states, the step's start time and length, the
#: sample, the thrust and mass of that period)
VS = layout("VS", (
    "active", "reason", "stop_t_s", "stop_theta_rad", "stop_q_rad_s", "stop_vz_m_s", "settle_k", "touched",
    "tipped_t_s", "cutoff_t_s", "exhausted_t_s", "engine_off", "mass_kg", "thrust_n", "thrust_arm_n_m",
    "air_x", "air_y", "air_z", "dist_held", "rows", "sampled_k", "watch", "watch_t_s",
    *(f"native_{j}" for j in range(6)), *(f"q0_{j}" for j in range(7)), *(f"v0_{j}" for j in range(6)),
    "pend", *(f"pq0_{j}" for j in range(7)), *(f"pv0_{j}" for j in range(6)), *(f"pq1_{j}" for j in range(7)),
    *(f"pv1_{j}" for j in range(6)), "pend_t0_s", "pend_h_s", "pend_k", "pend_thrust_n", "pend_mass_kg",
))
#: where a stopped vehicle waits for the rest of its batch, m (clear of the ground)
PARK_ALTITUDE_M = 10_000.0
REASON_FLYING, REASON_DIVERGED, REASON_GROUND, REASON_ENDED = 0.0, 1.0, 2.0, 3.0
KIND_PLANAR, KIND_SIX = 0, 1


# -- the block ---------------------------------------------------------------------------------------

@law
def header(d, ud_offset):
    """The block of the flight that ``mjData`` at ``d`` carries, or an empty array when its
    userdata is not one of ours (another model's data, or one MuJoCo reset)."""
    ud = i64(i64(d + ud_offset, 1)[0], 2)
    if ud[0] != 0x3176544642504D:  # physics.abi.MAGIC
        return i64(d, 0)
    return i64(ud[1], len(BLOCK))


@law
def remass(blk, m, d):
    """After a sample set a burning body's mass (inside the step's first evaluation, once MuJoCo
    formed its mass matrix with the old one): that evaluation's position and velocity stages again,
    MuJoCo's own ``mj_fwdPosition`` and ``mj_fwdVelocity``, so the whole step flies the new mass as
    if it had been set before the step. The passive callback then only recomputes its forces
    (``repeat``): the step's air, disturbances and contact watch were taken already."""
    if blk[BLOCK.remass] == 0:
        return
    blk[BLOCK.remass] = 0
    blk[BLOCK.repeat] = 1
    call_model_data(blk[BLOCK.fn_fwd_position], m, d)
    call_model_data(blk[BLOCK.fn_fwd_velocity], m, d)
    blk[BLOCK.repeat] = 0


@law
def stage_of(blk):
    """The passive callback's count of this evaluation within its step (0 at the step's first);
    the step's index is ``blk[BLOCK.step]``."""
    stage = blk[BLOCK.stage]
    blk[BLOCK.cur_stage] = stage
    if stage == 0:
        blk[BLOCK.step] = blk[BLOCK.next_step]
        blk[BLOCK.next_step] = blk[BLOCK.step] + 1
    blk[BLOCK.stage] = (stage + 1) % blk[BLOCK.stages]
    return stage


@law
def computer_arrays(blk):
    """The flight computer's arrays (:data:`mpbft_mj.gnc.computer.ARRAYS`) of the block."""
    n = blk[BLOCK.n]
    b = BLOCK
    f3 = _f64_3d
    return (f64_2d(blk[b.c_cfg], n, len(gc.CFG)),
            f3(blk[b.c_pid_p], n, 3, len(gl.PID_P)), f3(blk[b.c_pid_s], n, 3, len(gl.PID_S)),
            f3(blk[b.c_ss_p], n, 2, _SS_P), f3(blk[b.c_ss_s], n, 2, gl.STATESPACE_STATE),
            f64_2d(blk[b.c_act_p], n, len(gd.ACT_P)), f3(blk[b.c_act_s], n, 2, len(gd.ACT_S)),
            f3(blk[b.c_act_h], n, 2, blk[b.act_len]),
            f64_2d(blk[b.c_sen_p], n, len(gd.SEN_P)), f3(blk[b.c_sen_s], n, 3, len(gd.SEN_S)),
            _f64_4d(blk[b.c_sen_h], n, 3, 2, blk[b.sen_len]),
            f3(blk[b.c_noise], n, gc.NOISE_STREAMS, blk[b.noise_cap]),
            _i64_2d(blk[b.c_cursor], n, gc.NOISE_STREAMS), f64_2d(blk[b.c_refs], n, blk[b.refs_len]),
            f64_2d(blk[b.c_meas], n, len(gc.MEAS)), f64_2d(blk[b.c_seen], n, len(gc.SEEN)),
            f64_2d(blk[b.c_cmd], n, len(gc.CMD)), f64_2d(blk[b.c_prov], n, len(gc.PROVIDED)),
            f64_2d(blk[b.c_comp_s], n, len(gc.COMP_S)))


_SS_P = 1 + gl.MAX_STATES * gl.MAX_STATES + 2 * gl.MAX_STATES + 1


@law
def _f64_3d(address, a, b, c):
    return f64(address, a * b * c).reshape((a, b, c))


@law
def _f64_4d(address, a, b, c, e):
    return f64(address, a * b * c * e).reshape((a, b, c, e))


@law
def _i64_2d(address, a, b):
    return i64(address, a * b).reshape((a, b))


# -- shared per-vehicle laws ---------------------------------------------------------------------------

@law
def record(trace, cols, k, channel, value):
    """Write ``value`` into sample ``k``'s row of ``channel`` (a :data:`CH` index) where it is recorded."""
    c = cols[channel]
    if c >= 0:
        trace[k, c] = value


@law
def available(vp, vs):
    """Whether the engine can burn: not cut, propellant left, the vehicle flying."""
    return vs[VS.active] != 0.0 and vs[VS.engine_off] == 0.0 and not vs[VS.mass_kg] <= vp[VP.floor_kg] + 1e-9


@law
def deplete(vp, vs, t_s):
    """The propellant burnt over the period that just ended at ``t_s`` (the paper's instantaneous
    mass: ``dm = -T dt / (Isp g0)``, at the thrust of that period), and the moment it ran out."""
    isp_g0 = vp[VP.isp_g0]
    if not (isp_g0 > 0.0 and vs[VS.mass_kg] > vp[VP.floor_kg]):
        return
    from_ = vs[VS.mass_kg] - vp[VP.period_s] * vs[VS.thrust_n] / isp_g0
    vs[VS.mass_kg] = from_ if (from_ > vp[VP.floor_kg] or from_ != from_) else vp[VP.floor_kg]
    if vs[VS.active] != 0.0 and vs[VS.mass_kg] <= vp[VP.floor_kg] and vs[VS.exhausted_t_s] != vs[VS.exhausted_t_s]:
        vs[VS.exhausted_t_s] = t_s


@law
def mid_period_mass(vp, vs):
    """The burning body's mass over the coming period (its mass at the period's middle, from the
    thrust just decided; the body carries it from the period's second RK4 stage on), kg."""
    isp_g0 = vp[VP.isp_g0]
    m = vs[VS.mass_kg] - 0.5 * vp[VP.period_s] * vs[VS.thrust_n] / isp_g0
    m = m if (m > vp[VP.floor_kg] or m != m) else vp[VP.floor_kg]
    return m - vp[VP.nozzle_mass_kg]


@law
def set_body_mass(vp, body_mass, body_inertia, dof_m0, body, dofs, mass_kg):
    """The body's mass, its inertia scaled with it, and MuJoCo's diagonal mass ``dof_M0`` of its
    degrees of freedom (a "simple" body keeps it from compiling). The caller has :func:`remass`
    redo the evaluation's mass-dependent stages."""
    ratio = mass_kg / vp[VP.body_mass0_kg]
    body_mass[body] = mass_kg
    body_inertia[3 * body] = vp[VP.inertia0_x] * ratio
    body_inertia[3 * body + 1] = vp[VP.inertia0_y] * ratio
    body_inertia[3 * body + 2] = vp[VP.inertia0_z] * ratio
    for j in range(int(vp[VP.n_mass_dofs])):
        dof_m0[dofs[j]] = vp[VP.m0_0 + j] * ratio


@law
def after_touchdown(vp, vs, k, t_s, tilt_deg):
    """A landing's run after its first contact, at sample ``k``: the engine cut, then the run ends
    ``settle_s`` later, or at once if it tips over (the tip-over is an event, not a failure of the
    run)."""
    if vs[VS.touched] == 0.0 or vs[VS.active] == 0.0:
        return
    if vs[VS.settle_k] < 0.0:
        if vp[VP.cutoff] != 0.0 and vs[VS.cutoff_t_s] != vs[VS.cutoff_t_s]:
            vs[VS.engine_off] = 1.0
            vs[VS.cutoff_t_s] = t_s
        vs[VS.settle_k] = k + vp[VP.settle_periods]
    elif tilt_deg > vp[VP.tip_over_deg] and vs[VS.tipped_t_s] != vs[VS.tipped_t_s]:
        vs[VS.tipped_t_s] = t_s
        vs[VS.settle_k] = k


@law
def stop(vs, reason, t_s, theta_rad, q_rad_s, vz_m_s):
    """End the vehicle's run (its trace keeps the rows before; ``reason``: :data:`VS`)."""
    vs[VS.active] = 0.0
    vs[VS.reason] = reason
    vs[VS.stop_t_s], vs[VS.stop_theta_rad], vs[VS.stop_q_rad_s], vs[VS.stop_vz_m_s] = t_s, theta_rad, q_rad_s, vz_m_s


@law
def feet_gap_m(vp, feet, geom_xpos):
    """The lowest foot's height above the pad (the plane z = 0), m: each foot a sphere."""
    gap = 1e300
    for j in range(feet.shape[0]):
        g = feet[j]
        if g < 0:
            break
        z = geom_xpos[3 * g + 2] - vp[VP.foot_radius_m]
        gap = z if z < gap else gap
    return gap


@law
def contact(vp, feet, feet_body, on, geom_conaffinity, body_conaffinity):
    """Switch a vehicle's feet in or out of MuJoCo's contact detection (their compiled masks, or 0)."""
    for j in range(feet.shape[0]):
        g = feet[j]
        if g < 0:
            break
        geom_conaffinity[g] = np.int32(vp[VP.foot_mask]) if on else np.int32(0)
        body_conaffinity[feet_body[j]] = np.int32(vp[VP.body_mask]) if on else np.int32(0)


@law
def watch_touchdown(blk, vp, vs, feet, feet_body, qseg, vseg, t_s, step):
    """A landing's first contact, looked for at the first evaluation of every physics step: its
    feet are kept out of contact until then, so the step that crossed the ground was flown free;
    the state at this step's start is that free step's end. The step's start state was saved at
    the step before; both go to the pending record (Python finds the contact instant in the step),
    and the feet are switched into contact. ``qseg``, ``vseg``: the vehicle's own positions and
    velocities (views)."""
    if vs[VS.active] == 0.0 or vs[VS.touched] != 0.0 or vp[VP.landing] == 0.0:
        return
    geom_xpos = f64(blk[BLOCK.geom_xpos], 3 * blk[BLOCK.ngeom])
    if vs[VS.watch] != 0.0 and feet_gap_m(vp, feet, geom_xpos) <= 0.0:
        vs[VS.pend] = 1.0
        for j in range(qseg.shape[0]):
            vs[VS.pq0_0 + j] = vs[VS.q0_0 + j]
            vs[VS.pq1_0 + j] = qseg[j]
        for j in range(vseg.shape[0]):
            vs[VS.pv0_0 + j] = vs[VS.v0_0 + j]
            vs[VS.pv1_0 + j] = vseg[j]
        vs[VS.pend_t0_s] = vs[VS.watch_t_s]
        vs[VS.pend_h_s] = t_s - vs[VS.watch_t_s]
        vs[VS.pend_k] = (step - 1) // blk[BLOCK.substeps]
        vs[VS.pend_thrust_n], vs[VS.pend_mass_kg] = vs[VS.thrust_n], vs[VS.mass_kg]
        vs[VS.touched] = 1.0
        vs[VS.watch] = 0.0
        contact(vp, feet, feet_body, True, i32(blk[BLOCK.geom_conaffinity], blk[BLOCK.ngeom]),
                i32(blk[BLOCK.body_conaffinity], blk[BLOCK.nbody]))
        return
    vs[VS.watch] = 0.0
    z = _height_index(qseg.shape[0])
    if qseg[z] - vp[VP.reach_m] < 1.0 + 4.0 * vp[VP.period_s] * abs(vseg[z]):
        vs[VS.watch] = 1.0  # its bounding sphere can reach the ground: this step may cross it
        vs[VS.watch_t_s] = t_s
        for j in range(qseg.shape[0]):
            vs[VS.q0_0 + j] = qseg[j]
        for j in range(vseg.shape[0]):
            vs[VS.v0_0 + j] = vseg[j]


@law
def _height_index(nq):
    """Where the height of the body's frame is in a vehicle's positions: the slide (planar, index
    0) or the free joint's z (6-DOF, index 2)."""
    return 0 if nq == 2 else 2
