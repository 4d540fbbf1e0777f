"""Actuator and sensor models between the controller and the plant (paper's future work 3).

Both are off by default (``enabled = false``), and then the flight is exactly the ideal one.

**Actuator** (the thrust-vector servo), evaluated once per control sample on the controller's
command ``u`` (rad), output the gimbal angle ``delta`` (rad) held until the next sample. Its stages
run in the order of JSBSim's ``FGActuator::Run()``, each only when configured:

1. failure on the input: ``zero`` forces it to 0, ``hardover`` to the travel limit on the side of
   the command; ``stuck``
   skips stages 2-7 and holds the previous output;
2. servo dynamics: a first-order lag ``tau delta' = u - delta`` or a second-order servo (``wn``,
   ``zeta``), advanced by its exact solution over the period with the input held (zero-order
   hold). The stage's output is the servo's *average* angle over the coming period, which keeps the
   torque impulse of the continuous servo and so an exact sampled-data linear model of the loop
   (JSBSim discretises the same lag with Tustin's rule; the two agree to second order in the
   period);
4. rate limit: at most ``rate * T`` from the previous output of this stage;
5. deadband of full width ``w``: 0 within ``+/- w/2``, shifted by ``w/2`` outside;
6. hysteresis (backlash) of full width ``w``: the output moves only once the input has moved
   ``w/2`` past it;
7. bias;
8. clip to the position limit.

``saturated`` tells the PID's anti-windup when the rate limit or the clip kept the output from
following (the direction in which it could not follow).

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
    elif cfg.lag_time_constant_s > 0:
        a = np.array([[-1.0 / cfg.lag_time_constant_s]])
        b = np.array([[1.0 / cfg.lag_time_constant_s]])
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


#: Hard-over angle without a position limit, rad.
HARDOVER_DEFAULT_RAD = math.radians(10.0)


class Actuator:
    """The servo of :class:`ActuatorConfig`, sampled at ``period_s``. Call :meth:`update` once per
    control sample with the command (rad); it returns the gimbal angle (rad) for the next period."""

    def __init__(self, cfg: ActuatorConfig, period_s: float) -> None:
        self.cfg = cfg
        self.period_s = period_s
        self.delay_n = int(round(cfg.delay_s / period_s))
        self.rate = math.radians(cfg.rate_limit_deg_s) * period_s if cfg.rate_limit_deg_s > 0 else math.inf
        self.limit = math.radians(cfg.position_limit_deg) if cfg.position_limit_deg > 0 else math.inf
        self.half_dead = 0.5 * math.radians(cfg.deadband_width_deg)
        self.half_hyst = 0.5 * math.radians(cfg.hysteresis_width_deg)
        self.bias = math.radians(cfg.bias_deg)
        self.servo = servo_matrices(cfg, period_s)
        # the same matrices as tuples of floats: the update is a handful of scalar products, which
        # Python does several times faster than numpy does on arrays of one or two elements
        if self.servo is not None:
            ad, bd, cm, dm = self.servo
            self._ad = tuple(tuple(float(v) for v in row) for row in ad)
            self._bd = tuple(float(v) for v in bd[:, 0])
            self._cm = tuple(float(v) for v in cm[0])
            self._dm = float(dm[0, 0])
        self.reset()

    def reset(self) -> None:
        self.queue: deque[float] = deque([0.0] * self.delay_n)
        self.hyst_out = 0.0  # previous output of the hysteresis stage
        self.rate_out = 0.0  # previous output of the rate-limit stage
        self.x: tuple[float, ...] = (0.0,) * (0 if self.servo is None else self.servo[0].shape[0])
        self.delta = 0.0
        self.saturated = 0  # +1 / -1 when the command exceeds what can be delivered

    # -- the stages, in FGActuator's order -----------------------------------------------------

    def _fail(self, t_s: float, u: float) -> float:
        cfg = self.cfg
        if cfg.failure == "zero":
            return 0.0
        hard = self.limit if math.isfinite(self.limit) else HARDOVER_DEFAULT_RAD
        return math.copysign(hard, u) if u else hard  # FGActuator: clipmax * sign(input), sign(0) = +1

    def _lag(self, c: float) -> float:
        x = self.x
        if len(x) == 1:
            (x0,) = x
            out = self._cm[0] * x0 + self._dm * c  # the average over the coming period
            self.x = (self._ad[0][0] * x0 + self._bd[0] * c,)
            return out
        x0, x1 = x
        (a00, a01), (a10, a11) = self._ad
        out = (self._cm[0] * x0 + self._cm[1] * x1) + self._dm * c
        self.x = ((a00 * x0 + a01 * x1) + self._bd[0] * c, (a10 * x0 + a11 * x1) + self._bd[1] * c)
        return out

    def _rate_limit(self, c: float) -> float:
        step = c - self.rate_out
        if abs(step) > self.rate:
            c = self.rate_out + math.copysign(self.rate, step)
        self.rate_out = c
        return c

    def _deadband(self, c: float) -> float:
        if c < -self.half_dead:
            return c + self.half_dead
        if c > self.half_dead:
            return c - self.half_dead
        return 0.0

    def _hysteresis(self, c: float) -> float:
        if c > self.hyst_out:
            self.hyst_out = max(self.hyst_out, c - self.half_hyst)
        elif c < self.hyst_out:
            self.hyst_out = min(self.hyst_out, c + self.half_hyst)
        return self.hyst_out

    def _delay(self, c: float) -> float:
        self.queue.append(c)
        return self.queue.popleft()

    def update(self, t_s: float, u_rad: float) -> float:
        cfg = self.cfg
        failed = cfg.failure != "none" and t_s >= cfg.failure_time_s
        if failed and cfg.failure == "stuck":
            self.saturated = 0
            return self.delta
        c = self._fail(t_s, u_rad) if failed else u_rad
        if self.delay_n:
            c = self._delay(c)
        if self.servo is not None:
            c = self._lag(c)
        cut = 0.0  # what the rate limit and the clip took away, in the command's direction
        if self.rate != math.inf:
            before = c
            c = self._rate_limit(c)
            cut += before - c
        if self.half_dead:
            c = self._deadband(c)
        if self.half_hyst:
            c = self._hysteresis(c)
        c += self.bias
        clipped = min(max(c, -self.limit), self.limit)
        cut += c - clipped
        self.saturated = 0 if abs(cut) <= 1e-15 else (1 if cut > 0 else -1)
        self.delta = clipped
        return clipped


class Sensor:
    """The sensor of :class:`SensorConfig`, called at every control sample (period ``period_s``)."""

    def __init__(self, cfg: SensorConfig, period_s: float) -> None:
        self.cfg = cfg
        self.every = cfg.periods_per_sample(period_s)
        self.dt = self.every * period_s
        self.delay_n = int(round(cfg.delay_s / self.dt))
        self.alpha = -math.expm1(-self.dt / cfg.lag_s) if cfg.lag_s > 0 else 1.0
        self.reset()

    def reset(self) -> None:
        cfg = self.cfg
        self.rng = np.random.default_rng(np.random.SeedSequence(cfg.seed))
        self._block: list[float] = []  # normals drawn ahead, in the stream's order
        self._next = 0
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
                self.drift += d(cfg.drift_deg_sqrt_s) * math.sqrt(self.dt) * self._normal()
            n1, n2 = self._normal(), self._normal()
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

    def _normal(self) -> float:
        """The stream's next standard normal. Drawn 4096 at a time: numpy's generator gives the
        same sequence whether its normals are drawn one, two or many per call."""
        if self._next >= len(self._block):
            self._block, self._next = self.rng.standard_normal(4096).tolist(), 0
        self._next += 1
        return self._block[self._next - 1]
