"""Software in the loop: the flight computer as another process, over UDP, in lockstep.

The bench is the vehicle; the flight software (any language) is a UDP peer. The link is declared
once, here, as tables of fields (:data:`SESSION_FIELDS`, :data:`STATE_FIELDS`,
:data:`STATE6_FIELDS`, :data:`COMMAND_FIELDS`); the packets are fixed little-endian C structs of
those fields. Every float is an IEEE 754 double, so nothing is quantised on the wire. The
protocol's version is :data:`PROTOCOL_VERSION`; each packet kind has a magic number of its own,
and a new version gets new magics (a client of another version is refused with one line).

Protocol version 2 (lockstep: deterministic; simulated time advances only on a reply):

1. The bench binds ``HOST:PORT`` (127.0.0.1 unless told otherwise) and waits for the first valid
   hello (a command packet with ``flags`` bit 1 set; a client repeats it every 0.2 s or so until
   the session packet comes); its sender is the flight computer from then on (as ArduPilot's JSON
   backend takes the first sender).
2. The bench answers with one **session** packet: the protocol version, this flight's identity
   (a new random ``flight_id`` for every flight: a ``--serve`` client's cue that a new flight
   begins), the vehicle (planar or 6-DOF, and so the state layout), who owns the throttle, the
   number of frames, the control period, the physics step and the planned duration. A hello
   repeated before frame 0 is answered gets the same session packet again.
3. Each control period ``k`` the bench sends a **state** packet with ``frame = k`` (the
   measurement as the sensor model delivers it, and the commanded attitude) and waits for a
   command packet with ``frame = k``. Packets that are short, long, of another magic, from
   another sender, of another frame (stale, duplicate, out of order) or with a non-finite
   command are counted and dropped; the bench keeps waiting. No valid reply within the timeout
   ends the flight with that reason (partial results kept).
4. Thrust: while the bench's throttle law owns the thrust (``[engine] throttle`` is not
   ``"flight-computer"``) a reply's ``thrust_n`` must be NaN; a finite one (a zero-filled reply
   struct, say) is counted in ``rejected`` and ends the flight with that reason at once, never
   applied. With ``throttle = "flight-computer"`` it must be finite; the engine delivers it within
   ``[engine] min_thrust_n .. max_thrust_n`` while it can burn.
5. At the end the bench sends the **last** packet: the state layout with ``flags`` bit 0 set
   (bit 2 as well when the flight stopped before its planned end), ``frame`` the number of frames
   exchanged, ``t_s`` the time of the last frame; every other field is NaN (it is not a state, and
   it asks for no reply). A client exits, or, serving, says hello for the next flight.

Real time (``[controller] sil_mode = "realtime"``): the bench sends frame ``k`` at wall time
``t0 + k T / factor`` and takes the reply that comes before the next frame is due; when none does,
the last command is held for that period (the trace's ``link_status`` says 2), and a reply that
comes after its period is counted late and dropped. Not deterministic: the wall clock decides.

``gimbal_yaw_rad`` and ``roll_torque_n_m`` are for the 6-DOF vehicle (ignored for the planar
one). The 6-DOF state layout (:data:`STATE6_FIELDS`) has the planar packet's fields in the same
places, then yaw and roll with their references, the attitude quaternion, the body rates and the
horizontal position and velocity; its replies' three attitude fields are all flown (a non-finite
one is rejected).
"""

from __future__ import annotations

import math
import secrets
import select
import socket
import struct
import time
from dataclasses import dataclass, field

from ..config.address import parse_host_port
from ..errors import ConfigError, LinkError

#: the protocol version this bench speaks (the session packet's ``version``)
PROTOCOL_VERSION = 2
#: session packet, bench -> flight computer, once per flight in answer to the hello: (name, struct code, meaning)
SESSION_FIELDS = (
    ("magic", "I", "0x4D503248 (bytes 48 32 50 4D): the session packet of protocol version 2"),
    ("version", "I", "protocol version: 2"),
    ("flight_id", "Q", "this flight's identity: a new random number for every flight (a serving client's cue that a "
                       "new flight begins)"),
    ("dof", "I", "the vehicle: 2 planar (state packets of 88 bytes) or 6 the 6-DOF vehicle (208 bytes)"),
    ("throttle", "I", "0: the bench's throttle law sets the thrust (a reply's thrust_n must be NaN); 1: the flight "
                      "computer does (thrust_n finite, N)"),
    ("frames", "Q", "frames the flight exchanges if it runs to its planned end: frame k = 0 .. frames - 1"),
    ("control_period_s", "d", "control period T, s: frame k is the sample at t_s = k T"),
    ("physics_dt_s", "d", "MuJoCo's physics step, s: a command holds over T / physics_dt_s of them"),
    ("duration_s", "d", "the flight's planned simulated duration, s"),
    ("min_thrust_n", "d", "throttle 1: the least thrust the engine delivers while it burns, N (a reply below it gets it)"),
    ("max_thrust_n", "d", "throttle 1: the most, N (a reply above it gets it)"),
)
#: state packet, bench -> flight computer, one per frame (and the last packet: see the module text)
STATE_FIELDS = (
    ("magic", "I", "0x4D503253 (bytes 53 32 50 4D): planar state, protocol version 2"),
    ("flags", "I", "0 for a frame; the last packet: bit 0 (value 1) end of flight, bit 2 (value 4) it stopped "
                   "before its planned end (no reply expected)"),
    ("frame", "Q", "control period k, from 0 (the last packet: the number of frames exchanged)"),
    ("t_s", "d", "simulation time of the sample, s (the last packet: that of the last frame)"),
    ("theta_rad", "d", "pitch as the sensor model delivers it, rad (nose-up +); NaN in the last packet, as every "
                       "field below"),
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
    ("magic", "I", "0x4D503236 (bytes 36 32 50 4D): 6-DOF state, protocol version 2"),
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
#: command packet, flight computer -> bench: the hello (flags bit 1) and one reply per frame
COMMAND_FIELDS = (
    ("magic", "I", "0x4D503243 (bytes 43 32 50 4D): command, protocol version 2"),
    ("flags", "I", "bit 1 (value 2): hello (the other fields are not read); 0: a reply"),
    ("frame", "Q", "the frame of the state packet answered"),
    ("gimbal_pitch_rad", "d", "gimbal command u, rad (the actuator model delivers it)"),
    ("gimbal_yaw_rad", "d", "6-DOF: yaw gimbal command, rad (the actuator model delivers it); ignored planar"),
    ("roll_torque_n_m", "d", "6-DOF: roll torque, N m (clamped at the roll actuator's limit); ignored planar"),
    ("thrust_n", "d", "NaN while the bench owns the throttle (session throttle 0); the thrust, N, when the flight "
                      "computer does (throttle 1)"),
)
SESSION_MAGIC = 0x4D503248
STATE_MAGIC = 0x4D503253
STATE6_MAGIC = 0x4D503236
COMMAND_MAGIC = 0x4D503243
#: version 1's command magic: a client that sends it is refused with one line
COMMAND_MAGIC_V1 = 0x4D504243
END_OF_FLIGHT = 1
HELLO = 2
STOPPED_EARLY = 4
SESSION = struct.Struct("<" + "".join(code for _, code, _ in SESSION_FIELDS))
STATE = struct.Struct("<" + "".join(code for _, code, _ in STATE_FIELDS))
STATE6 = struct.Struct("<" + "".join(code for _, code, _ in STATE6_FIELDS))
COMMAND = struct.Struct("<" + "".join(code for _, code, _ in COMMAND_FIELDS))


@dataclass(frozen=True)
class Session:
    """What the session packet tells the flight computer about its flight (SI units)."""

    dof: int = 2
    flight_computer_throttle: bool = False
    frames: int = 0
    control_period_s: float = 0.001
    physics_dt_s: float = 0.001
    duration_s: float = 0.0
    min_thrust_n: float = 0.0
    max_thrust_n: float = 0.0

    @classmethod
    def of(cls, scenario) -> "Session":
        sim, engine = scenario.sim, scenario.engine
        return cls(dof=sim.dof, flight_computer_throttle=engine.throttle == "flight-computer", frames=sim.n_samples,
                   control_period_s=sim.control_period_s, physics_dt_s=sim.physics_dt_s, duration_s=sim.duration_s,
                   min_thrust_n=engine.min_thrust_n, max_thrust_n=engine.max_thrust_n)

    def packet(self, flight_id: int) -> bytes:
        return SESSION.pack(SESSION_MAGIC, PROTOCOL_VERSION, flight_id, self.dof, int(self.flight_computer_throttle),
                            self.frames, self.control_period_s, self.physics_dt_s, self.duration_s,
                            self.min_thrust_n, self.max_thrust_n)


def parse_address(text: str) -> tuple[str, int]:
    """``HOST:PORT`` -> (host, port), port 0 letting the system choose; a one-line ConfigError
    naming the bad value otherwise."""
    return parse_host_port(text, what="--sil", example="127.0.0.1:5600", lowest_port=0)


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
    """The bench's end of the link: bind, learn the peer from its hello, answer it with the
    session packet, then one exchange per control period (:meth:`exchange`)."""

    def __init__(self, address: str, *, timeout_s: float = 5.0, six_dof: bool = False,
                 session: Session | None = None) -> None:
        if not (isinstance(timeout_s, (int, float)) and math.isfinite(timeout_s) and 0.0 < timeout_s <= 3600.0):
            raise ConfigError(f"--sil-timeout {timeout_s!r}: must be within (0, 3600] s")
        self.host, self.port = parse_address(address)
        self.timeout_s = float(timeout_s)
        self.session = session if session is not None else Session(dof=6 if six_dof else 2)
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
        #: this flight's identity in the session packet (never 0)
        self.flight_id = secrets.randbits(64) | 1
        self._answered = False  # a reply has come (a repeated hello before it gets the session again)
        self._last_t_s = math.nan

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
                if fields_[0] == COMMAND_MAGIC_V1 and self.peer is None:
                    raise LinkError(f"SIL: the flight computer at {sender[0]}:{sender[1]} speaks protocol version 1; "
                                    f"this bench speaks version {PROTOCOL_VERSION} (README: Software in the loop; "
                                    "scripts/sil/ has clients of this version)")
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
                if not self._answered:  # the session packet may not have reached it: again
                    self._send(self.session.packet(self.flight_id))
                continue
            if frame is not None and fields_[2] != frame:
                self.stats.reject("stale or out-of-order frame")
                continue
            if frame is not None:
                if not all(math.isfinite(v) for v in fields_[3:6 if self.six_dof else 4]) or (
                        self.session.flight_computer_throttle and not math.isfinite(fields_[6])):
                    self.stats.reject("non-finite command")
                    continue
                self._check_command(frame, fields_)
            return fields_, sender

    def _check_command(self, frame: int, fields_: tuple) -> None:
        """A reply that sets the thrust while the bench's throttle law owns it is never applied:
        counted, and the flight ends with the reason (a zero-filled reply would turn the engine off)."""
        thrust = fields_[6]
        if not self.session.flight_computer_throttle and not math.isnan(thrust):
            why = "thrust_n set while the bench owns the throttle"
            self.stats.reject(why)
            raise LinkError(f"SIL: the reply to frame {frame} sets thrust_n = {thrust!r}, but the bench's throttle law "
                            "decides the thrust: send NaN there, or hand the throttle to the flight computer with "
                            "[engine] throttle = 'flight-computer'")

    def _send(self, packet: bytes) -> None:
        self.sock.sendto(packet, self.peer)

    def connect(self) -> None:
        """Wait for the flight computer's hello (a command packet), and answer it with the session."""
        got = self._receive(time.monotonic() + self.timeout_s, None)
        if got is None:
            raise LinkError(f"SIL: no flight computer said hello on {self.host}:{self.address[1]} within "
                            f"{self.timeout_s:g} s")
        self.peer = got[1]
        self._send(self.session.packet(self.flight_id))

    def _packet(self, frame: int, values: dict[str, float], flags: int = 0) -> bytes:
        self._last_t_s = float(values["t_s"])
        return self._struct.pack(self._magic, flags, frame, *(float(values[name]) for name, _, _ in self._fields[3:]))

    def _answer(self, got: tuple) -> tuple:
        self._answered = True
        return got[0][3:7]

    def exchange(self, frame: int, values: dict[str, float], copies: int = 1) -> tuple[float, float, float, float]:
        """Send state ``frame`` (``copies`` times: an injected duplicate) and return the first
        reply's ``(gimbal_pitch_rad, gimbal_yaw_rad, roll_torque_n_m, thrust_n)``."""
        if self.peer is None:
            self.connect()
        packet = self._packet(frame, values)
        t0 = time.monotonic()
        for _ in range(copies):
            self._send(packet)
        got = self._receive(t0 + self.timeout_s, frame)
        if got is None:
            raise LinkError(f"SIL: no reply to frame {frame} within {self.timeout_s:g} s (lockstep timeout)")
        rtt = time.monotonic() - t0
        self.stats.frames += 1
        self.stats.round_trip_s_total += rtt
        self.stats.round_trip_s_max = max(self.stats.round_trip_s_max, rtt)
        return self._answer(got)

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
        self._send(packet)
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
        return (*self._answer(got), rtt)

    def close(self, frame: int = 0, *, complete: bool = True) -> None:
        """The last packet (``frame``: the frames exchanged; ``complete``: the flight ran to its
        planned end), then the socket closed."""
        if self.peer is not None:
            flags = END_OF_FLIGHT | (0 if complete else STOPPED_EARLY)
            try:
                self._send(self._struct.pack(self._magic, flags, frame, self._last_t_s,
                                             *([math.nan] * (len(self._fields) - 4))))
            except OSError:
                pass
        self.sock.close()


def wire_table_markdown() -> str:
    """The packets byte by byte (the README's tables are this)."""
    lines = []
    for title, fields_, st in (("session (bench -> flight computer, once a flight, answering the hello)", SESSION_FIELDS,
                                SESSION),
                               ("state (bench -> flight computer, each frame, and the last packet)", STATE_FIELDS, STATE),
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
