"""``[engine]`` (thrust, throttle law, propellant: :class:`PropulsionConfig`) and ``[touchdown]`` (the landing's limits).

Part of :mod:`mpbft_mj.config` (units and sign conventions: its docstring).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from ..errors import ConfigError
from .fields import _check_fields, _choice, _non_negative, _number, _positive, brief

THROTTLE_LAWS = ("fixed", "vertical-speed", "flight-computer")
FLIGHT_MODES = ("pitch-step", "landing", "launch")
STANDARD_GRAVITY_M_S2 = 9.80665  # for the specific impulse (by definition, not the local g)


@dataclass(frozen=True)
class PropulsionConfig:
    """The engine: thrust law, limits and propellant (paper Eq. 1's "instantaneous vehicle mass").

    Attributes:
        throttle: ``"fixed"`` (thrust held at ``vehicle.thrust_n``, the paper's case),
            ``"vertical-speed"`` (a vertical-speed loop: ``T = m (g + k (v_ref - v))`` within the
            limits, with ``v_ref`` the landing profile or the launch climb rate) or
            ``"flight-computer"`` (the external flight computer's replies set the thrust, within
            the limits; ``vehicle.thrust_n`` until its first reply takes effect).
        min_thrust_n, max_thrust_n: throttle range while the engine runs, N.
        isp_s: specific impulse, s; the mass falls by ``T / (isp g0)`` (0: constant mass).
        propellant_kg: propellant on board (part of ``vehicle.mass_kg``), kg; the engine stops when
            it is gone.
        speed_gain_1_s: ``k`` of the vertical-speed loop, 1/s.
        descent_time_constant_s: landing profile ``v_ref = -(v_touchdown + h / tau)``, ``h`` the
            height of the feet above the ground, s.
        max_descent_speed_m_s: the profile's cap, m/s.
        touchdown_speed_m_s: the profile's speed at ``h = 0``, m/s.
        climb_rate_m_s: launch: the commanded climb rate, m/s.
        cutoff_at_touchdown: stop the engine at the first ground contact.

    The pitch model follows the actual thrust: the restoring moment is ``-T(t) l sin(theta)`` and
    the gimbal's control effectiveness ``k_delta T(t) / T_nominal`` (``T_nominal = vehicle.thrust_n``).
    """

    _section = "engine"

    throttle: str = "fixed"
    min_thrust_n: float = 8000.0
    max_thrust_n: float = 48000.0
    isp_s: float = 0.0
    propellant_kg: float = 700.0
    speed_gain_1_s: float = 1.2
    descent_time_constant_s: float = 7.0
    max_descent_speed_m_s: float = 90.0
    touchdown_speed_m_s: float = 1.0
    climb_rate_m_s: float = 40.0
    cutoff_at_touchdown: bool = True

    @property
    def exhaust_speed_m_s(self) -> float:
        """``isp g0``, m/s: the thrust over the mass flow (0: the mass is constant)."""
        return self.isp_s * STANDARD_GRAVITY_M_S2

    def __post_init__(self) -> None:
        _check_fields(self, {
            "throttle": lambda o, n, v: _choice(o, n, v, THROTTLE_LAWS),
            "min_thrust_n": _non_negative, "max_thrust_n": _positive, "isp_s": _non_negative,
            "propellant_kg": _non_negative, "speed_gain_1_s": _positive, "descent_time_constant_s": _positive,
            "max_descent_speed_m_s": _positive, "touchdown_speed_m_s": _positive, "climb_rate_m_s": _positive,
        })
        if not isinstance(self.cutoff_at_touchdown, bool):
            raise ConfigError(f"engine.cutoff_at_touchdown = {brief(self.cutoff_at_touchdown)}: must be true or false")
        if self.min_thrust_n >= self.max_thrust_n:
            raise ConfigError(f"engine.min_thrust_n = {brief(self.min_thrust_n)} must be below max_thrust_n = "
                              f"{brief(self.max_thrust_n)}")


@dataclass(frozen=True)
class TouchdownLimits:
    """What a touchdown must stay within (defaults a reusable-booster engineer would accept for a
    vehicle of this size: legs sized for about 3 m/s, a few degrees of tilt).

    Attributes:
        max_vertical_speed_m_s: sink rate at first contact, m/s.
        max_lateral_speed_m_s: horizontal speed of the feet at contact, m/s (in the planar model
            the CoM does not move sideways; the feet do, by the pitch rate times their lever arm).
        max_tilt_deg: |pitch| at contact, deg.
        max_tilt_rate_deg_s: |pitch rate| at contact, deg/s.
        settle_s: how long the run goes on after contact to see the vehicle settle or tip, s.
        tip_over_deg: a |pitch| beyond this after contact is a tip-over, deg.
        max_position_error_m: with ``simulation.dof = 6``: the largest horizontal distance of the
            feet's centre from the pad at contact, m (the planar model does not move sideways).
        pad_x_m, pad_y_m: with ``simulation.dof = 6``: the pad's centre, downrange and crossrange,
            m, in the frame of ``initial.x_m``, ``y_m`` and the touchdown's ``x_m``, ``y_m`` (by
            default the origin: below a vehicle that starts at ``x = y = 0``).
    """

    _section = "touchdown"

    max_vertical_speed_m_s: float = 3.0
    max_lateral_speed_m_s: float = 1.0
    max_tilt_deg: float = 5.0
    max_tilt_rate_deg_s: float = 10.0
    settle_s: float = 3.0
    tip_over_deg: float = 20.0
    max_position_error_m: float = 10.0
    pad_x_m: float = 0.0
    pad_y_m: float = 0.0

    def __post_init__(self) -> None:
        _check_fields(self, {f.name: _number if f.name.startswith("pad_") else _positive for f in fields(self)})


