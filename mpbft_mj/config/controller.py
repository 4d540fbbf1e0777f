"""``[controller]``: the attitude law (PID, state-space, a Python class, an external flight computer) and its gains.

Part of :mod:`mpbft_mj.config` (units and sign conventions: its docstring).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from ..errors import ConfigError
from .fields import _check_fields, _choice, _flag, _non_negative, _number, _positive, _seed, _text, brief

#: the PID's gains and filter when the TOML leaves them out (a state-space or Python law reads none)
_CONTROLLER_DEFAULTS = {"kp": 12.5, "ki": 0.08, "kd": 5.2, "derivative_filter_s": 0.05, "derivative_on": "error",
                        "output_limit_rad": None}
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
            (a user's class, :mod:`mpbft_mj.gnc.controllers`).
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
            computer (software in the loop over UDP, lockstep: :mod:`mpbft_mj.gnc.sil`).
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


