"""Wind, in Python: handles on the compiled air laws of :mod:`mpbft_mj.physics.air` (the one
implementation, flown inside MuJoCo's passive callback) for tests, analyses and notebooks. The
model (wind in the pitch plane and beyond): a steady height profile, a discrete 1-cos gust, Dryden turbulence, and
the aerodynamic normal force through which the wind turns the vehicle (paper's future work 2).

Off by default (``[wind] enabled = false``): the flight is then exactly the still-air one.

**Steady wind** ``W(h)`` at the centre of mass's height ``h`` above the ground: ``uniform``,
``power`` (``W_ref (h/h_ref)^alpha``) or ``log`` (``W_ref ln(h/z0) / ln(h_ref/z0)``, zero below
``z0``), horizontal along the world x axis; for the 6-DOF vehicle towards ``direction_deg`` from it
(towards +y, crossrange, at 90 deg), the horizontal gust and ``u`` along the same direction.

**Discrete gust**: the 1-cos shape of MIL-F-8785C 3.7.4, written in time:
``v(t) = A/2 (1 - cos(2 pi (t - t0) / duration))`` for ``t0 <= t <= t0 + duration``.

**Dryden turbulence** (MIL-F-8785C 3.7.2 and MIL-HDBK-1797 forms, as in Yeager, NASA CR-206937):
scale lengths and intensities from the height,

* below 1000 ft: ``L_w = h``, ``L_u = h / (0.177 + 0.000823 h)^1.2``, ``sigma_w = 0.1 W20``,
  ``sigma_u = sigma_w / (0.177 + 0.000823 h)^0.4`` (h in ft, clipped at 10 ft), with the wind at
  20 ft ``W20`` = 15 / 30 / 45 kt for light / moderate / severe;
* above 2000 ft: ``L_u = L_w = 1750 ft`` and ``sigma_u = sigma_w`` from MIL-F-8785C Figure 7 at
  the probability of exceedance 1e-2 / 1e-3 / 1e-5 (table below);
* in between, both interpolated linearly in height.

The spectra (one-sided, per rad/s of temporal frequency, Taylor's frozen field carried past the
vehicle at its airspeed ``V`` relative to the mean wind):

``Phi_u(w) = sigma_u^2 (2 L_u / (pi V)) / (1 + (L_u w / V)^2)``

``Phi_w(w) = sigma_w^2 (L_w / (pi V)) (1 + 3 (L_w w / V)^2) / (1 + (L_w w / V)^2)^2``

The longitudinal component ``u`` is the horizontal one (along the mean wind, as MIL-F-8785C puts it
at low altitude), ``w`` the vertical one. The lateral ``v`` (horizontal, across the mean wind) is
out of the pitch plane: the 6-DOF vehicle flies it (:class:`Wind` with ``lateral=True``), with MIL-F-8785C's
``L_v = L_u``, ``sigma_v = sigma_u`` and the spectrum of ``w``'s form,
``Phi_v(w) = sigma_v^2 (L_v / (pi V)) (1 + 3 (L_v w / V)^2) / (1 + (L_v w / V)^2)^2``, from its own
noise stream (so ``u`` and ``w`` are the planar flight's for the same seed). Each is a unit-variance shaping filter with time constant ``T = L / V`` scaled by its
intensity; the filters are advanced by their exact discrete equivalents (the zero-order-hold
transition matrix and the integrated noise covariance), so the sampled sequence has the continuous
process's variance and autocorrelation at any step, and the state is drawn from the stationary
distribution at ``t = 0``. The filter's state is written so its statistics do not depend on ``T``,
so a height or airspeed that changes during the flight changes the spectrum without a jump in
variance. ``V`` is floored at ``MIN_AIRSPEED_M_S`` (a hovering vehicle in calm air has no frozen
field to fly through).

**Aerodynamic normal force** (slender body, Allen-Perkins crossflow form): with ``V_a`` and ``V_n``
the components of the vehicle's velocity relative to the air along the body axis and normal to it
(body x), the normal force is ``N = -1/2 rho S V_n (C_N_alpha |V_a| + C_dc |V_n|)`` along body x
(``C_N_alpha sin a |cos a| + C_dc sin^2 a`` times the dynamic pressure), acting at the centre of
pressure ``cop_offset_m`` below the centre of mass; its pitch moment is ``cop_offset_m * N``. The
paper's plant has no static aerodynamic moment in still air, so by default the moment applied is
what the wind changes: ``M(v - w) - M(v)``; ``still_air_moment = true`` applies ``M(v - w)``. The
moment of the pitch rate itself is the paper's damping ``C_q`` and is not counted again.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from . import air, forces
from .air import EXCEEDANCE, FT_M, KT_M_S, MIN_AIRSPEED_M_S, W20_KT  # noqa: F401 - the model's constants, here too

__all__ = ["DrydenTurbulence", "Wind", "dryden_scales", "gust_m_s", "steady_speed_m_s", "psd_u", "psd_w",
           "normal_force_moment_n_m", "normal_force_body_n", "FT_M", "KT_M_S", "MIN_AIRSPEED_M_S"]


def _row(intensity: str = "none", scale: float = 1.0, **fields) -> np.ndarray:
    """The compiled wind row (:data:`~mpbft_mj.physics.air.WIND_P`) of a configuration with these fields."""
    from ..config import WindConfig

    cfg = WindConfig(enabled=True, turbulence=intensity, turbulence_scale=scale, **fields)
    return air.wind_params(cfg)


def dryden_scales(intensity: str, height_m: float, scale: float = 1.0) -> tuple[float, float, float, float]:
    """``(sigma_u, sigma_w, L_u, L_w)`` in m/s and m for ``intensity`` at ``height_m`` above the
    ground (module docstring), the intensities multiplied by ``scale``."""
    if intensity == "none":
        return 0.0, 0.0, 1.0, 1.0
    return tuple(float(x) for x in air.dryden_scales(_row(intensity, scale), float(height_m)))  # type: ignore[return-value]


def gust_m_s(cfg, t_s: float) -> float:
    """The discrete gust of a :class:`~mpbft_mj.config.WindConfig` at ``t_s``, m/s."""
    return float(air.gust_m_s(air.wind_params(cfg), float(t_s)))


def steady_speed_m_s(cfg, height_m: float) -> float:
    """The steady wind of a :class:`~mpbft_mj.config.WindConfig` at ``height_m``, m/s."""
    return float(air.steady_m_s(air.wind_params(cfg), float(height_m)))


def psd_u(omega_rad_s: np.ndarray, sigma_m_s: float, length_m: float, airspeed_m_s: float) -> np.ndarray:
    """Dryden longitudinal PSD, one-sided, (m/s)^2 per rad/s (the reference the tests hold the
    filters' spectra to)."""
    x = length_m * np.asarray(omega_rad_s) / airspeed_m_s
    return sigma_m_s**2 * (2.0 * length_m / (math.pi * airspeed_m_s)) / (1.0 + x * x)


def psd_w(omega_rad_s: np.ndarray, sigma_m_s: float, length_m: float, airspeed_m_s: float) -> np.ndarray:
    """Dryden vertical (and lateral) PSD, one-sided, (m/s)^2 per rad/s."""
    x = length_m * np.asarray(omega_rad_s) / airspeed_m_s
    return sigma_m_s**2 * (length_m / (math.pi * airspeed_m_s)) * (1.0 + 3.0 * x * x) / (1.0 + x * x) ** 2


class _Stream:
    """One seeded normal stream drawn ahead for a compiled law that reads it with a cursor."""

    BLOCK = 4096

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.buffer = np.zeros(0)
        self.cursor = np.zeros(1, dtype=np.int64)

    def need(self, count: int) -> None:
        j = int(self.cursor[0])
        if j + count > self.buffer.shape[0]:
            self.buffer = np.concatenate([self.buffer[j:], self.rng.standard_normal(max(self.BLOCK, count))])
            self.cursor[0] = 0


class DrydenTurbulence:
    """Seeded Dryden gust velocities ``(u_g, w_g)`` (m/s), advanced one step of ``dt_s`` at a time
    (:func:`mpbft_mj.physics.air.dryden`, the flight's own filters).

    Args:
        intensity: ``light``, ``moderate`` or ``severe``.
        scale: multiplies the intensities.
        seed: seed of the noise (numpy PCG64); the same seed gives the same turbulence.
        dt_s: the step, s.
        n_steps: how many steps are planned (kept for callers; the noise is drawn as needed, the
            same sequence).
        lateral: also the lateral ``v_g`` (then :meth:`step` and :meth:`value` return
            ``(u_g, v_g, w_g)``), from a stream of its own (the seed's first spawned child), so
            that ``u_g`` and ``w_g`` do not depend on it.
    """

    def __init__(self, intensity: str, *, scale: float, seed: int, dt_s: float, n_steps: int = 0,
                 lateral: bool = False) -> None:
        self.intensity, self.scale, self.seed, self.dt_s, self.n_steps = intensity, scale, seed, dt_s, n_steps
        self.lateral = bool(lateral)
        self.params = _row(intensity, scale, seed=seed)
        self.reset()

    def reset(self) -> None:
        gens = air.dryden_generators(SimpleNamespace(seed=self.seed), self.lateral)
        self._uw = _Stream(gens[0])
        self._v = _Stream(gens[1]) if self.lateral else _Stream(np.random.default_rng(0))
        self.state = np.zeros(len(air.WIND_S))
        self._height_m = 0.0

    def _advance(self, height_m: float, airspeed_m_s: float) -> tuple:
        self._uw.need(3)
        self._v.need(2)
        self._height_m = float(height_m)
        return air.dryden(self.params, self.state, self._uw.buffer, self._uw.cursor, self._v.buffer, self._v.cursor,
                          self.lateral, self.dt_s, float(height_m), float(airspeed_m_s))

    def _out(self, gusts: tuple) -> tuple:
        u, v, w = (float(x) for x in gusts)
        return (u, v, w) if self.lateral else (u, w)

    def step(self, height_m: float, airspeed_m_s: float) -> tuple:
        """Advance one step at ``height_m`` and airspeed ``airspeed_m_s``; returns ``(u_g, w_g)``
        (``(u_g, v_g, w_g)`` with ``lateral``) at the new time, m/s. Before the first call
        :meth:`value` gives the ``t = 0`` value."""
        if self.state[air.WIND_S.started] == 0.0:
            self._advance(height_m, airspeed_m_s)  # the stationary state at t = 0
        return self._out(self._advance(height_m, airspeed_m_s))

    def value(self, height_m: float | None = None) -> tuple:
        """``(u_g, w_g)`` (``(u_g, v_g, w_g)`` with ``lateral``) now, m/s, with the intensities at
        ``height_m`` (default: the last step's height)."""
        if self.state[air.WIND_S.started] == 0.0:
            return self._out(self._advance(0.0 if height_m is None else height_m, MIN_AIRSPEED_M_S))
        s_u, s_w, _, _ = air.dryden_scales(self.params, self._height_m if height_m is None else float(height_m))
        st = self.state
        u, w = s_u * st[air.WIND_S.z_u], air._out(s_w, st[air.WIND_S.z1], st[air.WIND_S.z2])
        return (float(u), float(air._out(s_u, st[air.WIND_S.y1], st[air.WIND_S.y2])), float(w)) if self.lateral \
            else (float(u), float(w))


class Wind:
    """The wind of a :class:`~mpbft_mj.config.WindConfig` as the flight sees it, one physics step
    at a time (:func:`mpbft_mj.physics.air.air_velocity_planar` and ``air_velocity_3d``).

    :meth:`sample` gives the air velocity ``(w_x, w_z)`` (m/s, world frame) over the step that
    starts at ``t_s``; :meth:`sample3` the 6-DOF vehicle's ``(w_x, w_y, w_z)`` (``lateral=True``);
    :meth:`pitch_moment_n_m` the planar aerodynamic moment. Steps must be taken in order, one per
    call (the turbulence advances by ``dt_s`` each)."""

    def __init__(self, cfg, *, reference_area_m2: float, dt_s: float, n_steps: int = 0, lateral: bool = False) -> None:
        self.cfg, self.dt_s, self.lateral = cfg, dt_s, bool(lateral)
        self.half_s = 0.5 * reference_area_m2
        self.params = air.wind_params(cfg)
        self.reset()

    def reset(self) -> None:
        gens = air.dryden_generators(self.cfg, self.lateral) if self.params[air.WIND_P.turbulent] else \
            [np.random.default_rng(0), np.random.default_rng(0)]
        self._uw, self._v = _Stream(gens[0]), _Stream(gens[-1])
        self.state = np.zeros(len(air.WIND_S))

    def sample(self, t_s: float, height_m: float, vertical_speed_m_s: float) -> tuple[float, float]:
        """Air velocity ``(w_x, w_z)`` over the step beginning at ``t_s``, m/s."""
        self._uw.need(3)
        wx, wz = air.air_velocity_planar(self.params, self.state, self._uw.buffer, self._uw.cursor, self.dt_s,
                                         float(t_s), float(height_m), float(vertical_speed_m_s))
        return float(wx), float(wz)

    def sample3(self, t_s: float, height_m: float, velocity_m_s: tuple) -> tuple[float, float, float]:
        """The 6-DOF vehicle's air velocity ``(w_x, w_y, w_z)`` (world frame) over the step beginning
        at ``t_s``, m/s, for a vehicle at ``height_m`` moving at ``velocity_m_s`` (world x, y, z)."""
        self._uw.need(3)
        self._v.need(2)
        vx, vy, vz = (float(v) for v in velocity_m_s)
        out = air.air_velocity_3d(self.params, self.state, self._uw.buffer, self._uw.cursor, self._v.buffer,
                                  self._v.cursor, self.dt_s, float(t_s), float(height_m), vx, vy, vz)
        return tuple(float(x) for x in out)  # type: ignore[return-value]

    def pitch_moment_n_m(self, theta_rad: float, vz_m_s: float, wx_m_s: float, wz_m_s: float,
                         rho_kg_m3: float) -> float:
        """Pitch moment (N m, nose-up positive) of the normal force at the centre of pressure: what
        the wind changes of it (all of it with ``still_air_moment``)."""
        c = self.cfg
        return float(forces.planar_aero_n_m(float(theta_rad), float(vz_m_s), float(wx_m_s), float(wz_m_s),
                                            float(rho_kg_m3), self.half_s, c.normal_force_slope_per_rad,
                                            c.crossflow_drag_coefficient, c.cop_offset_m, bool(c.still_air_moment)))


def normal_force_moment_n_m(theta_rad: float, vx_m_s: float, vz_m_s: float, rho_kg_m3: float, half_area_m2: float,
                            slope_per_rad: float, crossflow_cd: float, cop_offset_m: float) -> float:
    """The planar normal force's pitch moment, N m (:func:`mpbft_mj.physics.air.normal_force_moment_n_m`)."""
    return float(air.normal_force_moment_n_m(float(theta_rad), float(vx_m_s), float(vz_m_s), float(rho_kg_m3),
                                             float(half_area_m2), float(slope_per_rad), float(crossflow_cd),
                                             float(cop_offset_m)))


def normal_force_body_n(body_r, vx_m_s: float, vy_m_s: float, vz_m_s: float, rho_kg_m3: float, half_area_m2: float,
                        slope_per_rad: float, crossflow_cd: float) -> tuple[float, float]:
    """The 6-DOF normal force in body axes ``(N_x, N_y)``, N, for the velocity through the air in
    world axes and the body's rotation matrix ``body_r`` (row-major, MuJoCo's ``xmat``)."""
    r = np.asarray(body_r, dtype=float).reshape(9)
    bx, by, bz = forces.to_body(r, float(vx_m_s), float(vy_m_s), float(vz_m_s))
    nx, ny = air.normal_force_body(bx, by, bz, float(rho_kg_m3), float(half_area_m2), float(slope_per_rad),
                                   float(crossflow_cd))
    return float(nx), float(ny)
