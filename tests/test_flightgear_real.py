"""A real, unmodified FlightGear 2020.3 shows our stream (issue 4, acceptance 3 and 4).

Marked ``flightgear``: runs with ``make test-flightgear`` and skips with the reason when fgfs, Xvfb
or D-Bus are missing. It starts FlightGear headless with our aircraft, streams a paced flight at
50 Hz, and reads ``/orientation/pitch-deg`` and ``/position/altitude-ft`` back through FlightGear's
telnet property server while it flies. FlightGear keeps the last packet it received, so every
reading must equal one packet sent shortly before it: within 0.01 deg and 1 ft (both from the same
packet). Headless on a CPU, FlightGear renders 1-2 frames a second and reads its socket once a
frame, so "shortly" is the last 3 s.
"""

from __future__ import annotations

import re
import socket
import threading
import time

import numpy as np
import pytest

from mpbft_mj.runner import run_flight_test
from mpbft_mj.sinks import fg_harness
from mpbft_mj.sinks.flightgear import FT_PER_M, FlightGearStream

from conftest import scenario_with

pytestmark = pytest.mark.flightgear


def _free_port(kind):
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def flightgear(tmp_path_factory):
    missing = fg_harness.missing_tools()
    if missing:
        pytest.skip("real FlightGear not available: missing " + ", ".join(missing))
    log = tmp_path_factory.mktemp("fg") / "fgfs.log"
    s = scenario_with(simulation={"duration_s": 40.0}, initial={"altitude_m": 400.0, "vertical_speed_m_s": -25.0})
    fdm_port, telnet_port = _free_port(socket.SOCK_DGRAM), _free_port(socket.SOCK_STREAM)
    with fg_harness.HeadlessFlightGear(s, fdm_port=fdm_port, telnet_port=telnet_port, log_path=log) as fgh:
        props = fgh.wait_ready(timeout_s=300)
        yield s, fgh, props, fdm_port, log
        props.close()


def _fly_and_poll(s, port, tmp_path, read, every_s):
    """Stream a paced flight of ``s`` to FlightGear while a thread calls ``read()`` every
    ``every_s``; returns the outcome, the stream (its ``sent_log``) and the readings as
    ``(time asked, time answered, value)``."""
    stream = FlightGearStream(f"127.0.0.1:{port}", s, realtime_factor=1.0)
    readings = []
    done = threading.Event()

    def poll():
        while not done.is_set():
            t = time.perf_counter()
            value = read()
            readings.append((t, time.perf_counter(), value))
            time.sleep(every_s)

    thread = threading.Thread(target=poll, daemon=True)
    thread.start()
    try:
        outcome = run_flight_test(s, tmp_path, plots=False, flightgear=stream)
    finally:
        time.sleep(0.5)
        done.set()
        thread.join()
        stream.close()
    return outcome, stream, readings


def test_flightgear_shows_what_we_send(flightgear, tmp_path):
    s, fgh, props, port, log = flightgear
    outcome, stream, readings = _fly_and_poll(
        s, port, tmp_path, lambda: [float(x) for x in props.get_many("/orientation/pitch-deg", "/position/altitude-ft")], 0.25)
    assert outcome.error is None
    sent = np.array(stream.sent_log)  # wall, sim t, theta_rad (float32), altitude MSL m
    assert len(sent) == 2000 and stream.stats.send_errors == 0
    first = sent[0, 0]
    matched = 0
    worst = (0.0, 0.0)
    for t_ask, t_answer, (pitch_deg, alt_ft) in readings:
        if t_ask < first + 3.0:
            continue  # before FlightGear could have seen our first packets
        window = sent[(sent[:, 0] <= t_answer) & (sent[:, 0] >= t_ask - 3.0)]
        d_pitch = np.abs(np.degrees(window[:, 2]) - pitch_deg)
        d_alt = np.abs(window[:, 3] * FT_PER_M - alt_ft)
        ok = (d_pitch <= 0.01) & (d_alt <= 1.0)
        assert ok.any(), f"FlightGear shows pitch {pitch_deg} deg, altitude {alt_ft} ft: no packet sent in the last 3 s says that"
        best = int(np.argmin(d_alt + d_pitch))
        worst = (max(worst[0], d_pitch[best]), max(worst[1], d_alt[best]))
        matched += 1
    assert matched >= 10, f"only {matched} readings during the flight"
    print(f"\nreal FlightGear: {matched} readings matched a sent packet; worst differences "
          f"{worst[0]:.2e} deg pitch, {worst[1]:.2e} ft altitude; {stream.stats.summary()}")


def test_our_aircraft_loads_without_errors_in_the_log(flightgear):
    s, fgh, props, port, log = flightgear
    assert props.get("/sim/aircraft") == "mpbft-rocket"
    assert props.get("/sim/model/path") == "Aircraft/mpbft-rocket/Models/mpbft-rocket.xml"
    text = log.read_text(errors="replace")
    bad = [line for line in text.splitlines()
           if re.search(r"mpbft|rocket\.(ac|xml)|version mismatch|Failed to load model|Error loading", line, re.I)
           and re.search(r"ALRT|WARN|error|fail", line, re.I)]
    assert not bad, "\n".join(bad[:10])


def test_flightgear_turns_the_nozzle_we_send(flightgear, tmp_path):
    """The nozzle of the MJCF, lagging its command through a 0.1 s servo, arrives in FlightGear as
    /surface-positions/elevator-pos-norm (the property the aircraft model turns its nozzle by):
    every reading equals the value of a packet sent in the 3 s before it. A 1 deg step with the
    derivative on the measurement keeps the angle inside the 10 deg gimbal limit, so the values are
    not just the clipped +/-1."""
    s0, fgh, props, port, log = flightgear
    s = scenario_with(s0, simulation={"duration_s": 15.0}, command={"step_deg": 1.0},
                      controller={"kp": 6.3625, "ki": 27.919, "kd": 3.2617, "derivative_on": "measurement"},
                      actuator={"enabled": True, "lag_time_constant_s": 0.1})
    outcome, stream, readings = _fly_and_poll(
        s, port, tmp_path, lambda: float(props.get("/surface-positions/elevator-pos-norm")), 0.2)
    assert outcome.error is None
    tr = outcome.result.trace
    k = int(round(1.02 / s.sim.control_period_s))  # 20 ms after the step: 1 - exp(-0.2) of the way
    assert abs(tr.nozzle_rad[k]) < 0.5 * abs(tr.u_rad[k])  # the nozzle lags its command ...
    sent = np.array(stream.sent_log)
    first = sent[0, 0]
    matched, moving = 0, 0
    for t_ask, t_answer, value in readings:
        if t_ask < first + 3.0:
            continue
        window = sent[(sent[:, 0] <= t_answer) & (sent[:, 0] >= t_ask - 3.0)]
        assert np.any(np.abs(window[:, 4] - value) <= 1e-6), f"FlightGear's nozzle at {value}: no packet in the last 3 s says that"
        matched += 1
        moving += 0.01 < abs(value) < 0.99
    assert matched >= 10 and moving >= 3, (matched, moving)  # ... and FlightGear turns it as sent
    print(f"\nreal FlightGear nozzle: {matched} readings of elevator-pos-norm matched a sent packet, "
          f"{moving} strictly inside the limit")


def test_flightgear_shows_a_6dof_flights_roll_pitch_and_heading(flightgear, tmp_path):
    """Issue 14, item 6: a 6-DOF roll step of 30 deg from a 3 deg pitch, streamed with its whole
    attitude. FlightGear's /orientation/roll-deg, pitch-deg and heading-deg each equal the phi,
    theta, psi of one packet sent in the 3 s before the reading (0.01 deg: the packet's float32;
    heading modulo 360), and its heading turns by the vehicle's roll about the long axis."""
    s0, fgh, props, port, log = flightgear
    s = scenario_with(s0, simulation={"duration_s": 15.0, "dof": 6}, command={"axis": "roll", "step_deg": 30.0,
                                                                             "step_time_s": 2.0},
                      initial={"pitch_deg": 3.0})
    outcome, stream, readings = _fly_and_poll(
        s, port, tmp_path, lambda: [float(x) for x in props.get_many(
            "/orientation/roll-deg", "/orientation/pitch-deg", "/orientation/heading-deg")], 0.25)
    assert outcome.error is None
    sent = np.array(stream.sent_log)  # ..., [2] theta, [5] phi, [6] psi as sent
    first = sent[0, 0]
    matched, turned = 0, 0
    for t_ask, t_answer, (roll_deg, pitch_deg, heading_deg) in readings:
        if t_ask < first + 3.0:
            continue
        window = sent[(sent[:, 0] <= t_answer) & (sent[:, 0] >= t_ask - 3.0)]
        d_heading = (np.degrees(window[:, 6]) - heading_deg + 180.0) % 360.0 - 180.0
        ok = (np.abs(np.degrees(window[:, 5]) - roll_deg) <= 0.01) & \
            (np.abs(np.degrees(window[:, 2]) - pitch_deg) <= 0.01) & (np.abs(d_heading) <= 0.01)
        assert ok.any(), (f"FlightGear shows roll {roll_deg}, pitch {pitch_deg}, heading {heading_deg} deg: "
                          "no packet sent in the last 3 s says that")
        matched += 1
        turned += abs((heading_deg - s.site.heading_deg + 180.0) % 360.0 - 180.0) > 10.0
    assert matched >= 10 and turned >= 3, (matched, turned)
    print(f"\nreal FlightGear 6-DOF: {matched} readings of roll, pitch and heading matched a sent packet, "
          f"{turned} with the heading turned by the roll")
