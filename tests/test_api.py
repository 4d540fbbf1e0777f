"""The Python API as the README writes it (issue 25): its errors are the package's own with one
clean line, result.plot(folder) makes the folder, and mp.linear_model gives the python-control
objects whose poles are those `mpbft linear` prints."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import mpbft_mj as mp
from mpbft_mj.cli import main


@pytest.mark.parametrize("call", [lambda: mp.load_scenario(3), lambda: mp.load_scenario("no-such-scenario"),
                                  lambda: mp.fly("pitch-step"), lambda: mp.evaluate(None), lambda: mp.linear_model({}),
                                  lambda: mp.load_scenario("pitch-step").with_values({"vehicle.mass": 1.0}),
                                  lambda: mp.load_scenario("pitch-step").with_values({"vehicle.mass_kg": -1.0})])
def test_api_errors_are_the_packages_own_with_one_clean_line(call):
    with pytest.raises(mp.ConfigError) as exc:
        call()
    text = str(exc.value)
    assert "\n" not in text and 0 < len(text) < 600 and "Traceback" not in text


@pytest.mark.parametrize("name, files", [("pitch-step", {"pitch.png", "error_control.png"}), ("landing", {"flight.png"})])
def test_result_plot_makes_the_folder_it_is_given(tmp_path, name, files):
    sc = mp.load_scenario(name)
    if name == "pitch-step":
        sc = sc.with_values({"simulation.duration_s": 3.0})
    result = mp.evaluate(mp.fly(sc))
    out = tmp_path / "not" / "there" / "yet"
    result.plot(out)
    assert {p.name for p in out.iterdir()} == files
    blocked = tmp_path / "a-file"
    blocked.write_text("")
    with pytest.raises(mp.OutputError) as exc:
        result.plot(blocked / "sub")
    assert str(exc.value).count(str(blocked)) == 1 and "\n" not in str(exc.value)


def _cli_poles(capsys, *argv) -> np.ndarray:
    assert main(["linear", "--json", *argv]) == 0
    desc = json.loads(capsys.readouterr().out)
    poles = desc["poles_filtered"]["poles"] if "poles_filtered" in desc else desc["closed_loop_poles"]
    return np.array([complex(a, b) for a, b in poles])


SS = ["--set", "controller.type='statespace'", "--set", "controller.num=[2.0, 1.0]", "--set", "controller.den=[0.05, 1.0]"]


@pytest.mark.parametrize("argv", [[], ["--set", "actuator.enabled=true", "--set", "actuator.lag_time_constant_s=0.05"], SS,
                                  ["--scenario", "six-dof"],
                                  ["--set", "simulation.dof=6", "--set", "command.axis='roll'", "--set", "command.step_deg=0.5"]],
                         ids=["pid", "pid-servo", "statespace", "physical-gimbal", "roll"])
def test_linear_model_poles_equal_mpbft_linears(capsys, argv):
    from mpbft_mj.commands.common import _load_scenario
    from mpbft_mj.cli import build_parser

    args = build_parser().parse_args(["linear", *argv])
    lm = mp.linear_model(_load_scenario(args))
    capsys.readouterr()
    cli = _cli_poles(capsys, *argv)
    assert sorted(lm.poles, key=lambda z: (z.real, z.imag)) == pytest.approx(
        sorted(cli, key=lambda z: (z.real, z.imag)), rel=1e-12, abs=1e-12)
    # the closed loop's own eigenvalues are those poles (a roll PID without integral gain adds its
    # integrator's uncontrollable 0); rel 1e-7: eigenvalues against polynomial roots
    own = [z for z in lm.closed_loop.poles() if abs(z) > 1e-9 or any(abs(p) < 1e-9 for p in lm.poles)]
    assert sorted(own, key=lambda z: (z.real, z.imag)) == pytest.approx(
        sorted(lm.poles, key=lambda z: (z.real, z.imag)), rel=1e-7, abs=1e-9)
    assert lm.sampled_closed_loop.dt == pytest.approx(1e-3) and lm.controller is not None


def test_linear_model_plant_is_eq_7_and_its_loop_gives_the_printed_margins(capsys):
    sc = mp.load_scenario("pitch-step")
    lm = mp.linear_model(sc)
    v = sc.vehicle
    i, tl = v.inertia_yy_kg_m2, v.thrust_n * v.moment_arm_m  # Eq. 7 written out
    np.testing.assert_allclose(lm.plant.A, [[0.0, 1.0], [-tl / i, -v.pitch_damping_n_m_s_rad / i]], rtol=1e-15)
    np.testing.assert_allclose(np.asarray(lm.plant.B)[:, 0], [0.0, v.control_effectiveness_n_m_rad / i], rtol=1e-15)
    import control

    gm, pm, _, wgc = control.margin(lm.loop)
    assert main(["linear", "--json"]) == 0
    m = json.loads(capsys.readouterr().out)["margins"]
    assert pm == pytest.approx(m["phase_margin_deg"], rel=1e-12) and wgc == pytest.approx(m["gain_crossover_rad_s"])


def test_linear_model_of_a_python_law_is_the_plant_alone():
    lm = mp.linear_model(mp.load_scenario("scripts/controllers/lqr.toml"))
    assert lm.plant.nstates == 2 and lm.controller is lm.loop is lm.closed_loop is lm.sampled_closed_loop is None
    assert lm.poles.size == 0
