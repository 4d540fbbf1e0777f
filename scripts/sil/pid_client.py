"""A reference flight computer over UDP (mpbft_mj.gnc.sil's lockstep link): the bench's PID, written
with nothing but the standard library, as flight software in its own process would be.

    python scripts/sil/pid_client.py HOST:PORT [--serve]    # the bench's --sil address

It speaks protocol version 2 (README: Software in the loop): it says hello until the bench's
session packet comes (the flight's identity, vehicle, control period), then answers every state
packet with the PID's command for that frame, and exits 0 when the bench's last packet ends the
flight; with ``--serve`` it says hello again for the next flight instead (one client for a
robustness set's flights, which fly in turn; each new flight has a new ``flight_id``), until the
bench is quiet for 60 s. The gains are the paper's (Kp 12.5, Ki 0.08, Kd 5.2, tau_f 0.05 s,
derivative on error); the difference equations are those of mpbft_mj.controller.PID (the exact
zero-order-hold form), with the interval taken from the packets' sample times, as the bench's
PID takes it. The thrust is left to the bench's throttle law (NaN); a flight that hands the
throttle to the flight computer (session ``throttle`` 1) is refused, as this client has no
throttle law.

A 6-DOF bench (``[simulation] dof = 6``) sends the longer 6-DOF state packet (its own magic); the
client then flies three such PIDs, as the bench's built-in flight computer does: pitch and yaw
with the gains above (an axisymmetric vehicle), roll to a torque with the roll gains (Kp 8000,
Ki 0, Kd 6000 N m per rad; the bench clamps the torque at its roll actuator's limit).
"""

from __future__ import annotations

import math
import socket
import struct
import sys

SESSION = struct.Struct("<IIQIIQ" + "d" * 5)  # magic, version, flight_id, dof, throttle, frames, T, dt, ...
STATE = struct.Struct("<IIQ" + "d" * 9)
STATE6 = struct.Struct("<IIQ" + "d" * 24)  # the planar fields, then psi, phi, their references, ...
COMMAND = struct.Struct("<IIQdddd")
SESSION_MAGIC, STATE_MAGIC, STATE6_MAGIC, COMMAND_MAGIC = 0x4D503248, 0x4D503253, 0x4D503236, 0x4D503243
VERSION, END, HELLO = 2, 1, 2
KP, KI, KD, TAU = 12.5, 0.08, 5.2, 0.05
ROLL_KP, ROLL_KI, ROLL_KD = 8000.0, 0.0, 6000.0


class Axis:
    """One axis' PID with its derivative filter (the exact zero-order-hold form)."""

    def __init__(self, kp: float, ki: float, kd: float) -> None:
        self.kp, self.ki, self.kd = kp, ki, kd
        self.integral, self.filtered, self.e_prev = 0.0, None, 0.0

    def update(self, e: float, dt: float, alpha: float) -> float:
        if self.filtered is None:
            self.filtered = e
        else:
            self.integral = self.integral + dt * self.e_prev
            self.filtered = self.filtered + alpha * (self.e_prev - self.filtered)
        self.e_prev = e
        return self.kp * e + self.ki * self.integral + self.kd * (e - self.filtered) / TAU


def main(argv: list[str]) -> int:
    serve = "--serve" in argv[2:]
    if len(argv) not in (2, 3) or ":" not in argv[1] or (len(argv) == 3 and not serve):
        print("usage: pid_client.py HOST:PORT [--serve]", file=sys.stderr)
        return 2
    host, port = argv[1].rsplit(":", 1)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    bench = (host, int(port))
    while True:
        code = fly_one(sock, bench)
        if code != 0 or not serve:
            return 0 if serve and code == 1 else code  # serving: the bench gone quiet is the end
        # serving: the next flight begins with a new session (its own flight_id)


def fly_one(sock: socket.socket, bench: tuple[str, int]) -> int:
    """One flight: hello until the session packet, then the PID until the bench's last packet
    (0); 1 when the bench goes quiet, 2 when the flight is not one this client can fly."""
    hello = COMMAND.pack(COMMAND_MAGIC, HELLO, 0, 0.0, 0.0, 0.0, math.nan)
    sock.settimeout(0.2)
    sock.sendto(hello, bench)  # repeated until the session packet (the bench may start later)
    pitch, yaw, roll = Axis(KP, KI, KD), Axis(KP, KI, KD), Axis(ROLL_KP, ROLL_KI, ROLL_KD)
    t_prev, alpha, dt_cached = None, 0.0, -1.0
    waited, session = 0.0, None
    while True:
        try:
            data, _ = sock.recvfrom(65536)
        except socket.timeout:
            waited += sock.gettimeout()
            if session is None and t_prev is None and waited < 60.0:
                sock.sendto(hello, bench)
                continue
            print("pid_client: the bench went quiet", file=sys.stderr)
            return 1
        sock.settimeout(60.0)
        if len(data) == SESSION.size:
            magic, version, flight_id, dof, throttle, *_rest = SESSION.unpack(data)
            if magic != SESSION_MAGIC:
                continue
            if version != VERSION or throttle != 0:
                print(f"pid_client: cannot fly flight {flight_id:#x}: protocol version {version} (this client speaks "
                      f"{VERSION}), throttle {throttle} (this client flies attitude only)", file=sys.stderr)
                return 2
            session = flight_id
            continue
        if len(data) == STATE.size:
            magic, flags, frame, t, theta, _q, ref, *_rest = STATE.unpack(data)
            six = False
            if magic != STATE_MAGIC:
                continue
        elif len(data) == STATE6.size:
            magic, flags, frame, t, theta, _q, ref, *_rest = fields = STATE6.unpack(data)
            psi, phi, psi_ref, phi_ref = fields[12:16]
            six = True
            if magic != STATE6_MAGIC:
                continue
        else:
            continue
        if flags & END:
            return 0
        dt = 0.0 if t_prev is None else t - t_prev
        if t_prev is not None and dt != dt_cached:
            dt_cached, alpha = dt, -math.expm1(-dt / TAU)
        t_prev = t
        u = pitch.update(ref - theta, dt, alpha)
        u_yaw = yaw.update(psi_ref - psi, dt, alpha) if six else 0.0
        torque = roll.update(phi_ref - phi, dt, alpha) if six else 0.0
        sock.sendto(COMMAND.pack(COMMAND_MAGIC, 0, frame, u, u_yaw, torque, math.nan), bench)


if __name__ == "__main__":
    sys.exit(main(sys.argv))
