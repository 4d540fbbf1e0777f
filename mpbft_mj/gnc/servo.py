"""The servo's exact discretisation (numpy and scipy only: the linear reference uses it too, and
the compiled actuator's parameters are built from it, :func:`mpbft_mj.gnc.devices.actuator_params`)."""

from __future__ import annotations

import numpy as np


def servo_matrices(cfg, period_s: float):
    """The servo's linear dynamics over one control period with its input held, exactly:
    ``x+ = Ad x + Bd c`` and the *average* output over the period ``delta = Cm x + Dm c`` (the
    plant receives the gimbal angle held for the period: its average keeps the torque impulse of
    the continuous servo). None for no dynamics."""
    if cfg.natural_frequency_rad_s > 0:
        wn, z = cfg.natural_frequency_rad_s, cfg.damping_ratio
        a = np.array([[0.0, 1.0], [-wn * wn, -2.0 * z * wn]])
        b = np.array([[0.0], [wn * wn]])
    elif cfg.lag_time_constant_s > 0:
        a = np.array([[-1.0 / cfg.lag_time_constant_s]])
        b = np.array([[1.0 / cfg.lag_time_constant_s]])
    else:
        return None
    from scipy.linalg import expm

    n = a.shape[0]
    # [x; c; integral of x] over t: the augmented exponential gives the state and its integral.
    big = np.zeros((2 * n + 1, 2 * n + 1))
    big[:n, :n], big[:n, n:n + 1] = a, b
    big[n + 1:, :n] = np.eye(n)
    e = expm(big * period_s)
    ad, bd = e[:n, :n], e[:n, n:n + 1]
    cm, dm = e[n + 1:, :n] / period_s, e[n + 1:, n:n + 1] / period_s
    return ad, bd, cm[:1], dm[:1]
