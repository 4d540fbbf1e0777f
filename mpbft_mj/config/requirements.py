"""``[requirements]`` (the pass/fail thresholds) and ``[site]`` (where the vehicle flies).

Part of :mod:`mpbft_mj.config` (units and sign conventions: its docstring).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import ConfigError
from .fields import _check_fields, _choice, _non_negative, _number, _positive, _text, brief

METRIC_REFERENCES = ("command", "final")


@dataclass(frozen=True)
class Thresholds:
    """Requirements a pitch-step response is scored against (paper's Table 2 thresholds).

    Attributes:
        rise_time_s: rise time must be below this, s.
        settling_time_s: settling time must be below this, s.
        overshoot_pct: overshoot must be below this, percent.
        steady_state_error_deg: final error must be below this, deg.
        damping_ratio_min: estimated damping ratio must be above this.
        settling_band: half-width of the settling band as a fraction of the step (0.02 = 2 %).
        reference: ``"command"`` (default: metrics relative to the commanded step) or ``"final"``
            (MATLAB ``stepinfo`` semantics, relative to the response's final value).
    """

    _section = "requirements"
    rise_time_s: float = 3.0
    settling_time_s: float = 6.0
    overshoot_pct: float = 15.0
    steady_state_error_deg: float = 0.1
    damping_ratio_min: float = 0.5
    settling_band: float = 0.02
    reference: str = "command"

    def __post_init__(self) -> None:
        _check_fields(
            self,
            {
                "rise_time_s": _positive,
                "settling_time_s": _positive,
                "overshoot_pct": _positive,
                "steady_state_error_deg": _positive,
                "damping_ratio_min": _non_negative,
                "settling_band": _positive,
                "reference": lambda o, n, v: _choice(o, n, v, METRIC_REFERENCES),
            },
        )
        if self.settling_band >= 1.0:
            raise ConfigError(f"requirements.settling_band = {brief(self.settling_band)}: must be < 1")


@dataclass(frozen=True)
class Site:
    """Where the flight happens on Earth (FlightGear's view, and the atmosphere's base height).

    The default is the missile loading ramp of Barking Sands (PHBK), the Pacific Missile Range
    Facility on Kauai, which FlightGear's base scenery (Hawaii) includes; the ground elevation there
    is FlightGear's own (``fgelev``: 3.8 m).

    Attributes:
        name: label.
        latitude_deg, longitude_deg: geodetic position of the pad, deg (WGS84).
        elevation_m: ground elevation of the pad above mean sea level, m; altitude MSL is this plus
            the simulated height, and the air density is taken at that MSL height.
        heading_deg: true heading of the vehicle's x axis (downrange), deg.
    """

    _section = "site"

    name: str = "PHBK Pacific Missile Range Facility, missile loading ramp"
    latitude_deg: float = 22.02505
    longitude_deg: float = -159.78487
    elevation_m: float = 3.8
    heading_deg: float = 169.0

    def __post_init__(self) -> None:
        _check_fields(self, {"latitude_deg": _number, "longitude_deg": _number, "elevation_m": _number,
                             "heading_deg": _number})
        _text("site", "name", self.name)
        if not -90.0 <= self.latitude_deg <= 90.0:
            raise ConfigError(f"site.latitude_deg = {brief(self.latitude_deg)}: must be within [-90, 90]")
        if not -180.0 <= self.longitude_deg <= 180.0:
            raise ConfigError(f"site.longitude_deg = {brief(self.longitude_deg)}: must be within [-180, 180]")
        if not -500.0 <= self.elevation_m <= 9000.0:
            raise ConfigError(f"site.elevation_m = {brief(self.elevation_m)}: must be within [-500, 9000] m")


