"""``mpbft bench``: speed of the flight test against a plain ``mj_step`` loop, in one run.

Every figure is measured in the same process, back to back, best of ``repeats``; compare ratios,
not absolute numbers, across machines (these are shared and noisy).
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import mujoco

from .model import RocketModel, build
from .params import Scenario
from .sim import Flight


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
        trace = Flight(scenario, rocket=rocket).run()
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


def bench_recording(scenario: Scenario, *, repeats: int = 3) -> dict[str, Any]:
    """Cost of writing a flight's Rerun recording (to a temporary .rrd) against that flight's own
    simulation time, both measured here."""
    import tempfile
    from pathlib import Path

    from .flighttest import software_versions
    from .telemetry.rerun_sink import FlightRecording

    rocket = build(scenario)
    trace = Flight(scenario, rocket=rocket).run()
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
    flight = Flight(scenario, rocket=rocket)
    stream = FlightGearStream(f"127.0.0.1:{port}", scenario, realtime_factor=None)
    flight.on_sample = stream_live(stream, flight)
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
    return out


def run_bench(scenario: Scenario, *, repeats: int = 3, flightgear_timing_s: float = 10.5) -> dict[str, Any]:
    """The flight-test benchmark for the scenario's integrator, and for Euler beside it."""
    t0 = time.perf_counter()
    import mpbft_mj.flighttest  # noqa: F401  (start-up: the imports a flight test needs)

    startup_s = time.perf_counter() - t0
    results = {"startup_import_s": startup_s, "cases": [bench_flight(scenario, repeats=repeats)]}
    if scenario.sim.integrator != "Euler":
        euler = scenario.replace(sim=dataclasses.replace(scenario.sim, integrator="Euler"))
        results["cases"].append(bench_flight(euler, repeats=repeats))
    results["recording"] = bench_recording(scenario, repeats=repeats)
    results["flightgear"] = bench_flightgear(scenario, timing_s=flightgear_timing_s)
    results["targets"] = {
        "flight_to_plain_ratio_min": 0.25,
        "flight_wall_s_max_20s_at_1khz": 0.25,
        "recording_to_flight_ratio_max": 0.20,
        "flightgear_send_to_flight_ratio_max": 0.05,
        "flightgear_rate_hz": "50 +/- 1 %",
        "flightgear_jitter_std_ms_max": 2.0,
    }
    return results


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
        f"Rerun recording: {r['recording_write_s'] * 1e3:.0f} ms to write ({r['rrd_bytes'] / 1e6:.1f} MB) "
        f"= {r['recording_to_flight_ratio']:.1%} of that flight's {r['flight_wall_s']:.3f} s simulation\n"
        + _format_fg(results["flightgear"]) +
        f"targets: flight/plain >= {t['flight_to_plain_ratio_min']:.0%}; a 20 s flight at 1 kHz in "
        f"< {t['flight_wall_s_max_20s_at_1khz']} s (simulation wall time); recording < "
        f"{t['recording_to_flight_ratio_max']:.0%} of the flight; FlightGear packets < "
        f"{t['flightgear_send_to_flight_ratio_max']:.0%} of the flight; stream {t['flightgear_rate_hz']} Hz with jitter "
        f"< {t['flightgear_jitter_std_ms_max']:g} ms"
    )


def _format_fg(fgr: dict[str, Any]) -> str:
    text = (f"FlightGear packets, unpaced, no listener: {fgr['packets']} packets in {fgr['build_and_send_s'] * 1e3:.1f} ms "
            f"= {fgr['send_to_flight_ratio']:.1%} of that flight's {fgr['flight_wall_s']:.3f} s simulation\n")
    lb = fgr.get("loopback")
    if lb and "rate_hz" in lb:
        text += (f"FlightGear stream, paced, loopback receiver: {lb['received']}/{lb['sent']} packets over "
                 f"{lb['seconds']:.2f} s, {lb['rate_hz']:.3f} Hz, interval jitter (std) {lb['interval_jitter_std_ms']:.3f} ms, "
                 f"max interval {lb['interval_max_ms']:.2f} ms, drift at the end {lb['final_drift_ms']:+.3f} ms\n")
    return text
