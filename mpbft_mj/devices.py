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
from typing import Any, Sequence

import numpy as np
from scipy.linalg import expm

from .lanes import Scalar, backend, lane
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

_FAILURES = {"none": 0, "zero": 1, "hardover": 2, "stuck": 3}


class Actuator:
    """The servo of :class:`ActuatorConfig`, sampled at ``period_s``, for one vehicle or, over
    lanes (:mod:`mpbft_mj.lanes`), for several (a sequence of configs, one per vehicle). Call
    :meth:`update` once per control sample with the command (rad); it returns the gimbal angle
    (rad) for the next period. Each stage acts only in the lanes configured for it; the others
    pass the value through untouched."""

    def __init__(self, cfg: "ActuatorConfig | Sequence[ActuatorConfig]", period_s: float) -> None:
        cfgs = [cfg] if isinstance(cfg, ActuatorConfig) else list(cfg)
        self.cfg = cfgs[0]
        self.n, xp = len(cfgs), backend(len(cfgs))
        self.xp = xp
        self.period_s = period_s
        delays = [int(round(c.delay_s / period_s)) for c in cfgs]
        self.delay_n = delays[0] if self.n == 1 else max(delays)
        self._delays = lane(delays, int)
        self._has_delay = any(delays)
        rates = [math.radians(c.rate_limit_deg_s) * period_s if c.rate_limit_deg_s > 0 else math.inf for c in cfgs]
        self.rate = lane(rates)
        self._has_rate, self._rate_lanes = any(r != math.inf for r in rates), lane([r != math.inf for r in rates], bool)
        limits = [math.radians(c.position_limit_deg) if c.position_limit_deg > 0 else math.inf for c in cfgs]
        self.limit = lane(limits)
        self._hard = lane([x if math.isfinite(x) else HARDOVER_DEFAULT_RAD for x in limits])
        self.half_dead = lane([0.5 * math.radians(c.deadband_width_deg) for c in cfgs])
        self.half_hyst = lane([0.5 * math.radians(c.hysteresis_width_deg) for c in cfgs])
        self._has_dead = any(c.deadband_width_deg for c in cfgs)
        self._has_hyst = any(c.hysteresis_width_deg for c in cfgs)
        self.bias = lane([math.radians(c.bias_deg) for c in cfgs])
        self._zero = lane([0.0] * self.n)
        self._failure = lane([_FAILURES[c.failure] for c in cfgs], int)
        self._failure_time = lane([c.failure_time_s for c in cfgs])
        self._can_fail = any(c.failure != "none" for c in cfgs)
        # the servo of each lane (order 0: none, 1: lag, 2: second order), its matrices as lanes
        servos = [servo_matrices(c, period_s) for c in cfgs]
        self.servo = servos[0] if self.n == 1 else None
        self._order = lane([0 if sv is None else sv[0].shape[0] for sv in servos], int)
        self._orders = {0 if sv is None else sv[0].shape[0] for sv in servos}

        def entry(get: Any) -> Any:
            return lane([0.0 if sv is None else float(get(sv)) for sv in servos])

        def pick(sv: Any, m: int, i: int, j: int) -> float:
            a = sv[m]
            return a[i, j] if a.shape[0] > i and a.shape[1] > j else 0.0

        self._ad = [[entry(lambda sv, i=i, j=j: pick(sv, 0, i, j)) for j in range(2)] for i in range(2)]
        self._bd = [entry(lambda sv, i=i: pick(sv, 1, i, 0)) for i in range(2)]
        self._cm = [entry(lambda sv, j=j: pick(sv, 2, 0, j)) for j in range(2)]
        self._dm = entry(lambda sv: sv[3][0, 0])
        self.reset()

    def reset(self) -> None:
        zero = self._zero
        n_hist = self.delay_n + 1
        self._hist = [0.0] * n_hist if self.n == 1 else np.zeros((n_hist, self.n))  # the delay line
        self._calls = 0 * self._delays  # updates taken (a stuck lane takes none)
        self.hyst_out = zero  # previous output of the hysteresis stage
        self.rate_out = zero  # previous output of the rate-limit stage
        self.x = (zero, zero)  # the servo's state (second component used by second-order servos)
        self.delta = zero
        self.saturated = 0 if self.n == 1 else np.zeros(self.n)  # +1 / -1 when the command exceeds what can be delivered

    # -- the stages, in FGActuator's order, over lanes ----------------------------------------

    def _fail(self, failure: Any, u: Any) -> Any:
        xp = self.xp
        hard = xp.where(u != 0.0, _copysign(xp, self._hard, u), self._hard)  # FGActuator: clipmax * sign(input), sign(0) = +1
        return xp.where(failure == 1, 0.0, xp.where(failure == 2, hard, u))

    def _delay(self, c: Any, moving: Any) -> Any:
        """The value ``delay`` updates ago (0 before there was one)."""
        n_hist = self.delay_n + 1
        if self.n == 1:
            if not moving:
                return c
            self._hist[self._calls % n_hist] = c
            return self._hist[(self._calls - self._delays) % n_hist]
        lanes_ = np.arange(self.n)
        write = self._calls % n_hist
        hist = self._hist
        hist[write, lanes_] = np.where(moving, c, hist[write, lanes_])
        return hist[(self._calls - self._delays) % n_hist, lanes_]

    def _lag(self, c: Any) -> tuple[Any, tuple[Any, Any]]:
        """The servo's average angle over the coming period, and its next state."""
        xp = self.xp
        x0, x1 = self.x
        (a00, a01), (a10, a11) = self._ad
        (b0, b1), (c0, c1), dm = self._bd, self._cm, self._dm
        order = self._order
        out = c
        x = (x0, x1)
        if 1 in self._orders:
            first = order == 1
            out = xp.where(first, c0 * x0 + dm * c, out)
            x = (xp.where(first, a00 * x0 + b0 * c, x[0]), x[1])
        if 2 in self._orders:
            second = order == 2
            out = xp.where(second, (c0 * x0 + c1 * x1) + dm * c, out)
            x = (xp.where(second, (a00 * x0 + a01 * x1) + b0 * c, x[0]),
                 xp.where(second, (a10 * x0 + a11 * x1) + b1 * c, x[1]))
        return out, x

    def _rate_limit(self, c: Any) -> Any:
        xp = self.xp
        step = c - self.rate_out
        return xp.where(xp.abs(step) > self.rate, self.rate_out + _copysign(xp, self.rate, step), c)

    def _deadband(self, c: Any) -> Any:
        xp, h = self.xp, self.half_dead
        return xp.where(c < -h, c + h, xp.where(c > h, c - h, 0.0))

    def _hysteresis(self, c: Any) -> Any:
        xp, prev, h = self.xp, self.hyst_out, self.half_hyst
        return xp.where(c > prev, xp.maximum(prev, c - h), xp.where(c < prev, xp.minimum(prev, c + h), prev))

    def update(self, t_s: float, u_rad: Any) -> Any:
        xp = self.xp
        stuck = moving = None
        c = u_rad
        if self._can_fail:
            failed = (self._failure != 0) & (t_s >= self._failure_time)
            failure = xp.where(failed, self._failure, 0)
            stuck = failure == 3
            if self.n == 1 and stuck:
                self.saturated = 0
                return self.delta
            moving = xp.logical_not(stuck)
            c = self._fail(failure, u_rad)
        if self._has_delay:
            c = self._delay(c, True if moving is None else moving)
        x = self.x
        if self._orders != {0}:
            c, x = self._lag(c)
        cut = self._zero  # what the rate limit and the clip took away, in the command's direction
        rate_out = self.rate_out
        if self._has_rate:
            before = c
            c = self._rate_limit(c)
            cut = xp.where(self._rate_lanes, cut + (before - c), cut)
            rate_out = xp.where(self._rate_lanes, c, rate_out)
        if self._has_dead:
            c = xp.where(self.half_dead != 0.0, self._deadband(c), c)
        hyst_out = self.hyst_out
        if self._has_hyst:
            hyst_out = xp.where(self.half_hyst != 0.0, self._hysteresis(c), hyst_out)
            c = xp.where(self.half_hyst != 0.0, hyst_out, c)
        c = c + self.bias
        clipped = xp.minimum(xp.maximum(c, -self.limit), self.limit)
        cut = cut + (c - clipped)
        saturated = xp.where(xp.abs(cut) <= 1e-15, 0, xp.where(cut > 0, 1, -1))
        if stuck is not None and self.n > 1:  # stuck lanes: the previous output, nothing moves
            keep = stuck
            clipped = np.where(keep, self.delta, clipped)
            saturated = np.where(keep, 0, saturated)
            x = (np.where(keep, self.x[0], x[0]), np.where(keep, self.x[1], x[1]))
            rate_out = np.where(keep, self.rate_out, rate_out)
            hyst_out = np.where(keep, self.hyst_out, hyst_out)
        if self._has_delay:
            self._calls = self._calls + (1 if moving is None else moving.astype(int) if self.n > 1 else int(moving))
        self.x, self.rate_out, self.hyst_out = x, rate_out, hyst_out
        self.saturated = saturated
        self.delta = clipped
        return clipped


def _copysign(xp: Any, magnitude: Any, sign: Any) -> Any:
    return math.copysign(magnitude, sign) if xp is Scalar else np.copysign(magnitude, sign)


class Sensor:
    """The sensor of :class:`SensorConfig`, called at every control sample (period ``period_s``),
    for one vehicle or, over lanes, for several (a sequence of configs, one per vehicle; each with
    its own sample period, seed, and delay)."""

    #: normals drawn at a time from each lane's stream (numpy gives the same sequence whether
    #: they are drawn one, two or many per call)
    BLOCK = 4096

    def __init__(self, cfg: "SensorConfig | Sequence[SensorConfig]", period_s: float, *, stream: int = 0) -> None:
        """``stream``: which of the seed's independent noise streams (0, the pitch axis', is the
        seed's own; the 6-DOF vehicle's yaw and roll axes measure with streams 1 and 2)."""
        cfgs = [cfg] if isinstance(cfg, SensorConfig) else list(cfg)
        self.stream = int(stream)
        self.cfg = cfgs[0]
        self.n, self.xp = len(cfgs), backend(len(cfgs))
        d = math.radians
        every = [c.periods_per_sample(period_s) for c in cfgs]
        self.every = lane(every, int)
        dts = [e * period_s for e in every]
        self.dt = lane(dts)
        delays = [int(round(c.delay_s / dt)) for c, dt in zip(cfgs, dts)]
        self.delay_n = delays[0] if self.n == 1 else max(delays)
        self._delays = lane(delays, int)
        self.alpha = lane([-math.expm1(-dt / c.lag_s) if c.lag_s > 0 else 1.0 for c, dt in zip(cfgs, dts)])
        self._bias = lane([d(c.bias_deg) for c in cfgs])
        self._rate_bias = lane([d(c.rate_bias_deg_s) for c in cfgs])
        self._noise = lane([d(c.noise_deg) for c in cfgs])
        self._rate_noise = lane([d(c.rate_noise_deg_s) for c in cfgs])
        self._drift_step = lane([d(c.drift_deg_sqrt_s) * math.sqrt(dt) for c, dt in zip(cfgs, dts)])
        self._quantum = lane([d(c.quantisation_deg) if c.quantisation_deg > 0 else 0.0 for c in cfgs])
        self._quantised = any(c.quantisation_deg > 0 for c in cfgs)
        self._seeds = [c.seed for c in cfgs]
        self.reset()

    def reset(self) -> None:
        self.rngs = [np.random.default_rng(np.random.SeedSequence(s) if not self.stream else
                                           np.random.SeedSequence(s, spawn_key=(self.stream,))) for s in self._seeds]
        self.rng = self.rngs[0]
        zero = lane([0.0] * self.n)
        if self.n == 1:
            self._block, self._next = [], 0
        else:  # row i: lane i's normals drawn ahead; the first _have[i] are real, _next[i] read
            self._block = np.empty((self.n, 0))
            self._next = np.zeros(self.n, dtype=int)
            self._have = np.zeros(self.n, dtype=int)
        self.drift = zero
        self.filtered: Any = None  # (pitch, rate) after the lag; None before the first sample
        self._samples = 0 * self._delays  # sensor samples taken
        n_hist = self.delay_n + 1
        self._hist = [(0.0, 0.0)] * n_hist if self.n == 1 else np.zeros((2, n_hist, self.n))
        self.held = (zero, zero)
        self.k = 0

    def _normals(self, count: Any, sampling: Any) -> list:
        """``count`` (lanes: 2 or 3) next normals of each sampling lane's stream, in its order."""
        if self.n == 1:
            if self._next + count > len(self._block):
                self._block = self._block[self._next:] + self.rng.standard_normal(self.BLOCK).tolist()
                self._next = 0
            out = self._block[self._next:self._next + count]
            self._next += count
            return out
        need = sampling & (self._next + 3 > self._have)
        if need.any():  # each lane keeps its unread normals; the short ones draw their next block
            rows = []
            for i in range(self.n):
                rest = self._block[i, self._next[i]:self._have[i]]
                rows.append(np.concatenate([rest, self.rngs[i].standard_normal(self.BLOCK)]) if need[i] else rest)
            self._have = np.array([len(r) for r in rows])
            self._block = np.zeros((self.n, int(self._have.max())))
            for i, r in enumerate(rows):
                self._block[i, :len(r)] = r
            self._next = np.zeros(self.n, dtype=int)
        lanes_ = np.arange(self.n)
        cols = [self._block[lanes_, np.minimum(self._next + j, self._block.shape[1] - 1)] for j in range(3)]
        self._next = self._next + np.where(sampling, count, 0)
        return cols

    def measure(self, theta_rad: Any, q_rad_s: Any) -> tuple[Any, Any]:
        """Measured (pitch rad, rate rad/s) for this control sample."""
        sampling = (self.k % self.every) == 0
        if self.n == 1 and not sampling:
            self.k += 1
            return self.held
        first = self.k == 0
        if self.n == 1:
            draws = self._normals(2 if first else 3, True)
            n0, n1, n2 = (0.0, *draws) if first else draws
            if not first:
                self.drift = self.drift + self._drift_step * n0
        else:
            count = np.where(self._samples == 0, 2, 3)
            c0, c1, c2 = self._normals(count, sampling)
            later = self._samples > 0  # the drift moves from the second sample on
            n0 = c0
            n1, n2 = np.where(later, c1, c0), np.where(later, c2, c1)
            self.drift = np.where(sampling & later, self.drift + self._drift_step * n0, self.drift)
        th = theta_rad + self._bias + self.drift + self._noise * n1
        q = q_rad_s + self._rate_bias + self._rate_noise * n2
        if self.n == 1:
            f = self.filtered
            self.filtered = (th, q) if f is None else (f[0] + self.alpha * (th - f[0]), f[1] + self.alpha * (q - f[1]))
            n_hist = self.delay_n + 1
            self._hist[self._samples % n_hist] = self.filtered
            out = self._hist[max(self._samples - self.delay_n, 0) % n_hist]
            if self._quantised:
                step = self._quantum
                out = (step * round(out[0] / step), out[1])
            self._samples += 1
            self.held = out
            self.k += 1
            return self.held
        f = self.filtered
        new = (th, q) if f is None else (f[0] + self.alpha * (th - f[0]), f[1] + self.alpha * (q - f[1]))
        if f is not None:
            new = (np.where(sampling, new[0], f[0]), np.where(sampling, new[1], f[1]))
        self.filtered = new
        n_hist = self.delay_n + 1
        lanes_ = np.arange(self.n)
        write = self._samples % n_hist
        for c in range(2):
            self._hist[c, write, lanes_] = np.where(sampling, new[c], self._hist[c, write, lanes_])
        read = np.maximum(self._samples - self._delays, 0) % n_hist
        out0, out1 = self._hist[0, read, lanes_], self._hist[1, read, lanes_]
        if self._quantised:
            step = self._quantum
            out0 = np.where(step > 0.0, step * np.round(out0 / np.where(step > 0.0, step, 1.0)), out0)
        self._samples = self._samples + sampling.astype(int)
        self.held = (np.where(sampling, out0, self.held[0]), np.where(sampling, out1, self.held[1]))
        self.k += 1
        return self.held
