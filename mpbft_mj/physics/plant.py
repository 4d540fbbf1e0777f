"""The plant's compiled side: the block of addresses a flight's ``MjData`` carries, and what both
vehicle kinds share inside MuJoCo's callbacks (the stage count, the sample, the stops, the mass
of a burning vehicle, the first contact of a landing, the trace's rows, parking).

The block is an int64 array (columns :data:`BLOCK`): sizes, the addresses of MuJoCo's arrays
(``qpos``, ``qvel``, ``ctrl``, ``qfrc_passive``, ``xmat``, ``geom_xpos``; the model's masses,
inertias and contact masks), of the plant's arrays (:data:`VP` parameters and :data:`VS` state per
vehicle, indices, feet, wind, disturbances, the density table, the trace table and its column
map) and of the flight computer's block (:data:`mpbft_mj.gnc.computer.CB`), and the callbacks'
counters. The ``*_of(blk)`` accessors view one array each (a view costs about a nanosecond; each
compiled function takes the block and views what it reads).

Time: the callbacks count the physics steps (``next_step``, set by the loop before each chunk of
steps, counts on) and, under RK4, the four evaluations of each step (``stage``, 0 at the first
one, which is the state at the step's start). A control sample is the first evaluation of the
step starting at ``k * substeps``: the sample time is ``k * control_period_s`` exactly. In a batch
of burning vehicles the loop takes it just before that step instead (``before`` set while it runs,
``sampled_step`` the step it was taken for, plus one: :func:`mpbft_mj.physics.callbacks.before_sample`).
"""

from __future__ import annotations

from ..compiled import f64, f64_2d, f64_3d, i64, i64_2d, law, layout
from ..gnc import computer as gc
from ..trace import NAMES

#: the trace's channels, by name, as the compiled code writes them (their columns are ``cols[CH.x]``)
CH = layout("CH", NAMES)

#: the block: sizes, counters, and the addresses of every array the callbacks read
BLOCK = layout("BLOCK", (
    "n", "stages", "substeps", "n_samples", "ncols", "kind",
    "stage", "cur_stage", "next_step", "step", "time_offset", "repeat", "remass", "fn_fwd_position", "fn_fwd_velocity",
    "before", "sampled_step", "fn_kinematics",
    "qpos", "qvel", "ctrl", "qfrc", "xmat", "xquat", "geom_xpos", "nq", "nv", "nu", "nbody", "ngeom",
    "body_mass", "body_inertia", "dof_m0", "geom_conaffinity", "body_conaffinity",
    "ix", "nix", "vp", "vs", "feet", "feet_body", "maxfeet", "wind_p", "wind_s", "nwind_p", "nwind_s", "dist", "maxdist",
    "density", "ndensity", "trace", "quat", "cols", "record_quat", "computer",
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
    "air_x", "air_y", "air_z", "dist_held", "rows", "sampled_k", "watch", "watch_t_s", "feet_due",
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


# -- views of the block's arrays ----------------------------------------------------------------------

@law
def qpos_of(blk):
    return f64(blk[BLOCK.qpos], blk[BLOCK.nq])


@law
def qvel_of(blk):
    return f64(blk[BLOCK.qvel], blk[BLOCK.nv])


@law
def qfrc_of(blk):
    return f64(blk[BLOCK.qfrc], blk[BLOCK.nv])


@law
def ctrl_of(blk):
    return f64(blk[BLOCK.ctrl], blk[BLOCK.nu])


@law
def xquat_of(blk):
    return f64(blk[BLOCK.xquat], 4 * blk[BLOCK.nbody])


@law
def xmat_of(blk):
    return f64(blk[BLOCK.xmat], 9 * blk[BLOCK.nbody])


@law
def ix_of(blk):
    return i64_2d(blk[BLOCK.ix], blk[BLOCK.n], blk[BLOCK.nix])


@law
def vp_of(blk):
    return f64_2d(blk[BLOCK.vp], blk[BLOCK.n], len(VP))


@law
def vs_of(blk):
    return f64_2d(blk[BLOCK.vs], blk[BLOCK.n], len(VS))


@law
def wind_p_of(blk):
    return f64_2d(blk[BLOCK.wind_p], blk[BLOCK.n], blk[BLOCK.nwind_p])


@law
def wind_s_of(blk):
    return f64_2d(blk[BLOCK.wind_s], blk[BLOCK.n], blk[BLOCK.nwind_s])


@law
def dist_of(blk):
    return f64_3d(blk[BLOCK.dist], blk[BLOCK.n], blk[BLOCK.maxdist], 4)


@law
def density_of(blk):
    return f64(blk[BLOCK.density], blk[BLOCK.ndensity])


@law
def trace_of(blk):
    return f64_3d(blk[BLOCK.trace], blk[BLOCK.n], blk[BLOCK.n_samples], blk[BLOCK.ncols])


@law
def quat_of(blk):
    return f64_3d(blk[BLOCK.quat], blk[BLOCK.n], blk[BLOCK.n_samples] if blk[BLOCK.record_quat] != 0 else 0, 4)


@law
def cols_of(blk):
    return i64(blk[BLOCK.cols], len(CH))


@law
def feet_of(blk):
    return i64_2d(blk[BLOCK.feet], blk[BLOCK.n], blk[BLOCK.maxfeet])


@law
def feet_body_of(blk):
    return i64_2d(blk[BLOCK.feet_body], blk[BLOCK.n], blk[BLOCK.maxfeet])


@law
def computer_of(blk):
    """The flight computer's block (:data:`mpbft_mj.gnc.computer.CB`)."""
    return i64(blk[BLOCK.computer], len(gc.CB))


# -- shared per-vehicle laws ---------------------------------------------------------------------------

@law
def record(trace, cols, k, channel, value):
    """Write ``value`` into sample ``k``'s row of ``channel`` (a :data:`CH` index) where it is recorded."""
    c = cols[channel]
    if c >= 0:
        trace[k, c] = value


@law
def stop(vs, reason, t_s, theta_rad, q_rad_s, vz_m_s):
    """End the vehicle's run (its trace keeps the rows before; ``reason``: :data:`VS`)."""
    vs[VS.active] = 0.0
    vs[VS.reason] = reason
    vs[VS.stop_t_s], vs[VS.stop_theta_rad], vs[VS.stop_q_rad_s], vs[VS.stop_vz_m_s] = t_s, theta_rad, q_rad_s, vz_m_s


@law
def _height_index(nq):
    """Where the height of the body's frame is in a vehicle's positions: the slide (planar, index
    0) or the free joint's z (6-DOF, index 2)."""
    return 0 if nq == 2 else 2


@law(inline="always")
def pre_sample_all(blk, k, measure):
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
