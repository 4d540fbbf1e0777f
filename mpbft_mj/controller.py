"""The pitch PID with a filtered derivative (paper Eq. 8, 9, 13), as a plain sampled object.

Continuous law, error ``e = r - y`` (rad), output ``u`` (gimbal deflection, rad)::

    u   = kp e + ki S + kd (z - f) / tau        S' = e,   tau f' = z - f

where ``z = e`` (derivative on error, the paper's form) or ``z = -y`` (derivative on measurement).
``(z - f) / tau`` is exactly ``d f / dt``, the derivative of the filtered signal of Eq. 9.

Discretisation: the controller holds its input between samples (zero-order hold), and its two
states are advanced by the exact solution over the elapsed interval::

    S_k = S_{k-1} + dt e_{k-1}
    f_k = f_{k-1} + (1 - exp(-dt / tau)) (z_{k-1} - f_{k-1})
    u_k = kp e_k + ki S_k + kd (z_k - f_k) / tau

This is the ZOH (step-invariant) equivalent of the continuous controller, so the whole
sampled-data loop has an exact linear model (:func:`mpbft_mj.linear.sampled_data_closed_loop`).
The filter state starts at the first ``z``, so a nonzero initial error gives no start-up kick.

With ``output_limit_rad`` set, ``u`` is clamped and integration is skipped over an interval whose
output was saturated in the direction the error pushed (conditional-integration anti-windup).
The caller supplies the time of every sample; the object has no clock of its own.
"""

from __future__ import annotations

import math

from .errors import ConfigError
from .params import ControllerConfig


class PID:
    """Sampled PID. Call :meth:`update` once per control sample.

    Attributes (after an update): ``p_term``, ``i_term``, ``d_term`` (rad), ``output`` (rad,
    clamped) and ``saturated`` (bool).
    """

    __slots__ = (
        "config", "kp", "ki", "kd", "tau_s", "on_measurement", "limit", "integral", "filtered",
        "_t_prev", "_e_prev", "_z_prev", "_dt_cached", "_alpha", "p_term", "i_term", "d_term",
        "output", "saturated", "_sat_sign", "external_saturation",
    )

    def __init__(self, config: ControllerConfig) -> None:
        self.config = config
        self.kp = config.kp
        self.ki = config.ki
        self.kd = config.kd
        self.tau_s = config.derivative_filter_s
        self.on_measurement = config.derivative_on == "measurement"
        self.limit = config.output_limit_rad
        self.reset()

    def reset(self) -> None:
        """Forget all state; the next update is a first sample."""
        self.integral = 0.0  # S, rad s
        self.filtered = 0.0  # f, rad
        self._t_prev: float | None = None
        self._e_prev = 0.0
        self._z_prev = 0.0
        self._dt_cached = -1.0
        self._alpha = 0.0
        self.p_term = self.i_term = self.d_term = self.output = 0.0
        self.saturated = False
        self._sat_sign = 0
        #: set by the caller when a downstream actuator could not follow the last output
        #: (+1 / -1, the direction it fell short in); the next interval is then not integrated
        self.external_saturation = 0

    def update(self, t_s: float, measurement_rad: float, setpoint_rad: float) -> float:
        """Advance to sample time ``t_s`` (s) and return the new output ``u`` (rad)."""
        e = setpoint_rad - measurement_rad
        z = -measurement_rad if self.on_measurement else e
        if self._t_prev is None:
            self.filtered = z
        else:
            dt = t_s - self._t_prev
            if not dt > 0.0:
                raise ConfigError(
                    f"PID.update: time {t_s!r} s is not after the previous sample {self._t_prev!r} s"
                )
            if dt != self._dt_cached:
                self._dt_cached = dt
                self._alpha = -math.expm1(-dt / self.tau_s)
            # Anti-windup: do not integrate an error that pushed a saturated output further.
            sat = self._sat_sign or self.external_saturation
            if not (sat and sat * self._e_prev > 0.0):
                self.integral += dt * self._e_prev
            self.filtered += self._alpha * (self._z_prev - self.filtered)
        self._t_prev = t_s
        self._e_prev = e
        self._z_prev = z

        p = self.kp * e
        i = self.ki * self.integral
        d = self.kd * (z - self.filtered) / self.tau_s
        u = p + i + d
        sat = 0
        if self.limit is not None:
            if u > self.limit:
                u, sat = self.limit, 1
            elif u < -self.limit:
                u, sat = -self.limit, -1
        self._sat_sign = sat
        self.saturated = bool(sat)
        self.p_term, self.i_term, self.d_term, self.output = p, i, d, u
        return u
