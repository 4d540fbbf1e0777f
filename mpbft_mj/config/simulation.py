"""``[simulation]``: rates, integrator, duration, the vehicle kind and what the physics includes.

Part of :mod:`mpbft_mj.config` (units and sign conventions: its docstring).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import ConfigError
from .fields import MAX_CONTROL_SAMPLES, MAX_PHYSICS_STEPS, _check_fields, _choice, _non_negative, _positive, brief

#: the integrators, the one table of their names: the scenario's name -> MuJoCo's ``mjtIntegrator``
#: member (by name: this folder does not import MuJoCo), the evaluations of the dynamics per step,
#: and whether the 6-DOF vehicle flies it (its free joint under ``implicit`` is not validated yet)
INTEGRATORS = {
    "RK4": ("mjINT_RK4", 4, True),
    "Euler": ("mjINT_EULER", 1, True),
    "implicit": ("mjINT_IMPLICIT", 1, False),
    "implicitfast": ("mjINT_IMPLICITFAST", 1, True),
}
#: the integrators the 6-DOF vehicle flies
SIX_DOF_INTEGRATORS = tuple(name for name, (_, _, six) in INTEGRATORS.items() if six)
GIMBALS = ("ideal-torque", "thrust-force")
AXES = ("pitch", "yaw", "roll")


@dataclass(frozen=True)
class SimOptions:
    """Rates, integrator and model options.

    Attributes:
        duration_s: simulated time, s.
        physics_dt_s: MuJoCo time step, s.
        control_period_s: controller sample period, s; a whole multiple of ``physics_dt_s``.
        integrator: MuJoCo integrator. ``RK4`` (default) reproduces the exact zero-order-hold
            response of the linear plant; the one-stage integrators are faster and add a
            first-order error (about 0.01 deg on the paper's step at 1 ms).
        linearized: replace ``sin(theta)`` by ``theta`` in the restoring moment, for exact
            comparison with the linear model.
        gravity_m_s2: gravitational acceleration, m/s^2 (paper: 9.81).
        drag: apply the aerodynamic drag of Eq. 2 to the vertical motion.
        max_pitch_rate_deg_s: a pitch rate beyond this is treated as divergence, deg/s.
        dof: the vehicle model: ``2`` (default, the paper's planar model: a vertical slide and a
            pitch hinge) or ``6`` (a free rigid body with a two-axis gimbal and roll control,
            :mod:`mpbft_mj.physics.model6`; three-axis attitude control).
        gimbal: with ``dof = 6``: ``"ideal-torque"`` (the paper's gimbal: a pure torque
            ``k_delta delta`` and the thrust along the body axis) or ``"thrust-force"`` (a
            nozzle with mass on two hinges, the thrust a force along its axis at the gimbal
            point). The planar model has only the ideal torque.
    """

    _section = "simulation"
    duration_s: float = 20.0
    physics_dt_s: float = 0.001
    control_period_s: float = 0.001
    integrator: str = "RK4"
    linearized: bool = False
    gravity_m_s2: float = 9.81
    drag: bool = True
    max_pitch_rate_deg_s: float = 1.0e4
    dof: int = 2
    gimbal: str = "ideal-torque"

    def __post_init__(self) -> None:
        _check_fields(
            self,
            {
                "duration_s": _positive,
                "physics_dt_s": _positive,
                "control_period_s": _positive,
                "integrator": lambda o, n, v: _choice(o, n, v, tuple(INTEGRATORS)),
                "gravity_m_s2": _non_negative,
                "max_pitch_rate_deg_s": _positive,
                "gimbal": lambda o, n, v: _choice(o, n, v, GIMBALS),
            },
        )
        if isinstance(self.dof, bool) or self.dof not in (2, 6):
            raise ConfigError(f"simulation.dof = {brief(self.dof)}: must be 2 (the planar model: altitude and pitch) "
                              "or 6 (a free rigid body with a two-axis gimbal)")
        if self.dof == 2 and self.gimbal != "ideal-torque":
            raise ConfigError(f"simulation.gimbal = {brief(self.gimbal)} needs simulation.dof = 6 (the planar model "
                              "has only the paper's ideal gimbal torque)")
        for name in ("linearized", "drag"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"simulation.{name} = {brief(getattr(self, name))}: must be true or false")
        if self.physics_dt_s > 0.05 or self.physics_dt_s < 1e-6:
            raise ConfigError(f"simulation.physics_dt_s = {brief(self.physics_dt_s)}: must be within [1e-06, 0.05] s")
        ratio = self.control_period_s / self.physics_dt_s
        # exact multiples only (to round-off): a period of 0.0010000001 s at a 1 ms step would be flown as 1 ms
        if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise ConfigError(
                f"simulation.control_period_s = {brief(self.control_period_s)} is not a whole multiple of "
                f"physics_dt_s = {brief(self.physics_dt_s)}; valid: physics_dt_s x 1, 2, 3, ..."
            )
        n = self.duration_s / self.control_period_s
        if n > MAX_CONTROL_SAMPLES or n * round(ratio) > MAX_PHYSICS_STEPS:
            raise ConfigError(
                f"simulation.duration_s = {brief(self.duration_s)} needs {n:.3g} control samples and "
                f"{n * round(ratio):.3g} physics steps; at most {MAX_CONTROL_SAMPLES:,} samples and "
                f"{MAX_PHYSICS_STEPS:,} steps (e.g. 1000 s at 1 kHz): shorten the run or lengthen the periods"
            )
        if abs(n - round(n)) > 1e-9 * max(n, 1.0):
            raise ConfigError(
                f"simulation.duration_s = {brief(self.duration_s)} is not a whole number of control "
                f"periods of {brief(self.control_period_s)} s"
            )

    @property
    def substeps(self) -> int:
        """Physics steps per control period."""
        return int(round(self.control_period_s / self.physics_dt_s))

    @property
    def n_samples(self) -> int:
        """Control samples in the run, the one at ``t = 0`` and the one at ``duration_s`` included."""
        return int(round(self.duration_s / self.control_period_s)) + 1


