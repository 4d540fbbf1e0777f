"""A PID whose gains are scheduled on thrust, flown through ``[controller] type = "python"``.

The gimbal's moment scales with the thrust it deflects (``k_delta`` is given at the design
thrust), so at a lower thrust the same gains command less control moment. This law scales all
three gains by ``T_design / T`` to keep the control moment per radian of error that of the design
thrust, with the bench's derivative filter and the exact zero-order-hold difference equations of
mpbft_mj.controller.PID. It does not compensate the plant's own restoring stiffness ``T l``, which
drops with the thrust too: the flight shows what that leaves. ``thrust_n`` in the measurement is
the thrust the flight software last commanded.

Fly it: ``mpbft flight-test --config scripts/controllers/scheduled_pid.toml``.
"""

from __future__ import annotations

import math


class ThrustScheduledPID:
    def __init__(self, kp: float = 12.5, ki: float = 0.08, kd: float = 5.2, tau_s: float = 0.05,
                 period_s: float = 0.001, design_thrust_n: float = 32000.0, min_thrust_n: float = 1000.0) -> None:
        self.gains = (kp, ki, kd)
        self.tau, self.period_s = tau_s, period_s
        self.design, self.floor = design_thrust_n, min_thrust_n
        self.alpha = -math.expm1(-period_s / tau_s)
        self.reset()

    def reset(self) -> None:
        self.integral, self.filtered, self.e_prev = 0.0, None, 0.0
        self.scale = 1.0

    def step(self, t_s: float, measurement, reference_rad: float) -> float:
        e = reference_rad - measurement.theta_rad
        thrust = measurement.thrust_n if measurement.thrust_n > 0 else self.design
        self.scale = self.design / max(thrust, self.floor)
        if self.filtered is None:
            self.filtered = e
        else:
            self.integral += self.period_s * self.e_prev
            self.filtered += self.alpha * (self.e_prev - self.filtered)
        self.e_prev = e
        kp, ki, kd = (g * self.scale for g in self.gains)
        return kp * e + ki * self.integral + kd * (e - self.filtered) / self.tau

    def describe(self) -> str:
        kp, ki, kd = self.gains
        return (f"PID scheduled on thrust: Kp, Ki, Kd = {kp:g}, {ki:g}, {kd:g} at {self.design:g} N, "
                f"scaled by T_design / T")
