"""The closed loop's characteristic polynomial (plant, PID with its derivative filter) and the
Routh-Hurwitz table of any polynomial: stability read from the coefficients (numpy only).
"""

from __future__ import annotations

from dataclasses import dataclass
import numpy as np
from ..config import ControllerConfig, Vehicle


def characteristic_polynomial(vehicle: Vehicle, ctrl: ControllerConfig, *, ideal: bool) -> np.ndarray:
    """Coefficients, highest power first, of ``1 + G_c G_p = 0`` cleared of denominators.

    Ideal derivative (Eq. 15): ``I s^3 + (C_q + Kd k) s^2 + (T l + Kp k) s + Ki k``.
    With the filter: ``s (tau s + 1)(I s^2 + C_q s + T l) + k [(Kp tau + Kd) s^2 + (Kp + Ki tau) s + Ki]``.
    """
    i, cq, tl = vehicle.inertia_yy_kg_m2, vehicle.pitch_damping_n_m_s_rad, vehicle.restoring_stiffness_n_m_rad
    k = vehicle.control_effectiveness_n_m_rad
    kp, ki, kd, tau = ctrl.kp, ctrl.ki, ctrl.kd, ctrl.derivative_filter_s
    if ideal:
        return np.array([i, cq + kd * k, tl + kp * k, ki * k])
    plant_part = np.polymul([tau, 1.0, 0.0], [i, cq, tl])
    ctrl_part = k * np.array([0.0, 0.0, kp * tau + kd, kp + ki * tau, ki])
    return np.polyadd(plant_part, ctrl_part)


@dataclass(frozen=True)
class RouthResult:
    """The Routh array and its verdict.

    Attributes:
        table: rows of the array (highest power first), each padded to the same length.
        sign_changes: sign changes in the first column = roots in the right half-plane.
        stable: all first-column entries positive (or all negative) and none zero.
        special: note on a zero first-column entry (epsilon method) or an all-zero row.
    """

    table: tuple[tuple[float, ...], ...]
    sign_changes: int
    stable: bool
    special: str | None


def routh_hurwitz(coefficients: np.ndarray, *, epsilon: float = 1e-9) -> RouthResult:
    """Routh array of a polynomial (highest power first).

    A zero in the first column is replaced by ``epsilon`` times the row scale (then the verdict is
    "not asymptotically stable"); an all-zero row is replaced by the derivative of the auxiliary
    polynomial (roots symmetric about the origin, marginal at best).
    """
    coeffs = np.trim_zeros(np.asarray(coefficients, dtype=float), "f")
    n = len(coeffs)
    width = (n + 1) // 2
    rows = [np.zeros(width), np.zeros(width)]
    rows[0][: len(coeffs[0::2])] = coeffs[0::2]
    rows[1][: len(coeffs[1::2])] = coeffs[1::2]
    special: str | None = None
    degenerate = False
    for idx in range(2, n):
        above, prev = rows[idx - 2], rows[idx - 1]
        if np.all(prev == 0.0):
            order = n - idx  # power of the auxiliary polynomial of row idx-2
            powers = np.arange(order, -1, -2)[: width]
            deriv = np.zeros(width)
            deriv[: len(powers)] = above[: len(powers)] * powers
            rows[idx - 1] = prev = deriv
            special = f"all-zero row for s^{n - idx}: auxiliary polynomial used (symmetric roots)"
            degenerate = True
        if prev[0] == 0.0:
            prev = prev.copy()
            prev[0] = epsilon * max(1.0, float(np.max(np.abs(prev))))
            rows[idx - 1] = prev
            special = f"zero first-column entry in row s^{n - idx}: replaced by epsilon"
            degenerate = True
        new = np.zeros(width)
        for j in range(width - 1):
            new[j] = (prev[0] * above[j + 1] - above[0] * prev[j + 1]) / prev[0]
        rows.append(new)
    rows = rows[:n]
    first = np.array([r[0] for r in rows])
    signs = np.sign(first[first != 0.0])
    changes = int(np.sum(signs[1:] != signs[:-1]))
    stable = changes == 0 and not degenerate and bool(np.all(first != 0.0))
    return RouthResult(tuple(tuple(float(x) for x in r) for r in rows), changes, stable, special)
