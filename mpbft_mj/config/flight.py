"""``[initial]``, ``[command]`` (the pitch step or profile) and ``[[disturbance]]``.

Part of :mod:`mpbft_mj.config` (units and sign conventions: its docstring).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..errors import ConfigError
from .fields import _check_fields, _choice, _non_negative, _number, _positive, brief
from .simulation import AXES


@dataclass(frozen=True)
class InitialState:
    """State at ``t = 0``: the paper's descent phase by default.

    Attributes:
        altitude_m: height of the centre of mass above the ground, m (> 0).
        vertical_speed_m_s: vertical speed, m/s, positive up (the default descends at 60 m/s).
        pitch_deg: initial pitch, deg.
        pitch_rate_deg_s: initial pitch rate, deg/s.
        x_m, y_m: with ``simulation.dof = 6``: where the centre of mass starts, downrange and
            crossrange, m, in the frame of the touchdown's ``x_m`` and ``y_m`` (origin at the default
            pad's centre, so that with the default pad these are the start's offset from it; the
            pad may be moved, ``touchdown.pad_x_m``, ``pad_y_m``). The planar vehicle: 0.
        vx_m_s, vy_m_s: with ``simulation.dof = 6``: the initial horizontal velocity, m/s (the
            planar vehicle: 0).
    """

    _section = "initial"
    altitude_m: float = 1500.0
    vertical_speed_m_s: float = -60.0
    pitch_deg: float = 0.0
    pitch_rate_deg_s: float = 0.0
    x_m: float = 0.0
    y_m: float = 0.0
    vx_m_s: float = 0.0
    vy_m_s: float = 0.0

    #: the fields the planar vehicle has no degree of freedom for
    HORIZONTAL = ("x_m", "y_m", "vx_m_s", "vy_m_s")

    def __post_init__(self) -> None:
        _check_fields(
            self,
            {
                "altitude_m": _positive,
                "vertical_speed_m_s": _number,
                "pitch_deg": _number,
                "pitch_rate_deg_s": _number,
                "x_m": _number, "y_m": _number, "vx_m_s": _number, "vy_m_s": _number,
            },
        )
        if abs(self.pitch_deg) >= 90.0:
            raise ConfigError(f"initial.pitch_deg = {brief(self.pitch_deg)}: must be within (-90, 90)")


PROFILE_INTERPOLATIONS = ("linear", "hold")
#: the most points a command profile takes
MAX_PROFILE_POINTS = 10_000


def _profile(owner: str, name: str, value: Any) -> tuple[tuple[float, float], ...]:
    """``[[t_s, deg], ...]``: times increasing from >= 0, pitches within (-90, 90) deg."""
    if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)) or len(value) > MAX_PROFILE_POINTS:
        raise ConfigError(f"{owner}.{name} = {brief(value)}: expected an array of at most {MAX_PROFILE_POINTS} "
                          "[t_s, deg] points")
    points = []
    for i, p in enumerate(value):
        if isinstance(p, (str, bytes)) or not isinstance(p, (list, tuple)) or len(p) != 2:
            raise ConfigError(f"{owner}.{name}[{i}] = {brief(p)}: expected a point [t_s, deg]")
        t, deg = _number(owner, f"{name}[{i}][0]", p[0]), _number(owner, f"{name}[{i}][1]", p[1])
        if t < 0.0 or (points and t <= points[-1][0]):
            raise ConfigError(f"{owner}.{name}[{i}]: t_s = {brief(t)} must be >= 0 and after the point before it")
        if abs(deg) >= 90.0:
            raise ConfigError(f"{owner}.{name}[{i}]: {brief(deg)} deg must be within (-90, 90)")
        points.append((t, deg))
    if len(points) == 1:
        raise ConfigError(f"{owner}.{name}: one point is not a profile; give at least two, or use the step fields")
    return tuple(points)


@dataclass(frozen=True)
class PitchCommand:
    """The commanded pitch: a step (``initial_deg`` before ``step_time_s``, ``initial_deg +
    step_deg`` after) or, with ``profile``, a table of ``[t_s, deg]`` points.

    The command is sampled by the flight computer at each control sample: a step's onset is
    applied at the first sample at or after ``step_time_s``; a profile is evaluated at the sample
    times, ``linear`` between its points (ramps) or held from each point to the next (``hold``:
    steps), and held beyond its ends. A profile is scored by its tracking error (the step's rise,
    settling and overshoot do not apply to it).

    ``axis`` (6-DOF): the attitude axis the command steps, ``"pitch"`` (the planar model's only
    one), ``"yaw"`` or ``"roll"``; the other axes are held at 0 and their excursions reported as the
    cross-coupling.
    """

    _section = "command"
    step_deg: float = 5.0
    step_time_s: float = 1.0
    initial_deg: float = 0.0
    profile: tuple = ()
    interpolation: str = "linear"
    axis: str = "pitch"

    def __post_init__(self) -> None:
        _check_fields(
            self,
            {"step_deg": _number, "step_time_s": _non_negative, "initial_deg": _number, "profile": _profile,
             "interpolation": lambda o, n, v: _choice(o, n, v, PROFILE_INTERPOLATIONS),
             "axis": lambda o, n, v: _choice(o, n, v, AXES)},
        )
        if not self.profile:  # interpolation means nothing without a profile (and to_dict leaves it out)
            object.__setattr__(self, "interpolation", "linear")
        if abs(self.initial_deg) >= 90.0 or abs(self.initial_deg + self.step_deg) >= 90.0:
            raise ConfigError(
                f"command: initial_deg = {brief(self.initial_deg)}, step_deg = {brief(self.step_deg)}: "
                "the commanded attitude must stay within (-90, 90) deg"
            )

    def unused_fields(self) -> tuple[str, ...]:
        return () if self.profile else ("interpolation",)


DISTURBANCE_KINDS = ("step", "pulse", "ramp")


@dataclass(frozen=True)
class Disturbance:
    """A disturbance torque ``M_dist`` about the pitch axis (paper Eq. 3), N m, positive nose-up.

    Attributes:
        kind: ``"step"`` (``magnitude`` from ``start_s`` on), ``"pulse"`` (``magnitude`` during
            ``[start_s, start_s + duration_s)``) or ``"ramp"`` (rising linearly from 0 at ``start_s``
            to ``magnitude`` at ``start_s + duration_s``, then held).
        start_s: onset, s.
        magnitude_n_m: torque, N m.
        duration_s: pulse length or ramp rise time, s (> 0 for those kinds).
    """

    _section = "disturbance"

    kind: str = "step"
    start_s: float = 5.0
    magnitude_n_m: float = 5.0
    duration_s: float = 0.0

    def __post_init__(self) -> None:
        _check_fields(self, {
            "kind": lambda o, n, v: _choice(o, n, v, DISTURBANCE_KINDS),
            "start_s": _non_negative,
            "magnitude_n_m": _number,
            "duration_s": _non_negative,
        })
        if self.kind in ("pulse", "ramp") and self.duration_s <= 0.0:
            raise ConfigError(f"disturbance.duration_s = {brief(self.duration_s)}: a {self.kind} needs a duration > 0")

    def torque_n_m(self, t_s: float) -> float:
        """The torque at time ``t_s``."""
        if t_s < self.start_s:
            return 0.0
        if self.kind == "step":
            return self.magnitude_n_m
        if self.kind == "pulse":
            return self.magnitude_n_m if t_s < self.start_s + self.duration_s else 0.0
        return self.magnitude_n_m * min(1.0, (t_s - self.start_s) / self.duration_s)

    def torque_samples(self, t_s: "np.ndarray") -> "np.ndarray":
        """The torque on an array of times (same definition as :meth:`torque_n_m`)."""
        import numpy as np

        t = np.asarray(t_s, dtype=float)
        on = t >= self.start_s
        if self.kind == "step":
            return np.where(on, self.magnitude_n_m, 0.0)
        if self.kind == "pulse":
            return np.where(on & (t < self.start_s + self.duration_s), self.magnitude_n_m, 0.0)
        return np.where(on, self.magnitude_n_m * np.clip((t - self.start_s) / self.duration_s, 0.0, 1.0), 0.0)


