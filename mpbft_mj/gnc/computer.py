"""The flight computer, compiled: at each control sample, sensor -> attitude law -> actuator, and
the throttle law beside them (:func:`sample`), for one vehicle of a batch.

The plant (:mod:`mpbft_mj.physics`) fills the vehicle's measurement row (:data:`MEAS`: the true
state at the sample, SI units, world frame z up) and calls :func:`sample`, which leaves the
command in the command row (:data:`CMD`); the plant applies it and holds it over the period.
Inside, a readable chain of stages, each acting only where configured:

1. :func:`reference`: the commanded attitude at the sample (the step, applied at the first sample
   at or after ``step_time_s``, or the profile's value; 6-DOF: on the stepped axis, 0 on the
   others);
2. :func:`sense`: what the software sees, in :data:`SEEN` (the sensor model on each axis; 6-DOF:
   each axis' reference plus that axis' part of the attitude's deviation from the reference
   attitude, the rotation vector of ``q_ref^-1 q``);
3. :func:`decide`: the attitude law (the PID on each axis, a state-space law on pitch and yaw with
   the roll PID, or a command Python put in :data:`PROVIDED`: a user's class or an external flight
   computer);
4. :func:`actuate`: the gimbal servos and the throttle law.

Every array of the vehicles' parameters and state is one of :data:`ARRAYS`, passed as a tuple in
that order (:class:`ComputerArrays` builds them from the scenarios); a law's own rows are those of
:mod:`.laws` and :mod:`.devices`. No MuJoCo here.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..compiled import f64_2d, f64_3d, f64_4d, i64_2d, law, layout
from . import devices as dev
from . import guidance as G
from . import laws as L

#: the attitude laws as the compiled computer knows them
LAW_PID, LAW_STATESPACE, LAW_PROVIDED = 0, 1, 2
AXES = ("pitch", "yaw", "roll")

#: a vehicle's configuration: its law, 6-DOF (1.0), the stepped axis (0, 1, 2), actuator and
#: sensor on (1.0), the step (its first sample, the angle before and after, rad), a profile (1.0),
#: the roll torque limit (N m), the landing guidance on (1.0; its row is ``gd_p``), then the throttle law's row (:data:`.laws.THROTTLE_P`)
CFG = layout("CFG", ("law", "six", "axis", "actuator", "sensor", "k_step", "ref_before_rad", "ref_after_rad",
                     "profile", "roll_limit_n_m", "guided", *(f"thr_{f}" for f in L.THROTTLE_P._fields)))
#: the measurement the plant fills at a sample (the true state): time (s), pitch and its rate
#: (rad, rad/s), the body-to-world quaternion (w first), the body rates (rad/s), the CoM position
#: and velocity (m, m/s; world x downrange, y left, z up), the feet's height above the pad (m), the
#: mass (kg), 1.0 when the engine can burn, the thrust decided at the last sample (N), the air's
#: density at the vehicle (kg/m^3; the air data a guidance law reads)
MEAS = layout("MEAS", ("t_s", "theta_rad", "q_rad_s", "qw", "qx", "qy", "qz", "wx_rad_s", "wy_rad_s", "wz_rad_s",
                       "x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s", "height_feet_m", "mass_kg", "available",
                       "thrust_n", "rho_kg_m3"))
#: what the software sees: each axis' measured angle (rad) and rate (rad/s) after the sensor
#: model, and each axis' reference (rad)
SEEN = layout("SEEN", ("theta_rad", "q_rad_s", "psi_rad", "phi_rad", "wx_rad_s", "wz_rad_s",
                       "ref_pitch_rad", "ref_yaw_rad", "ref_roll_rad"))
#: the command: the gimbal angles the actuators deliver (rad), the roll torque (N m), the thrust
#: (N), the laws' outputs before the actuators (rad), the PID's pitch terms (rad; NaN for another
#: law), an external flight computer's round trip (s) and frame status (0 answered, 2 held; NaN)
CMD = layout("CMD", ("gimbal_pitch_rad", "gimbal_yaw_rad", "roll_torque_n_m", "thrust_n", "u_rad", "u_yaw_rad",
                     "p_term_rad", "i_term_rad", "d_term_rad", "link_round_trip_s", "link_status"))
#: a command decided in Python for sample ``k`` (a user's class, an external flight computer):
#: the three attitude commands, its thrust (NaN: the bench's throttle law), the link's figures
PROVIDED = layout("PROVIDED", ("k", "u_pitch_rad", "u_yaw_rad", "roll_torque_n_m", "thrust_n",
                               "link_round_trip_s", "link_status"))
#: the computer's own state: the reference attitude's quaternion and the references it is of
COMP_S = layout("COMP_S", ("ref_w", "ref_x", "ref_y", "ref_z", "key_pitch", "key_yaw", "key_roll", "key_valid"))

#: the arrays of a batch's computer, in the order :func:`sample` takes them
ARRAYS = ("cfg", "pid_p", "pid_s", "ss_p", "ss_s", "act_p", "act_s", "act_h", "sen_p", "sen_s", "sen_h",
          "noise", "cursor", "refs", "meas", "seen", "cmd", "prov", "comp_s", "gd_p", "gd_s")
#: the noise streams of a vehicle: the sensor's three axes, the Dryden filters' u/w and v
NOISE_STREAMS = 5
SENSOR_STREAM0, DRYDEN_UW, DRYDEN_V = 0, 3, 4


# -- the stages ------------------------------------------------------------------------------------

@law
def reference(cfg, refs, k):
    """The commanded attitude at sample ``k`` on the stepped axis, rad."""
    if cfg[CFG.profile] != 0.0:
        return refs[k] if k < refs.shape[0] else refs[refs.shape[0] - 1]
    return cfg[CFG.ref_after_rad] if k >= cfg[CFG.k_step] else cfg[CFG.ref_before_rad]


@law
def qmul(pw, px, py, pz, qw, qx, qy, qz):
    """The quaternion product ``p q`` (w first)."""
    return (pw * qw - px * qx - py * qy - pz * qz, pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx, pw * qz + px * qy - py * qx + pz * qw)


@law
def reference_quat(theta_rad, psi_rad, phi_rad):
    """The attitude of pitch ``theta``, yaw ``psi``, roll ``phi`` (the package's Euler angles: pitch
    about -y, then yaw about the pitched x, then roll about the body's long axis), w first."""
    zero = 0.0 * theta_rad
    a = qmul(math.cos(0.5 * theta_rad), zero, -math.sin(0.5 * theta_rad), zero,
             math.cos(0.5 * psi_rad), math.sin(0.5 * psi_rad), zero, zero)
    return qmul(a[0], a[1], a[2], a[3], math.cos(0.5 * phi_rad), zero, zero, math.sin(0.5 * phi_rad))


@law
def quaternion_deviation(qw, qx, qy, qz, rw, rx, ry, rz):
    """The attitude's deviation from the reference ``(pitch, yaw, roll)``, rad: the rotation vector
    of ``q_ref^-1 q`` (the shorter way round) on the package's axes (pitch about -y, yaw about +x,
    roll about +z); in the pitch plane, ``theta - theta_ref`` and zeros."""
    we, ex, ey, ez = qmul(rw, -rx, -ry, -rz, qw, qx, qy, qz)
    sign = -1.0 if we < 0.0 else 1.0
    we, ex, ey, ez = we * sign, ex * sign, ey * sign, ez * sign
    n = math.sqrt(ex * ex + ey * ey + ez * ez)
    k = 2.0 * math.atan2(n, we) / n if n > 0.0 else 2.0
    return -k * ey, k * ex, k * ez


@law
def body_axis_xy(meas):
    """The long axis' horizontal part (world x, y) of the measured attitude: the tilt flown."""
    w, x, y, z = meas[MEAS.qw], meas[MEAS.qx], meas[MEAS.qy], meas[MEAS.qz]
    return 2.0 * (x * z + w * y), 2.0 * (y * z - w * x)


@law
def sense(cfg, sen_p, sen_s, sen_h, noise, cursor, refs, meas, seen, comp_s, gd_p, gd_s, act_s, k):
    """Stage 2: the references (a guided landing's: the guidance's, :func:`.guidance.guide`) and
    what the software sees, into ``seen`` (one vehicle's rows)."""
    ref = reference(cfg, refs, k)
    th, q = meas[MEAS.theta_rad], meas[MEAS.q_rad_s]
    sensed = cfg[CFG.sensor] != 0.0
    if cfg[CFG.six] == 0.0:
        if sensed:
            th, q = dev.sensor_measure(sen_p, sen_s[0], sen_h[0], noise[SENSOR_STREAM0], cursor[0:1], th, q)
        seen[SEEN.theta_rad], seen[SEEN.q_rad_s] = th, q
        seen[SEEN.ref_pitch_rad], seen[SEEN.ref_yaw_rad], seen[SEEN.ref_roll_rad] = ref, 0.0, 0.0
        return
    axis = cfg[CFG.axis]
    ref_yaw = ref if axis == 1.0 else 0.0
    ref_roll = ref if axis == 2.0 else 0.0
    ref = ref if axis == 0.0 else 0.0
    if cfg[CFG.guided] != 0.0:
        bx, by = body_axis_xy(meas)
        saturated = cfg[CFG.actuator] != 0.0 and (act_s[0, dev.ACT_S.saturated] != 0.0
                                                  or act_s[1, dev.ACT_S.saturated] != 0.0)
        ref, ref_yaw = G.guide(gd_p, gd_s, meas[MEAS.t_s], meas[MEAS.x_m], meas[MEAS.y_m], meas[MEAS.vx_m_s],
                               meas[MEAS.vy_m_s], meas[MEAS.vz_m_s], meas[MEAS.thrust_n], meas[MEAS.mass_kg],
                               meas[MEAS.rho_kg_m3], meas[MEAS.height_feet_m], bx, by, saturated)
        ref_roll = 0.0
    if comp_s[COMP_S.key_valid] == 0.0 or comp_s[COMP_S.key_pitch] != ref or comp_s[COMP_S.key_yaw] != ref_yaw \
            or comp_s[COMP_S.key_roll] != ref_roll:
        rw, rx, ry, rz = reference_quat(ref, ref_yaw, ref_roll)
        comp_s[COMP_S.ref_w], comp_s[COMP_S.ref_x], comp_s[COMP_S.ref_y], comp_s[COMP_S.ref_z] = rw, rx, ry, rz
        comp_s[COMP_S.key_pitch], comp_s[COMP_S.key_yaw], comp_s[COMP_S.key_roll] = ref, ref_yaw, ref_roll
        comp_s[COMP_S.key_valid] = 1.0
    d_pitch, d_yaw, d_roll = quaternion_deviation(meas[MEAS.qw], meas[MEAS.qx], meas[MEAS.qy], meas[MEAS.qz],
                                                  comp_s[COMP_S.ref_w], comp_s[COMP_S.ref_x], comp_s[COMP_S.ref_y],
                                                  comp_s[COMP_S.ref_z])
    th, yaw, roll = ref + d_pitch, ref_yaw + d_yaw, ref_roll + d_roll
    wx, wz = meas[MEAS.wx_rad_s], meas[MEAS.wz_rad_s]
    if sensed:  # each axis' attitude (reference + deviation) and body rate, its own noise stream
        th, q = dev.sensor_measure(sen_p, sen_s[0], sen_h[0], noise[SENSOR_STREAM0], cursor[0:1], th, q)
        yaw, wx = dev.sensor_measure(sen_p, sen_s[1], sen_h[1], noise[SENSOR_STREAM0 + 1], cursor[1:2], yaw, wx)
        roll, wz = dev.sensor_measure(sen_p, sen_s[2], sen_h[2], noise[SENSOR_STREAM0 + 2], cursor[2:3], roll, wz)
    seen[SEEN.theta_rad], seen[SEEN.q_rad_s], seen[SEEN.psi_rad], seen[SEEN.phi_rad] = th, q, yaw, roll
    seen[SEEN.wx_rad_s], seen[SEEN.wz_rad_s] = wx, wz
    seen[SEEN.ref_pitch_rad], seen[SEEN.ref_yaw_rad], seen[SEEN.ref_roll_rad] = ref, ref_yaw, ref_roll


@law
def decide(cfg, pid_p, pid_s, ss_p, ss_s, prov, seen, cmd, t_s):
    """Stage 3: the attitude law's commands ``u``, ``u_yaw`` (rad) and the roll torque (N m), into
    ``cmd`` (the PID's pitch terms too; NaN for another law)."""
    kind = cfg[CFG.law]
    six = cfg[CFG.six] != 0.0
    th, ref = seen[SEEN.theta_rad], seen[SEEN.ref_pitch_rad]
    u_yaw, torque = 0.0, 0.0
    if kind == LAW_PID:
        if six:
            u_yaw = L.pid_update(pid_p[1], pid_s[1], t_s, seen[SEEN.psi_rad], seen[SEEN.ref_yaw_rad])
            torque = L.pid_update(pid_p[2], pid_s[2], t_s, seen[SEEN.phi_rad], seen[SEEN.ref_roll_rad])
        u = L.pid_update(pid_p[0], pid_s[0], t_s, th, ref)
        cmd[CMD.p_term_rad] = pid_s[0, L.PID_S.p_term]
        cmd[CMD.i_term_rad] = pid_s[0, L.PID_S.i_term]
        cmd[CMD.d_term_rad] = pid_s[0, L.PID_S.d_term]
    else:
        cmd[CMD.p_term_rad] = cmd[CMD.i_term_rad] = cmd[CMD.d_term_rad] = math.nan
        if kind == LAW_STATESPACE:
            u = L.statespace_step(ss_p[0], ss_s[0], ref - th)
            if six:  # the same law on yaw, its own state; the roll PID holds roll
                u_yaw = L.statespace_step(ss_p[1], ss_s[1], seen[SEEN.ref_yaw_rad] - seen[SEEN.psi_rad])
                torque = L.pid_update(pid_p[2], pid_s[2], t_s, seen[SEEN.phi_rad], seen[SEEN.ref_roll_rad])
        else:  # decided in Python for this sample
            u, u_yaw, torque = prov[PROVIDED.u_pitch_rad], prov[PROVIDED.u_yaw_rad], prov[PROVIDED.roll_torque_n_m]
    cmd[CMD.u_rad], cmd[CMD.u_yaw_rad], cmd[CMD.roll_torque_n_m] = u, u_yaw, torque


@law
def actuate(cfg, pid_s, act_p, act_s, act_h, prov, meas, cmd, gd_p, gd_s, t_s):
    """Stage 4: the gimbal servos (each axis' saturation fed back to its PID's anti-windup) and
    the throttle law (a guided landing's: :func:`.guidance.guided_thrust`), into ``cmd``."""
    u, u_yaw = cmd[CMD.u_rad], cmd[CMD.u_yaw_rad]
    delta, delta_yaw = u, u_yaw
    if cfg[CFG.actuator] != 0.0:
        if cfg[CFG.six] != 0.0:
            delta_yaw = dev.actuator_update(act_p, act_s[1], act_h[1], t_s, u_yaw)
            pid_s[1, L.PID_S.ext_sat] = act_s[1, dev.ACT_S.saturated]
        delta = dev.actuator_update(act_p, act_s[0], act_h[0], t_s, u)
        pid_s[0, L.PID_S.ext_sat] = act_s[0, dev.ACT_S.saturated]
    cmd[CMD.gimbal_pitch_rad], cmd[CMD.gimbal_yaw_rad] = delta, delta_yaw
    thr = cfg[CFG.thr_law:CFG.thr_law + len(L.THROTTLE_P)]
    available = meas[MEAS.available] != 0.0
    if cfg[CFG.guided] != 0.0:
        qx, qy = meas[MEAS.qx], meas[MEAS.qy]
        thrust = G.guided_thrust(gd_p, gd_s, available, meas[MEAS.mass_kg], meas[MEAS.vz_m_s],
                                 1.0 - 2.0 * (qx * qx + qy * qy))
    else:
        thrust = L.throttle(thr, available, meas[MEAS.mass_kg], meas[MEAS.vz_m_s], meas[MEAS.height_feet_m])
    if cfg[CFG.law] == LAW_PROVIDED:
        own = prov[PROVIDED.thrust_n]
        if own == own:  # the external flight computer owns the throttle: its thrust, within the range
            thrust = L.minimum(L.maximum(own, thr[L.THROTTLE_P.min_n]), thr[L.THROTTLE_P.max_n]) if available else 0.0
        cmd[CMD.link_round_trip_s], cmd[CMD.link_status] = prov[PROVIDED.link_round_trip_s], prov[PROVIDED.link_status]
    else:
        cmd[CMD.link_round_trip_s] = cmd[CMD.link_status] = math.nan
    cmd[CMD.thrust_n] = thrust


# -- the computer's block: where its arrays are ------------------------------------------------

#: the computer's block (int64): the vehicles' count, the variable sizes, then the address of each
#: array of :data:`ARRAYS`; the plant's block holds its address
CB = layout("CB", ("n", "act_len", "sen_len", "noise_cap", "refs_len", *ARRAYS))
_SS_P = 1 + L.MAX_STATES * L.MAX_STATES + 2 * L.MAX_STATES + 1


@law
def cfg_of(cb):
    return f64_2d(cb[CB.cfg], cb[CB.n], len(CFG))


@law
def meas_of(cb):
    return f64_2d(cb[CB.meas], cb[CB.n], len(MEAS))


@law
def seen_of(cb):
    return f64_2d(cb[CB.seen], cb[CB.n], len(SEEN))


@law
def cmd_of(cb):
    return f64_2d(cb[CB.cmd], cb[CB.n], len(CMD))


@law
def noise_of(cb):
    return f64_3d(cb[CB.noise], cb[CB.n], NOISE_STREAMS, cb[CB.noise_cap])


@law
def cursor_of(cb):
    return i64_2d(cb[CB.cursor], cb[CB.n], NOISE_STREAMS)


@law
def sense_vehicle(cb, i, k):
    """Vehicle ``i``'s stage 2 at sample ``k``: what its software sees (:func:`sense`), after the
    plant filled its measurement row."""
    n = cb[CB.n]
    sense(cfg_of(cb)[i], f64_2d(cb[CB.sen_p], n, len(dev.SEN_P))[i], f64_3d(cb[CB.sen_s], n, 3, len(dev.SEN_S))[i],
          f64_4d(cb[CB.sen_h], n, 3, 2, cb[CB.sen_len])[i], noise_of(cb)[i], cursor_of(cb)[i],
          f64_2d(cb[CB.refs], n, cb[CB.refs_len])[i], meas_of(cb)[i], seen_of(cb)[i],
          f64_2d(cb[CB.comp_s], n, len(COMP_S))[i], f64_2d(cb[CB.gd_p], n, len(G.GD_P))[i],
          f64_2d(cb[CB.gd_s], n, len(G.GD_S))[i], f64_3d(cb[CB.act_s], n, 2, len(dev.ACT_S))[i], k)


@law
def command_vehicle(cb, i, t_s):
    """Vehicle ``i``'s stages 3 and 4 (:func:`decide`, :func:`actuate`) at sample time ``t_s``."""
    n = cb[CB.n]
    cfg, pid_s, prov, cmd = cfg_of(cb)[i], f64_3d(cb[CB.pid_s], n, 3, len(L.PID_S))[i], \
        f64_2d(cb[CB.prov], n, len(PROVIDED))[i], cmd_of(cb)[i]
    decide(cfg, f64_3d(cb[CB.pid_p], n, 3, len(L.PID_P))[i], pid_s, f64_3d(cb[CB.ss_p], n, 2, _SS_P)[i],
           f64_3d(cb[CB.ss_s], n, 2, L.STATESPACE_STATE)[i], prov, seen_of(cb)[i], cmd, t_s)
    actuate(cfg, pid_s, f64_2d(cb[CB.act_p], n, len(dev.ACT_P))[i], f64_3d(cb[CB.act_s], n, 2, len(dev.ACT_S))[i],
            f64_3d(cb[CB.act_h], n, 2, cb[CB.act_len])[i], prov, meas_of(cb)[i], cmd,
            f64_2d(cb[CB.gd_p], n, len(G.GD_P))[i], f64_2d(cb[CB.gd_s], n, len(G.GD_S))[i], t_s)


@law
def sample(cb, i, k, t_s):
    """Vehicle ``i``'s flight computer at sample ``k`` (time ``t_s``): :func:`sense`, :func:`decide`,
    :func:`actuate` on its rows of the computer block ``cb`` (:data:`CB`)."""
    sense_vehicle(cb, i, k)
    command_vehicle(cb, i, t_s)


# -- building the arrays ------------------------------------------------------------------------------

@dataclass
class ComputerArrays:
    """The compiled computer's arrays for a batch of scenarios (one row per vehicle; each a numpy
    array its block points to), and the noise generators Python draws ahead with."""

    arrays: tuple
    streams: list  # (vehicle, stream, generator)
    sensor_rows: list  # vehicles with a sensor
    #: how far each stream's buffer is filled (its cursor is in the arrays)
    filled: np.ndarray | None = None
    #: the computer's block (:data:`CB`): the sizes and the arrays' addresses
    block: np.ndarray | None = None

    @functools.cached_property
    def by_name(self) -> dict:
        """The arrays by name (the same arrays: a dict built once)."""
        return dict(zip(ARRAYS, self.arrays))

    def make_block(self) -> np.ndarray:
        a = self.by_name
        b = np.zeros(len(CB), dtype=np.int64)
        b[CB.n] = a["cfg"].shape[0]
        b[CB.act_len], b[CB.sen_len] = a["act_h"].shape[2], a["sen_h"].shape[3]
        b[CB.noise_cap], b[CB.refs_len] = a["noise"].shape[2], a["refs"].shape[1]
        for name, array in a.items():
            if not (array.flags.c_contiguous and array.dtype in (np.float64, np.int64)):
                raise RuntimeError(f"{name}: not a C-ordered array the compiled laws can read")  # pragma: no cover
            b[CB._fields.index(name)] = array.ctypes.data
        self.block = b
        return b


def roll_pid_params(ctrl, torque_limit_n_m: float | None):
    """The 6-DOF roll loop's PID: the roll gains (N m per rad) with the pitch loop's filter and
    mode, its output clamped at the roll actuator's limit (None: unclamped, as the linear model)."""
    return L.pid_params(ctrl.roll_kp, ctrl.roll_ki, ctrl.roll_kd, ctrl.derivative_filter_s,
                        ctrl.derivative_on == "measurement", torque_limit_n_m)


def build(scenarios: Sequence, *, noise_capacity: int, streams: Sequence = ()) -> ComputerArrays:
    """The computer's arrays for ``scenarios`` (they share the simulation options). ``streams``:
    the plant's own noise streams in the same buffer, ``(vehicle, stream, generator)`` (the Dryden
    filters' :data:`DRYDEN_UW` and :data:`DRYDEN_V`)."""
    from .command import reference_samples_rad

    n = len(scenarios)
    s0 = scenarios[0]
    period = s0.sim.control_period_s
    n_samples = s0.sim.n_samples
    profiled = any(s.command.profile for s in scenarios)
    act_len = max([dev.delay_length(s.actuator, period) if s.actuator.enabled else 1 for s in scenarios])
    sen_len = max([dev.sensor_history(s.sensor, period) if s.sensor.enabled else 1 for s in scenarios])
    a = {
        "cfg": np.zeros((n, len(CFG))), "pid_p": np.zeros((n, 3, len(L.PID_P))), "pid_s": np.zeros((n, 3, len(L.PID_S))),
        "ss_p": np.zeros((n, 2, 1 + L.MAX_STATES * L.MAX_STATES + 2 * L.MAX_STATES + 1)),
        "ss_s": np.zeros((n, 2, L.STATESPACE_STATE)), "act_p": np.zeros((n, len(dev.ACT_P))),
        "act_s": np.zeros((n, 2, len(dev.ACT_S))), "act_h": np.zeros((n, 2, act_len)),
        "sen_p": np.zeros((n, len(dev.SEN_P))), "sen_s": np.zeros((n, 3, len(dev.SEN_S))),
        "sen_h": np.zeros((n, 3, 2, sen_len)), "noise": np.zeros((n, NOISE_STREAMS, max(noise_capacity, 1))),
        "cursor": np.zeros((n, NOISE_STREAMS), dtype=np.int64),
        "refs": np.zeros((n, n_samples if profiled else 1)), "meas": np.zeros((n, len(MEAS))),
        "seen": np.zeros((n, len(SEEN))), "cmd": np.zeros((n, len(CMD))), "prov": np.full((n, len(PROVIDED)), np.nan),
        "comp_s": np.zeros((n, len(COMP_S))), "gd_p": np.zeros((n, len(G.GD_P))), "gd_s": np.zeros((n, len(G.GD_S))),
    }
    streams, sensed, extra = [], [], list(streams)
    for i, s in enumerate(scenarios):
        c, cfg = s.controller, a["cfg"][i]
        six = s.sim.dof == 6
        cfg[CFG.law] = {"pid": LAW_PID, "statespace": LAW_STATESPACE}.get(c.type, LAW_PROVIDED)
        cfg[CFG.six] = 1.0 if six else 0.0
        cfg[CFG.axis] = AXES.index(s.command.axis)
        cfg[CFG.k_step] = int(math.ceil(s.command.step_time_s / period - 1e-9))
        cfg[CFG.ref_before_rad] = math.radians(s.command.initial_deg)
        cfg[CFG.ref_after_rad] = math.radians(s.command.initial_deg + s.command.step_deg)
        cfg[CFG.roll_limit_n_m] = s.vehicle.roll_torque_limit_n_m
        cfg[CFG.thr_law:CFG.thr_law + len(L.THROTTLE_P)] = L.throttle_params(s)
        if six and s.guidance.active(s):
            cfg[CFG.guided] = 1.0
            a["gd_p"][i] = G.guidance_params(s)
        if s.command.profile:
            cfg[CFG.profile] = 1.0
            a["refs"][i] = reference_samples_rad(s.command, np.arange(n_samples), period)
        pid = L.pid_params(c.kp, c.ki, c.kd, c.derivative_filter_s, c.derivative_on == "measurement", c.output_limit_rad)
        a["pid_p"][i, 0] = a["pid_p"][i, 1] = pid  # yaw flies the pitch gains: an axisymmetric vehicle
        a["pid_p"][i, 2] = roll_pid_params(c, s.vehicle.roll_torque_limit_n_m)
        if c.type == "statespace":
            from .controllers import discrete_matrices

            ad, bd, cc, dd = discrete_matrices(c, period)
            a["ss_p"][i, 0] = a["ss_p"][i, 1] = L.statespace_params(ad, bd, cc, float(np.asarray(dd).reshape(-1)[0]))
        if s.actuator.enabled:
            cfg[CFG.actuator] = 1.0
            a["act_p"][i] = dev.actuator_params(s.actuator, period)
        if s.sensor.enabled:
            cfg[CFG.sensor] = 1.0
            a["sen_p"][i] = dev.sensor_params(s.sensor, period)
            sensed.append(i)
            for j in range(3 if six else 1):
                seq = np.random.SeedSequence(s.sensor.seed) if not j else \
                    np.random.SeedSequence(s.sensor.seed, spawn_key=(j,))
                streams.append((i, SENSOR_STREAM0 + j, np.random.default_rng(seq)))
    streams.extend(extra)
    out = ComputerArrays(tuple(a[name] for name in ARRAYS), streams, sensed, np.zeros((n, NOISE_STREAMS), dtype=np.int64))
    out.make_block()
    return out


def refill_noise(ca: ComputerArrays, need: int) -> None:
    """Keep at least ``need`` unread normals in every vehicle's every stream (moving the unread
    ones to the front; the buffer's capacity bounds a chunk)."""
    if not ca.streams:
        return
    noise, cursor = ca.by_name["noise"], ca.by_name["cursor"]
    cap = noise.shape[2]
    if need > cap:
        raise ValueError(f"a chunk needs {need} normals of a stream; the buffer holds {cap}")  # pragma: no cover
    for i, j, rng in ca.streams:
        start, filled = int(cursor[i, j]), int(ca.filled[i, j])
        unread = filled - start
        if unread >= need:
            continue
        row = noise[i, j]
        row[:unread] = row[start:filled]
        row[unread:] = rng.standard_normal(cap - unread)
        cursor[i, j] = 0
        ca.filled[i, j] = cap
