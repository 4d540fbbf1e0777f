"""Many independent vehicles in one MuJoCo model, flown by one vectorised controller.

For campaigns: a Python callback costs about a microsecond per call whatever it does, and RK4 calls
the two callbacks four times a step, so one vehicle per model spends most of its time in callback
overhead. Here ``B`` rockets (each its own slide + hinge body, no geoms, no contact) share one
``MjModel``; the control and passive callbacks handle all of them with numpy arrays.

The equations are those of :class:`mpbft_mj.controller.PID` and of the passive forces in
:mod:`mpbft_mj.sim`, written over arrays (the tests hold the two engines to 1e-9 deg of each other).
The vehicles do not interact: each body is its own kinematic tree, so MuJoCo's per-dof arithmetic
for one vehicle does not depend on the others, and a sample's result does not depend on the batch
it was flown in. A vehicle whose state leaves the envelope is stopped alone (its row marked), the
others fly on. Contact is off: this engine is for flights that stay clear of the ground.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Sequence

import mujoco
import numpy as np

from . import atmosphere
from .errors import ConfigError, SimulationDiverged
from .model import _INTEGRATORS, _roll_inertia_kg_m2
from .params import Scenario
from .sim import MujocoWarnings

_SHARED_SIM = ("duration_s", "physics_dt_s", "control_period_s", "integrator", "linearized", "gravity_m_s2", "drag")


def batch_key(scenario: Scenario) -> tuple:
    """Scenarios with equal keys can share one batch model."""
    return tuple(getattr(scenario.sim, f) for f in _SHARED_SIM) + (scenario.site.elevation_m,)


@dataclass
class BatchResult:
    """Per-vehicle traces on the control-sample grid: ``theta_rad`` and ``u_rad`` are (n, B).

    ``status[i]`` is ``"ok"`` or ``"diverged"``; ``reason[i]`` says why; ``stopped_at[i]`` is the
    index of the first bad sample (n when none).
    """

    t_s: np.ndarray
    theta_rad: np.ndarray
    u_rad: np.ndarray
    altitude_m: np.ndarray
    status: list[str]
    reason: list[str | None]
    stopped_at: np.ndarray
    wall_time_s: float
    steps: int


class BatchFlight:
    """Fly ``scenarios`` (sharing rates, duration, integrator and options) side by side."""

    def __init__(self, scenarios: Sequence[Scenario]) -> None:
        if not scenarios:
            raise ConfigError("BatchFlight needs at least one scenario")
        key = batch_key(scenarios[0])
        for s in scenarios:
            if batch_key(s) != key:
                raise ConfigError("BatchFlight: all scenarios must share the simulation options and site elevation")
            if s.controller.derivative_filter_s <= 0:
                raise ConfigError("BatchFlight: derivative_filter_s must be > 0")
            if (s.mode != "pitch-step" or s.engine.throttle != "fixed" or s.engine.isp_s != 0.0
                    or s.actuator.enabled or s.sensor.enabled):
                raise ConfigError("BatchFlight flies pitch steps at constant thrust and mass with the ideal actuator "
                                  "and sensor only; fly the others with mpbft_mj.sim.Flight")
        self.scenarios = list(scenarios)
        self.sim = scenarios[0].sim
        self.model = self._build()
        self.data = mujoco.MjData(self.model)

    def _build(self) -> mujoco.MjModel:
        spec = mujoco.MjSpec()
        spec.option.timestep = self.sim.physics_dt_s
        spec.option.integrator = _INTEGRATORS[self.sim.integrator]
        spec.option.gravity = [0.0, 0.0, -self.sim.gravity_m_s2]
        spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
        for i, s in enumerate(self.scenarios):
            v = s.vehicle
            body = spec.worldbody.add_body(name=f"rocket{i}")
            body.explicitinertial = True
            body.mass = v.mass_kg
            body.inertia = [v.inertia_yy_kg_m2, v.inertia_yy_kg_m2, _roll_inertia_kg_m2(v)]
            body.add_joint(name=f"altitude{i}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0.0, 0.0, 1.0])
            body.add_joint(name=f"pitch{i}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0.0, -1.0, 0.0])
            thrust = spec.add_actuator(name=f"thrust{i}", target=f"altitude{i}", trntype=mujoco.mjtTrn.mjTRN_JOINT)
            thrust.gear[0] = 1.0
            tvc = spec.add_actuator(name=f"tvc{i}", target=f"pitch{i}", trntype=mujoco.mjtTrn.mjTRN_JOINT)
            tvc.gear[0] = v.control_effectiveness_n_m_rad
        return spec.compile()

    def run(self) -> BatchResult:
        m, d, sc = self.model, self.data, self.scenarios
        b = len(sc)
        iz = np.array([m.joint(f"altitude{i}").qposadr[0] for i in range(b)])
        ip = np.array([m.joint(f"pitch{i}").qposadr[0] for i in range(b)])
        vz_i = np.array([m.joint(f"altitude{i}").dofadr[0] for i in range(b)])
        vq_i = np.array([m.joint(f"pitch{i}").dofadr[0] for i in range(b)])
        a_thr = np.array([m.actuator(f"thrust{i}").id for i in range(b)])
        a_tvc = np.array([m.actuator(f"tvc{i}").id for i in range(b)])
        arr = lambda f: np.array([f(s) for s in sc], dtype=float)  # noqa: E731
        stiffness = arr(lambda s: s.vehicle.restoring_stiffness_n_m_rad)
        damping = arr(lambda s: s.vehicle.pitch_damping_n_m_s_rad)
        half_cd_a = arr(lambda s: 0.5 * s.vehicle.drag_coefficient * s.vehicle.reference_area_m2)
        thrust = arr(lambda s: s.vehicle.thrust_n)
        kp, ki, kd = arr(lambda s: s.controller.kp), arr(lambda s: s.controller.ki), arr(lambda s: s.controller.kd)
        tau = arr(lambda s: s.controller.derivative_filter_s)
        on_meas = np.array([s.controller.derivative_on == "measurement" for s in sc])
        limit = arr(lambda s: s.controller.output_limit_rad if s.controller.output_limit_rad is not None else math.inf)
        period, h, n, sub = self.sim.control_period_s, self.sim.physics_dt_s, self.sim.n_samples, self.sim.substeps
        k_step = np.array([int(math.ceil(s.command.step_time_s / period - 1e-9)) for s in sc])
        ref0 = np.radians(arr(lambda s: s.command.initial_deg))
        ref1 = np.radians(arr(lambda s: s.command.initial_deg + s.command.step_deg))
        alpha = -np.expm1(-period / tau)
        q_max = math.radians(max(s.sim.max_pitch_rate_deg_s for s in sc))
        linear_sin = self.sim.linearized
        drag_on = self.sim.drag
        log_rho = np.array(atmosphere._log_density_grid(20.0))
        grid = np.linspace(0.0, atmosphere.MAX_ALTITUDE_M, len(log_rho))
        elevation = sc[0].site.elevation_m
        # Disturbances as flat arrays: vehicle index, kind, start, magnitude, duration.
        rows = [(i, dist) for i, s in enumerate(sc) for dist in s.disturbances]
        dv = np.array([i for i, _ in rows], dtype=int)
        d_jump = np.array([dist.kind != "ramp" for _, dist in rows], dtype=bool)
        d_pulse = np.array([dist.kind == "pulse" for _, dist in rows], dtype=bool)
        d_t0 = np.array([dist.start_s for _, dist in rows], dtype=float)
        d_mag = np.array([dist.magnitude_n_m for _, dist in rows], dtype=float)
        d_dur = np.array([dist.duration_s for _, dist in rows], dtype=float)
        step_start = [0.0]

        has_ramps = bool(rows) and not d_jump.all()
        jump_cache = {"t": None, "value": np.zeros(b)}

        def torques(t: np.ndarray | float, mask: np.ndarray) -> np.ndarray:
            on = mask & (t >= d_t0)
            val = np.where(d_jump, np.where(d_pulse & (t >= d_t0 + d_dur), 0.0, d_mag),
                           d_mag * np.clip((t - d_t0) / np.where(d_dur > 0, d_dur, 1.0), 0.0, 1.0))
            return np.bincount(dv, weights=np.where(on, val, 0.0), minlength=b)

        def m_dist(t_stage: float) -> np.ndarray:
            # steps and pulses are held over the physics step (computed once per step), ramps follow
            # the stage time, as in the single-vehicle engine
            t0 = step_start[0]
            if jump_cache["t"] != t0:
                jump_cache["t"] = t0
                jump_cache["value"] = torques(t0 + 1e-9, d_jump)
            if has_ramps:
                return jump_cache["value"] + torques(t_stage, ~d_jump)
            return jump_cache["value"]

        active = np.ones(b, dtype=bool)
        integral = np.zeros(b)
        filt = np.zeros(b)
        e_prev = np.zeros(b)
        z_prev = np.zeros(b)
        sat_prev = np.zeros(b)
        theta_hist = np.empty((n, b))
        u_hist = np.empty((n, b))
        alt_hist = np.empty((n, b))
        stopped = np.full(b, n, dtype=int)
        reason: list[str | None] = [None] * b
        state = {"k": 0}
        due = [False]
        # Joints and actuators alternate (altitude, pitch) per body, so strided slices are live
        # views into MjData: no gather or scatter in the callbacks.
        if not (np.array_equal(iz, np.arange(0, 2 * b, 2)) and np.array_equal(ip, iz + 1)
                and np.array_equal(vz_i, iz) and np.array_equal(a_thr, iz) and np.array_equal(a_tvc, ip)):
            raise RuntimeError("unexpected batch model layout")  # pragma: no cover
        z_v, th_v = d.qpos[0::2], d.qpos[1::2]
        vz_v, q_v = d.qvel[0::2], d.qvel[1::2]
        fz_v, fq_v = d.qfrc_passive[0::2], d.qfrc_passive[1::2]
        thr_v, tvc_v = d.ctrl[0::2], d.ctrl[1::2]
        all_active = [True]

        def passive(mm: mujoco.MjModel, dd: mujoco.MjData) -> None:
            if mm is not m:
                return
            th = th_v
            moment = -stiffness * (th if linear_sin else np.sin(th)) - damping * q_v
            if rows:
                moment += m_dist(dd.time)
            if all_active[0]:
                fq_v[:] += moment
            else:
                fq_v[:] += np.where(active, moment, 0.0)
            if drag_on:
                v = vz_v
                rho = np.exp(np.interp(z_v + elevation, grid, log_rho))
                fz_v[:] -= half_cd_a * rho * v * np.abs(v)

        def control(mm: mujoco.MjModel, _dd: mujoco.MjData) -> None:
            if mm is not m or not due[0]:
                return
            due[0] = False
            k = state["k"]
            th = th_v.copy()
            q = q_v
            bad = active & ~((np.abs(th) < 0.5 * math.pi) & (np.abs(q) < q_max))
            if bad.any():
                for i in np.nonzero(bad)[0]:
                    reason[i] = (f"pitch {math.degrees(th[i]):.6g} deg, rate {math.degrees(q[i]):.6g} deg/s at "
                                 f"t={k * period:.4f} s: the vehicle left the (-90, 90) deg envelope or the state diverged")
                    stopped[i] = k
                active[bad] = False
                all_active[0] = False
            r = np.where(k >= k_step, ref1, ref0)
            e = r - th
            z = np.where(on_meas, -th, e)
            if k == 0:
                filt[:] = z
            else:
                wind = (sat_prev != 0) & (sat_prev * e_prev > 0)
                integral[:] += np.where(wind, 0.0, period * e_prev)
                filt[:] += alpha * (z_prev - filt)
            e_prev[:] = e
            z_prev[:] = z
            u = kp * e + ki * integral + kd * (z - filt) / tau
            sat_prev[:] = np.where(u > limit, 1.0, np.where(u < -limit, -1.0, 0.0))
            u = np.clip(u, -limit, limit)
            if not all_active[0]:
                u = np.where(active, u, 0.0)
                thr_v[:] = np.where(active, thrust, 0.0)
            else:
                thr_v[:] = thrust
            tvc_v[:] = u
            theta_hist[k] = th
            u_hist[k] = u
            alt_hist[k] = z_v

        mujoco.mj_resetData(m, d)
        d.qpos[iz] = arr(lambda s: s.initial.altitude_m)
        d.qvel[vz_i] = arr(lambda s: s.initial.vertical_speed_m_s)
        d.qpos[ip] = np.radians(arr(lambda s: s.initial.pitch_deg))
        d.qvel[vq_i] = np.radians(arr(lambda s: s.initial.pitch_rate_deg_s))
        wall0 = time.perf_counter()
        warned = MujocoWarnings()
        mujoco.set_mjcb_passive(passive)
        mujoco.set_mjcb_control(control)
        warned.install()
        try:
            for k in range(n):
                state["k"] = k
                due[0] = True
                if k == n - 1:
                    mujoco.mj_forward(m, d)
                    break
                for j in range(sub):
                    step_start[0] = (k * sub + j) * h
                    mujoco.mj_step(m, d)
                if abs(d.time - (k + 1) * period) > 0.25 * h:
                    raise SimulationDiverged(f"MuJoCo reset the batch near t={(k + 1) * period:.4f} s")
                if warned.first is not None:  # MuJoCo cannot say which vehicle: the caller flies them one by one
                    raise SimulationDiverged(warned.message(k * period))
                if not active.all():  # park stopped vehicles at rest so they cannot go non-finite
                    off = ~active
                    d.qpos[ip[off]] = 0.0
                    d.qvel[vq_i[off]] = 0.0
                    d.qvel[vz_i[off]] = 0.0
        finally:
            warned.remove()
            mujoco.set_mjcb_control(None)
            mujoco.set_mjcb_passive(None)
        wall = time.perf_counter() - wall0
        status = ["ok" if reason[i] is None else "diverged" for i in range(b)]
        return BatchResult(np.arange(n) * period, theta_hist, u_hist, alt_hist, status, reason, stopped, wall,
                           (n - 1) * sub * b)
