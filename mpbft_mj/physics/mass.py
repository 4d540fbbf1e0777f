"""Mass depletion, compiled: the propellant a burning engine uses over each control period
(``T / (isp g0)``), whether the engine may still burn, and the vehicle's mass and inertia set in
MuJoCo's model at the period's first evaluation (the position and velocity stages then run again:
:func:`remass`), so a launch's traces are the bits of the engine before the compiled one.
"""

from __future__ import annotations

from ..compiled import call_model_data, f64, law
from .plant import BLOCK, VP, VS, vp_of, vs_of


@law
def remass(blk, m, d):
    """After a sample set a burning body's mass (inside the step's first evaluation, once MuJoCo
    formed its mass matrix with the old one): that evaluation's position and velocity stages again,
    MuJoCo's own ``mj_fwdPosition`` and ``mj_fwdVelocity``, so the whole step flies the new mass as
    if it had been set before the step. The passive callback then only recomputes its forces
    (``repeat``): the step's air, disturbances and contact watch were taken already. (A sample
    taken before its step, :func:`mpbft_mj.physics.callbacks.before_sample`, needs none.)"""
    if blk[BLOCK.remass] == 0:
        return
    blk[BLOCK.remass] = 0
    blk[BLOCK.repeat] = 1
    call_model_data(blk[BLOCK.fn_fwd_position], m, d)
    call_model_data(blk[BLOCK.fn_fwd_velocity], m, d)
    blk[BLOCK.repeat] = 0


@law
def set_vehicle_mass(blk, i, body, dof0):
    """Vehicle ``i``'s body mass for the coming period set (:func:`set_body_mass`)."""
    vp, vs = vp_of(blk)[i], vs_of(blk)[i]
    set_body_mass(vp, f64(blk[BLOCK.body_mass], blk[BLOCK.nbody]), f64(blk[BLOCK.body_inertia], 3 * blk[BLOCK.nbody]),
                  f64(blk[BLOCK.dof_m0], blk[BLOCK.nv]), body, dof0, mid_period_mass(vp, vs))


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
def set_body_mass(vp, body_mass, body_inertia, dof_m0, body, dof0, mass_kg):
    """The body's mass, its inertia scaled with it, and MuJoCo's diagonal mass ``dof_M0`` of its
    degrees of freedom (``VP.n_mass_dofs`` of them from ``dof0``; a "simple" body keeps it from compiling). The caller has :func:`remass`
    redo the evaluation's mass-dependent stages."""
    ratio = mass_kg / vp[VP.body_mass0_kg]
    body_mass[body] = mass_kg
    body_inertia[3 * body] = vp[VP.inertia0_x] * ratio
    body_inertia[3 * body + 1] = vp[VP.inertia0_y] * ratio
    body_inertia[3 * body + 2] = vp[VP.inertia0_z] * ratio
    for j in range(int(vp[VP.n_mass_dofs])):
        dof_m0[dof0 + j] = vp[VP.m0_0 + j] * ratio
