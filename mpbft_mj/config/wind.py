"""``[wind]``: steady profile, discrete gust, Dryden turbulence.

Part of :mod:`mpbft_mj.config` (units and sign conventions: its docstring).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import ConfigError
from .fields import _check_fields, _choice, _non_negative, _number, _positive, _seed, brief

WIND_PROFILES = ("uniform", "power", "log")
TURBULENCE_INTENSITIES = ("none", "light", "moderate", "severe")
GUST_AXES = ("horizontal", "vertical")


@dataclass(frozen=True)
class WindConfig:
    """Wind in the pitch plane and the aerodynamic normal force it acts through (see
    :mod:`mpbft_mj.physics.wind` for the models and their sources).

    The wind's horizontal component is along the world x axis (downrange), positive blowing
    towards +x; its vertical component is positive up. The planar model has no sideways
    translation: the wind acts through the pitch moment of the normal force at the centre of
    pressure and, vertically, through the axial drag.

    Attributes:
        enabled: use the model (false: still air, the paper's case).
        speed_m_s: steady horizontal wind at ``reference_height_m``, m/s (+ towards +x).
        direction_deg: with ``simulation.dof = 6``: the direction the horizontal wind blows
            towards, from downrange (+x) towards crossrange (+y, to the left of downrange), deg; 0
            (the planar model's only value) blows downrange, 90 crossrange. The horizontal gust and
            the turbulence's ``u`` are along it, its lateral ``v`` across it.
        reference_height_m: height above the ground where ``speed_m_s`` holds, m.
        profile: ``uniform`` (the same at every height), ``power`` (``(h/h_ref)^shear_exponent``)
            or ``log`` (``ln(h/z0)/ln(h_ref/z0)``, the neutral surface layer).
        shear_exponent: exponent of the power-law profile (1/7 over open ground).
        roughness_length_m: ``z0`` of the log profile, m (0.03 m: open flat terrain).
        gust_amplitude_m_s: peak of a discrete 1-cos gust, m/s (0: none); sign as the wind's.
        gust_start_s: when it begins, s.
        gust_duration_s: its whole length, s: ``v = A/2 (1 - cos(2 pi (t - t0)/duration))``.
        gust_axis: ``horizontal`` or ``vertical``.
        turbulence: Dryden turbulence (MIL-F-8785C): ``none``, ``light``, ``moderate``, ``severe``.
        turbulence_scale: multiplies the turbulence intensities (1: the specification's).
        seed: the turbulence seed (a Monte Carlo campaign sets it per sample).
        cop_offset_m: distance of the centre of pressure below the centre of mass along the body
            axis, towards the engine, m. Positive is statically stable flying nose first and
            unstable flying engine first (a descent), negative the other way round.
        normal_force_slope_per_rad: ``C_N_alpha`` on the reference area, per rad (2: slender body).
        crossflow_drag_coefficient: ``C_dc`` of the crossflow term (1.2: a circular cylinder).
        still_air_moment: also apply the normal-force moment of the vehicle's own motion through
            still air. False (the default) keeps the paper's plant as the still-air limit and adds
            what the wind changes (the paper's model has no static aerodynamic moment).
    """

    _section = "wind"

    enabled: bool = False
    speed_m_s: float = 0.0
    direction_deg: float = 0.0
    reference_height_m: float = 10.0
    profile: str = "uniform"
    shear_exponent: float = 1.0 / 7.0
    roughness_length_m: float = 0.03
    gust_amplitude_m_s: float = 0.0
    gust_start_s: float = 5.0
    gust_duration_s: float = 1.0
    gust_axis: str = "horizontal"
    turbulence: str = "none"
    turbulence_scale: float = 1.0
    seed: int = 0
    cop_offset_m: float = 1.0
    normal_force_slope_per_rad: float = 2.0
    crossflow_drag_coefficient: float = 1.2
    still_air_moment: bool = False

    def __post_init__(self) -> None:
        _check_fields(self, {
            "speed_m_s": _number, "direction_deg": _number, "reference_height_m": _positive,
            "profile": lambda o, n, v: _choice(o, n, v, WIND_PROFILES),
            "shear_exponent": _non_negative, "roughness_length_m": _positive,
            "gust_amplitude_m_s": _number, "gust_start_s": _non_negative, "gust_duration_s": _positive,
            "gust_axis": lambda o, n, v: _choice(o, n, v, GUST_AXES),
            "turbulence": lambda o, n, v: _choice(o, n, v, TURBULENCE_INTENSITIES),
            "turbulence_scale": _non_negative, "cop_offset_m": _number,
            "normal_force_slope_per_rad": _non_negative, "crossflow_drag_coefficient": _non_negative,
        })
        for name in ("enabled", "still_air_moment"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"wind.{name} = {brief(getattr(self, name))}: must be true or false")
        _seed("wind", "seed", self.seed)
        if self.profile == "log" and self.reference_height_m <= self.roughness_length_m:
            raise ConfigError(f"wind.reference_height_m = {brief(self.reference_height_m)}: must exceed "
                              f"wind.roughness_length_m = {brief(self.roughness_length_m)} for the log profile")


