"""``[actuator]`` (the gimbal servo, JSBSim's stage order) and ``[sensor]`` (the attitude sensor's model).

Part of :mod:`mpbft_mj.config` (units and sign conventions: its docstring).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import ConfigError
from .fields import _check_fields, _choice, _non_negative, _number, _positive, _seed, brief

FAILURES = ("none", "zero", "hardover", "stuck")


@dataclass(frozen=True)
class ActuatorConfig:
    """The gimbal servo, its stages in JSBSim's ``FGActuator`` order (see :mod:`mpbft_mj.gnc.devices`).
    Angles in deg in the file, as engineers write them.

    Attributes:
        enabled: use the model (false: ``delta = u``, the ideal actuator).
        lag_time_constant_s: first-order lag ``tau``, s (0: none). JSBSim's ``<lag>`` is its
            inverse, ``1/tau`` in rad/s.
        natural_frequency_rad_s, damping_ratio: a second-order servo in the lag's place (0: none).
        rate_limit_deg_s: slew-rate limit, deg/s (0: none).
        deadband_width_deg: *full* width of the deadband around zero, deg (as JSBSim's
            ``<deadband_width>``): inputs within +/- half of it give 0.
        hysteresis_width_deg: *full* width of the hysteresis (backlash, play), deg (as JSBSim's
            ``<hysteresis_width>``): the output trails a moving input by half of it.
        bias_deg: constant offset, deg.
        delay_s: transport delay, s (rounded to whole control periods).
        position_limit_deg: travel limit (JSBSim's ``<clipto>``), deg (0: none).
        failure: ``none``, ``zero`` (the input is forced to 0), ``hardover`` (to the position limit,
            or 10 deg without one, on the side of the command), ``stuck`` (frozen where it is).
        failure_time_s: when the failure happens, s.
    """

    _section = "actuator"
    _renamed = {
        "lag_s": "lag_time_constant_s (s; JSBSim's <lag> is its inverse)",
        "deadband_deg": "deadband_width_deg (the FULL width, twice the old half-width)",
        "backlash_deg": "hysteresis_width_deg (the full width, as backlash_deg was)",
    }

    enabled: bool = False
    lag_time_constant_s: float = 0.0
    natural_frequency_rad_s: float = 0.0
    damping_ratio: float = 0.7
    rate_limit_deg_s: float = 0.0
    deadband_width_deg: float = 0.0
    hysteresis_width_deg: float = 0.0
    bias_deg: float = 0.0
    delay_s: float = 0.0
    position_limit_deg: float = 0.0
    failure: str = "none"
    failure_time_s: float = 0.0

    def __post_init__(self) -> None:
        _check_fields(self, {
            "lag_time_constant_s": _non_negative, "natural_frequency_rad_s": _non_negative, "damping_ratio": _positive,
            "rate_limit_deg_s": _non_negative, "position_limit_deg": _non_negative,
            "deadband_width_deg": _non_negative, "hysteresis_width_deg": _non_negative, "bias_deg": _number,
            "delay_s": _non_negative, "failure": lambda o, n, v: _choice(o, n, v, FAILURES),
            "failure_time_s": _non_negative,
        })
        if not isinstance(self.enabled, bool):
            raise ConfigError(f"actuator.enabled = {brief(self.enabled)}: must be true or false")
        if self.lag_time_constant_s > 0 and self.natural_frequency_rad_s > 0:
            raise ConfigError("actuator: give lag_time_constant_s (first order) or natural_frequency_rad_s (second "
                              "order), not both")


@dataclass(frozen=True)
class SensorConfig:
    """The attitude sensor (pitch and pitch rate), as the controller sees it.

    Attributes:
        enabled: use the model (false: the controller sees the true pitch).
        sample_period_s: its sample period, s (a whole multiple of the control period; 0: every sample).
        noise_deg, rate_noise_deg_s: white-noise standard deviations (per sample).
        bias_deg, rate_bias_deg_s: constant offsets.
        drift_deg_sqrt_s: random-walk intensity of the pitch drift, deg/sqrt(s).
        quantisation_deg: resolution of the pitch output, deg (0: none).
        lag_s: first-order lag of the measurement, s.
        delay_s: delay, s (rounded to whole sensor samples).
        seed: the noise seed (a Monte Carlo campaign sets it per sample).
    """

    _section = "sensor"

    enabled: bool = False
    sample_period_s: float = 0.0
    noise_deg: float = 0.0
    rate_noise_deg_s: float = 0.0
    bias_deg: float = 0.0
    rate_bias_deg_s: float = 0.0
    drift_deg_sqrt_s: float = 0.0
    quantisation_deg: float = 0.0
    lag_s: float = 0.0
    delay_s: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        _check_fields(self, {
            "sample_period_s": _non_negative, "noise_deg": _non_negative, "rate_noise_deg_s": _non_negative,
            "bias_deg": _number, "rate_bias_deg_s": _number, "drift_deg_sqrt_s": _non_negative,
            "quantisation_deg": _non_negative, "lag_s": _non_negative, "delay_s": _non_negative,
        })
        if not isinstance(self.enabled, bool):
            raise ConfigError(f"sensor.enabled = {brief(self.enabled)}: must be true or false")
        _seed("sensor", "seed", self.seed)

    def periods_per_sample(self, control_period_s: float) -> int:
        """Control periods per sensor sample (1 when ``sample_period_s`` is 0); a ConfigError when
        the sample period is not a whole multiple of the control period."""
        every = self.sample_period_s / control_period_s if self.sample_period_s > 0 else 1.0
        if abs(every - round(every)) > 1e-6 or round(every) < 1:
            raise ConfigError(f"sensor.sample_period_s = {brief(self.sample_period_s)} is not a whole multiple of "
                              f"simulation.control_period_s = {brief(control_period_s)}; valid: "
                              f"{brief(control_period_s)} x 1, 2, 3, ...")
        return int(round(every))


