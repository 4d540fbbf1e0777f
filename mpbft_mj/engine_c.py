"""The run loop over a compiled batch (:class:`mpbft_mj.physics.batch.Batch`)."""

from __future__ import annotations

import math
from typing import Any, Callable, Sequence

import mujoco
import numpy as np

from .errors import SimulationDiverged
from .physics.batch import MAX_CHUNK_STEPS, Batch
from .physics.plant import VS


def _touchdown_record(batch: Batch, i: int, scratch: dict) -> dict:
    """The first contact of vehicle ``i`` within the free step the compiled laws kept: the contact
    instant is the root of the feet's ground gap (MuJoCo's ``mj_geomDistance``) along the cubic
    Hermite interpolant of that step (bisection to 1e-12 of a step)."""
    v = batch.vs[i]
    kind = batch.kind
    nq, nv = kind.segment_sizes
    q0 = np.array([v[VS.pq0_0 + j] for j in range(nq)])
    v0 = np.array([v[VS.pv0_0 + j] for j in range(nv)])
    q1 = np.array([v[VS.pq1_0 + j] for j in range(nq)])
    v1 = np.array([v[VS.pv1_0 + j] for j in range(nv)])
    t0, h, k = v[VS.pend_t0_s], v[VS.pend_h_s], int(v[VS.pend_k])
    pos, vel = kind.hermite(i, q0, v0, q1, v1, h)
    lo, hi = 0.0, 1.0
    gap = lambda x: kind.gap_m(i, pos(x), scratch)  # noqa: E731
    if gap(0.0) <= 0.0:  # already touching at the start of the step
        hi = 0.0
    else:
        while hi - lo > 1e-12:
            mid = 0.5 * (lo + hi)
            if gap(mid) > 0.0:
                lo = mid
            else:
                hi = mid
    qc, vc = pos(hi), vel(hi)
    t_c = t0 + hi * h
    s = batch.scenarios[i]
    isp_g0 = s.engine.isp_s * 9.80665
    thrust = v[VS.pend_thrust_n]
    burnt = (t_c - k * s.sim.control_period_s) * thrust / isp_g0 if isp_g0 > 0 else 0.0
    mass = max(float(v[VS.pend_mass_kg]) - burnt, s.vehicle.mass_kg - s.engine.propellant_kg)
    v[VS.pend] = 0.0
    return {"time_s": t_c, **kind.touchdown_state(i, qc, vc), "mass_kg": mass,
            "propellant_used_kg": s.vehicle.mass_kg - mass}


def run(batch: Batch, *, on_sample: Callable[[int, float], None] | None = None) -> list:
    """Fly every vehicle of ``batch``; one trace each."""
    from .engine import MujocoWarnings, _warning_text

    sim = batch.sim
    n, sub, h = sim.n_samples, sim.substeps, sim.physics_dt_s
    total = (n - 1) * sub
    batch.reset()
    warned = MujocoWarnings()
    scratch: dict = {}
    reason = None
    batch.install()
    warned.install()
    try:
        while batch.steps_done < total:
            chunk = min(MAX_CHUNK_STEPS // sub * sub or sub, total - batch.steps_done)
            batch.step(chunk)
            for i in batch.pending_touchdowns():
                batch.events[i]["touchdown"] = _touchdown_record(batch, i, scratch)
            if warned.first is not None or abs(batch.data.time - batch.steps_done * h) > 0.25 * h:
                reason = "SimulationDiverged: " + (warned.message(batch.data.time) if warned.first
                                                   else _warning_text(batch.data, batch.steps_done * h))
                break
            if not batch.active.any():
                break
            if on_sample is not None:
                k = batch.steps_done // sub
                on_sample(k - 1, k * sim.control_period_s)
        if reason is None and batch.active.any():
            batch.finish()
    finally:
        warned.remove()
        batch.remove()
    return [batch.trace(i, reason) for i in range(batch.n)]


def fly(scenario, **kw) -> Any:
    return run(Batch([scenario], **kw))[0]
