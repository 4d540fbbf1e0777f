"""The analytic linear model: Eq. 7, 11-16, Routh-Hurwitz, and the MuJoCo model's own linearisation."""

from __future__ import annotations

import control
import numpy as np
import pytest

from mpbft_mj import linear
from mpbft_mj.config import ControllerConfig, Scenario, Vehicle
from mpbft_mj.engine import linearize_mujoco

from conftest import scenario_with


def test_ideal_characteristic_polynomial_is_the_papers_eq16():
    # Eq. 16 of the paper is a closed form of Table 1 and the gains, and is correct.
    coeffs = linear.characteristic_polynomial(Vehicle(), ControllerConfig(), ideal=True)
    np.testing.assert_allclose(coeffs, [4250, 59985, 201350, 920], rtol=1e-12)


def test_filtered_characteristic_roots_are_the_closed_loop_poles():
    for cfg in (ControllerConfig(), ControllerConfig(kp=40, ki=8, kd=9, derivative_filter_s=0.02)):
        s = Scenario(controller=cfg)
        roots = np.sort_complex(np.roots(linear.characteristic_polynomial(s.vehicle, cfg, ideal=False)))
        poles_ss = np.sort_complex(linear.closed_loop(s).poles())
        poles_tf = np.sort_complex(control.feedback(linear.controller_tf(cfg) * linear.plant_tf(s.vehicle), 1).poles())
        np.testing.assert_allclose(roots, poles_ss, rtol=1e-8)
        np.testing.assert_allclose(roots, poles_tf, rtol=1e-6)


def test_paper_gains_leave_a_218_second_integrator_mode():
    p = linear.pole_summary(linear.closed_loop(Scenario()).poles())
    assert p.stable
    assert p.dominant_pole.real == pytest.approx(-0.004575, rel=1e-3)
    assert p.dominant_damping_ratio == pytest.approx(1.0)


def test_state_space_response_equals_the_transfer_function_step_response():
    # linear.response builds the loop with interconnect; control.feedback of transfer functions is
    # an independent path. Exact discretisation on the grid: agreement to rounding.
    for mode in ("error", "measurement"):
        s = scenario_with(controller={"derivative_on": mode}, simulation={"duration_s": 10.0})
        resp = linear.response(s, sampled_data=False)
        t = resp.t_s
        t0 = s.command.step_time_s
        step = control.step_response(linear.reference_loop_tf(s), t[t >= t0] - t0)
        y = np.zeros_like(t)
        y[t >= t0] = np.radians(s.command.step_deg) * np.asarray(step.outputs).ravel()
        np.testing.assert_allclose(resp.theta_rad, y, atol=1e-9)


def test_mujoco_model_linearised_by_finite_differences_matches_eq7():
    for vehicle in (Vehicle(), Vehicle(inertia_yy_kg_m2=5100.0, pitch_damping_n_m_s_rad=212.75)):
        a_fd, b_fd = linearize_mujoco(Scenario(vehicle=vehicle))
        a, b, _, _ = linear.plant_matrices(vehicle)
        # central differences of an analytic sin(): truncation ~ eps^2, rounding ~ 1e-16/eps
        np.testing.assert_allclose(a_fd, a, rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose(b_fd, b, rtol=1e-7, atol=1e-9)


def _rhp_roots(coeffs) -> int:
    return int(np.sum(np.roots(coeffs).real > 0))


@pytest.mark.parametrize("seed", range(20))
def test_routh_sign_changes_count_right_half_plane_roots(seed):
    rng = np.random.default_rng(seed)
    roots = rng.normal(size=4) + 1j * 0
    roots[:2] = complex(rng.normal(), abs(rng.normal())), 0
    roots[1] = np.conj(roots[0])
    coeffs = np.real(np.poly(roots))
    r = linear.routh_hurwitz(coeffs)
    assert r.sign_changes == _rhp_roots(coeffs)
    assert r.stable == (_rhp_roots(coeffs) == 0)


def test_routh_zero_first_column_uses_epsilon():
    # s^4 + s^3 + 2 s^2 + 2 s + 3: the classic zero in the first column; two RHP roots
    coeffs = [1, 1, 2, 2, 3]
    r = linear.routh_hurwitz(coeffs)
    assert r.special and "epsilon" in r.special
    assert r.sign_changes == 2 == _rhp_roots(coeffs)
    assert not r.stable


def test_routh_all_zero_row_uses_the_auxiliary_polynomial():
    # (s^2 + 4)(s + 1)(s + 2): roots on the imaginary axis, none in the RHP, not asymptotically stable
    coeffs = np.polymul([1, 0, 4], np.polymul([1, 1], [1, 2]))
    r = linear.routh_hurwitz(coeffs)
    assert r.sign_changes == 0 and not r.stable and "auxiliary" in r.special


def test_describe_reports_margins_and_both_polynomials():
    d = linear.describe(Scenario())
    assert d["characteristic_ideal_derivative"]["coefficients"] == pytest.approx([4250, 59985, 201350, 920])
    assert d["characteristic_filtered_derivative"]["stable"]
    pm = d["margins"]["phase_margin_deg"]
    # independent: phase margin from the loop's frequency response at the gain crossover
    loop = linear.controller_tf(ControllerConfig()) * linear.plant_tf(Vehicle())
    w = np.logspace(-2, 3, 200000)
    mag, phase, _ = control.frequency_response(loop, w)
    i = np.nonzero(np.diff(np.sign(np.asarray(mag).ravel() - 1.0)))[0][-1]
    assert pm == pytest.approx(180 + np.degrees(np.asarray(phase).ravel()[i]), abs=0.05)


def test_linear_plots_draws_bode_root_locus_nyquist_and_step(tmp_path, capsys):
    from mpbft_mj.cli import main

    out = tmp_path / "lp"
    assert main(["linear", "--plots", "--out", str(out)]) == 0
    for name in ("bode", "root_locus", "nyquist", "step"):
        assert (out / f"{name}.png").stat().st_size > 5000
    text = capsys.readouterr().out
    assert text.count("gain margin: infinite (the phase never crosses -180 deg)") == 1
    # a law without a continuous loop: one line, exit 2
    assert main(["linear", "--plots", "--set", "controller.type=python", "--set", "controller.python_class=math:x",
                 "--out", str(tmp_path / "o2")]) == 2


def test_an_unstable_loops_response_overflows_quietly_and_says_so_in_its_values(capfd):
    """Gains the validation accepts (kp = 1e9) make a loop whose linear response passes float64's
    range within the run (sampled at 1 kHz, it is unstable): it is inf or nan from there on, as the
    recursion gives, and numpy's
    overflow warnings (four multi-line ones on a flight test's stderr) are not printed."""
    import warnings

    s = scenario_with(controller={"kp": 1e9}, simulation={"duration_s": 4.0})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        response = linear.response(s, sampled_data=True)
    assert np.isfinite(response.theta_rad[0]) and not np.all(np.isfinite(response.theta_rad))
    assert capfd.readouterr().err == ""
