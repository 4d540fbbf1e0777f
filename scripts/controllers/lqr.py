"""An LQR attitude controller with integral action, designed with python-control on the bench's
own linear model of the vehicle, flown through ``[controller] type = "python"``.

Design (discrete, at the scenario's control period ``T``): the plant's pitch dynamics
``[theta, q]`` (``mpbft_mj.linear_model(scenario).plant``, zero-order hold), augmented with the integral of the pitch
error ``z[k+1] = z[k] + T (r - theta[k])``; ``control.dlqr`` gives the gain ``K`` for the weights
below, and the law is ``u = -K [theta - r, q, z]`` on the measured pitch and rate. The
integrator removes the steady-state error the paper's PID leaves (its integral gain is tiny).

Fly it: ``mpbft flight-test --config scripts/controllers/lqr.toml``.
"""

from __future__ import annotations

import numpy as np


class LQRWithIntegral:
    def __init__(self, scenario: str = "pitch-step", q_theta: float = 400.0, q_rate: float = 20.0,
                 q_integral: float = 2000.0, r_u: float = 1.0) -> None:
        import control

        import mpbft_mj as mp

        sc = mp.load_scenario(scenario)
        self.period_s = sc.sim.control_period_s
        plant = control.c2d(mp.linear_model(sc).plant, self.period_s, "zoh")
        a, b = np.asarray(plant.A), np.asarray(plant.B)[:, :1]  # input 0: the gimbal angle (1: disturbance)
        t = self.period_s
        # states [e = theta - r, q, z = sum (r - theta) T]; r constant between command changes
        a_aug = np.block([[a, np.zeros((2, 1))], [np.array([[-t, 0.0]]), np.ones((1, 1))]])
        b_aug = np.vstack([b, [[0.0]]])
        k, _, _ = control.dlqr(a_aug, b_aug, np.diag([q_theta, q_rate, q_integral]), np.array([[r_u]]))
        self.k = np.asarray(k)[0]
        self.weights = (q_theta, q_rate, q_integral, r_u)
        self.reset()

    def reset(self) -> None:
        self.z = 0.0
        self.e_prev = None

    def step(self, t_s: float, measurement, reference_rad: float) -> float:
        e = measurement.theta_rad - reference_rad
        if self.e_prev is not None:
            self.z += self.period_s * (-self.e_prev)  # z[k] = z[k-1] + T (r - theta)[k-1]
        self.e_prev = e
        return float(-(self.k[0] * e + self.k[1] * measurement.q_rad_s + self.k[2] * self.z))

    def describe(self) -> str:
        return (f"LQR with integral action, K = [{self.k[0]:.4g}, {self.k[1]:.4g}, {self.k[2]:.4g}] "
                f"(Q = diag{self.weights[:3]}, R = {self.weights[3]:g}; dlqr at {self.period_s:g} s)")
