"""Actuator and sensor models between the controller and the plant (paper's future work 3).

Both are off by default (``enabled = false``), and then the flight is exactly the ideal one.

**Actuator** (the thrust-vector servo), evaluated once per control sample on the controller's
command ``u`` (rad), output the gimbal angle ``delta`` (rad) held until the next sample. In order:
failure (zero / hardover / stuck from ``failure_time_s``), transport delay (whole control periods),
deadband, backlash (hysteresis), bias, rate limit, position limit, then the servo dynamics: a
first-order lag ``tau delta' = c - delta`` or a second-order servo (``wn``, ``zeta``), each advanced by
its exact solution over the period with the input held (zero-order hold); the plant gets the servo's
average angle over the period, so the loop keeps an exact sampled-data linear model. ``saturated`` tells the PID's anti-windup when the command is beyond
what the actuator can deliver.

**Sensor**, evaluated at each control sample on the true pitch and rate, updating at its own sample
period (a whole multiple of the control period) and holding in between: bias, random-walk drift
(``drift_deg_sqrt_s``: the standard deviation grows as ``sigma sqrt(t)``), white noise (seeded), a
first-order lag, a delay of whole sensor samples, and quantisation, in that order.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from scipy.linalg import expm

from .errors import ConfigError
from .params import ActuatorConfig, SensorConfig

def servo_matrices(cfg: ActuatorConfig, period_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """The servo's linear dynamics over one control period with its input held, exactly:
    ``x+ = Ad x + Bd c`` and the *average* output over the period ``delta = Cm x + Dm c`` (the
    plant receives the gimbal angle held for the period: its average keeps the torque impulse of
    the continuous servo). None for no dynamics."""
    if cfg.natural_frequency_rad_s > 0:
        wn, z = cfg.natural_frequency_rad_s, cfg.damping_ratio
        a = np.array([[0.0, 1.0], [-wn * wn, -2.0 * z * wn]])
        b = np.array([[0.0], [wn * wn]])
    elif cfg.lag_s > 0:
        a = np.array([[-1.0 / cfg.lag_s]])
        b = np.array([[1.0 / cfg.lag_s]])
    else:
        return None
    n = a.shape[0]
    # [x; c; integral of x] over t: the augmented exponential gives the state and its integral.
    big = np.zeros((2 * n + 1, 2 * n + 1))
    big[:n, :n], big[:n, n:n + 1] = a, b
    big[n + 1:, :n] = np.eye(n)
    e = expm(big * period_s)
    ad, bd = e[:n, :n], e[:n, n:n + 1]
    cm, dm = e[n + 1:, :n] / period_s, e[n + 1:, n:n + 1] / period_s
    return ad, bd, cm[:1], dm[:1]


class Actuator:
    """The servo of :class:`ActuatorConfig`, sampled at ``period_s``. Call :meth:`update` once per
    control sample with the command (rad); it returns the gimbal angle (rad) for the next period."""

    def __init__(self, cfg: ActuatorConfig, period_s: float) -> None:
        self.cfg = cfg
        self.period_s = period_s
        self.delay_n = int(round(cfg.delay_s / period_s))
        self.rate = math.radians(cfg.rate_limit_deg_s) * period_s if cfg.rate_limit_deg_s > 0 else math.inf
        self.limit = math.radians(cfg.position_limit_deg) if cfg.position_limit_deg > 0 else math.inf
        self.dead = math.radians(cfg.deadband_deg)
        self.play = math.radians(cfg.backlash_deg)
        self.bias = math.radians(cfg.bias_deg)
        self.servo = servo_matrices(cfg, period_s)
        self.reset()

    def reset(self) -> None:
        self.queue: deque[float] = deque([0.0] * self.delay_n)
        self.out_play = 0.0  # backlash output
        self.slewed = 0.0  # rate-limited command
        self.x = np.zeros(0 if self.servo is None else self.servo[0].shape[0])
        self.delta = 0.0
        self.saturated = 0  # +1 / -1 when the command exceeds what can be delivered
        self.k = 0

    def _play(self, c: float) -> float:
        half = 0.5 * self.play
        if c > self.out_play + half:
            self.out_play = c - half
        elif c < self.out_play - half:
            self.out_play = c + half
        return self.out_play

    def update(self, t_s: float, u_rad: float) -> float:
        cfg = self.cfg
        if cfg.failure != "none" and t_s >= cfg.failure_time_s:
            if cfg.failure == "stuck":
                return self.delta
            hard = self.limit if math.isfinite(self.limit) else math.radians(10.0)
            u_rad = 0.0 if cfg.failure == "zero" else math.copysign(hard, self.delta or 1.0)
        if self.delay_n:
            self.queue.append(u_rad)
            u_rad = self.queue.popleft()
        c = u_rad
        if abs(c) <= self.dead:
            c = 0.0
        elif self.dead:
            c -= math.copysign(self.dead, c)
        if self.play:
            c = self._play(c)
        c += self.bias
        wanted = c
        step = c - self.slewed
        if abs(step) > self.rate:
            c = self.slewed + math.copysign(self.rate, step)
        c = min(max(c, -self.limit), self.limit)
        self.slewed = c
        # for the PID's anti-windup: the direction in which the servo could not follow the command
        gap = wanted - c
        self.saturated = 0 if abs(gap) <= 1e-15 else (1 if gap > 0 else -1)
        if self.servo is None:
            self.delta = c
        else:
            ad, bd, cm, dm = self.servo
            self.delta = float(cm[0] @ self.x + dm[0, 0] * c)  # the average over the coming period
            self.x = ad @ self.x + bd[:, 0] * c
        return self.delta


class Sensor:
    """The sensor of :class:`SensorConfig`, called at every control sample (period ``period_s``)."""

    def __init__(self, cfg: SensorConfig, period_s: float) -> None:
        self.cfg = cfg
        every = cfg.sample_period_s / period_s if cfg.sample_period_s > 0 else 1.0
        if abs(every - round(every)) > 1e-6 or round(every) < 1:
            raise ConfigError(f"sensor.sample_period_s = {cfg.sample_period_s!r} is not a whole multiple of the "
                              f"control period {period_s!r} s")
        self.every = int(round(every))
        self.dt = self.every * period_s
        self.delay_n = int(round(cfg.delay_s / self.dt))
        self.alpha = -math.expm1(-self.dt / cfg.lag_s) if cfg.lag_s > 0 else 1.0
        self.reset()

    def reset(self) -> None:
        cfg = self.cfg
        self.rng = np.random.default_rng(np.random.SeedSequence(cfg.seed))
        self.drift = 0.0
        self.filtered: tuple[float, float] | None = None
        self.queue: deque[tuple[float, float]] = deque()
        self.held = (0.0, 0.0)
        self.k = 0

    def measure(self, theta_rad: float, q_rad_s: float) -> tuple[float, float]:
        """Measured (pitch rad, rate rad/s) for this control sample."""
        cfg = self.cfg
        if self.k % self.every == 0:
            d = math.radians
            if self.k:
                self.drift += d(cfg.drift_deg_sqrt_s) * math.sqrt(self.dt) * self.rng.standard_normal()
            n1, n2 = self.rng.standard_normal(2)
            th = theta_rad + d(cfg.bias_deg) + self.drift + d(cfg.noise_deg) * n1
            q = q_rad_s + d(cfg.rate_bias_deg_s) + d(cfg.rate_noise_deg_s) * n2
            if self.filtered is None:
                self.filtered = (th, q)
            else:
                f = self.filtered
                self.filtered = (f[0] + self.alpha * (th - f[0]), f[1] + self.alpha * (q - f[1]))
            self.queue.append(self.filtered)
            out = self.queue.popleft() if len(self.queue) > self.delay_n else self.queue[0]
            if cfg.quantisation_deg > 0:
                step = d(cfg.quantisation_deg)
                out = (step * round(out[0] / step), out[1])
            self.held = out
        self.k += 1
        return self.held
