"""``mpbft bench``: the speed of the compiled flight laws, of the flight test a user waits for,
and of campaigns, each against a plain loop of MuJoCo's own on the same model, in one run.

Every figure is measured in the same process (or, for the fresh-process figures, in subprocesses
started from it), the compared runs alternated and the best of ``repeats`` kept: compare ratios,
not absolute numbers, across machines (these are shared and noisy). Each figure says what it
covers: "in-process" figures start after the imports and the model build; "fresh process" ones
are the whole command a user types.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from .engine import Flight
from .config import Scenario
from .physics import abi
from .physics.batch import Batch

#: the windy landing the issue times: servo, noisy sensor and light Dryden turbulence, 40 s
WINDY_LANDING = {"wind.enabled": True, "wind.speed_m_s": 6.0, "wind.turbulence": "light", "actuator.enabled": True,
                 "actuator.lag_time_constant_s": 0.03, "sensor.enabled": True,
                 "sensor.noise_deg": 0.02, "simulation.duration_s": 40.0}
#: wind, turbulence, servo and sensor on a pitch step
DEVICES_AND_WIND = {"wind.enabled": True, "wind.speed_m_s": 8.0, "wind.turbulence": "light", "actuator.enabled": True,
                    "actuator.lag_time_constant_s": 0.02, "sensor.enabled": True, "sensor.noise_deg": 0.02}


def _plain_loop_s(scenario: Scenario, steps: int, *, timer: bool = True) -> float:
    """Wall time of ``steps`` bare ``mj_step`` calls from Python on the model the flight flies
    (:class:`~mpbft_mj.physics.batch.Batch`'s, its initial state, no callbacks). ``timer``: with
    the bindings' stage profiler (``mjcb_time``) on, as a user's own loop has it; off, as the
    flight runs."""
    batch = Batch([scenario])
    m, d = batch.model, batch.data
    batch.reset()
    abi.detach(d)
    held = abi.timer()
    if not timer:
        abi.timer(0)
    try:
        step = mujoco.mj_step
        t0 = time.perf_counter()
        for _ in range(steps):
            step(m, d)
        return time.perf_counter() - t0
    finally:
        abi.timer(held)


def bench_flight(scenario: Scenario, *, repeats: int = 3) -> dict[str, Any]:
    """The flight (in-process, after the model build; the trace's ``wall_time_s``) against the
    plain Python ``mj_step`` loop on the same model, alternated, best of ``repeats`` each."""
    steps = (scenario.sim.n_samples - 1) * scenario.sim.substeps
    Flight(scenario).run()  # loaded once
    flight = plain = plain_off = float("inf")
    for _ in range(repeats):
        flight = min(flight, Flight(scenario).run().wall_time_s)
        plain = min(plain, _plain_loop_s(scenario, steps))
        plain_off = min(plain_off, _plain_loop_s(scenario, steps, timer=False))
    return {"integrator": scenario.sim.integrator, "physics_hz": 1.0 / scenario.sim.physics_dt_s,
            "control_hz": 1.0 / scenario.sim.control_period_s, "simulated_s": scenario.sim.duration_s, "steps": steps,
            "flight_wall_s": flight, "plain_loop_wall_s": plain, "plain_loop_timer_off_wall_s": plain_off,
            "flight_to_plain_ratio": plain / flight, "flight_to_plain_timer_off_ratio": plain_off / flight}


def bench_flight_test(scenario: Scenario, *, repeats: int = 2, short_s: float = 2.0) -> dict[str, Any]:
    """What a user waits for after the imports: ``mpbft flight-test``'s whole pipeline in-process
    (flight, scoring, the linear reference, recording, CSV, report, plots) for the scenario's
    duration and for ``short_s``, alternated; the difference is the marginal cost of the extra
    simulated seconds, as a rate beside the plain ``mj_step`` loop's on the same model."""
    from .runner import run_flight_test
    from .sinks import rerun_sink  # noqa: F401 - after the imports: each recording encoded in this process

    def timed(sc: Scenario) -> float:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            outcome = run_flight_test(sc, Path(tmp))
            wall = time.perf_counter() - t0
        if outcome.error is not None:
            raise outcome.error
        return wall

    short = scenario.replace(sim=dataclasses.replace(scenario.sim, duration_s=short_s))
    timed(short)  # the linear reference kept, the figures' fonts loaded
    t_long = t_short = float("inf")
    for _ in range(repeats):
        t_long, t_short = min(t_long, timed(scenario)), min(t_short, timed(short))
    steps = round((scenario.sim.duration_s - short_s) / scenario.sim.physics_dt_s)
    plain_s = min(_plain_loop_s(scenario, steps) for _ in range(repeats))
    marginal_s = max(t_long - t_short, 1e-9)
    return {"long_s": scenario.sim.duration_s, "short_s": short_s, "flight_test_long_wall_s": t_long,
            "flight_test_short_wall_s": t_short, "marginal_steps_per_s": steps / marginal_s,
            "plain_steps_per_s": steps / plain_s, "marginal_to_plain_ratio": plain_s / marginal_s}


def bench_fresh_process(scenario_name: str = "pitch-step", *, repeats: int = 3) -> dict[str, Any]:
    """The whole ``mpbft flight-test`` as a user runs it, a fresh process each time, against a fresh
    interpreter that imports mujoco, loads the same scene and steps it 20 000 times; alternated,
    best of ``repeats``. The compiled laws' cache and the linear reference's are warm (a first run
    after an install compiles for about 15 s and says so)."""
    from .assets import asset_path

    scene = asset_path("scene.xml")
    plain = [sys.executable, "-c", "import mujoco\nm = mujoco.MjModel.from_xml_path(%r)\nd = mujoco.MjData(m)\n"
             "for _ in range(20000): mujoco.mj_step(m, d)" % str(scene)]

    def run(cmd: list[str]) -> float:
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        return time.perf_counter() - t0

    with tempfile.TemporaryDirectory() as tmp:
        flight = [sys.executable, "-m", "mpbft_mj.cli", "flight-test", "--scenario", scenario_name, "--overwrite",
                  "--out", str(Path(tmp) / "out")]
        run(flight)  # warm: the compiled laws and the linear reference kept
        t_flight = t_plain = float("inf")
        for _ in range(repeats):
            t_flight, t_plain = min(t_flight, run(flight)), min(t_plain, run(plain))
    return {"flight_test_fresh_process_s": t_flight, "plain_fresh_process_s": t_plain,
            "flight_test_to_plain_ratio": t_flight / t_plain}


def bench_sil(scenario: Scenario) -> dict[str, Any]:
    """Software in the loop, lockstep on loopback: a flight of ``scenario`` with the Python
    reference client (and the C one, when ``cc`` can build it) beside the same flight in-process;
    round trips per second and the flight-time ratio."""
    import shutil
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent / "scripts" / "sil"
    if not (root / "pid_client.py").exists():
        return {"skipped": "scripts/sil/ is not beside the package (an installed copy): nothing to time"}
    clients = {"python": [sys.executable, str(root / "pid_client.py")]}
    tmp = tempfile.mkdtemp()
    cc = shutil.which("cc")
    if cc is not None:
        exe = Path(tmp) / "pid_client"
        done = subprocess.run([cc, "-O2", "-ffp-contract=off", "-o", str(exe), str(root / "pid_client.c"), "-lm"],
                              capture_output=True)
        if done.returncode == 0:
            clients["c"] = [str(exe)]
    t_in = Flight(scenario).run().wall_time_s
    out: dict[str, Any] = {"in_process_flight_s": t_in, "clients": {}}
    sil_scenario = scenario.with_values({"controller.type": "external", "controller.sil_address": "127.0.0.1:0"})
    for name, cmd in clients.items():
        flight = Flight(sil_scenario)
        port = flight.laws.external.link.address[1]
        proc = subprocess.Popen([*cmd, f"127.0.0.1:{port}"])
        try:
            tr = flight.run()
        finally:
            proc.wait(timeout=60)
        link = tr.events["sil_link"]
        out["clients"][name] = {"flight_s": tr.wall_time_s, "round_trips_per_s": link["frames"] / tr.wall_time_s,
                                "round_trip_mean_s": link["round_trip_mean_s"], "to_in_process_ratio": tr.wall_time_s / t_in}
    shutil.rmtree(tmp, ignore_errors=True)
    return out


def bench_six_dof(scenario: Scenario, *, repeats: int = 3) -> dict[str, Any]:
    """One flight of ``scenario`` as the planar vehicle and as the 6-DOF vehicle with each gimbal
    model, in one run (the best of ``repeats`` each, the three flown in turn so that a machine
    whose speed drifts slows all three alike): wall times and their ratios to the planar."""
    planar = scenario.replace(sim=dataclasses.replace(scenario.sim, dof=2, gimbal="ideal-torque"))
    out: dict[str, Any] = {"simulated_s": scenario.sim.duration_s}
    kinds = (("planar_s", planar), ("ideal_torque_s", planar.with_values({"simulation.dof": 6})),
             ("thrust_force_s", planar.with_values({"simulation.dof": 6, "simulation.gimbal": "thrust-force"})))
    for _ in range(repeats):
        for key, s in kinds:
            wall = Flight(s).run().wall_time_s
            out[key] = min(out.get(key, wall), wall)
    for key in ("ideal_torque_s", "thrust_force_s"):
        out[key.replace("_s", "_to_planar")] = out[key] / out["planar_s"]
    return out


def _format_six_dof(r: dict[str, Any] | None) -> str:
    if not r:
        return ""
    return (f"6-DOF vehicle, one {r['simulated_s']:g} s flight: planar {r['planar_s']:.3f} s; ideal torque "
            f"{r['ideal_torque_s']:.3f} s = {r['ideal_torque_to_planar']:.2f}x; thrust-force gimbal "
            f"{r['thrust_force_s']:.3f} s = {r['thrust_force_to_planar']:.2f}x the planar\n")


def _format_sil(r: dict[str, Any] | None) -> str:
    if not r:
        return ""
    if "skipped" in r:
        return f"software in the loop: {r['skipped']}\n"
    parts = [f"{name} client {c['flight_s']:.2f} s = {c['to_in_process_ratio']:.1f}x in-process "
             f"({c['round_trips_per_s']:,.0f} round trips/s, mean round trip {c['round_trip_mean_s'] * 1e6:.0f} us)"
             for name, c in r["clients"].items()]
    return (f"software in the loop, lockstep on loopback, one flight: in-process {r['in_process_flight_s']:.2f} s; "
            + "; ".join(parts) + "\n")


def bench_recording(scenario: Scenario, *, repeats: int = 3) -> dict[str, Any]:
    """Cost of writing a flight's Rerun recording (to a temporary .rrd) against that flight's own
    simulation time, both measured here."""
    import tempfile
    from pathlib import Path

    from .evaluation.results import software_versions
    from .sinks.rerun_sink import FlightRecording

    flight = Flight(scenario)
    trace, drawing = flight.run(), flight.drawing
    best = float("inf")
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeats):
            t0 = time.perf_counter()
            rec = FlightRecording(Path(tmp) / f"run{i}.rrd", drawing)
            rec.finish(trace, metrics_json={}, metrics_markdown="", cross_check_png=None, software=software_versions())
            best = min(best, time.perf_counter() - t0)
        size = (Path(tmp) / "run0.rrd").stat().st_size
    return {"recording_write_s": best, "flight_wall_s": trace.wall_time_s,
            "recording_to_flight_ratio": best / trace.wall_time_s, "rrd_bytes": size}


def bench_flightgear(scenario: Scenario, *, timing_s: float = 10.5) -> dict[str, Any]:
    """The FlightGear stream: (1) cost of building and sending the packets of a flight, unpaced, to
    a port nobody listens on, against that flight's simulation time; (2) paced loopback timing."""
    import socket

    from .sinks.flightgear import FlightGearStream, loopback_timing, stream_live

    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()  # nobody listens there now
    flight = Flight(scenario)
    stream = FlightGearStream(f"127.0.0.1:{port}", scenario, realtime_factor=None)
    flight.observers = [stream_live(stream, flight)]
    trace = flight.run()
    stream.close()
    out: dict[str, Any] = {
        "packets": stream.stats.packets_sent,
        "build_and_send_s": stream.stats.build_and_send_s,
        "flight_wall_s": trace.wall_time_s,
        "send_to_flight_ratio": stream.stats.build_and_send_s / trace.wall_time_s,
    }
    if timing_s > 0:
        out["loopback"] = loopback_timing(scenario, seconds=timing_s)
        out["loopback_under_load"] = _under_load(lambda: loopback_timing(scenario, seconds=timing_s))
    return out


def _under_load(measure: Any) -> Any:
    """``measure()`` while one busy loop per core runs beside it (as on a shared CI machine)."""
    import os
    import subprocess
    import sys

    loops = [subprocess.Popen([sys.executable, "-c", "while 1: pass"]) for _ in range(os.cpu_count() or 1)]
    try:
        result = measure()
    finally:
        for p in loops:
            p.kill()
            p.wait()
    if isinstance(result, dict):
        result["busy_loops"] = len(loops)
    return result


def bench_python_law(*, repeats: int = 3) -> dict[str, Any]:
    """A user's Python controller class (``scripts/controllers/scheduled_pid.toml``, 10 s) against
    the built-in PID's flight: what stopping MuJoCo at every control period for Python costs."""
    from .assets import scenario_path

    root = Path(__file__).resolve().parent.parent / "scripts" / "controllers"
    if not (root / "scheduled_pid.toml").exists():
        return {"skipped": "scripts/controllers/ is not beside the package (an installed copy)"}
    from . import load_scenario

    python = load_scenario(root / "scheduled_pid.toml")
    builtin = Scenario.from_toml(scenario_path("pitch-step")).with_values(
        {"simulation.duration_s": python.sim.duration_s})
    Flight(python).run()
    t_py = t_pid = float("inf")
    for _ in range(repeats):
        t_py, t_pid = min(t_py, Flight(python).run().wall_time_s), min(t_pid, Flight(builtin).run().wall_time_s)
    periods = python.sim.n_samples - 1
    return {"python_flight_s": t_py, "builtin_flight_s": t_pid, "python_per_period_us": t_py / periods * 1e6,
            "builtin_per_period_us": t_pid / periods * 1e6, "python_to_builtin_ratio": t_py / t_pid}


def bench_batch_sizes(*, sizes: tuple[int, ...] = (1, 4, 16, 64, 200), seconds: float = 6.0) -> dict[str, Any]:
    """Per-vehicle wall time of dispersed windy pitch steps with servo and sensor (``seconds`` of
    flight each) in batches of each size, against the same vehicles flown alone."""
    base = Scenario().with_values({**DEVICES_AND_WIND, "simulation.duration_s": seconds})
    vehicles = [base.with_values({"wind.seed": i, "sensor.seed": i, "controller.kp": 10.0 + 0.05 * i})
                for i in range(max(sizes))]
    from .engine import Engine

    Engine(vehicles[:2]).run()
    alone = min(sum(Engine([v]).run()[0].wall_time_s for v in vehicles[:8]) / 8 for _ in range(2))
    out = {"alone_per_vehicle_s": alone, "sizes": {}}
    for n in sizes:
        wall = min(max(t.wall_time_s for t in Engine(vehicles[:n]).run()) for _ in range(2))
        out["sizes"][n] = {"per_vehicle_s": wall / n, "to_alone_ratio": (wall / n) / alone}
    return out


def bench_landing_campaign(*, runs: int = 1000, workers: int = 2, threads: int = 1) -> dict[str, Any]:
    """``runs`` dispersed windy landings with servo and sensor (``landing-monte-carlo.toml`` with
    wind, light turbulence, servo and sensor) on ``workers`` processes, against two ceilings on the
    same cores: the plain Python ``mj_step`` loop's rate on one such landing's model, and MuJoCo's
    own multi-threaded ``rollout`` of the campaign's batch model without callbacks."""
    from mujoco import rollout

    from .assets import scenario_path
    from .campaigns import montecarlo as mc
    from .engine import fly

    camp = mc.load_campaign(scenario_path("landing-monte-carlo"), runs=runs, seed=0, workers=workers)
    changes = {k: v for k, v in WINDY_LANDING.items() if k != "simulation.duration_s"}
    camp = dataclasses.replace(camp, base=camp.base.with_values(changes))
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        mc.run_campaign(camp, Path(tmp), workers=workers, progress=False, threads=threads)
        campaign_s = time.perf_counter() - t0
    steps = (len(fly(camp.base).t_s) - 1) * camp.base.sim.substeps  # a landing ends at its own sample
    total = runs * steps
    plain_rate = min(steps / _plain_loop_s(camp.base, steps) for _ in range(1)) if steps else 1.0
    ceiling_s = total / (workers * plain_rate)
    batch = Batch([camp.base] * camp.batch_size)
    m = batch.model
    datas = [mujoco.MjData(m) for _ in range(workers)]
    kind = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
    batch.reset()
    abi.detach(batch.data)
    state = np.zeros(mujoco.mj_stateSize(m, kind))
    mujoco.mj_getState(m, batch.data, state, kind)
    n_roll = 2000
    t0 = time.perf_counter()
    rollout.rollout([m] * workers, datas, np.tile(state, (workers, 1)), np.zeros((workers, 1, m.nu)), nstep=n_roll)
    rollout_rate = workers * camp.batch_size * n_roll / (time.perf_counter() - t0)
    return {"runs": runs, "workers": workers, "threads": threads, "batch_size": camp.batch_size, "steps_per_flight": steps,
            "campaign_wall_s": campaign_s, "campaign_vehicle_steps_per_s": total / campaign_s,
            "plain_loop_ceiling_s": ceiling_s, "campaign_to_ceiling_ratio": campaign_s / ceiling_s,
            "rollout_vehicle_steps_per_s": rollout_rate,
            "campaign_to_rollout_rate_ratio": (total / campaign_s) / rollout_rate}


def run_bench(scenario: Scenario, *, repeats: int = 3, flightgear_timing_s: float = 10.5,
              campaign_runs: int = 1000, say: Any = None) -> dict[str, Any]:
    """Every figure of the compiled engine's targets (see :data:`TARGETS`), for ``scenario`` and
    the cases named in each function. ``say(text)``: told of each stage as it starts."""
    say = say or (lambda _text: None)
    results: dict[str, Any] = {}
    say(f"bench: flights ({repeats} repeats each, alternated with the plain loop)")
    windy = scenario.with_values(DEVICES_AND_WIND)
    results["flights"] = {"nominal": bench_flight(scenario, repeats=repeats),
                          "devices and wind": bench_flight(windy, repeats=repeats)}
    say("bench: the flight-test pipeline, in-process (20 s and 2 s; a windy 40 s landing and 2 s)")
    from .assets import scenario_path

    landing = Scenario.from_toml(scenario_path("landing")).with_values(WINDY_LANDING)
    # each figure is the difference of two walls of about a second: best of `repeats` pairs, alternated
    results["flight_test"] = bench_flight_test(scenario, repeats=repeats)
    results["landing_flight_test"] = bench_flight_test(landing, repeats=repeats)
    say("bench: the whole flight test as a fresh process")
    results["fresh_process"] = bench_fresh_process(repeats=repeats)
    say("bench: the 6-DOF vehicle")
    results["six_dof"] = bench_six_dof(scenario, repeats=repeats) if not _six_dof_unsupported(scenario) else None
    say("bench: a Python controller class")
    results["python_law"] = bench_python_law(repeats=repeats)
    say("bench: batch sizes")
    results["batch_sizes"] = bench_batch_sizes()
    say("bench: software in the loop (both reference clients)")
    results["sil"] = bench_sil(scenario)
    say("bench: the Rerun recording")
    results["recording"] = bench_recording(scenario, repeats=repeats)
    say("bench: the FlightGear stream")
    results["flightgear"] = bench_flightgear(scenario, timing_s=flightgear_timing_s)
    if campaign_runs > 0:
        say(f"bench: a campaign of {campaign_runs} dispersed windy landings with servo and sensor on 2 workers "
            "(several minutes)")
        results["campaign"] = bench_landing_campaign(runs=campaign_runs)
    results["targets"] = dict(TARGETS)
    return results


#: the issue's targets (ratios; see format_bench for what each covers)
TARGETS = {
    "flight_to_plain_min": 0.90, "devices_and_wind_flight_to_plain_min": 0.75,
    "flight_test_marginal_to_plain_min": 0.70, "landing_flight_test_marginal_to_plain_min": 0.50,
    "fresh_process_to_plain_max": 2.5, "six_dof_to_planar_max": 1.3, "campaign_to_ceiling_max": 3.0,
    "campaign_to_rollout_rate_min": 0.80, "batch_per_vehicle_to_alone_max": 1.0,
}


def _six_dof_unsupported(scenario: Scenario) -> list[str]:
    from .physics.vehicles import unsupported

    return unsupported(scenario)


def _verdict(ok: bool) -> str:
    return "meets" if ok else "MISSES"


def format_bench(results: dict[str, Any]) -> str:
    """The bench as lines a person reads: each figure, what it covers, and the target."""
    t, lines = results["targets"], []
    for name, f in results["flights"].items():
        key = "flight_to_plain_min" if name == "nominal" else "devices_and_wind_flight_to_plain_min"
        lines.append(f"flight, {name} ({f['simulated_s']:g} s, {f['integrator']} {f['physics_hz']:g} Hz, in-process after "
                     f"the model build): {f['flight_wall_s'] * 1e3:.0f} ms; plain Python mj_step loop "
                     f"{f['plain_loop_wall_s'] * 1e3:.0f} ms -> {f['flight_to_plain_ratio']:.0%} of its rate "
                     f"({_verdict(f['flight_to_plain_ratio'] >= t[key])} >= {t[key]:.0%}); against the plain loop with "
                     f"MuJoCo's stage profiler off as the flight has it: {f['flight_to_plain_timer_off_ratio']:.0%}")
    for key, label, target in (("flight_test", "nominal flight-test", "flight_test_marginal_to_plain_min"),
                               ("landing_flight_test", "windy landing flight-test", "landing_flight_test_marginal_to_plain_min")):
        f = results.get(key)
        if f:
            lines.append(f"{label}, in-process pipeline (flight, scoring, linear reference, recording, CSV, plots): "
                         f"{f['flight_test_long_wall_s']:.2f} s for {f['long_s']:g} s simulated, {f['flight_test_short_wall_s']:.2f} s "
                         f"for {f['short_s']:g} s -> marginal {f['marginal_to_plain_ratio']:.0%} of the plain loop's rate "
                         f"({_verdict(f['marginal_to_plain_ratio'] >= t[target])} >= {t[target]:.0%})")
    f = results.get("fresh_process")
    if f:
        lines.append(f"the whole `mpbft flight-test`, a fresh process (warm caches): {f['flight_test_fresh_process_s']:.2f} s; "
                     f"a fresh interpreter importing mujoco and stepping the scene 20 000 times: "
                     f"{f['plain_fresh_process_s']:.2f} s -> {f['flight_test_to_plain_ratio']:.1f}x "
                     f"({_verdict(f['flight_test_to_plain_ratio'] <= t['fresh_process_to_plain_max'])} <= "
                     f"{t['fresh_process_to_plain_max']:g}x)")
    r = results.get("six_dof")
    if r:
        lines.append(f"6-DOF, one {r['simulated_s']:g} s flight: planar {r['planar_s'] * 1e3:.0f} ms; ideal torque "
                     f"{r['ideal_torque_to_planar']:.2f}x; thrust-force gimbal {r['thrust_force_to_planar']:.2f}x the planar "
                     f"({_verdict(r['ideal_torque_to_planar'] <= t['six_dof_to_planar_max'])} <= {t['six_dof_to_planar_max']:g}x)")
    r = results.get("python_law")
    if r and "skipped" not in r:
        lines.append(f"a Python controller class: {r['python_per_period_us']:.1f} us a control period against the built-in "
                     f"PID's {r['builtin_per_period_us']:.2f} us ({r['python_to_builtin_ratio']:.1f}x: MuJoCo stops for "
                     "Python every period)")
    r = results.get("batch_sizes")
    if r:
        worst = max(v["to_alone_ratio"] for v in r["sizes"].values())
        lines.append("batches, per vehicle against alone: " + ", ".join(
            f"{n}: {v['to_alone_ratio']:.2f}x" for n, v in r["sizes"].items())
            + f" ({_verdict(worst <= t['batch_per_vehicle_to_alone_max'] * 1.05)}: no batch slower than alone, 5 % noise)")
    rec = results.get("recording")
    if rec:
        lines.append(f"Rerun recording: {rec['recording_write_s'] * 1e3:.0f} ms to write ({rec['rrd_bytes'] / 1e6:.1f} MB)")
    lines.append(_format_sil(results.get("sil")).rstrip())
    lines.append(_format_fg(results["flightgear"]).rstrip())
    c = results.get("campaign")
    if c:
        lines.append(f"campaign: {c['runs']} dispersed windy landings with servo and sensor on {c['workers']} workers in "
                     f"{c['campaign_wall_s']:.1f} s; the plain loop's ceiling on {c['workers']} cores {c['plain_loop_ceiling_s']:.1f} s "
                     f"-> {c['campaign_to_ceiling_ratio']:.2f}x ({_verdict(c['campaign_to_ceiling_ratio'] <= t['campaign_to_ceiling_max'])} "
                     f"<= {t['campaign_to_ceiling_max']:g}x); aggregate {c['campaign_vehicle_steps_per_s']:,.0f} vehicle-steps/s "
                     f"= {c['campaign_to_rollout_rate_ratio']:.0%} of MuJoCo's rollout of the batch model without callbacks "
                     f"({_verdict(c['campaign_to_rollout_rate_ratio'] >= t['campaign_to_rollout_rate_min'])} >= "
                     f"{t['campaign_to_rollout_rate_min']:.0%})")
    return "\n".join(line for line in lines if line)


def _format_fg(fgr: dict[str, Any]) -> str:
    text = (f"FlightGear packets, unpaced, no listener: {fgr['packets']} packets in {fgr['build_and_send_s'] * 1e3:.1f} ms "
            f"= {fgr['send_to_flight_ratio']:.1%} of that flight's {fgr['flight_wall_s']:.3f} s simulation\n")
    for key, label in (("loopback", "alone"), ("loopback_under_load", "beside busy loops")):
        lb = fgr.get(key)
        if lb and "rate_hz" in lb:
            text += (f"FlightGear stream, paced, loopback receiver, {label}: {lb['received']}/{lb['sent']} packets over "
                     f"{lb['seconds']:.2f} s, {lb['rate_hz']:.3f} Hz, interval jitter (std) "
                     f"{lb['interval_jitter_std_ms']:.3f} ms, max interval {lb['interval_max_ms']:.2f} ms, drift at the end "
                     f"{lb['final_drift_ms']:+.3f} ms; pacer priority {lb['priority']}\n")
    return text
