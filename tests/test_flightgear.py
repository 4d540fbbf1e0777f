"""The FlightGear link without FlightGear: packet layout against an independent decoder, field
values and units, pacing on loopback, error handling, the fgfs command and the aircraft files."""

from __future__ import annotations

import math
import socket
import struct

import numpy as np
import pytest

from mpbft_mj.cli import main
from mpbft_mj.errors import ConfigError
from mpbft_mj.config import Scenario
from mpbft_mj.sinks import flightgear as fg

from conftest import drain_packets, scenario_with, udp_receiver

fdm_v24 = pytest.importorskip("flightgear_python.fdm_v24", reason="flightgear-python (test extra) not installed")

FT = 1 / 0.3048


def test_packet_is_408_bytes_version_24_and_the_documented_struct():
    assert fg.PACKET.size == 408 == fg.PACKET_SIZE
    assert struct.calcsize(">2I3d22fI4I36fI4fI3I9fIif10f") == 408
    assert fg.PACKET.format == ">2I3d22fI4I36fI4fI3I9fIif10f" or struct.Struct(fg.PACKET.format).size == 408
    pkt = fg.encode({})
    assert len(pkt) == 408 and struct.unpack(">I", pkt[:4])[0] == 24
    assert fdm_v24.fdm_struct.sizeof() == 408


def _sample(**kw):
    base = dict(t_s=3.0, theta_rad=math.radians(4.2), q_rad_s=math.radians(-1.5), altitude_m=1234.5,
                vz_m_s=-42.0, az_m_s2=3.0, u_rad=0.05, thrust_n=32000.0)
    base.update(kw)
    return fg.StreamSample(**base)


def test_every_field_we_set_decodes_with_the_right_value_and_unit_in_an_independent_decoder():
    s = Scenario()
    smp = _sample()
    pkt = fg.PacketBuilder(s).packet(smp, wall_time_s=1_700_000_000)
    d = fdm_v24.fdm_struct.parse(pkt)  # flightgear-python's construct-based v24 structure
    f32 = lambda x: float(np.float32(x))  # noqa: E731  (float fields travel as float32)
    site = s.site
    assert d.version == 24
    assert d.lat_rad == pytest.approx(math.radians(site.latitude_deg), abs=1e-12)
    assert d.lon_rad == pytest.approx(math.radians(site.longitude_deg), abs=1e-12)
    assert d.alt_m == pytest.approx(site.elevation_m + 1234.5, abs=1e-9)  # MSL, metres
    assert d.agl_m == f32(1234.5)
    assert d.theta_rad == f32(math.radians(4.2)) and d.phi_rad == 0.0
    assert d.psi_rad == f32(math.radians(site.heading_deg))
    assert d.thetadot_rad_per_s == f32(math.radians(-1.5))
    assert d.climb_rate_ft_per_s == pytest.approx(-42.0 * FT, rel=1e-6)  # ft/s
    assert d.v_down_ft_per_s == pytest.approx(42.0 * FT, rel=1e-6)
    assert d.v_north_ft_per_s == 0.0 and d.v_east_ft_per_s == 0.0
    # body frame (x fwd, z down) of a pitched vehicle falling straight down
    assert d.v_body_w == pytest.approx(math.cos(math.radians(4.2)) * 42.0 * FT, rel=1e-6)
    assert d.v_body_u == pytest.approx(-math.sin(math.radians(4.2)) * 42.0 * FT, rel=1e-6)
    # accelerometer: (3 m/s^2 up + g) along body -z
    assert d.A_Z_pilot_ft_per_s_per_s == pytest.approx(-math.cos(math.radians(4.2)) * (3.0 + 9.81) * FT, rel=1e-6)
    from mpbft_mj.physics.atmosphere import density_kg_m3

    eas_kt = 42.0 * math.sqrt(density_kg_m3(site.elevation_m + 1234.5) / 1.225) * 3600 / 1852
    assert d.vcas == pytest.approx(eas_kt, rel=1e-6)  # knots
    assert d.num_engines == 1 and str(d.eng_state[0]) == "running"
    assert d.num_tanks == 0 and d.num_wheels == 0
    assert d.elevator == pytest.approx(0.05 / math.radians(s.controller.gimbal_limit_deg), rel=1e-6)
    assert d.visibility_m == 20000.0 and d.warp_s == 0 and d.cur_time_s == 1_700_000_000


def test_gimbal_command_is_normalised_and_clipped_and_engine_off_without_thrust():
    s = Scenario()
    d = fg.fields_for(_sample(u_rad=10.0, thrust_n=0.0), s)
    assert d["elevator_norm"] == 1.0 and d["eng_state"][0] == fg.ENGINE_OFF
    d = fg.fields_for(_sample(u_rad=-10.0), s)
    assert d["elevator_norm"] == -1.0


def test_own_decoder_round_trips_and_rejects_other_sizes():
    values = {"theta_rad": 0.25, "altitude_m": 1500.0, "eng_state": [2, 0, 0, 0]}
    d = fg.decode(fg.encode(values))
    assert d["theta_rad"] == pytest.approx(0.25) and d["altitude_m"] == 1500.0 and d["eng_state"][0] == 2
    with pytest.raises(ValueError, match="408"):
        fg.decode(b"\0" * 407)
    with pytest.raises(ConfigError, match="unknown"):
        fg.encode({"theta": 1.0})


def test_packet_fields_follow_the_flight(tmp_path):
    # A 2 s flight streamed unpaced to a loopback receiver: one packet per 20 ms of simulated time,
    # each saying what the trace says at that sample.
    from mpbft_mj.runner import run_flight_test

    rx, port = udp_receiver()
    s = scenario_with(simulation={"duration_s": 2.0})
    stream = fg.FlightGearStream(f"127.0.0.1:{port}", s, realtime_factor=None)
    outcome = run_flight_test(s, tmp_path, plots=False, flightgear=stream)
    stream.close()
    packets = drain_packets(rx)
    assert len(packets) == stream.stats.packets_sent == 100
    tr = outcome.trace
    for j, p in enumerate(packets):
        i = 20 * j + 19  # sent after the step that ends the 20th control period
        assert p["theta_rad"] == pytest.approx(tr.theta_rad[i], abs=1e-7)
        assert p["altitude_m"] == pytest.approx(tr.altitude_m[i] + s.site.elevation_m, abs=1e-9)


def test_no_listener_never_stops_the_stream():
    free = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    free.bind(("127.0.0.1", 0))
    port = free.getsockname()[1]
    free.close()  # nobody listens: the kernel answers with ICMP port unreachable
    stream = fg.FlightGearStream(f"127.0.0.1:{port}", Scenario(), realtime_factor=None)
    for k in range(200):
        stream.send(_sample(t_s=k * 0.02))
    stream.close()
    assert stream.stats.packets_sent == 200


@pytest.mark.parametrize("addr, needle", [
    ("no-such-host.invalid:5502", "cannot resolve"),
    ("127.0.0.1:70000", "outside 1-65535"),
    ("127.0.0.1:abc", "not a number"),
])
def test_bad_host_or_port_is_a_one_line_error(tmp_path, capsys, addr, needle):
    code = main(["flight-test", "--flightgear", addr, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_realtime_factor_must_be_positive(capsys):
    with pytest.raises(SystemExit) as info:
        main(["flight-test", "--flightgear", "--realtime-factor", "-1"])
    assert info.value.code == 2


class _FakeClock:
    """A wall clock that moves only when slept on or spun on (each read advances it by ``tick``)."""

    def __init__(self, t0: float = 100.0, tick: float = 1e-5, oversleep: float = 0.0) -> None:
        self.t, self.tick, self.oversleep = t0, tick, oversleep
        self.sleeps: list[float] = []

    def __call__(self) -> float:
        self.t += self.tick
        return self.t

    def sleep(self, s: float) -> None:
        self.sleeps.append(s)
        self.t += s + self.oversleep


def test_pacer_deadlines_are_absolute_on_an_injected_clock():
    clock = _FakeClock()
    pacer = fg.Pacer(realtime_factor=4.0, clock=clock, sleep=clock.sleep, realtime_priority=False)
    t0 = pacer.wait_until(0.0)
    deadlines = [pacer.wait_until(0.02 * k) for k in range(1, 21)]
    # deadline k is t0 + k * 20 ms / 4, computed from the start, not from the previous wait
    np.testing.assert_allclose(np.array(deadlines) - t0, 0.005 * np.arange(1, 21), rtol=0, atol=1e-12)
    # it sleeps to within spin_s of each deadline and spins the rest: never past the deadline
    assert all(s <= 0.005 - pacer.spin_s + 1e-12 for s in clock.sleeps) and len(clock.sleeps) == 20
    assert clock.t >= deadlines[-1] and clock.t - deadlines[-1] < 2 * clock.tick


def test_pacer_a_late_packet_does_not_shift_the_next_deadlines():
    clock = _FakeClock()
    pacer = fg.Pacer(realtime_factor=1.0, clock=clock, sleep=clock.sleep, realtime_priority=False)
    t0 = pacer.wait_until(0.0)
    pacer.wait_until(0.02)
    clock.t += 0.05  # the simulation stalls for 50 ms: packets 2 and 3 are late
    late = [pacer.wait_until(0.02 * k) for k in (2, 3)]
    assert late == [pytest.approx(t0 + 0.04, abs=1e-12), pytest.approx(t0 + 0.06, abs=1e-12)]
    assert len(clock.sleeps) == 1  # no sleep for a deadline already past
    # packet 4 is due on its own slot again (t0 + 80 ms), not 20 ms after the late ones
    assert pacer.wait_until(0.08) == pytest.approx(t0 + 0.08, abs=1e-12)


def test_pacer_oversleep_is_absorbed_by_the_spin_window():
    # A sleep that wakes 0.5 ms late still meets the deadline when the spin window is 1 ms.
    clock = _FakeClock(oversleep=0.0005)
    pacer = fg.Pacer(realtime_factor=1.0, clock=clock, sleep=clock.sleep, realtime_priority=False)
    t0 = pacer.wait_until(0.0)
    for k in range(1, 11):
        d = pacer.wait_until(0.02 * k)
        assert d == pytest.approx(t0 + 0.02 * k, abs=1e-12)
        assert clock.t - d < 2 * clock.tick  # left the spin right at the deadline


def test_pacer_unpaced_never_waits():
    clock = _FakeClock()
    pacer = fg.Pacer(realtime_factor=None, clock=clock, sleep=clock.sleep)
    for k in range(5):
        pacer.wait_until(k * 10.0)
    assert clock.sleeps == [] and pacer.priority == "normal"


def test_stream_to_loopback_binds_to_loopback_only():
    stream = fg.FlightGearStream("127.0.0.1:5502", Scenario(), realtime_factor=None)
    try:
        assert stream.sock.getsockname()[0] == "127.0.0.1"
    finally:
        stream.close()


@pytest.mark.realtime
def test_loopback_rate_is_50_hz_with_low_jitter_and_no_drift():
    # Wall-clock figures: run by `make test-realtime` (and measured by `mpbft bench`), not by
    # `make test`, whose machine is shared. 10.5 s of paced sending to a loopback receiver that
    # timestamps each arrival.
    t = fg.loopback_timing(Scenario(), seconds=10.5)
    assert t["received"] == t["sent"] == 526 and t["seconds"] >= 10.0
    assert t["rate_hz"] == pytest.approx(50.0, rel=0.01)
    assert t["interval_jitter_std_ms"] < 2.0
    # no cumulative drift: the last arrival is within 5 ms of its absolute slot
    assert abs(t["final_drift_ms"]) < 5.0


def test_flightgear_command_names_our_aircraft_and_the_socket(capsys):
    assert main(["flightgear-command", "--port", "5600"]) == 0
    out, err = capsys.readouterr()
    assert "--fdm=null" in out and "--native-fdm=socket,in,50,,5600,udp" in out
    assert "--aircraft=mpbft-rocket" in out and "--fg-aircraft=" in out and "assets/flightgear" in out
    s = Scenario()
    assert f"--lat={s.site.latitude_deg:.6f}" in out and "--timeofday=noon" in out
    assert "2020.3" in err


def test_committed_aircraft_is_what_the_generator_makes_from_the_mjcf(tmp_path):
    from mpbft_mj.assets import asset_path
    from mpbft_mj.physics.model import build, vehicle_drawing
    from mpbft_mj.sinks.fg_model import write_aircraft

    files = write_aircraft(Scenario(), tmp_path, vehicle_drawing(build(Scenario())))
    for key, path in files.items():
        committed = asset_path("flightgear", *path.relative_to(tmp_path).parts)
        assert committed.read_text() == path.read_text(), f"{committed} is stale: run `mpbft flightgear-model`"


def test_aircraft_mesh_matches_the_mjcf_geometry():
    # The AC3D vertices, mapped back to the MuJoCo body frame, span the compiled geoms.
    from mpbft_mj.physics.model import build, vehicle_drawing, vehicle_shapes
    from mpbft_mj.sinks.fg_model import ac3d_text

    s = Scenario()
    r = build(s)
    text = ac3d_text(vehicle_drawing(r))
    objects = {}
    name = None
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if line.startswith("name "):
            name = line.split('"')[1]
        if line.startswith("numvert") and name:
            n = int(line.split()[1])
            objects[name] = np.array([[float(x) for x in lines[i + 1 + j].split()] for j in range(n)])
    shapes = {sh.name: sh for sh in vehicle_shapes(r)}
    assert set(objects) == set(shapes)
    ac = objects["body"]
    body = np.column_stack([-ac[:, 0], ac[:, 2], ac[:, 1]])  # inverse of body_to_ac
    sh = shapes["body"]
    assert body[:, 2].min() == pytest.approx(sh.pos_m[2] - sh.size_m[1], abs=1e-4)
    assert body[:, 2].max() == pytest.approx(sh.pos_m[2] + sh.size_m[1], abs=1e-4)
    assert np.hypot(body[:, 0], body[:, 1]).max() == pytest.approx(sh.size_m[0], abs=1e-4)
    noz = objects["nozzle"]
    assert noz[:, 1].max() < 0  # the nozzle hangs below the CoM (FlightGear z up = AC y)


def test_replay_restreams_a_recording(tmp_path, capsys):
    from mpbft_mj.runner import run_flight_test

    s = scenario_with(simulation={"duration_s": 1.0}, command={"step_time_s": 0.5})
    run_flight_test(s, tmp_path, plots=False)
    rx, port = udp_receiver()
    assert main(["replay", str(tmp_path / "run.rrd"), "--flightgear", f"127.0.0.1:{port}", "--realtime-factor", "20"]) == 0
    got = drain_packets(rx)
    assert len(got) == 51  # t = 0, 0.02, ..., 1.0 s
    assert "51 packets" in capsys.readouterr().out
    assert got[-1]["theta_rad"] == pytest.approx(np.float32(np.radians(np.loadtxt(tmp_path / "trace.csv", delimiter=",", skiprows=1)[-1, 1])))


@pytest.mark.parametrize("heading_deg", [0.0, 90.0, 233.0])
def test_a_6dof_flights_drift_moves_the_packets_position_along_the_sites_heading(heading_deg):
    # Downrange x runs along the site's heading, crossrange y to its left (world y): on a sphere of
    # WGS-84's mean radius, latitude moves by north / R and longitude by east / (R cos(lat)); the
    # independent decoder reads the packet back. A planar sample (x = y = 0) stays on the pad.
    s = Scenario().with_values({"site.heading_deg": heading_deg})
    b = fg.PacketBuilder(s)
    x, y = 800.0, 300.0
    d = fdm_v24.fdm_struct.parse(b.packet(_sample(x_m=x, y_m=y)))
    h = math.radians(heading_deg)
    north, east = x * math.cos(h) + y * math.sin(h), x * math.sin(h) - y * math.cos(h)
    lat0, lon0 = math.radians(s.site.latitude_deg), math.radians(s.site.longitude_deg)
    assert d.lat_rad == pytest.approx(lat0 + north / fg.EARTH_RADIUS_M, abs=1e-12)
    assert d.lon_rad == pytest.approx(lon0 + east / (fg.EARTH_RADIUS_M * math.cos(lat0)), abs=1e-12)
    # the distance on the ground is the drift's, whatever the heading
    dist = math.hypot((d.lat_rad - lat0) * fg.EARTH_RADIUS_M,
                      (d.lon_rad - lon0) * fg.EARTH_RADIUS_M * math.cos(lat0))
    assert dist == pytest.approx(math.hypot(x, y), rel=1e-9)
    pad = fdm_v24.fdm_struct.parse(b.packet(_sample()))
    assert pad.lat_rad == pytest.approx(lat0, abs=1e-15) and pad.lon_rad == pytest.approx(lon0, abs=1e-15)


# -- a 6-DOF flight's attitude: heading and roll --------------------------------------------------


def _sim_rotation(theta, psi, phi):
    """The package's body-to-world rotation R = Ry(-theta) Rx(psi) Rz(phi), by scipy (intrinsic)."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler("YXZ", [-theta, psi, phi])


def _sim_to_ned(v, heading_rad):
    """A vector in the simulation's world axes (x downrange, y left, z up) in NED."""
    x, y, z = v
    return np.array([x * math.cos(heading_rad) + y * math.sin(heading_rad),
                     x * math.sin(heading_rad) - y * math.cos(heading_rad), -z])


@pytest.mark.parametrize("heading_deg", [0.0, 90.0, 233.0])
@pytest.mark.parametrize("angles_deg", [(4.2, 0.0, 0.0), (10.0, -7.0, 25.0), (-30.0, 12.0, -140.0), (3.0, 45.0, 80.0)])
def test_a_6dof_attitude_decodes_to_the_same_body_axes_in_ned(heading_deg, angles_deg):
    """Independent of the packet's matrix algebra: scipy turns the decoded phi, theta, psi (FlightGear's
    Z-Y-X Euler angles of x forward, y right, z down) into body axes in NED, and the simulation's
    attitude into its axes in NED; FlightGear's body x is the vehicle's x, its z the vehicle's down
    axis (-z). The body velocity and the specific force decode back to the NED vectors sent."""
    from scipy.spatial.transform import Rotation

    theta, psi, phi = (math.radians(a) for a in angles_deg)
    h = math.radians(heading_deg)
    s = Scenario().with_values({"site.heading_deg": heading_deg})
    smp = _sample(theta_rad=theta, psi_rad=psi, phi_rad=phi, vx_m_s=12.0, vy_m_s=-5.0, ax_m_s2=0.7, ay_m_s2=-0.3)
    d = fdm_v24.fdm_struct.parse(fg.PacketBuilder(s).packet(smp))
    fg_axes = Rotation.from_euler("ZYX", [d.psi_rad, d.theta_rad, d.phi_rad]).as_matrix()  # body -> NED
    sim_axes = _sim_rotation(theta, psi, phi).as_matrix()  # body -> sim world
    tol = 2e-6  # the packet's float32 angles
    assert fg_axes[:, 0] == pytest.approx(_sim_to_ned(sim_axes[:, 0], h), abs=tol)
    assert fg_axes[:, 2] == pytest.approx(_sim_to_ned(-sim_axes[:, 2], h), abs=tol)
    v_ned = _sim_to_ned((12.0, -5.0, smp.vz_m_s), h)
    assert [d.v_north_ft_per_s, d.v_east_ft_per_s, d.v_down_ft_per_s] == pytest.approx(v_ned * FT, rel=1e-6)
    body_v = np.array([d.v_body_u, d.v_body_v, d.v_body_w])
    assert fg_axes @ body_v == pytest.approx(v_ned * FT, abs=1e-4)
    f = np.array([d.A_X_pilot_ft_per_s_per_s, d.A_Y_pilot_ft_per_s_per_s, d.A_Z_pilot_ft_per_s_per_s])
    a_ned = _sim_to_ned((0.7, -0.3, smp.az_m_s2), h) - np.array([0.0, 0.0, s.sim.gravity_m_s2])
    assert fg_axes @ f == pytest.approx(a_ned * FT, abs=1e-4)


def test_a_6dof_sample_in_the_pitch_plane_sends_the_planar_packet():
    s = Scenario().with_values({"site.heading_deg": 233.0})
    b = fg.PacketBuilder(s)
    planar = fdm_v24.fdm_struct.parse(b.packet(_sample()))
    six = fdm_v24.fdm_struct.parse(b.packet(_sample(x_m=1e-9)))  # through the 6-DOF path, in the plane
    for name in ("phi_rad", "theta_rad", "psi_rad", "phidot_rad_per_s", "thetadot_rad_per_s", "psidot_rad_per_s",
                 "v_body_u", "v_body_v", "v_body_w", "A_X_pilot_ft_per_s_per_s", "A_Z_pilot_ft_per_s_per_s",
                 "v_down_ft_per_s", "vcas", "elevator", "rudder"):
        assert getattr(six, name) == pytest.approx(getattr(planar, name), abs=1e-6), name


def test_the_euler_rates_sent_are_the_rates_of_the_euler_angles_sent():
    """Z-Y-X kinematics against a finite difference: the attitude turned for a short time at the
    body rates (in the simulation's body axes), both ends sent, their angles differenced."""
    from scipy.spatial.transform import Rotation

    s = Scenario().with_values({"site.heading_deg": 40.0})
    b = fg.PacketBuilder(s)
    theta, psi, phi = math.radians(15.0), math.radians(-8.0), math.radians(50.0)
    wx, wy, wz = 0.3, -0.2, 0.5  # body rates about the simulation's body x, y, z
    dt = 1e-6
    r0 = _sim_rotation(theta, psi, phi)
    r1 = r0 * Rotation.from_rotvec(np.array([wx, wy, wz]) * dt)

    def euler_of(r):
        m = r.as_matrix()  # the package's (pitch, yaw, roll) of R = Ry(-theta) Rx(psi) Rz(phi)
        return math.atan2(-m[0, 2], m[2, 2]), math.asin(-m[1, 2]), math.atan2(m[1, 0], m[1, 1])

    def fg_angles(r, rates=(0.0, 0.0, 0.0)):
        th, ps, ph = euler_of(r)
        smp = _sample(theta_rad=th, psi_rad=ps, phi_rad=ph, q_rad_s=-rates[1], yaw_rate_rad_s=rates[0],
                      roll_rate_rad_s=rates[2])
        m = b.body_to_ned(th, ps, ph)  # in float64: the packet's float32 angles are too coarse to difference
        angles = np.array([math.atan2(m[2, 1], m[2, 2]), math.asin(-m[2, 0]), math.atan2(m[1, 0], m[0, 0])])
        return angles, fdm_v24.fdm_struct.parse(b.packet(smp))

    a0, d = fg_angles(r0, (wx, wy, wz))
    a1, _ = fg_angles(r1)
    rates = (a1 - a0) / dt
    assert [d.phidot_rad_per_s, d.thetadot_rad_per_s, d.psidot_rad_per_s] == pytest.approx(rates, abs=2e-5)
    assert abs(d.phi_rad - a0[0]) < 1e-6 and abs(d.theta_rad - a0[1]) < 1e-6


def test_a_6dof_yaw_gimbal_is_sent_as_the_rudder_and_the_model_turns_the_nozzle_by_it(tmp_path):
    s = Scenario()
    d = fdm_v24.fdm_struct.parse(fg.PacketBuilder(s).packet(_sample(u_yaw_rad=math.radians(2.0))))
    assert d.rudder == pytest.approx(2.0 / s.controller.gimbal_limit_deg, rel=1e-6)
    from mpbft_mj.physics.model import build, vehicle_drawing
    from mpbft_mj.sinks.fg_model import model_xml

    xml = model_xml(s, vehicle_drawing(build(s)))
    assert "surface-positions/rudder-pos-norm" in xml and "surface-positions/elevator-pos-norm" in xml
