"""FlightGear's native-FDM link: the FGNetFDM v24 packet, a paced UDP stream, the fgfs command line.

The packet layout is declared once, in :data:`FIELDS`, from FlightGear 2020.3's
``src/Network/net_fdm.hxx`` (version 24): 408 bytes, network (big-endian) byte order. FlightGear
drops any datagram of another size without a word, so the size is checked at import.

Frames: FlightGear's body frame is x forward, y right, z down, with Euler angles phi/theta/psi
(roll, pitch, heading). The rocket's FlightGear model stands along the body's up axis, so
``theta = 0`` is the vehicle vertical, as in the simulation, and the simulation's pitch (positive
nose-up, about the vehicle's right) is FlightGear's theta with the same sign. ``psi`` is the site's
heading: the direction of the simulation's x (downrange) axis.

A 6-DOF flight's attitude in full: the simulation's axes (x downrange, y to its left, z up) are
FlightGear's heading frame (x along the heading, y right, z down) turned half a turn about x,
``C = diag(1, -1, -1)``, for the world and for the body alike; so FlightGear's body-to-NED matrix is
``Rz(heading) C R C`` with ``R`` the simulation's body-to-world rotation, and phi, theta, psi are its
Z-Y-X Euler angles. Body velocity and specific force are that matrix's transpose applied to the NED
vectors; the Euler rates come from the body rates ``(p, q, r) = C omega`` by the Z-Y-X kinematics.
In the pitch plane all of this reduces to the planar packet (phi = 0, psi = heading).
"""

from __future__ import annotations

import ipaddress
import math
import os
import socket
import sys
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..config import Scenario, Site
from ..config.address import parse_host_port
from ..errors import ConfigError
# the packet's names, here too (the stream is the FlightGear link's one door)
from .fg_packet import (_EULER, _EULER_OFFSET, EARTH_RADIUS_M, ENGINE_CRANKING, ENGINE_OFF, ENGINE_RUNNING, FDM_VERSION,
                        FIELDS, FT_PER_M, KT_PER_M_S, PACKET, PACKET_SIZE, RHO0_KG_M3, SIX_DOF_CHANNELS,
                        TESTED_FLIGHTGEAR_VERSIONS, PacketBuilder, StreamSample, decode, encode, fields_for,
                        samples_from_arrays)

__all__ = [
    "decode", "EARTH_RADIUS_M", "encode", "ENGINE_CRANKING", "ENGINE_OFF", "ENGINE_RUNNING", "FDM_VERSION",
    "FIELDS", "fields_for", "FT_PER_M", "KT_PER_M_S", "PACKET", "PACKET_SIZE", "PacketBuilder", "RHO0_KG_M3",
    "samples_from_arrays", "SIX_DOF_CHANNELS", "StreamSample", "TESTED_FLIGHTGEAR_VERSIONS", "parse_address",
    "StreamStats", "Pacer", "FlightGearStream", "loopback_timing", "stream_live", "aircraft_dir", "fgfs_command"]


def parse_address(text: str, *, default_port: int = 5502) -> tuple[str, int]:
    """``HOST[:PORT]`` -> (resolved IPv4/IPv6 address, port). One-line ConfigError when bad."""
    host, port = parse_host_port(text, what="--flightgear", example="127.0.0.1:5502", default_port=default_port)
    try:
        info = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)
    except socket.gaierror as exc:
        raise ConfigError(f"--flightgear {text!r}: cannot resolve host {host!r} ({exc.strerror})") from None
    except (UnicodeError, ValueError, OSError) as exc:  # not a valid IDNA name, a NUL, too long...
        raise ConfigError(f"--flightgear {text!r}: {host!r} is not a valid host name ({exc})") from None
    return info[0][4][0], port


@dataclass
class StreamStats:
    """What the stream did: packets, late packets and the send-interval statistics (wall clock)."""

    packets_sent: int = 0
    send_errors: int = 0
    late_packets: int = 0
    late_threshold_s: float = 0.005
    intervals_s: list[float] = field(default_factory=list, repr=False)
    first_send_s: float | None = None
    last_send_s: float | None = None
    last_deadline_error_s: float = 0.0
    build_and_send_s: float = 0.0  # CPU-side cost of building and sending, pacing waits excluded

    def as_dict(self) -> dict[str, float | int | None]:
        iv = np.asarray(self.intervals_s)
        span = (self.last_send_s - self.first_send_s) if self.first_send_s is not None else 0.0
        return {
            "packets_sent": self.packets_sent,
            "send_errors": self.send_errors,
            "late_packets": self.late_packets,
            "mean_rate_hz": (len(iv) / span) if span > 0 else None,
            "interval_mean_ms": float(iv.mean() * 1e3) if iv.size else None,
            "interval_jitter_std_ms": float(iv.std() * 1e3) if iv.size else None,
            "interval_max_ms": float(iv.max() * 1e3) if iv.size else None,
            "final_deadline_error_ms": self.last_deadline_error_s * 1e3,
            "build_and_send_s": self.build_and_send_s,
        }

    def summary(self) -> str:
        d = self.as_dict()
        rate = "n/a" if d["mean_rate_hz"] is None else f"{d['mean_rate_hz']:.3f} Hz"
        jit = "n/a" if d["interval_jitter_std_ms"] is None else f"{d['interval_jitter_std_ms']:.3f} ms"
        return (f"FlightGear stream: {d['packets_sent']} packets, mean rate {rate}, interval jitter (std) {jit}, "
                f"{d['late_packets']} late (> {self.late_threshold_s * 1e3:g} ms), {d['send_errors']} send errors, "
                f"end drift {d['final_deadline_error_ms']:.3f} ms")


class Pacer:
    """Absolute deadlines: packet ``k`` is due at ``start + k * period / realtime_factor`` (wall
    clock), so an occasional late packet never shifts the ones after it (no drift).

    ``realtime_factor`` > 1 runs faster than real time; ``None`` disables pacing. The wait sleeps
    to within ``spin_s`` of the deadline and spins the rest (a sleep alone wakes up to a
    millisecond late). ``clock`` and ``sleep`` are injectable (seconds), so the deadline arithmetic
    can be tested exactly without a wall clock.

    With ``realtime_priority`` (the default) the waiting thread asks the kernel for real-time
    scheduling (``SCHED_FIFO``) while it waits and sends, and drops back afterwards, so that other
    work on a busy machine does not delay its wake-up; where that is not permitted it waits at
    normal priority (``priority`` says which it got).
    """

    def __init__(self, *, realtime_factor: float | None = 1.0, spin_s: float = 0.001,
                 clock: Callable[[], float] = time.perf_counter, sleep: Callable[[float], None] = time.sleep,
                 realtime_priority: bool = True) -> None:
        if realtime_factor is not None and not (math.isfinite(realtime_factor) and realtime_factor > 0):
            raise ConfigError(f"--realtime-factor {realtime_factor!r}: must be a positive number")
        self.factor = realtime_factor
        self.spin_s = spin_s
        self.clock, self.sleep = clock, sleep
        self.start_wall_s: float | None = None
        self.start_sim_s = 0.0
        self._want_rt = realtime_priority and realtime_factor is not None and hasattr(os, "sched_setscheduler")
        self.priority = "normal"

    def deadline(self, sim_t_s: float) -> float | None:
        """The wall-clock deadline of simulated time ``sim_t_s`` (None before the first wait or unpaced)."""
        if self.factor is None or self.start_wall_s is None:
            return None
        return self.start_wall_s + (sim_t_s - self.start_sim_s) / self.factor

    def wait_until(self, sim_t_s: float) -> float:
        """Block until the wall-clock deadline of simulated time ``sim_t_s``; returns the deadline
        (or now, unpaced, and on the first call, which starts the clock)."""
        clock = self.clock
        now = clock()
        if self.factor is None:
            return now
        if self.start_wall_s is None:
            self.start_wall_s, self.start_sim_s = now, sim_t_s
            return now
        deadline = self.start_wall_s + (sim_t_s - self.start_sim_s) / self.factor
        remaining = deadline - now
        if remaining > self.spin_s:
            self.sleep(remaining - self.spin_s)
        while clock() < deadline:  # the last millisecond: spin for sub-ms accuracy
            pass
        return deadline

    def __enter__(self) -> "Pacer":
        """Real-time scheduling for the wait and the send that follows it (see the class doc)."""
        if self._want_rt:
            try:
                self._saved = (os.sched_getscheduler(0), os.sched_getparam(0))
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(_RT_PRIORITY))
                self.priority = "realtime (SCHED_FIFO)"
            except (OSError, AttributeError):  # not permitted here: wait at normal priority from now on
                self._want_rt = False
        return self

    def __exit__(self, *exc: object) -> None:
        if self._want_rt:
            policy, param = self._saved
            os.sched_setscheduler(0, policy, param)


_RT_PRIORITY = 10  # low among real-time priorities: above every normal process, below the kernel's own


class FlightGearStream:
    """Sends one FGNetFDM packet per ``period_s`` of simulated time to FlightGear over UDP.

    Sending never blocks or stops the simulation: the socket is non-blocking, and a missing
    listener, an ICMP "port unreachable" or any transient send error is counted, not raised.
    """

    def __init__(self, address: str, scenario: Scenario, *, realtime_factor: float | None = 1.0,
                 period_s: float = 0.02) -> None:
        self.host, self.port = parse_address(address)
        self.scenario = scenario
        self.period_s = period_s
        family = socket.AF_INET6 if ":" in self.host else socket.AF_INET
        self.sock = socket.socket(family, socket.SOCK_DGRAM)
        if ipaddress.ip_address(self.host.split("%")[0]).is_loopback:
            # nothing leaves the machine: do not listen on every interface for the (ignored) replies
            self.sock.bind(("::1" if family == socket.AF_INET6 else "127.0.0.1", 0))
        self.sock.setblocking(False)
        self.pacer = Pacer(realtime_factor=realtime_factor)
        self.builder = PacketBuilder(scenario)
        self.stats = StreamStats()
        #: (wall time, sim time, theta_rad as sent in float32, altitude MSL m, elevator-pos-norm as
        #: sent in float32, i.e. the nozzle angle over the gimbal limit, phi_rad and psi_rad as sent),
        #: one per packet
        self.sent_log: list[tuple[float, float, float, float, float, float, float]] = []

    def send(self, sample: StreamSample) -> None:
        with self.pacer:
            deadline = self.pacer.wait_until(sample.t_s)
            t_build = time.perf_counter()
            packet = self.builder.packet(sample)
            now = time.perf_counter()
            try:
                self.sock.sendto(packet, (self.host, self.port))
            except OSError:  # ECONNREFUSED from an ICMP reply, ENOBUFS, EAGAIN...: count and go on
                self.stats.send_errors += 1
        st = self.stats
        st.build_and_send_s += time.perf_counter() - t_build
        st.packets_sent += 1
        if st.last_send_s is not None:
            st.intervals_s.append(now - st.last_send_s)
        else:
            st.first_send_s = now
        st.last_send_s = now
        if self.pacer.factor is not None:
            st.last_deadline_error_s = now - deadline
            if now - deadline > st.late_threshold_s:
                st.late_packets += 1
        phi, theta, psi = _EULER.unpack_from(packet, _EULER_OFFSET)
        self.sent_log.append((now, sample.t_s, theta, self.builder.elevation_m + sample.altitude_m,
                              float(np.float32(self.builder.nozzle_norm(sample.u_rad))), phi, psi))

    def close(self) -> None:
        self.sock.close()


_RECEIVER = r"""
import json, socket, struct, sys, time
n = int(sys.argv[1])
rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
rx.bind(("127.0.0.1", 0))
opt = getattr(socket, "SO_TIMESTAMPNS", 35 if sys.platform.startswith("linux") else None)
try:
    rx.setsockopt(socket.SOL_SOCKET, opt, 1)
    kernel = opt is not None
except (OSError, TypeError):
    kernel = False
print(rx.getsockname()[1], flush=True)
rx.settimeout(5.0)
stamps = []
try:
    while len(stamps) < n:
        if kernel:
            _d, anc, _f, _a = rx.recvmsg(1024, socket.CMSG_SPACE(16))
            st = [struct.unpack("qq", d[:16]) for lvl, typ, d in anc if lvl == socket.SOL_SOCKET and typ == opt]
            stamps.append(st[0][0] + st[0][1] * 1e-9 if st else time.time())
        else:
            rx.recv(1024)
            stamps.append(time.perf_counter())
        rx.settimeout(1.0)
except socket.timeout:
    pass
print(json.dumps({"kernel": kernel, "stamps": stamps}), flush=True)
"""


def loopback_timing(scenario: Scenario, *, seconds: float = 10.5) -> dict[str, float]:
    """Stream ``seconds`` of packets, paced at real time, to a receiver on 127.0.0.1 that stamps
    each arrival; return the receiver's rate, interval jitter and drift from the absolute slots.

    The receiver is a separate process (as FlightGear is), so it never holds this process's GIL
    when the pacer wakes, and it takes the kernel's arrival stamps where there are some (Linux
    ``SO_TIMESTAMPNS``): the figures measure the stream, not the receiver's own scheduling."""
    import json
    import subprocess

    stream_n = int(round(seconds / 0.02)) + 1
    rx = subprocess.Popen([sys.executable, "-c", _RECEIVER, str(stream_n)], stdout=subprocess.PIPE, text=True)
    stream = None
    try:
        port = int(rx.stdout.readline())
        stream = FlightGearStream(f"127.0.0.1:{port}", scenario, realtime_factor=1.0)
        n = int(round(seconds / stream.period_s)) + 1
        sample = StreamSample(0.0, 0.0, 0.0, 100.0, 0.0, 0.0, 0.0, 1.0)
        for k in range(n):
            stream.send(StreamSample(k * stream.period_s, *list(sample.__dict__.values())[1:]))
        got = json.loads(rx.stdout.readline() or "{}")
    finally:
        if stream is not None:
            stream.close()
        rx.kill()
        rx.wait()
    a = np.asarray(got.get("stamps", []))
    if len(a) < 2:
        return {"sent": n, "received": len(a)}
    iv = np.diff(a)
    drift = (a - a[0]) - stream.period_s * np.arange(len(a))
    return {
        "sent": n,
        "received": len(a),
        "seconds": float(a[-1] - a[0]),
        "rate_hz": float((len(a) - 1) / (a[-1] - a[0])),
        "interval_jitter_std_ms": float(iv.std() * 1e3),
        "interval_max_ms": float(iv.max() * 1e3),
        "final_drift_ms": float(drift[-1] * 1e3),
        "late_packets": stream.stats.late_packets,
        "priority": stream.pacer.priority,
        "arrival_stamps": "kernel (SO_TIMESTAMPNS)" if got.get("kernel") else "receiver process",
    }


def stream_live(stream: FlightGearStream, flight) -> Callable[[int, float], None]:
    """An ``on_sample(k, t)`` hook that sends a packet every ``stream.period_s`` of a running
    :class:`~mpbft_mj.engine.Flight` (after its step, with the newest recorded sample)."""
    every = max(1, int(round(stream.period_s / flight.scenario.sim.control_period_s)))

    def hook(k: int, _t: float) -> None:
        rows, rec = flight.newest()
        i = rows - 1  # the newest complete row
        if i < 0:
            return
        vz = rec["vz_m_s"][i]
        dt = flight.scenario.sim.control_period_s
        az = (vz - rec["vz_m_s"][i - 1]) / dt if i > 0 else 0.0
        extra = {}
        if "x_m" in rec:  # a 6-DOF flight: its whole attitude, drift and horizontal motion too
            extra = {f: float(rec[c][i]) for f, c in SIX_DOF_CHANNELS.items()}
            for a, v in (("ax_m_s2", "vx_m_s"), ("ay_m_s2", "vy_m_s")):
                extra[a] = (rec[v][i] - rec[v][i - 1]) / dt if i > 0 else 0.0
        stream.send(StreamSample(rec["t_s"][i], rec["theta_rad"][i], rec["q_rad_s"][i], rec["altitude_m"][i],
                                 vz, az, rec["nozzle_rad"][i], rec["thrust_n"][i], **extra))

    hook.every = every  # type: ignore[attr-defined]
    return hook


# --------------------------------------------------------------------------------------------
# the fgfs command line


def aircraft_dir() -> str:
    from ..assets import asset_path

    return str(asset_path("flightgear"))


def fgfs_command(scenario: Scenario, *, port: int = 5502, host: str = "", telnet_port: int | None = None,
                 time_of_day: str = "noon", headless_extras: bool = False) -> list[str]:
    """The ``fgfs`` arguments that show this scenario's flight from our stream."""
    site: Site = scenario.site
    alt_ft = (site.elevation_m + scenario.initial.altitude_m) * FT_PER_M
    cmd = [
        "fgfs",
        f"--fg-aircraft={aircraft_dir()}",
        "--aircraft=mpbft-rocket",
        "--fdm=null",
        f"--native-fdm=socket,in,50,{host},{port},udp",
        f"--lat={site.latitude_deg:.6f}",
        f"--lon={site.longitude_deg:.6f}",
        f"--altitude={alt_ft:.0f}",
        f"--heading={site.heading_deg % 360.0:.1f}",
        f"--timeofday={time_of_day}",
        "--disable-real-weather-fetch",
        "--disable-terrasync",
        "--disable-ai-traffic",
    ]
    if telnet_port is not None:
        cmd.append(f"--telnet=socket,bi,10,127.0.0.1,{telnet_port},tcp")
    if headless_extras:
        # Without a GPU, Mesa's llvmpipe crashes compiling FlightGear 2020.3's terrain shaders
        # (SIGSEGV in LLVM, seen under Xvfb): headless runs use the fixed-function pipeline.
        cmd += ["--disable-sound", "--disable-splash-screen", "--geometry=800x600",
                "--prop:/sim/rendering/shaders/quality-level=0", "--prop:/sim/rendering/shader-effects=false",
                "--prop:/sim/rendering/shaders/skydome=false"]
    return cmd
