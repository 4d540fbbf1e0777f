"""Describing-function estimates of the limit cycles that an actuator's rate and position limits
can sustain in the attitude loop (what the linear model cannot see).

Harmonic balance: a sinusoid ``u = A sin(w t)`` into the nonlinearity comes out with a first
harmonic ``N(A, w) A``; a self-sustained oscillation needs ``N(A, w) L(j w) = -1``, where ``L`` is
the rest of the loop (controller, the actuator's linear lag or servo and its delay, plant;
:func:`mpbft_mj.linear.loop_tf`). Two nonlinearities, each alone:

Rate limit ``R`` (the actuator's ``rate_limit_deg_s``; the output moves toward its input at most
``R`` per second, as :func:`mpbft_mj.gnc.devices.actuator_update` does). Its describing function depends on
``A`` and ``w`` only through ``rho = R / (A w)`` (time scaled by ``w``, amplitude by ``A``): 1 for
``rho >= 1`` (the input never outruns the limit), and ``-> (4 rho / pi) e^{-j pi/2}`` as the
output becomes a triangle wave slewing at ``R`` (peak to peak ``pi R / w``). :func:`rate_limit_df`
tabulates it from a fine simulation of the normalised limiter (its phase runs monotonically from
0 to -90 deg as ``rho`` falls), so ``N L = -1`` becomes one equation in ``w``.

Position limit ``a`` (``position_limit_deg``): the saturation's real describing function
``N(A) = (2/pi) (asin(a/A) + (a/A) sqrt(1 - (a/A)^2))`` in (0, 1], so a limit cycle needs the loop's
phase to cross -180 deg with ``|L| >= 1`` there (then ``N(A) = 1/|L|``). The paper's loop never
crosses -180 deg (infinite gain margin): saturation alone predicts none.

Limits of the estimate, stated with every result: the first harmonic only; the plant is the
linear one (small pitch angles: a predicted swing of tens of degrees is beyond it); and near the
plant's lightly damped resonance the pitch amplitude ``|P S| |N| A`` changes steeply with the
frequency, so the frequency and the gimbal's swing are the robust predictions, the pitch swing
an order of magnitude. ``tests/test_describing.py`` checks them against MuJoCo flights.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from .. import linear
from ..config import Scenario


def _simulate() -> tuple[np.ndarray, np.ndarray]:
    """``(rho, N)`` for the normalised rate limiter: input ``sin(tau)``, output moving toward it by at
    most ``rho dtau`` per step, 8192 steps per period, the fundamental of the sixth period (the
    first ones carry the start-up transient)."""
    rho = np.concatenate([np.geomspace(1e-3, 0.999, 700), [1.0]])
    m = 8192
    dtau = 2.0 * math.pi / m
    tau = np.arange(1, 6 * m + 1) * dtau
    x = np.sin(tau)
    # start each lane on its periodic orbit where one is known, so the fundamental is the steady
    # one: in the slewing regime the output rises from its minimum -pi rho/2, reached when the
    # input passes it (tau = -asin(pi rho / 2)); elsewhere the start-up dies out within a period
    slewing = math.pi * rho / 2.0 < 1.0
    y = np.where(slewing, -math.pi * rho / 2.0 + rho * np.arcsin(np.minimum(math.pi * rho / 2.0, 1.0)), 0.0)
    step = rho * dtau
    last = np.empty((m, rho.size))
    for k in range(x.size):
        y = y + np.clip(x[k] - y, -step, step)
        if k >= 5 * m:
            last[k - 5 * m] = y
    ph = tau[5 * m:]
    b1 = 2.0 / m * (np.sin(ph) @ last)
    a1 = 2.0 / m * (np.cos(ph) @ last)
    return rho, b1 + 1j * a1


@functools.lru_cache(maxsize=1)
def _rate_table() -> tuple[np.ndarray, np.ndarray]:
    """``(rho, N)`` of the rate limiter from 1e-9 to 1."""
    rho, n = _simulated_table()
    b1, a1 = n.real, n.imag
    # Up to rho = 0.45 the closed form of the slewing regime (the output a triangle wave that meets
    # the input once per half period): (4 rho / pi) e^{-j acos(pi rho / 2)}; the simulated table
    # equals it to 1e-3 from rho = 0.02 on and would only add its own discretisation below
    # (tests/test_describing.py). The simulated table above, where the output follows the input
    # for part of each period.
    small = np.geomspace(1e-9, CLOSED_FORM_RHO, 200)
    closed = 4.0 * small / math.pi * np.exp(-1j * np.arccos(math.pi * small / 2.0))
    keep = rho > CLOSED_FORM_RHO
    return np.concatenate([small, rho[keep]]), np.concatenate([closed, (b1 + 1j * a1)[keep]])


#: below this rho the rate limiter's describing function is the closed form of the slewing regime
CLOSED_FORM_RHO = 0.45


@functools.lru_cache(maxsize=1)
def _simulated_table() -> tuple[np.ndarray, np.ndarray]:
    """The simulated part alone (for tests): ``(rho, N)`` over the whole simulated range."""
    return _simulate()


def rate_limit_df(rho: float) -> complex:
    """The rate limiter's describing function at ``rho = R / (A w)`` (interpolated in the table
    of :func:`_rate_table` on magnitude and phase; 1 for ``rho >= 1``)."""
    return complex(rate_limit_dfs(np.array([rho], dtype=float))[0])


def rate_limit_dfs(rho: np.ndarray) -> np.ndarray:
    """:func:`rate_limit_df` over an array of ``rho``."""
    rho = np.asarray(rho, dtype=float)
    out = np.ones(rho.shape, dtype=complex)
    small = rho <= CLOSED_FORM_RHO
    out[small] = 4.0 * rho[small] / math.pi * np.exp(-1j * np.arccos(math.pi * rho[small] / 2.0))
    mid = ~small & (rho < 1.0)
    if mid.any():
        r, n = _rate_table()
        lr = np.log(rho[mid])
        out[mid] = np.interp(lr, np.log(r), np.abs(n)) * np.exp(1j * np.interp(lr, np.log(r), np.unwrap(np.angle(n))))
    return out


def saturation_df(limit: float, amplitude: float) -> float:
    """The saturation's describing function for an input of ``amplitude`` (same units as ``limit``)."""
    if amplitude <= limit:
        return 1.0
    s = limit / amplitude
    return (2.0 / math.pi) * (math.asin(s) + s * math.sqrt(1.0 - s * s))


#: beyond this pitch amplitude the linear plant's sin(theta) ~ theta is off by more than 2 %, rad
SMALL_ANGLE_RAD = math.radians(20.0)


@dataclass(frozen=True)
class LimitCycle:
    """A predicted self-sustained oscillation.

    Attributes:
        limit: which nonlinearity sustains it ("rate" or "position").
        frequency_rad_s: its angular frequency, rad/s.
        command_amplitude_rad: the amplitude of the command ``u`` into the actuator, rad.
        gimbal_amplitude_rad: the delivered gimbal angle's first harmonic, rad.
        gimbal_peak_to_peak_rad: the delivered gimbal's swing, rad (a rate limit's triangle:
            ``pi R / w``; a position limit's square wave: ``2 a``).
        pitch_amplitude_rad: the linear plant's pitch amplitude for that first harmonic, rad
            (an order of magnitude: see the module's notes).
        stable: whether the oscillation attracts (Loeb's criterion on the harmonic balance), so a
            flight settles into it rather than away from it.
    """

    limit: str
    frequency_rad_s: float
    command_amplitude_rad: float
    gimbal_amplitude_rad: float
    gimbal_peak_to_peak_rad: float
    pitch_amplitude_rad: float
    stable: bool

    def describe(self) -> str:
        head = (f"{'a stable' if self.stable else 'an unstable'} limit cycle at {self.frequency_rad_s:.3g} rad/s "
                f"(period {2 * math.pi / self.frequency_rad_s:.3g} s), gimbal {math.degrees(self.gimbal_peak_to_peak_rad):.3g} "
                "deg peak to peak")
        pitch = math.degrees(2 * self.pitch_amplitude_rad)
        if self.pitch_amplitude_rad > SMALL_ANGLE_RAD:
            head += f", pitch beyond the small-angle plant (it would swing {pitch:.2g} deg peak to peak)"
        else:
            head += f", pitch about {pitch:.2g} deg peak to peak"
        if not self.stable:
            head += " (a threshold: smaller oscillations die out, larger ones grow)"
        return head

    def brief(self) -> str:
        """A few words for a table cell."""
        return (f"{'limit cycle' if self.stable else 'threshold cycle'} {self.frequency_rad_s:.3g} rad/s, "
                f"gimbal {math.degrees(self.gimbal_peak_to_peak_rad):.3g} deg p-p")


def _loop(scenario: Scenario):
    """``w -> L(jw)`` with the actuator's linear parts (lag or servo, delay) in it, and
    ``w -> P(jw) S(jw)`` (gimbal command to pitch)."""
    import control

    servo = linear.servo(scenario)
    s_tf = control.ss2tf(servo) if servo is not None else control.tf([1.0], [1.0])
    delay = scenario.actuator.delay_s if scenario.actuator.enabled else 0.0
    gc = linear.loop_tf(scenario) / linear.plant_tf(scenario.vehicle)
    p = linear.plant_tf(scenario.vehicle)

    def loop(w: np.ndarray) -> np.ndarray:
        jw = 1j * np.asarray(w, dtype=float)
        return (gc(jw) * s_tf(jw) * p(jw)) * np.exp(-jw * delay)

    def plant(w: np.ndarray) -> np.ndarray:
        jw = 1j * np.asarray(w, dtype=float)
        return s_tf(jw) * p(jw) * np.exp(-jw * delay)

    return loop, plant


def limit_cycles(scenario: Scenario, *, w_min: float = 0.05, w_max: float = 300.0) -> list[LimitCycle]:
    """Every limit cycle the actuator's rate limit (or, without one, its position limit) can
    sustain in ``scenario``'s loop; empty when none is predicted. Needs a linear loop (the PID or
    a state-space law) and an enabled actuator with a limit; ``ValueError`` otherwise. Computed
    once per scenario (reports, JSON and tables ask for the same one)."""
    return list(_limit_cycles(scenario, w_min, w_max))


@functools.lru_cache(maxsize=64)
def _limit_cycles(scenario: Scenario, w_min: float, w_max: float) -> tuple[LimitCycle, ...]:
    a = scenario.actuator
    if not linear.has_linear_loop(scenario):
        raise ValueError(f"controller.type = {scenario.controller.type!r} has no linear model")
    if not a.enabled or (a.rate_limit_deg_s <= 0 and a.position_limit_deg <= 0):
        raise ValueError("the actuator has no rate or position limit")
    loop, plant = _loop(scenario)
    w = np.geomspace(w_min, w_max, 3000)
    lw = loop(w)
    out: list[LimitCycle] = []
    if a.rate_limit_deg_s > 0:
        from scipy.optimize import brentq

        rate = math.radians(a.rate_limit_deg_s)
        r, n = _rate_table()
        phase_n = np.unwrap(np.angle(n))  # rises monotonically from -90 deg (rho -> 0) to 0 (rho = 1)
        lo_phase = float(phase_n[0])

        def balance(ws: np.ndarray, lws: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            """At each frequency: the rho at which N has the phase of -1/L(jw), and the log of
            ``|N L|`` there (0 on a limit cycle; NaN where -1/L's phase is outside N's)."""
            ph = np.angle(-1.0 / lws)
            rho = np.exp(np.interp(ph, phase_n, np.log(r)))
            res = np.log(np.abs(rate_limit_dfs(rho))) + np.log(np.abs(lws))
            return rho, np.where((ph > lo_phase) & (ph < 0.0), res, np.nan)

        def rho_of(w_: float) -> float:
            x = np.array([w_])
            return float(balance(x, loop(x))[0][0])

        def resid(w_: float) -> float:
            x = np.array([w_])
            return float(balance(x, loop(x))[1][0])

        vals = balance(w, lw)[1]  # the residual on the grid, to bracket its roots
        roots = []
        for i in range(len(w) - 1):
            u, v = vals[i], vals[i + 1]
            if np.isfinite(u) and np.isfinite(v):
                if np.sign(u) != np.sign(v):
                    roots.append(brentq(resid, w[i], w[i + 1], xtol=1e-12))
            elif np.isfinite(u) != np.isfinite(v):
                # N's phase range ends inside this cell (at -90 deg the residual runs to -infinity):
                # find that edge, then the root on the finite side, if the residual changes sign there
                inside = float(w[i] if np.isfinite(u) else w[i + 1])
                outside = float(w[i + 1] if np.isfinite(u) else w[i])
                for _ in range(60):
                    mid = 0.5 * (inside + outside)
                    if math.isfinite(resid(mid)):
                        inside = mid
                    else:
                        outside = mid
                fin = vals[i] if np.isfinite(u) else vals[i + 1]
                if math.isfinite(resid(inside)) and np.sign(resid(inside)) != np.sign(fin):
                    roots.append(brentq(resid, min(inside, float(w[i] if np.isfinite(u) else w[i + 1])),
                                        max(inside, float(w[i] if np.isfinite(u) else w[i + 1])), xtol=1e-12))
        for wc in roots:
            rho = rho_of(wc)
            amp = rate / (rho * wc)
            nd = rate_limit_df(rho)
            stable = bool(_stable_rate(loop, rate, wc, amp))
            out.append(LimitCycle("rate", float(wc), amp, abs(nd) * amp, math.pi * rate / wc if rho < 2 / math.pi else 2 * amp,
                                  float(abs(plant(np.array([wc]))[0]) * abs(nd) * amp), stable))
    elif a.position_limit_deg > 0:
        lim = math.radians(a.position_limit_deg)
        ph = np.unwrap(np.angle(lw))
        for i in np.flatnonzero(np.diff(np.sign(np.mod(ph + math.pi, 2 * math.pi) - math.pi)) != 0):
            if abs(abs(np.angle(lw[i])) - math.pi) > 0.3:
                continue  # a wrap at 0 deg, not a -180 deg crossing
            mag = float(abs(lw[i]))
            if mag < 1.0:
                continue
            amp = _saturation_amplitude(lim, 1.0 / mag)
            out.append(LimitCycle("position", float(w[i]), amp, saturation_df(lim, amp) * amp, 2 * lim,
                                  float(abs(plant(np.array([w[i]]))[0]) * saturation_df(lim, amp) * amp), True))
    return tuple(out)


def _saturation_amplitude(limit: float, n: float) -> float:
    lo, hi = limit, limit * 1e6
    for _ in range(200):
        mid = math.sqrt(lo * hi)
        if saturation_df(limit, mid) > n:
            lo = mid
        else:
            hi = mid
    return math.sqrt(lo * hi)


def _stable_rate(loop, rate: float, w: float, amp: float) -> bool:
    """Whether a slightly larger oscillation decays back (stable limit cycle): at a larger
    amplitude the loop gain ``N L`` at the phase-matched frequency must fall below one."""
    def loop_gain(a: float) -> float:
        ws = np.geomspace(0.5 * w, 2.0 * w, 801)
        lw = loop(ws)
        n = rate_limit_dfs(rate / (a * ws))
        g = n * lw
        i = int(np.argmin(np.abs(np.angle(-g))))  # where N L points along -1
        return float(abs(g[i]))

    return loop_gain(1.1 * amp) < 1.0 < loop_gain(0.9 * amp)


def summary(scenario: Scenario) -> str:
    """One line for reports: the predicted limit cycles of ``scenario``'s actuator limits."""
    try:
        cycles = limit_cycles(scenario)
    except ValueError as exc:
        return f"describing function: not applicable ({exc})"
    if not cycles:
        what = "rate limit" if scenario.actuator.rate_limit_deg_s > 0 else "position limit"
        return f"describing function: no limit cycle predicted for the {what}"
    return "describing function: " + "; ".join(c.describe() for c in cycles)


def applies(scenario: Scenario) -> bool:
    """Whether ``scenario`` has what an estimate needs: a linear loop and an actuator limit."""
    a = scenario.actuator
    return linear.has_linear_loop(scenario) and a.enabled and (a.rate_limit_deg_s > 0 or a.position_limit_deg > 0)


def to_json(scenario: Scenario) -> list[dict]:
    """The predicted limit cycles as JSON-ready dicts (SI units, as the fields name them)."""
    return [{"limit": c.limit, "stable": c.stable, "frequency_rad_s": c.frequency_rad_s,
             "command_amplitude_rad": c.command_amplitude_rad, "gimbal_amplitude_rad": c.gimbal_amplitude_rad,
             "gimbal_peak_to_peak_rad": c.gimbal_peak_to_peak_rad, "pitch_amplitude_rad": c.pitch_amplitude_rad,
             "pitch_beyond_small_angles": c.pitch_amplitude_rad > SMALL_ANGLE_RAD}
            for c in limit_cycles(scenario)]
