"""Running a real FlightGear headless (Xvfb + a D-Bus session) and reading its property tree.

Used by the real-FlightGear test (``make test-flightgear``) and ``scripts/flightgear_screenshot.py``.
FlightGear aborts at start without a D-Bus session, and needs an X display: Xvfb provides one.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import time
from pathlib import Path

from ..config import Scenario
from .flightgear import fgfs_command


def find_fgfs() -> str | None:
    """The ``fgfs`` executable: on PATH, or where Debian installs it (``/usr/games``)."""
    return shutil.which("fgfs") or shutil.which("fgfs", path="/usr/games")


def missing_tools() -> list[str]:
    """What a headless run needs and this machine lacks."""
    missing = []
    if find_fgfs() is None:
        missing.append("fgfs (apt-get install flightgear)")
    if shutil.which("dbus-run-session") is None:
        missing.append("dbus-run-session (apt-get install dbus)")
    if not os.environ.get("DISPLAY") and shutil.which("Xvfb") is None:
        missing.append("Xvfb (apt-get install xvfb)")
    return missing


class PropsClient:
    """FlightGear's telnet property server, in ``data`` mode (``get`` answers the bare value)."""

    def __init__(self, port: int, *, host: str = "127.0.0.1", timeout_s: float = 5.0) -> None:
        self.sock = socket.create_connection((host, port), timeout=timeout_s)
        self.buffer = b""
        self.sock.sendall(b"data\r\n")

    def _line(self) -> str:
        while b"\n" not in self.buffer:
            chunk = self.sock.recv(4096)
            if not chunk:
                raise ConnectionError("FlightGear closed the telnet connection")
            self.buffer += chunk
        line, _, self.buffer = self.buffer.partition(b"\n")
        return line.decode("utf-8", "replace").strip()

    def get(self, path: str) -> str:
        self.sock.sendall(f"get {path}\r\n".encode())
        return self._line()

    def get_many(self, *paths: str) -> list[str]:
        """Several values in one round trip (FlightGear answers once per frame)."""
        self.sock.sendall("".join(f"get {p}\r\n" for p in paths).encode())
        return [self._line() for _ in paths]

    def set(self, path: str, value: object) -> None:
        self.sock.sendall(f"set {path} {value}\r\n".encode())

    def close(self) -> None:
        self.sock.close()


class HeadlessFlightGear:
    """Start FlightGear for ``scenario`` with our aircraft, a native-FDM input socket and telnet.

    Use as a context manager; the processes are always stopped. ``log_path`` gets fgfs's output.
    """

    def __init__(self, scenario: Scenario, *, fdm_port: int = 5502, telnet_port: int = 5401,
                 log_path: Path, display: str = ":99", extra_args: tuple[str, ...] = ()) -> None:
        self.scenario = scenario
        self.fdm_port = fdm_port
        self.telnet_port = telnet_port
        self.log_path = Path(log_path)
        self.display = display
        self.extra_args = extra_args
        self.xvfb: subprocess.Popen | None = None
        self.fgfs: subprocess.Popen | None = None
        self.env = dict(os.environ)

    def __enter__(self) -> "HeadlessFlightGear":
        if not self.env.get("DISPLAY"):
            self.xvfb = subprocess.Popen(["Xvfb", self.display, "-screen", "0", "800x600x24", "-nolisten", "tcp"],
                                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            self.env["DISPLAY"] = self.display
            time.sleep(1.0)
        cmd = fgfs_command(self.scenario, port=self.fdm_port, host="127.0.0.1", telnet_port=self.telnet_port,
                           headless_extras=True)
        cmd[0] = find_fgfs() or "fgfs"
        cmd += list(self.extra_args)
        self.log = open(self.log_path, "w", encoding="utf-8")
        self.fgfs = subprocess.Popen(["dbus-run-session", "--", *cmd], stdout=self.log, stderr=subprocess.STDOUT,
                                     env=self.env, start_new_session=True)
        return self

    def wait_ready(self, *, timeout_s: float = 240.0) -> PropsClient:
        """Wait until the property server answers and the scenery around the site has loaded."""
        deadline = time.monotonic() + timeout_s
        last_error: Exception | None = None
        while time.monotonic() < deadline:
            if self.fgfs is not None and self.fgfs.poll() is not None:
                raise RuntimeError(f"fgfs exited with code {self.fgfs.returncode}; see {self.log_path}")
            try:
                props = PropsClient(self.telnet_port)
                # /sim/sceneryloaded turns true once the terrain under the aircraft is in.
                if props.get("/sim/sceneryloaded") in ("true", "1"):
                    return props
                props.close()
            except (OSError, ValueError) as exc:
                last_error = exc
            time.sleep(1.0)
        raise TimeoutError(f"FlightGear did not become ready in {timeout_s:.0f} s ({last_error}); see {self.log_path}")

    def screenshot(self, path: Path) -> None:
        """A PNG of the X display (ImageMagick's ``import``, or ``xwd`` + ``convert``)."""
        if shutil.which("import"):
            subprocess.run(["import", "-display", self.env["DISPLAY"], "-window", "root", str(path)], check=True)
        else:
            raise RuntimeError("no screenshot tool: apt-get install imagemagick")

    def __exit__(self, *exc: object) -> None:
        for proc in (self.fgfs, self.xvfb):
            if proc is None or proc.poll() is not None:
                continue
            try:
                os.killpg(proc.pid, 15) if proc is self.fgfs else proc.terminate()
                proc.wait(timeout=15)
            except (subprocess.TimeoutExpired, ProcessLookupError, PermissionError):
                try:
                    os.killpg(proc.pid, 9) if proc is self.fgfs else proc.kill()
                except ProcessLookupError:
                    pass
        if getattr(self, "log", None):
            self.log.close()
