"""The linear reference's results and the questions that need no model built: which loops have a
linear model, the command and the time grid they are driven on, the response and pole records. No
python-control here (a flight test imports this; :mod:`.model` builds the loops)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import Scenario


def has_linear_loop(scenario: Scenario) -> bool:
    """Whether the loop has a linear model here: the PID and state-space controllers do, on the
    paper's plant (planar, or the 6-DOF vehicle with the ideal gimbal torque, whose pitch loop it
    is); the 6-DOF vehicle's physical thrust-force gimbal has its own (:func:`gimbal_plant`, with
    the PID, without ramp disturbances); a user's Python class has none, so its flights get no
    closed-loop cross-check."""
    if scenario.sim.dof == 6 and scenario.sim.gimbal != "ideal-torque":
        # the physical gimbal's own linear plant (gimbal_plant), with the PID; no ramp disturbances
        return scenario.controller.type == "pid" and not any(d.kind == "ramp" for d in scenario.disturbances)
    return scenario.controller.type in ("pid", "statespace")


def has_continuous_loop(scenario: Scenario) -> bool:
    """Whether a continuous-time loop is defined (not for a controller given in discrete time)."""
    c = scenario.controller
    return c.type == "pid" or (c.type == "statespace" and not c.discrete)


@dataclass(frozen=True)
class PoleSummary:
    """Closed-loop poles and the derived second-order figures.

    Attributes:
        poles: closed-loop poles, 1/s.
        dominant_pole: the pole closest to the imaginary axis (slowest mode).
        dominant_damping_ratio, dominant_natural_frequency_rad_s: of that pole.
        least_damped_ratio: smallest damping ratio over all poles.
        least_damped_frequency_rad_s: natural frequency of that pole.
        stable: every pole strictly in the left half-plane.
    """

    poles: tuple[complex, ...]
    dominant_pole: complex
    dominant_damping_ratio: float
    dominant_natural_frequency_rad_s: float
    least_damped_ratio: float
    least_damped_frequency_rad_s: float
    stable: bool


def _zeta_wn(p: complex) -> tuple[float, float]:
    wn = abs(p)
    return (-p.real / wn if wn > 0 else 1.0), wn


def pole_summary(poles: np.ndarray) -> PoleSummary:
    poles = np.asarray(poles, dtype=complex)
    order = np.argsort(-poles.real)  # closest to the imaginary axis first
    dominant = complex(poles[order[0]])
    zeta_d, wn_d = _zeta_wn(dominant)
    zetas = [(_zeta_wn(complex(p)), complex(p)) for p in poles]
    (zeta_l, wn_l), _ = min(zetas, key=lambda x: x[0][0])
    return PoleSummary(
        poles=tuple(complex(p) for p in poles[order]),
        dominant_pole=dominant,
        dominant_damping_ratio=zeta_d,
        dominant_natural_frequency_rad_s=wn_d,
        least_damped_ratio=zeta_l,
        least_damped_frequency_rad_s=wn_l,
        stable=bool(np.all(poles.real < 0.0)),
    )


def reference_samples(scenario: Scenario, t_s: np.ndarray) -> np.ndarray:
    """The commanded pitch (rad) on a control-sample grid, as the controller sees it (a step at
    the first sample at or after ``step_time_s``, or the profile at the sample times:
    :func:`mpbft_mj.gnc.command.reference_samples_rad`)."""
    from ..gnc.command import reference_samples_rad

    period = scenario.sim.control_period_s
    k = np.rint(np.asarray(t_s) / period).astype(int)
    return reference_samples_rad(scenario.command, k, period)


@dataclass(frozen=True)
class LinearResponse:
    """Linear-model response on a time grid: ``theta_rad``, ``q_rad_s``, ``u_rad``."""

    t_s: np.ndarray
    theta_rad: np.ndarray
    q_rad_s: np.ndarray
    u_rad: np.ndarray


def _sample_times(scenario: Scenario, t_s: np.ndarray | None) -> np.ndarray:
    """The control-sample grid of the scenario (or the one given), s."""
    if t_s is None:
        return np.arange(scenario.sim.n_samples) * scenario.sim.control_period_s
    return np.asarray(t_s, dtype=float)


