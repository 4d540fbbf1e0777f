"""A three-axis quaternion-feedback PD (the eigenaxis law of Wie, *Space Vehicle Dynamics and
Control*, 7.3), flown through ``[controller] type = "python"`` on the 6-DOF vehicle.

Each sample it builds the reference attitude quaternion from the commanded pitch, yaw and roll
(the package's order: pitch about -y, then yaw about the pitched x, then roll about the long axis
z), takes the error quaternion ``q_e = q_ref^-1 q`` the shorter way round, and commands each axis
from its part of the error's rotation vector and the body rate about that axis:

    u_pitch = -(kp e_pitch + kd q),   u_yaw = -(kp e_yaw + kd r_x),   tau_roll = -(kp_roll e_roll + kd_roll p_z)

with ``e_pitch = -2 e_y``, ``e_yaw = 2 e_x``, ``e_roll = 2 e_z`` (small angles; the exact rotation
vector beyond). The rate term acts on the measured body rate, not on the error: no derivative
kick on a step and no filter. It uses the plant's quaternion (``measurement.quat_wxyz``) and the
body rates as the sensor model delivers them. Pitch and yaw share the gains (an axisymmetric
vehicle). There is no integral action, so a steady moment (a CoM offset, wind) leaves an error:
the flight shows it.

On the planar vehicle (a float reference) the same law flies pitch alone from ``theta_rad`` and
``q_rad_s``, so the two vehicles can be compared with the same controller.

Fly it: ``mpbft flight-test --config scripts/controllers/quaternion_pd.toml``.
"""

from __future__ import annotations

import math


def _qmul(p, q):
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return (pw * qw - px * qx - py * qy - pz * qz, pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx, pw * qz + px * qy - py * qx + pz * qw)


def reference_quaternion(theta_rad: float, psi_rad: float, phi_rad: float) -> tuple:
    """Pitch ``theta`` about -y, then yaw ``psi`` about x, then roll ``phi`` about z (w first)."""
    qp = (math.cos(theta_rad / 2), 0.0, -math.sin(theta_rad / 2), 0.0)
    qy = (math.cos(psi_rad / 2), math.sin(psi_rad / 2), 0.0, 0.0)
    qr = (math.cos(phi_rad / 2), 0.0, 0.0, math.sin(phi_rad / 2))
    return _qmul(_qmul(qp, qy), qr)


class QuaternionPD:
    def __init__(self, kp: float = 12.5, kd: float = 5.2, roll_kp: float = 8000.0, roll_kd: float = 6000.0) -> None:
        self.kp, self.kd, self.roll_kp, self.roll_kd = kp, kd, roll_kp, roll_kd
        #: the last error's rotation vector on the package's axes (pitch, yaw, roll), rad
        self.error_rad = (0.0, 0.0, 0.0)

    def reset(self) -> None:
        self.error_rad = (0.0, 0.0, 0.0)

    def step(self, t_s: float, m, reference):
        if not isinstance(reference, tuple):  # the planar vehicle: pitch alone
            return -(self.kp * (m.theta_rad - reference) + self.kd * m.q_rad_s)
        rw, rx, ry, rz = reference_quaternion(*reference)
        w, x, y, z = _qmul((rw, -rx, -ry, -rz), m.quat_wxyz)
        if w < 0.0:  # the shorter way round
            w, x, y, z = -w, -x, -y, -z
        n = math.sqrt(x * x + y * y + z * z)
        k = 2.0 * math.atan2(n, w) / n if n > 0.0 else 2.0  # the rotation vector's length over |q_e's vector|
        e_pitch, e_yaw, e_roll = -k * y, k * x, k * z
        self.error_rad = (e_pitch, e_yaw, e_roll)
        wx, wy, wz = m.omega_body_rad_s
        return (-(self.kp * e_pitch + self.kd * -wy), -(self.kp * e_yaw + self.kd * wx),
                -(self.roll_kp * e_roll + self.roll_kd * wz))

    def describe(self) -> str:
        return (f"quaternion-feedback PD: Kp {self.kp:g}, Kd {self.kd:g} (pitch, yaw; rad per rad), "
                f"roll Kp {self.roll_kp:g}, Kd {self.roll_kd:g} (N m per rad); rate feedback, no integral")
