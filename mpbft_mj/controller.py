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
from typing import Any, Sequence

from .errors import ConfigError
from .lanes import backend, lane
from .params import ControllerConfig


class PID:
    """Sampled PID over lanes (:mod:`mpbft_mj.lanes`): one vehicle's gains or several vehicles'.
    Call :meth:`update` once per control sample.

    ``config`` is one :class:`ControllerConfig` (the attributes are then floats) or a sequence of
    them, one per vehicle (numpy arrays of one value per vehicle); the law is the same source.

    Attributes (after an update): ``p_term``, ``i_term``, ``d_term`` (rad), ``output`` (rad,
    clamped) and ``saturated`` (bool).
    """

    __slots__ = (
        "config", "xp", "kp", "ki", "kd", "tau_s", "on_measurement", "limit", "integral", "filtered",
        "_t_prev", "_e_prev", "_z_prev", "_alphas", "p_term", "i_term", "d_term",
        "output", "saturated", "_sat_sign", "external_saturation", "_no_external", "_z_is",
        "_unlimited", "_zero", "_never",
    )

    def __init__(self, config: "ControllerConfig | Sequence[ControllerConfig]") -> None:
        configs = [config] if isinstance(config, ControllerConfig) else list(config)
        self.config = config
        self.xp = backend(len(configs))
        self.kp = lane([c.kp for c in configs])
        self.ki = lane([c.ki for c in configs])
        self.kd = lane([c.kd for c in configs])
        self.tau_s = lane([c.derivative_filter_s for c in configs])
        self.on_measurement = lane([c.derivative_on == "measurement" for c in configs], bool)
        self.limit = lane([math.inf if c.output_limit_rad is None else c.output_limit_rad for c in configs])
        # Shortcuts that select exactly what the general expressions would (no arithmetic
        # differs): z is e or -y in every lane, no lane has an output limit.
        on = [c.derivative_on == "measurement" for c in configs]
        self._z_is = "measurement" if all(on) else ("error" if not any(on) else "mixed")
        self._unlimited = all(c.output_limit_rad is None for c in configs)
        #: the filter's ``alpha`` lane by interval ``dt`` (the sample times ``k * period`` differ by
        #: a few distinct floats, so ``alpha`` is computed a few times a flight, not once per sample)
        self._alphas: dict[float, Any] = {}
        self.reset()

    def reset(self) -> None:
        """Forget all state; the next update is a first sample."""
        zero = 0.0 * self.kp
        self.integral = zero  # S, rad s
        self.filtered = zero  # f, rad
        self._t_prev: float | None = None
        self._e_prev = zero
        self._z_prev = zero
        self.p_term = self.i_term = self.d_term = self.output = zero
        self.saturated = zero != zero
        self._sat_sign = zero
        #: set by the caller when a downstream actuator could not follow the last output
        #: (+1 / -1, the direction it fell short in); the next interval is then not integrated
        self.external_saturation = self._no_external = zero
        self._zero, self._never = zero, zero != zero

    def update(self, t_s: float, measurement_rad, setpoint_rad):
        """Advance to sample time ``t_s`` (s, shared by every lane) and return the new output
        ``u`` (rad)."""
        xp = self.xp
        e = setpoint_rad - measurement_rad
        z = e if self._z_is == "error" else (
            -measurement_rad if self._z_is == "measurement" else xp.where(self.on_measurement, -measurement_rad, e))
        if self._t_prev is None:
            self.filtered = z
        else:
            dt = t_s - self._t_prev
            if not dt > 0.0:
                raise ConfigError(
                    f"PID.update: time {t_s!r} s is not after the previous sample {self._t_prev!r} s"
                )
            alpha = self._alphas.get(dt)
            if alpha is None:
                if len(self._alphas) > 64:  # irregular sample times: keep the cache small
                    self._alphas.clear()
                alpha = self._alphas[dt] = -xp.expm1(-dt / self.tau_s)
            # Anti-windup: do not integrate an error that pushed a saturated output further.
            ext = self.external_saturation
            sat = self._sat_sign if ext is self._no_external else xp.where(self._sat_sign != 0.0, self._sat_sign, ext)
            hold = (sat != 0.0) & (sat * self._e_prev > 0.0)
            self.integral = self.integral + xp.where(hold, 0.0, dt * self._e_prev)
            self.filtered = self.filtered + alpha * (self._z_prev - self.filtered)
        self._t_prev = t_s
        self._e_prev = e
        self._z_prev = z

        p = self.kp * e
        i = self.ki * self.integral
        d = self.kd * (z - self.filtered) / self.tau_s
        u = p + i + d
        if self._unlimited:  # no lane can saturate: the clamp below would select u everywhere
            self._sat_sign, self.saturated = self._zero, self._never
        else:
            limit = self.limit
            high, low = u > limit, u < -limit
            sat = xp.where(high, 1.0, xp.where(low, -1.0, 0.0))
            u = xp.where(high, limit, xp.where(low, -limit, u))
            self._sat_sign = sat
            self.saturated = sat != 0.0
        self.p_term, self.i_term, self.d_term, self.output = p, i, d, u
        return u


def roll_config(ctrl: ControllerConfig, torque_limit_n_m: float | None = None) -> ControllerConfig:
    """The 6-DOF roll loop's PID as a configuration of its own: ``roll_kp``, ``roll_ki``,
    ``roll_kd`` (N m per rad) with the pitch loop's derivative filter and mode, its output clamped at
    ``torque_limit_n_m`` (the roll actuator's limit; None: unclamped, as the linear model has it).
    Whatever law flies pitch and yaw (the roll PID holds roll under a state-space law too)."""
    return ControllerConfig(kp=ctrl.roll_kp, ki=ctrl.roll_ki, kd=ctrl.roll_kd,
                            derivative_filter_s=ctrl.derivative_filter_s, derivative_on=ctrl.derivative_on,
                            output_limit_rad=torque_limit_n_m)
