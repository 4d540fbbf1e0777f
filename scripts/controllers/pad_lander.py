"""A landing guidance of your own, in Python: the role the built-in ``[guidance]`` plays
(``mpbft_mj/gnc/guidance.py``), taken by a controller class through ``[controller] type =
"python"`` on the 6-DOF vehicle. A starting point to copy and change, simpler than the built-in:

* **position loop**, each horizontal axis, from the measurement's true position and velocity
  relative to the pad (``pad_x_m``, ``pad_y_m``: give them as params when the pad is moved):
  ``v_cmd = -k_p p`` (limited to ``v_max``), ``a_cmd = k_v (v_cmd - v) + k_i \\int (v_cmd - v)``,
  limited to ``g tan(tilt_limit)``;
* **tilt**: ``a = (T / m) tilt`` (no aerodynamics: fine low and slow, wrong above about 40 m/s,
  where the normal force outweighs the thrust; the built-in law accounts for it), as the pitch and
  yaw references ``theta = atan2(-a_x, g)``, ``psi = asin(-a_y / |(a_x, a_y, g)|)``;
* **attitude**: the quaternion-feedback PD of ``quaternion_pd.py`` on those references;
* **thrust** (the fourth value returned): ``T = m (g + k (v_ref - v_z)) / cos(tilt)`` with
  ``v_ref = -(v_touchdown + h / tau)``, capped at ``v_max_descent``, within the engine's range
  (the bench clamps it).

Fly it: ``mpbft flight-test --config scripts/controllers/pad_lander.toml``.
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path


def _sibling(name: str):
    """A module of this folder, by its path (a class file is imported by path, not as a package)."""
    spec = importlib.util.spec_from_file_location(f"mpbft_user_{name}", Path(__file__).with_name(f"{name}.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


QuaternionPD = _sibling("quaternion_pd").QuaternionPD


class PadLander:
    def __init__(self, pad_x_m: float = 0.0, pad_y_m: float = 0.0, kp: float = 0.35, kv: float = 1.2,
                 ki: float = 0.12, v_max_m_s: float = 10.0, tilt_limit_deg: float = 15.0, gravity_m_s2: float = 9.81,
                 speed_gain_1_s: float = 1.2, touchdown_m_s: float = 1.0, descent_tc_s: float = 7.0,
                 max_descent_m_s: float = 60.0) -> None:
        self.pad = (pad_x_m, pad_y_m)
        self.kp, self.kv, self.ki, self.v_max = kp, kv, ki, v_max_m_s
        self.a_max = gravity_m_s2 * math.tan(math.radians(tilt_limit_deg))
        self.g = gravity_m_s2
        self.vertical = (speed_gain_1_s, touchdown_m_s, descent_tc_s, max_descent_m_s)
        self.attitude = QuaternionPD()
        self.reset()

    def reset(self) -> None:
        self.attitude.reset()
        self.integral = [0.0, 0.0]
        self.t_prev = None

    def _acceleration(self, t_s: float, m) -> tuple[float, float]:
        (x, y, _), (vx, vy, _) = m.position_m, m.velocity_m_s
        vc = [-self.kp * (x - self.pad[0]), -self.kp * (y - self.pad[1])]
        n = math.hypot(*vc)
        if n > self.v_max:
            vc = [c * self.v_max / n for c in vc]
        err = [vc[0] - vx, vc[1] - vy]
        dt = 0.0 if self.t_prev is None else t_s - self.t_prev
        self.t_prev = t_s
        a = [self.kv * e + self.ki * i for e, i in zip(err, self.integral)]
        norm = math.hypot(*a)
        if norm > self.a_max:  # at the limit, and no integration that would push it further
            a = [c * self.a_max / norm for c in a]
        else:
            self.integral = [i + dt * e for i, e in zip(self.integral, err)]
        return a[0], a[1]

    def step(self, t_s: float, m, reference):
        ax, ay = self._acceleration(t_s, m)
        theta = math.atan2(-ax, self.g)
        psi = math.asin(-ay / math.sqrt(ax * ax + ay * ay + self.g * self.g))
        pitch, yaw, roll = self.attitude.step(t_s, m, (theta, psi, 0.0))
        k, v_td, tau, v_cap = self.vertical
        v_ref = -min(v_cap, v_td + max(m.height_feet_m, 0.0) / tau)
        w, qx, qy, _ = m.quat_wxyz
        cos_tilt = max(1.0 - 2.0 * (qx * qx + qy * qy), 0.5)
        thrust = m.mass_kg * (self.g + k * (v_ref - m.velocity_m_s[2])) / cos_tilt
        return pitch, yaw, roll, thrust

    def describe(self) -> str:
        return (f"pad lander (Python): position loop k_p {self.kp:g}, k_v {self.kv:g}, k_i {self.ki:g}, tilt limit "
                f"{math.degrees(math.atan(self.a_max / self.g)):.3g} deg; attitude: {self.attitude.describe()}")
