"""``mpbft bench``: speed of the flight test against a plain ``mj_step`` loop, in one run.

Every figure is measured in the same process, back to back, best of ``repeats``; compare ratios,
not absolute numbers, across machines (these are shared and noisy).
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import mujoco
import numpy as np

from .model import RocketModel, build
from .params import Scenario
from .engine import Flight


def _plain_loop_s(rocket: RocketModel, scenario: Scenario, steps: int, repeats: int) -> float:
    """Best wall time of ``steps`` bare ``mj_step`` calls on the same compiled model (no callbacks,
    same initial state and contact setting as the flight)."""
    m = rocket.model
    d = mujoco.MjData(m)
    flags0 = m.opt.disableflags
    m.opt.disableflags = flags0 | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    best = float("inf")
    try:
        for _ in range(repeats):
            mujoco.mj_resetData(m, d)
            d.qpos[rocket.altitude_qpos] = scenario.initial.altitude_m
            d.qvel[rocket.altitude_dof] = scenario.initial.vertical_speed_m_s
            d.ctrl[rocket.thrust_actuator] = scenario.vehicle.thrust_n
            step = mujoco.mj_step
            t0 = time.perf_counter()
            for _ in range(steps):
                step(m, d)
            best = min(best, time.perf_counter() - t0)
    finally:
        m.opt.disableflags = flags0
    return best


def bench_flight(scenario: Scenario, *, repeats: int = 3) -> dict[str, Any]:
    """Flight-test and plain-loop rates for ``scenario`` (its integrator and rates)."""
    t0 = time.perf_counter()
    rocket = build(scenario)
    build_s = time.perf_counter() - t0
    steps = (scenario.sim.n_samples - 1) * scenario.sim.substeps
    flight_s = float("inf")
    for _ in range(repeats):
        trace = Flight(scenario).run()
        flight_s = min(flight_s, trace.wall_time_s)
    plain_s = _plain_loop_s(rocket, scenario, steps, repeats)
    return {
        "integrator": scenario.sim.integrator,
        "physics_hz": 1.0 / scenario.sim.physics_dt_s,
        "control_hz": 1.0 / scenario.sim.control_period_s,
        "simulated_s": scenario.sim.duration_s,
        "steps": steps,
        "model_build_s": build_s,
        "flight_wall_s": flight_s,
        "flight_steps_per_s": steps / flight_s,
        "plain_loop_wall_s": plain_s,
        "plain_steps_per_s": steps / plain_s,
        "flight_to_plain_ratio": plain_s / flight_s,
    }


def bench_flight_test(scenario: Scenario, *, repeats: int = 2, short_s: float = 2.0) -> dict[str, Any]:
    """What a user waits for: ``mpbft flight-test``'s whole pipeline (flight, scoring, linear
    responses, recording, CSV, report, plots) for the scenario's duration and for ``short_s``; the
    difference is the marginal cost of the extra simulated seconds, as a rate beside the plain
    ``mj_step`` loop's on the same model."""
    import tempfile
    from pathlib import Path

    from .runner import run_flight_test

    def timed(sc: Scenario) -> float:
        best = float("inf")
        for _ in range(repeats):
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.perf_counter()
                outcome = run_flight_test(sc, Path(tmp))
                best = min(best, time.perf_counter() - t0)
            if outcome.error is not None:
                raise outcome.error
        return best

    long_s = scenario.sim.duration_s
    short = scenario.replace(sim=dataclasses.replace(scenario.sim, duration_s=short_s))
    t_long, t_short = timed(scenario), timed(short)
    steps = round((long_s - short_s) / scenario.sim.physics_dt_s)
    rocket = build(scenario)
    plain_s = _plain_loop_s(rocket, scenario, steps, 3)
    marginal_s = max(t_long - t_short, 1e-9)
    return {"long_s": long_s, "short_s": short_s, "flight_test_long_wall_s": t_long, "flight_test_short_wall_s": t_short,
            "marginal_steps_per_s": steps / marginal_s, "plain_steps_per_s": steps / plain_s,
            "marginal_to_plain_ratio": plain_s / marginal_s}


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

    from .flighttest import software_versions
    from .telemetry.rerun_sink import FlightRecording

    rocket = build(scenario)
    trace = Flight(scenario).run()
    best = float("inf")
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeats):
            t0 = time.perf_counter()
            rec = FlightRecording(Path(tmp) / f"run{i}.rrd", rocket)
            rec.finish(trace, metrics_json={}, metrics_markdown="", cross_check_png=None, software=software_versions())
            best = min(best, time.perf_counter() - t0)
        size = (Path(tmp) / "run0.rrd").stat().st_size
    return {"recording_write_s": best, "flight_wall_s": trace.wall_time_s,
            "recording_to_flight_ratio": best / trace.wall_time_s, "rrd_bytes": size}


def bench_flightgear(scenario: Scenario, *, timing_s: float = 10.5) -> dict[str, Any]:
    """The FlightGear stream: (1) cost of building and sending the packets of a flight, unpaced, to
    a port nobody listens on, against that flight's simulation time; (2) paced loopback timing."""
    import socket

    from .telemetry.flightgear import FlightGearStream, loopback_timing, stream_live

    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()  # nobody listens there now
    rocket = build(scenario)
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


#: the campaigns ``mpbft bench`` times: the default (ideal pitch steps), the same with wind,
#: turbulence, actuator and sensor on, and the dispersed landings
CAMPAIGNS = {
    "ideal pitch steps": (None, {}),
    "pitch steps, wind + devices": (None, {
        "wind.enabled": True, "wind.speed_m_s": 8.0, "wind.turbulence": "light", "actuator.enabled": True,
        "actuator.rate_limit_deg_s": 60.0, "actuator.lag_time_constant_s": 0.02, "sensor.enabled": True,
        "sensor.noise_deg": 0.02, "sensor.sample_period_s": 0.002}),
    "landings": ("landing-monte-carlo", {}),
    "6-DOF landings": ("landing-monte-carlo", {"simulation.dof": 6}),
}


def bench_campaign(*, runs: int = 500, workers: int = 2, batch_size: int | None = None, kind: str = "ideal pitch steps") -> dict[str, Any]:
    """A Monte Carlo campaign of ``kind`` (:data:`CAMPAIGNS`), its aggregate simulated vehicle
    steps per second, beside MuJoCo's own multi-threaded open-loop ``rollout`` of the single-vehicle
    model and of the engine's batch model with the same number of threads (the ceiling: no
    controller, no passive forces)."""
    import tempfile
    from pathlib import Path

    from mujoco import rollout

    from .assets import scenario_path
    from .campaigns import montecarlo as mc

    name, changes = CAMPAIGNS[kind]
    camp = mc.load_campaign(None if name is None else scenario_path(name), runs=runs, seed=0, batch_size=batch_size,
                            workers=workers)
    if changes:
        camp = dataclasses.replace(camp, base=camp.base.with_values(changes))
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        mc.run_campaign(camp, Path(tmp), workers=workers, progress=False)
        campaign_s = time.perf_counter() - t0
    # the steps a flight takes: a landing ends at its own sample (the base landing's count is used)
    if camp.base.mode == "landing":
        from .engine import fly

        steps_per_flight = (len(fly(camp.base).t_s) - 1) * camp.base.sim.substeps
    else:
        steps_per_flight = (camp.base.sim.n_samples - 1) * camp.base.sim.substeps
    total = runs * steps_per_flight
    result = {
        "kind": kind, "runs": runs, "workers": workers, "batch_size": camp.batch_size,
        "steps_per_flight": steps_per_flight, "campaign_wall_s": campaign_s,
        "campaign_steps_per_s": total / campaign_s,
        "projected_1000_flights_s": 1000 * steps_per_flight / (total / campaign_s),
    }
    if camp.base.sim.dof == 6:  # the rollout ceilings below are the planar model's
        return result
    rocket = build(camp.base)
    m = rocket.model
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    datas = [mujoco.MjData(m) for _ in range(workers)]
    nbatch = max(2 * workers, 8)
    d0 = datas[0]
    d0.qpos[rocket.altitude_qpos] = camp.base.initial.altitude_m
    spec = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
    state0 = np.zeros(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d0, state0, spec)
    ctrl = np.zeros((nbatch, 1, m.nu))
    ctrl[:, :, rocket.thrust_actuator] = camp.base.vehicle.thrust_n
    t0 = time.perf_counter()
    n_roll = min(steps_per_flight, 20000)
    rollout.rollout([m] * nbatch, datas, np.tile(state0, (nbatch, 1)), ctrl, nstep=n_roll)
    rollout_s = time.perf_counter() - t0
    # The same open-loop rollout of the engine's batch model (batch_size vehicles per MjData, as
    # the engine flies them: contact off while clear of the ground), one per thread.
    from .model import build_many

    bm = build_many([camp.base] * camp.batch_size, visual=False)[0].model
    bm.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    bdatas = [mujoco.MjData(bm) for _ in range(workers)]
    bstate = np.zeros(mujoco.mj_stateSize(bm, spec))
    mujoco.mj_getState(bm, bdatas[0], bstate, spec)
    bctrl = np.zeros((workers, 1, bm.nu))
    t0 = time.perf_counter()
    rollout.rollout([bm] * workers, bdatas, np.tile(bstate, (workers, 1)), bctrl, nstep=n_roll // 4)
    batch_rollout_s = time.perf_counter() - t0
    return {**result, "rollout_threads": workers, "rollout_steps_per_s": nbatch * n_roll / rollout_s,
            "batch_rollout_vehicle_steps_per_s": workers * camp.batch_size * (n_roll // 4) / batch_rollout_s}


def run_bench(scenario: Scenario, *, repeats: int = 3, flightgear_timing_s: float = 10.5,
              campaign_runs: int = 1000, say: Any = None) -> dict[str, Any]:
    """The flight-test benchmark for the scenario's integrator, and for Euler beside it.
    ``say(text)``: told of each stage as it starts (progress for a terminal)."""
    say = say or (lambda _text: None)
    t0 = time.perf_counter()
    import mpbft_mj.flighttest  # noqa: F401  (start-up: the imports a flight test needs)

    startup_s = time.perf_counter() - t0
    say(f"bench: flights ({repeats} repeats each)")
    results = {"startup_import_s": startup_s, "cases": [bench_flight(scenario, repeats=repeats)]}
    if scenario.sim.integrator != "Euler":
        euler = scenario.replace(sim=dataclasses.replace(scenario.sim, integrator="Euler"))
        results["cases"].append(bench_flight(euler, repeats=repeats))
    say("bench: the flight-test pipeline")
    results["flight_test"] = bench_flight_test(scenario)
    say("bench: software in the loop (both reference clients)")
    results["sil"] = bench_sil(scenario)
    say("bench: the 6-DOF vehicle")
    results["six_dof"] = bench_six_dof(scenario, repeats=repeats) if not _six_dof_unsupported(scenario) else None
    say("bench: the Rerun recording")
    results["recording"] = bench_recording(scenario, repeats=repeats)
    say("bench: the FlightGear stream")
    results["flightgear"] = bench_flightgear(scenario, timing_s=flightgear_timing_s)
    if campaign_runs > 0:
        landings = max(campaign_runs // 2, 20)
        say(f"bench: campaigns ({campaign_runs} ideal pitch steps, {campaign_runs} with wind and devices, "
            f"{landings} landings, planar and 6-DOF: several minutes)")
        results["campaigns"] = [bench_campaign(runs=campaign_runs),
                                bench_campaign(runs=campaign_runs, kind="pitch steps, wind + devices"),
                                # half the landings (each flies ~45 s): two batches of 250, so each
                                # worker flies the batches of a campaign of 1000 (four), one of its two
                                bench_campaign(runs=landings, kind="landings"),
                                bench_campaign(runs=landings, kind="6-DOF landings")]
    results["targets"] = {
        "flight_to_plain_ratio_min": 0.25,
        "flight_test_marginal_to_plain_ratio_min": 0.25,
        "sil_c_client_to_in_process_max": 10.0,
        "flight_wall_s_max_20s_at_1khz": 0.25,
        "recording_to_flight_ratio_max": 0.20,
        "flightgear_send_to_flight_ratio_max": 0.05,
        "flightgear_rate_hz": "50 +/- 1 %",
        "flightgear_jitter_std_ms_max": 2.0,
        "campaign_1000_flights_s_max": 13.0,
        "campaign_wind_devices_to_ideal_max": 3.0,
        "campaign_1000_landings_s_max": 120.0,
        "six_dof_flight_to_planar_max": 2.0,
        "six_dof_landings_to_planar_max": 2.0,
    }
    return results


def _six_dof_unsupported(scenario: Scenario) -> list[str]:
    from .physics.vehicles import unsupported

    return unsupported(scenario)


def format_bench(results: dict[str, Any]) -> str:
    from tabulate import tabulate

    rows = []
    for c in results["cases"]:
        rows.append([
            f"{c['integrator']} {c['physics_hz']:g} Hz / ctrl {c['control_hz']:g} Hz",
            f"{c['steps']}",
            f"{c['flight_wall_s']:.3f} s",
            f"{c['flight_steps_per_s']:,.0f}",
            f"{c['plain_steps_per_s']:,.0f}",
            f"{c['flight_to_plain_ratio']:.1%}",
            f"{c['model_build_s'] * 1e3:.0f} ms",
        ])
    table = tabulate(rows, headers=["case", "steps", "flight (sim only)", "flight steps/s", "plain mj_step steps/s",
                                    "flight/plain", "model build"])
    t = results["targets"]
    r = results["recording"]
    return (
        f"start-up (imports): {results['startup_import_s']:.2f} s, not included below\n{table}\n"
        + _format_flight_test(results.get("flight_test")) + _format_sil(results.get("sil"))
        + _format_six_dof(results.get("six_dof")) +
        f"Rerun recording: {r['recording_write_s'] * 1e3:.0f} ms to write ({r['rrd_bytes'] / 1e6:.1f} MB) "
        f"= {r['recording_to_flight_ratio']:.1%} of that flight's {r['flight_wall_s']:.3f} s simulation\n"
        + _format_fg(results["flightgear"]) + "".join(_format_campaign(c) for c in results.get("campaigns", [])) +
        f"targets: flight/plain >= {t['flight_to_plain_ratio_min']:.0%}; flight-test marginal/plain >= "
        f"{t['flight_test_marginal_to_plain_ratio_min']:.0%}; a 20 s flight at 1 kHz in "
        f"< {t['flight_wall_s_max_20s_at_1khz']} s (simulation wall time); recording < "
        f"{t['recording_to_flight_ratio_max']:.0%} of the flight; FlightGear packets < "
        f"{t['flightgear_send_to_flight_ratio_max']:.0%} of the flight; stream {t['flightgear_rate_hz']} Hz with jitter "
        f"< {t['flightgear_jitter_std_ms_max']:g} ms; 1000 ideal campaign flights < {t['campaign_1000_flights_s_max']:g} s, "
        f"with wind and devices < {t['campaign_wind_devices_to_ideal_max']:g}x that, 1000 landings < "
        f"{t['campaign_1000_landings_s_max']:g} s; a lockstep flight with the C client <= "
        f"{t['sil_c_client_to_in_process_max']:g}x the in-process flight; a 6-DOF flight <= "
        f"{t['six_dof_flight_to_planar_max']:g}x the planar one, 6-DOF landings <= "
        f"{t['six_dof_landings_to_planar_max']:g}x the planar ones" + _six_dof_landing_ratio(results.get("campaigns", []))
    )


def _six_dof_landing_ratio(campaigns: list[dict[str, Any]]) -> str:
    """The 6-DOF landing campaign's wall time over the planar one's (same runs, same run)."""
    by_kind = {c["kind"]: c for c in campaigns if c}
    if "landings" not in by_kind or "6-DOF landings" not in by_kind:
        return ""
    a, b = by_kind["6-DOF landings"], by_kind["landings"]
    return f"\n6-DOF landings / planar landings (campaign wall time, {a['runs']} each): " \
           f"{a['campaign_wall_s'] / b['campaign_wall_s']:.2f}x"


def _format_flight_test(f: dict[str, Any] | None) -> str:
    if not f:
        return ""
    return (f"mpbft flight-test, whole pipeline: {f['flight_test_long_wall_s']:.2f} s for {f['long_s']:g} s simulated, "
            f"{f['flight_test_short_wall_s']:.2f} s for {f['short_s']:g} s -> marginal {f['marginal_steps_per_s']:,.0f} "
            f"steps/s = {f['marginal_to_plain_ratio']:.1%} of the plain loop's {f['plain_steps_per_s']:,.0f}\n")


def _format_campaign(c: dict[str, Any] | None) -> str:
    if not c:
        return ""
    if "rollout_steps_per_s" not in c:  # the 6-DOF vehicle's: no rollout ceiling of its own
        return (f"Monte Carlo, {c['kind']}: {c['runs']} dispersed {c['steps_per_flight']}-step flights (batches of "
                f"{c['batch_size']}) on {c['workers']} workers in {c['campaign_wall_s']:.1f} s = "
                f"{c['campaign_steps_per_s']:,.0f} steps/s (1000 flights: ~{c['projected_1000_flights_s']:.0f} s)\n")
    return (f"Monte Carlo, {c['kind']}: {c['runs']} dispersed {c['steps_per_flight']}-step flights (batches of "
            f"{c['batch_size']}) on {c['workers']} workers in "
            f"{c['campaign_wall_s']:.1f} s = {c['campaign_steps_per_s']:,.0f} steps/s (1000 flights: "
            f"~{c['projected_1000_flights_s']:.0f} s); MuJoCo rollout, open loop, {c['rollout_threads']} threads: "
            f"{c['rollout_steps_per_s']:,.0f} steps/s of the one-vehicle model, "
            f"{c['batch_rollout_vehicle_steps_per_s']:,.0f} vehicle-steps/s of the batch model (the ceiling of this "
            f"design: no controller, no passive forces) -> campaign at "
            f"{c['campaign_steps_per_s'] / c['batch_rollout_vehicle_steps_per_s']:.0%} of it\n")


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
