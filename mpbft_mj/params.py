"""Frozen, validated parameter objects and their 1:1 TOML mapping.

Every physical field carries its unit in its name. Sign conventions, used throughout the package:

* Pitch ``theta`` is the rotation of the vehicle about its body y axis, positive nose-up in the
  aerospace sense (right-hand rule about the axis pointing to the vehicle's right). ``theta = 0``
  is the vehicle standing vertical, the paper's equilibrium. In the MuJoCo world (x downrange,
  y left, z up) positive pitch tilts the nose towards -x.
* Altitude is the height of the vehicle's centre of mass above the ground plane, metres, z up;
  vertical speed is positive upwards.
* The gimbal (thrust-vector) deflection ``u`` is in radians; the control moment is
  ``k_delta * u`` newton-metres about the pitch axis.
"""

from __future__ import annotations

import dataclasses
import math
import reprlib
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping

from .errors import ConfigError

# --------------------------------------------------------------------------------------------
# validation helpers


#: Largest magnitude any number in a scenario may have. Far beyond every physical value of a
#: vehicle of this class, and far below where the linear model (python-control) or the physics
#: overflow (gains of 1e308 did).
MAX_MAGNITUDE = 1e9
#: Largest run: control samples (1000 s at 1 kHz) and physics steps. Beyond them a run cannot hold
#: its trace in memory or finish in reasonable time; the message names the limit.
MAX_CONTROL_SAMPLES = 1_000_000
MAX_PHYSICS_STEPS = 10_000_000
#: Seeds: numpy's SeedSequence takes any size, but results tables and other tools expect 32 bits.
MAX_SEED = 2**32 - 1
#: the top of the US 1976 standard atmosphere's lower model (mpbft_mj.atmosphere.MAX_ALTITUDE_M), m
MAX_ALTITUDE_MSL_M = 86_000.0

_brief_repr = reprlib.Repr()
_brief_repr.maxlevel, _brief_repr.maxstring, _brief_repr.maxother = 3, 60, 60
_brief_repr.maxlist = _brief_repr.maxdict = _brief_repr.maxtuple = 4


def brief(value: Any) -> str:
    """A short, safe ``repr`` for error messages (deep or huge values are cut, never recursed into)."""
    try:
        return _brief_repr.repr(value)
    except Exception:  # noqa: BLE001 - a repr must never be what fails
        return f"<{type(value).__name__}>"


def _number(owner: str, name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{owner}.{name} = {brief(value)}: expected a number")
    try:
        value = float(value)
    except OverflowError:  # an integer too large for a float
        raise ConfigError(f"{owner}.{name} = {brief(value)}: must be within +/-{MAX_MAGNITUDE:g}") from None
    if not math.isfinite(value):
        raise ConfigError(f"{owner}.{name} = {brief(value)}: must be a finite number")
    if abs(value) > MAX_MAGNITUDE:
        raise ConfigError(f"{owner}.{name} = {brief(value)}: must be within +/-{MAX_MAGNITUDE:g}")
    return value + 0.0  # -0.0 -> 0.0


def _seed(owner: str, name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= MAX_SEED:
        raise ConfigError(f"{owner}.{name} = {brief(value)}: must be an integer within 0..{MAX_SEED}")
    return value


def _flag(owner: str, name: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(f"{owner}.{name} = {brief(value)}: must be true or false")
    return value


def _text(owner: str, name: str, value: Any, *, max_len: int = 200, what: str = "a non-empty printable string") -> str:
    if not isinstance(value, str) or not value.strip() or len(value) > max_len or not value.isprintable():
        raise ConfigError(f"{owner}.{name} = {brief(value)}: must be {what} of at most {max_len} characters")
    return value


def _positive(owner: str, name: str, value: Any) -> float:
    value = _number(owner, name, value)
    if value <= 0.0:
        raise ConfigError(f"{owner}.{name} = {brief(value)}: must be > 0")
    return value


def _non_negative(owner: str, name: str, value: Any) -> float:
    value = _number(owner, name, value)
    if value < 0.0:
        raise ConfigError(f"{owner}.{name} = {brief(value)}: must be >= 0")
    return value


def _choice(owner: str, name: str, value: Any, choices: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in choices:
        raise ConfigError(f"{owner}.{name} = {brief(value)}: must be one of {', '.join(choices)}")
    return value


def _check_fields(obj: Any, rules: Mapping[str, Any]) -> None:
    """Apply ``rules[field](owner, field, value)`` and store the normalised value."""
    owner = getattr(type(obj), "_section", type(obj).__name__)
    for name, rule in rules.items():
        value = getattr(obj, name)
        if value is None and name in getattr(obj, "_optional", ()):
            continue
        object.__setattr__(obj, name, rule(owner, name, value))


def _from_mapping(cls: type, data: Mapping[str, Any], section: str) -> Any:
    """Build ``cls`` from a TOML table whose keys are exactly its field names."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"[{section}] must be a table, got {brief(data)}")
    names = [f.name for f in fields(cls) if not f.name.startswith("_")]
    unknown = sorted(map(str, set(data) - set(names)))
    renamed = getattr(cls, "_renamed", {})
    for key in unknown:
        if key in renamed:
            raise ConfigError(f"[{section}] {key} was renamed: use {renamed[key]}")
    if unknown:
        raise ConfigError(
            f"unknown key(s) {', '.join(map(brief, unknown))} in [{section}]; "
            f"valid keys: {', '.join(names)}"
        )
    return cls(**dict(data))


def _plain(value: Any, table: bool = False) -> Any:
    """A field's value as TOML writes it: tuples as arrays, a pairs field as a table."""
    if table:
        return {k: _plain(v) for k, v in value}
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


def read_toml(path: str | Path, what: str) -> dict[str, Any]:
    """The tables of a TOML file; a missing, unreadable or invalid file is a one-line ConfigError
    naming ``what`` it should have been (``"scenario file"``, ``"campaign file"``, ...)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{what} {str(path)!r} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{what} {str(path)!r} cannot be read: {exc}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{what} {str(path)!r} is not valid TOML: {' '.join(str(exc).split())}") from None
    except RecursionError:
        raise ConfigError(f"{what} {str(path)!r}: nested too deeply to read") from None


# --------------------------------------------------------------------------------------------
# the vehicle


@dataclass(frozen=True)
class Vehicle:
    """Rigid-body parameters of the rocket, the paper's Table 1.

    Attributes:
        mass_kg: vehicle mass during the landing phase, kg.
        inertia_yy_kg_m2: moment of inertia about the pitch axis through the centre of mass, kg m^2.
        thrust_n: landing-burn thrust, N, acting along the vertical.
        moment_arm_m: distance from the centre of mass to the thrust application point, m.
            With the thrust, it sets the restoring moment ``-T l sin(theta)`` (paper Eq. 4).
        pitch_damping_n_m_s_rad: rotational damping ``C_q``; moment ``-C_q q``, N m s/rad (Eq. 5).
        control_effectiveness_n_m_rad: ``k_delta``, moment per radian of gimbal deflection, N m/rad.
        reference_area_m2: aerodynamic reference (cross-section) area, m^2.
        drag_coefficient: axial drag coefficient ``C_D``, dimensionless (Eq. 2).
        inertia_roll_kg_m2: moment of inertia about the long axis, kg m^2 (6-DOF; the planar model
            only needs it physical). Omitted: a solid cylinder of the body radius, capped below
            2 ``inertia_yy_kg_m2`` (:meth:`roll_inertia_kg_m2`).
        nozzle_mass_kg: the gimbaled nozzle of the 6-DOF ``gimbal = "thrust-force"`` model, kg
            (the mass properties above are the whole vehicle's, nozzle included).
        nozzle_cg_below_gimbal_m: how far the nozzle's centre of mass hangs below the gimbal point, m.
        nozzle_inertia_transverse_kg_m2: the nozzle's inertia about a transverse axis through its
            own centre of mass, kg m^2.
        nozzle_inertia_roll_kg_m2: the nozzle's inertia about its own axis, kg m^2.
        gimbal_servo_frequency_rad_s: natural frequency of the position servos that turn that
            nozzle, with its inertia about the gimbal point, rad/s.
        gimbal_servo_damping_ratio: those servos' damping ratio.
        roll_torque_limit_n_m: the 6-DOF roll actuator's limit (reaction-control thrusters lumped
            into one torque), +/- N m.
    """

    _section = "vehicle"
    mass_kg: float = 2500.0
    inertia_yy_kg_m2: float = 4250.0
    thrust_n: float = 32000.0
    moment_arm_m: float = 1.8
    pitch_damping_n_m_s_rad: float = 185.0
    control_effectiveness_n_m_rad: float = 11500.0
    reference_area_m2: float = 12.6
    drag_coefficient: float = 0.45
    inertia_roll_kg_m2: float | None = None
    nozzle_mass_kg: float = 60.0
    nozzle_cg_below_gimbal_m: float = 0.45
    nozzle_inertia_transverse_kg_m2: float = 4.5
    nozzle_inertia_roll_kg_m2: float = 2.7
    gimbal_servo_frequency_rad_s: float = 60.0
    gimbal_servo_damping_ratio: float = 0.8
    roll_torque_limit_n_m: float = 2000.0

    _optional = ("inertia_roll_kg_m2",)

    def __post_init__(self) -> None:
        _check_fields(self, {f.name: _positive for f in fields(self)})
        roll = self.roll_inertia_kg_m2()
        if roll >= 2.0 * self.inertia_yy_kg_m2:
            raise ConfigError(f"vehicle.inertia_roll_kg_m2 = {brief(roll)}: must be below 2 x inertia_yy_kg_m2 = "
                              f"{brief(2.0 * self.inertia_yy_kg_m2)} (a rigid body's triangle inequality)")

    def roll_inertia_kg_m2(self) -> float:
        """The inertia about the long axis: the field, or a solid cylinder's ``m r^2 / 2`` capped at
        1.9 ``inertia_yy_kg_m2`` when it is omitted, kg m^2."""
        if self.inertia_roll_kg_m2 is not None:
            return self.inertia_roll_kg_m2
        return min(0.5 * self.mass_kg * self.radius_m**2, 1.9 * self.inertia_yy_kg_m2)

    @property
    def restoring_stiffness_n_m_rad(self) -> float:
        """``T l``, the small-angle restoring stiffness, N m/rad."""
        return self.thrust_n * self.moment_arm_m

    @property
    def radius_m(self) -> float:
        """Body radius implied by the reference area, m."""
        return math.sqrt(self.reference_area_m2 / math.pi)


@dataclass(frozen=True)
class Geometry:
    """Visual and contact geometry of the vehicle; it does not change the dynamics.

    The mass properties come only from :class:`Vehicle`. The body radius comes from the reference
    area; the centre of mass sits ``Vehicle.moment_arm_m`` above the nozzle's gimbal point.

    Attributes:
        body_length_m: length of the cylindrical body, m.
        nose_length_m: length of the nose cone (drawn as a capsule end), m.
        nozzle_length_m: length of the engine nozzle below the gimbal point, m.
        leg_count: number of landing legs (0 for none); each ends in a contact foot.
        leg_span_m: radial distance of the feet from the vehicle axis, m (> body radius).
        foot_clearance_m: how far the feet reach below the nozzle exit, m.
    """

    _section = "geometry"
    body_length_m: float = 7.0
    nose_length_m: float = 1.5
    nozzle_length_m: float = 0.9
    leg_count: int = 4
    leg_span_m: float = 3.4
    foot_clearance_m: float = 0.3

    def __post_init__(self) -> None:
        _check_fields(
            self,
            {
                "body_length_m": _positive,
                "nose_length_m": _positive,
                "nozzle_length_m": _positive,
                "leg_span_m": _positive,
                "foot_clearance_m": _positive,
            },
        )
        if isinstance(self.leg_count, bool) or not isinstance(self.leg_count, int) or not (
            0 <= self.leg_count <= 8
        ):
            raise ConfigError(f"geometry.leg_count = {brief(self.leg_count)}: must be an integer 0..8")


# --------------------------------------------------------------------------------------------
# the controller

DERIVATIVE_MODES = ("error", "measurement")
CONTROLLER_TYPES = ("pid", "statespace", "python", "external")
#: the largest state-space controller the bench takes, states
MAX_CONTROLLER_STATES = 32


def _matrix(owner: str, name: str, value: Any) -> tuple[tuple[float, ...], ...]:
    """A matrix as rows of numbers (a TOML array of arrays), every entry a finite number."""
    if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)):
        raise ConfigError(f"{owner}.{name} = {brief(value)}: expected a matrix, an array of rows of numbers")
    if len(value) > MAX_CONTROLLER_STATES:
        raise ConfigError(f"{owner}.{name}: {len(value)} rows; at most {MAX_CONTROLLER_STATES}")
    rows = []
    for i, row in enumerate(value):
        if isinstance(row, (str, bytes)) or not isinstance(row, (list, tuple)) or len(row) > MAX_CONTROLLER_STATES:
            raise ConfigError(f"{owner}.{name} row {i} = {brief(row)}: expected an array of at most "
                              f"{MAX_CONTROLLER_STATES} numbers")
        rows.append(tuple(_number(owner, f"{name}[{i}][{j}]", x) for j, x in enumerate(row)))
    if rows and len({len(r) for r in rows}) != 1:
        raise ConfigError(f"{owner}.{name}: rows of different lengths {[len(r) for r in rows]}")
    return tuple(rows)


def _vector(owner: str, name: str, value: Any) -> tuple[float, ...]:
    if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)) or len(value) > MAX_CONTROLLER_STATES + 1:
        raise ConfigError(f"{owner}.{name} = {brief(value)}: expected an array of at most "
                          f"{MAX_CONTROLLER_STATES + 1} numbers")
    return tuple(_number(owner, f"{name}[{i}]", x) for i, x in enumerate(value))


def _class_spec(owner: str, name: str, value: Any) -> str:
    """``module:Class`` or ``path/to/file.py:Class`` (a path may be long: up to 1000 characters)."""
    return _text(owner, name, value, max_len=1000, what='a printable "module:Class" or "path/to/file.py:Class"')


def _probability(owner: str, name: str, value: Any) -> float:
    value = _number(owner, name, value)
    if not 0.0 <= value < 1.0:
        raise ConfigError(f"{owner}.{name} = {brief(value)}: must be a probability within [0, 1)")
    return value


def _parameters(owner: str, name: str, value: Any) -> tuple[tuple[str, Any], ...]:
    """A table of keyword arguments for a Python controller: names to numbers, strings, booleans
    or arrays of numbers; kept as sorted pairs (hashable, written back as a table)."""
    if isinstance(value, tuple) and all(isinstance(p, tuple) and len(p) == 2 for p in value):
        value = dict(value)
    if not isinstance(value, Mapping):
        raise ConfigError(f"{owner}.{name} = {brief(value)}: expected a table of name = value")
    out = []
    for key, v in value.items():
        if not isinstance(key, str) or not key.isidentifier():
            raise ConfigError(f"{owner}.{name}: key {brief(key)} is not a Python identifier")
        if isinstance(v, bool):
            out.append((key, v))
        elif isinstance(v, (int, float)):
            out.append((key, _number(owner, f"{name}.{key}", v)))
        elif isinstance(v, str):
            out.append((key, _text(owner, f"{name}.{key}", v)))
        elif isinstance(v, (list, tuple)):
            out.append((key, _vector(owner, f"{name}.{key}", v)))
        else:
            raise ConfigError(f"{owner}.{name}.{key} = {brief(v)}: expected a number, string, boolean or array of numbers")
    return tuple(sorted(out))


@dataclass(frozen=True)
class ControllerConfig:
    """PID gains and options, the paper's Eq. 8-10 and 13.

    ``u = kp e + ki int(e) dt + kd d(e_f)/dt`` with ``tau_f d(e_f)/dt = e - e_f`` and
    ``e = theta_ref - theta`` in radians; ``u`` is the gimbal deflection in radians.

    Attributes:
        kp: proportional gain, rad/rad.
        ki: integral gain, rad/(rad s).
        kd: derivative gain, rad s/rad.
        derivative_filter_s: derivative filter time constant ``tau_f``, s (> 0).
        derivative_on: ``"error"`` (paper, kicks on a step) or ``"measurement"``
            (derivative of ``-theta``, no kick).
        output_limit_rad: optional symmetric clamp of ``u``, rad; when set, integration stops
            while the output is saturated in the direction the error pushes (anti-windup).
        gimbal_limit_deg: the gimbal's mechanical limit, deg; peak demands beyond it are flagged.
        type: the attitude law that flies: ``"pid"`` (the fields above), ``"statespace"`` (a
            linear controller from the pitch error to the gimbal command, below) or ``"python"``
            (a user's class, :mod:`mpbft_mj.controllers`).
        a, b, c, d: the state-space controller ``x' = A x + B e``, ``u = C x + D e`` (``e`` the
            pitch error, rad; ``u`` the gimbal command, rad): ``A`` n x n, ``B`` n x 1, ``C``
            1 x n, ``D`` 1 x 1. Or ``num``/``den``: its transfer function ``U(s)/E(s)``.
        discrete: the matrices are already discrete at the control period (``x[k+1] = A x[k] +
            B e[k]``); otherwise they are continuous and flown as their zero-order-hold
            equivalent at the control period.
        python_class: ``"module:Class"`` (imported from Python's module path) or
            ``"path/to/file.py:Class"``: a relative path is looked up in the scenario file's folder,
            then in the current folder (a scenario built in Python: the current folder).
        params: keyword arguments for the Python class (a table).
        sil_address: ``type = "external"``: the ``HOST:PORT`` the bench listens on for the flight
            computer (software in the loop over UDP, lockstep: :mod:`mpbft_mj.sil`).
        sil_timeout_s: how long the bench waits for each reply (and for the hello), s.
        sil_delay_frames: an injected link delay: the command answering frame ``k`` is applied at
            frame ``k + d`` (0 before the first ``d``), as a slow link or a pipelined flight
            computer would; the sampled-data linear model with a ``d``-period delay predicts it.
        sil_loss, sil_duplicate, sil_jitter_frames, sil_seed: seeded link faults in lockstep (the
            same seed, the same faults): the probability that a state packet is lost (the flight
            computer never sees that frame; the last command holds), that it is sent twice, and
            a reply's extra delay drawn uniformly from 0..``sil_jitter_frames`` frames on top of
            ``sil_delay_frames`` (so replies can arrive out of order: one older than the command
            applied is dropped).
        sil_mode: ``"lockstep"`` (simulated time waits for each reply: deterministic) or
            ``"realtime"`` (paced to the wall clock; a reply that misses its period holds the
            last command).
        sil_realtime_factor: real time: simulated seconds per wall-clock second.
        roll_kp, roll_ki, roll_kd: the 6-DOF roll loop's PID (the same derivative filter and
            mode), from the roll error in rad to the roll torque in N m: N m/rad, N m/(rad s),
            N m s/rad. The yaw loop flies the pitch gains (an axisymmetric vehicle). Under a
            state-space law (which flies pitch and yaw) the roll PID still holds roll, with the
            default derivative filter; a Python class or an external flight computer decides roll
            itself.
    """

    _section = "controller"
    kp: float = 12.5
    ki: float = 0.08
    kd: float = 5.2
    derivative_filter_s: float = 0.05
    derivative_on: str = "error"
    output_limit_rad: float | None = None
    gimbal_limit_deg: float = 10.0
    type: str = "pid"
    a: tuple = ()
    b: tuple = ()
    c: tuple = ()
    d: tuple = ()
    num: tuple = ()
    den: tuple = ()
    discrete: bool = False
    python_class: str | None = None
    params: tuple = ()
    sil_address: str | None = None
    sil_timeout_s: float = 5.0
    sil_delay_frames: int = 0
    sil_loss: float = 0.0
    sil_duplicate: float = 0.0
    sil_jitter_frames: int = 0
    sil_seed: int = 0
    sil_mode: str = "lockstep"
    sil_realtime_factor: float = 1.0
    roll_kp: float = 8000.0
    roll_ki: float = 0.0
    roll_kd: float = 6000.0

    _optional = ("output_limit_rad", "python_class", "sil_address")
    _tables = ("params",)  # written back as TOML tables

    def unused_fields(self) -> tuple[str, ...]:
        """Fields the chosen law does not read (left out of ``to_dict``, so no report lists PID
        gains for another law)."""
        sil = () if self.type == "external" else ("sil_timeout_s", "sil_delay_frames", "sil_mode", "sil_realtime_factor",
                                                  "sil_loss", "sil_duplicate", "sil_jitter_frames", "sil_seed")
        if self.type == "pid":
            return ("discrete",) + sil
        # a state-space law flies pitch and yaw; the 6-DOF vehicle's roll PID (roll_kp, ...) holds roll
        roll = ("roll_kp", "roll_ki", "roll_kd") if self.type != "statespace" else ()
        return ("kp", "ki", "kd", "derivative_filter_s", "derivative_on", "output_limit_rad") + roll + sil + (
            ("discrete",) if self.type in ("python", "external") else ())

    def __post_init__(self) -> None:
        _check_fields(
            self,
            {
                "kp": _non_negative,
                "ki": _non_negative,
                "kd": _non_negative,
                "roll_kp": _non_negative,
                "roll_ki": _non_negative,
                "roll_kd": _non_negative,
                "derivative_filter_s": _positive,
                "derivative_on": lambda o, n, v: _choice(o, n, v, DERIVATIVE_MODES),
                "output_limit_rad": _positive,
                "gimbal_limit_deg": _positive,
                "type": lambda o, n, v: _choice(o, n, v, CONTROLLER_TYPES),
                "a": _matrix, "b": _matrix, "c": _matrix, "d": _matrix,
                "num": _vector, "den": _vector,
                "discrete": _flag,
                "python_class": _class_spec,
                "params": _parameters,
                "sil_address": _text,
                "sil_timeout_s": _positive,
                "sil_mode": lambda o, n, v: _choice(o, n, v, ("lockstep", "realtime")),
                "sil_loss": _probability, "sil_duplicate": _probability, "sil_seed": _seed,
                "sil_realtime_factor": _positive,
            },
        )
        matrices = any((self.a, self.b, self.c, self.d))
        tf = bool(self.num or self.den)
        if self.type == "statespace":
            if matrices == tf:
                raise ConfigError("controller.type = 'statespace' needs either a, b, c, d (a state-space controller) "
                                  "or num, den (its transfer function), not both")
            if matrices:
                n = len(self.a)
                shapes = {"a": (n, n), "b": (n, 1), "c": (1, n), "d": (1, 1)}
                for name, (rows, cols) in shapes.items():
                    m = getattr(self, name)
                    got = (len(m), len(m[0]) if m else 0)
                    if got != (rows, cols) and not (rows == 0 and not m):
                        raise ConfigError(f"controller.{name} is {got[0]} x {got[1]}; valid: {rows} x {cols} (the "
                                          f"controller has n = {n} states from a; input: the pitch error; output: u)")
            else:
                if not self.den or all(x == 0.0 for x in self.den):
                    raise ConfigError(f"controller.den = {brief(self.den)}: must have a non-zero coefficient")
                if len(self.num) > len(self.den):
                    raise ConfigError(f"controller.num has {len(self.num)} coefficients, den {len(self.den)}: the "
                                      "transfer function must be proper (num no longer than den)")
                if self.den[0] == 0.0:
                    raise ConfigError("controller.den: the leading coefficient must not be 0")
        elif matrices or tf:
            raise ConfigError(f"controller.a/b/c/d and num/den are for controller.type = 'statespace', not {self.type!r}")
        if self.type == "python" and self.python_class is None:
            raise ConfigError("controller.type = 'python' needs controller.python_class = \"module:Class\" or "
                              "\"path/to/file.py:Class\"")
        if self.type == "python" and ":" not in self.python_class:
            raise ConfigError(f"controller.python_class = {brief(self.python_class)}: expected \"module:Class\" or "
                              "\"path/to/file.py:Class\"")
        for name in ("sil_delay_frames", "sil_jitter_frames"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= 1000:
                raise ConfigError(f"controller.{name} = {brief(v)}: must be an integer within 0..1000")
        if self.sil_mode == "realtime" and (self.sil_loss or self.sil_duplicate or self.sil_jitter_frames or self.sil_delay_frames):
            raise ConfigError("controller.sil_loss/duplicate/jitter_frames/delay_frames are injected in lockstep; in real "
                              "time the link itself decides (use them with sil_mode = 'lockstep')")
        if self.type == "external" and self.sil_address is None:
            raise ConfigError("controller.type = 'external' needs controller.sil_address = \"HOST:PORT\" (or --sil HOST:PORT)")
        if self.type == "external" and self.sil_timeout_s > 3600.0:
            raise ConfigError(f"controller.sil_timeout_s = {brief(self.sil_timeout_s)}: must be within (0, 3600] s")
        if self.type != "external" and self.sil_address is not None:
            raise ConfigError(f"controller.sil_address is for controller.type = 'external', not {self.type!r}")
        if self.type != "pid":  # the PID's fields mean nothing to another law: kept at their defaults, so a
            # scenario round-trips through to_dict (which leaves them out) and no report shows them
            for name in ("kp", "ki", "kd", "derivative_filter_s", "derivative_on", "output_limit_rad"):
                object.__setattr__(self, name, _CONTROLLER_DEFAULTS[name])
        if self.type != "python" and (self.python_class is not None or self.params):
            raise ConfigError(f"controller.python_class and params are for controller.type = 'python', not {self.type!r}")


# --------------------------------------------------------------------------------------------
# the flight: initial state, command, simulation options, requirements


@dataclass(frozen=True)
class InitialState:
    """State at ``t = 0``: the paper's descent phase by default.

    Attributes:
        altitude_m: height of the centre of mass above the ground, m (> 0).
        vertical_speed_m_s: vertical speed, m/s, positive up (the default descends at 60 m/s).
        pitch_deg: initial pitch, deg.
        pitch_rate_deg_s: initial pitch rate, deg/s.
    """

    _section = "initial"
    altitude_m: float = 1500.0
    vertical_speed_m_s: float = -60.0
    pitch_deg: float = 0.0
    pitch_rate_deg_s: float = 0.0

    def __post_init__(self) -> None:
        _check_fields(
            self,
            {
                "altitude_m": _positive,
                "vertical_speed_m_s": _number,
                "pitch_deg": _number,
                "pitch_rate_deg_s": _number,
            },
        )
        if abs(self.pitch_deg) >= 90.0:
            raise ConfigError(f"initial.pitch_deg = {brief(self.pitch_deg)}: must be within (-90, 90)")


_CONTROLLER_DEFAULTS = {"kp": 12.5, "ki": 0.08, "kd": 5.2, "derivative_filter_s": 0.05, "derivative_on": "error",
                        "output_limit_rad": None}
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


INTEGRATORS = ("RK4", "Euler", "implicit", "implicitfast")
GIMBALS = ("ideal-torque", "thrust-force")
AXES = ("pitch", "yaw", "roll")


@dataclass(frozen=True)
class SimOptions:
    """Rates, integrator and model options.

    Attributes:
        duration_s: simulated time, s.
        physics_dt_s: MuJoCo time step, s.
        control_period_s: controller sample period, s; a whole multiple of ``physics_dt_s``.
        integrator: MuJoCo integrator. ``RK4`` (default) reproduces the exact zero-order-hold
            response of the linear plant; the one-stage integrators are faster and add a
            first-order error (about 0.01 deg on the paper's step at 1 ms).
        linearized: replace ``sin(theta)`` by ``theta`` in the restoring moment, for exact
            comparison with the linear model.
        gravity_m_s2: gravitational acceleration, m/s^2 (paper: 9.81).
        drag: apply the aerodynamic drag of Eq. 2 to the vertical motion.
        max_pitch_rate_deg_s: a pitch rate beyond this is treated as divergence, deg/s.
        dof: the vehicle model: ``2`` (default, the paper's planar model: a vertical slide and a
            pitch hinge) or ``6`` (a free rigid body with a two-axis gimbal and roll control,
            :mod:`mpbft_mj.model6`; three-axis attitude control).
        gimbal: with ``dof = 6``: ``"ideal-torque"`` (the paper's gimbal: a pure torque
            ``k_delta delta`` and the thrust along the body axis) or ``"thrust-force"`` (a
            nozzle with mass on two hinges, the thrust a force along its axis at the gimbal
            point). The planar model has only the ideal torque.
    """

    _section = "simulation"
    duration_s: float = 20.0
    physics_dt_s: float = 0.001
    control_period_s: float = 0.001
    integrator: str = "RK4"
    linearized: bool = False
    gravity_m_s2: float = 9.81
    drag: bool = True
    max_pitch_rate_deg_s: float = 1.0e4
    dof: int = 2
    gimbal: str = "ideal-torque"

    def __post_init__(self) -> None:
        _check_fields(
            self,
            {
                "duration_s": _positive,
                "physics_dt_s": _positive,
                "control_period_s": _positive,
                "integrator": lambda o, n, v: _choice(o, n, v, INTEGRATORS),
                "gravity_m_s2": _non_negative,
                "max_pitch_rate_deg_s": _positive,
                "gimbal": lambda o, n, v: _choice(o, n, v, GIMBALS),
            },
        )
        if isinstance(self.dof, bool) or self.dof not in (2, 6):
            raise ConfigError(f"simulation.dof = {brief(self.dof)}: must be 2 (the planar model: altitude and pitch) "
                              "or 6 (a free rigid body with a two-axis gimbal)")
        if self.dof == 2 and self.gimbal != "ideal-torque":
            raise ConfigError(f"simulation.gimbal = {brief(self.gimbal)} needs simulation.dof = 6 (the planar model "
                              "has only the paper's ideal gimbal torque)")
        for name in ("linearized", "drag"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"simulation.{name} = {brief(getattr(self, name))}: must be true or false")
        if self.physics_dt_s > 0.05 or self.physics_dt_s < 1e-6:
            raise ConfigError(f"simulation.physics_dt_s = {brief(self.physics_dt_s)}: must be within [1e-06, 0.05] s")
        ratio = self.control_period_s / self.physics_dt_s
        # exact multiples only (to round-off): a period of 0.0010000001 s at a 1 ms step would be flown as 1 ms
        if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise ConfigError(
                f"simulation.control_period_s = {brief(self.control_period_s)} is not a whole multiple of "
                f"physics_dt_s = {brief(self.physics_dt_s)}; valid: physics_dt_s x 1, 2, 3, ..."
            )
        n = self.duration_s / self.control_period_s
        if n > MAX_CONTROL_SAMPLES or n * round(ratio) > MAX_PHYSICS_STEPS:
            raise ConfigError(
                f"simulation.duration_s = {brief(self.duration_s)} needs {n:.3g} control samples and "
                f"{n * round(ratio):.3g} physics steps; at most {MAX_CONTROL_SAMPLES:,} samples and "
                f"{MAX_PHYSICS_STEPS:,} steps (e.g. 1000 s at 1 kHz): shorten the run or lengthen the periods"
            )
        if abs(n - round(n)) > 1e-9 * max(n, 1.0):
            raise ConfigError(
                f"simulation.duration_s = {brief(self.duration_s)} is not a whole number of control "
                f"periods of {brief(self.control_period_s)} s"
            )

    @property
    def substeps(self) -> int:
        """Physics steps per control period."""
        return int(round(self.control_period_s / self.physics_dt_s))

    @property
    def n_samples(self) -> int:
        """Control samples in the run, the one at ``t = 0`` and the one at ``duration_s`` included."""
        return int(round(self.duration_s / self.control_period_s)) + 1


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


THROTTLE_LAWS = ("fixed", "vertical-speed", "flight-computer")
FLIGHT_MODES = ("pitch-step", "landing", "launch")
STANDARD_GRAVITY_M_S2 = 9.80665  # for the specific impulse (by definition, not the local g)


@dataclass(frozen=True)
class Engine:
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
        pad_x_m, pad_y_m: with ``simulation.dof = 6``: the pad's centre, downrange and crossrange
            from the point below the vehicle's start, m.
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


def parse_disturbances(items: Any, section: str, source: str) -> tuple[Disturbance, ...]:
    """A ``[[disturbance]]`` array of tables (a single table is taken as one) -> Disturbances."""
    if isinstance(items, Mapping):
        items = [items]
    if not isinstance(items, list):
        raise ConfigError(f"{source}: [[{section}]] must be an array of tables, got {brief(items)}")
    return tuple(_from_mapping(Disturbance, d, section) for d in items)


# --------------------------------------------------------------------------------------------
# the scenario

_SECTIONS = {
    "vehicle": ("vehicle", Vehicle),
    "geometry": ("geometry", Geometry),
    "controller": ("controller", ControllerConfig),
    "initial": ("initial", InitialState),
    "command": ("command", PitchCommand),
    "simulation": ("sim", SimOptions),
    "requirements": ("thresholds", Thresholds),
    "site": ("site", Site),
    "engine": ("engine", Engine),
    "touchdown": ("touchdown", TouchdownLimits),
    "actuator": ("actuator", ActuatorConfig),
    "sensor": ("sensor", SensorConfig),
    "wind": ("wind", WindConfig),
}


#: the attribute names that differ from their TOML table names (``scenario.sim`` is ``[simulation]``)
_SECTION_BY_ATTR = {attr: section for section, (attr, _klass) in _SECTIONS.items() if attr != section}


@dataclass(frozen=True)
class Scenario:
    """Everything one flight test needs. TOML tables map 1:1 onto the attributes' fields."""

    name: str = "nominal-pitch-step"
    vehicle: Vehicle = field(default_factory=Vehicle)
    geometry: Geometry = field(default_factory=Geometry)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    initial: InitialState = field(default_factory=InitialState)
    command: PitchCommand = field(default_factory=PitchCommand)
    sim: SimOptions = field(default_factory=SimOptions)
    thresholds: Thresholds = field(default_factory=Thresholds)
    site: Site = field(default_factory=Site)
    engine: Engine = field(default_factory=Engine)
    touchdown: TouchdownLimits = field(default_factory=TouchdownLimits)
    actuator: ActuatorConfig = field(default_factory=ActuatorConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    wind: WindConfig = field(default_factory=WindConfig)
    disturbances: tuple[Disturbance, ...] = ()
    mode: str = "pitch-step"

    def __post_init__(self) -> None:
        object.__setattr__(self, "disturbances", tuple(self.disturbances))
        _choice("scenario", "mode", self.mode, FLIGHT_MODES)
        if self.mode != "pitch-step" and self.engine.throttle not in ("vertical-speed", "flight-computer"):
            raise ConfigError(f"mode = {brief(self.mode)} needs [engine] throttle = 'vertical-speed' or "
                              f"'flight-computer' (got {brief(self.engine.throttle)})")
        if self.engine.throttle == "flight-computer" and self.controller.type != "external":
            raise ConfigError(f"engine.throttle = 'flight-computer' hands the thrust to an external flight computer's "
                              f"replies: it needs controller.type = 'external' (got {brief(self.controller.type)})")
        if (self.touchdown.pad_x_m, self.touchdown.pad_y_m) != (0.0, 0.0) and self.sim.dof != 6:
            raise ConfigError(f"touchdown.pad_x_m, pad_y_m = {brief(self.touchdown.pad_x_m)}, "
                              f"{brief(self.touchdown.pad_y_m)} need simulation.dof = 6 (the planar model lands "
                              "where it starts: 0, 0)")
        if self.wind.direction_deg != 0.0 and self.sim.dof != 6:
            raise ConfigError(f"wind.direction_deg = {brief(self.wind.direction_deg)} needs simulation.dof = 6 (the "
                              "planar model's wind blows along x only: 0, or a negative speed_m_s for -x)")
        if self.command.axis != "pitch" and self.sim.dof != 6:
            raise ConfigError(f"command.axis = {brief(self.command.axis)} needs simulation.dof = 6 (the planar model "
                              "has the pitch axis only)")
        if self.engine.propellant_kg >= self.vehicle.mass_kg:
            raise ConfigError(f"engine.propellant_kg = {brief(self.engine.propellant_kg)} must be below vehicle.mass_kg = "
                              f"{brief(self.vehicle.mass_kg)}")
        for d in self.disturbances:
            if not isinstance(d, Disturbance):
                raise ConfigError(f"disturbances: {brief(d)} is not a Disturbance")
        _text("scenario", "name", self.name)
        if self.mode == "pitch-step" and self.command.step_deg == 0.0:
            raise ConfigError("command.step_deg = 0.0: a pitch-step flight test needs a step to score (a non-zero "
                              "step_deg, deg); to hold attitude through a descent, fly mode = 'landing'")
        period = self.sim.control_period_s
        for owner, cfg, fields_ in (("actuator", self.actuator, ("delay_s",)),
                                    ("sensor", self.sensor, ("delay_s", "sample_period_s"))):
            for f in fields_:
                if cfg.enabled and getattr(cfg, f) > self.sim.duration_s:
                    raise ConfigError(f"{owner}.{f} = {brief(getattr(cfg, f))} is longer than the run "
                                      f"(simulation.duration_s = {brief(self.sim.duration_s)}); valid: 0 to duration_s")
        if self.actuator.enabled and self.actuator.failure != "none" and self.actuator.failure_time_s >= self.sim.duration_s:
            raise ConfigError(f"actuator.failure_time_s = {brief(self.actuator.failure_time_s)} is not before the end of "
                              f"the run (simulation.duration_s = {brief(self.sim.duration_s)}): the failure would never "
                              "happen")
        w = self.wind
        if w.enabled and w.gust_amplitude_m_s != 0.0 and w.gust_start_s >= self.sim.duration_s:
            raise ConfigError(f"wind.gust_start_s = {brief(w.gust_start_s)} is not before the end of the run "
                              f"(simulation.duration_s = {brief(self.sim.duration_s)}): the gust would never blow")
        top = self.site.elevation_m + self.initial.altitude_m
        if top > MAX_ALTITUDE_MSL_M:
            raise ConfigError(f"initial.altitude_m = {brief(self.initial.altitude_m)}: {top:g} m above sea level is "
                              f"beyond the atmosphere model (US 1976, to {MAX_ALTITUDE_MSL_M:g} m)")
        for i, d in enumerate(self.disturbances):
            if d.start_s >= self.sim.duration_s:
                raise ConfigError(f"disturbance {i + 1}: start_s = {brief(d.start_s)} is not before the end of the run "
                                  f"(simulation.duration_s = {brief(self.sim.duration_s)}): it would never act")
        if self.sensor.enabled:
            self.sensor.periods_per_sample(period)
        if self.mode != "landing" and self.command.step_time_s + 2.0 * self.sim.control_period_s > self.sim.duration_s + 1e-12:
            raise ConfigError(
                f"command.step_time_s = {brief(self.command.step_time_s)} leaves no response to score before the end "
                f"of the run (simulation.duration_s = {brief(self.sim.duration_s)}); valid: at least two control "
                "periods before the end"
            )

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "scenario") -> "Scenario":
        """Build from a mapping shaped like the TOML file (tables ``[vehicle]``, ...)."""
        if not isinstance(data, Mapping):
            raise ConfigError(f"{source}: a scenario must be a table of tables, got {brief(data)}")
        unknown = sorted(map(str, set(data) - set(_SECTIONS) - {"name", "mode", "disturbance"}))
        if unknown:
            raise ConfigError(
                f"{source}: unknown table(s) {', '.join(map(brief, unknown))}; valid: name, mode, "
                + ", ".join(f"[{s}]" for s in _SECTIONS) + ", [[disturbance]]"
            )
        kwargs: dict[str, Any] = {}
        for key in ("name", "mode"):
            if key in data:
                kwargs[key] = data[key]
        for section, (attr, klass) in _SECTIONS.items():
            if section in data:
                kwargs[attr] = _from_mapping(klass, data[section], section)
        if "disturbance" in data:
            kwargs["disturbances"] = parse_disturbances(data["disturbance"], "disturbance", source)
        return cls(**kwargs)

    @classmethod
    def from_toml(cls, path: str | Path) -> "Scenario":
        """Load a scenario file. Keys missing from the file keep their defaults. A Python
        controller's relative ``file.py`` path is taken from the file's folder when it is there."""
        scenario = cls.from_dict(read_toml(path, "scenario file"), source=str(path))
        return scenario.with_values(_resolved_class(scenario.controller, Path(path).parent))


    def to_dict(self) -> dict[str, Any]:
        """The TOML-shaped mapping of this scenario (round-trips through :meth:`from_dict`)."""
        out: dict[str, Any] = {"name": self.name, "mode": self.mode}
        for section, (attr, _klass) in _SECTIONS.items():
            obj = getattr(self, attr)
            tables = getattr(obj, "_tables", ())
            unused = obj.unused_fields() if hasattr(obj, "unused_fields") else ()
            out[section] = {
                f.name: _plain(getattr(obj, f.name), f.name in tables)
                for f in fields(obj)
                if not f.name.startswith("_") and getattr(obj, f.name) is not None
                and getattr(obj, f.name) != ()  # empty matrices and tables: absent from the file
                and f.name not in unused
            }
        if self.disturbances:
            out["disturbance"] = [dataclasses.asdict(d) for d in self.disturbances]
        return out

    def to_toml(self) -> str:
        """The scenario as a TOML file's text (reads back to an equal scenario)."""
        import tomli_w

        return tomli_w.dumps(self.to_dict())

    def replace(self, **sections: Any) -> "Scenario":
        """A copy with whole sections replaced (validation runs again)."""
        return dataclasses.replace(self, **sections)

    def with_values(self, values: Mapping[str, Any], *, where: str = "with_values") -> "Scenario":
        """A copy with fields set by their TOML path, validated once at the end::

            scenario.with_values({"controller.kp": 20, "wind.speed_m_s": 8, "disturbance.0.start_s": 3})

        Keys are ``TABLE.FIELD`` with ``TABLE`` a scenario table as the TOML file names it
        (``simulation``, ``requirements``, ``controller``, ...), ``disturbance.N.FIELD`` for the
        N-th disturbance (0-based), or ``name`` / ``mode``. The one way to change a scenario: the
        CLI's ``--set``, robustness cases, Monte Carlo samples and stress sweeps all use it.
        Unknown paths are a :class:`ConfigError` naming the key and what is valid.
        """
        if not isinstance(values, Mapping):
            raise ConfigError(f"{where}: expected a table of TABLE.FIELD = value, got {brief(values)}")
        top: dict[str, Any] = {}
        sections: dict[str, dict[str, Any]] = {}
        dists = list(self.disturbances)
        for key, value in values.items():
            kind, owner, name = self._path(key, where)
            if kind == "top":
                top[name] = value
            elif kind == "disturbance":
                dists[owner] = dataclasses.replace(dists[owner], **{name: value})
            else:
                sections.setdefault(owner, {})[name] = value
        changed = {attr: dataclasses.replace(getattr(self, attr), **f) for attr, f in sections.items()}
        if dists != list(self.disturbances):
            changed["disturbances"] = tuple(dists)
        return dataclasses.replace(self, **top, **changed) if (top or changed) else self

    def value(self, key: str, *, where: str = "scenario") -> Any:
        """The value at a :meth:`with_values` path (``"controller.kp"``, ``"disturbance.0.start_s"``)."""
        kind, owner, name = self._path(key, where)
        if kind == "top":
            return getattr(self, name)
        if kind == "disturbance":
            return getattr(self.disturbances[owner], name)
        return getattr(getattr(self, owner), name)

    def _path(self, key: Any, where: str) -> tuple[str, Any, str]:
        """``key`` -> ("top", None, name) | ("disturbance", index, field) | ("section", attribute, field)."""
        if not isinstance(key, str):
            raise ConfigError(f"{where}: key {brief(key)}: expected TABLE.FIELD")
        if key in ("name", "mode"):
            return "top", None, key
        parts = key.split(".")
        if parts[0] == "disturbance":
            if len(parts) != 3 or not (parts[1].isascii() and parts[1].isdigit()):
                raise ConfigError(f"{where}: {brief(key)}: expected disturbance.N.FIELD")
            i = int(parts[1])
            if i >= len(self.disturbances):
                raise ConfigError(f"{where}: {brief(key)}: the scenario has {len(self.disturbances)} disturbance(s)")
            names = [f.name for f in fields(Disturbance) if not f.name.startswith("_")]
            if parts[2] not in names:
                raise ConfigError(f"{where}: {brief(key)}: a disturbance has no field {brief(parts[2])}; valid: "
                                  f"{', '.join(names)}")
            return "disturbance", i, parts[2]
        section = _SECTION_BY_ATTR.get(parts[0], parts[0])
        if len(parts) != 2 or section not in _SECTIONS:
            raise ConfigError(f"{where}: {brief(key)}: expected TABLE.FIELD with TABLE one of {', '.join(_SECTIONS)}, "
                              "disturbance.N.FIELD, name or mode")
        attr, klass = _SECTIONS[section]
        names = [f.name for f in fields(klass) if not f.name.startswith("_")]
        if parts[1] not in names:
            renamed = getattr(klass, "_renamed", {}).get(parts[1])
            hint = f" (renamed: use {renamed})" if renamed else f"; valid: {', '.join(names)}"
            raise ConfigError(f"{where}: {brief(key)}: [{section}] has no field {brief(parts[1])}{hint}")
        return "section", attr, parts[1]

    def canonical_key(self, key: str, *, where: str = "scenario") -> str:
        """The one name of the field at a :meth:`with_values` path: its TOML table's name
        (``sim.duration_s`` is ``simulation.duration_s``, ``thresholds.x`` is ``requirements.x``)."""
        kind, owner, name = self._path(key, where)
        if kind == "top":
            return name
        if kind == "disturbance":
            return f"disturbance.{owner}.{name}"
        return f"{_SECTION_BY_ATTR.get(owner, owner)}.{name}"

    def inert_reason(self, key: str) -> str | None:
        """Why setting the field at ``key`` (a :meth:`with_values` path) would change nothing in
        this scenario, or None when it counts: a field of a table that is switched off
        (``enabled = false``), a controller field the chosen law does not read, a 6-DOF field on
        the planar vehicle or a physical gimbal's field on the ideal one."""
        kind, attr, name = self._path(key, "inert_reason")
        if kind != "section" or name == "enabled":
            return None
        section = _SECTION_BY_ATTR.get(attr, attr)
        obj = getattr(self, attr)
        if getattr(obj, "enabled", True) is False:
            return f"[{section}] is disabled: it changes nothing without {section}.enabled = true"
        if attr == "controller":
            if name.startswith("roll_") and self.sim.dof != 6 and name not in obj.unused_fields():
                return "the roll loop flies on the 6-DOF vehicle only (simulation.dof = 6)"
            if name in obj.unused_fields():
                return f"controller.type = {obj.type!r} does not read it"
        if attr == "vehicle" and (name.startswith("nozzle_") or name.startswith("gimbal_servo_")) \
                and not (self.sim.dof == 6 and self.sim.gimbal == "thrust-force"):
            return "it belongs to the physical gimbal (simulation.dof = 6, simulation.gimbal = 'thrust-force')"
        if attr == "vehicle" and name == "roll_torque_limit_n_m" and self.sim.dof != 6:
            return "the roll loop flies on the 6-DOF vehicle only (simulation.dof = 6)"
        return None

    def inert_settings(self, given: Mapping[str, Any] | None = None) -> list[str]:
        """One line for each field set away from its default that changes nothing in this scenario
        (:meth:`inert_reason`): ``"wind.speed_m_s = 10.0 is set, but [wind] is disabled: ..."``.
        ``given``: the values as the user wrote them (a file's keys, ``--set``), by
        :meth:`with_values` path; a controller field another law does not read is put back to its
        default when the scenario is built, so only they show it. The command line prints the
        lines as warnings (``--strict``: errors)."""
        values: dict[str, Any] = {}
        for section, (attr, klass) in _SECTIONS.items():
            obj = getattr(self, attr)
            for f in fields(obj):
                if not f.name.startswith("_"):
                    values[f"{section}.{f.name}"] = getattr(obj, f.name)
        for key, value in (given or {}).items():
            try:
                values[self.canonical_key(key, where="inert_settings")] = value
            except ConfigError:
                continue
        out = []
        for key, value in values.items():
            section, _, name = key.partition(".")
            if section not in _SECTIONS or name == "enabled":
                continue
            default = getattr(_SECTIONS[section][1](), name, None)
            if _plain(value) == _plain(default):
                continue
            why = self.inert_reason(key)
            if why is not None:
                out.append(f"{key} = {brief(value)} is set, but {why}")
        return out

    def with_gains(self, *, kp: float | None = None, ki: float | None = None, kd: float | None = None) -> "Scenario":
        """A copy with some PID gains changed."""
        return self.with_values({f"controller.{k}": v for k, v in (("kp", kp), ("ki", ki), ("kd", kd)) if v is not None})



def _resolved_class(ctrl: "ControllerConfig", folder: Path) -> dict[str, str]:
    """A Python controller's relative ``file.py`` path, looked up in the scenario file's folder,
    then in the current folder, made absolute where it is found (so the flight does not depend on
    where it is run from later); one line naming both folders when it is in neither."""
    spec = ctrl.python_class
    if not spec or ":" not in spec:
        return {}
    where, _, name = spec.rpartition(":")
    if not where.endswith(".py") or Path(where).is_absolute():
        return {}
    candidates = [folder / where, Path.cwd() / where]
    found = next((p for p in candidates if p.is_file()), None)
    if found is None:
        raise ConfigError(f"controller.python_class = {spec!r}: no file {where!r} in the scenario file's folder "
                          f"({str(folder.resolve())!r}) or the current folder ({str(Path.cwd())!r}), looked up in that "
                          "order")
    return {"controller.python_class": f"{found.resolve()}:{name}"}


def reference_toml() -> str:
    """Every table and key of a scenario file with its default value and the first line of its
    documentation (``assets/scenarios/all-keys.toml`` is this text; a test keeps them equal).
    Optional keys without a default are shown commented out."""
    import re

    import tomli_w

    lines = ["# Every key of a scenario file, at its default, with what it is (generated from",
             "# mpbft_mj/params.py by mpbft_mj.params.reference_toml(); tests/test_params.py keeps it current).",
             "# A scenario file needs only the keys it changes: the others keep these values.", "",
             'name = "nominal-pitch-step"', 'mode = "pitch-step"                 # or "landing", "launch"', ""]
    for section, (attr, klass) in _SECTIONS.items():
        docs: dict[str, str] = {}
        for line in (klass.__doc__ or "").splitlines():
            m = re.match(r"\s{8}([a-z0-9_, ]+):\s+(.*)", line)
            if m:
                for name in m.group(1).split(","):
                    docs[name.strip()] = m.group(2).strip()
        lines.append(f"[{section}]")
        obj = klass()
        for f in fields(klass):
            if f.name.startswith("_"):
                continue
            value = getattr(obj, f.name)
            note = docs.get(f.name, "")
            if value is None or value == ():
                text = f"# {f.name} = (unset)"
            else:
                text = tomli_w.dumps({f.name: _plain(value, f.name in getattr(klass, "_tables", ()))}).strip()
            lines.append(f"{text:<40s}# {note}" if note else text)
        lines.append("")
    lines += ["# [[disturbance]]                     # any number of them: a torque about the pitch axis",
              '# kind = "step"                       # step, pulse or ramp',
              "# start_s = 5.0", "# magnitude_n_m = 5.0", "# duration_s = 0.0                   # pulse length or ramp rise time, s", ""]
    return "\n".join(lines)
