"""Contact, compiled: which vehicles' feet take part in MuJoCo's contact detection (only those that
can reach the ground within the control period), the watch for a landing's first contact inside
the physics steps (the touchdown record itself is :mod:`.touchdown`'s), and the run after
touchdown (settled, tipped over).
"""

from __future__ import annotations

import numpy as np

from ..compiled import f64, i32, law
from .plant import BLOCK, VP, VS, _height_index, feet_body_of, feet_of, vp_of


@law
def feet_contact(blk, i, on):
    """Vehicle ``i``'s feet in (``on``) or out of contact detection (:func:`contact`)."""
    contact(vp_of(blk)[i], feet_of(blk)[i], feet_body_of(blk)[i], on, i32(blk[BLOCK.geom_conaffinity], blk[BLOCK.ngeom]),
            i32(blk[BLOCK.body_conaffinity], blk[BLOCK.nbody]))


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
