"""The actuator against JSBSim's own ``FGActuator`` (the real ``jsbsim`` package): one ``<actuator>``
in a throw-away aircraft, driven frame by frame with the same command as ours.

Tolerance: JSBSim discretises the lag with Tustin's rule, we advance it exactly and hand the plant
its average over the period; the two agree to second order in the period, far inside one sample of
slew (``rate_limit * T``), the bound these tests use wherever a rate limit is on. The nonlinear
stages (rate limit, deadband, hysteresis, bias, clip) are the same maps in the same order.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mpbft_mj.gnc.handles import Actuator
from mpbft_mj.config import ActuatorConfig

jsbsim = pytest.importorskip("jsbsim")

T = 0.001

_AIRCRAFT = """<?xml version="1.0"?>
<fdm_config name="probe" version="2.0" release="ALPHA">
  <metrics>
    <wingarea unit="FT2"> 1 </wingarea> <wingspan unit="FT"> 1 </wingspan> <chord unit="FT"> 1 </chord>
    <location name="AERORP" unit="IN"><x>0</x><y>0</y><z>0</z></location>
  </metrics>
  <mass_balance>
    <ixx unit="SLUG*FT2">1</ixx><iyy unit="SLUG*FT2">1</iyy><izz unit="SLUG*FT2">1</izz>
    <emptywt unit="LBS">100</emptywt>
    <location name="CG" unit="IN"><x>0</x><y>0</y><z>0</z></location>
  </mass_balance>
  <ground_reactions/>
  <propulsion/>
  <flight_control name="probe">
    <channel name="servo">
      <actuator name="fcs/probe-actuator">
        <input>fcs/probe-cmd</input>
{stages}
        <output>fcs/probe-out</output>
      </actuator>
    </channel>
  </flight_control>
  <aerodynamics/>
</fdm_config>
"""


def jsbsim_actuator(tmp_path, cfg: ActuatorConfig, u_deg: np.ndarray) -> np.ndarray:
    """JSBSim's FGActuator with the stages of ``cfg`` (in degrees), one frame of T per command."""
    stages = []
    if cfg.lag_time_constant_s:
        stages.append(f"<lag>{1.0 / cfg.lag_time_constant_s!r}</lag>")  # a frequency, 1/tau
    if cfg.rate_limit_deg_s:
        stages.append(f"<rate_limit>{cfg.rate_limit_deg_s!r}</rate_limit>")
    if cfg.deadband_width_deg:
        stages.append(f"<deadband_width>{cfg.deadband_width_deg!r}</deadband_width>")
    if cfg.hysteresis_width_deg:
        stages.append(f"<hysteresis_width>{cfg.hysteresis_width_deg!r}</hysteresis_width>")
    if cfg.bias_deg:
        stages.append(f"<bias>{cfg.bias_deg!r}</bias>")
    if cfg.position_limit_deg:
        lim = cfg.position_limit_deg
        stages.append(f"<clipto><min>{-lim!r}</min><max>{lim!r}</max></clipto>")
    folder = tmp_path / "aircraft" / "probe"
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "probe.xml").write_text(_AIRCRAFT.replace("{stages}", "\n".join(stages)))
    fdm = jsbsim.FGFDMExec(str(tmp_path), None)
    fdm.set_debug_level(0)
    fdm.set_dt(T)  # before loading: each component keeps the frame time it was built with
    assert fdm.load_model("probe")
    fdm["fcs/probe-cmd"] = 0.0
    fdm.run_ic()
    out = []
    for u in u_deg:
        fdm["fcs/probe-cmd"] = float(u)
        fdm.run()
        out.append(fdm["fcs/probe-out"])
    return np.asarray(out)


def ours(cfg: ActuatorConfig, u_deg: np.ndarray) -> np.ndarray:
    act = Actuator(cfg, T)
    return np.degrees([act.update(k * T, math.radians(u)) for k, u in enumerate(u_deg)])


def t90(y: np.ndarray, final: float) -> float:
    return float(np.argmax(y >= 0.9 * final)) * T


def test_lag_then_rate_limit_matches_jsbsim_on_the_issues_step(tmp_path):
    # 5 deg step, 50 ms lag, 60 deg/s: the order matters (rate-then-lag differs by up to 2 deg).
    cfg = ActuatorConfig(enabled=True, lag_time_constant_s=0.05, rate_limit_deg_s=60.0)
    u = np.r_[0.0, np.full(599, 5.0)]
    a, b = ours(cfg, u), jsbsim_actuator(tmp_path, cfg, u)
    slew = cfg.rate_limit_deg_s * T
    assert np.max(np.abs(a - b)) < slew
    assert t90(a, 5.0) == pytest.approx(t90(b, 5.0), abs=2 * T)
    # JSBSim's order reaches 90 % at 0.116 s; the old rate-limit-then-lag order took 0.163 s (the
    # issue quotes the two the other way round; the real jsbsim package settles it)
    assert t90(a, 5.0) == pytest.approx(0.116, abs=0.002) and t90(b, 5.0) == pytest.approx(0.116, abs=0.002)


def test_every_stage_together_matches_jsbsim_on_a_rich_command(tmp_path):
    # lag, rate limit, deadband, hysteresis, bias and clip at once, on a swept sine with steps:
    # the input visits the deadband, reverses through the hysteresis and runs into the clip.
    cfg = ActuatorConfig(enabled=True, lag_time_constant_s=0.02, rate_limit_deg_s=120.0, deadband_width_deg=0.4,
                         hysteresis_width_deg=0.3, bias_deg=0.25, position_limit_deg=6.0)
    t = np.arange(4000) * T
    u = 8.0 * np.sin(2 * np.pi * (0.5 + 0.75 * t) * t) + np.where(t > 2.0, -3.0, 0.0)
    a, b = ours(cfg, u), jsbsim_actuator(tmp_path, cfg, u)
    assert np.max(np.abs(a - b)) < cfg.rate_limit_deg_s * T
    assert np.max(np.abs(a)) == pytest.approx(6.0)  # the clip was reached


def test_lag_alone_agrees_with_jsbsims_tustin_lag_to_second_order(tmp_path):
    # No rate limit: the exact period-average and Tustin's rule differ by O((T/tau)^2) of the step.
    cfg = ActuatorConfig(enabled=True, lag_time_constant_s=0.03)
    u = np.r_[0.0, np.full(499, 5.0)]
    a, b = ours(cfg, u), jsbsim_actuator(tmp_path, cfg, u)
    assert np.max(np.abs(a - b)) < 5.0 * (T / 0.03) ** 2


def test_deadband_and_hysteresis_widths_are_full_widths_as_in_jsbsim(tmp_path):
    cfg = ActuatorConfig(enabled=True, deadband_width_deg=1.0, hysteresis_width_deg=0.6)
    u = np.r_[np.linspace(0, 3, 300), np.linspace(3, -3, 600), np.linspace(-3, 3, 600)]
    a, b = ours(cfg, u), jsbsim_actuator(tmp_path, cfg, u)
    np.testing.assert_allclose(a, b, atol=1e-12)


def test_old_actuator_names_are_refused_with_their_replacement():
    from mpbft_mj.errors import ConfigError
    from mpbft_mj.config import Scenario

    for old, new in (("lag_s", "lag_time_constant_s"), ("deadband_deg", "deadband_width_deg"),
                     ("backlash_deg", "hysteresis_width_deg")):
        with pytest.raises(ConfigError, match=new):
            Scenario.from_dict({"actuator": {"enabled": True, old: 0.1}})
