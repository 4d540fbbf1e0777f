"""The attitude laws the flight computer can fly besides the built-in PID: a linear state-space
controller, and a user's own Python class. No MuJoCo import (they sit on the flight computer's
side of the seam, :mod:`mpbft_mj.gnc`).

**A Python controller** is any class with

* ``__init__(self, **params)``: the ``[controller] params`` table as keyword arguments;
* ``reset(self)``: forget all state (called before each flight);
* ``step(self, t_s, measurement, reference_rad) -> float``: called once per control period with
  the sample time (s), the :class:`~mpbft_mj.gnc.Measurement` as the flight software sees it (the
  sensor model's pitch and pitch rate when one is on; position, velocity, height above the pad and
  mass as the plant has them) and the commanded pitch (rad); returns the gimbal command ``u`` (rad),
  which the actuator model then delivers;
* optionally ``describe(self) -> str``: one line for reports (what law, which gains).

**For the 6-DOF vehicle** (``[simulation] dof = 6``) the same class flies all three axes: ``step``
is given an :class:`AttitudeReference` (``theta_rad``, ``psi_rad``, ``phi_rad``: the commanded
pitch, yaw and roll) instead of the pitch alone, and returns the three commands, an
:class:`AttitudeCommand` or any sequence ``(u_pitch_rad, u_yaw_rad, roll_torque_n_m)`` (or a
mapping with those keys): the pitch and yaw gimbal commands (rad; each through its servo when the
actuator model is on) and the roll torque (N m, clamped at ``vehicle.roll_torque_limit_n_m``). A
fourth value (or ``thrust_n`` in the mapping) is the thrust, N, within the engine's range (NaN:
the bench's throttle law): with the position and velocity it is given, a class can fly a landing's
guidance itself (``scripts/controllers/pad_lander.py``). Its
measurement's ``theta_rad``, ``psi_rad`` and ``phi_rad`` are the angles the built-in PID sees (each
axis' reference plus that axis' part of the attitude's deviation from the reference attitude,
sensor model applied; at small angles the package's Euler angles) and ``omega_body_rad_s`` the body
rates (``-omega_y`` is the pitch rate ``q_rad_s``); ``quat_wxyz``, position and velocity are the
plant's.

Simulation time is the only clock the class should use. ``[controller] python_class`` names it as
``"package.module:Class"`` (importable) or ``"path/to/file.py:Class"`` (relative: to the scenario
file's folder, else the current one); ``scripts/controllers/``
holds worked examples (an LQR with integral action designed with python-control, and a PID
gain-scheduled on thrust).

**A state-space controller** (``type = "statespace"``) maps the pitch error ``e = r - theta`` (rad)
to ``u`` (rad): ``x' = A x + B e``, ``u = C x + D e``, or its transfer function ``num/den``. It is
flown as its exact discrete form at the control period (zero-order hold of its input, as the PID),
``x[k+1] = Ad x[k] + Bd e[k]``, ``u[k] = C x[k] + D e[k]``, from ``x = 0``; the same matrices give
the exact sampled-data linear model of the loop (:func:`mpbft_mj.linear.closed_loop`). On the
6-DOF vehicle the same law flies pitch and yaw (each its own state, on its own error: an
axisymmetric vehicle, as the built-in PID's yaw loop has the pitch gains), and the roll PID
(``roll_kp``, ``roll_ki``, ``roll_kd``) holds roll.
"""

from __future__ import annotations

import importlib
import importlib.util
import math
import sys
import time
from collections import deque
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ..config import ControllerConfig
from ..errors import ConfigError, SimulationDiverged
from .records import Command


class AttitudeReference(NamedTuple):
    """The 6-DOF vehicle's commanded attitude at a sample (what a Python controller's ``step`` is
    given as its reference): pitch (about -y), yaw (about x) and roll (about the long axis), rad."""

    theta_rad: float
    psi_rad: float
    phi_rad: float


class AttitudeCommand(NamedTuple):
    """A 6-DOF law's command at a sample: the pitch and yaw gimbal commands (rad, before the
    actuator model) and the roll torque (N m)."""

    u_pitch_rad: float
    u_yaw_rad: float
    roll_torque_n_m: float


def continuous_matrices(cfg: ControllerConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C, D)`` of a state-space controller as given (a transfer function converted to
    the controllable canonical form)."""
    if cfg.a:
        return (np.array(cfg.a, dtype=float), np.array(cfg.b, dtype=float), np.array(cfg.c, dtype=float),
                np.array(cfg.d, dtype=float))
    from scipy.signal import tf2ss

    a, b, c, d = tf2ss(np.array(cfg.num, dtype=float), np.array(cfg.den, dtype=float))
    return np.atleast_2d(a).astype(float), np.atleast_2d(b).astype(float), np.atleast_2d(c).astype(float), \
        np.atleast_2d(d).astype(float)


def discrete_matrices(cfg: ControllerConfig, period_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(Ad, Bd, C, D)`` flown at ``period_s``: the matrices themselves when ``discrete``, else the
    zero-order-hold equivalent (``Ad = e^(A T)``, ``Bd = int_0^T e^(A s) ds B``, from one matrix
    exponential). The flight and the linear model both use this function."""
    a, b, c, d = continuous_matrices(cfg)
    if cfg.discrete or a.size == 0:
        return a, b, c, d
    n = a.shape[0]
    big = np.zeros((n + 1, n + 1))
    big[:n, :n], big[:n, n:] = a, b
    from scipy.linalg import expm

    e = expm(big * period_s)
    return e[:n, :n], e[:n, n:], c, d


def describe(cfg: ControllerConfig) -> str:
    """One line naming the attitude law of ``cfg`` (never PID gains for another law)."""
    if cfg.type == "pid":
        text = f"PID Kp={cfg.kp:g} Ki={cfg.ki:g} Kd={cfg.kd:g} tau_f={cfg.derivative_filter_s:g} s, derivative on {cfg.derivative_on}"
        return text + (f", output limit {cfg.output_limit_rad:g} rad" if cfg.output_limit_rad is not None else "")
    if cfg.type == "statespace":
        n = len(cfg.a) if cfg.a else max(len(cfg.den) - 1, 0)
        given = "A, B, C, D" if cfg.a else f"num {list(cfg.num)} / den {list(cfg.den)}"
        form = "discrete at the control period" if cfg.discrete else "continuous, flown as its ZOH equivalent"
        return f"state-space controller ({n} states; {given}; {form}; input: pitch error)"
    if cfg.type == "external":
        delay = f", {cfg.sil_delay_frames} frames of injected delay" if cfg.sil_delay_frames else ""
        mode = "lockstep" if cfg.sil_mode == "lockstep" else f"real time x{cfg.sil_realtime_factor:g}"
        return f"external flight computer over UDP at {cfg.sil_address} ({mode}{delay})"
    return f"Python controller {cfg.python_class}"


class ExternalLaw:
    """The flight computer in another process (:mod:`mpbft_mj.gnc.sil`): each step sends the
    measurement and waits for the command, so simulated time waits for it (lockstep). For the
    6-DOF vehicle it sends the 6-DOF state layout and flies the reply's three axes; the session
    packet that answers its hello describes ``scenario``'s flight."""

    def __init__(self, scenario: Any, period_s: float) -> None:
        from .sil import LockstepLink, Session

        cfg = scenario.controller
        self.cfg = cfg
        self.period_s = period_s
        self.six_dof = six_dof = scenario.sim.dof == 6
        self.link = LockstepLink(cfg.sil_address or "", timeout_s=cfg.sil_timeout_s, six_dof=six_dof,
                                 session=Session.of(scenario))
        self.frame = 0
        self.thrust_n = math.nan
        self.last_round_trip_s = self.last_status = math.nan
        self.realtime = cfg.sil_mode == "realtime"
        self.reset()

    #: the command before any reply: no gimbal, no roll torque, the bench's thrust
    _NONE = (0.0, 0.0, 0.0, math.nan)

    def reset(self) -> None:
        self.frame = 0
        self._held = self._NONE
        self._t0_wall: float | None = None
        # the injected delay: the replies of the last d frames, oldest first (zeros before)
        self._late = deque([self._NONE] * self.cfg.sil_delay_frames)
        c = self.cfg
        self.injects_faults = bool(c.sil_loss or c.sil_duplicate or c.sil_jitter_frames)
        self._rng = np.random.default_rng(np.random.SeedSequence(c.sil_seed))
        self._pending: list[tuple] = []  # (arrival frame, frame, reply)
        self._applied: tuple = (-1, self._NONE)  # (frame, reply) of the command in force
        self.faults = {"lost": 0, "duplicated": 0, "reordered_dropped": 0}

    def _values(self, t_s: float, m: Any, reference: Any) -> dict[str, float]:
        pos, vel = m.position_m, m.velocity_m_s
        values = {"t_s": t_s, "theta_rad": m.theta_rad, "q_rad_s": m.q_rad_s,
                  "reference_rad": reference[0] if self.six_dof else reference,
                  "altitude_m": pos[2], "vz_m_s": vel[2], "height_feet_m": m.height_feet_m,
                  "mass_kg": m.mass_kg, "thrust_n": m.thrust_n}
        if self.six_dof:
            (qw, qx, qy, qz), (wx, wy, wz) = m.quat_wxyz, m.omega_body_rad_s
            values.update(psi_rad=m.psi_rad, phi_rad=m.phi_rad, psi_ref_rad=reference[1], phi_ref_rad=reference[2],
                          quat_w=qw, quat_x=qx, quat_y=qy, quat_z=qz, omega_x_rad_s=wx, omega_y_rad_s=wy,
                          omega_z_rad_s=wz, x_m=pos[0], y_m=pos[1], vx_m_s=vel[0], vy_m_s=vel[1])
        return values

    def step(self, t_s: float, m: Any) -> Command:
        """The :class:`~mpbft_mj.gnc.records.AttitudeLaw` step: the reply's command for this
        sample, its thrust (NaN: the bench's) and the link's round trip and status."""
        reference = (AttitudeReference(m.theta_ref_rad, m.psi_ref_rad, m.phi_ref_rad) if self.six_dof
                     else m.theta_ref_rad)
        out = self.exchange(t_s, m, reference)
        pitch, yaw, roll = out if self.six_dof else (out, 0.0, 0.0)
        return Command(u_rad=pitch, u_yaw_rad=yaw, roll_torque_n_m=roll, thrust_n=self.thrust_n,
                       link_round_trip_s=self.last_round_trip_s, link_status=self.last_status)

    def exchange(self, t_s: float, m: Any, reference: Any) -> Any:
        """One frame with the flight computer: the gimbal command ``u`` (rad) for the planar
        vehicle; an :class:`AttitudeCommand` for the 6-DOF one (``reference`` its
        :class:`AttitudeReference`). The reply's thrust (NaN: the bench's) is left in
        :attr:`thrust_n`."""
        values = self._values(t_s, m, reference)
        if self.realtime:
            if self.link.peer is None:
                self.link.connect()
            if self._t0_wall is None:
                self._t0_wall = time.monotonic() - t_s / self.cfg.sil_realtime_factor
            rtf, period = self.cfg.sil_realtime_factor, self.period_s
            got = self.link.exchange_paced(self.frame, values, self._t0_wall + t_s / rtf,
                                           self._t0_wall + (t_s + period) / rtf)
            if got is None:  # no reply in this period: the last command holds
                reply = self._held
                self.last_round_trip_s, self.last_status = math.nan, 2.0
            else:
                reply = tuple(got[:4])
                self.last_round_trip_s, self.last_status = got[4], 0.0
        elif self.injects_faults:
            return self._command(self._faulty_step(values))
        else:
            t0 = time.monotonic()
            reply = tuple(self.link.exchange(self.frame, values))
            self.last_round_trip_s, self.last_status = time.monotonic() - t0, 0.0
        self._held = reply
        self.frame += 1
        if self._late:
            self._late.append(reply)
            reply = self._late.popleft()
        return self._command(reply)

    def _command(self, reply: tuple) -> Any:
        self.thrust_n = reply[3]
        return AttitudeCommand(*reply[:3]) if self.six_dof else reply[0]

    def _faulty_step(self, values: dict[str, float]) -> tuple:
        """Lockstep with seeded faults: three draws per frame, always in the same order (loss,
        duplicate, jitter), so the same seed gives the same faults whatever happens."""
        c, k = self.cfg, self.frame
        lost = self._rng.random() < c.sil_loss
        twice = self._rng.random() < c.sil_duplicate
        jitter = int(self._rng.integers(0, c.sil_jitter_frames + 1))
        self.last_round_trip_s = math.nan
        if lost:
            self.faults["lost"] += 1
        else:
            t0 = time.monotonic()
            reply = tuple(self.link.exchange(k, values, copies=2 if twice else 1))
            self.last_round_trip_s = time.monotonic() - t0
            self.faults["duplicated"] += twice
            self._pending.append((k + c.sil_delay_frames + jitter, k, reply))
        # deliver what has arrived by now, in arrival order; a reply older than the command in
        # force came out of order and is dropped
        arrived = sorted((p for p in self._pending if p[0] <= k), key=lambda p: p[:2])
        self._pending = [p for p in self._pending if p[0] > k]
        fresh = False
        for _, frame, reply in arrived:
            if frame > self._applied[0]:
                self._applied, fresh = (frame, reply), True
            else:
                self.faults["reordered_dropped"] += 1
        self.last_status = 0.0 if fresh else 2.0
        self.frame += 1
        return self._applied[1]

    def close(self, *, complete: bool = True) -> None:
        self.link.close(self.frame, complete=complete)

    def describe(self) -> str:
        return describe(self.cfg)


def roll_config(ctrl: ControllerConfig, torque_limit_n_m: float | None = None) -> ControllerConfig:
    """The 6-DOF roll loop's PID as a configuration of its own: ``roll_kp``, ``roll_ki``,
    ``roll_kd`` (N m per rad) with the pitch loop's derivative filter and mode, its output clamped at
    ``torque_limit_n_m`` (the roll actuator's limit; None: unclamped, as the linear model has it).
    Whatever law flies pitch and yaw (the roll PID holds roll under a state-space law too)."""
    return ControllerConfig(kp=ctrl.roll_kp, ki=ctrl.roll_ki, kd=ctrl.roll_kd,
                            derivative_filter_s=ctrl.derivative_filter_s, derivative_on=ctrl.derivative_on,
                            output_limit_rad=torque_limit_n_m)


def _load_class(spec: str, base_dir: Path | None) -> type:
    where, _, name = spec.rpartition(":")
    if not where or not name.isidentifier():
        raise ConfigError(f"controller.python_class = {spec!r}: expected \"module:Class\" or \"path/to/file.py:Class\"")
    if where.endswith(".py"):
        path = Path(where)
        candidates = [path] if path.is_absolute() else [p for p in ((base_dir / path) if base_dir else None, Path.cwd() / path) if p]
        found = next((p for p in candidates if p.is_file()), None)
        if found is None:
            raise ConfigError(f"controller.python_class = {spec!r}: no file {where!r} (looked in "
                              + ", then ".join(repr(str(p.parent.resolve())) for p in candidates) + ")")
        mod_name = f"mpbft_user_controller_{abs(hash(str(found.resolve())))}"
        module = sys.modules.get(mod_name)
        if module is None:
            loader = importlib.util.spec_from_file_location(mod_name, found)
            module = importlib.util.module_from_spec(loader)  # type: ignore[arg-type]
            sys.modules[mod_name] = module
            try:
                loader.loader.exec_module(module)  # type: ignore[union-attr]
            except Exception as exc:  # noqa: BLE001 - the user's file: report, do not crash
                del sys.modules[mod_name]
                raise ConfigError(f"controller.python_class = {spec!r}: importing {str(found)!r} failed: "
                                  f"{type(exc).__name__}: {exc}") from None
    else:
        try:
            module = importlib.import_module(where)
        except Exception as exc:  # noqa: BLE001
            raise ConfigError(f"controller.python_class = {spec!r}: cannot import {where!r}: {type(exc).__name__}: {exc}") from None
    cls = getattr(module, name, None)
    if not isinstance(cls, type):
        raise ConfigError(f"controller.python_class = {spec!r}: {where!r} has no class {name!r}")
    missing = [m for m in ("reset", "step") if not callable(getattr(cls, m, None))]
    if missing:
        raise ConfigError(f"controller.python_class = {spec!r}: the class has no {' or '.join(missing)} method "
                          "(a controller needs reset() and step(t_s, measurement, reference_rad) -> u_rad)")
    return cls


def python_law(cfg: ControllerConfig) -> Any:
    """An instance of the user's class with the ``params`` table; one per vehicle."""
    cls = _load_class(cfg.python_class or "", None)
    try:
        return cls(**dict(cfg.params))
    except Exception as exc:  # noqa: BLE001
        raise ConfigError(f"controller.python_class = {cfg.python_class!r}: {cls.__name__}(**params) failed: "
                          f"{type(exc).__name__}: {exc}") from None


class PythonLaw:
    """A user's Python class as an :class:`~mpbft_mj.gnc.records.AttitudeLaw`: its documented
    ``step(t_s, measurement, reference)`` called with the pitch reference (planar) or the
    :class:`AttitudeReference` (6-DOF), its command checked (:func:`python_command`,
    :func:`python_command3`); the thrust is the bench's unless a 6-DOF class returns its own."""

    def __init__(self, cfg: ControllerConfig, six_dof: bool) -> None:
        self.user = python_law(cfg)
        self.six_dof = six_dof

    def reset(self) -> None:
        self.user.reset()

    def step(self, t_s: float, m: Any) -> Command:
        if self.six_dof:
            ref = AttitudeReference(m.theta_ref_rad, m.psi_ref_rad, m.phi_ref_rad)
            (pitch, yaw, roll), thrust = python_command3(self.user, t_s, m, ref)
            return Command(u_rad=pitch, u_yaw_rad=yaw, roll_torque_n_m=roll, thrust_n=thrust)
        return Command(u_rad=python_command(self.user, t_s, m, m.theta_ref_rad), thrust_n=math.nan)

    def describe(self) -> str | None:
        """The class's own one line (its ``describe()``), or None."""
        own = getattr(self.user, "describe", None)
        return own() if callable(own) else None


def python_command(law: Any, t_s: float, measurement: Any, reference_rad: float) -> float:
    """The user's command, checked: a finite number (anything else stops the flight with a reason)."""
    u = law.step(t_s, measurement, reference_rad)
    try:
        value = float(u)
    except (TypeError, ValueError):
        raise SimulationDiverged(f"the Python controller returned {u!r} at t={t_s:.4f} s: expected the gimbal "
                                 "command in rad (a number)") from None
    if not math.isfinite(value):
        raise SimulationDiverged(f"the Python controller returned {value!r} at t={t_s:.4f} s: not a finite number")
    return value


_COMMAND_KEYS = AttitudeCommand._fields


def python_command3(law: Any, t_s: float, measurement: Any,
                    reference: AttitudeReference) -> tuple[AttitudeCommand, float]:
    """The 6-DOF user's commands, checked: ``(u_pitch_rad, u_yaw_rad, roll_torque_n_m)`` as a
    sequence or a mapping of finite numbers, optionally with a fourth, the thrust (``thrust_n``,
    N; NaN or absent: the bench's throttle law; within the engine's range), so that a class can fly
    a landing's guidance too (anything else stops the flight with a reason). Returns the three
    commands and the thrust."""
    out = law.step(t_s, measurement, reference)
    expected = ("expected (u_pitch_rad, u_yaw_rad, roll_torque_n_m[, thrust_n]) for the 6-DOF vehicle: a sequence "
                "of three or four numbers, a mapping with those keys, or mpbft_mj.gnc.controllers.AttitudeCommand")
    thrust = math.nan
    try:
        if isinstance(out, dict):
            missing = [k for k in _COMMAND_KEYS if k not in out]
            if missing:
                raise SimulationDiverged(f"the Python controller returned a mapping without {', '.join(missing)} at "
                                         f"t={t_s:.4f} s: {expected}")
            values = tuple(float(out[k]) for k in _COMMAND_KEYS)
            thrust = float(out.get("thrust_n", math.nan))
        elif isinstance(out, (str, bytes)):
            raise TypeError(out)
        else:
            values = tuple(float(v) for v in out)
            if len(values) == 4:
                values, thrust = values[:3], values[3]
    except (TypeError, ValueError):
        raise SimulationDiverged(f"the Python controller returned {out!r} at t={t_s:.4f} s: {expected}") from None
    if thrust == math.inf or thrust == -math.inf:
        raise SimulationDiverged(f"the Python controller returned thrust_n = {thrust!r} at t={t_s:.4f} s: not a finite "
                                 "number (NaN leaves the thrust to the bench's throttle law)")
    if len(values) != 3:
        raise SimulationDiverged(f"the Python controller returned {len(values)} values at t={t_s:.4f} s: {expected}")
    bad = [k for k, v in zip(_COMMAND_KEYS, values, strict=True) if not math.isfinite(v)]
    if bad:
        raise SimulationDiverged(f"the Python controller returned {bad[0]} = {values[_COMMAND_KEYS.index(bad[0])]!r} at "
                                 f"t={t_s:.4f} s: not a finite number")
    return AttitudeCommand(*values), thrust
