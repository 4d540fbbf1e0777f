"""The actuator and sensor models between the attitude law and the plant, compiled.

Both are off by default (``enabled = false``), and then the flight is exactly the ideal one.

**Actuator** (the thrust-vector servo), evaluated once per control sample on the law's command
``u`` (rad); its output, the gimbal angle ``delta`` (rad), holds until the next sample. The stages
run in the order of JSBSim's ``FGActuator::Run()``, each only where configured
(:func:`actuator_update`):

1. failure on the input: ``zero`` forces it to 0, ``hardover`` to the travel limit on the command's
   side (+ for a zero command, as JSBSim's ``sign``); ``stuck`` holds the previous output and
   skips the rest;
2. transport delay of whole control periods;
3. servo dynamics: a first-order lag ``tau delta' = u - delta`` or a second-order servo (``wn``,
   ``zeta``), advanced by its exact solution over the period with the input held; the stage gives
   the servo's *average* angle over the coming period (it keeps the continuous servo's torque
   impulse, and so an exact sampled-data linear model of the loop; JSBSim's Tustin lag agrees to
   second order in the period);
4. rate limit: at most ``rate T`` from this stage's previous output;
5. deadband of full width ``w``: 0 within ``+/- w/2``, shifted by ``w/2`` outside;
6. hysteresis (backlash) of full width ``w``: the output moves only once the input is ``w/2`` past it;
7. bias;
8. clip to the position limit.

``ACT_S.saturated`` tells the PID's anti-windup the direction in which the rate limit or the clip
kept the output from following.

**Sensor**, evaluated at each control sample on the true angle and rate, updating at its own
sample period (a whole multiple of the control period) and holding in between
(:func:`sensor_measure`): bias, random-walk drift (``drift_deg_sqrt_s``: its standard deviation
grows as ``sigma sqrt(t)``), white noise, a first-order lag, a delay of whole sensor samples, and
quantisation, in that order. Its normals come from its seed's stream, drawn ahead by Python between the flight's chunks: two at the first sensor sample, three at each
later one, the same sequence whatever the chunks.
"""

from __future__ import annotations

import math

import numpy as np

from ..compiled import law, layout
from .laws import maximum, minimum
from .servo import servo_matrices

# -- the actuator ---------------------------------------------------------------------------------

#: the actuator's parameters: failure (0 none, 1 zero, 2 hardover, 3 stuck) and its time (s), the
#: delay in control periods, the servo's order (0, 1, 2) and its exact discretisation (``x+ = Ad x
#: + Bd c``, average output ``Cm x + Dm c``), the rate limit per period (rad; inf: none), the
#: half widths of the deadband and hysteresis (rad), the bias (rad), the position limit (rad; inf:
#: none) and the hardover angle (rad)
ACT_P = layout("ACT_P", ("failure", "failure_time_s", "delay_periods", "order", "a00", "a01", "a10", "a11", "b0", "b1",
                         "c0", "c1", "dm", "rate_rad", "half_dead_rad", "half_hyst_rad", "bias_rad", "limit_rad",
                         "hardover_rad"))
#: the actuator's state: its delay line's writes, the hysteresis and rate-limit stages' previous
#: outputs (rad), the servo's state, the output (rad) and its saturation (+1 / -1 / 0)
ACT_S = layout("ACT_S", ("calls", "hyst_out", "rate_out", "x0", "x1", "delta", "saturated"))

#: the hardover angle without a position limit, rad
HARDOVER_DEFAULT_RAD = math.radians(10.0)
_FAILURES = {"none": 0, "zero": 1, "hardover": 2, "stuck": 3}


def actuator_params(cfg, period_s: float) -> np.ndarray:
    """The actuator's parameter row (:data:`ACT_P`) for an enabled :class:`ActuatorConfig`."""
    row = np.zeros(len(ACT_P))
    row[ACT_P.failure] = _FAILURES[cfg.failure]
    row[ACT_P.failure_time_s] = cfg.failure_time_s
    row[ACT_P.delay_periods] = int(round(cfg.delay_s / period_s))
    servo = servo_matrices(cfg, period_s)
    if servo is not None:
        ad, bd, cm, dm = servo
        row[ACT_P.order] = ad.shape[0]
        row[ACT_P.a00] = ad[0, 0]
        row[ACT_P.b0], row[ACT_P.c0], row[ACT_P.dm] = bd[0, 0], cm[0, 0], dm[0, 0]
        if ad.shape[0] == 2:
            row[ACT_P.a01], row[ACT_P.a10], row[ACT_P.a11] = ad[0, 1], ad[1, 0], ad[1, 1]
            row[ACT_P.b1], row[ACT_P.c1] = bd[1, 0], cm[0, 1]
    row[ACT_P.rate_rad] = math.radians(cfg.rate_limit_deg_s) * period_s if cfg.rate_limit_deg_s > 0 else math.inf
    row[ACT_P.half_dead_rad] = 0.5 * math.radians(cfg.deadband_width_deg)
    row[ACT_P.half_hyst_rad] = 0.5 * math.radians(cfg.hysteresis_width_deg)
    row[ACT_P.bias_rad] = math.radians(cfg.bias_deg)
    limit = math.radians(cfg.position_limit_deg) if cfg.position_limit_deg > 0 else math.inf
    row[ACT_P.limit_rad] = limit
    row[ACT_P.hardover_rad] = limit if math.isfinite(limit) else HARDOVER_DEFAULT_RAD
    return row


def delay_length(cfg, period_s: float) -> int:
    """The delay line an actuator needs (its delay in periods, plus one)."""
    return int(round(cfg.delay_s / period_s)) + 1


@law
def actuator_update(p, s, hist, t_s, u_rad):
    """The gimbal angle (rad) the actuator of parameters ``p``, state ``s`` and delay line
    ``hist`` (``delay + 1`` slots) delivers over the period from sample time ``t_s`` (s), for the
    command ``u_rad``."""
    c = u_rad
    failure = p[ACT_P.failure]
    if failure != 0.0:
        if t_s < p[ACT_P.failure_time_s]:
            failure = 0.0
        if failure == 3.0:  # stuck: the previous output, nothing moves
            s[ACT_S.saturated] = 0.0
            return s[ACT_S.delta]
        if failure == 1.0:
            c = 0.0
        elif failure == 2.0:
            hard = p[ACT_P.hardover_rad]
            c = math.copysign(hard, u_rad) if u_rad != 0.0 else hard  # FGActuator: clipmax * sign(input)
    delay = int(p[ACT_P.delay_periods])
    if delay > 0:
        n_hist = delay + 1
        calls = int(s[ACT_S.calls])
        hist[calls % n_hist] = c
        c = hist[(calls - delay) % n_hist]
    order = p[ACT_P.order]
    x0, x1 = s[ACT_S.x0], s[ACT_S.x1]
    if order == 1.0:
        out = p[ACT_P.c0] * x0 + p[ACT_P.dm] * c
        x0 = p[ACT_P.a00] * x0 + p[ACT_P.b0] * c
        c = out
    elif order == 2.0:
        out = (p[ACT_P.c0] * x0 + p[ACT_P.c1] * x1) + p[ACT_P.dm] * c
        x0, x1 = (p[ACT_P.a00] * x0 + p[ACT_P.a01] * x1) + p[ACT_P.b0] * c, \
            (p[ACT_P.a10] * x0 + p[ACT_P.a11] * x1) + p[ACT_P.b1] * c
        c = out
    cut = 0.0  # what the rate limit and the clip took away, in the command's direction
    rate_out = s[ACT_S.rate_out]
    rate = p[ACT_P.rate_rad]
    if rate != math.inf:
        before = c
        step = c - rate_out
        if abs(step) > rate:
            c = rate_out + math.copysign(rate, step)
        cut = cut + (before - c)
        rate_out = c
    h = p[ACT_P.half_dead_rad]
    if h != 0.0:
        c = c + h if c < -h else (c - h if c > h else 0.0)
    hyst_out = s[ACT_S.hyst_out]
    h = p[ACT_P.half_hyst_rad]
    if h != 0.0:
        if c > hyst_out:
            hyst_out = maximum(hyst_out, c - h)
        elif c < hyst_out:
            hyst_out = minimum(hyst_out, c + h)
        c = hyst_out
    c = c + p[ACT_P.bias_rad]
    limit = p[ACT_P.limit_rad]
    clipped = minimum(maximum(c, -limit), limit)
    cut = cut + (c - clipped)
    s[ACT_S.saturated] = 0.0 if abs(cut) <= 1e-15 else (1.0 if cut > 0.0 else -1.0)
    if delay > 0:
        s[ACT_S.calls] = s[ACT_S.calls] + 1.0
    s[ACT_S.x0], s[ACT_S.x1], s[ACT_S.rate_out], s[ACT_S.hyst_out] = x0, x1, rate_out, hyst_out
    s[ACT_S.delta] = clipped
    return clipped


# -- the sensor ------------------------------------------------------------------------------------

#: the sensor's parameters: control periods per sensor sample, the lag's step factor, biases
#: (rad, rad/s), noise standard deviations (rad, rad/s), the drift's step (rad per sample), the
#: quantum (rad; 0: none), the delay in sensor samples
SEN_P = layout("SEN_P", ("every", "alpha", "bias_rad", "rate_bias_rad_s", "noise_rad", "rate_noise_rad_s",
                         "drift_step_rad", "quantum_rad", "delay_samples"))
#: the sensor's state: control samples seen, sensor samples taken, the drift (rad), the lag's
#: outputs (rad, rad/s), the held outputs (rad, rad/s)
SEN_S = layout("SEN_S", ("k", "samples", "drift_rad", "f_angle", "f_rate", "held_angle", "held_rate"))


def sensor_params(cfg, period_s: float) -> np.ndarray:
    """The sensor's parameter row (:data:`SEN_P`) for an enabled :class:`SensorConfig`."""
    d = math.radians
    every = cfg.periods_per_sample(period_s)
    dt = every * period_s
    row = np.zeros(len(SEN_P))
    row[SEN_P.every] = every
    row[SEN_P.alpha] = -math.expm1(-dt / cfg.lag_s) if cfg.lag_s > 0 else 1.0
    row[SEN_P.bias_rad], row[SEN_P.rate_bias_rad_s] = d(cfg.bias_deg), d(cfg.rate_bias_deg_s)
    row[SEN_P.noise_rad], row[SEN_P.rate_noise_rad_s] = d(cfg.noise_deg), d(cfg.rate_noise_deg_s)
    row[SEN_P.drift_step_rad] = d(cfg.drift_deg_sqrt_s) * math.sqrt(dt)
    row[SEN_P.quantum_rad] = d(cfg.quantisation_deg) if cfg.quantisation_deg > 0 else 0.0
    row[SEN_P.delay_samples] = int(round(cfg.delay_s / dt))
    return row


def sensor_history(cfg, period_s: float) -> int:
    """The delay line a sensor needs (its delay in sensor samples, plus one), in (angle, rate) pairs."""
    dt = cfg.periods_per_sample(period_s) * period_s
    return int(round(cfg.delay_s / dt)) + 1


@law
def sensor_measure(p, s, hist, noise, cursor, angle_rad, rate_rad_s):
    """The measured ``(angle rad, rate rad/s)`` for this control sample. ``hist``: the delay line
    (``2 x (delay + 1)``); ``noise``: this sensor's normals; ``cursor``: a one-element int64 array,
    where the next normal is read (advanced here)."""
    k = int(s[SEN_S.k])
    s[SEN_S.k] = k + 1
    if k % int(p[SEN_P.every]) != 0:
        return s[SEN_S.held_angle], s[SEN_S.held_rate]
    j = cursor[0]
    if k == 0:  # the first sample: no drift step yet
        n0, n1, n2 = 0.0, noise[j], noise[j + 1]
        cursor[0] = j + 2
    else:
        n0, n1, n2 = noise[j], noise[j + 1], noise[j + 2]
        cursor[0] = j + 3
        s[SEN_S.drift_rad] = s[SEN_S.drift_rad] + p[SEN_P.drift_step_rad] * n0
    th = angle_rad + p[SEN_P.bias_rad] + s[SEN_S.drift_rad] + p[SEN_P.noise_rad] * n1
    q = rate_rad_s + p[SEN_P.rate_bias_rad_s] + p[SEN_P.rate_noise_rad_s] * n2
    samples = int(s[SEN_S.samples])
    alpha = p[SEN_P.alpha]
    if samples == 0:
        f0, f1 = th, q
    else:
        f0 = s[SEN_S.f_angle] + alpha * (th - s[SEN_S.f_angle])
        f1 = s[SEN_S.f_rate] + alpha * (q - s[SEN_S.f_rate])
    s[SEN_S.f_angle], s[SEN_S.f_rate] = f0, f1
    delay = int(p[SEN_P.delay_samples])
    n_hist = delay + 1
    hist[0, samples % n_hist] = f0
    hist[1, samples % n_hist] = f1
    read = max(samples - delay, 0) % n_hist
    out0, out1 = hist[0, read], hist[1, read]
    step = p[SEN_P.quantum_rad]
    if step > 0.0:
        out0 = step * round(out0 / step)
    s[SEN_S.samples] = samples + 1
    s[SEN_S.held_angle], s[SEN_S.held_rate] = out0, out1
    return out0, out1


@law
def sensor_draws(p, k_from, k_to):
    """How many normals the sensor reads over control samples ``k_from <= k < k_to``."""
    every = int(p[SEN_P.every])
    count = 0
    for k in range(k_from, k_to):
        if k % every == 0:
            count += 2 if k == 0 else 3
    return count
