"""A control sample's steps that both vehicle kinds take the same way, compiled: the period that
just ended (propellant, a landing's run after touchdown), the stops at the sample, the
measurement fields both kinds fill, and the trace channels that come from the flight computer.
Each kind's ``measure`` and ``command`` (:mod:`.planar`, :mod:`.six`) read their own state and
call these with it.
"""

from __future__ import annotations

from ..compiled import law
from ..gnc import computer as gc
from . import air
from .contact import after_touchdown
from .mass import available, deplete
from .plant import (CH, REASON_DIVERGED, REASON_GROUND, VP, VS, computer_of, density_of, quat_of, record, stop,
                    vp_of, vs_of, xquat_of)


@law
def period_ended(vp, vs, k, t_s, tilt_deg):
    """At sample ``k > 0`` (time ``t_s``), the period that just ended: the propellant it burned,
    and a landing's run after touchdown (``tilt_deg``: the long axis' tilt now, deg)."""
    if k > 0:
        deplete(vp, vs, t_s)
        after_touchdown(vp, vs, k, t_s, tilt_deg)


@law
def stops_here(vp, vs, inside, t_s, theta_rad, q_rad_s, vz_m_s, body_z_m):
    """True when the vehicle's run ends at this sample, which is then recorded as its stop: out
    of its envelope (``inside`` False: the kind's own test of attitude and rate), or a pitch step
    whose feet reached the ground (``body_z_m``: the body frame's height, m)."""
    if not inside:
        stop(vs, REASON_DIVERGED, t_s, theta_rad, q_rad_s, vz_m_s)
        return True
    if vp[VP.pitch_step] != 0.0 and body_z_m - vp[VP.foot_depth_m] <= 0.0:
        stop(vs, REASON_GROUND, t_s, theta_rad, q_rad_s, vz_m_s)
        return True
    return False


@law
def sense(blk, i, k, t_s, theta_rad, q_rad_s, vz_m_s, body_z_m):
    """The measurement fields every kind fills the same way (time, pitch, pitch rate, vertical
    speed, the feet's height, mass, thrust, air density, whether the engine may burn), then the
    flight computer's sensor stage (:func:`mpbft_mj.gnc.computer.sense_vehicle`). The kind wrote
    its own fields before."""
    vp, vs = vp_of(blk)[i], vs_of(blk)[i]
    cb = computer_of(blk)
    m = gc.meas_of(cb)[i]
    m[gc.MEAS.t_s], m[gc.MEAS.theta_rad], m[gc.MEAS.q_rad_s], m[gc.MEAS.vz_m_s] = t_s, theta_rad, q_rad_s, vz_m_s
    m[gc.MEAS.height_feet_m] = body_z_m - vp[VP.foot_depth_m]
    m[gc.MEAS.mass_kg], m[gc.MEAS.thrust_n] = vs[VS.mass_kg], vs[VS.thrust_n]
    m[gc.MEAS.rho_kg_m3] = air.density(density_of(blk), body_z_m + vp[VP.site_elevation_m])
    m[gc.MEAS.available] = 1.0 if available(vp, vs) else 0.0
    gc.sense_vehicle(cb, i, k)


@law
def record_computer(blk, i, tr, cols, k, c):
    """Sample ``k``'s channels that come from vehicle ``i``'s flight computer: what its software
    saw and its references (``seen``), the law's output and its terms, the link's state (``c``:
    the command row); a channel the kind does not record is skipped (:func:`~.plant.record`)."""
    seen = gc.seen_of(computer_of(blk))[i]
    record(tr, cols, k, CH.theta_ref_rad, seen[gc.SEEN.ref_pitch_rad])
    record(tr, cols, k, CH.theta_meas_rad, seen[gc.SEEN.theta_rad])
    record(tr, cols, k, CH.psi_ref_rad, seen[gc.SEEN.ref_yaw_rad])
    record(tr, cols, k, CH.phi_ref_rad, seen[gc.SEEN.ref_roll_rad])
    record(tr, cols, k, CH.u_rad, c[gc.CMD.u_rad])
    record(tr, cols, k, CH.u_yaw_rad, c[gc.CMD.u_yaw_rad])
    record(tr, cols, k, CH.p_term_rad, c[gc.CMD.p_term_rad])
    record(tr, cols, k, CH.i_term_rad, c[gc.CMD.i_term_rad])
    record(tr, cols, k, CH.d_term_rad, c[gc.CMD.d_term_rad])
    record(tr, cols, k, CH.link_round_trip_s, c[gc.CMD.link_round_trip_s])
    record(tr, cols, k, CH.link_status, c[gc.CMD.link_status])


@law
def record_attitude(blk, i, k, body):
    """Sample ``k``'s attitude quaternion of vehicle ``i``'s ``body`` (MuJoCo's ``xquat``), where
    the batch keeps them (a single flight, for its recording)."""
    quat = quat_of(blk)[i]
    if quat.shape[0] > 0:
        xquat = xquat_of(blk)
        for j in range(4):
            quat[k, j] = xquat[4 * body + j]
