"""A landing's first contact, recorded: the instant within the free step the compiled laws kept
(:func:`mpbft_mj.physics.contact.watch_touchdown`) and the vehicle's state then.

The compiled passive callback keeps a landing vehicle's feet out of contact until a step ends
with a foot below the pad; that step was flown free, and its start and end states are saved. Here
the contact instant is the root of the feet's ground gap (MuJoCo's ``mj_geomDistance``) along the
cubic Hermite interpolant of that step, by bisection to 1e-12 of a step.
"""

from __future__ import annotations

import numpy as np

from ..config import STANDARD_GRAVITY_M_S2
from .plant import VS


def _segment(v: np.ndarray, first: int, size: int) -> np.ndarray:
    return np.array([v[first + j] for j in range(size)])


def record(batch, i: int, scratch: dict) -> dict:
    """Vehicle ``i``'s touchdown record: time (s), vertical and lateral speed (m/s), tilt (deg)
    and its rate (deg/s), mass (kg) and the propellant used (kg) at first contact."""
    v = batch.vs[i]
    kind = batch.kind
    nq, nv = kind.segment_sizes
    q0, v0 = _segment(v, VS.pq0_0, nq), _segment(v, VS.pv0_0, nv)
    q1, v1 = _segment(v, VS.pq1_0, nq), _segment(v, VS.pv1_0, nv)
    t0, h, k = v[VS.pend_t0_s], v[VS.pend_h_s], int(v[VS.pend_k])
    pos, vel = kind.hermite(i, q0, v0, q1, v1, h)
    x = _first_contact(lambda f: kind.gap_m(i, pos(f), scratch))
    t_c = t0 + x * h
    s = batch.scenarios[i]
    isp_g0 = s.engine.isp_s * STANDARD_GRAVITY_M_S2
    burnt = (t_c - k * s.sim.control_period_s) * v[VS.pend_thrust_n] / isp_g0 if isp_g0 > 0 else 0.0
    mass = max(float(v[VS.pend_mass_kg]) - burnt, s.vehicle.mass_kg - s.engine.propellant_kg)
    v[VS.pend] = 0.0
    return {"time_s": t_c, **kind.touchdown_state(i, pos(x), vel(x)), "mass_kg": mass,
            "propellant_used_kg": s.vehicle.mass_kg - mass}


def _first_contact(gap) -> float:
    """The fraction of the step at which ``gap(x)`` first reaches 0 (0 if it starts touching)."""
    if gap(0.0) <= 0.0:
        return 0.0
    lo, hi = 0.0, 1.0
    while hi - lo > 1e-12:
        mid = 0.5 * (lo + hi)
        if gap(mid) > 0.0:
            lo = mid
        else:
            hi = mid
    return hi
