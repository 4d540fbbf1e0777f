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

Simulation time is the only clock the class should use. ``[controller] python_class`` names it as
``"package.module:Class"`` (importable) or ``"path/to/file.py:Class"`` (relative: to the scenario
file's folder, else the current one); ``scripts/controllers/``
holds worked examples (an LQR with integral action designed with python-control, and a PID
gain-scheduled on thrust).

**A state-space controller** (``type = "statespace"``) maps the pitch error ``e = r - theta`` (rad)
to ``u`` (rad): ``x' = A x + B e``, ``u = C x + D e``, or its transfer function ``num/den``. It is
flown as its exact discrete form at the control period (zero-order hold of its input, as the PID),
``x[k+1] = Ad x[k] + Bd e[k]``, ``u[k] = C x[k] + D e[k]``, from ``x = 0``; the same matrices give
the exact sampled-data linear model of the loop (:func:`mpbft_mj.linear.closed_loop`).
"""

from __future__ import annotations

import importlib
import importlib.util
import math
import sys
import time
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
from scipy.linalg import expm

from .errors import ConfigError, SimulationDiverged
from .params import ControllerConfig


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
    """The flight computer in another process (:mod:`mpbft_mj.sil`): each step sends the
    measurement and waits for the command, so simulated time waits for it (lockstep)."""

    def __init__(self, cfg: ControllerConfig, period_s: float) -> None:
        from .sil import LockstepLink

        self.cfg = cfg
        self.period_s = period_s
        self.link = LockstepLink(cfg.sil_address or "", timeout_s=cfg.sil_timeout_s)
        self.frame = 0
        self.thrust_n = math.nan
        self.last_round_trip_s = self.last_status = math.nan
        self.realtime = cfg.sil_mode == "realtime"
        self.reset()

    def reset(self) -> None:
        self.frame = 0
        self._u_held, self._thrust_held = 0.0, math.nan
        self._t0_wall: float | None = None
        # the injected delay: the replies of the last d frames, oldest first (zeros before)
        self._late = deque([(0.0, math.nan)] * self.cfg.sil_delay_frames)
        c = self.cfg
        self.injects_faults = bool(c.sil_loss or c.sil_duplicate or c.sil_jitter_frames)
        self._rng = np.random.default_rng(np.random.SeedSequence(c.sil_seed))
        self._pending: list[tuple[int, int, float, float]] = []  # (arrival frame, frame, u, thrust)
        self._applied = (-1, 0.0, math.nan)  # (frame, u, thrust) of the command in force
        self.faults = {"lost": 0, "duplicated": 0, "reordered_dropped": 0}

    def step(self, t_s: float, m: Any, reference_rad: float) -> float:
        values = {"t_s": t_s, "theta_rad": m.theta_rad, "q_rad_s": m.q_rad_s, "reference_rad": reference_rad,
                  "altitude_m": m.position_m[2], "vz_m_s": m.velocity_m_s[2], "height_feet_m": m.height_feet_m,
                  "mass_kg": m.mass_kg, "thrust_n": m.thrust_n}
        if self.realtime:
            if self.link.peer is None:
                self.link.connect()
            if self._t0_wall is None:
                self._t0_wall = time.monotonic() - t_s / self.cfg.sil_realtime_factor
            rtf, period = self.cfg.sil_realtime_factor, self.period_s
            got = self.link.exchange_paced(self.frame, values, self._t0_wall + t_s / rtf,
                                           self._t0_wall + (t_s + period) / rtf)
            if got is None:  # no reply in this period: the last command holds
                u, thrust = self._u_held, self._thrust_held
                self.last_round_trip_s, self.last_status = math.nan, 2.0
            else:
                u, thrust, rtt = got
                self.last_round_trip_s, self.last_status = rtt, 0.0
        elif self.injects_faults:
            return self._faulty_step(values)
        else:
            t0 = time.monotonic()
            u, thrust = self.link.exchange(self.frame, values)
            self.last_round_trip_s, self.last_status = time.monotonic() - t0, 0.0
        self._u_held, self._thrust_held = u, thrust
        self.frame += 1
        if self._late:
            self._late.append((u, thrust))
            u, thrust = self._late.popleft()
        self.thrust_n = thrust
        return u

    def _faulty_step(self, values: dict[str, float]) -> float:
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
            u, thrust = self.link.exchange(k, values, copies=2 if twice else 1)
            self.last_round_trip_s = time.monotonic() - t0
            self.faults["duplicated"] += twice
            self._pending.append((k + c.sil_delay_frames + jitter, k, u, thrust))
        # deliver what has arrived by now, in arrival order; a reply older than the command in
        # force came out of order and is dropped
        arrived = sorted(p for p in self._pending if p[0] <= k)
        self._pending = [p for p in self._pending if p[0] > k]
        fresh = False
        for _, frame, u, thrust in arrived:
            if frame > self._applied[0]:
                self._applied, fresh = (frame, u, thrust), True
            else:
                self.faults["reordered_dropped"] += 1
        self.last_status = 0.0 if fresh else 2.0
        self.frame += 1
        _, u, thrust = self._applied
        self.thrust_n = thrust
        return u

    def close(self) -> None:
        self.link.close(self.frame)

    def describe(self) -> str:
        return describe(self.cfg)


class StateSpaceLaw:
    """One vehicle's state-space controller, stepped once per control period."""

    def __init__(self, cfg: ControllerConfig, period_s: float) -> None:
        self.cfg = cfg
        ad, bd, c, d = discrete_matrices(cfg, period_s)
        self._ad, self._bd, self._c, self._d = ad, bd[:, 0] if bd.size else bd.reshape(0), \
            c[0] if c.size else c.reshape(0), float(d[0, 0])
        self.reset()

    def reset(self) -> None:
        self.x = np.zeros(self._ad.shape[0])

    def step(self, error_rad: float) -> float:
        u = float(self._c @ self.x) + self._d * error_rad if self.x.size else self._d * error_rad
        if self.x.size:
            self.x = self._ad @ self.x + self._bd * error_rad
        return u

    def describe(self) -> str:
        return describe(self.cfg)


def _load_class(spec: str, base_dir: Path | None) -> type:
    where, _, name = spec.rpartition(":")
    if not where or not name.isidentifier():
        raise ConfigError(f"controller.python_class = {spec!r}: expected \"module:Class\" or \"path/to/file.py:Class\"")
    if where.endswith(".py"):
        path = Path(where)
        candidates = [path] if path.is_absolute() else [p for p in ((base_dir / path) if base_dir else None, Path.cwd() / path) if p]
        found = next((p for p in candidates if p.is_file()), None)
        if found is None:
            raise ConfigError(f"controller.python_class = {spec!r}: no file {where!r} "
                              f"(looked in {', '.join(str(p.parent) for p in candidates)})")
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
