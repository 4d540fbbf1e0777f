"""Python handles on the compiled laws: one object per law instance, holding its parameter and
state rows and calling the compiled function (:mod:`.laws`, :mod:`.devices`) once per sample.

These are what tests, the describing-function analysis and a user's notebook call; the flight
computer inside MuJoCo calls the same compiled functions on its own rows. There is no second
implementation of any law: a handle only owns the arrays and checks its inputs.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError
from . import devices as dev
from . import laws as L
from .records import Command, Measurement


class PID:
    """The sampled PID of a :class:`~mpbft_mj.config.ControllerConfig` (:func:`.laws.pid_update`).
    Call :meth:`update` once per control sample with its time (s), the measurement and the
    setpoint (rad).

    Attributes (after an update): ``p_term``, ``i_term``, ``d_term`` and ``output`` (rad, clamped),
    ``integral`` (rad s), ``saturated`` (bool); ``external_saturation`` (+1 / -1 / 0) may be set
    by the caller when a downstream actuator could not follow the last output.
    """

    def __init__(self, config) -> None:
        c = config
        self.config = c
        self.params = L.pid_params(c.kp, c.ki, c.kd, c.derivative_filter_s, c.derivative_on == "measurement",
                                   c.output_limit_rad)
        self.state = np.zeros(len(L.PID_S))

    def reset(self) -> None:
        """Forget all state; the next update is a first sample."""
        self.state[:] = 0.0

    def update(self, t_s: float, measurement_rad: float, setpoint_rad: float) -> float:
        """Advance to sample time ``t_s`` (s) and return the output ``u`` (rad)."""
        s = self.state
        if s[L.PID_S.started] != 0.0 and not t_s > s[L.PID_S.t_prev_s]:
            raise ConfigError(f"PID.update: time {t_s!r} s is not after the previous sample {s[L.PID_S.t_prev_s]!r} s")
        return float(L.pid_update(self.params, s, float(t_s), float(measurement_rad), float(setpoint_rad)))

    def step(self, t_s: float, measurement: Measurement) -> Command:
        """The :class:`~mpbft_mj.gnc.records.AttitudeLaw` step: the pitch PID on the measurement's
        pitch and its commanded pitch (rad), its terms beside the output (rad)."""
        u = self.update(t_s, measurement.theta_rad, measurement.theta_ref_rad)
        return Command(u_rad=u, thrust_n=math.nan, theta_ref_rad=measurement.theta_ref_rad,
                       theta_meas_rad=measurement.theta_rad, p_term_rad=self.p_term, i_term_rad=self.i_term,
                       d_term_rad=self.d_term)

    def _get(self, field: int) -> float:
        return float(self.state[field])

    p_term = property(lambda self: self._get(L.PID_S.p_term))
    i_term = property(lambda self: self._get(L.PID_S.i_term))
    d_term = property(lambda self: self._get(L.PID_S.d_term))
    output = property(lambda self: self._get(L.PID_S.output))
    integral = property(lambda self: self._get(L.PID_S.integral))
    filtered = property(lambda self: self._get(L.PID_S.filtered))
    saturated = property(lambda self: self.state[L.PID_S.sat_sign] != 0.0)

    @property
    def external_saturation(self) -> float:
        return float(self.state[L.PID_S.ext_sat])

    @external_saturation.setter
    def external_saturation(self, value: float) -> None:
        self.state[L.PID_S.ext_sat] = value


class Actuator:
    """The servo of an :class:`~mpbft_mj.config.ActuatorConfig` sampled at ``period_s``
    (:func:`.devices.actuator_update`). Call :meth:`update` once per control sample with its time
    (s) and the command (rad); it returns the gimbal angle (rad) for the next period."""

    def __init__(self, cfg, period_s: float) -> None:
        self.cfg, self.period_s = cfg, period_s
        self.params = dev.actuator_params(cfg, period_s)
        self.state = np.zeros(len(dev.ACT_S))
        self.history = np.zeros(dev.delay_length(cfg, period_s))

    def reset(self) -> None:
        self.state[:] = 0.0
        self.history[:] = 0.0

    def update(self, t_s: float, u_rad: float) -> float:
        return float(dev.actuator_update(self.params, self.state, self.history, float(t_s), float(u_rad)))

    @property
    def delta(self) -> float:
        """The output of the last update, rad."""
        return float(self.state[dev.ACT_S.delta])

    @property
    def saturated(self) -> float:
        """+1 / -1 when the rate limit or the clip kept the output from following the command."""
        return float(self.state[dev.ACT_S.saturated])


class Sensor:
    """The sensor of a :class:`~mpbft_mj.config.SensorConfig`, called at every control sample of
    period ``period_s`` (:func:`.devices.sensor_measure`). ``stream``: which of the seed's
    independent noise streams it draws (0, the pitch axis', is the seed's own; the 6-DOF vehicle's
    yaw and roll axes measure with streams 1 and 2)."""

    #: normals drawn ahead at a time (numpy gives the same sequence however many are drawn per call)
    BLOCK = 4096

    def __init__(self, cfg, period_s: float, *, stream: int = 0) -> None:
        self.cfg, self.period_s, self.stream = cfg, period_s, int(stream)
        self.params = dev.sensor_params(cfg, period_s)
        self.state = np.zeros(len(dev.SEN_S))
        self.history = np.zeros((2, dev.sensor_history(cfg, period_s)))
        self.reset()

    def reset(self) -> None:
        seed = self.cfg.seed
        seq = np.random.SeedSequence(seed) if not self.stream else np.random.SeedSequence(seed, spawn_key=(self.stream,))
        self.rng = np.random.default_rng(seq)
        self.state[:] = 0.0
        self.history[:] = 0.0
        self.noise = np.zeros(0)
        self.cursor = np.zeros(1, dtype=np.int64)

    def measure(self, angle_rad: float, rate_rad_s: float) -> tuple[float, float]:
        """The measured ``(angle rad, rate rad/s)`` for this control sample."""
        if int(self.cursor[0]) + 3 > self.noise.shape[0]:
            self.noise = np.concatenate([self.noise[int(self.cursor[0]):], self.rng.standard_normal(self.BLOCK)])
            self.cursor[0] = 0
        a, r = dev.sensor_measure(self.params, self.state, self.history, self.noise, self.cursor, float(angle_rad),
                                  float(rate_rad_s))
        return float(a), float(r)


class StateSpaceLaw:
    """A state-space controller's compiled row and state (:func:`.laws.statespace_step`), sampled
    at ``period_s``: :meth:`update` maps the pitch error (rad) to ``u`` (rad); as an
    :class:`~mpbft_mj.gnc.records.AttitudeLaw`, :meth:`step` takes the measurement."""

    def __init__(self, cfg, period_s: float) -> None:
        from .controllers import discrete_matrices

        ad, bd, cc, dd = discrete_matrices(cfg, period_s)
        self.params = L.statespace_params(ad, bd, cc, float(np.asarray(dd).reshape(-1)[0]))
        self.state = np.zeros(L.STATESPACE_STATE)

    def reset(self) -> None:
        self.state.fill(0.0)

    def update(self, error_rad: float) -> float:
        return float(L.statespace_step(self.params, self.state, float(error_rad)))

    def step(self, t_s: float, measurement: Measurement) -> Command:
        u = self.update(measurement.theta_ref_rad - measurement.theta_rad)
        return Command(u_rad=u, thrust_n=math.nan, theta_ref_rad=measurement.theta_ref_rad,
                       theta_meas_rad=measurement.theta_rad, p_term_rad=math.nan, i_term_rad=math.nan,
                       d_term_rad=math.nan)


def throttle_n(scenario, *, available: bool, mass_kg: float, vz_m_s: float, height_feet_m: float) -> float:
    """The throttle law's thrust for a scenario's engine (:func:`.laws.throttle`), N."""
    return float(L.throttle(L.throttle_params(scenario), bool(available), float(mass_kg), float(vz_m_s),
                            float(height_feet_m)))


__all__ = ["PID", "Actuator", "Sensor", "StateSpaceLaw", "throttle_n"]
