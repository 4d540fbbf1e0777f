"""The one engine: N vehicles in one MuJoCo model fly bit-identically to each vehicle flown alone.

Why exact equality can be asked for: every law is one compiled function that runs on one
vehicle's own rows (its parameters and state), whatever the batch; each vehicle is its own
kinematic tree, the collision filter keeps vehicles from touching, and the constraint Jacobians are
sparse at every size. The one exception is the ground-contact phase, where MuJoCo's solver couples
the contact islands by rounding (:data:`CONTACT_RTOL`, measured and bounded below). Any other
tolerance would hide a coupling.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os

import mujoco
import numpy as np
import pytest

import mpbft_mj as mp
from mpbft_mj.engine import SHARED_SIM, Engine, Flight, batch_key
from mpbft_mj.errors import ConfigError
from mpbft_mj.config import _SECTIONS, Disturbance
from mpbft_mj.trace import NAMES

LONG = os.environ.get("MPBFT_ENGINE_LONG") == "1"


#: After a vehicle's own first ground contact its numbers may differ from its alone flight by
#: rounding: MuJoCo's Newton solver treats the whole model as one system, so the vehicles' contact
#: forces are solved together. The engine lets it converge to rounding (``tolerance = 0``, see
#: ``model._set_options``): with MuJoCo's default tolerance the stopping test depends on the model's
#: size and launches drifted 3.4e-8 between a batch of 200 and alone; converged, the differences
#: are rounding of the shared solve (measured up to 4e-16 of the channel's scale; exactly 0 before
#: a vehicle's own contact, where it is in no constraint and MuJoCo takes the unconstrained
#: acceleration). The touchdown record itself comes from that free flight, so it is exact. The
#: bound is what the issue allows (1e-12 of the value's scale).
CONTACT_RTOL = 1e-12


def _differences(a, b) -> list[str]:
    """What differs between two traces: bit for bit, except that after the vehicle's first ground
    contact a channel may differ by :data:`CONTACT_RTOL` of its largest magnitude."""
    out = []
    touch = a.events.get("touchdown", {}).get("time_s")
    split = len(a.t_s) if touch is None else int(np.searchsorted(a.t_s, touch))
    if a.scenario.mode == "launch":
        split = 0  # a launch starts standing on the pad: in contact from its first step
    if len(a.t_s) != len(b.t_s):
        return [f"length {len(a.t_s)} != {len(b.t_s)}"]
    rtol = CONTACT_RTOL
    for n in NAMES + ("quat_wxyz",):
        x, y = getattr(a, n), getattr(b, n)
        if not np.array_equal(x[:split], y[:split], equal_nan=True):  # NaN: a channel this flight has not
            out.append(f"{n} before contact")
        elif split < len(x) and not np.array_equal(x[split:], y[split:], equal_nan=True):
            scale = float(np.max(np.abs(x))) or 1.0
            err = float(np.max(np.abs(x[split:] - y[split:])))
            if not err <= rtol * scale:
                out.append(f"{n} after contact: {err:.3g} > {rtol:g} x {scale:.3g}")
    for attr in ("events", "complete", "stop_reason"):
        if getattr(a, attr) != getattr(b, attr):
            out.append(f"{attr}: {getattr(a, attr)!r} != {getattr(b, attr)!r}")
    return out


def _alone(s):
    return Engine([s]).run()[0]


# -- N = 1 against N = 200 ------------------------------------------------------------------------


def _landing(**extra):
    values = {"initial.altitude_m": 7.0, "initial.vertical_speed_m_s": -4.0, "touchdown.settle_s": 0.4,
              "wind.enabled": True, "wind.speed_m_s": 7.0, "wind.turbulence": "light", "wind.seed": 3,
              "actuator.enabled": True, "actuator.rate_limit_deg_s": 40.0, "actuator.lag_time_constant_s": 0.03,
              "actuator.delay_s": 0.004, "sensor.enabled": True, "sensor.noise_deg": 0.05, "sensor.seed": 5,
              "sensor.sample_period_s": 0.002, "simulation.duration_s": 4.0}
    values.update(extra)
    return mp.load_scenario("landing").with_values(values)


def _pitch_step(**extra):
    s = mp.load_scenario("pitch-step").with_values({"simulation.duration_s": 3.0, **extra})
    return s.replace(disturbances=(Disturbance("step", 0.6, 500.0), Disturbance("ramp", 0.4, 300.0, 0.5),
                                   Disturbance("pulse", 0.8, -800.0, 0.3)))


def _launch(**extra):
    return mp.load_scenario("launch").with_values({"simulation.duration_s": 4.0, "command.step_time_s": 1.0, **extra})


CASES = {"pitch-step": _pitch_step, "windy landing with devices": _landing, "launch": _launch}


@pytest.mark.parametrize("case", list(CASES))
def test_the_same_scenario_in_every_one_of_200_slots_flies_as_it_does_alone(case):
    s = CASES[case]()
    alone = _alone(s)
    if case == "windy landing with devices":
        assert "touchdown" in alone.events  # the contact phase is part of what is compared
    batch = Engine([s] * 200).run()
    for i, tr in enumerate(batch):
        assert not _differences(tr, alone), (i, _differences(tr, alone))


def _dispersed(case: str, n: int) -> list:
    rng = np.random.default_rng(11)
    out = []
    for i in range(n):
        if case == "pitch-step":
            values = {"controller.kp": rng.uniform(6.0, 30.0), "vehicle.inertia_yy_kg_m2": rng.normal(4250.0, 300.0),
                      "initial.pitch_deg": rng.normal(0.0, 1.0), "command.step_time_s": rng.uniform(0.2, 1.0)}
            if i == 7:
                values["controller.kp"] = 3000.0  # diverges: stopped alone, the others fly on
        elif case == "windy landing with devices":
            values = {"wind.speed_m_s": rng.uniform(0.0, 10.0), "wind.seed": int(rng.integers(1000)),
                      "sensor.seed": int(rng.integers(1000)), "initial.altitude_m": rng.uniform(5.0, 8.0),
                      "initial.pitch_deg": rng.normal(0.0, 1.0), "engine.touchdown_speed_m_s": rng.uniform(0.6, 2.0)}
            if i % 5 == 0:
                values["actuator.enabled"] = False
            if i % 7 == 0:
                values["wind.enabled"] = False
        else:
            values = {"engine.climb_rate_m_s": rng.uniform(20.0, 60.0), "vehicle.mass_kg": rng.normal(2500.0, 100.0),
                      "initial.pitch_deg": rng.normal(0.0, 2.0)}
        out.append(CASES[case](**values))
    return out


@pytest.mark.parametrize("case", list(CASES))
def test_a_dispersed_set_flown_as_one_batch_equals_each_flown_alone(case):
    scenarios = _dispersed(case, 200)
    batch = Engine(scenarios).run()
    # every vehicle alone in the long profile; here the first, the last, the diverging one and a
    # random few (each alone flight is independent of the others)
    picks = range(200) if LONG else sorted({0, 7, 199, *np.random.default_rng(5).choice(200, 8, replace=False).tolist()})
    for i in picks:
        alone = _alone(scenarios[i])
        assert not _differences(batch[i], alone), (i, _differences(batch[i], alone))
    if case == "pitch-step":
        assert not batch[7].complete and "envelope" in batch[7].stop_reason
        assert sum(tr.complete for tr in batch) == 199
    if case == "windy landing with devices":
        assert sum("touchdown" in tr.events for tr in batch) >= 190  # the contact phase is compared
        assert len({len(tr.t_s) for tr in batch}) > 10  # each run ended at its own sample


def _six_landing(**extra):
    return mp.load_scenario("pad-landing").with_values({"initial.altitude_m": 9.0, "initial.x_m": 0.5, "initial.vy_m_s": 0.0,
                                                        "initial.vertical_speed_m_s": -4.0, "touchdown.settle_s": 0.3,
                                                        "simulation.duration_s": 6.0, **extra})


@pytest.mark.parametrize("case", ["landings", "landings, 4 physics steps a period", "6-DOF landings", "launches"])
def test_a_sample_taken_before_its_step_flies_the_bits_of_one_taken_inside_it(case):
    # A batch whose bodies burn propellant takes each period's sample before MuJoCo steps it (so
    # the step's first evaluation has the new mass) instead of inside that evaluation followed by
    # a second pass of its position and velocity stages. The two are the same flight, bit for bit,
    # touchdowns included (a first contact found before the step joins that evaluation's contacts
    # as the second pass had it).
    rng = np.random.default_rng(3)
    if case == "launches":
        scenarios = [_launch(**{"engine.climb_rate_m_s": rng.uniform(20.0, 60.0)}) for _ in range(6)]
    elif case == "6-DOF landings":
        scenarios = [_six_landing(**{"initial.pitch_deg": rng.normal(0.0, 1.0), "initial.altitude_m": rng.uniform(6.0, 12.0),
                                     "wind.seed": int(rng.integers(99))}) for _ in range(6)]
    else:
        extra = {"simulation.control_period_s": 0.004, "sensor.sample_period_s": 0.004} if "4 physics" in case else {}
        scenarios = [_landing(**{"initial.altitude_m": rng.uniform(5.0, 9.0), "wind.seed": int(rng.integers(99)),
                                 "initial.pitch_deg": rng.normal(0.0, 1.0), **extra}) for _ in range(6)]
    flown = {}
    for before in (True, False):
        engine = Engine(scenarios)
        assert engine.plant.sample_before  # six burning vehicles: taken before the step
        engine.plant.sample_before = before
        flown[before] = engine.run()
    if case != "launches":
        assert all("touchdown" in tr.events for tr in flown[True])  # the contact phase is compared
    for a, b in zip(flown[True], flown[False]):
        for n in NAMES + ("quat_wxyz",):
            assert np.array_equal(getattr(a, n), getattr(b, n), equal_nan=True), n
        assert (a.events, a.complete, a.stop_reason) == (b.events, b.complete, b.stop_reason)


def test_only_vehicles_down_take_part_in_contact_detection_and_each_lands_as_alone():
    # Landers spread from 6 m to 30 m come down one after another: a vehicle's feet are out of
    # MuJoCo's contact detection (their conaffinity zero) until its own first contact, in while it
    # stands, out again once its run ends (parked). Each must land exactly as it does alone, and the
    # model is as compiled after.
    heights = [6.0, 30.0, 12.0, 22.0]
    scenarios = [_landing(**{"initial.altitude_m": h, "initial.vertical_speed_m_s": -5.0, "simulation.duration_s": 10.0,
                             "wind.enabled": i % 2 == 0}) for i, h in enumerate(heights)]
    engine = Engine(scenarios)
    m = engine.model
    compiled = (m.geom_contype.copy(), m.geom_conaffinity.copy(), m.body_contype.copy(), m.body_conaffinity.copy())
    feet = engine.plant.kind.feet
    seen = []

    def watch(k, t_s):
        seen.append(tuple(bool(m.geom_conaffinity[f].all()) for f in feet))

    watch.every = 10
    engine.observers = [watch]
    batch = engine.run()
    for s, tr in zip(scenarios, batch):
        assert "touchdown" in tr.events
        assert not _differences(tr, _alone(s))
    assert any(any(row) and not all(row) for row in seen)  # some vehicles in contact while others fly
    assert all(any(row[i] for row in seen) for i in range(len(heights)))  # each took part in its turn
    for now, then in zip((m.geom_contype, m.geom_conaffinity, m.body_contype, m.body_conaffinity), compiled):
        assert np.array_equal(now, then)


def test_mixed_winds_in_one_batch_each_fly_as_they_do_alone():
    # The wind is one object over the windy vehicles' lanes: profiles, gust axes, turbulence
    # intensities, scales and seeds all differ from lane to lane, some vehicles fly in still air,
    # one with a gust only; each must fly exactly as it does alone.
    rng = np.random.default_rng(3)
    profiles, intensities = ("uniform", "power", "log"), ("none", "light", "moderate", "severe")
    scenarios = []
    for i in range(24):
        values = {"simulation.duration_s": 2.0, "wind.enabled": i % 6 != 5,
                  "wind.profile": profiles[i % 3], "wind.speed_m_s": float(rng.uniform(-9.0, 12.0)),
                  "wind.turbulence": intensities[i % 4], "wind.turbulence_scale": float(rng.uniform(0.5, 2.0)),
                  "wind.seed": int(rng.integers(10_000)), "wind.gust_amplitude_m_s": float(rng.uniform(0.0, 6.0)),
                  "wind.gust_start_s": float(rng.uniform(0.1, 1.0)), "wind.gust_duration_s": float(rng.uniform(0.2, 1.0)),
                  "wind.gust_axis": ("horizontal", "vertical")[i % 2],
                  "initial.altitude_m": float(rng.uniform(5.0, 1500.0))}
        scenarios.append(mp.load_scenario("pitch-step").with_values(values))
    batch = Engine(scenarios).run()
    for i, sc in enumerate(scenarios):
        alone = _alone(sc)
        assert not _differences(batch[i], alone), (i, _differences(batch[i], alone))
    assert sum(float(np.std(tr.wind_z_m_s)) > 0 for tr in batch) >= 12  # turbulence and gusts flew


def test_mixed_devices_in_one_batch_each_fly_as_they_do_alone():
    # The actuator and sensor models are one object each over the lanes of the vehicles that
    # have them: every stage configured in some lanes and not in others (servo order, delay,
    # rate limit, deadband, backlash, bias, position limit, each failure mode; sensor rate,
    # delay, lag, quantisation, drift and noise seeds); each vehicle must fly as it does alone.
    rng = np.random.default_rng(8)
    failures = ("none", "zero", "hardover", "stuck")
    scenarios = []
    for i in range(24):
        values = {"simulation.duration_s": 1.5, "actuator.enabled": i % 8 != 7, "sensor.enabled": i % 6 != 5,
                  "actuator.lag_time_constant_s": (0.0, 0.02, 0.0)[i % 3],
                  "actuator.natural_frequency_rad_s": (0.0, 0.0, 60.0)[i % 3], "actuator.damping_ratio": 0.7,
                  "actuator.delay_s": 0.001 * (i % 4), "actuator.rate_limit_deg_s": (0.0, 40.0, 120.0)[i % 3],
                  "actuator.deadband_width_deg": (0.0, 0.05)[i % 2], "actuator.hysteresis_width_deg": (0.0, 0.04)[(i // 2) % 2],
                  "actuator.bias_deg": float(rng.uniform(-0.1, 0.1)), "actuator.position_limit_deg": (0.0, 3.0)[(i // 3) % 2],
                  "actuator.failure": failures[i % 4], "actuator.failure_time_s": float(rng.uniform(0.3, 1.2)),
                  "sensor.sample_period_s": 0.001 * (1 + i % 3), "sensor.delay_s": 0.002 * (i % 3) * (1 + i % 3),
                  "sensor.lag_s": (0.0, 0.01)[i % 2], "sensor.quantisation_deg": (0.0, 0.01)[(i // 2) % 2],
                  "sensor.noise_deg": float(rng.uniform(0.0, 0.1)), "sensor.drift_deg_sqrt_s": (0.0, 0.05)[(i // 3) % 2],
                  "sensor.seed": int(rng.integers(10_000)), "command.step_time_s": 0.2}
        scenarios.append(mp.load_scenario("pitch-step").with_values(values))
    batch = Engine(scenarios).run()
    for i, sc in enumerate(scenarios):
        alone = _alone(sc)
        assert not _differences(batch[i], alone), (i, _differences(batch[i], alone))


def test_a_mujoco_warning_in_a_batch_flies_its_vehicles_alone():
    # A vehicle whose command is not finite makes MuJoCo warn; MuJoCo cannot say which vehicle,
    # so the batch is flown again one by one: the culprit stops with the reason, the others are
    # exactly their alone flights.
    good = _pitch_step()
    bad = _pitch_step(**{"vehicle.control_effectiveness_n_m_rad": 1e9, "controller.kp": 1e9,
                         "simulation.max_pitch_rate_deg_s": 1e9})
    batch = Engine([good, bad, good]).run()
    assert not _differences(batch[0], _alone(good)) and not _differences(batch[2], _alone(good))
    assert not batch[1].complete and batch[1].stop_reason


def _model_arrays(m) -> dict:
    out = {}
    for name in dir(m):
        if not name.startswith("_"):
            value = getattr(m, name, None)
            if isinstance(value, np.ndarray):
                out[name] = value.tobytes()
    return out


@pytest.mark.parametrize("contact", [True, False])
def test_a_batch_model_built_from_templates_is_the_model_of_its_vehicles_shaped_and_stripped(contact):
    # build_many(visual=False) attaches copies of one stripped template with each vehicle's feet
    # and numbers (model._physics_child); the compiled model must be, array for array, the one
    # from each vehicle's whole spec stripped to its physics. Without the feet the extents come
    # from a template too (model._extents) and must be those of the whole vehicle compiled alone
    # (with the feet, the model's own contact geoms give them: the same arrays, the same extents).
    from mpbft_mj.physics import model as mdl

    rng = np.random.default_rng(4)
    base = mp.load_scenario("landing")
    scenarios = [base.with_values({"vehicle.moment_arm_m": rng.uniform(1.5, 2.1), "vehicle.mass_kg": rng.normal(2500.0, 80.0),
                                   "vehicle.inertia_yy_kg_m2": rng.normal(4250.0, 200.0),
                                   "vehicle.reference_area_m2": rng.uniform(2.5, 3.5), "geometry.leg_count": 3 + i % 2})
                 for i in range(6)]
    spec = mdl._vehicle_spec(scenarios[0])
    mdl._strip_to_physics(spec)
    if not contact:
        mdl._drop_contact_geoms(spec)
    for i, sc in enumerate(scenarios[1:], start=1):
        child = mdl._vehicle_spec(sc)
        mdl._strip_to_physics(child)
        mdl._drop_appearance(child)
        if not contact:
            mdl._drop_contact_geoms(child)
        spec.worldbody.add_frame().attach_body(child.body("rocket"), mdl.vehicle_prefix(i), "")
    built = mdl.build_many(scenarios, visual=False, contact=contact)
    assert _model_arrays(built[0].model) == _model_arrays(spec.compile())
    for r, sc in zip(built, [] if contact else scenarios):
        whole = mdl.build(sc)  # the vehicle drawn and whole
        assert (r.bounding_radius_m, r.foot_depth_m) == (whole.bounding_radius_m, whole.foot_depth_m)


# -- every scenario field: flown identically in a batch, or refused -------------------------------

_WORDS = ("measurement", "Euler", "implicit", "vertical-speed", "power-law", "log", "vertical", "light",
          "moderate", "stuck", "hardover", "zero", "landing", "launch", "final", "fixed", "x")


def _candidates(value):
    if isinstance(value, bool):
        return [not value]
    if isinstance(value, int):
        return [value + 1, value - 1]
    if isinstance(value, float):
        return [value * 1.1, value + 0.1, value * 0.9, value + 0.01, value * 0.5, value * 2.0]
    if value is None:
        return [0.3]
    if isinstance(value, str):
        return [w for w in _WORDS if w != value]
    if value == ():  # a state-space matrix, transfer-function coefficients, a Python law's params:
        # alone they are refused (they belong to another controller.type); batches mixing laws are
        # flown by tests/test_controllers.py
        return [[[0.5]], {"gain": 0.5}]
    return []


@functools.lru_cache(maxsize=8)
def _walk_base(section: str):
    if section in ("engine", "touchdown", "geometry", "initial"):  # a short landing, still air
        return _landing(**{"simulation.duration_s": 3.0, "wind.enabled": False, "actuator.enabled": False,
                           "sensor.enabled": False})
    return _pitch_step(**{
        "simulation.duration_s": 1.2, "command.step_time_s": 0.2, "wind.enabled": True, "wind.speed_m_s": 5.0,
        "wind.gust_amplitude_m_s": 2.0, "wind.gust_start_s": 0.4, "wind.gust_duration_s": 0.5, "wind.turbulence": "light",
        "actuator.enabled": True, "actuator.rate_limit_deg_s": 50.0, "actuator.lag_time_constant_s": 0.02,
        "actuator.deadband_width_deg": 0.01, "actuator.hysteresis_width_deg": 0.01, "actuator.bias_deg": 0.05,
        "actuator.delay_s": 0.002, "actuator.position_limit_deg": 8.0, "actuator.failure_time_s": 0.7,
        "sensor.enabled": True, "sensor.noise_deg": 0.02, "sensor.bias_deg": 0.01, "sensor.drift_deg_sqrt_s": 0.01,
        "sensor.lag_s": 0.003, "sensor.delay_s": 0.002, "sensor.sample_period_s": 0.002,
        "sensor.quantisation_deg": 0.001, "sensor.rate_noise_deg_s": 0.1, "controller.output_limit_rad": 0.3})


FIELDS = [(section, f.name) for section, (_attr, klass) in _SECTIONS.items() for f in dataclasses.fields(klass)]


@functools.lru_cache(maxsize=8)
def _walk_base_alone(section: str):
    return _alone(_walk_base(section))


@pytest.mark.parametrize("section, name", FIELDS, ids=[f"{s}.{n}" for s, n in FIELDS])
def test_every_scenario_field_flies_identically_in_a_batch_or_is_refused(section, name):
    # the landing base for the fields a landing exercises, the pitch step with wind and devices on
    # for the others (so that every device and wind field acts)
    kind = section if section in ("engine", "touchdown", "geometry", "initial") else "pitch-step"
    base = _walk_base(kind)
    key = f"{section}.{name}"
    changed = None
    refusals = []
    for candidate in _candidates(base.value(key)):
        try:
            s = base.with_values({key: candidate})
            alone = _alone(s)
        except (ConfigError, mp.SimulationDiverged) as exc:
            refusals.append(str(exc))
            continue
        changed = s
        break
    if changed is None:  # every change refused: each with a message naming the field
        assert refusals and all(name in r for r in refusals), (key, refusals)
        return
    shared = section == "simulation" and name in SHARED_SIM
    if shared:
        with pytest.raises(ConfigError, match=name):
            Engine([base, changed])
        slots = [changed] * 8
    else:
        slots = [base, changed] * 4
    batch = Engine(slots).run()
    base_alone = None if shared else _walk_base_alone(kind)
    for i, tr in enumerate(batch):
        want = alone if slots[i] is changed else base_alone
        assert not _differences(tr, want), (key, i, _differences(tr, want))
    assert batch_key(changed) == batch_key(slots[0])
    assert math.isfinite(float(batch[1].theta_rad[-1]))


# -- what Python does between chunks -----------------------------------------------------------

@pytest.mark.parametrize("exc", [KeyboardInterrupt(), ValueError("an observer failed")], ids=["interrupt", "error"])
def test_an_exception_between_chunks_leaves_the_run_as_itself_with_the_samples_so_far(capsys, exc):
    # Whatever is raised where Python acts (an observer, a Python law, Ctrl-C) comes out of the run
    # as itself, with the samples recorded up to then (those of a flight that was not interrupted,
    # bit for bit), nothing printed, and MuJoCo's callbacks and warning handler put back.
    s = mp.Scenario().with_values({"simulation.duration_s": 1.5})
    whole = mp.fly(s)

    def observer(k, t_s):
        if k + 1 == 300:
            raise exc

    observer.every = 100
    with pytest.raises(type(exc)) as info:
        Flight(s, on_sample=observer).run()
    assert info.value is exc
    part = info.value.trace
    assert len(part) == 300 and not part.complete and type(exc).__name__ in part.stop_reason
    for name in NAMES:
        np.testing.assert_array_equal(getattr(part, name), getattr(whole, name)[:300], err_msg=name)
    np.testing.assert_array_equal(part.quat_wxyz, whole.quat_wxyz[:300])
    assert mujoco.get_mjcb_passive() is None and mujoco.get_mjcb_control() is None
    assert mujoco.get_mju_user_warning() is None
    assert "Exception ignored" not in capsys.readouterr().err


def test_a_ctrl_c_at_any_moment_of_a_flight_stops_it(capsys):
    # An interval timer raises KeyboardInterrupt at times spread over the flight (while MuJoCo steps
    # a compiled chunk, between chunks, while the run is set up or put away): every one must stop
    # the run, none be lost, and MuJoCo's callbacks must be put back every time.
    import signal

    s = mp.Scenario()  # 20 s: about 0.1 s of wall time here, longer than every delay below

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGALRM, interrupt)
    stopped, rng = [], np.random.default_rng(11)
    try:
        for delay in rng.uniform(0.0005, 0.05, 30):
            flight, got = Flight(s), None
            # The timer is set and cancelled inside the try: Python runs a signal's handler as the
            # call that was running returns, so a timer that falls due while setitimer returns (this
            # process descheduled for a millisecond beside busy loops) raises at that call. Outside
            # the try it escaped the test, and pytest took it for the user's Ctrl-C.
            try:
                try:
                    signal.setitimer(signal.ITIMER_REAL, float(delay))
                    flight.run()
                finally:
                    signal.setitimer(signal.ITIMER_REAL, 0.0)
            except KeyboardInterrupt as interrupt_seen:
                got = interrupt_seen
            trace = getattr(got, "trace", None)
            stopped.append(got is not None and (trace is None or not trace.complete))
            assert mujoco.get_mjcb_passive() is None and mujoco.get_mjcb_control() is None
    finally:
        signal.signal(signal.SIGALRM, previous)
    assert all(stopped), f"{stopped.count(False)} of {len(stopped)} interrupts were lost"
    assert "Exception ignored" not in capsys.readouterr().err


def test_batches_flown_in_threads_are_the_traces_flown_in_one():
    # fly_many with threads: batches at once, one thread each (MuJoCo's step and the compiled laws
    # run without the GIL); each vehicle's trace is the same bits, the callbacks come one at a time
    from mpbft_mj.engine import fly_many

    scenarios = _dispersed("pitch-step", 24)
    one = fly_many(scenarios, batch_size=6)
    seen: list[int] = []
    told = [0]
    two = fly_many(scenarios, batch_size=6, threads=3, on_done=lambda j, tr: seen.append(j),
                   progress=lambda n: told.__setitem__(0, told[0] + n))
    for a, b in zip(one, two):
        assert not _differences(a, b)
    assert sorted(seen) == list(range(24))
    assert told[0] == sum(s.sim.n_samples for s in scenarios)
