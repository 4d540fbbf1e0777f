"""Describing-function estimates (mpbft_mj.linear.describing) against the bench's own actuator model and
against MuJoCo flights: the rate limiter's describing function, the limit cycle a gimbal rate
limit sustains (its frequency and gimbal swing), the threshold below which oscillations die out,
and no limit cycle for a position limit where the loop never reaches -180 deg."""

from __future__ import annotations

import math

import numpy as np
import pytest

import mpbft_mj as mp
from mpbft_mj.linear import describing as dfn
from mpbft_mj.gnc.handles import Actuator


@pytest.mark.parametrize("rho", [0.002, 0.05, 0.3, 0.6, 0.8, 0.95])
def test_the_rate_limiter_describing_function_is_that_of_the_bench_actuator(rho):
    # The bench's own Actuator (rate limit only), fed A sin(w t) at the 1 kHz control rate: the
    # first harmonic of its output over a late whole period, against the tabulated N(rho).
    cfg = mp.load_scenario("pitch-step").with_values({"actuator.enabled": True, "actuator.rate_limit_deg_s": 30.0}).actuator
    period = 1e-3
    w = 2.0 * math.pi  # one period per second: 1000 samples per period
    amp = math.radians(30.0) / (rho * w)
    act = Actuator(cfg, period)
    t = np.arange(6000) * period
    # The actuator starts at 0: start the sine where its periodic orbit passes 0 (slewing regime:
    # the output rises from -pi rho/2 from phase -asin(pi rho/2), so it is 0 a quarter period of
    # slewing later), or a start-up offset could linger for many periods.
    phase0 = math.pi / 2 - math.asin(min(1.0, math.pi * rho / 2)) if math.pi * rho / 2 < 1 else 0.0
    y = np.array([act.update(float(tk), amp * math.sin(w * tk + phase0)) for tk in t])
    last = slice(5000, 6000)
    b1 = 2.0 / 1000 * np.sum(y[last] * np.sin(w * t[last] + phase0))
    a1 = 2.0 / 1000 * np.sum(y[last] * np.cos(w * t[last] + phase0))
    got = (b1 + 1j * a1) / amp
    want = dfn.rate_limit_df(rho)
    # the actuator samples at 1 kHz (the table is continuous in effect: 8192 steps per period), and
    # the output lags half a sample: 1e-3 of the output covers both
    assert abs(got - want) <= 2e-3 * max(abs(want), 0.01), (got, want)


def test_the_slewing_regime_has_the_closed_form():
    # For rho < 2/pi the output is a triangle wave that meets the input once per half period:
    # N = (4 rho / pi) exp(-j acos(pi rho / 2)); the simulated table agrees, and N = 1 at rho >= 1.
    r, n = dfn._simulated_table()
    for rho in (0.02, 0.1, 0.2, 0.45):
        i = int(np.argmin(np.abs(r - rho)))
        closed = 4 * r[i] / math.pi * np.exp(-1j * math.acos(math.pi * r[i] / 2))
        assert abs(n[i] - closed) <= 1e-3 * abs(closed), rho
    for rho in (1e-6, 0.002, 0.3):
        assert dfn.rate_limit_df(rho) == pytest.approx(4 * rho / math.pi * np.exp(-1j * math.acos(math.pi * rho / 2)))
    # where the output follows the input for part of each period, the table rules; it is continuous
    # across the hand-over and its phase rises monotonically to 0
    assert abs(dfn.rate_limit_df(0.4501) - dfn.rate_limit_df(0.4499)) < 1e-3
    phases = [np.angle(dfn.rate_limit_df(x)) for x in np.linspace(0.01, 0.999, 300)]
    assert all(a < b for a, b in zip(phases, phases[1:]))
    assert dfn.rate_limit_df(1.0) == 1.0 and dfn.rate_limit_df(3.0) == 1.0


def _late_oscillation(trace, after_s=20.0):
    """Frequency (rad/s, from zero crossings of the mean-removed pitch) and peak-to-peak swings."""
    t = trace.t_s
    late = t > after_s
    th = np.degrees(trace.theta_rad[late])
    x = th - th.mean()
    zc = np.flatnonzero(np.diff(np.signbit(x)))
    f = (len(zc) - 1) / 2 / (t[late][zc[-1]] - t[late][zc[0]])
    return 2 * math.pi * f, float(np.ptp(np.degrees(trace.delta_rad[late]))), float(np.ptp(th))


@pytest.mark.parametrize("rate_deg_s", [20.0, 30.0])
def test_the_predicted_limit_cycle_of_a_rate_limited_gimbal_is_the_flown_one(rate_deg_s):
    # The paper's loop with a rate-limited gimbal: the harmonic balance predicts a stable cycle near
    # the plant's natural frequency with the gimbal slewing as a triangle (peak to peak pi R / w).
    # MuJoCo flies it for 30 s after the paper's 5 deg step. The frequency and the gimbal's swing
    # agree within 8 % and 15 %: the first harmonic only, and the flown pitch swings tens of
    # degrees, where the restoring moment T l sin(theta) is softer than the linear model's
    # T l theta (which lowers the frequency). The pitch swing itself is only bounded: the linear
    # plant overestimates it (it is resonant there) and the estimate says so.
    sc = mp.load_scenario("pitch-step").with_values({"actuator.enabled": True, "actuator.rate_limit_deg_s": rate_deg_s,
                                                     "simulation.duration_s": 30.0})
    cycles = [c for c in dfn.limit_cycles(sc) if c.stable]
    assert len(cycles) == 1
    c = cycles[0]
    w, gimbal_pp, pitch_pp = _late_oscillation(mp.fly(sc))
    assert abs(w / c.frequency_rad_s - 1) < 0.08, (w, c.frequency_rad_s)
    assert abs(gimbal_pp / math.degrees(c.gimbal_peak_to_peak_rad) - 1) < 0.15, (gimbal_pp, c)
    assert c.pitch_amplitude_rad > dfn.SMALL_ANGLE_RAD and "beyond the small-angle plant" in c.describe()
    assert 0.0 < pitch_pp < math.degrees(2 * c.pitch_amplitude_rad)


def test_below_the_unstable_cycle_an_oscillation_dies_out_and_above_it_grows():
    # The harmonic balance also finds an unstable cycle (at a higher frequency, a small gimbal
    # swing): the threshold between the two basins. A 0.2 deg step stays below it and settles; a
    # 1 deg step crosses it and ends in the large cycle.
    base = mp.load_scenario("pitch-step").with_values({"actuator.enabled": True, "actuator.rate_limit_deg_s": 20.0,
                                                       "simulation.duration_s": 30.0})
    kinds = sorted(c.stable for c in dfn.limit_cycles(base))
    assert kinds == [False, True]
    small = mp.fly(base.with_values({"command.step_deg": 0.2}))
    large = mp.fly(base.with_values({"command.step_deg": 1.0}))
    late = small.t_s > 20
    assert np.ptp(np.degrees(small.theta_rad[late])) < 0.01
    assert np.ptp(np.degrees(large.theta_rad[large.t_s > 20])) > 30.0


def test_a_position_limit_alone_sustains_no_limit_cycle_in_the_paper_loop():
    # The paper's loop never crosses -180 deg (infinite gain margin) and the saturation's
    # describing function is real in (0, 1]: no intersection, no cycle; the flight settles.
    sc = mp.load_scenario("pitch-step").with_values({"actuator.enabled": True, "actuator.position_limit_deg": 3.0})
    assert dfn.limit_cycles(sc) == []
    assert "no limit cycle predicted" in dfn.summary(sc)
    # What the flight does instead: the gimbal sits on its limit and the pitch rings at the plant's
    # own natural frequency, decaying at the plant's damping rate zeta w_n = C_q / (2 J)
    # (0.022 /s): a free oscillation dying out, not a sustained one. Measured: the swing (a slow
    # drift of the held pitch removed) over [50, 60] s against [10, 20] s.
    sc = sc.with_values({"simulation.duration_s": 60.0})
    tr = mp.fly(sc)
    th, t = np.degrees(tr.theta_rad), tr.t_s

    def swing(a, b):
        m = (t >= a) & (t < b)
        return np.ptp(th[m] - np.polyval(np.polyfit(t[m], th[m], 2), t[m]))

    decay = sc.vehicle.pitch_damping_n_m_s_rad / (2 * sc.vehicle.inertia_yy_kg_m2)
    ratio = swing(50, 60) / swing(10, 20)
    assert abs(ratio / math.exp(-decay * 40.0) - 1) < 0.1, (ratio, math.exp(-decay * 40.0))


def test_the_saturation_describing_function_has_its_closed_form_limits():
    assert dfn.saturation_df(1.0, 0.5) == 1.0 and dfn.saturation_df(1.0, 1.0) == 1.0
    assert abs(dfn.saturation_df(1.0, 1e6) - 4 / (math.pi * 1e6)) < 1e-12  # -> 4 a / (pi A)
    a = np.geomspace(1.0001, 100, 50)
    n = [dfn.saturation_df(1.0, x) for x in a]
    assert all(x > y for x, y in zip(n, n[1:]))


def test_without_a_limit_or_a_linear_model_the_estimate_says_why():
    assert "not applicable" in dfn.summary(mp.load_scenario("pitch-step"))
    sc = mp.load_scenario("pitch-step").with_values({"actuator.enabled": True, "actuator.rate_limit_deg_s": 20.0,
                                                     "controller.type": "python",
                                                     "controller.python_class": "scripts/controllers/scheduled_pid.py:ScheduledPID"})
    assert "not applicable" in dfn.summary(sc)
