"""Software in the loop: the flight computer as another process, over UDP, in lockstep.

The bench is the vehicle; the flight software (any language) is a UDP peer. The link is declared
once, here, as two tables of fields (:data:`STATE_FIELDS`, :data:`COMMAND_FIELDS`); the packets
are fixed little-endian C structs of those fields, versioned by their magic numbers (a new layout
gets new magics). Every float is an IEEE 754 double, so nothing is quantised on the wire.

Protocol (lockstep: deterministic; simulated time advances only on a reply):

1. The bench binds ``HOST:PORT`` (127.0.0.1 unless told otherwise) and waits for the first valid
   hello (a command packet with ``flags`` bit 1 set; a client repeats it until the first state
   packet comes); its sender is the flight computer from then on (as ArduPilot's JSON backend
   takes the first sender).
2. Each control period ``k`` the bench sends a state packet with ``frame = k`` (the measurement as
   the sensor model delivers it, and the commanded pitch) and waits for a command packet with
   ``frame = k``. Packets that are short, long, of another magic, from another sender, of another
   frame (stale, duplicate, out of order) or with a non-finite gimbal command are counted and
   dropped; the bench keeps waiting. No valid reply within the timeout ends the flight with that
   reason (partial results kept).
3. At the end the bench sends a state packet with ``flags`` bit 0 set (end of flight) and the
   client exits.

Real time (``[controller] sil_mode = "realtime"``): the bench sends frame ``k`` at wall time
``t0 + k T / factor`` and takes the reply that comes before the next frame is due; when none does,
the last command is held for that period (the trace's ``link_status`` says 2), and a reply that
comes after its period is counted late and dropped. Not deterministic: the wall clock decides.

The command's ``thrust_n`` is NaN to leave the thrust to the bench's throttle law (the reference
clients do so); ``gimbal_yaw_rad`` and ``roll_torque_n_m`` are for the 6-DOF vehicle (ignored for
the planar one).

The 6-DOF vehicle (``[simulation] dof = 6``) sends its own state layout (:data:`STATE6_FIELDS`,
magic ``0x4D505336``): the planar packet's fields in the same places, then yaw and roll with their
references, the attitude quaternion, the body rates and the horizontal position and velocity. The
command packet is the same; its three attitude fields are all flown (a non-finite one is rejected).
"""

from __future__ import annotations

import math
import select
import socket
import struct
import time
from dataclasses import dataclass, field

from .errors import ConfigError, LinkError

#: state packet, bench -> flight computer: (name, struct code, meaning)
STATE_FIELDS = (
    ("magic", "I", "0x4D504253 (bytes 53 42 50 4D), layout version 1"),
    ("flags", "I", "bit 0: end of flight (no reply expected)"),
    ("frame", "Q", "control period k, from 0"),
    ("t_s", "d", "simulation time of the sample, s"),
    ("theta_rad", "d", "pitch as the sensor model delivers it, rad (nose-up +)"),
    ("q_rad_s", "d", "pitch rate as the sensor model delivers it, rad/s"),
    ("reference_rad", "d", "commanded pitch at this sample, rad"),
    ("altitude_m", "d", "centre-of-mass height above the ground, m"),
    ("vz_m_s", "d", "vertical speed, m/s (up +)"),
    ("height_feet_m", "d", "height of the lowest contact point above the pad, m"),
    ("mass_kg", "d", "vehicle mass, kg"),
    ("thrust_n", "d", "engine thrust decided at the previous sample, N"),
)
#: 6-DOF state packet: the planar one's fields at the same offsets (its own magic), then the rest
#: of the 6-DOF measurement. The angles are those the built-in PID sees: each axis' reference plus
#: that axis' part of the attitude's deviation from the reference attitude (sensor model applied);
#: at small angles, the package's Euler angles (pitch about -y, then yaw about x, roll about z).
STATE6_FIELDS = (
    ("magic", "I", "0x4D505336 (bytes 36 53 50 4D), 6-DOF layout version 1"),
) + STATE_FIELDS[1:] + (
    ("psi_rad", "d", "yaw as the sensor model delivers it, rad (about body x)"),
    ("phi_rad", "d", "roll as the sensor model delivers it, rad (about the long axis, body z)"),
    ("psi_ref_rad", "d", "commanded yaw at this sample, rad"),
    ("phi_ref_rad", "d", "commanded roll at this sample, rad"),
    ("quat_w", "d", "attitude quaternion, body to world (x downrange, y left, z up), w first"),
    ("quat_x", "d", "attitude quaternion x"),
    ("quat_y", "d", "attitude quaternion y"),
    ("quat_z", "d", "attitude quaternion z"),
    ("omega_x_rad_s", "d", "body rate about x (the yaw rate) as the sensor model delivers it, rad/s"),
    ("omega_y_rad_s", "d", "body rate about y (minus the pitch rate), rad/s"),
    ("omega_z_rad_s", "d", "body rate about z (the roll rate), rad/s"),
    ("x_m", "d", "centre-of-mass downrange position, m"),
    ("y_m", "d", "centre-of-mass crossrange position, m (left +)"),
    ("vx_m_s", "d", "downrange velocity, m/s"),
    ("vy_m_s", "d", "crossrange velocity, m/s"),
)
#: command packet, flight computer -> bench
COMMAND_FIELDS = (
    ("magic", "I", "0x4D504243 (bytes 43 42 50 4D), layout version 1"),
    ("flags", "I", "bit 1 (value 2): hello (no state answered yet); 0 otherwise"),
    ("frame", "Q", "the frame of the state packet answered"),
    ("gimbal_pitch_rad", "d", "gimbal command u, rad (the actuator model delivers it)"),
    ("gimbal_yaw_rad", "d", "6-DOF: yaw gimbal command, rad (the actuator model delivers it); ignored planar"),
    ("roll_torque_n_m", "d", "6-DOF: roll torque, N m (clamped at the roll actuator's limit); ignored planar"),
    ("thrust_n", "d", "NaN: the bench's throttle law decides"),
)
STATE_MAGIC = 0x4D504253
STATE6_MAGIC = 0x4D505336
COMMAND_MAGIC = 0x4D504243
END_OF_FLIGHT = 1
HELLO = 2
STATE = struct.Struct("<" + "".join(code for _, code, _ in STATE_FIELDS))
STATE6 = struct.Struct("<" + "".join(code for _, code, _ in STATE6_FIELDS))
COMMAND = struct.Struct("<" + "".join(code for _, code, _ in COMMAND_FIELDS))


def parse_address(text: str) -> tuple[str, int]:
    """``HOST:PORT`` -> (host, port); a one-line ConfigError naming the bad value otherwise."""
    host, sep, port = str(text).rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ConfigError(f"--sil {text!r}: expected HOST:PORT, e.g. 127.0.0.1:5600 (port 0..65535)")
    return host, int(port)



def worker_addresses(address: str, workers: int) -> list[str]:
    """The addresses a campaign's local workers listen on, one flight computer each: worker ``j``
    (0-based) at ``PORT + j`` on the same host."""
    host, port = parse_address(address)
    if port == 0 or port + workers - 1 > 65535:
        raise ConfigError(f"--sil {address!r}: a campaign needs a fixed port with room for one per worker "
                          f"(1..{65536 - workers} for {workers} worker(s)), so that each client knows where to connect")
    return [f"{host}:{port + j}" for j in range(workers)]


class ClientProcesses:
    """``--sil-client CMD``: one flight-computer process per address, started before a campaign and
    stopped after it. ``{address}`` in ``CMD`` is replaced by the worker's ``HOST:PORT`` (without it
    the address is appended as the last argument). Each client's output goes to
    ``log_dir/sil-client-<j>.log``. A context manager; :meth:`describe` says how each one ended."""

    def __init__(self, command: str, addresses: list[str], log_dir) -> None:
        import shlex

        try:
            words = shlex.split(command)
        except ValueError as exc:
            raise ConfigError(f"--sil-client {command!r}: {exc}") from None
        if not words:
            raise ConfigError("--sil-client '': give the command that starts one flight computer, e.g. "
                              "'python scripts/sil/pid_client.py {address} --serve'")
        self.commands = [[w.replace("{address}", a) for w in words] if any("{address}" in w for w in words)
                         else words + [a] for a in addresses]
        self.log_dir = log_dir
        self.procs: list = []

    def __enter__(self) -> "ClientProcesses":
        import subprocess
        from pathlib import Path

        for j, argv in enumerate(self.commands):
            log = open(Path(self.log_dir) / f"sil-client-{j}.log", "wb")  # noqa: SIM115 - closed in __exit__
            try:
                proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
            except OSError as exc:
                log.close()
                self.__exit__(None, None, None)
                raise ConfigError(f"--sil-client: cannot start {argv[0]!r}: {exc.strerror or exc}") from None
            self.procs.append((proc, log))
        return self

    def describe(self) -> str:
        """How each client stands (for an error message): running, or its exit code."""
        parts = []
        for j, (proc, _) in enumerate(self.procs):
            code = proc.poll()
            parts.append(f"client {j} " + ("running" if code is None else f"exited with code {code}"))
        return ", ".join(parts)

    def __exit__(self, *exc) -> None:
        import subprocess

        for proc, _ in self.procs:
            if proc.poll() is None:
                proc.terminate()
        for proc, log in self.procs:
            try:
                proc.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            log.close()


@dataclass
class LinkStats:
    """What happened on the link (reported in metrics.json)."""

    frames: int = 0
    rejected: dict[str, int] = field(default_factory=dict)
    round_trip_s_total: float = 0.0
    round_trip_s_max: float = 0.0

    def reject(self, why: str) -> None:
        self.rejected[why] = self.rejected.get(why, 0) + 1

    answered: int | None = None  # real time: frames answered in their period
    late: int = 0  # real time: replies that came after their period (dropped)
    lost_in_time: int = 0  # real time: frames with no reply in their period (the command was held)

    def as_dict(self) -> dict:
        answered = self.frames if self.answered is None else self.answered
        mean = self.round_trip_s_total / answered if answered else None
        out = {"frames": self.frames, "rejected": dict(self.rejected), "round_trip_mean_s": mean,
               "round_trip_max_s": self.round_trip_s_max if answered else None}
        if self.answered is not None:
            out.update({"answered_in_time": self.answered, "held_for_no_reply": self.lost_in_time,
                        "late_replies": self.late})
        return out


class LockstepLink:
    """The bench's end of the link: bind, learn the peer from its hello, then one exchange per
    control period (:meth:`exchange`)."""

    def __init__(self, address: str, *, timeout_s: float = 5.0, six_dof: bool = False) -> None:
        if not (isinstance(timeout_s, (int, float)) and math.isfinite(timeout_s) and 0.0 < timeout_s <= 3600.0):
            raise ConfigError(f"--sil-timeout {timeout_s!r}: must be within (0, 3600] s")
        self.host, self.port = parse_address(address)
        self.timeout_s = float(timeout_s)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((self.host, self.port))
        except OSError as exc:
            self.sock.close()
            raise ConfigError(f"--sil {address!r}: cannot listen there: {exc.strerror or exc}") from None
        self.peer: tuple[str, int] | None = None
        self.stats = LinkStats()
        #: the state layout sent: the planar one, or the 6-DOF one (whose replies fly all three axes)
        self.six_dof = bool(six_dof)
        self._fields, self._struct, self._magic = ((STATE6_FIELDS, STATE6, STATE6_MAGIC) if six_dof
                                                   else (STATE_FIELDS, STATE, STATE_MAGIC))

    @property
    def address(self) -> tuple[str, int]:
        return self.sock.getsockname()

    def _receive(self, deadline: float, frame: int | None) -> tuple[bytes, tuple] | None:
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            ready, _, _ = select.select([self.sock], [], [], left)
            if not ready:
                return None
            data, sender = self.sock.recvfrom(65536)
            if len(data) != COMMAND.size:
                self.stats.reject("wrong size")
                continue
            fields_ = COMMAND.unpack(data)
            if fields_[0] != COMMAND_MAGIC:
                self.stats.reject("wrong magic")
                continue
            if self.peer is not None and sender != self.peer:
                self.stats.reject("other sender")
                continue
            hello = bool(fields_[1] & HELLO)
            if frame is None and not hello:
                self.stats.reject("not a hello")
                continue
            if frame is not None and hello:
                self.stats.reject("repeated hello")
                continue
            if frame is not None and fields_[2] != frame:
                self.stats.reject("stale or out-of-order frame")
                continue
            if frame is not None and not all(math.isfinite(v) for v in fields_[3:6 if self.six_dof else 4]):
                self.stats.reject("non-finite command")
                continue
            return fields_, sender

    def connect(self) -> None:
        """Wait for the flight computer's hello (a command packet)."""
        got = self._receive(time.monotonic() + self.timeout_s, None)
        if got is None:
            raise LinkError(f"SIL: no flight computer said hello on {self.host}:{self.address[1]} within "
                                     f"{self.timeout_s:g} s")
        self.peer = got[1]

    def _packet(self, frame: int, values: dict[str, float], flags: int = 0) -> bytes:
        return self._struct.pack(self._magic, flags, frame, *(float(values[name]) for name, _, _ in self._fields[3:]))

    def exchange(self, frame: int, values: dict[str, float], copies: int = 1) -> tuple[float, float, float, float]:
        """Send state ``frame`` (``copies`` times: an injected duplicate) and return the first
        reply's ``(gimbal_pitch_rad, gimbal_yaw_rad, roll_torque_n_m, thrust_n)``."""
        if self.peer is None:
            self.connect()
        packet = self._packet(frame, values)
        t0 = time.monotonic()
        for _ in range(copies):
            self.sock.sendto(packet, self.peer)
        got = self._receive(t0 + self.timeout_s, frame)
        if got is None:
            raise LinkError(f"SIL: no reply to frame {frame} within {self.timeout_s:g} s (lockstep timeout)")
        rtt = time.monotonic() - t0
        self.stats.frames += 1
        self.stats.round_trip_s_total += rtt
        self.stats.round_trip_s_max = max(self.stats.round_trip_s_max, rtt)
        return got[0][3:7]

    def exchange_paced(self, frame: int, values: dict[str, float], send_at: float, deadline: float) -> tuple:
        """Real time: wait until ``send_at`` (monotonic s), send state ``frame``, and take the reply
        that comes before ``deadline``. Returns ``(gimbal_pitch_rad, gimbal_yaw_rad, roll_torque_n_m,
        thrust_n, round_trip_s)``, or
        ``None`` when no reply came in time (the caller holds the last command). Replies to earlier
        frames that come now are counted as late and dropped."""
        if self.peer is None:
            self.connect()
        if self.stats.answered is None:
            self.stats.answered = 0  # a real-time link: its summary counts the frames answered in time
        now = time.monotonic()
        if send_at > now:
            time.sleep(send_at - now)
        packet = self._packet(frame, values)
        t0 = time.monotonic()
        self.sock.sendto(packet, self.peer)
        self.stats.frames += 1
        before = self.stats.rejected.get("stale or out-of-order frame", 0)
        got = self._receive(max(deadline, t0), frame)
        late = self.stats.rejected.get("stale or out-of-order frame", 0) - before
        if late:  # replies to frames already given up on: late, not bad
            self.stats.rejected["stale or out-of-order frame"] -= late
            self.stats.late += late
        if got is None:
            self.stats.lost_in_time += 1
            return None
        rtt = time.monotonic() - t0
        self.stats.round_trip_s_total += rtt
        self.stats.round_trip_s_max = max(self.stats.round_trip_s_max, rtt)
        self.stats.answered = (self.stats.answered or 0) + 1
        return (*got[0][3:7], rtt)

    def close(self, frame: int = 0) -> None:
        if self.peer is not None:
            try:
                self.sock.sendto(self._struct.pack(self._magic, END_OF_FLIGHT, frame, *([0.0] * (len(self._fields) - 3))),
                                 self.peer)
            except OSError:
                pass
        self.sock.close()


def wire_table_markdown() -> str:
    """The two packets byte by byte (the README's table is this)."""
    lines = []
    for title, fields_, st in (("state (bench -> flight computer)", STATE_FIELDS, STATE),
                               ("6-DOF state (bench -> flight computer, `[simulation] dof = 6`)", STATE6_FIELDS, STATE6),
                               ("command (flight computer -> bench)", COMMAND_FIELDS, COMMAND)):
        lines += [f"{title}, {st.size} bytes, little-endian:", "", "| offset | field | type | meaning |", "|---|---|---|---|"]
        offset = 0
        for name, code, meaning in fields_:
            size = struct.calcsize("<" + code)
            kind = {"I": "uint32", "Q": "uint64", "d": "float64"}[code]
            lines.append(f"| {offset} | `{name}` | {kind} | {meaning} |")
            offset += size
        lines.append("")
    return "\n".join(lines)
