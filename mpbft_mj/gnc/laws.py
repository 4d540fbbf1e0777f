"""The attitude and throttle laws, compiled (:func:`mpbft_mj.compiled.law`): the PID of the
paper's Eq. 8-10 and 13, a linear state-space law, and the throttle law.

Each law is one function over a parameter row and a state row of its own (float64 arrays whose
columns are declared below, :data:`PID_P`, :data:`PID_S`, ...), called once per control sample by
the flight computer inside MuJoCo's control callback, and callable from Python and tests alike:
there is no other implementation. ``*_params`` build a law's parameter row from the validated
configuration.

The PID, continuous law with the error ``e = r - y`` (rad) and output ``u`` (rad)::

    u = kp e + ki S + kd (z - f) / tau        S' = e,   tau f' = z - f

``z = e`` (derivative on error, the paper's form) or ``z = -y`` (on measurement). Its input is held
between samples (zero-order hold) and its two states advance by the exact solution over the elapsed
interval ``dt``: ``S += dt e_prev``, ``f += (1 - exp(-dt / tau)) (z_prev - f)``; the filter starts
at the first ``z`` (no start-up kick). With an output limit, ``u`` is clamped, and an interval
whose output was saturated in the direction the error pushed is not integrated (conditional
anti-windup); a downstream actuator that could not follow (``EXT_SAT``, +1 / -1) counts the same.
The caller supplies every sample's time: the law has no clock of its own.
"""

from __future__ import annotations

import math

import numpy as np

from ..compiled import law, layout

#: the PID's parameters: gains (rad per rad, rad/(rad s), rad s/rad; a roll loop's N m per rad),
#: the filter's time constant (s), 1.0 when the derivative acts on the measurement, the output limit
#: (inf: none)
PID_P = layout("PID_P", ("kp", "ki", "kd", "tau_s", "on_measurement", "limit"))
#: the PID's state: started (1.0 after the first sample), the previous sample's time (s), the
#: integral S (rad s), the filter f (rad), the previous error and derivative input (rad), the
#: direction the output was clamped in (+1 / -1 / 0), the actuator's saturation (+1 / -1 / 0), the
#: last terms and output (rad)
PID_S = layout("PID_S", ("started", "t_prev_s", "integral", "filtered", "e_prev", "z_prev", "sat_sign", "ext_sat",
                         "p_term", "i_term", "d_term", "output"))


def pid_params(kp: float, ki: float, kd: float, tau_s: float, on_measurement: bool, limit: float | None) -> np.ndarray:
    """A PID's parameter row (:data:`PID_P`); ``limit`` None: unlimited."""
    row = np.zeros(len(PID_P))
    row[PID_P.kp], row[PID_P.ki], row[PID_P.kd], row[PID_P.tau_s] = kp, ki, kd, tau_s
    row[PID_P.on_measurement] = 1.0 if on_measurement else 0.0
    row[PID_P.limit] = math.inf if limit is None else limit
    return row


@law
def pid_update(p, s, t_s, measurement_rad, setpoint_rad):
    """Advance the PID of parameters ``p`` and state ``s`` to sample time ``t_s`` (s) and return
    its output ``u`` (rad; clamped to the limit)."""
    e = setpoint_rad - measurement_rad
    z = -measurement_rad if p[PID_P.on_measurement] != 0.0 else e
    if s[PID_S.started] == 0.0:
        s[PID_S.filtered] = z
        s[PID_S.started] = 1.0
    else:
        dt = t_s - s[PID_S.t_prev_s]
        alpha = -math.expm1(-dt / p[PID_P.tau_s])
        sat = s[PID_S.sat_sign] if s[PID_S.sat_sign] != 0.0 else s[PID_S.ext_sat]
        hold = sat != 0.0 and sat * s[PID_S.e_prev] > 0.0  # do not integrate what pushed a saturated output
        s[PID_S.integral] = s[PID_S.integral] + (0.0 if hold else dt * s[PID_S.e_prev])
        s[PID_S.filtered] = s[PID_S.filtered] + alpha * (s[PID_S.z_prev] - s[PID_S.filtered])
    s[PID_S.t_prev_s] = t_s
    s[PID_S.e_prev] = e
    s[PID_S.z_prev] = z
    p_term = p[PID_P.kp] * e
    i_term = p[PID_P.ki] * s[PID_S.integral]
    d_term = p[PID_P.kd] * (z - s[PID_S.filtered]) / p[PID_P.tau_s]
    u = p_term + i_term + d_term
    limit = p[PID_P.limit]
    if limit == math.inf:
        s[PID_S.sat_sign] = 0.0
    elif u > limit:
        s[PID_S.sat_sign] = 1.0
        u = limit
    elif u < -limit:
        s[PID_S.sat_sign] = -1.0
        u = -limit
    else:
        s[PID_S.sat_sign] = 0.0
    s[PID_S.p_term], s[PID_S.i_term], s[PID_S.d_term], s[PID_S.output] = p_term, i_term, d_term, u
    return u


# -- a linear state-space law ---------------------------------------------------------------------

#: the most states a state-space law may have here
MAX_STATES = 32


def statespace_params(ad: np.ndarray, bd: np.ndarray, c: np.ndarray, d: float) -> np.ndarray:
    """A discrete state-space law's row: ``n``, then ``Ad`` (n x n, row-major), ``Bd`` (n), ``C``
    (n) and ``D``, padded to :data:`MAX_STATES` (:func:`statespace_step`)."""
    n = ad.shape[0]
    if n > MAX_STATES:
        from ..errors import ConfigError

        raise ConfigError(f"a state-space controller of {n} states: at most {MAX_STATES}")
    row = np.zeros(1 + MAX_STATES * MAX_STATES + 2 * MAX_STATES + 1)
    row[0] = n
    row[1:1 + n * n] = np.asarray(ad, dtype=float).reshape(-1)
    base = 1 + MAX_STATES * MAX_STATES
    row[base:base + n] = np.asarray(bd, dtype=float).reshape(-1)
    row[base + MAX_STATES:base + MAX_STATES + n] = np.asarray(c, dtype=float).reshape(-1)
    row[-1] = float(d)
    return row


#: a state-space law's state row: its ``x`` and as much room again for the next ``x``
STATESPACE_STATE = 2 * MAX_STATES


@law
def statespace_step(p, x, error_rad):
    """One sample of the discrete law ``x+ = Ad x + Bd e``, ``u = C x + D e`` (``e`` the attitude
    error, rad; ``u`` rad): returns ``u`` and advances the state ``x`` (a row of
    :data:`STATESPACE_STATE`) in place."""
    n = int(p[0])
    base = 1 + MAX_STATES * MAX_STATES
    d = p[p.shape[0] - 1]
    if n == 0:
        return d * error_rad
    u = 0.0
    for j in range(n):
        u += p[base + MAX_STATES + j] * x[j]
    u = u + d * error_rad
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += p[1 + i * n + j] * x[j]
        x[MAX_STATES + i] = acc + p[base + i] * error_rad
    for i in range(n):
        x[i] = x[MAX_STATES + i]
    return u


# -- the throttle law -------------------------------------------------------------------------------

THROTTLE_FIXED, THROTTLE_VERTICAL_SPEED, THROTTLE_FLIGHT_COMPUTER = 0, 1, 2
#: the throttle law's parameters: the law (above), the fixed thrust (N), gravity (m/s^2), the
#: vertical-speed loop's gain (1/s), the landing profile's cap, touchdown speed (m/s) and time
#: constant (s), the launch climb rate (m/s), the thrust range (N), 1.0 for a landing
THROTTLE_P = layout("THROTTLE_P", ("law", "fixed_n", "gravity_m_s2", "gain_1_s", "max_descent_m_s",
                                   "touchdown_m_s", "descent_tc_s", "climb_m_s", "min_n", "max_n", "landing"))


def throttle_params(scenario) -> np.ndarray:
    """The throttle law's row of a scenario (:data:`THROTTLE_P`)."""
    e = scenario.engine
    row = np.zeros(len(THROTTLE_P))
    row[THROTTLE_P.law] = {"fixed": THROTTLE_FIXED, "vertical-speed": THROTTLE_VERTICAL_SPEED,
                           "flight-computer": THROTTLE_FLIGHT_COMPUTER}[e.throttle]
    row[THROTTLE_P.fixed_n] = scenario.vehicle.thrust_n
    row[THROTTLE_P.gravity_m_s2] = scenario.sim.gravity_m_s2
    row[THROTTLE_P.gain_1_s] = e.speed_gain_1_s
    row[THROTTLE_P.max_descent_m_s] = e.max_descent_speed_m_s
    row[THROTTLE_P.touchdown_m_s] = e.touchdown_speed_m_s
    row[THROTTLE_P.descent_tc_s] = e.descent_time_constant_s
    row[THROTTLE_P.climb_m_s] = e.climb_rate_m_s
    row[THROTTLE_P.min_n], row[THROTTLE_P.max_n] = e.min_thrust_n, e.max_thrust_n
    row[THROTTLE_P.landing] = 1.0 if scenario.mode == "landing" else 0.0
    return row


@law
def clip(x, lo, hi):
    """``x`` limited to ``[lo, hi]`` with numpy's rules (NaN stays NaN)."""
    return minimum(maximum(x, lo), hi)


@law
def minimum(a, b):
    """numpy's ``minimum`` of two floats: ``b`` unless ``a`` is below it or NaN."""
    return a if (a < b or a != a) else b


@law
def maximum(a, b):
    """numpy's ``maximum`` of two floats: ``b`` unless ``a`` is above it or NaN."""
    return a if (a > b or a != a) else b


@law
def throttle(p, available, mass_kg, vz_m_s, height_feet_m):
    """The thrust for the coming period, N: 0 where the engine cannot burn; the fixed thrust; or
    the vertical-speed loop ``T = m (g + k (v_ref - v))`` within the engine's range, ``v_ref`` the
    landing profile ``-min(v_max, v_touchdown + h_feet / tau)`` or the launch climb rate. (The
    flight computer's own thrust, with ``[engine] throttle = "flight-computer"``, is applied by
    the caller.)"""
    if not available:
        return 0.0
    if p[THROTTLE_P.law] != THROTTLE_VERTICAL_SPEED:
        return p[THROTTLE_P.fixed_n]
    h_feet = maximum(height_feet_m, 0.0)
    v_land = -minimum(p[THROTTLE_P.max_descent_m_s], p[THROTTLE_P.touchdown_m_s] + h_feet / p[THROTTLE_P.descent_tc_s])
    v_ref = v_land if p[THROTTLE_P.landing] != 0.0 else p[THROTTLE_P.climb_m_s]
    return clip(mass_kg * (p[THROTTLE_P.gravity_m_s2] + p[THROTTLE_P.gain_1_s] * (v_ref - vz_m_s)),
                p[THROTTLE_P.min_n], p[THROTTLE_P.max_n])
