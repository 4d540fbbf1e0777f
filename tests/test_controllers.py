"""Users' controllers in the loop (issue 13, in-process part): a Python class and a state-space
law fly through the flight computer; LTI controllers get the exact sampled-data cross-check,
nonlinear ones none (and metrics.json says so); reports name the law that flew."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import mpbft_mj as mp
from mpbft_mj import linear
from mpbft_mj.evaluation import pitch_step
from mpbft_mj.sinks import report
from mpbft_mj.cli import main
from mpbft_mj.gnc.controllers import discrete_matrices
from mpbft_mj.engine import Engine, fly
from mpbft_mj.errors import ConfigError, SimulationDiverged
from mpbft_mj.evaluation import evaluate

SCRIPTS = Path(__file__).resolve().parents[1] / "scripts" / "controllers"
TAU = 0.05

PID_COPY = '''
import math
class PIDCopy:
    """The bench's PID (derivative on error) as a user would write it."""
    def __init__(self, kp, ki, kd, tau_s, period_s):
        self.kp, self.ki, self.kd, self.tau, self.T = kp, ki, kd, tau_s, period_s
        self.alpha = -math.expm1(-period_s / tau_s)
    def reset(self):
        self.S, self.f, self.e_prev = 0.0, None, 0.0
    def step(self, t_s, m, ref):
        e = ref - m.theta_rad
        if self.f is None:
            self.f = e
        else:
            self.S = self.S + self.T * self.e_prev
            self.f = self.f + self.alpha * (self.e_prev - self.f)
        self.e_prev = e
        return self.kp * e + self.ki * self.S + self.kd * (e - self.f) / self.tau
    def describe(self):
        return "a PID copy"
class Bad:
    def reset(self):
        pass
    def step(self, t_s, m, ref):
        return float("nan") if t_s > 0.5 else 0.0
class NoStep:
    def reset(self):
        pass
'''


@pytest.fixture()
def user_file(tmp_path):
    f = tmp_path / "mine.py"
    f.write_text(PID_COPY)
    return f


def _python(s, f, cls="PIDCopy", **params):
    p = {"kp": 12.5, "ki": 0.08, "kd": 5.2, "tau_s": TAU, "period_s": 0.001} if cls == "PIDCopy" else {}
    p.update(params)
    return s.with_values({"controller.type": "python", "controller.python_class": f"{f}:{cls}", "controller.params": p})


def _pid_as_statespace(s):
    # the PID of Eq. 13 with input e: x = [S, f], S' = e, tau f' = e - f, u = Kp e + Ki S + Kd (e - f) / tau
    c = s.controller
    return s.with_values({"controller.type": "statespace", "controller.a": [[0.0, 0.0], [0.0, -1.0 / TAU]],
                          "controller.b": [[1.0], [1.0 / TAU]], "controller.c": [[c.ki, -c.kd / TAU]],
                          "controller.d": [[c.kp + c.kd / TAU]]})


def test_a_python_pid_flies_as_the_built_in_pid(user_file):
    s = mp.load_scenario("pitch-step")
    ref, mine = fly(s), fly(_python(s, user_file))
    # the same difference equations, summed in another order: rounding only
    assert np.max(np.abs(np.degrees(mine.theta_rad - ref.theta_rad))) < 1e-12
    assert np.isnan(mine.p_term_rad).all()  # no PID terms recorded for another law
    # in a batch beside PID and state-space vehicles each flies exactly as alone
    ss = _pid_as_statespace(s)
    batch = Engine([s, _python(s, user_file), ss, s]).run()
    assert np.array_equal(batch[1].theta_rad, mine.theta_rad) and np.array_equal(batch[0].theta_rad, ref.theta_rad)
    assert np.array_equal(batch[2].theta_rad, fly(ss).theta_rad) and np.array_equal(batch[3].u_rad, ref.u_rad)


def test_the_pid_as_a_state_space_law_flies_and_analyses_as_the_pid():
    s = mp.load_scenario("pitch-step")
    ss = _pid_as_statespace(s)
    assert np.max(np.abs(np.degrees(fly(ss).theta_rad - fly(s).theta_rad))) < 1e-10
    np.testing.assert_allclose(np.sort_complex(linear.closed_loop_poles(ss)), np.sort_complex(linear.closed_loop_poles(s)),
                               rtol=1e-9)
    assert linear.margins(ss).phase_margin_deg == pytest.approx(linear.margins(s).phase_margin_deg, rel=1e-9)
    # its transfer function form is the same law
    c = s.controller
    tf = s.with_values({"controller.type": "statespace",
                        "controller.num": [c.kp * TAU + c.kd, c.kp + c.ki * TAU, c.ki], "controller.den": [TAU, 1.0, 0.0]})
    assert np.max(np.abs(np.degrees(fly(tf).theta_rad - fly(ss).theta_rad))) < 1e-9


@pytest.mark.parametrize("discrete", [False, True])
def test_a_state_space_law_equals_its_exact_sampled_data_loop(discrete):
    # A lead-lag controller with integral action (not the PID), linearized plant: MuJoCo against
    # the exact sampled-data model built from the same discrete matrices. Bound 1e-9 deg: the
    # RK4 plant against its exact ZOH solution (measured ~1e-11 deg, as for the PID).
    s = mp.load_scenario("pitch-step").with_values({"simulation.linearized": True, "simulation.duration_s": 6.0})
    law = s.with_values({"controller.type": "statespace", "controller.a": [[0.0, 0.0], [0.0, -25.0]],
                         "controller.b": [[1.0], [25.0]], "controller.c": [[0.6, -40.0]], "controller.d": [[52.0]]})
    if discrete:
        ad, bd, c, d = discrete_matrices(law.controller, s.sim.control_period_s)
        law = law.with_values({"controller.a": ad.tolist(), "controller.b": bd.tolist(), "controller.c": c.tolist(),
                               "controller.d": d.tolist(), "controller.discrete": True})
    tr = fly(law)
    r = evaluate(tr)
    assert r.check.sampled_data_max_abs_error_deg <= 1e-9
    if discrete:
        assert r.check.max_abs_error_deg is None and "discrete time" in r.check.missing
    else:
        assert 0.0 < r.check.max_abs_error_deg < 0.2  # the continuous loop: the sample-and-hold difference
    assert r.poles.stable and "state-space controller (2 states" in r.controller
    assert "Kp=" not in report.format_report(r)


def test_a_python_controller_gets_no_cross_check_and_reports_name_it(user_file, tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(f'[controller]\ntype = "python"\npython_class = "mine.py:PIDCopy"\n'
                 f'[controller.params]\nkp = 12.5\nki = 0.08\nkd = 5.2\ntau_s = {TAU}\nperiod_s = 0.001\n'
                 '[simulation]\nduration_s = 3.0\n')
    (tmp_path / "mine.py").write_text(PID_COPY)  # relative to the scenario file's folder
    out = tmp_path / "o"
    assert main(["flight-test", "--config", str(f), "--out", str(out), "--no-plots"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["controller"]["type"] == "python" and "a PID copy" in m["controller"]["description"]
    assert m["cross_check"]["max_abs_error_deg"] is None and m["cross_check"]["sampled_data_max_abs_error_deg"] is None
    assert "no closed-loop cross-check" in m["cross_check"]["not_compared"] and m["linear_model"] is None
    assert "kp" not in m["parameters"]["controller"]  # no PID gains listed for another law


def test_a_python_controller_that_returns_nan_stops_the_flight_with_the_reason(user_file, tmp_path):
    s = _python(mp.load_scenario("pitch-step").with_values({"simulation.duration_s": 2.0}), user_file, "Bad")
    with pytest.raises(SimulationDiverged, match="returned nan at t=0.5010 s") as exc:
        fly(s)
    assert len(exc.value.trace) == 501  # the samples flown before it are kept


@pytest.mark.parametrize("values, message", [
    ({"controller.type": "python"}, "needs controller.python_class"),
    ({"controller.type": "python", "controller.python_class": "no_such_module_x:C"}, "cannot import 'no_such_module_x'"),
    ({"controller.type": "python", "controller.python_class": "math:Nope"}, "has no class 'Nope'"),
    ({"controller.type": "statespace", "controller.a": [[0.0, 1.0]], "controller.b": [[1.0]], "controller.c": [[1.0]],
      "controller.d": [[1.0]]}, "controller.a is 1 x 2; valid: 1 x 1"),
    ({"controller.type": "statespace"}, "needs either a, b, c, d"),
    ({"controller.type": "statespace", "controller.num": [1.0, 2.0, 3.0], "controller.den": [1.0, 1.0]}, "must be proper"),
    ({"controller.a": [[1.0]]}, "are for controller.type = 'statespace'"),
    ({"controller.type": "lqr"}, "controller.type = 'lqr': must be one of pid, statespace, python"),
    ({"controller.type": "statespace", "controller.a": [["x"]], "controller.b": [[1.0]], "controller.c": [[1.0]],
      "controller.d": [[1.0]]}, r"controller.a\[0\]\[0\] = 'x': expected a number"),
])
def test_bad_controllers_are_one_line_errors(values, message):
    with pytest.raises(ConfigError, match=message) as exc:
        fly(mp.load_scenario("pitch-step").with_values(values))
    assert "\n" not in str(exc.value)


def test_a_class_without_step_is_refused_before_flying(user_file, tmp_path, capsys):
    s = _python(mp.load_scenario("pitch-step"), user_file, "NoStep")
    with pytest.raises(ConfigError, match="has no step method"):
        fly(s)
    code = main(["flight-test", "--set", "controller.type=python", "--set", f"controller.python_class={user_file}:NoStep",
                 "--out", str(tmp_path / "o")])
    assert code == 2 and "has no step method" in capsys.readouterr().err


def test_the_worked_examples_fly():
    lqr = evaluate(fly(mp.load_scenario(str(SCRIPTS / "lqr.toml"))))
    assert lqr.metrics.steady_state_error_deg < 1e-6  # the integrator removes the paper PID's 1.3 deg
    assert "LQR with integral action" in lqr.controller and lqr.check.missing
    sched = evaluate(fly(mp.load_scenario(str(SCRIPTS / "scheduled_pid.toml"))))
    assert "scheduled on thrust" in sched.controller and math.isfinite(sched.metrics.overshoot_pct)


def test_tune_refuses_a_law_that_is_not_a_pid(user_file, tmp_path, capsys):
    f = tmp_path / "t.toml"
    f.write_text(f'[controller]\ntype = "python"\npython_class = "{user_file}:PIDCopy"\n')
    code = main(["tune", "--config", str(f), "--out", str(tmp_path / "o")])
    assert code == 2 and "tunes the PID" in capsys.readouterr().err


# -- command profiles ------------------------------------------------------------------------------

PROFILE = [[0.5, 0.0], [1.5, 4.0], [3.0, 4.0], [3.5, -2.0], [5.0, 1.0]]


@pytest.mark.parametrize("interpolation", ["linear", "hold"])
def test_a_command_profile_is_sampled_as_the_linear_model_sees_it(interpolation):
    s = mp.load_scenario("pitch-step").with_values({"simulation.linearized": True, "simulation.duration_s": 6.0,
                                                    "command.profile": PROFILE, "command.interpolation": interpolation})
    tr = fly(s)
    t = tr.t_s
    want = np.interp(t, [p[0] for p in PROFILE], [p[1] for p in PROFILE]) if interpolation == "linear" else \
        np.array([next(d for tt, d in reversed(PROFILE) if tt <= x + 1e-9) if x >= PROFILE[0][0] - 1e-9 else PROFILE[0][1]
                  for x in t])
    np.testing.assert_allclose(tr.theta_ref_deg, want, atol=1e-12)
    r = evaluate(tr)
    assert r.check.sampled_data_max_abs_error_deg <= 1e-9  # the same reference samples in the model
    assert r.metrics.reference == "profile" and r.metrics.rise_time_s is None and r.verdict.rise_time_s is None
    assert r.metrics.steady_state_error_deg == pytest.approx(abs(1.0 - tr.theta_deg[-1]), abs=1e-12)
    assert r.verdict.overall == (r.metrics.steady_state_error_deg < s.thresholds.steady_state_error_deg)
    text = report.format_report(r)
    assert "n/a (profile)" in text and "command profile of 5 points" in text


def test_a_python_controller_is_given_the_profile(user_file):
    s = _python(mp.load_scenario("pitch-step").with_values({"simulation.duration_s": 6.0, "command.profile": PROFILE}),
                user_file)
    ref = fly(mp.load_scenario("pitch-step").with_values({"simulation.duration_s": 6.0, "command.profile": PROFILE}))
    assert np.max(np.abs(np.degrees(fly(s).theta_rad - ref.theta_rad))) < 1e-12


@pytest.mark.parametrize("profile, message", [
    ([[0.0, 1.0]], "one point is not a profile"),
    ([[0.0, 1.0], [0.0, 2.0]], r"command.profile\[1\]: t_s = 0.0 must be >= 0 and after the point before it"),
    ([[0.0, 1.0], [1.0, 95.0]], r"command.profile\[1\]: 95.0 deg must be within \(-90, 90\)"),
    ([[0.0, 1.0, 2.0]], r"command.profile\[0\] = \[0.0, 1.0, 2.0\]: expected a point \[t_s, deg\]"),
    ("ramp", "expected an array of at most"),
])
def test_bad_profiles_are_one_line_errors(profile, message):
    with pytest.raises(ConfigError, match=message):
        mp.load_scenario("pitch-step").with_values({"command.profile": profile})


# -- the 6-DOF vehicle: every law on three axes (issue 14, item 2) ----------------------------------

PID3_COPY = PID_COPY + '''
class PID3Copy:
    """The bench's three-axis PID as a user would write it: pitch and yaw with the pitch gains,
    roll to a torque with the roll gains (the bench clamps the torque)."""
    def __init__(self, kp, ki, kd, roll_kp, roll_ki, roll_kd, tau_s, period_s):
        self.axes = [PIDCopy(kp, ki, kd, tau_s, period_s), PIDCopy(kp, ki, kd, tau_s, period_s),
                     PIDCopy(roll_kp, roll_ki, roll_kd, tau_s, period_s)]
    def reset(self):
        for a in self.axes:
            a.reset()
    def step(self, t_s, m, ref):
        class M:  # each axis' PIDCopy reads theta_rad: hand it that axis' angle
            pass
        out = []
        for a, angle, r in zip(self.axes, (m.theta_rad, m.psi_rad, m.phi_rad), ref, strict=True):
            one = M()
            one.theta_rad = angle
            out.append(a.step(t_s, one, r))
        return {"u_pitch_rad": out[0], "u_yaw_rad": out[1], "roll_torque_n_m": out[2]}
class One:
    def reset(self):
        pass
    def step(self, t_s, m, ref):
        return 0.0
class Two:
    def reset(self):
        pass
    def step(self, t_s, m, ref):
        return (0.0, 0.0)
class NoRoll:
    def reset(self):
        pass
    def step(self, t_s, m, ref):
        return {"u_pitch_rad": 0.0, "u_yaw_rad": 0.0}
class Late:
    def reset(self):
        pass
    def step(self, t_s, m, ref):
        return (0.0, float("inf") if t_s > 0.2 else 0.0, 0.0)
class Text:
    def reset(self):
        pass
    def step(self, t_s, m, ref):
        return "123"
'''

AXES6 = [("pitch", 5.0), ("yaw", 5.0), ("roll", 10.0)]  # the roll step saturates the roll torque at first


def _six_axis(axis, step, **values):
    return mp.load_scenario("pitch-step").with_values({"simulation.dof": 6, "simulation.duration_s": 3.0,
                                                       "command.axis": axis, "command.step_deg": step, **values})


@pytest.fixture()
def user_file3(tmp_path):
    f = tmp_path / "mine3.py"
    f.write_text(PID3_COPY)
    return f


def _python3(s, f, cls="PID3Copy"):
    c = s.controller
    p = {"kp": c.kp, "ki": c.ki, "kd": c.kd, "roll_kp": c.roll_kp, "roll_ki": c.roll_ki, "roll_kd": c.roll_kd,
         "tau_s": TAU, "period_s": 0.001} if cls == "PID3Copy" else {}
    return s.with_values({"controller.type": "python", "controller.python_class": f"{f}:{cls}", "controller.params": p})


@pytest.mark.parametrize("axis, step", AXES6)
def test_every_law_flies_the_6dof_vehicle_on_each_axis_as_the_built_in_pid(axis, step, user_file3):
    # The three-axis PID written by a user (a Python class) and the PID as a state-space law (on
    # pitch and yaw; the roll PID holds roll) against the built-in flight computer. The same
    # difference equations summed in another order: rounding only (bound 1e-12 deg; measured
    # 0 to 3e-14 deg). Each also flies bit for bit as alone in a batch with the others.
    s = _six_axis(axis, step, **({"vehicle.roll_torque_limit_n_m": 1500.0} if axis == "roll" else {}))
    ref = fly(s)
    mine, ss = _python3(s, user_file3), _pid_as_statespace(s)
    flown = {"python": fly(mine), "statespace": fly(ss)}
    for kind, tr in flown.items():
        for ch in ("theta_rad", "psi_rad", "phi_rad", "roll_torque_n_m", "u_yaw_rad"):
            err = np.max(np.abs(getattr(tr, ch) - getattr(ref, ch)))
            assert err < 1e-12 * max(1.0, np.max(np.abs(getattr(ref, ch)))), (kind, ch, err)
    if axis == "roll":  # the torque limit was reached: the clamp is the bench's, whatever the law
        assert np.max(np.abs(flown["python"].roll_torque_n_m)) == 1500.0
    batch = Engine([s, mine, ss]).run()
    assert np.array_equal(batch[0].phi_rad, ref.phi_rad) and np.array_equal(batch[1].psi_rad, flown["python"].psi_rad)
    assert np.array_equal(batch[2].theta_rad, flown["statespace"].theta_rad)
    assert "on pitch and on yaw; roll: PID Kp=8000" in evaluate(flown["statespace"]).controller


def test_a_6dof_state_space_law_is_cross_checked_and_keeps_its_roll_gains():
    # pitch and yaw: the exact sampled-data loop of the same matrices (as the PID's, 0.0014 deg on
    # the nonlinear vehicle); roll: the roll PID's own loop, with the gains the scenario gave
    for axis in ("yaw", "roll"):
        s = _six_axis(axis, 0.5, **{"controller.roll_kp": 4000.0, "controller.roll_kd": 3000.0})
        ss, pid = evaluate(fly(_pid_as_statespace(s))), evaluate(fly(s))
        assert ss.check.sampled_data_max_abs_error_deg == pytest.approx(pid.check.sampled_data_max_abs_error_deg, rel=1e-9)
        assert ss.check.sampled_data_max_abs_error_deg < (1e-8 if axis == "roll" else 1e-2)
        np.testing.assert_allclose(np.sort_complex(ss.poles.poles), np.sort_complex(pid.poles.poles), rtol=1e-9)
    law = _pid_as_statespace(_six_axis("roll", 1.0, **{"controller.roll_kp": 4000.0}))
    again = mp.Scenario.from_dict(law.to_dict())  # a written scenario flies the same roll loop
    assert again.controller.roll_kp == 4000.0 and "roll_kp" in law.to_dict()["controller"]


def test_mpbft_linear_prints_a_6dof_state_space_laws_roll_loop_and_refuses_its_physical_gimbal(tmp_path, capsys):
    # the roll loop under a state-space law is the roll PID's; the physical gimbal's linear model is the PID's only
    law = _pid_as_statespace(_six_axis("roll", 1.0, **{"controller.roll_kp": 4000.0}))
    f = tmp_path / "roll.toml"
    f.write_text(law.to_toml())
    assert main(["linear", "--config", str(f), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert "roll loop" in d["model"]
    poles = sorted(complex(*p).real for p in d["closed_loop_poles"])
    assert np.allclose(poles, sorted(linear.closed_loop_poles(law).real))
    f.write_text(law.with_values({"command.axis": "pitch", "simulation.gimbal": "thrust-force"}).to_toml())
    assert main(["linear", "--config", str(f)]) == 2
    err = capsys.readouterr().err
    assert "built-in PID only" in err and len(err.strip().splitlines()) == 1


def test_the_quaternion_pd_example_flies_both_vehicles_alike():
    # scripts/controllers/quaternion_pd.py from the plant's quaternion and body rates: in the pitch
    # plane (ideal torque) the 6-DOF flight is the planar flight of the same law (the free body's
    # rounding: bound 1e-9 deg, measured 1e-14), and a yaw step is that pitch step turned about the
    # long axis (the vehicle is axisymmetric: 4e-16 deg), with no motion on the other axes
    s = mp.load_scenario("pitch-step").with_values({
        "simulation.duration_s": 4.0, "controller.type": "python",
        "controller.python_class": f"{SCRIPTS / 'quaternion_pd.py'}:QuaternionPD"})
    planar, pitch = fly(s), fly(s.with_values({"simulation.dof": 6}))
    yaw = fly(s.with_values({"simulation.dof": 6, "command.axis": "yaw"}))
    assert np.max(np.abs(np.degrees(pitch.theta_rad - planar.theta_rad))) < 1e-9
    assert np.max(np.abs(np.degrees(yaw.psi_rad - pitch.theta_rad))) < 1e-12
    assert np.max(np.abs(yaw.theta_rad)) == 0.0 and np.max(np.abs(yaw.phi_rad)) == 0.0
    r = evaluate(fly(mp.load_scenario(str(SCRIPTS / "quaternion_pd.toml"))))
    assert "quaternion-feedback PD" in r.controller and r.verdict.overall
    assert pitch_step.cross_coupling_deg(r.trace) == {"pitch": 0.0, "roll": 0.0}


@pytest.mark.parametrize("cls, message", [
    ("One", r"returned 0.0 at t=0.0000 s: expected \(u_pitch_rad, u_yaw_rad, roll_torque_n_m\[, thrust_n\]\)"),
    ("Two", "returned 2 values at t=0.0000 s"),
    ("NoRoll", "a mapping without roll_torque_n_m at t=0.0000 s"),
    ("Late", "returned u_yaw_rad = inf at t=0.2010 s: not a finite number"),
    ("Text", "returned '123' at t=0.0000 s"),
])
def test_a_6dof_python_law_that_returns_the_wrong_command_stops_with_the_reason(cls, message, user_file3):
    with pytest.raises(SimulationDiverged, match=message) as exc:
        fly(_python3(_six_axis("pitch", 5.0), user_file3, cls))
    assert "\n" not in str(exc.value)


COMPILED_PID = '''
from mpbft_mj import load_scenario
from mpbft_mj.gnc.handles import PID


class CompiledPID:
    """The built-in PID's compiled law through the one AttitudeLaw interface (its handle's step)."""

    def __init__(self):
        self.pid = PID(load_scenario("pitch-step").controller)

    def reset(self):
        self.pid.reset()

    def step(self, t_s, measurement, reference_rad):
        assert measurement.theta_ref_rad == reference_rad  # the measurement carries the command too
        return self.pid.step(t_s, measurement).u_rad
'''


def test_every_attitude_law_is_one_interface_the_built_in_pid_through_it_flies_the_same_bits(tmp_path):
    # The PID handle, the state-space handle, a user's class (PythonLaw) and the external flight
    # computer (ExternalLaw) all have reset() and step(t_s, measurement) -> Command. The built-in
    # PID's own compiled law, stepped from Python through that interface, flies the same bits as
    # the flight computer inside MuJoCo (the same function on the same numbers: no tolerance).
    from mpbft_mj.gnc import AttitudeLaw, Command, Measurement
    from mpbft_mj.gnc.controllers import ExternalLaw, PythonLaw
    from mpbft_mj.gnc.handles import PID, StateSpaceLaw

    for cls in (PID, StateSpaceLaw, PythonLaw, ExternalLaw):
        assert callable(getattr(cls, "reset")) and callable(getattr(cls, "step")), cls
    s = mp.load_scenario("pitch-step")
    assert isinstance(PID(s.controller).step(0.0, Measurement(theta_ref_rad=0.1)), Command)
    ss_cfg = _pid_as_statespace(s).controller
    a, b = StateSpaceLaw(ss_cfg, 0.001), StateSpaceLaw(ss_cfg, 0.001)
    for k in range(3):  # the step of the measurement is the law of its error, r - theta
        m = Measurement(theta_rad=0.01 * k, theta_ref_rad=0.1)
        assert a.step(k * 0.001, m).u_rad == b.update(0.1 - 0.01 * k)
    f = tmp_path / "compiled_pid.py"
    f.write_text(COMPILED_PID)
    mine = fly(s.with_values({"controller.type": "python", "controller.python_class": f"{f}:CompiledPID"}))
    ref = fly(s)
    assert np.array_equal(mine.theta_rad, ref.theta_rad) and np.array_equal(mine.u_rad, ref.u_rad)
    assert AttitudeLaw.__doc__ and "rad" in AttitudeLaw.step.__doc__
