"""Wind in the pitch plane: a steady height profile, a discrete 1-cos gust, Dryden turbulence, and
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
out of the pitch plane: the 6-DOF vehicle flies it (``Wind(..., lateral=True)``), with MIL-F-8785C's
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

import bisect
import math

import numpy as np

from typing import Any, Callable, Sequence

from .lanes import Scalar, backend, lane

from .params import WindConfig

FT_M = 0.3048
KT_M_S = 1852.0 / 3600.0
MIN_AIRSPEED_M_S = 0.5

#: wind speed at 20 ft that sets the low-altitude intensity, kt (MIL-F-8785C 3.7.2.1)
W20_KT = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
#: the MIL-F-8785C Figure 7 curve for each intensity (probability of exceedance)
EXCEEDANCE = {"light": 1e-2, "moderate": 1e-3, "severe": 1e-5}
#: MIL-F-8785C Figure 7: sigma (ft/s) against altitude (ft), one row per probability of exceedance
#: (2e-1, 1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6), as tabulated in JSBSim's FGWinds.
_FIG7_ALT_FT = np.array([500.0, 1750.0, 3750.0, 7500.0, 15000.0, 25000.0, 35000.0, 45000.0, 55000.0,
                         65000.0, 75000.0, 80000.0])
_FIG7_ALT_LIST = tuple(float(a) for a in _FIG7_ALT_FT)
_FIG7_SIGMA_FT_S = {
    2e-1: (3.2, 2.2, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    1e-1: (4.2, 3.6, 3.3, 1.6, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    1e-2: (6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0),
    1e-3: (8.6, 9.6, 10.6, 10.1, 8.0, 6.6, 5.0, 4.2, 2.7, 0.0, 0.0, 0.0),
    1e-4: (11.8, 13.0, 16.0, 15.1, 11.6, 9.7, 8.1, 8.2, 7.9, 4.9, 3.2, 2.1),
    1e-5: (15.6, 17.6, 23.0, 23.6, 22.1, 20.0, 16.0, 15.1, 12.1, 7.9, 6.2, 5.1),
    1e-6: (18.7, 21.5, 28.4, 30.2, 30.7, 31.0, 25.2, 23.1, 17.5, 10.7, 8.4, 7.2),
}


# --------------------------------------------------------------------------------------------
# Every function below is written over lanes (mpbft_mj.lanes): one vehicle's floats or several
# vehicles' arrays, the same bits lane by lane, so a windy vehicle flies alike alone and in a batch.

_PROFILES = {"uniform": 0, "power": 1, "log": 2}


class _Air:
    """The wind tables of one or several vehicles as lanes."""

    def __init__(self, cfgs: Sequence[WindConfig]) -> None:
        self.xp = backend(len(cfgs))
        self.speed = lane([c.speed_m_s for c in cfgs])
        self.profile = lane([_PROFILES[c.profile] for c in cfgs], int)
        self.h_ref = lane([c.reference_height_m for c in cfgs])
        self.alpha = lane([c.shear_exponent for c in cfgs])
        self.z0 = lane([c.roughness_length_m for c in cfgs])
        # ln(h_ref / z0), the log profile's denominator (1 for the other profiles: never used)
        self.log_ref = lane([math.log(c.reference_height_m / c.roughness_length_m) if c.profile == "log" else 1.0
                             for c in cfgs])
        self.gust_a = lane([c.gust_amplitude_m_s for c in cfgs])
        self.gust_t0 = lane([c.gust_start_s for c in cfgs])
        self.gust_len = lane([c.gust_duration_s for c in cfgs])
        self.horizontal = lane([c.gust_axis == "horizontal" for c in cfgs], bool)
        # the horizontal wind's direction in the world x-y plane (the 6-DOF vehicle's)
        self.cos_dir = lane([math.cos(math.radians(c.direction_deg)) for c in cfgs])
        self.sin_dir = lane([math.sin(math.radians(c.direction_deg)) for c in cfgs])


def _steady(air: _Air, height_m):
    xp = air.xp
    w = air.speed
    power = w * xp.power(xp.maximum(height_m, 0.0) / air.h_ref, air.alpha)
    above = height_m > air.z0
    log = w * xp.log(xp.where(above, height_m, air.z0) / air.z0) / air.log_ref  # ln 1 = 0 below z0
    shaped = xp.where(air.profile == 1, power, xp.where(above, log, 0.0))
    return xp.where((w == 0.0) | (air.profile == 0), w, shaped)


def _gust(air: _Air, t_s):
    xp = air.xp
    x = (t_s - air.gust_t0) / air.gust_len
    off = (air.gust_a == 0.0) | (x < 0.0) | (x > 1.0)
    return xp.where(off, 0.0, 0.5 * air.gust_a * (1.0 - xp.cos(2.0 * math.pi * x)))


def steady_speed_m_s(cfg: WindConfig, height_m: float) -> float:
    """The steady horizontal wind at ``height_m`` above the ground, m/s."""
    return _steady(_Air([cfg]), height_m)


def gust_m_s(cfg: WindConfig, t_s: float) -> float:
    """The discrete 1-cos gust at ``t_s``, m/s (0 outside it)."""
    return _gust(_Air([cfg]), t_s)


# --------------------------------------------------------------------------------------------
# Dryden turbulence

_FIG7_ALT_ARRAY = np.array(_FIG7_ALT_LIST)


def _figure7_lanes(xp, rows, h_ft):
    """Figure 7's sigma at ``h_ft`` (ft/s), linear between its altitudes, held beyond its ends;
    ``rows`` is each lane's curve (a tuple, or an array of one row per lane)."""
    alts = _FIG7_ALT_LIST
    last = len(alts) - 1
    if xp is Scalar:
        i = min(max(bisect.bisect_right(alts, h_ft), 1), last)
        a0, a1, r0, r1, first, final = alts[i - 1], alts[i], rows[i - 1], rows[i], rows[0], rows[last]
    else:
        i = np.clip(np.searchsorted(_FIG7_ALT_ARRAY, h_ft, side="right"), 1, last)
        lanes_ = np.arange(len(i))
        a0, a1 = _FIG7_ALT_ARRAY[i - 1], _FIG7_ALT_ARRAY[i]
        r0, r1, first, final = rows[lanes_, i - 1], rows[lanes_, i], rows[:, 0], rows[:, last]
    f = (h_ft - a0) / (a1 - a0)
    return xp.where(h_ft <= alts[0], first, xp.where(h_ft >= alts[last], final, r0 + f * (r1 - r0)))


def _scales(xp, w20_ft_s, rows, height_m, scale):
    """``(sigma_u, sigma_w, L_u, L_w)`` over lanes (see :func:`dryden_scales`)."""
    h = xp.maximum(height_m / FT_M, 10.0)
    base = 0.177 + 0.000823 * h
    s_w_low = 0.1 * w20_ft_s
    s_u_low = s_w_low / xp.power(base, 0.4)
    l_u_low = h / xp.power(base, 1.2)
    sigma_hi = _figure7_lanes(xp, rows, h)
    f = (h - 1000.0) / 1000.0
    l_mid = 1000.0 + f * 750.0
    s_mid = 0.1 * w20_ft_s + f * (sigma_hi - 0.1 * w20_ft_s)
    low, mid = h <= 1000.0, h <= 2000.0
    l_u = xp.where(low, l_u_low, xp.where(mid, l_mid, 1750.0))
    l_w = xp.where(low, h, xp.where(mid, l_mid, 1750.0))
    s_u = xp.where(low, s_u_low, xp.where(mid, s_mid, sigma_hi))
    s_w = xp.where(low, s_w_low, xp.where(mid, s_mid, sigma_hi))
    return scale * s_u * FT_M, scale * s_w * FT_M, l_u * FT_M, l_w * FT_M


def dryden_scales(intensity: str, height_m: float, scale: float = 1.0) -> tuple[float, float, float, float]:
    """``(sigma_u, sigma_w, L_u, L_w)`` in m/s and m for ``intensity`` at ``height_m`` above the
    ground (module docstring), the intensities multiplied by ``scale``."""
    if intensity == "none":
        return 0.0, 0.0, 1.0, 1.0
    return _scales(Scalar, W20_KT[intensity] * KT_M_S / FT_M, _FIG7_SIGMA_FT_S[EXCEEDANCE[intensity]],
                   height_m, scale)


def psd_u(omega_rad_s: np.ndarray, sigma_m_s: float, length_m: float, airspeed_m_s: float) -> np.ndarray:
    """Dryden longitudinal PSD, one-sided, (m/s)^2 per rad/s."""
    x = length_m * np.asarray(omega_rad_s) / airspeed_m_s
    return sigma_m_s**2 * (2.0 * length_m / (math.pi * airspeed_m_s)) / (1.0 + x * x)


def psd_w(omega_rad_s: np.ndarray, sigma_m_s: float, length_m: float, airspeed_m_s: float) -> np.ndarray:
    """Dryden vertical PSD, one-sided, (m/s)^2 per rad/s."""
    x = length_m * np.asarray(omega_rad_s) / airspeed_m_s
    return sigma_m_s**2 * (length_m / (math.pi * airspeed_m_s)) * (1.0 + 3.0 * x * x) / (1.0 + x * x) ** 2


def _moments(xp, r):
    """``I_k = int_0^r s^k e^(-2s) ds`` for k = 0, 1, 2 over lanes, accurate for small ``r`` too:
    the closed form above r = 1/2, below it the power series (summed until its terms fall under
    1e-18 of the sum, lane by lane; the powers of ``r`` by repeated products)."""
    large = r > 0.5
    e = xp.exp(-2.0 * r)
    closed = (0.5 * (1.0 - e), 0.25 - 0.25 * e * (2.0 * r + 1.0), 0.25 - 0.25 * e * (2.0 * r * r + 2.0 * r + 1.0))
    out = []
    r_pow = r  # r^(k+1)
    for k in range(3):
        term, total, j = 1.0, 0.0 * r, 0  # term = (-2)^j / j!, the same in every lane
        active = xp.logical_not(large)
        rp = r_pow
        while xp.any(active):  # sum_j (-2)^j / j! * r^(k+j+1) / (k+j+1)
            add = term * rp / (k + j + 1)
            total = xp.where(active, total + add, total)
            j += 1
            term *= -2.0 / j
            rp = rp * r
            active = active & xp.logical_not((xp.abs(add) < 1e-18 * xp.abs(total)) | (j > 60))
        out.append(xp.where(large, closed[k], total))
        r_pow = r_pow * r
    return out[0], out[1], out[2]


class DrydenTurbulence:
    """Seeded Dryden gust velocities ``(u_g, w_g)`` (m/s), advanced one step of ``dt_s`` at a time,
    for one vehicle or, over lanes, for several (each with its own intensity, scale and seed).

    Args:
        intensity: ``light``, ``moderate`` or ``severe`` (or a sequence, one per vehicle).
        scale: multiplies the intensities (a float, or a sequence).
        seed: seed of the noise (numpy PCG64); the same seed gives the same turbulence.
        dt_s: the step, s.
        n_steps: how many steps will be taken (the noise is drawn up front, in one call).
        lateral: also the lateral ``v_g`` (then :meth:`step` and :meth:`value` return
            ``(u_g, v_g, w_g)``), from a stream of its own (the seed's first spawned child), so
            that ``u_g`` and ``w_g`` do not depend on it.
    """

    SQRT3 = math.sqrt(3.0)

    def __init__(self, intensity: "str | Sequence[str]", *, scale: "float | Sequence[float]",
                 seed: "int | Sequence[int]", dt_s: float, n_steps: int, lateral: bool = False) -> None:
        one = isinstance(intensity, str)
        intensities = [intensity] if one else list(intensity)
        n = len(intensities)
        scales = [scale] * n if one else list(scale)  # type: ignore[list-item]
        seeds = [seed] * n if one else list(seed)  # type: ignore[list-item]
        self.n, self.xp = n, backend(n)
        self.intensity, self.scale, self.seed, self.dt_s = intensity, scale, seed, dt_s
        self._scale = lane([float(x) for x in scales])
        self._seeds = [int(x) for x in seeds]
        self._w20 = lane([W20_KT[i] * KT_M_S / FT_M for i in intensities])
        rows = [_FIG7_SIGMA_FT_S[EXCEEDANCE[i]] for i in intensities]
        self._rows = rows[0] if n == 1 else np.array(rows)
        self.n_steps = n_steps
        self.lateral = bool(lateral)
        self.reset()

    def reset(self) -> None:
        self._rngs = [np.random.Generator(np.random.PCG64(s)) for s in self._seeds]
        starts = [rng.standard_normal(3) for rng in self._rngs]
        # the stationary state: z_u ~ N(0, 1); (z1, z2) ~ N(0, [[1/2, 1/4], [1/4, 1/4]])
        s0, s1, s2 = (lane([float(x[c]) for x in starts]) for c in range(3))
        self.z_u = s0
        self.z1, self.z2 = self._stationary_pair(s1, s2)
        if self.lateral:
            self._rngs_v = [np.random.Generator(np.random.PCG64(np.random.SeedSequence(s).spawn(1)[0]))
                            for s in self._seeds]
            starts_v = [rng.standard_normal(2) for rng in self._rngs_v]
            self.y1, self.y2 = self._stationary_pair(*(lane([float(x[c]) for x in starts_v]) for c in range(2)))
        self._draw(max(self.n_steps, 1))
        self._cache_key = None
        self._sigmas = None  # (sigma_u, sigma_w) of the last step, m/s

    @staticmethod
    def _stationary_pair(a, b) -> tuple:
        """The stationary state of a ``w``-form filter from two unit normals."""
        z1 = math.sqrt(0.5) * a
        return z1, 0.5 * z1 + math.sqrt(0.125) * b

    def _draw(self, steps: int) -> None:
        """The next ``steps`` x 3 normals of each vehicle's stream (and x 2 of its lateral stream),
        drawn in one call each."""
        blocks = [rng.standard_normal((steps, 3)) for rng in self._rngs]
        self._noise = blocks[0].tolist() if self.n == 1 else np.stack(blocks, axis=1)  # (steps, N, 3)
        if self.lateral:
            blocks = [rng.standard_normal((steps, 2)) for rng in self._rngs_v]
            self._noise_v = blocks[0].tolist() if self.n == 1 else np.stack(blocks, axis=1)  # (steps, N, 2)
        self._k = 0

    def _w_form(self, r) -> tuple:
        """The exact discrete step of a ``w``-form filter at ``r = dt V / L``: its transition
        (``e``, ``e r``) and the Cholesky factor of the integrated noise covariance."""
        xp = self.xp
        e = xp.exp(-r)
        i0, i1, i2 = _moments(xp, r)
        l11 = xp.sqrt(i0)
        l21 = i1 / l11
        l22 = xp.sqrt(xp.maximum(i2 - l21 * l21, 0.0))
        return e, e * r, l11, l21, l22

    def _coefficients(self, r_u, r_w) -> tuple:
        xp = self.xp
        a_u = xp.exp(-r_u)
        g_u = xp.sqrt(-xp.expm1(-2.0 * r_u))
        return (a_u, g_u, *self._w_form(r_w))

    def _output(self, sigma, z1, z2):
        return sigma * (self.SQRT3 * z1 + (1.0 - self.SQRT3) * z2)

    def step(self, height_m, airspeed_m_s):
        """Advance one step at ``height_m`` and airspeed ``airspeed_m_s``; returns ``(u_g, w_g)``
        (``(u_g, v_g, w_g)`` with ``lateral``) at the new time, m/s. Before the first call
        :meth:`value` gives the ``t = 0`` value."""
        xp = self.xp
        s_u, s_w, l_u, l_w = _scales(xp, self._w20, self._rows, height_m, self._scale)
        v = xp.maximum(airspeed_m_s, MIN_AIRSPEED_M_S)
        r_u, r_w = self.dt_s * (v / l_u), self.dt_s * (v / l_w)
        if self.n > 1 or (r_u, r_w) != self._cache_key:  # one vehicle: the same air, the same numbers
            self._cache_key = (r_u, r_w)
            self._c = self._coefficients(r_u, r_w)
            if self.lateral:  # L_v = L_u
                self._c_v = self._w_form(r_u)
        a_u, g_u, e, er, l11, l21, l22 = self._c
        if self._k >= len(self._noise):  # more steps than planned: the same streams go on
            self._draw(max(self.n_steps, 1024))
        n = self._noise[self._k]
        n0, n1, n2 = (n[0], n[1], n[2]) if self.n == 1 else (n[:, 0], n[:, 1], n[:, 2])
        self.z_u = a_u * self.z_u + g_u * n0
        z1 = e * self.z1 + l11 * n1
        self.z2 = er * self.z1 + e * self.z2 + l21 * n1 + l22 * n2
        self.z1 = z1
        self._sigmas = (s_u, s_w)
        if self.lateral:
            nv = self._noise_v[self._k]
            m1, m2 = (nv[0], nv[1]) if self.n == 1 else (nv[:, 0], nv[:, 1])
            e, er, l11, l21, l22 = self._c_v
            y1 = e * self.y1 + l11 * m1
            self.y2 = er * self.y1 + e * self.y2 + l21 * m1 + l22 * m2
            self.y1 = y1
        self._k += 1
        return self._values(s_u, s_w)

    def _values(self, s_u, s_w) -> tuple:
        u, w = s_u * self.z_u, self._output(s_w, self.z1, self.z2)
        return (u, self._output(s_u, self.y1, self.y2), w) if self.lateral else (u, w)  # sigma_v = sigma_u

    def value(self, height_m=None):
        """``(u_g, w_g)`` (``(u_g, v_g, w_g)`` with ``lateral``) now, m/s (with the intensities
        of the last step, or of ``height_m``)."""
        if height_m is not None or self._sigmas is None:
            s_u, s_w, _, _ = _scales(self.xp, self._w20, self._rows, 0.0 if height_m is None else height_m, self._scale)
        else:
            s_u, s_w = self._sigmas
        return self._values(s_u, s_w)


# --------------------------------------------------------------------------------------------
# the whole wind and its moment


class Wind:
    """The wind of a :class:`WindConfig` (or of several vehicles' configs, over lanes) as the
    flight sees it, one physics step at a time.

    :meth:`sample` gives the air velocity ``(w_x, w_z)`` (m/s, world frame) at the start of a
    step; the loop holds it over the step. :meth:`pitch_moment_n_m` is the aerodynamic moment for
    a pitch, vertical speed and air density (one vehicle).
    """

    def __init__(self, cfg: "WindConfig | Sequence[WindConfig]", *, reference_area_m2: "float | Sequence[float]",
                 dt_s: float, n_steps: int, lateral: bool = False) -> None:
        cfgs = [cfg] if isinstance(cfg, WindConfig) else list(cfg)
        areas = [reference_area_m2] * len(cfgs) if isinstance(reference_area_m2, (int, float)) else list(reference_area_m2)
        self.cfg = cfgs[0]
        self.n, self.xp = len(cfgs), backend(len(cfgs))
        self.half_s = 0.5 * areas[0]
        self._air = _Air(cfgs)
        # the vehicles with turbulence (indices into the lanes) and their Dryden lanes
        self._rough = [i for i, c in enumerate(cfgs) if c.turbulence != "none" and c.turbulence_scale > 0.0]
        self.turbulence = None
        if self._rough:
            pick = [cfgs[i] for i in self._rough]
            if self.n == 1:
                self.turbulence = DrydenTurbulence(pick[0].turbulence, scale=pick[0].turbulence_scale,
                                                   seed=pick[0].seed, dt_s=dt_s, n_steps=n_steps, lateral=lateral)
            else:
                self.turbulence = DrydenTurbulence([c.turbulence for c in pick], scale=[c.turbulence_scale for c in pick],
                                                   seed=[c.seed for c in pick], dt_s=dt_s, n_steps=n_steps,
                                                   lateral=lateral)
        self.lateral = lateral
        self._all_rough = len(self._rough) == self.n
        self._rough_index = np.array(self._rough, dtype=int)
        self._started = False

    def reset(self) -> None:
        if self.turbulence is not None:
            self.turbulence.reset()
        self._started = False

    def _pick(self, x):
        """The turbulent vehicles' lanes of ``x`` (all of them; one vehicle's float where only
        one of several is turbulent, as its Dryden lanes are then floats)."""
        if self._all_rough:
            return x
        if len(self._rough) == 1:
            return float(x[self._rough[0]])
        return x[self._rough_index]

    def sample(self, t_s: float, height_m, vertical_speed_m_s):
        """Air velocity ``(w_x, w_z)`` at the start of the step beginning at ``t_s``, m/s."""
        xp = self.xp
        # Taylor's frozen field moves past at the vehicle's speed relative to the mean wind
        along, _, up = self._air_velocity(t_s, height_m, lambda mean: xp.hypot(mean, vertical_speed_m_s))
        return along, up

    def sample3(self, t_s: float, height_m, velocity_m_s: tuple):
        """The 6-DOF vehicle's air velocity ``(w_x, w_y, w_z)`` (world frame) at the start of the
        step beginning at ``t_s``, m/s, for a vehicle at ``height_m`` moving at ``velocity_m_s``
        (world x, y, z): the steady wind and the horizontal gust towards ``direction_deg``, the
        turbulence's ``u`` along it and ``v`` across it (to its left), ``w`` and a vertical gust up.
        Needs ``lateral=True``."""
        xp = self.xp
        c, s = self._air.cos_dir, self._air.sin_dir
        vx, vy, vz = velocity_m_s

        def airspeed(mean):  # the frozen field moves past at the speed relative to the mean wind
            return xp.sqrt((vx - mean * c) ** 2 + (vy - mean * s) ** 2 + vz * vz)

        along, across, up = self._air_velocity(t_s, height_m, airspeed)
        return along * c - across * s, along * s + across * c, up

    def _air_velocity(self, t_s: float, height_m, airspeed: Callable[[Any], Any]) -> tuple:
        """``(along, across, up)``: the air's velocity along the mean wind's direction, across it
        (None without ``lateral``) and up, m/s; ``airspeed(mean wind)`` is the vehicle's speed
        through the frozen turbulence field."""
        air, xp = self._air, self.xp
        mean = _steady(air, height_m)
        g = _gust(air, t_s)
        along, up = xp.where(air.horizontal, mean + g, mean), xp.where(air.horizontal, 0.0, 0.0 + g)
        across = 0.0 * along if self.lateral else None
        if self.turbulence is not None:
            pick = self._pick
            if self._started:  # the first step starts from the stationary state drawn at t = 0
                gusts = self.turbulence.step(pick(height_m), pick(airspeed(mean)))
            else:
                self._started = True
                gusts = self.turbulence.value(pick(height_m))
            ug, wg = gusts[0], gusts[-1]  # (u, w) or (u, v, w)
            if self._all_rough:
                along, up = along + ug, up + wg
                if self.lateral:
                    across = across + gusts[1]
            else:
                along, up = along.copy(), up.copy()
                along[self._rough_index] += ug
                up[self._rough_index] += wg
                if self.lateral:
                    across = across.copy()
                    across[self._rough_index] += gusts[1]
        return along, across, up

    def pitch_moment_n_m(self, theta_rad: float, vz_m_s: float, wx_m_s: float, wz_m_s: float,
                         rho_kg_m3: float) -> float:
        """Pitch moment (N m, nose-up positive) of the normal force at the centre of pressure."""
        m = self._moment(theta_rad, 0.0 - wx_m_s, vz_m_s - wz_m_s, rho_kg_m3)
        if not self.cfg.still_air_moment:
            m -= self._moment(theta_rad, 0.0, vz_m_s, rho_kg_m3)
        return m

    def _moment(self, theta: float, vx: float, vz: float, rho: float) -> float:
        cfg = self.cfg
        return normal_force_moment_n_m(Scalar, theta, vx, vz, rho, self.half_s, cfg.normal_force_slope_per_rad,
                                       cfg.crossflow_drag_coefficient, cfg.cop_offset_m)


def normal_force_moment_n_m(xp, theta_rad, vx_m_s, vz_m_s, rho_kg_m3, half_area_m2, slope_per_rad,
                            crossflow_cd, cop_offset_m):
    """Pitch moment (N m, nose-up positive) of the normal force at the centre of pressure, for the
    vehicle's velocity ``(vx, vz)`` through the air (world frame), over lanes (:mod:`mpbft_mj.lanes`).

    The normal force is ``-1/2 rho S v_n (C_N_alpha |v_a| + C_c |v_n|)`` with ``v_n``, ``v_a`` the
    velocity's components along body x and the nose (linear lift slope plus crossflow drag)."""
    # body x = (cos t, sin t), nose = (-sin t, cos t) in the world (x, z) plane
    c, s = xp.cos(theta_rad), xp.sin(theta_rad)
    vn = vx_m_s * c + vz_m_s * s
    va = -vx_m_s * s + vz_m_s * c
    normal = -half_area_m2 * rho_kg_m3 * vn * (slope_per_rad * xp.abs(va) + crossflow_cd * xp.abs(vn))
    return cop_offset_m * normal


def normal_force_body_n(xp, body_r, vx_m_s, vy_m_s, vz_m_s, rho_kg_m3, half_area_m2, slope_per_rad, crossflow_cd):
    """The 6-DOF vehicle's normal force in its body axes ``(N_x, N_y)``, N, for its velocity through
    the air ``(vx, vy, vz)`` (world frame), over lanes: :func:`normal_force_moment_n_m`'s force in
    three dimensions. The crossflow is the velocity's part normal to the long axis (body z),
    ``v_n = (v_x, v_y)`` in body axes, and the force opposes it,
    ``-1/2 rho S v_n (C_N_alpha |v_a| + C_c |v_n|)``, which in the pitch plane is the planar force.
    ``body_r``: the body's rotation matrix, row-major (MuJoCo's ``xmat``), nine lanes."""
    return normal_force_of_body_velocity(xp, *to_body(body_r, vx_m_s, vy_m_s, vz_m_s), rho_kg_m3, half_area_m2,
                                         slope_per_rad, crossflow_cd)


def to_body(body_r, vx, vy, vz) -> tuple:
    """A world vector in body axes, ``R^T v``, over lanes (``body_r`` row-major, nine lanes)."""
    return (body_r[0] * vx + body_r[3] * vy + body_r[6] * vz, body_r[1] * vx + body_r[4] * vy + body_r[7] * vz,
            body_r[2] * vx + body_r[5] * vy + body_r[8] * vz)


def normal_force_of_body_velocity(xp, bx, by, bz, rho_kg_m3, half_area_m2, slope_per_rad, crossflow_cd) -> tuple:
    """:func:`normal_force_body_n` of the velocity through the air already in body axes."""
    k = -half_area_m2 * rho_kg_m3 * (slope_per_rad * xp.abs(bz) + crossflow_cd * xp.sqrt(bx * bx + by * by))
    return k * bx, k * by
