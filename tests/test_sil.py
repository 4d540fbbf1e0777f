"""Software in the loop over UDP (mpbft_mj.gnc.sil): the reference flight computers (Python and C, in
their own processes) fly the bench's PID in lockstep and equal the in-process flight; timeouts end
the run with the reason and keep the samples; bad packets are counted and dropped, never fatal."""

from __future__ import annotations

import math
import struct
import shutil
import socket
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

import mpbft_mj as mp
from mpbft_mj.gnc import sil
from mpbft_mj.cli import main
from mpbft_mj.engine import Flight, fly
from mpbft_mj.errors import ConfigError, SimulationDiverged

ROOT = Path(__file__).resolve().parents[1]
BASE = {"simulation.duration_s": 3.0}


def _external(timeout_s=5.0):
    return mp.load_scenario("pitch-step").with_values({**BASE, "controller.type": "external",
                                                       "controller.sil_address": "127.0.0.1:0",
                                                       "controller.sil_timeout_s": timeout_s})


def _flight_and_port(scenario):
    flight = Flight(scenario)  # binds: the port is known before the client starts
    link = flight.laws.external.link
    return flight, link.address[1], link


@pytest.fixture(scope="module")
def c_client(tmp_path_factory):
    cc = shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler (cc) on PATH")
    exe = tmp_path_factory.mktemp("sil") / "pid_client"
    subprocess.run([cc, "-O2", "-ffp-contract=off", "-o", str(exe), str(ROOT / "scripts" / "sil" / "pid_client.c"), "-lm"],
                   check=True)
    return [str(exe)]


PY_CLIENT = [sys.executable, str(ROOT / "scripts" / "sil" / "pid_client.py")]


@pytest.mark.parametrize("client", ["python", "c"])
def test_a_lockstep_flight_with_a_reference_client_equals_the_in_process_pid(client, request):
    cmd = PY_CLIENT if client == "python" else request.getfixturevalue("c_client")
    flight, port, link = _flight_and_port(_external())
    proc = subprocess.Popen([*cmd, f"127.0.0.1:{port}"])
    try:
        tr = flight.run()
    finally:
        code = proc.wait(timeout=30)
    ref = fly(mp.load_scenario("pitch-step").with_values(BASE))
    # double precision on the wire, the same difference equations: bound 1e-9 deg (measured: equal)
    assert np.max(np.abs(np.degrees(tr.theta_rad - ref.theta_rad))) <= 1e-9
    assert np.max(np.abs(tr.u_rad - ref.u_rad)) <= 1e-9
    assert code == 0  # the client exits 0 when the bench ends the flight
    assert tr.events["sil_link"]["frames"] == len(tr.t_s)


@pytest.mark.parametrize("client", ["python", "c"])
def test_a_6dof_lockstep_flight_flies_all_three_axes_as_the_in_process_pid(client, request):
    # The 6-DOF state layout (its own magic) out, the command's three attitude fields back: the
    # reference clients' three PIDs against the built-in flight computer's, for a step on each
    # axis (the roll step saturates the roll torque, which the bench clamps). Doubles on the wire,
    # the same difference equations: equal (bound 1e-9 deg as above; measured 0).
    cmd = PY_CLIENT if client == "python" else request.getfixturevalue("c_client")
    for axis, step in (("pitch", 5.0), ("yaw", 5.0), ("roll", 10.0)):
        six = {"simulation.dof": 6, "command.axis": axis, "command.step_deg": step, "simulation.duration_s": 1.5}
        flight, port, link = _flight_and_port(_external().with_values(six))
        assert link.six_dof
        proc = subprocess.Popen([*cmd, f"127.0.0.1:{port}"])
        try:
            tr = flight.run()
        finally:
            code = proc.wait(timeout=30)
        ref = fly(mp.load_scenario("pitch-step").with_values({**BASE, **six}))
        for ch in ("theta_rad", "psi_rad", "phi_rad"):
            assert np.max(np.abs(np.degrees(getattr(tr, ch) - getattr(ref, ch)))) <= 1e-9, (axis, ch)
        assert np.max(np.abs(tr.roll_torque_n_m - ref.roll_torque_n_m)) <= 1e-6  # N m
        assert np.max(np.abs(tr.u_yaw_rad - ref.u_yaw_rad)) <= 1e-9
        assert code == 0 and tr.events["sil_link"]["frames"] == len(tr.t_s)


def test_the_6dof_state_packet_carries_the_measurement_and_rejects_a_non_finite_yaw_or_roll():
    six = _external().with_values({"simulation.dof": 6, "command.axis": "yaw", "simulation.duration_s": 0.05,
                                   "command.step_time_s": 0.02, "initial.pitch_deg": 2.0})
    flight, port, _ = _flight_and_port(six)
    got = []

    def client():
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.settimeout(5.0)
        bench = ("127.0.0.1", port)
        pack = sil.COMMAND.pack
        sock.sendto(pack(sil.COMMAND_MAGIC, sil.HELLO, 0, 0.0, 0.0, 0.0, math.nan), bench)
        while True:
            data, _ = sock.recvfrom(65536)
            if len(data) == sil.SESSION.size:  # the answer to the hello
                continue
            fields = dict(zip([n for n, _, _ in sil.STATE6_FIELDS], sil.STATE6.unpack(data)))
            if fields["flags"] & sil.END_OF_FLIGHT:
                return
            got.append(fields)
            frame = fields["frame"]
            sock.sendto(pack(sil.COMMAND_MAGIC, 0, frame, 0.0, math.nan, 0.0, math.nan), bench)  # dropped
            sock.sendto(pack(sil.COMMAND_MAGIC, 0, frame, 0.0, 0.0, math.inf, math.nan), bench)  # dropped
            sock.sendto(pack(sil.COMMAND_MAGIC, 0, frame, 0.0, 0.0, 0.0, math.nan), bench)

    th = threading.Thread(target=client, daemon=True)
    th.start()
    tr = flight.run()
    th.join(5)
    assert len(got) == len(tr.t_s) == 51 and tr.events["sil_link"]["rejected"]["non-finite command"] == 2 * 51
    first, last = got[0], got[-1]
    assert first["magic"] == sil.STATE6_MAGIC and len(sil.STATE6_FIELDS) == 27 and sil.STATE6.size == 208
    # the planar fields at their planar offsets; the quaternion is the plant's (2 deg nose-up: about -y)
    assert sil.STATE6_FIELDS[:12][1:] == sil.STATE_FIELDS[1:]
    assert first["theta_rad"] == pytest.approx(math.radians(2.0), abs=1e-12)
    assert (first["quat_w"], first["quat_y"]) == pytest.approx((math.cos(math.radians(1.0)), -math.sin(math.radians(1.0))))
    assert first["psi_ref_rad"] == 0.0 and last["psi_ref_rad"] == pytest.approx(math.radians(six.command.step_deg))
    np.testing.assert_allclose([g["x_m"] for g in got], tr.x_m, atol=1e-12)
    np.testing.assert_allclose([g["omega_x_rad_s"] for g in got], tr.yaw_rate_rad_s, atol=1e-12)
    # the angles are the PID's view: each reference plus that axis' part of the rotation vector of
    # q_ref^-1 q (checked with scipy's rotations; after the yaw step it is not the Euler roll)
    from scipy.spatial.transform import Rotation

    for g in got:
        r_ref = (Rotation.from_rotvec([0.0, -g["reference_rad"], 0.0]) * Rotation.from_rotvec([g["psi_ref_rad"], 0.0, 0.0])
                 * Rotation.from_rotvec([0.0, 0.0, g["phi_ref_rad"]]))
        rv = (r_ref.inv() * Rotation.from_quat([g["quat_x"], g["quat_y"], g["quat_z"], g["quat_w"]])).as_rotvec()
        assert (g["theta_rad"], g["psi_rad"], g["phi_rad"]) == pytest.approx(
            (g["reference_rad"] - rv[1], g["psi_ref_rad"] + rv[0], g["phi_ref_rad"] + rv[2]), abs=1e-12)
    assert abs(got[-1]["phi_rad"]) > 1e-4  # pitched 2 deg and yawed 5: the error has a roll part


def _hostile_client(port, stop):
    """Says hello, then before each valid reply sends every kind of bad packet."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(5.0)
    bench = ("127.0.0.1", port)
    pack = sil.COMMAND.pack
    sock.sendto(pack(sil.COMMAND_MAGIC, sil.HELLO, 0, 0.0, 0.0, 0.0, math.nan), bench)
    while not stop.is_set():
        try:
            data, _ = sock.recvfrom(65536)
        except socket.timeout:
            return
        if len(data) == sil.SESSION.size:  # the answer to the hello
            continue
        magic, flags, frame, t, theta, q, ref, *_ = sil.STATE.unpack(data)
        if flags & sil.END_OF_FLIGHT:
            return
        sock.sendto(b"short", bench)
        sock.sendto(b"x" * 4000, bench)
        sock.sendto(pack(0xDEADBEEF, 0, frame, 0.0, 0.0, 0.0, 0.0), bench)  # wrong magic
        sock.sendto(pack(sil.COMMAND_MAGIC, 0, frame + 7, 0.0, 0.0, 0.0, 0.0), bench)  # out of order
        sock.sendto(pack(sil.COMMAND_MAGIC, 0, frame, math.nan, 0.0, 0.0, 0.0), bench)  # non-finite
        sock.sendto(pack(sil.COMMAND_MAGIC, sil.HELLO, frame, 0.0, 0.0, 0.0, 0.0), bench)  # repeated hello
        u = 0.5 * (ref - theta) - 0.1 * q
        sock.sendto(pack(sil.COMMAND_MAGIC, 0, frame, u, 0.0, 0.0, math.nan), bench)


def test_bad_packets_are_counted_and_dropped():
    flight, port, _ = _flight_and_port(_external())
    stop = threading.Event()
    th = threading.Thread(target=_hostile_client, args=(port, stop), daemon=True)
    th.start()
    try:
        tr = flight.run()
    finally:
        stop.set()
        th.join(5)
    rejected = tr.events["sil_link"]["rejected"]
    n = len(tr.t_s)
    for why in ("wrong size", "wrong magic", "stale or out-of-order frame", "non-finite command", "repeated hello"):
        assert rejected.get(why, 0) >= n - 1, (why, rejected)
    assert tr.complete and math.isfinite(tr.theta_rad[-1])


def test_no_reply_ends_the_flight_with_the_reason_and_keeps_the_samples(tmp_path, capsys):
    flight, port, _ = _flight_and_port(_external(timeout_s=0.3))
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # says hello, answers 100 frames, then goes quiet
    sock.sendto(sil.COMMAND.pack(sil.COMMAND_MAGIC, sil.HELLO, 0, 0.0, 0.0, 0.0, math.nan), ("127.0.0.1", port))

    def answer():
        assert len(sock.recvfrom(65536)[0]) == sil.SESSION.size  # the answer to the hello
        for _ in range(100):
            data, _ = sock.recvfrom(65536)
            frame = sil.STATE.unpack(data)[2]
            sock.sendto(sil.COMMAND.pack(sil.COMMAND_MAGIC, 0, frame, 0.0, 0.0, 0.0, math.nan), ("127.0.0.1", port))

    th = threading.Thread(target=answer, daemon=True)
    th.start()
    with pytest.raises(SimulationDiverged, match=r"no reply to frame 100 within 0.3 s") as exc:
        flight.run()
    assert len(exc.value.trace) == 100
    # the CLI: exit 1, the reason on one line, partial results written
    code = main(["flight-test", "--sil", "127.0.0.1:0", "--sil-timeout", "0.3", "--duration", "2",
                 "--out", str(tmp_path / "o"), "--no-plots"])
    err = capsys.readouterr().err
    assert code == 1 and "no flight computer said hello" in err and (tmp_path / "o" / "metrics.json").exists()


@pytest.mark.parametrize("argv, message", [
    (["--sil", "nowhere"], "--sil 'nowhere': expected HOST:PORT"),
    (["--sil", "127.0.0.1:99999"], "expected HOST:PORT"),
    (["--sil-timeout", "1"], "--sil-timeout needs --sil"),
])
def test_bad_sil_flags_are_one_line_errors(argv, message, tmp_path, capsys):
    assert main(["flight-test", *argv, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_a_port_in_use_is_refused_before_flying(tmp_path, capsys):
    taken = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    taken.bind(("127.0.0.1", 0))
    port = taken.getsockname()[1]
    try:
        assert main(["flight-test", "--sil", f"127.0.0.1:{port}", "--out", str(tmp_path / "o")]) == 2
        assert "cannot listen there" in capsys.readouterr().err
    finally:
        taken.close()


def test_the_readme_documents_the_wire_format_as_declared():
    assert sil.wire_table_markdown() in (ROOT / "README.md").read_text()
    assert sil.STATE.size == 16 + 8 * (len(sil.STATE_FIELDS) - 3) and sil.COMMAND.size == 48
    assert sil.STATE6.size == 16 + 8 * (len(sil.STATE6_FIELDS) - 3)


def test_external_flight_computers_fly_one_vehicle_at_a_time():
    from mpbft_mj.engine import Engine

    with pytest.raises(ConfigError, match="one vehicle at a time"):
        Engine([_external(), _external()])


@pytest.mark.parametrize("d", [1, 3])
def test_an_injected_delay_of_d_frames_equals_the_sampled_data_model_with_that_delay(d):
    from mpbft_mj import linear

    lin = {"simulation.linearized": True}
    flight, port, _ = _flight_and_port(_external().with_values({**lin, "controller.sil_delay_frames": d}))
    proc = subprocess.Popen([*PY_CLIENT, f"127.0.0.1:{port}"])
    try:
        tr = flight.run()
    finally:
        proc.wait(timeout=30)
    # the PID loop with a d-period transport delay before the plant: the actuator model's delay,
    # which the exact sampled-data model holds as a delay line
    delayed = mp.load_scenario("pitch-step").with_values({**BASE, **lin, "actuator.enabled": True,
                                                          "actuator.delay_s": d * 0.001})
    model = linear.response(delayed, sampled_data=True, t_s=tr.t_s)
    assert np.max(np.abs(np.degrees(tr.theta_rad - model.theta_rad))) <= 1e-9
    inproc = fly(delayed)
    assert np.max(np.abs(np.degrees(tr.theta_rad - inproc.theta_rad))) <= 1e-9
    assert np.max(np.abs(np.degrees(tr.theta_rad - fly(mp.load_scenario("pitch-step").with_values({**BASE, **lin})).theta_rad))) > 1e-3


def test_real_time_holds_the_last_command_when_no_reply_comes():
    # A flight computer that says hello and then never answers: in real time the flight goes on,
    # every period holding the last command (0), each frame marked "not answered" (2). Run at
    # 20x real time so the test takes a moment; nothing here asserts wall-clock figures.
    s = _external().with_values({"controller.sil_mode": "realtime", "controller.sil_realtime_factor": 20.0,
                                 "simulation.duration_s": 1.0, "command.step_time_s": 0.5})
    flight, port, _ = _flight_and_port(s)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.sendto(sil.COMMAND.pack(sil.COMMAND_MAGIC, sil.HELLO, 0, 0.0, 0.0, 0.0, math.nan), ("127.0.0.1", port))
    tr = flight.run()
    assert tr.complete and np.all(tr.u_rad == 0.0)
    assert np.all(tr.link_status[:-1] == 2.0) and np.all(np.isnan(tr.link_round_trip_s[:-1]))
    link = tr.events["sil_link"]
    assert link["answered_in_time"] == 0 and link["held_for_no_reply"] == len(tr.t_s)


@pytest.mark.realtime
def test_real_time_with_the_python_client_mostly_answers_in_time():
    s = _external().with_values({"controller.sil_mode": "realtime", "simulation.duration_s": 2.0})
    flight, port, _ = _flight_and_port(s)
    proc = subprocess.Popen([*PY_CLIENT, f"127.0.0.1:{port}"])
    try:
        tr = flight.run()
    finally:
        proc.wait(timeout=30)
    on_time = float(np.mean(tr.link_status == 0.0))
    print(f"\nreal time, Python client: {on_time:.1%} of frames answered in their 1 ms period, "
          f"round trip mean {np.nanmean(tr.link_round_trip_s) * 1e6:.0f} us, wall {tr.wall_time_s:.2f} s")
    assert on_time > 0.9 and 1.9 < tr.wall_time_s < 3.0


def _fly_with_client(scenario):
    flight, port, _ = _flight_and_port(scenario)
    proc = subprocess.Popen([*PY_CLIENT, f"127.0.0.1:{port}"])
    try:
        return flight.run()
    finally:
        proc.wait(timeout=30)


def test_seeded_link_faults_are_reproducible_and_counted():
    faulty = _external().with_values({"controller.sil_loss": 0.2, "controller.sil_duplicate": 0.1,
                                      "controller.sil_jitter_frames": 3, "controller.sil_seed": 4})
    a, b = _fly_with_client(faulty), _fly_with_client(faulty)
    assert np.array_equal(a.theta_rad, b.theta_rad) and np.array_equal(a.link_status, b.link_status)  # lockstep
    c = _fly_with_client(faulty.with_values({"controller.sil_seed": 5}))
    assert not np.array_equal(a.theta_rad, c.theta_rad)
    f = a.events["sil_link"]["injected_faults"]
    n = len(a.t_s)
    assert abs(f["lost"] - 0.2 * n) < 5 * math.sqrt(0.2 * 0.8 * n)
    assert abs(f["duplicated"] - 0.1 * 0.8 * n) < 5 * math.sqrt(0.08 * n)
    assert f["reordered_dropped"] > 0  # jitter sends replies out of order
    assert a.events["sil_link"]["rejected"].get("stale or out-of-order frame", 0) >= f["duplicated"] - 1
    assert np.mean(a.link_status == 2.0) > 0.2  # held: lost frames and late arrivals
    # the effect on the metrics, against the clean link
    clean = mp.evaluate(fly(mp.load_scenario("pitch-step").with_values(BASE)))
    hurt = mp.evaluate(a)
    assert hurt.metrics.iae_deg_s != clean.metrics.iae_deg_s


@pytest.mark.parametrize("values, message", [
    ({"controller.sil_loss": 1.0}, r"controller.sil_loss = 1.0: must be a probability within \[0, 1\)"),
    ({"controller.sil_jitter_frames": -1}, "controller.sil_jitter_frames = -1: must be an integer within 0..1000"),
    ({"controller.sil_mode": "realtime", "controller.sil_loss": 0.1}, "are injected in lockstep"),
])
def test_bad_link_faults_are_one_line_errors(values, message):
    with pytest.raises(ConfigError, match=message):
        _external().with_values(values)


def test_a_robustness_set_flies_its_cases_in_turn_with_one_serving_client(tmp_path):
    from mpbft_mj.campaigns import robustness as rb

    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    short = {"simulation.duration_s": 7.0}
    ext = {**short, "controller.type": "external", "controller.sil_address": f"127.0.0.1:{port}"}
    cases = [rb.Case(c.name, c.scenario.with_values(ext)) for c in rb.paper_cases()]  # a disturbed one too
    proc = subprocess.Popen([*PY_CLIENT, f"127.0.0.1:{port}", "--serve"])
    try:
        results = rb.run_cases(cases, tmp_path / "sil", recordings=False)
    finally:
        proc.kill()
        proc.wait()
    inproc = rb.run_cases([rb.Case(c.name, c.scenario.with_values(short)) for c in rb.paper_cases()],
                          tmp_path / "pid", recordings=False)
    for a, b in zip(results, inproc):
        assert a.result is not None, a.error
        assert np.max(np.abs(a.result.trace.theta_deg - b.result.trace.theta_deg)) <= 1e-9
        assert a.disturbance == b.disturbance


def test_the_link_fault_set_shows_each_fault_against_the_clean_link(tmp_path, capsys):
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    f = tmp_path / "base.toml"
    f.write_text("[simulation]\nduration_s = 4.0\n")
    proc = subprocess.Popen([*PY_CLIENT, f"127.0.0.1:{port}", "--serve"])
    try:
        code = main(["robustness", "--cases", "link", "--sil", f"127.0.0.1:{port}", "--config", str(f),
                     "--no-recordings", "--out", str(tmp_path / "o")])
    finally:
        proc.kill()
        proc.wait()
    out = capsys.readouterr().out
    assert code == 0 and "10 % of frames lost" in out and "0-3 frames of jitter" in out
    import json

    cases = {c["name"]: c for c in json.loads((tmp_path / "o" / "robustness.json").read_text())["cases"]}
    iae = {k: c["metrics"]["iae_deg_s"] for k, c in cases.items()}
    assert iae["10 % of frames duplicated"] == iae["clean link"]  # a duplicate changes nothing: it is dropped
    for k in ("10 % of frames lost", "0-3 frames of jitter", "2 frames of delay"):
        assert iae[k] != iae["clean link"], k
    assert main(["robustness", "--cases", "link", "--out", str(tmp_path / "o2")]) == 2


def _free_ports(n: int) -> int:
    """A port P such that P .. P+n-1 are free on 127.0.0.1 now (a campaign's workers listen there)."""
    for _ in range(50):
        probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
        probe.close()
        if port + n > 65535:
            continue
        socks = []
        try:
            for j in range(n):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind(("127.0.0.1", port + j))
            return port
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise RuntimeError("no run of free ports")  # pragma: no cover


MC_FILE = """[simulation]
duration_s = 2.0

[[dispersion]]
parameter = "vehicle.inertia_yy_kg_m2"
distribution = "normal"
mean = 4250.0
std = 300.0

[[dispersion]]
parameter = "initial.pitch_deg"
distribution = "uniform"
low = -1.0
high = 1.0
"""


def test_a_monte_carlo_campaign_flies_one_client_per_worker(tmp_path, c_client, capsys):
    # Each worker flies its samples in turn against its own client (PORT + j), started by
    # --sil-client. The C client with two workers and the Python client with one give
    # byte-identical tables, and every score equals the in-process PID's campaign (the clients are
    # the bench's PID, bit for bit); an external law has no linear model, so those columns are empty.
    import json

    import pyarrow.parquet as pq

    f = tmp_path / "mc.toml"
    f.write_text(MC_FILE)
    common = ["monte-carlo", "--runs", "4", "--seed", "4", "--config", str(f)]
    port = _free_ports(2)
    c_cmd = " ".join(c_client) + " {address} --serve"
    assert main([*common, "--workers", "2", "--sil", f"127.0.0.1:{port}", "--sil-client", c_cmd,
                 "--out", str(tmp_path / "c2")]) == 0
    assert sorted(p.name for p in (tmp_path / "c2").glob("sil-client-*.log")) == ["sil-client-0.log", "sil-client-1.log"]
    py_cmd = f"{sys.executable} {ROOT / 'scripts' / 'sil' / 'pid_client.py'} {{address}} --serve"
    port1 = _free_ports(1)
    assert main([*common, "--workers", "1", "--sil", f"127.0.0.1:{port1}", "--sil-client", py_cmd,
                 "--out", str(tmp_path / "py1")]) == 0
    assert main([*common, "--workers", "1", "--out", str(tmp_path / "pid")]) == 0
    c2, py1, pid = (pq.read_table(tmp_path / k / "results.parquet") for k in ("c2", "py1", "pid"))
    assert c2.equals(py1)
    for a, b in zip(c2.to_pylist(), pid.to_pylist()):
        assert a["status"] == "ok", a["error"]
        assert a["linear_stable"] is None and b["linear_stable"] is True
        for key in a:
            if not key.startswith("linear_"):
                assert a[key] == b[key], key
    # a sample flown again alone against the client equals its row
    capsys.readouterr()
    assert main([*common, "--sil", f"127.0.0.1:{port1}", "--sil-client", py_cmd, "--rerun-sample", "2",
                 "--out", str(tmp_path / "py1")]) == 0
    assert "equals its row in" in capsys.readouterr().out
    row = json.loads((tmp_path / "py1" / "sample-2" / "row.json").read_text())
    assert row == {k: v for k, v in py1.to_pylist()[2].items()}


def test_a_silent_flight_computer_stops_the_campaign_and_keeps_what_flew(tmp_path, capsys):
    import json

    f = tmp_path / "mc.toml"
    f.write_text(MC_FILE)
    port = _free_ports(2)
    code = main(["monte-carlo", "--runs", "4", "--config", str(f), "--workers", "2", "--sil", f"127.0.0.1:{port}",
                 "--sil-timeout", "0.3", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 1, err
    assert "no flight computer said hello" in err and "one client per worker" in err and "--resume" in err
    assert len(err.strip().splitlines()) == 1
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["complete"] is False and summary["stop_reason"].startswith("LinkError: ")
    assert not (tmp_path / "o" / "results.parquet").exists()  # no row says "diverged" for a silent link
    code = main(["monte-carlo", "--runs", "4", "--config", str(f), "--workers", "1", "--sil", f"127.0.0.1:{port}",
                 "--sil-timeout", "0.3", "--sil-client", "false", "--out", str(tmp_path / "o2")])
    err = capsys.readouterr().err
    assert code == 1 and "client 0 exited with code 1" in err


@pytest.mark.parametrize("extra, config, message", [
    (["--sil-client", "x"], "", "--sil-client needs --sil"),
    (["--sil-timeout", "1"], "", "--sil-timeout needs --sil"),
    (["--sil", "127.0.0.1:0"], "", "needs a fixed port"),
    (["--sil", "127.0.0.1:65535", "--workers", "2"], "", "needs a fixed port"),
    (["--sil", "127.0.0.1:5600", "--scheduler", "tcp://127.0.0.1:1"], "", "local workers"),
    (["--sil", "127.0.0.1:5600", "--sil-client", "'unclosed"], "", "--sil-client"),
    (["--sil", "127.0.0.1:5600"], '[controller]\nsil_mode = "realtime"\n', "lockstep"),
    (["--sil", "127.0.0.1:5600"], '[[dispersion]]\nparameter = "controller.kp"\ndistribution = "uniform"\n'
                                  'low = 10.0\nhigh = 14.0\n', "controller.type = 'external' does not read it"),
])
def test_bad_campaign_sil_flags_are_one_line_errors(extra, config, message, tmp_path, capsys):
    args = ["monte-carlo", "--runs", "2", "--out", str(tmp_path / "o")]
    if config:
        f = tmp_path / "c.toml"
        f.write_text(config)
        args += ["--config", str(f)]
    assert main(args + extra) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err


def test_a_flight_computer_that_goes_silent_stops_a_robustness_set_and_keeps_the_cases_before(tmp_path, capsys):
    # The client flies one flight and exits (no --serve): the first case is flown and scored as
    # usual, the second finds no flight computer and stops the set there (exit 1, one line), the
    # rest are not flown (each would wait for the same silent link); robustness.json says so.
    import json

    port = _free_ports(1)
    f = tmp_path / "set.toml"
    f.write_text(f'[controller]\ntype = "external"\nsil_address = "127.0.0.1:{port}"\nsil_timeout_s = 0.5\n'
                 '[simulation]\nduration_s = 7.0\n')
    proc = subprocess.Popen([*PY_CLIENT, f"127.0.0.1:{port}"])
    try:
        code = main(["robustness", "--config", str(f), "--cases", "paper", "--no-recordings", "--out", str(tmp_path / "o")])
    finally:
        proc.kill()
        proc.wait()
    err = capsys.readouterr().err
    assert code == 1 and len(err.strip().splitlines()) == 1 and "no flight computer said hello" in err, err
    data = json.loads((tmp_path / "o" / "robustness.json").read_text())
    assert data["complete"] is False and data["stop_reason"].startswith("LinkError: ")
    first, second = data["cases"][:2]
    assert first["error"] is None and "metrics" in first  # flown before the link went silent
    assert second["error"].startswith("LinkError: ")
    assert len(data["cases"]) == 2


# -- protocol version 2: the session packet, the thrust's owner, the last packet ---------------------


def _raw_flight(scenario, reply, *, collect=None):
    """Fly ``scenario`` against a raw client in a thread: it says hello, keeps the session packet,
    and answers each state packet with ``reply(fields) -> command fields after the frame``; every
    packet it received is appended to ``collect`` as ``(kind, fields)``. Returns the trace (or the
    exception's trace) and the packets."""
    flight, port, _ = _flight_and_port(scenario)
    got = [] if collect is None else collect
    six = scenario.sim.dof == 6
    names, layout = ((sil.STATE6_FIELDS, sil.STATE6) if six else (sil.STATE_FIELDS, sil.STATE))

    def client():
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.settimeout(5.0)
        bench = ("127.0.0.1", port)
        sock.sendto(sil.COMMAND.pack(sil.COMMAND_MAGIC, sil.HELLO, 0, 0.0, 0.0, 0.0, math.nan), bench)
        while True:
            try:
                data, _ = sock.recvfrom(65536)
            except socket.timeout:
                return
            if len(data) == sil.SESSION.size:
                got.append(("session", dict(zip([n for n, _, _ in sil.SESSION_FIELDS], sil.SESSION.unpack(data)))))
                continue
            fields = dict(zip([n for n, _, _ in names], layout.unpack(data)))
            got.append(("state", fields))
            if fields["flags"] & sil.END_OF_FLIGHT:
                return
            sock.sendto(sil.COMMAND.pack(sil.COMMAND_MAGIC, 0, fields["frame"], *reply(fields)), bench)

    th = threading.Thread(target=client, daemon=True)
    th.start()
    try:
        tr = flight.run()
    except SimulationDiverged as exc:
        tr = exc.trace
    th.join(10)
    return tr, got


def test_the_session_packet_describes_the_flight_and_each_flight_has_its_own_identity():
    s = _external().with_values({"simulation.duration_s": 0.2, "command.step_time_s": 0.1})
    ids = []
    for scenario, dof, state_size in ((s, 2, 88), (s.with_values({"simulation.dof": 6}), 6, 208)):
        tr, got = _raw_flight(scenario, lambda f: (0.0, 0.0, 0.0, math.nan))
        kinds = [k for k, _ in got]
        assert kinds[0] == "session" and kinds.count("session") == 1 and kinds[-1] == "state"
        session = got[0][1]
        assert session["magic"] == sil.SESSION_MAGIC and session["version"] == sil.PROTOCOL_VERSION == 2
        assert session["dof"] == dof and (sil.STATE6 if dof == 6 else sil.STATE).size == state_size
        assert session["frames"] == scenario.sim.n_samples == len(tr.t_s) == 201
        assert session["control_period_s"] == scenario.sim.control_period_s
        assert session["physics_dt_s"] == scenario.sim.physics_dt_s
        assert session["duration_s"] == scenario.sim.duration_s and session["throttle"] == 0
        ids.append(session["flight_id"])
        # the last packet: end of flight (completed), the frames exchanged, the last frame's time, no state
        last = got[-1][1]
        assert last["flags"] == sil.END_OF_FLIGHT and last["frame"] == len(tr.t_s)
        assert last["t_s"] == tr.t_s[-1] and all(math.isnan(v) for k, v in last.items()
                                                  if k not in ("magic", "flags", "frame", "t_s"))
    assert ids[0] != ids[1] and 0 not in ids


def test_a_zero_filled_reply_never_turns_the_engine_off_it_stops_the_flight_with_the_reason(tmp_path):
    # A finite thrust_n while the bench's throttle law owns the thrust: counted and refused at the
    # first frame, one line; the partial metrics.json keeps the link's statistics.
    tr, got = _raw_flight(_external(), lambda f: (0.0, 0.0, 0.0, 0.0))
    assert not tr.complete and "sets thrust_n = 0.0" in tr.stop_reason and "flight-computer" in tr.stop_reason
    assert tr.events["sil_link"]["rejected"] == {"thrust_n set while the bench owns the throttle": 1}
    last = got[-1][1]
    assert last["flags"] == sil.END_OF_FLIGHT | sil.STOPPED_EARLY and last["frame"] == 0
    assert np.all(tr.thrust_n == tr.scenario.vehicle.thrust_n)  # never applied


def test_the_partial_metrics_of_a_stopped_sil_flight_keep_the_link_statistics(tmp_path, capsys):
    out = tmp_path / "o"
    code = main(["flight-test", "--sil", "127.0.0.1:0", "--sil-timeout", "0.3", "--duration", "2", "--out", str(out),
                 "--no-plots"])
    assert code == 1
    import json

    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["complete"] is False and metrics["sil_link"]["frames"] == 0
    assert set(metrics["sil_link"]) >= {"frames", "rejected", "round_trip_mean_s", "round_trip_max_s"}


def test_a_flight_that_hands_the_throttle_to_the_flight_computer_flies_its_thrust_within_the_limits():
    s = _external().with_values({"engine.throttle": "flight-computer", "engine.min_thrust_n": 10000.0,
                                 "engine.max_thrust_n": 40000.0, "simulation.duration_s": 0.3,
                                 "command.step_time_s": 0.1})
    wanted = {0: 20000.0, 1: 5000.0, 2: 90000.0}
    tr, got = _raw_flight(s, lambda f: (0.0, 0.0, 0.0, wanted.get(f["frame"] % 3)))
    assert tr.complete and got[0][1]["throttle"] == 1
    assert got[0][1]["min_thrust_n"] == 10000.0 and got[0][1]["max_thrust_n"] == 40000.0
    # each reply's thrust over its own period, clamped to [min, max]: 20 kN, 10 kN, 40 kN, ...
    expect = [{0: 20000.0, 1: 10000.0, 2: 40000.0}[k % 3] for k in range(len(tr.t_s))]
    np.testing.assert_array_equal(tr.thrust_n, expect)
    # NaN is not a thrust when the flight computer owns it: rejected, the bench waits for a valid reply
    s2 = s.with_values({"controller.sil_timeout_s": 0.3})
    tr2, _ = _raw_flight(s2, lambda f: (0.0, 0.0, 0.0, math.nan))
    assert not tr2.complete and tr2.events["sil_link"]["rejected"]["non-finite command"] == 1


def test_the_flight_computers_throttle_needs_an_external_flight_computer(capsys, tmp_path):
    assert main(["flight-test", "--set", "engine.throttle='flight-computer'", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "engine.throttle = 'flight-computer'" in err and "controller.type = 'external'" in err


def test_a_version_1_client_is_refused_with_one_line():
    flight, port, _ = _flight_and_port(_external(timeout_s=2.0))
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.sendto(struct.pack("<IIQdddd", 0x4D504243, sil.HELLO, 0, 0.0, 0.0, 0.0, math.nan), ("127.0.0.1", port))
    with pytest.raises(SimulationDiverged, match="speaks protocol version 1; this bench speaks version 2"):
        flight.run()
