"""The air the vehicle flies through, compiled: the US 1976 density, the steady wind profile, the
discrete gust, Dryden turbulence (the laws :mod:`mpbft_mj.physics.wind` documents) and the aerodynamic
normal force.

The density: the ``fluids`` library's US Standard Atmosphere 1976 sampled once on a 10 m grid
(:func:`density_table`) and interpolated linearly by :func:`density` (4e-7 relative, tested
against the library): plain arithmetic in the hot path, which the passive forces call at every
RK4 stage.

The wind of one vehicle is a parameter row (:data:`WIND_P`, from :func:`wind_params`) and a state
row (:data:`WIND_S`: the Dryden filters); :func:`air_velocity` gives the air's velocity over a
physics step from the vehicle's height and velocity at the step's start. The Dryden filters read
their normals from the vehicle's noise streams (drawn ahead by Python, :func:`mpbft_mj.gnc.computer.refill_noise`):
stream ``u``/``w`` is ``PCG64(seed)`` (its first three normals draw the stationary state, then
three per step), the lateral ``v`` stream ``PCG64(SeedSequence(seed).spawn(1)[0])`` (two, then two
per step), so ``u`` and ``w`` are the same with or without ``v``.
"""

from __future__ import annotations

import functools
import math
from typing import Callable

import numpy as np

from ..compiled import law, layout
from ..gnc.laws import maximum

FT_M = 0.3048
KT_M_S = 1852.0 / 3600.0
MIN_AIRSPEED_M_S = 0.5
SQRT3 = math.sqrt(3.0)

#: the density grid's spacing, m
DENSITY_STEP_M = 10.0


@functools.lru_cache(maxsize=1)
def density_table() -> np.ndarray:
    """``rho`` (kg/m^3) of the US 1976 atmosphere every :data:`DENSITY_STEP_M` from 0 to 86 km
    (geometric altitude above mean sea level), from the ``fluids`` library. Read-only."""
    from . import atmosphere

    table = np.array(atmosphere.density_grid(DENSITY_STEP_M))
    table.flags.writeable = False
    return table


@law
def density(table, altitude_msl_m):
    """The air density at a geometric altitude above mean sea level (m), kg/m^3: linear in the
    table, clamped to its ends (and to the bottom for NaN: the diverged state stops the flight)."""
    x = altitude_msl_m * (1.0 / DENSITY_STEP_M)
    if not x > 0.0:
        return table[0]
    last = table.shape[0] - 1
    if x >= last:
        return table[last]
    i = int(x)
    lo = table[i]
    return lo + (table[i + 1] - lo) * (x - i)


def density_lookup(*, step_m: float = 10.0, offset_m: float = 0.0) -> Callable[[float], float]:
    """``rho(altitude_m)`` (kg/m^3) as the flight has it: the compiled lookup
    (:func:`density`) on the library's values every ``step_m`` (10 m, the
    table the flight uses), ``offset_m`` (the site's elevation above MSL, m) added to the argument.

    Linear between the grid's points, clamped to the 0-86 km range (NaN gives the bottom). The
    relative error is below ``dh**2 / 8 * |rho''| / rho = (dh / H)**2 / 8`` for a local scale height
    ``H`` (>= 5.5 km below 86 km): 4e-7 at 10 m (tested against the library).
    """
    from . import atmosphere

    table = np.array(atmosphere.density_grid(float(step_m)))
    if float(step_m) != DENSITY_STEP_M:
        raise ValueError(f"step_m = {step_m!r}: the flight's table has {DENSITY_STEP_M:g} m")
    offset = float(offset_m)

    def rho(altitude_m: float) -> float:
        return float(density(table, float(altitude_m) + offset))

    return rho


# -- the steady wind and the gust -------------------------------------------------------------------

_PROFILES = {"uniform": 0, "power": 1, "log": 2}
W20_KT = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
EXCEEDANCE = {"light": 1e-2, "moderate": 1e-3, "severe": 1e-5}
#: MIL-F-8785C Figure 7: sigma (ft/s) against altitude (ft), as tabulated in JSBSim's FGWinds
FIG7_ALT_FT = (500.0, 1750.0, 3750.0, 7500.0, 15000.0, 25000.0, 35000.0, 45000.0, 55000.0, 65000.0, 75000.0, 80000.0)
FIG7_SIGMA_FT_S = {
    2e-1: (3.2, 2.2, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    1e-1: (4.2, 3.6, 3.3, 1.6, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    1e-2: (6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0),
    1e-3: (8.6, 9.6, 10.6, 10.1, 8.0, 6.6, 5.0, 4.2, 2.7, 0.0, 0.0, 0.0),
    1e-4: (11.8, 13.0, 16.0, 15.1, 11.6, 9.7, 8.1, 8.2, 7.9, 4.9, 3.2, 2.1),
    1e-5: (15.6, 17.6, 23.0, 23.6, 22.1, 20.0, 16.0, 15.1, 12.1, 7.9, 6.2, 5.1),
    1e-6: (18.7, 21.5, 28.4, 30.2, 30.7, 31.0, 25.2, 23.1, 17.5, 10.7, 8.4, 7.2),
}
_N_FIG7 = len(FIG7_ALT_FT)

#: one vehicle's wind: the steady speed (m/s), profile (0 uniform, 1 power, 2 log), reference
#: height (m), shear exponent, roughness length (m), ``ln(h_ref / z0)``; the gust's amplitude
#: (m/s), start and duration (s), 1.0 when horizontal; the direction's cosine and sine (6-DOF);
#: turbulence on (1.0), its W20 (ft/s) and scale; Figure 7's row of sigmas (ft/s) for its intensity
WIND_P = layout("WIND_P", ("speed_m_s", "profile", "h_ref_m", "alpha", "z0_m", "log_ref", "gust_m_s", "gust_t0_s",
                           "gust_len_s", "horizontal", "cos_dir", "sin_dir", "turbulent", "w20_ft_s", "scale",
                           *(f"fig7_{j}" for j in range(_N_FIG7))))
#: one vehicle's Dryden filters: started (1.0 after the first step), the longitudinal state, the
#: vertical filter's pair, the lateral filter's pair
WIND_S = layout("WIND_S", ("started", "z_u", "z1", "z2", "y1", "y2"))


def wind_params(cfg) -> np.ndarray:
    """A vehicle's wind row (:data:`WIND_P`) for an enabled :class:`WindConfig`."""
    row = np.zeros(len(WIND_P))
    row[WIND_P.speed_m_s] = cfg.speed_m_s
    row[WIND_P.profile] = _PROFILES[cfg.profile]
    row[WIND_P.h_ref_m], row[WIND_P.alpha], row[WIND_P.z0_m] = cfg.reference_height_m, cfg.shear_exponent, \
        cfg.roughness_length_m
    row[WIND_P.log_ref] = math.log(cfg.reference_height_m / cfg.roughness_length_m) if cfg.profile == "log" else 1.0
    row[WIND_P.gust_m_s], row[WIND_P.gust_t0_s], row[WIND_P.gust_len_s] = cfg.gust_amplitude_m_s, cfg.gust_start_s, \
        cfg.gust_duration_s
    row[WIND_P.horizontal] = 1.0 if cfg.gust_axis == "horizontal" else 0.0
    row[WIND_P.cos_dir] = math.cos(math.radians(cfg.direction_deg))
    row[WIND_P.sin_dir] = math.sin(math.radians(cfg.direction_deg))
    rough = cfg.turbulence != "none" and cfg.turbulence_scale > 0.0
    row[WIND_P.turbulent] = 1.0 if rough else 0.0
    if rough:
        row[WIND_P.w20_ft_s] = W20_KT[cfg.turbulence] * KT_M_S / FT_M
        row[WIND_P.scale] = cfg.turbulence_scale
        row[WIND_P.fig7_0:WIND_P.fig7_0 + _N_FIG7] = FIG7_SIGMA_FT_S[EXCEEDANCE[cfg.turbulence]]
    return row


def dryden_generators(cfg, lateral: bool) -> list:
    """The Dryden filters' normal streams of a turbulent wind: ``u``/``w``, and ``v`` when lateral."""
    out = [np.random.Generator(np.random.PCG64(cfg.seed))]
    if lateral:
        out.append(np.random.Generator(np.random.PCG64(np.random.SeedSequence(cfg.seed).spawn(1)[0])))
    return out


@law
def steady_m_s(p, height_m):
    """The steady horizontal wind at ``height_m`` above the ground, m/s."""
    w = p[WIND_P.speed_m_s]
    profile = p[WIND_P.profile]
    if w == 0.0 or profile == 0.0:
        return w
    if profile == 1.0:
        return w * math.pow(maximum(height_m, 0.0) / p[WIND_P.h_ref_m], p[WIND_P.alpha])
    z0 = p[WIND_P.z0_m]
    if height_m > z0:
        return w * math.log(height_m / z0) / p[WIND_P.log_ref]
    return 0.0


@law
def gust_m_s(p, t_s):
    """The discrete 1-cos gust at ``t_s`` (MIL-F-8785C 3.7.4 in time), m/s; 0 outside it."""
    a = p[WIND_P.gust_m_s]
    x = (t_s - p[WIND_P.gust_t0_s]) / p[WIND_P.gust_len_s]
    if a == 0.0 or x < 0.0 or x > 1.0:
        return 0.0
    return 0.5 * a * (1.0 - math.cos(2.0 * math.pi * x))


# -- Dryden turbulence -----------------------------------------------------------------------------

@law
def _figure7(p, h_ft):
    """Figure 7's sigma at ``h_ft`` for the vehicle's intensity, ft/s: linear between its
    altitudes, held beyond its ends."""
    base = WIND_P.fig7_0
    if h_ft <= FIG7_ALT_FT[0]:
        return p[base]
    if h_ft >= FIG7_ALT_FT[_N_FIG7 - 1]:
        return p[base + _N_FIG7 - 1]
    i = 1
    while i < _N_FIG7 - 1 and FIG7_ALT_FT[i] <= h_ft:
        i += 1
    a0, a1 = FIG7_ALT_FT[i - 1], FIG7_ALT_FT[i]
    r0, r1 = p[base + i - 1], p[base + i]
    return r0 + (h_ft - a0) / (a1 - a0) * (r1 - r0)


@law
def dryden_scales(p, height_m):
    """``(sigma_u, sigma_w, L_u, L_w)`` in m/s and m at ``height_m`` above the ground (MIL-F-8785C:
    below 1000 ft from W20, above 2000 ft from Figure 7, linear in between), scaled."""
    h = maximum(height_m / FT_M, 10.0)
    w20 = p[WIND_P.w20_ft_s]
    base = 0.177 + 0.000823 * h
    s_w_low = 0.1 * w20
    s_u_low = s_w_low / math.pow(base, 0.4)
    l_u_low = h / math.pow(base, 1.2)
    sigma_hi = _figure7(p, h)
    f = (h - 1000.0) / 1000.0
    l_mid = 1000.0 + f * 750.0
    s_mid = 0.1 * w20 + f * (sigma_hi - 0.1 * w20)
    if h <= 1000.0:
        l_u, l_w, s_u, s_w = l_u_low, h, s_u_low, s_w_low
    elif h <= 2000.0:
        l_u, l_w, s_u, s_w = l_mid, l_mid, s_mid, s_mid
    else:
        l_u, l_w, s_u, s_w = 1750.0, 1750.0, sigma_hi, sigma_hi
    scale = p[WIND_P.scale]
    return scale * s_u * FT_M, scale * s_w * FT_M, l_u * FT_M, l_w * FT_M


@law
def _moments(r):
    """``I_k = int_0^r s^k e^(-2s) ds`` for k = 0, 1, 2: the closed form above r = 1/2, the power
    series below it (summed until its terms fall under 1e-18 of the sum)."""
    if r > 0.5:
        e = math.exp(-2.0 * r)
        return 0.5 * (1.0 - e), 0.25 - 0.25 * e * (2.0 * r + 1.0), 0.25 - 0.25 * e * (2.0 * r * r + 2.0 * r + 1.0)
    out0 = out1 = out2 = 0.0
    r_pow = r
    for k in range(3):
        term, total, j = 1.0, 0.0, 0
        rp = r_pow
        while True:
            add = term * rp / (k + j + 1)
            total = total + add
            j += 1
            term *= -2.0 / j
            rp = rp * r
            if abs(add) < 1e-18 * abs(total) or j > 60:
                break
        if k == 0:
            out0 = total
        elif k == 1:
            out1 = total
        else:
            out2 = total
        r_pow = r_pow * r
    return out0, out1, out2


@law
def _w_form(r):
    """The exact discrete step of a ``w``-form filter at ``r = dt V / L``: its transition ``e``,
    ``e r`` and the Cholesky factor of the integrated noise covariance."""
    e = math.exp(-r)
    i0, i1, i2 = _moments(r)
    l11 = math.sqrt(i0)
    l21 = i1 / l11
    l22 = math.sqrt(maximum(i2 - l21 * l21, 0.0))
    return e, e * r, l11, l21, l22


@law
def _stationary(a, b):
    """The stationary state of a ``w``-form filter from two unit normals."""
    z1 = math.sqrt(0.5) * a
    return z1, 0.5 * z1 + math.sqrt(0.125) * b


@law
def _out(sigma, z1, z2):
    return sigma * (SQRT3 * z1 + (1.0 - SQRT3) * z2)


@law
def dryden(p, s, noise_uw, cur_uw, noise_v, cur_v, lateral, dt_s, height_m, airspeed_m_s):
    """The Dryden gusts ``(u_g, v_g, w_g)`` (m/s; ``v_g`` 0 unless ``lateral``) over the step of
    ``dt_s`` starting now, at ``height_m`` and airspeed ``airspeed_m_s``: the stationary state at
    the first step, then each step the filters advanced by their exact discrete equivalents."""
    s_u, s_w, l_u, l_w = dryden_scales(p, height_m)
    if s[WIND_S.started] == 0.0:  # the stationary state, drawn at t = 0
        s[WIND_S.started] = 1.0
        j = cur_uw[0]
        s[WIND_S.z_u] = noise_uw[j]
        s[WIND_S.z1], s[WIND_S.z2] = _stationary(noise_uw[j + 1], noise_uw[j + 2])
        cur_uw[0] = j + 3
        if lateral:
            j = cur_v[0]
            s[WIND_S.y1], s[WIND_S.y2] = _stationary(noise_v[j], noise_v[j + 1])
            cur_v[0] = j + 2
    else:
        v = maximum(airspeed_m_s, MIN_AIRSPEED_M_S)
        r_u, r_w = dt_s * (v / l_u), dt_s * (v / l_w)
        a_u = math.exp(-r_u)
        g_u = math.sqrt(-math.expm1(-2.0 * r_u))
        e, er, l11, l21, l22 = _w_form(r_w)
        j = cur_uw[0]
        n0, n1, n2 = noise_uw[j], noise_uw[j + 1], noise_uw[j + 2]
        cur_uw[0] = j + 3
        s[WIND_S.z_u] = a_u * s[WIND_S.z_u] + g_u * n0
        z1 = e * s[WIND_S.z1] + l11 * n1
        s[WIND_S.z2] = er * s[WIND_S.z1] + e * s[WIND_S.z2] + l21 * n1 + l22 * n2
        s[WIND_S.z1] = z1
        if lateral:  # L_v = L_u
            e, er, l11, l21, l22 = _w_form(r_u)
            j = cur_v[0]
            m1, m2 = noise_v[j], noise_v[j + 1]
            cur_v[0] = j + 2
            y1 = e * s[WIND_S.y1] + l11 * m1
            s[WIND_S.y2] = er * s[WIND_S.y1] + e * s[WIND_S.y2] + l21 * m1 + l22 * m2
            s[WIND_S.y1] = y1
    u = s_u * s[WIND_S.z_u]
    w = _out(s_w, s[WIND_S.z1], s[WIND_S.z2])
    vg = _out(s_u, s[WIND_S.y1], s[WIND_S.y2]) if lateral else 0.0  # sigma_v = sigma_u
    return u, vg, w


@law
def dryden_normals(steps, lateral):
    """How many normals the Dryden filters read over ``steps`` physics steps (the first one's
    stationary state included): ``(u/w stream, v stream)``."""
    return 3 * steps, (2 * steps if lateral else 0)


@law
def air_velocity_planar(p, s, noise_uw, cur_uw, dt_s, t_s, height_m, vz_m_s):
    """The planar vehicle's air velocity ``(w_x, w_z)`` (m/s, world frame) over the physics step
    starting at ``t_s``: the steady wind (+x) and the gust (horizontal or vertical), and the
    turbulence carried past at the speed relative to the mean wind."""
    mean = steady_m_s(p, height_m)
    g = gust_m_s(p, t_s)
    horizontal = p[WIND_P.horizontal] != 0.0
    along = mean + g if horizontal else mean
    up = 0.0 if horizontal else 0.0 + g
    if p[WIND_P.turbulent] != 0.0:
        ug, _, wg = dryden(p, s, noise_uw, cur_uw, noise_uw, cur_uw, False, dt_s, height_m, math.hypot(mean, vz_m_s))
        along, up = along + ug, up + wg
    return along, up


@law
def air_velocity_3d(p, s, noise_uw, cur_uw, noise_v, cur_v, dt_s, t_s, height_m, vx, vy, vz):
    """The 6-DOF vehicle's air velocity ``(w_x, w_y, w_z)`` (world frame) over the physics step
    starting at ``t_s``: the steady wind and the horizontal gust towards ``direction_deg``,
    turbulence ``u`` along it and ``v`` across it (to its left), ``w`` and a vertical gust up."""
    c, sn = p[WIND_P.cos_dir], p[WIND_P.sin_dir]
    mean = steady_m_s(p, height_m)
    g = gust_m_s(p, t_s)
    horizontal = p[WIND_P.horizontal] != 0.0
    along = mean + g if horizontal else mean
    up = 0.0 if horizontal else 0.0 + g
    across = 0.0 * along
    if p[WIND_P.turbulent] != 0.0:
        airspeed = math.sqrt((vx - mean * c) ** 2 + (vy - mean * sn) ** 2 + vz * vz)
        ug, vg, wg = dryden(p, s, noise_uw, cur_uw, noise_v, cur_v, True, dt_s, height_m, airspeed)
        along, up = along + ug, up + wg
        across = across + vg
    return along * c - across * sn, along * sn + across * c, up


# -- the aerodynamic normal force --------------------------------------------------------------------

@law
def normal_force_moment_n_m(theta_rad, vx_m_s, vz_m_s, rho, half_area_m2, slope_per_rad, crossflow_cd, cop_offset_m):
    """The planar pitch moment (N m, nose-up +) of the normal force at the centre of pressure, for
    the velocity ``(vx, vz)`` through the air (world frame): the normal force
    ``-1/2 rho S v_n (C_N_alpha |v_a| + C_c |v_n|)`` with ``v_n``, ``v_a`` the components along body
    x and the nose."""
    c, s = math.cos(theta_rad), math.sin(theta_rad)
    vn = vx_m_s * c + vz_m_s * s
    va = -vx_m_s * s + vz_m_s * c
    normal = -half_area_m2 * rho * vn * (slope_per_rad * abs(va) + crossflow_cd * abs(vn))
    return cop_offset_m * normal


@law
def normal_force_body(bx, by, bz, rho, half_area_m2, slope_per_rad, crossflow_cd):
    """The 6-DOF normal force in body axes ``(N_x, N_y)``, N, of the velocity through the air in body
    axes: the crossflow ``(v_x, v_y)`` opposed, ``-1/2 rho S v_n (C_N_alpha |v_a| + C_c |v_n|)``."""
    k = -half_area_m2 * rho * (slope_per_rad * abs(bz) + crossflow_cd * math.sqrt(bx * bx + by * by))
    return k * bx, k * by
