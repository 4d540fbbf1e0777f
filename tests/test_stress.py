"""Fidelity cases and stress sweeps (issue 7): the boundary each sweep reports is re-checked by
flying both sides of it independently; requirements that fail without the stress are not blamed
on it; the CLI's fidelity set. Short flights (5 s) and short grids keep these fast; the full-length
sweeps are what `mpbft robustness` runs (closing note of issue 7)."""

from __future__ import annotations

import dataclasses
import json

import pytest

from mpbft_mj.campaigns import robustness as rb
from mpbft_mj.campaigns import stress as st
from mpbft_mj.cli import main
from mpbft_mj.config import Scenario

from conftest import scenario_with

TUNED = dict(kp=6.3625, ki=27.919, kd=3.2617)  # from `mpbft tune` (issue 5)


@pytest.fixture(scope="module")
def tuned_short():
    return scenario_with(simulation={"duration_s": 5.0}).with_gains(**TUNED)


def test_servo_lag_sweep_boundary_is_real(tuned_short):
    stress = dataclasses.replace(st.servo_lag(), grid=(0.001, 0.004, 0.016, 0.064))
    r = st.sweep(tuned_short, stress, bisections=4)
    assert all(r.baseline.values())  # the tuned gains meet everything without a lag
    first = r.breaks_first
    assert first is not None and first.requirement == "overshoot_pct"
    assert first.last_met < first.first_failed <= 0.004
    # fly both sides again, independently of the sweep's cache
    assert st.verdicts(stress.apply(tuned_short, first.last_met, 0))["overshoot_pct"]
    assert not st.verdicts(stress.apply(tuned_short, first.first_failed, 0))["overshoot_pct"]
    assert r.all_met_up_to == first.last_met
    text = st.format_sweeps([r])
    assert "breaks overshoot first" in text and "every requirement met up to" in text


def test_requirements_failing_without_the_stress_are_not_blamed_on_it():
    base = scenario_with(simulation={"duration_s": 5.0})  # the paper's gains: overshoot etc. fail ideal
    stress = dataclasses.replace(st.servo_lag(), grid=(0.01, 0.05))
    r = st.sweep(base, stress, bisections=1)
    assert not r.baseline["overshoot_pct"] and r.boundaries["overshoot_pct"].fails_without
    assert r.all_met_up_to is None
    assert "already failing without it" in st.format_sweeps([r])


def test_rate_limit_is_more_severe_downwards(tuned_short):
    # (a mild rate limit even helps these gains: it smooths the derivative kick, 1.8 % overshoot
    # at 4000 deg/s against 14 % without; only a very slow gimbal breaks them)
    stress = dataclasses.replace(st.rate_limit(), grid=(4000.0, 15.0, 4.0))
    r = st.sweep(tuned_short, stress, bisections=2)
    first = r.breaks_first
    assert first is not None and first.requirement in ("rise_time_s", "settling_time_s")
    assert 4.0 <= first.first_failed < first.last_met <= 15.0  # fails below, held above
    assert "met down to" in st.format_sweeps([r])


def test_noise_sweep_is_repeatable(tuned_short):
    stress = dataclasses.replace(st.sensor_noise(seeds=2), grid=(0.02, 0.5))
    a = st.sweep(tuned_short, stress, bisections=1)
    b = st.sweep(tuned_short, stress, bisections=1)
    assert a.to_json() == b.to_json()
    assert a.flights >= 1 + 2 * 2  # the baseline, and every level flown with each of its 2 seeds


def test_fidelity_cases_are_the_four_knobs():
    cases = rb.fidelity_cases(Scenario())
    s = [c.scenario for c in cases]
    assert s[0].actuator.enabled and s[0].actuator.lag_time_constant_s == 0.05
    assert s[1].actuator.enabled and s[1].actuator.rate_limit_deg_s == 60.0
    assert s[2].sensor.enabled and s[2].sensor.noise_deg == 0.05
    assert s[3].wind.enabled and s[3].wind.gust_amplitude_m_s == pytest.approx(3 * 3.18328)  # 3 x moderate sigma at 1500 m
    assert cases[3].name.startswith("moderate gust")


def test_cli_fidelity_set_without_sweep(tmp_path, capsys):
    f = tmp_path / "rb.toml"
    f.write_text("[simulation]\nduration_s = 4.0\n")
    code = main(["robustness", "--config", str(f), "--cases", "fidelity", "--no-sweep", "--no-recordings",
                 "--out", str(tmp_path / "o"), *sum((["--" + k, str(v)] for k, v in TUNED.items()), [])])
    out = capsys.readouterr().out
    assert code == 0
    assert "Fidelity cases: requirements each one fails that hold without it" in out
    data = json.loads((tmp_path / "o" / "robustness.json").read_text())
    short = Scenario.from_toml(f)  # a 4 s run: the gust blows at half of it (2 s), not at 5 s
    assert len(data["cases"]) == 4 and set(data["fidelity_cases"]) == {c.name for c in rb.fidelity_cases(short)}
    assert any("at 2 s" in name for name in data["fidelity_cases"])
    assert all(data["base_verdicts"].values())
    # the 50 ms servo lag breaks the tuned gains' overshoot and damping, which hold without it
    lag = data["fidelity_cases"]["servo lag 0.05 s"]
    assert {"overshoot_pct", "damping_ratio"} <= set(lag["newly_failed"])


def test_cli_bad_cases_is_a_one_line_error(capsys):
    with pytest.raises(SystemExit) as info:  # argparse's usage error, made one line by the CLI
        main(["robustness", "--cases", "everything"])
    err = capsys.readouterr().err
    assert info.value.code == 2 and "everything" in err and len(err.strip().splitlines()) == 1, err


@pytest.mark.parametrize("old, hint", [("paper", "--cases paper"), ("link", "--cases link"),
                                       ("controller.kp=20", "takes no --set")])
def test_cli_old_set_spelling_is_refused_with_a_hint(capsys, tmp_path, old, hint):
    # robustness --set NAME was the case set; --set means TABLE.FIELD=VALUE everywhere else
    assert main(["robustness", "--set", old, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert hint in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "o").exists()
