"""The attitude laws decided in Python once per control period: a user's controller class and an
external flight computer over UDP (software in the loop). No MuJoCo here.

The engine stops the compiled physics at each sample of such a vehicle, the plant fills its
measurement and what its software sees (:data:`mpbft_mj.gnc.computer.MEAS` and ``SEEN``), and
:meth:`ProvidedLaws.decide` gives the law a :class:`~mpbft_mj.gnc.Measurement` and writes its
command into the vehicle's :data:`~mpbft_mj.gnc.computer.PROVIDED` row, which the compiled
flight computer then flies through the same actuator and throttle as the built-in laws.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

from ..controllers import (AttitudeReference, ExternalLaw, describe as describe_law, python_command, python_command3,
                           python_law)
from ..errors import ConfigError
from . import computer as gc
from .records import Measurement


class ProvidedLaws:
    """The vehicles of a batch whose attitude law runs in Python, and those laws (one object each)."""

    def __init__(self, scenarios: Sequence) -> None:
        self.scenarios = list(scenarios)
        self.laws: list[tuple[int, str, Any]] = []
        n = len(self.scenarios)
        for i, s in enumerate(self.scenarios):
            if s.controller.type == "python":
                self.laws.append((i, "python", python_law(s.controller)))
            elif s.controller.type == "external":
                if n > 1:
                    raise ConfigError("controller.type = 'external' flies one vehicle at a time (one flight computer "
                                      "per link); campaigns with an external flight computer are not supported yet")
                self.laws.append((i, "external", ExternalLaw(s, s.sim.control_period_s)))
        #: the external flight computer, when one flies (it flies alone)
        self.external = next((law for _, kind, law in self.laws if kind == "external"), None)
        self.six = bool(self.scenarios) and self.scenarios[0].sim.dof == 6

    def __bool__(self) -> bool:
        return bool(self.laws)

    def reset(self) -> None:
        for _, _, law in self.laws:
            law.reset()

    def decide(self, arrays: dict, k: int, flying: Any) -> None:
        """Sample ``k``'s command of every vehicle flying (``flying[i]``) whose law is Python's,
        into its ``prov`` row (``arrays``: the computer's arrays by name)."""
        meas, seen, prov = arrays["meas"], arrays["seen"], arrays["prov"]
        for i, kind, law in self.laws:
            if not flying[i]:
                continue
            m, s = meas[i], seen[i]
            t = float(m[gc.MEAS.t_s])
            mm = _measurement(m, s, self.six)
            row = prov[i]
            if self.six:
                ref = AttitudeReference(float(s[gc.SEEN.ref_pitch_rad]), float(s[gc.SEEN.ref_yaw_rad]),
                                        float(s[gc.SEEN.ref_roll_rad]))
                cmd = tuple(law.step(t, mm, ref)) if kind == "external" else tuple(python_command3(law, t, mm, ref))
            else:
                ref = float(s[gc.SEEN.ref_pitch_rad])
                u = law.step(t, mm, ref) if kind == "external" else python_command(law, t, mm, ref)
                cmd = (u, 0.0, 0.0)
            row[gc.PROVIDED.k] = k
            row[gc.PROVIDED.u_pitch_rad], row[gc.PROVIDED.u_yaw_rad], row[gc.PROVIDED.roll_torque_n_m] = cmd
            if kind == "external":
                row[gc.PROVIDED.thrust_n] = law.thrust_n
                row[gc.PROVIDED.link_round_trip_s] = law.last_round_trip_s
                row[gc.PROVIDED.link_status] = law.last_status
            else:
                row[gc.PROVIDED.thrust_n] = row[gc.PROVIDED.link_round_trip_s] = math.nan
                row[gc.PROVIDED.link_status] = math.nan

    def close(self, *, complete: bool = True) -> None:
        """End the flight for the laws that hold a resource (an external flight computer's link);
        ``complete``: the flight ran to its planned end."""
        if self.external is not None:
            self.external.close(complete=complete)

    def link_stats(self) -> dict | None:
        """What happened on an external flight computer's link (None without one)."""
        if self.external is None:
            return None
        out = self.external.link.stats.as_dict()
        if self.external.injects_faults:
            out["injected_faults"] = dict(self.external.faults)
        return out

    def describe(self, i: int) -> str:
        """One line naming vehicle ``i``'s attitude law (a user's class's own ``describe()`` too)."""
        s = self.scenarios[i]
        c = s.controller
        if self.six and c.type in ("pid", "statespace"):  # the law on pitch and yaw, and the roll PID
            roll = f"roll: PID Kp={c.roll_kp:g} Ki={c.roll_ki:g} Kd={c.roll_kd:g} N m per rad"
            return f"{describe_law(c)}, on pitch and on yaw; {roll}"
        for j, kind, law in self.laws:
            if j == i and kind == "python":
                own = getattr(law, "describe", None)
                return f"{describe_law(c)}: {own()}" if callable(own) else describe_law(c)
        return describe_law(c)

    def events(self, i: int) -> dict:
        """What vehicle ``i``'s trace says of its law: its description where a report needs more than
        the scenario's fields (a user's class, the 6-DOF loops)."""
        if self.six or any(j == i and kind == "python" for j, kind, _ in self.laws):
            return {"controller": self.describe(i)}
        return {}


def _measurement(m, s, six: bool) -> Measurement:
    """The :class:`Measurement` a Python law is given: the plant's state, with the angles and rates
    the software sees (the sensor model's; 6-DOF: each axis' reference plus its deviation)."""
    f = float
    M, S = gc.MEAS, gc.SEEN
    out = Measurement(
        t_s=f(m[M.t_s]), theta_rad=f(s[S.theta_rad]), q_rad_s=f(s[S.q_rad_s]),
        quat_wxyz=(f(m[M.qw]), f(m[M.qx]), f(m[M.qy]), f(m[M.qz])),
        omega_body_rad_s=(f(m[M.wx_rad_s]), f(m[M.wy_rad_s]), f(m[M.wz_rad_s])),
        position_m=(f(m[M.x_m]), f(m[M.y_m]), f(m[M.z_m])),
        velocity_m_s=(f(m[M.vx_m_s]), f(m[M.vy_m_s]), f(m[M.vz_m_s])),
        height_feet_m=f(m[M.height_feet_m]), mass_kg=f(m[M.mass_kg]), engine_available=bool(m[M.available]),
        thrust_n=f(m[M.thrust_n]))
    if six:
        out.psi_rad, out.phi_rad = f(s[S.psi_rad]), f(s[S.phi_rad])
        out.omega_body_rad_s = (f(s[S.wx_rad_s]), -f(s[S.q_rad_s]), f(s[S.wz_rad_s]))
    return out
