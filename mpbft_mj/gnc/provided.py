"""The attitude laws decided in Python once per control period: a user's controller class and an
external flight computer over UDP (software in the loop). No MuJoCo here.

The engine stops the compiled physics at each sample of such a vehicle, the plant fills its
measurement and what its software sees (:data:`mpbft_mj.gnc.computer.MEAS` and ``SEEN``), and
:meth:`ProvidedLaws.decide` gives the law a :class:`~mpbft_mj.gnc.Measurement` and writes its
command into the vehicle's :data:`~mpbft_mj.gnc.computer.PROVIDED` row, which the compiled
flight computer then flies through the same actuator and throttle as the built-in laws.
"""

from __future__ import annotations

from typing import Any, Sequence

from ..errors import ConfigError
from . import computer as gc
from .controllers import ExternalLaw, PythonLaw
from .controllers import describe as describe_law
from .records import AttitudeLaw, Measurement


class ProvidedLaws:
    """The vehicles of a batch whose attitude law runs in Python, and those laws: one
    :class:`~mpbft_mj.gnc.records.AttitudeLaw` each (a user's class through
    :class:`~mpbft_mj.gnc.controllers.PythonLaw`, an external flight computer)."""

    def __init__(self, scenarios: Sequence) -> None:
        self.scenarios = list(scenarios)
        self.six = bool(self.scenarios) and self.scenarios[0].sim.dof == 6
        self.laws: list[tuple[int, AttitudeLaw]] = []
        n = len(self.scenarios)
        for i, s in enumerate(self.scenarios):
            if s.controller.type == "python":
                self.laws.append((i, PythonLaw(s.controller, self.six)))
            elif s.controller.type == "external":
                if n > 1:
                    raise ConfigError("controller.type = 'external' flies one vehicle at a time (one flight computer "
                                      "per link); campaigns with an external flight computer are not supported yet")
                self.laws.append((i, ExternalLaw(s, s.sim.control_period_s)))
        #: the external flight computer, when one flies (it flies alone)
        self.external = next((law for _, law in self.laws if isinstance(law, ExternalLaw)), None)

    def __bool__(self) -> bool:
        return bool(self.laws)

    def reset(self) -> None:
        for _, law in self.laws:
            law.reset()

    def decide(self, arrays: dict, k: int, flying: Any) -> None:
        """Sample ``k``'s command of every vehicle flying (``flying[i]``) whose law is Python's,
        into its ``prov`` row (``arrays``: the computer's arrays by name)."""
        meas, seen, prov = arrays["meas"], arrays["seen"], arrays["prov"]
        for i, law in self.laws:
            if not flying[i]:
                continue
            m, s = meas[i].tolist(), seen[i].tolist()  # Python floats: a row read once
            cmd = law.step(m[_M_T], _measurement(m, s, self.six))
            row = prov[i]
            row[_P_K] = k
            row[_P_PITCH], row[_P_YAW], row[_P_ROLL] = cmd.u_rad, cmd.u_yaw_rad, cmd.roll_torque_n_m
            row[_P_THRUST], row[_P_RT], row[_P_STATUS] = cmd.thrust_n, cmd.link_round_trip_s, cmd.link_status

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
        own = next((law.describe() for j, law in self.laws if j == i and isinstance(law, PythonLaw)), None)
        return f"{describe_law(c)}: {own}" if own else describe_law(c)

    def events(self, i: int) -> dict:
        """What vehicle ``i``'s trace says of its law: its description where a report needs more than
        the scenario's fields (a user's class, the 6-DOF loops)."""
        if self.six or any(j == i and isinstance(law, PythonLaw) for j, law in self.laws):
            return {"controller": self.describe(i)}
        return {}


_M, _S, _P = gc.MEAS, gc.SEEN, gc.PROVIDED
_M_T = int(_M.t_s)
_S_REF_PITCH, _S_REF_YAW, _S_REF_ROLL = int(_S.ref_pitch_rad), int(_S.ref_yaw_rad), int(_S.ref_roll_rad)
#: the columns of a provided command (an IntEnum member costs an index lookup)
_P_K, _P_PITCH, _P_YAW, _P_ROLL = int(_P.k), int(_P.u_pitch_rad), int(_P.u_yaw_rad), int(_P.roll_torque_n_m)
_P_THRUST, _P_RT, _P_STATUS = int(_P.thrust_n), int(_P.link_round_trip_s), int(_P.link_status)
_M_QUAT = [int(c) for c in (_M.qw, _M.qx, _M.qy, _M.qz)]
_M_OMEGA = [int(c) for c in (_M.wx_rad_s, _M.wy_rad_s, _M.wz_rad_s)]
_M_POS = [int(c) for c in (_M.x_m, _M.y_m, _M.z_m)]
_M_VEL = [int(c) for c in (_M.vx_m_s, _M.vy_m_s, _M.vz_m_s)]
_M_HEIGHT, _M_MASS, _M_AVAILABLE, _M_THRUST = int(_M.height_feet_m), int(_M.mass_kg), int(_M.available), int(_M.thrust_n)
_S_THETA, _S_Q, _S_PSI, _S_PHI = int(_S.theta_rad), int(_S.q_rad_s), int(_S.psi_rad), int(_S.phi_rad)
_S_WX, _S_WZ = int(_S.wx_rad_s), int(_S.wz_rad_s)


def _measurement(m: list, s: list, six: bool) -> Measurement:
    """The :class:`Measurement` a Python law is given (``m``, ``s``: the vehicle's ``meas`` and
    ``seen`` rows as lists): the plant's state, with the angles and rates the software sees (the
    sensor model's; 6-DOF: each axis' reference plus its deviation)."""
    out = Measurement(
        t_s=m[_M_T], theta_rad=s[_S_THETA], q_rad_s=s[_S_Q],
        quat_wxyz=tuple([m[c] for c in _M_QUAT]), omega_body_rad_s=tuple([m[c] for c in _M_OMEGA]),
        position_m=tuple([m[c] for c in _M_POS]), velocity_m_s=tuple([m[c] for c in _M_VEL]),
        height_feet_m=m[_M_HEIGHT], mass_kg=m[_M_MASS], engine_available=bool(m[_M_AVAILABLE]),
        thrust_n=m[_M_THRUST], theta_ref_rad=s[_S_REF_PITCH])
    if six:
        out.psi_ref_rad, out.phi_ref_rad = s[_S_REF_YAW], s[_S_REF_ROLL]
        out.psi_rad, out.phi_rad = s[_S_PSI], s[_S_PHI]
        out.omega_body_rad_s = (s[_S_WX], -s[_S_Q], s[_S_WZ])
    return out
