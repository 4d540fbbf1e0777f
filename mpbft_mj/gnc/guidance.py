"""The 6-DOF landing guidance, compiled (:func:`mpbft_mj.compiled.law`): an outer loop that steers the
centre of mass over the pad by commanding the attitude the attitude loops then hold, and the
vertical profile the throttle follows. Configured by ``[guidance]``
(:class:`mpbft_mj.config.guidance.GuidanceConfig`); called once per control sample by the flight
computer (:mod:`.computer`), before its sensor stage, and callable from Python and tests alike.

**Horizontal** (each of x and y; ``p`` the centre of mass relative to the pad, ``v`` its velocity,
both true: the navigation is taken as perfect, the attitude sensor model applies to the attitude
loops underneath)::

    v_cmd = -k_p p                          limited to |v_cmd| <= v_max (as a vector)
    a_cmd = k_v (v_cmd - v) + k_i I,        I' = v_cmd - v
    a_cmd limited to |a_cmd| <= g tan(tilt_limit) (as a vector; I is not integrated while the
    limit holds and the error pushes further out: conditional anti-windup)

The integral is what holds the vehicle over the pad in a steady wind. In the linear range this is
a PID on the position error, ``a = -(k_v k_p + k_i) p - k_v v - k_i k_p \\int p``; closed around
the attitude loop, it is the loop :mod:`mpbft_mj.linear.guidance` analyses (its margins are
``mpbft linear``'s).

**Attitude**: the tilt vector ``tau`` (the long axis' horizontal part) that gives ``a_cmd``, from
``a = G tau - (k_n / m) v`` (:func:`tilt_gain_m_s2`: the thrust, the axial drag and the normal
force's slope at the airspeed; above about 40 m/s ``G < 0``, a tilt pushes the other way), its
length within ``sin(tilt_limit)`` (``terminal_tilt_limit_deg`` in the last metres:
:func:`tilt_limit_rad`), moving at most at ``max_tilt_rate_deg_s`` (from the vertical at the start:
a jump in the command would kick the attitude PID's derivative), plus the attitude trim
(:func:`shape_tilt`); as the package's Euler angles (pitch about -y, then yaw about the pitched x),
``theta_ref = atan2(-tau_x, n_z)``, ``psi_ref = asin(-tau_y)``; roll is held at 0.

**The last metres** (:func:`vertical_reference`): below twice ``hold_height_m`` the feet are kept
above it until the centre of mass is over the pad (within ``hold_radius_m``, slower than
``hold_speed_m_s``). After ``hold_max_s``, or once the propellant left is no more than the
descent's reserve (:func:`propellant_short`), a vehicle not over the pad stops where it is: the
position loop's speed command becomes zero, and the feet come down once it is slower than
``hold_speed_m_s``, or ``hold_max_s / 4`` later at the latest. It lands off the pad, upright and
slow, rather than sliding in.

**Vertical** (``h`` the feet's height above the pad): the reference sink rate is the least of the
cap, a constant-deceleration braking curve and a final exponential approach::

    v_ref(h) = -min(v_max_descent, sqrt(v_td^2 + 2 a_b h), v_td + h / tau)

(``[engine]`` ``max_descent_speed_m_s``, ``touchdown_speed_m_s``, ``descent_time_constant_s``;
``[guidance]`` ``braking_deceleration_m_s2``): from the cap the vehicle brakes at ``a_b`` until the
exponential approach is the slower, which brings it down to ``v_td`` at the pad with time constant
``tau`` (the hold aside). The thrust is the vertical-speed loop's over the actual tilt,
``T = m (g + k (v_ref - v_z)) / cos(tilt)`` (``cos(tilt)`` no lower than ``cos(tilt_limit)``), within
the engine's range.
"""

from __future__ import annotations

import math

import numpy as np

from ..compiled import law, layout
from .laws import clip, maximum, minimum

#: the guidance's parameters: the pad (m, world), the gains (1/s, 1/s, 1/s^2), the speed limit
#: (m/s), the tilt limit (rad), gravity (m/s^2), the profile's braking deceleration (m/s^2), cap,
#: touchdown speed (m/s) and time constant (s), the vertical-speed gain (1/s), the thrust range (N),
#: 1.0 where the vehicle's own motion meets aerodynamic forces (``simulation.drag``), half its
#: reference area (m^2), its normal-force slope (per rad) and axial drag coefficient, the terminal
#: phase's tilt limit (rad) and the feet's height below which it holds whole (m), the commanded
#: tilt's rate limit (rad/s), the control period (s), the attitude trim's gain (1/s) and its limit
#: (of the tilt vector's length), the hold's height (m), the radius (m) and horizontal speed (m/s)
#: that clear it, the longest it holds (s), the vehicle's dry mass (kg), the exhaust speed ``isp g0``
#: (m/s; 0: the mass is constant) and the descent's time from the hold (s)
GD_P = layout("GD_P", ("pad_x_m", "pad_y_m", "kp_1_s", "kv_1_s", "ki_1_s2", "v_max_m_s", "tilt_max_rad",
                       "gravity_m_s2", "brake_m_s2", "max_descent_m_s", "touchdown_m_s", "descent_tc_s",
                       "speed_gain_1_s", "min_n", "max_n", "aero", "half_area_m2", "slope_per_rad", "drag_coefficient",
                       "terminal_tilt_rad", "terminal_height_m", "tilt_rate_rad_s", "period_s", "trim_gain_1_s",
                       "trim_max", "hold_height_m", "hold_radius_m", "hold_speed_m_s", "hold_max_s", "dry_mass_kg",
                       "exhaust_m_s", "descent_s"))
#: its state: started (1.0 after the first sample), the previous sample's time (s), the speed
#: error's integral (m), the previous speed error (m/s), the acceleration command (m/s^2), 1.0
#: while the tilt limit held, the references it gave (rad), and the acceleration per unit of
#: tilt it reckoned with (``G``, m/s^2), the commanded tilt as an angle vector (rad: its direction
#: the long axis' horizontal part's, its length the tilt), the attitude trim (of the tilt vector),
#: 1.0 once the hold is cleared, the vertical speed the throttle is to follow (m/s, up +), when the
#: hold began (s; -1 before), 1.0 once it gave up on the pad (the vehicle stops where it is), and
#: when it did (s)
GD_S = layout("GD_S", ("started", "t_prev_s", "int_x_m", "int_y_m", "ev_x_m_s", "ev_y_m_s", "ax_m_s2", "ay_m_s2",
                       "limited", "theta_ref_rad", "psi_ref_rad", "gain_m_s2", "tilt_x", "tilt_y", "trim_x",
                       "trim_y", "cleared", "v_ref_m_s", "hold_start_s", "stopped", "stop_start_s"))


def guidance_params(scenario) -> np.ndarray:
    """The guidance's row of a scenario (:data:`GD_P`)."""
    g, e, td = scenario.guidance, scenario.engine, scenario.touchdown
    row = np.zeros(len(GD_P))
    row[GD_P.pad_x_m], row[GD_P.pad_y_m] = td.pad_x_m, td.pad_y_m
    row[GD_P.kp_1_s], row[GD_P.kv_1_s], row[GD_P.ki_1_s2] = g.position_gain_1_s, g.velocity_gain_1_s, \
        g.velocity_integral_gain_1_s2
    row[GD_P.v_max_m_s], row[GD_P.tilt_max_rad] = g.max_horizontal_speed_m_s, math.radians(g.tilt_limit_deg)
    row[GD_P.gravity_m_s2], row[GD_P.brake_m_s2] = scenario.sim.gravity_m_s2, g.braking_deceleration_m_s2
    row[GD_P.max_descent_m_s], row[GD_P.touchdown_m_s] = e.max_descent_speed_m_s, e.touchdown_speed_m_s
    row[GD_P.descent_tc_s], row[GD_P.speed_gain_1_s] = e.descent_time_constant_s, e.speed_gain_1_s
    row[GD_P.min_n], row[GD_P.max_n] = e.min_thrust_n, e.max_thrust_n
    row[GD_P.aero] = 1.0 if scenario.sim.drag else 0.0
    row[GD_P.half_area_m2] = 0.5 * scenario.vehicle.reference_area_m2
    row[GD_P.slope_per_rad], row[GD_P.drag_coefficient] = scenario.wind.normal_force_slope_per_rad, \
        scenario.vehicle.drag_coefficient
    row[GD_P.terminal_tilt_rad] = min(math.radians(g.terminal_tilt_limit_deg), row[GD_P.tilt_max_rad])
    row[GD_P.terminal_height_m] = g.terminal_height_m
    row[GD_P.tilt_rate_rad_s] = math.radians(g.max_tilt_rate_deg_s)
    row[GD_P.period_s] = scenario.sim.control_period_s
    # the trim on the ideal torque only: it excites the thrust-force gimbal's lightly damped nozzle mode
    row[GD_P.trim_gain_1_s] = g.attitude_trim_gain_1_s if scenario.sim.gimbal == "ideal-torque" else 0.0
    row[GD_P.trim_max] = math.sin(math.radians(g.attitude_trim_limit_deg))
    row[GD_P.hold_height_m], row[GD_P.hold_radius_m] = g.hold_height_m, g.hold_radius_m
    row[GD_P.hold_speed_m_s], row[GD_P.hold_max_s] = g.hold_speed_m_s, g.hold_max_s
    row[GD_P.dry_mass_kg], row[GD_P.exhaust_m_s] = scenario.dry_mass_kg, e.exhaust_speed_m_s
    row[GD_P.descent_s] = hold_descent_s(g.hold_height_m, e.touchdown_speed_m_s, e.descent_time_constant_s)
    return row


def hold_descent_s(hold_height_m: float, touchdown_m_s: float, descent_tc_s: float) -> float:
    """The descent's time from the hold's height to the pad on the final approach
    ``dh/dt = -(v_td + h / tau)``: ``tau ln(1 + h_hold / (tau v_td))``, s."""
    return descent_tc_s * math.log1p(hold_height_m / (descent_tc_s * touchdown_m_s))


#: the longest a vehicle that gave up on the pad waits to be slow before it comes down, as a share of
#: ``hold_max_s``
STOP_SHARE = 0.25


@law
def propellant_short(p, mass_kg):
    """Whether the propellant left (``mass_kg`` less the dry mass) is no more than the reserve the
    descent from the hold needs: hovering's burn ``m g / (isp g0)`` over the descent's time and the
    longest stop (``STOP_SHARE hold_max_s``). Never, with a constant mass."""
    if p[GD_P.exhaust_m_s] <= 0.0:
        return False
    burn_kg_s = mass_kg * p[GD_P.gravity_m_s2] / p[GD_P.exhaust_m_s]
    return mass_kg - p[GD_P.dry_mass_kg] <= burn_kg_s * (p[GD_P.descent_s] + STOP_SHARE * p[GD_P.hold_max_s])


@law
def tilt_limit_rad(p, height_feet_m):
    """The tilt limit at the feet's height (m): the terminal limit below ``terminal_height_m``, the
    whole limit above twice that, linear in between."""
    h0 = p[GD_P.terminal_height_m]
    if h0 <= 0.0 or height_feet_m >= 2.0 * h0:
        return p[GD_P.tilt_max_rad]
    f = maximum(height_feet_m - h0, 0.0) / h0
    return p[GD_P.terminal_tilt_rad] + f * (p[GD_P.tilt_max_rad] - p[GD_P.terminal_tilt_rad])


#: below this acceleration per unit of tilt (a fraction of g), where the thrust and the aerodynamic
#: normal force cancel, the inversion ``1 / G`` becomes ``G / eps^2``: the tilt's command fades
#: through ``G = 0`` instead of growing without bound, and the integral is held
REGULARISATION_G = 0.25


@law
def tilt_gain_m_s2(p, thrust_n, mass_kg, rho_kg_m3, speed_m_s):
    """``G``: the horizontal acceleration per unit of tilt (m/s^2), and ``k_n / m`` (1/s), the
    aerodynamic damping of horizontal motion: ``G = (T + D - k_n V) / m`` with the axial drag
    ``D = 1/2 rho S C_D V^2`` and ``k_n = 1/2 rho S C_N_alpha V`` (the normal force's slope at
    speed ``V`` through still air; :func:`guide`)."""
    if p[GD_P.aero] == 0.0:
        return thrust_n / mass_kg, 0.0
    q_s = p[GD_P.half_area_m2] * rho_kg_m3 * speed_m_s
    kn = q_s * p[GD_P.slope_per_rad]
    drag = q_s * p[GD_P.drag_coefficient] * speed_m_s
    return (thrust_n + drag - kn * speed_m_s) / mass_kg, kn / mass_kg


@law
def shape_tilt(p, s, tx, ty, dt, bx, by, saturated):
    """The commanded tilt vector ``(tx, ty)`` (the long axis' horizontal part) rate limited, as an
    angle vector, over ``dt`` (s) from the last one (from the vertical at the start), then trimmed:
    the trim integrates, at ``trim_gain_1_s``, the last command's difference from the flown tilt
    ``(bx, by)`` and is added to the command (within its limit), so that the attitude loop's steady
    error (its integral is slow) does not become a steady sideways force; not while a gimbal servo
    is at its limit (``saturated``: the attitude could not follow, and the trim would wind up)."""
    t = math.hypot(tx, ty)
    wx, wy = (tx * math.asin(t) / t, ty * math.asin(t) / t) if t > 0.0 else (0.0, 0.0)
    step = p[GD_P.tilt_rate_rad_s] * dt
    mx, my = wx - s[GD_S.tilt_x], wy - s[GD_S.tilt_y]
    moved = math.hypot(mx, my)
    if moved > step:
        wx, wy = s[GD_S.tilt_x] + mx * step / moved, s[GD_S.tilt_y] + my * step / moved
        s[GD_S.limited] = 1.0
        w = math.hypot(wx, wy)
        tx, ty = (wx * math.sin(w) / w, wy * math.sin(w) / w) if w > 0.0 else (0.0, 0.0)
    if p[GD_P.trim_gain_1_s] > 0.0 and not saturated:  # the last command (untrimmed) against the tilt flown now
        w = math.hypot(s[GD_S.tilt_x], s[GD_S.tilt_y])
        px, py = (s[GD_S.tilt_x] * math.sin(w) / w, s[GD_S.tilt_y] * math.sin(w) / w) if w > 0.0 else (0.0, 0.0)
        cx = s[GD_S.trim_x] + p[GD_P.trim_gain_1_s] * dt * (px - bx)
        cy = s[GD_S.trim_y] + p[GD_P.trim_gain_1_s] * dt * (py - by)
        c = math.hypot(cx, cy)
        if c > p[GD_P.trim_max]:
            cx, cy = cx * p[GD_P.trim_max] / c, cy * p[GD_P.trim_max] / c
        s[GD_S.trim_x], s[GD_S.trim_y] = cx, cy
    s[GD_S.tilt_x], s[GD_S.tilt_y] = wx, wy
    ox, oy = tx + s[GD_S.trim_x], ty + s[GD_S.trim_y]
    o = math.hypot(ox, oy)
    if o > 0.99:
        ox, oy = ox * 0.99 / o, oy * 0.99 / o
    return ox, oy


@law
def guide(p, s, t_s, x_m, y_m, vx_m_s, vy_m_s, vz_m_s, thrust_n, mass_kg, rho_kg_m3, height_feet_m, bx, by,
          saturated):
    """Advance the guidance of parameters ``p`` and state ``s`` to sample time ``t_s`` (s) for the
    centre of mass at ``(x, y)`` (m, world) moving at ``(vx, vy, vz)`` (m/s), under the thrust
    decided at the last sample (N), of mass (kg), in air of density (kg/m^3), the feet at a height
    (m), the long axis' horizontal part ``(bx, by)`` (the tilt flown), True while a gimbal servo is
    at its limit; returns the commanded pitch and yaw (rad) and leaves the acceleration command in
    ``s``."""
    ex, ey = x_m - p[GD_P.pad_x_m], y_m - p[GD_P.pad_y_m]
    if s[GD_S.started] == 0.0:
        s[GD_S.hold_start_s] = -1.0
    vertical_reference(p, s, t_s, height_feet_m, math.hypot(ex, ey), math.hypot(vx_m_s, vy_m_s), mass_kg)
    kp = 0.0 if s[GD_S.stopped] != 0.0 else p[GD_P.kp_1_s]  # gave up on the pad: stop where it is
    vcx, vcy = -kp * ex, -kp * ey
    vc = math.hypot(vcx, vcy)
    if vc > p[GD_P.v_max_m_s]:
        scale = p[GD_P.v_max_m_s] / vc
        vcx, vcy = vcx * scale, vcy * scale
    evx, evy = vcx - vx_m_s, vcy - vy_m_s
    g = p[GD_P.gravity_m_s2]
    speed = math.sqrt(vx_m_s * vx_m_s + vy_m_s * vy_m_s + vz_m_s * vz_m_s)
    gain, damping = tilt_gain_m_s2(p, thrust_n, mass_kg, rho_kg_m3, speed)
    eps = REGULARISATION_G * g
    dt_prev = t_s - s[GD_S.t_prev_s]
    if s[GD_S.started] != 0.0:  # the integral over the interval since the last sample (its error held: ZOH)
        pushing = s[GD_S.ev_x_m_s] * s[GD_S.ax_m_s2] + s[GD_S.ev_y_m_s] * s[GD_S.ay_m_s2] > 0.0
        if abs(s[GD_S.gain_m_s2]) >= eps and not (s[GD_S.limited] != 0.0 and pushing):
            s[GD_S.int_x_m] = s[GD_S.int_x_m] + dt_prev * s[GD_S.ev_x_m_s]
            s[GD_S.int_y_m] = s[GD_S.int_y_m] + dt_prev * s[GD_S.ev_y_m_s]
    started = s[GD_S.started] != 0.0
    s[GD_S.started], s[GD_S.t_prev_s], s[GD_S.ev_x_m_s], s[GD_S.ev_y_m_s] = 1.0, t_s, evx, evy
    kv, ki = p[GD_P.kv_1_s], p[GD_P.ki_1_s2]
    ax, ay = kv * evx + ki * s[GD_S.int_x_m], kv * evy + ki * s[GD_S.int_y_m]
    tilt_max = tilt_limit_rad(p, height_feet_m)
    a_max = g * math.tan(tilt_max)
    a = math.hypot(ax, ay)
    s[GD_S.limited] = 0.0
    if a > a_max:
        ax, ay = ax * a_max / a, ay * a_max / a
        s[GD_S.limited] = 1.0
    s[GD_S.ax_m_s2], s[GD_S.ay_m_s2], s[GD_S.gain_m_s2] = ax, ay, gain
    # the tilt vector (the long axis' horizontal part) that gives a_cmd: a = G tau - (k_n / m) v_h
    inv = 1.0 / gain if abs(gain) >= eps else gain / (eps * eps)  # fading through G = 0, continuous at |G| = eps
    tx, ty = (ax + damping * vx_m_s) * inv, (ay + damping * vy_m_s) * inv
    t_max = math.sin(tilt_max)
    t = math.hypot(tx, ty)
    if t > t_max:
        tx, ty = tx * t_max / t, ty * t_max / t
        s[GD_S.limited] = 1.0
    tx, ty = shape_tilt(p, s, tx, ty, dt_prev if started else p[GD_P.period_s], bx, by, saturated)
    nz = math.sqrt(1.0 - tx * tx - ty * ty)
    theta, psi = math.atan2(-tx, nz), math.asin(-ty)
    s[GD_S.theta_ref_rad], s[GD_S.psi_ref_rad] = theta, psi
    return theta, psi


@law
def profile_speed_m_s(height_feet_m, max_descent_m_s, touchdown_m_s, descent_tc_s, brake_m_s2):
    """The descent profile's sink rate at the feet's height ``h`` (m, clamped at 0), m/s (> 0):
    ``min(v_max, sqrt(v_td^2 + 2 a_b h), v_td + h / tau)``."""
    h = maximum(height_feet_m, 0.0)
    braking = math.sqrt(touchdown_m_s * touchdown_m_s + 2.0 * brake_m_s2 * h)
    return minimum(minimum(max_descent_m_s, braking), touchdown_m_s + h / descent_tc_s)


@law
def vertical_reference(p, s, t_s, height_feet_m, distance_m, speed_h_m_s, mass_kg):
    """The vertical speed to follow, m/s (up +), into ``s``: the profile's; in the last
    ``2 hold_height_m`` until the hold is cleared, no lower than ``hold_height_m``:
    ``max(-v_profile, -0.5 (h - h_hold))``, at most 1 m/s up. The hold is cleared once the centre of
    mass is within ``hold_radius_m`` of the pad and slower than ``hold_speed_m_s`` across it. After
    ``hold_max_s``, or with the propellant short (:func:`propellant_short`), it gives up on the pad
    (``s`` says ``stopped``: :func:`guide` then commands no speed), and is cleared once slower than
    ``hold_speed_m_s``, or ``hold_max_s / 4`` later."""
    v_ref = -profile_speed_m_s(height_feet_m, p[GD_P.max_descent_m_s], p[GD_P.touchdown_m_s], p[GD_P.descent_tc_s],
                               p[GD_P.brake_m_s2])
    hold = p[GD_P.hold_height_m]
    if hold > 0.0 and s[GD_S.cleared] == 0.0 and height_feet_m < 2.0 * hold:
        if s[GD_S.hold_start_s] < 0.0:
            s[GD_S.hold_start_s] = t_s
        slow = speed_h_m_s <= p[GD_P.hold_speed_m_s]
        if s[GD_S.stopped] == 0.0:
            if distance_m <= p[GD_P.hold_radius_m] and slow:
                s[GD_S.cleared] = 1.0
            elif t_s - s[GD_S.hold_start_s] >= p[GD_P.hold_max_s] or propellant_short(p, mass_kg):
                s[GD_S.stopped], s[GD_S.stop_start_s] = 1.0, t_s
        if s[GD_S.stopped] != 0.0 and (slow or t_s - s[GD_S.stop_start_s] >= STOP_SHARE * p[GD_P.hold_max_s]):
            s[GD_S.cleared] = 1.0
        if s[GD_S.cleared] == 0.0:
            v_ref = minimum(maximum(v_ref, -HOLD_GAIN_1_S * (height_feet_m - hold)), 1.0)
    s[GD_S.v_ref_m_s] = v_ref
    return v_ref


#: how fast the hold closes on its height, 1/s
HOLD_GAIN_1_S = 0.5


@law
def guided_thrust(p, s, available, mass_kg, vz_m_s, tilt_cos):
    """The thrust for the coming period, N (0 where the engine cannot burn): the vertical-speed loop
    on the guidance's vertical reference (:func:`vertical_reference`, in ``s``), over the tilt's
    cosine ``tilt_cos`` (no lower than the tilt limit's)."""
    if not available:
        return 0.0
    v_ref = s[GD_S.v_ref_m_s]
    c = maximum(tilt_cos, math.cos(p[GD_P.tilt_max_rad]))
    demand = mass_kg * (p[GD_P.gravity_m_s2] + p[GD_P.speed_gain_1_s] * (v_ref - vz_m_s)) / c
    return clip(demand, p[GD_P.min_n], p[GD_P.max_n])


# -- what it can reach, asked before a flight ---------------------------------------------------

def descent_time_s(scenario) -> float:
    """How long the descent takes along the profile (:func:`profile_speed_m_s`), s: falling from
    the start until it meets the profile, then on it (steps of 0.05 s; the run's length at most)."""
    e, gd = scenario.engine, scenario.guidance
    h = scenario.initial.altitude_m
    v = max(-scenario.initial.vertical_speed_m_s, 0.0)
    t, dt = 0.0, 0.05
    while h > 0.0 and t < scenario.sim.duration_s:
        target = float(profile_speed_m_s(h, e.max_descent_speed_m_s, e.touchdown_speed_m_s, e.descent_time_constant_s,
                                         gd.braking_deceleration_m_s2))
        v = target if v > target else v + scenario.sim.gravity_m_s2 * dt
        h -= v * dt
        t += dt
    return t


def offset_and_reach_m(scenario) -> tuple[float, float]:
    """The horizontal distance the vehicle must cover to stop over the pad, m, and how far it can go
    and stop in the descent's time, m.

    The acceleration is the tilt limit's, ``a = g tan(tilt_limit)``. The initial speed ``v0`` is
    cancelled first: the distance to cover is ``|p0 + v0 |v0| / (2 a)|`` (``p0`` from the pad) and
    the time left ``T = t_descent - |v0| / a - 4 / k_p`` (the last term: the position loop's
    settling). In ``T``, from rest to rest, the vehicle covers ``a T^2 / 4``, or ``v_max (T - v_max
    / a)`` once it reaches the speed limit ``v_max``."""
    i, gd, td = scenario.initial, scenario.guidance, scenario.touchdown
    a = scenario.sim.gravity_m_s2 * math.tan(math.radians(gd.tilt_limit_deg))
    speed = math.hypot(i.vx_m_s, i.vy_m_s)
    offset = math.hypot(i.x_m - td.pad_x_m + i.vx_m_s * speed / (2.0 * a),
                        i.y_m - td.pad_y_m + i.vy_m_s * speed / (2.0 * a))
    t = descent_time_s(scenario) - speed / a - 4.0 / gd.position_gain_1_s
    if t <= 0.0:
        return offset, 0.0
    vmax = gd.max_horizontal_speed_m_s
    return offset, (a * t * t / 4.0 if t <= 2.0 * vmax / a else vmax * (t - vmax / a))


def check_reach(scenario) -> None:
    """A :class:`~mpbft_mj.errors.ConfigError` (one line) where a guided landing starts beyond the
    vehicle's reach (:func:`offset_and_reach_m`); asked of a single flight test before it flies
    (a campaign's sample that cannot make the pad is a failed landing in its table)."""
    if not scenario.guidance.active(scenario):
        return
    offset, reach = offset_and_reach_m(scenario)
    if offset > reach:
        from ..config import brief
        from ..errors import ConfigError

        i, gd = scenario.initial, scenario.guidance
        raise ConfigError(
            f"initial.x_m, y_m, vx_m_s, vy_m_s = {brief(i.x_m)}, {brief(i.y_m)}, {brief(i.vx_m_s)}, {brief(i.vy_m_s)}: "
            f"the vehicle would have to cover {offset:.4g} m to stop over the pad, beyond its reach of {reach:.4g} m "
            f"in this descent (guidance.tilt_limit_deg = {gd.tilt_limit_deg:g}, max_horizontal_speed_m_s = "
            f"{gd.max_horizontal_speed_m_s:g}); valid: a smaller offset or speed, or a higher start")
