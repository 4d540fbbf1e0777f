"""The PID loop's exact sampled-data model in closed form, for searches that score thousands of
gain sets: the plant discretised with a zero-order hold (``expm``), the controller's difference
equations, and the response on the sample grid from the eigen-decomposition of the discrete closed
loop (exact: the inputs are piecewise constant on the grid). It equals :func:`.model.closed_loop`
with ``sample_period_s`` (tested), only faster to build; no python-control here.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from .. import linear
from ..config import Scenario, Vehicle


@functools.lru_cache(maxsize=64)
def _plant_zoh(v: Vehicle, T: float) -> tuple[np.ndarray, np.ndarray]:
    """The pitch plant discretised with a zero-order hold (``expm`` of the augmented matrix); it
    does not depend on the gains, so it is computed once per vehicle."""
    i = v.inertia_yy_kg_m2
    a = np.array([[0.0, 1.0], [-v.restoring_stiffness_n_m_rad / i, -v.pitch_damping_n_m_s_rad / i]])
    b = np.array([[0.0, 0.0], [v.control_effectiveness_n_m_rad / i, 1.0 / i]])
    big = np.zeros((4, 4))
    big[:2, :2], big[:2, 2:] = a * T, b * T
    e = expm(big)
    return e[:2, :2], e[:2, 2:]


def sampled_loop(s: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Discrete closed loop at the control period: state ``[theta, q, integral, filter]``, inputs
    ``[r, m_dist]``, outputs ``[theta, u]``; built from the closed forms (plant ZOH by ``expm``,
    controller by its exact difference equations). Equal to :func:`mpbft_mj.linear.closed_loop`
    with ``sample_period_s`` (tested), only faster to build."""
    c, T = s.controller, s.sim.control_period_s
    ad, bd = _plant_zoh(s.vehicle, T)  # plant x+ = ad x + bd [u, d]
    tau = c.derivative_filter_s
    alpha = -math.expm1(-T / tau)
    meas = c.derivative_on == "measurement"
    # controller: S+ = S + T (r - th); f+ = f + alpha (z - f); u = kp (r - th) + ki S + kd (z - f)/tau
    zr, zth = (0.0, -1.0) if meas else (1.0, -1.0)
    du_r = c.kp + c.kd * zr / tau
    du_th = -c.kp + c.kd * zth / tau
    du_s, du_f = c.ki, -c.kd / tau
    A = np.zeros((4, 4))
    B = np.zeros((4, 2))
    # plant rows with u substituted
    A[:2, :2] = ad + np.outer(bd[:, 0], [du_th, 0.0])
    A[:2, 2] = bd[:, 0] * du_s
    A[:2, 3] = bd[:, 0] * du_f
    B[:2, 0] = bd[:, 0] * du_r
    B[:2, 1] = bd[:, 1]
    A[2, :] = [-T, 0.0, 1.0, 0.0]
    B[2, 0] = T
    A[3, :] = [alpha * zth, 0.0, 0.0, 1.0 - alpha]
    B[3, 0] = alpha * zr
    C = np.array([[1.0, 0.0, 0.0, 0.0], [du_th, 0.0, du_s, du_f]])
    D = np.array([[0.0, 0.0], [du_r, 0.0]])
    return A, B, C, D


class _Unstable(Exception):
    """The sampled closed loop has a pole on or outside the unit circle."""


@dataclass(frozen=True)
class Grid:
    """What a case's response needs besides the gains: the sample grid, the samples to evaluate,
    the inputs, their change points and the initial state (computed once per case)."""

    t_s: np.ndarray
    idx: np.ndarray
    u_in: np.ndarray
    changes: np.ndarray
    du: np.ndarray
    x0_plant: np.ndarray
    ramps: bool

    @classmethod
    def of(cls, s: Scenario, stride: int = 1) -> "Grid":
        n = s.sim.n_samples
        t = np.arange(n) * s.sim.control_period_s
        r = linear.reference_samples(s, t)
        d, rate = linear.disturbance_samples(s, t)
        u_in = np.vstack([r, d])
        du = np.diff(u_in, axis=1, prepend=np.zeros((2, 1)))
        changes = np.nonzero(np.any(du != 0.0, axis=0))[0]
        if stride > 1:  # every stride-th sample, plus the samples right after each input change
            extra = np.concatenate([changes + o for o in range(3)] + [np.array([n - 1])])
            idx = np.unique(np.concatenate([np.arange(0, n, stride), extra[extra < n]]))
        else:
            idx = np.arange(n)
        return cls(t, idx, u_in, changes, du, linear.initial_state(s), bool(np.any(rate != 0.0)))


def fast_response(s: Scenario, A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray,
                  grid: Grid) -> tuple[np.ndarray, np.ndarray] | None:
    """``(theta, u)`` at the samples ``grid.idx`` in closed form from the eigen-decomposition of
    ``A``: exact, since the inputs are piecewise constant on the grid. None when the loop is not
    stable, has ramp inputs, or its eigenvectors are too ill-conditioned (then
    :func:`linear.response` is the way)."""
    if grid.ramps:
        return None
    lam, vec = np.linalg.eig(A)
    if np.max(np.abs(lam)) >= 1.0 - 1e-12:
        raise _Unstable
    if np.linalg.cond(vec) > 1e8:
        return None
    vinv = np.linalg.inv(vec)
    k = grid.idx
    log_lam = np.log(lam.astype(complex))[:, None]
    x0 = grid.x0_plant[[0, 1, 3, 4]]  # the response loop's state less its ramp state
    x = (vec @ (np.exp(log_lam * k[None, :]) * (vinv @ x0)[:, None])).real  # A**k x0
    inv_ia = np.linalg.inv(np.eye(4) - A)
    for j in grid.changes:
        # an input step at sample j adds (I - A**(k-j)) (I - A)^-1 B du for k >= j
        w = vinv @ (inv_ia @ (B @ grid.du[:, j]))
        after = k >= j
        kk = k[after] - j
        x[:, after] += (vec @ w).real[:, None] - (vec @ (np.exp(log_lam * kk[None, :]) * w[:, None])).real
    y = C @ x + D @ grid.u_in[:, k]
    return y[0], y[1]
