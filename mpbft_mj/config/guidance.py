"""``[guidance]``: the 6-DOF landing guidance of the built-in flight computer (the pad-seeking
outer loop over the attitude loops, and the vertical profile of the throttle).

Part of :mod:`mpbft_mj.config` (units and sign conventions: its docstring). The law itself is
:mod:`mpbft_mj.gnc.guidance`, where its equations are written out.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import ConfigError
from .fields import _check_fields, _choice, _non_negative, _positive, brief

GUIDANCE_MODES = ("auto", "on", "off")
#: the largest tilt limit the guidance takes, deg: beyond it the small-tilt model of the position
#: loop (horizontal acceleration ``g tan(tilt)``) and the landing's attitude loops are far outside
#: what they were designed for
MAX_TILT_LIMIT_DEG = 45.0


@dataclass(frozen=True)
class GuidanceConfig:
    """The landing guidance: steer the vehicle's centre of mass over the pad (``touchdown.pad_x_m``,
    ``pad_y_m``) by commanding its attitude, and follow a descent profile with the throttle.

    Attributes:
        mode: ``"auto"`` (on for a 6-DOF landing flown by the built-in PID or state-space law, off
            otherwise), ``"on"`` (a 6-DOF landing only; refused elsewhere) or ``"off"`` (the
            attitude loops hold the commanded attitude and the throttle follows
            ``[engine]``'s profile, as before guidance existed).
        tilt_limit_deg: the largest tilt from the vertical the guidance commands, deg, in (0, 45].
        position_gain_1_s: ``k_p``: the horizontal speed commanded per metre off the pad, 1/s.
        max_horizontal_speed_m_s: the limit of that commanded speed, m/s.
        velocity_gain_1_s: ``k_v``: the horizontal acceleration commanded per m/s of speed error, 1/s.
        velocity_integral_gain_1_s2: ``k_i``: the same per m of integrated speed error (what holds
            the vehicle over the pad against a steady wind), 1/s^2.
        braking_deceleration_m_s2: ``a_b``: the constant deceleration of the descent profile's
            braking part, m/s^2; below the engine's reach (``max_thrust / mass - g``).
        terminal_tilt_limit_deg: the tilt limit of the last metres, deg (no more than
            ``tilt_limit_deg``): below ``terminal_height_m`` of the feet it holds, above twice that the
            whole limit, linearly between. It keeps the tilt at contact within the landing gear's
            limit (``touchdown.max_tilt_deg``; set it below that by the attitude loop's error at
            contact) at the cost of some drift in strong wind: the default is just under the
            pad-landing's 3 deg. Measured in 100 pad landings in 7-10 m/s of wind: 2.5 deg from
            10 m keeps every tilt under 3 deg but lets 7 in 100 drift sideways at more than
            0.5 m/s; 2.9 deg from 3 m, 100 of 100 within both (README, "Landing on the pad").
        terminal_height_m: where the terminal tilt limit holds whole, m (0: no terminal limit).
        max_tilt_rate_deg_s: how fast the commanded tilt may move, deg/s (from the vertical at the
            start): a command that jumps kicks the attitude PID's derivative, and through a
            rate-limited servo that kick can start a limit cycle.
        attitude_trim_gain_1_s: the attitude trim's gain, 1/s (0: none): the guidance integrates
            the difference between the tilt it commanded and the tilt flown and adds it to the
            command, so that the attitude loop's steady error (the paper's PID has an integral
            time constant of about 200 s; a wind's moment leans the vehicle several degrees at
            speed) does not become a steady sideways force. With the ideal-torque gimbal only: the
            thrust-force gimbal's nozzle mode (damping ratio 0.006 at 22 rad/s, ``mpbft linear``)
            is excited by it (measured: a tilt rate of 12.7 deg/s at contact, against 10).
        attitude_trim_limit_deg: the largest trim, deg.
        hold_height_m: in the last twice this height, the feet are not brought below it until the
            centre of mass is within ``hold_radius_m`` of the pad and slower than
            ``hold_speed_m_s`` across it (a vehicle still coming back from a drift hovers there
            rather than touching down sliding), m; 0: no hold.
        hold_radius_m, hold_speed_m_s: what clears the hold, m and m/s.
        hold_max_s: the longest the hold waits for the pad, s. Then, or once the propellant left
            is only the descent's reserve (hovering's burn over the descent from the hold and a
            quarter of ``hold_max_s``), a vehicle that cannot make the pad (its gimbal cannot hold
            the tilt at speed, say) stops where it is and comes down once slower than
            ``hold_speed_m_s`` (``hold_max_s / 4`` later at the latest): off the pad, upright and
            slow, rather than sliding in or hovering until the propellant is gone.
    """

    _section = "guidance"

    mode: str = "auto"
    tilt_limit_deg: float = 15.0
    position_gain_1_s: float = 0.35
    max_horizontal_speed_m_s: float = 10.0
    velocity_gain_1_s: float = 1.2
    velocity_integral_gain_1_s2: float = 0.12
    braking_deceleration_m_s2: float = 2.5
    terminal_tilt_limit_deg: float = 2.9
    terminal_height_m: float = 3.0
    max_tilt_rate_deg_s: float = 20.0
    attitude_trim_gain_1_s: float = 0.5
    attitude_trim_limit_deg: float = 10.0
    hold_height_m: float = 10.0
    hold_radius_m: float = 1.0
    hold_speed_m_s: float = 0.3
    hold_max_s: float = 40.0

    def __post_init__(self) -> None:
        _check_fields(self, {
            "mode": lambda o, n, v: _choice(o, n, v, GUIDANCE_MODES),
            "tilt_limit_deg": _positive, "position_gain_1_s": _positive, "max_horizontal_speed_m_s": _positive,
            "velocity_gain_1_s": _positive, "velocity_integral_gain_1_s2": _positive,
            "braking_deceleration_m_s2": _positive, "terminal_tilt_limit_deg": _positive,
            "terminal_height_m": _non_negative, "max_tilt_rate_deg_s": _positive,
            "attitude_trim_gain_1_s": _non_negative, "attitude_trim_limit_deg": _positive,
            "hold_height_m": _non_negative, "hold_radius_m": _positive, "hold_speed_m_s": _positive,
            "hold_max_s": _positive,
        })
        if self.tilt_limit_deg > MAX_TILT_LIMIT_DEG:
            raise ConfigError(f"guidance.tilt_limit_deg = {brief(self.tilt_limit_deg)}: valid: (0, "
                              f"{MAX_TILT_LIMIT_DEG:g}] deg")

    def active(self, scenario) -> bool:
        """Whether the guidance flies ``scenario`` (``auto``: a 6-DOF landing with a built-in law)."""
        if self.mode == "off":
            return False
        if self.mode == "on":
            return True
        return scenario.sim.dof == 6 and scenario.mode == "landing" and scenario.controller.type in ("pid", "statespace")

    def check_scenario(self, scenario) -> None:
        """One line for guidance asked of a flight it cannot fly (the offset it cannot reach:
        :func:`mpbft_mj.gnc.guidance.check_reach`)."""
        if self.mode == "on":
            if scenario.sim.dof != 6:
                raise ConfigError("guidance.mode = 'on' needs simulation.dof = 6 (the planar vehicle cannot move "
                                  "sideways); valid for the planar vehicle: 'auto' or 'off'")
            if scenario.mode != "landing":
                raise ConfigError(f"guidance.mode = 'on' guides a landing: it needs mode = 'landing' (got "
                                  f"{brief(scenario.mode)}); valid otherwise: 'auto' or 'off'")
            if scenario.controller.type not in ("pid", "statespace"):
                raise ConfigError(f"guidance.mode = 'on' steers the built-in attitude law; controller.type = "
                                  f"{brief(scenario.controller.type)} takes that role itself (it is given the "
                                  "position and velocity, and may set the thrust): use 'auto' or 'off'")
        if self.active(scenario):
            if scenario.sim.gravity_m_s2 <= 0.0:
                raise ConfigError("the landing guidance tilts the thrust against gravity: it needs "
                                  "simulation.gravity_m_s2 > 0 (got 0); or set guidance.mode = 'off'")
            most = scenario.engine.max_thrust_n / scenario.vehicle.mass_kg - scenario.sim.gravity_m_s2
            if self.braking_deceleration_m_s2 >= most:
                raise ConfigError(f"guidance.braking_deceleration_m_s2 = {brief(self.braking_deceleration_m_s2)}: the "
                                  f"engine can decelerate the vehicle by at most {most:.3g} m/s^2 (engine.max_thrust_n "
                                  "/ vehicle.mass_kg - g); valid: below that")


