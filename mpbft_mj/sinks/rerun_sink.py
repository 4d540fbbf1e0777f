"""Rerun recordings of flights: a sink fed from the recorded :class:`~mpbft_mj.engine.Trace`.

The simulator never imports this module. Everything on the ``sim_time`` timeline (seconds) goes in
with ``send_columns``; static data (geometry, scenario, metrics, software) is logged once.

Entities:

* ``plots/...``: one series per channel of :data:`mpbft_mj.trace.CHANNELS` (its entity, legend and
  colour from that table), and the tracking error; each a named, coloured line;
* ``world/rocket``: the body pose from the simulation (translation = CoM position, rotation = the
  MuJoCo body quaternion converted to Rerun's order in :func:`quat_wxyz_to_xyzw`, the one place);
  ``world/rocket/geoms/*`` the MJCF's geoms in the body frame; ``world/rocket/gimbal`` the nozzle,
  rotated about the gimbal point by the actuator command (clipped to the gimbal's mechanical limit,
  as a drawn nozzle cannot turn further); ``world/ground``; ``world/trajectory``;
* ``meta/...``: the scenario and vehicle parameters (Markdown and JSON), the metrics table
  (Markdown) and ``metrics.json``, the cross-check figure, the software versions, the run status.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from .. import files
from ..config.address import parse_host_port
from ..errors import OutputError
from .. import trace as trace_schema
from ..trace import Shape, Trace, VehicleDrawing

APP_ID = "mpbft-mj"
TIMELINE = "sim_time"

_DEG = 180.0 / math.pi


@dataclass(frozen=True)
class Series:
    """A time series: entity path, legend name, colour, and how to get it (in its unit) from a Trace."""

    entity: str
    name: str
    color: tuple[int, int, int]
    values: Callable[[Trace], np.ndarray]


def _channel_series(c: trace_schema.Channel) -> Series:
    return Series(c.entity, c.label, c.color, lambda t, c=c: getattr(t, c.name) * c.scale)


_TRACKING = Series("plots/error/tracking_error_deg", "tracking error (deg)", (214, 39, 40),
                   lambda t: (t.theta_ref_rad - t.theta_rad) * _DEG)

#: every channel of :data:`mpbft_mj.trace.CHANNELS`, plus the tracking error (derived, for reading)
SERIES: tuple[Series, ...] = tuple(_channel_series(c) for c in trace_schema.CHANNELS) + (_TRACKING,)
_PLANAR_SERIES: tuple[Series, ...] = tuple(_channel_series(c) for c in trace_schema.PLANAR_CHANNELS) + (_TRACKING,)


def series_for(dof: int) -> tuple[Series, ...]:
    """The series a recording of vehicle model ``dof`` holds (the 6-DOF channels only for it)."""
    return SERIES if dof == 6 else _PLANAR_SERIES

POSE_ENTITY = "world/rocket"
GIMBAL_ENTITY = "world/rocket/gimbal"
SCENARIO_JSON_ENTITY = "meta/scenario_json"
METRICS_JSON_ENTITY = "meta/metrics_json"
STATUS_ENTITY = "meta/status_json"


def quat_wxyz_to_xyzw(q_wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo's (w, x, y, z) quaternions to Rerun's (x, y, z, w). The only conversion in the package."""
    q = np.asarray(q_wxyz, dtype=float)
    return np.concatenate([q[..., 1:4], q[..., 0:1]], axis=-1)


def _rgba8(rgba: Iterable[float]) -> list[int]:
    return [int(round(255 * min(max(c, 0.0), 1.0))) for c in rgba]


def _axis_y_quat_xyzw(angle_rad: np.ndarray) -> np.ndarray:
    """Rotation by ``angle`` about +y (Rerun order)."""
    half = 0.5 * np.asarray(angle_rad, dtype=float)
    z = np.zeros_like(half)
    return np.stack([z, np.sin(half), z, np.cos(half)], axis=-1)


def blueprint(dof: int = 2) -> rrb.Blueprint:
    """3D view beside stacked time-series panels, with the metrics and parameters in tabs (the
    6-DOF vehicle's yaw, roll and horizontal motion in panels of their own)."""
    plots = [
        rrb.TimeSeriesView(origin="/plots/pitch", name="pitch and command (deg)"),
        rrb.TimeSeriesView(origin="/plots/error", name="tracking error (deg)"),
        rrb.TimeSeriesView(origin="/plots/rate", name="pitch rate (deg/s)"),
        rrb.TimeSeriesView(origin="/plots/control", name="gimbal command u (rad)"),
        rrb.TimeSeriesView(origin="/plots/pid", name="PID terms (rad)"),
        rrb.TimeSeriesView(origin="/plots/moment", name="control moment (N m)"),
        rrb.TimeSeriesView(origin="/plots/altitude", name="altitude (m)"),
        rrb.TimeSeriesView(origin="/plots/vertical_speed", name="vertical speed (m/s)"),
        rrb.TimeSeriesView(origin="/plots/thrust", name="thrust (N)"),
        rrb.TimeSeriesView(origin="/plots/mass", name="mass (kg)"),
        rrb.TimeSeriesView(origin="/plots/wind", name="wind at the vehicle (m/s)"),
    ]
    if dof == 6:
        plots[1:1] = [rrb.TimeSeriesView(origin="/plots/yaw", name="yaw and command (deg)"),
                      rrb.TimeSeriesView(origin="/plots/roll", name="roll and command (deg)")]
        plots += [rrb.TimeSeriesView(origin="/plots/position", name="horizontal position (m)"),
                  rrb.TimeSeriesView(origin="/plots/velocity", name="horizontal speed (m/s)")]
    view3d = rrb.Spatial3DView(
        origin="/world",
        name="vehicle",
        eye_controls=rrb.EyeControls3D(
            position=(-28.0, -34.0, 10.0), look_target=(0.0, 0.0, 0.0), eye_up=(0.0, 0.0, 1.0),
            tracking_entity="/" + POSE_ENTITY,
        ),
    )
    info = rrb.Tabs(
        rrb.TextDocumentView(origin="/meta/metrics", name="requirements"),
        rrb.Spatial2DView(origin="/meta/cross_check", name="cross-check"),
        rrb.TextDocumentView(origin="/meta/scenario", name="scenario"),
        rrb.TextDocumentView(origin="/meta/software", name="software"),
    )
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Vertical(view3d, info, row_shares=[3, 2]), rrb.Vertical(*plots), column_shares=[3, 2]),
        collapse_panels=False,
    )


def normalise_address(addr: str) -> str:
    """``HOST:PORT`` or a ``rerun+http://`` URL -> the gRPC URL of a viewer's proxy."""
    if addr.startswith(("rerun://", "rerun+http://", "rerun+https://")):
        return addr
    host, port = parse_host_port(addr, what="--connect", example="127.0.0.1:9876 or a rerun+http:// URL")
    return f"rerun+http://{f'[{host}]' if ':' in host else host}:{port}/proxy"


#: how long the end of a run waits for a live viewer to take the last data, s
LIVE_FLUSH_TIMEOUT_S = 3.0
#: how long :func:`viewer_unreachable` waits for a viewer to take a connection, s, and for the
#: host's name lookup before that (a resolver that does not answer must not hold the run up)
VIEWER_PROBE_TIMEOUT_S = 1.0
VIEWER_LOOKUP_TIMEOUT_S = 4.0


def viewer_unreachable(url: str, timeout_s: float = VIEWER_PROBE_TIMEOUT_S) -> str | None:
    """Why nothing takes a TCP connection at a viewer's gRPC URL (:func:`normalise_address`), or
    None when something does (or the URL names no port to try). Asked before a run streams live:
    Rerun's own stream would otherwise retry for the whole flight, then spend about 10 s at the
    end failing to flush, with its own error lines. The name lookup and the connection are given
    :data:`VIEWER_LOOKUP_TIMEOUT_S` plus ``timeout_s`` in all, in a thread of their own."""
    import threading
    from urllib.parse import urlsplit

    parts = urlsplit(url)
    try:
        host, port = parts.hostname, parts.port
    except ValueError:
        return None
    if not host or port is None:
        return None
    answer: list[str | None] = []
    probe = threading.Thread(target=lambda: answer.append(_connect_problem(host, port, timeout_s)), daemon=True)
    probe.start()
    probe.join(VIEWER_LOOKUP_TIMEOUT_S + timeout_s)
    return answer[0] if answer else f"{host}:{port} did not answer within {VIEWER_LOOKUP_TIMEOUT_S + timeout_s:g} s"


def _connect_problem(host: str, port: int, timeout_s: float) -> str | None:
    """Why a TCP connection to ``host:port`` fails within ``timeout_s`` (None: it was taken)."""
    import socket

    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            return None
    except ConnectionRefusedError:
        return f"nothing listens at {host}:{port}"
    except socket.timeout:
        return f"{host}:{port} did not answer within {timeout_s:g} s"
    except (socket.gaierror, UnicodeError, ValueError):  # unknown, or not even encodable (a label over 63 characters)
        return f"cannot resolve the host {host[:80]!r}"
    except OSError as exc:
        return f"cannot reach {host}:{port}: {exc.strerror or exc}"


class FlightRecording:
    """One flight's recording and what goes into it.

    The ``.rrd`` file is written once, when the run ends (:meth:`finish`), from the whole trace:
    encoded in memory (Rerun's binary stream) and written atomically by
    :func:`write_recording`. So a run that is refused, interrupted or killed never
    leaves a half-written or footer-less file, and never replaces an earlier one until the new one
    is whole; a full disk is one :class:`OutputError` line. A live viewer (``spawn``/``connect``)
    gets its own stream during the flight, whose last flush waits at most
    :data:`LIVE_FLUSH_TIMEOUT_S` (a viewer that is not there never holds the run up).

    Args:
        path: the ``.rrd`` file to write (None: memory only, for tests).
        drawing: the vehicle as drawn (:class:`~mpbft_mj.trace.VehicleDrawing`: the MJCF's geoms).
        spawn: also stream to a newly spawned viewer.
        connect: also stream to a running viewer (``HOST:PORT`` or URL).
        recording_id: stable id (a run's folder name, say).
    """

    def __init__(
        self,
        path: Path | None,
        drawing: VehicleDrawing,
        *,
        spawn: bool = False,
        connect: str | None = None,
        recording_id: str | None = None,
    ) -> None:
        self.drawing = drawing
        self.path = path
        self.recording_id = recording_id
        self.memory = None
        self.live: rr.RecordingStream | None = None
        self.live_problem: str | None = None
        if spawn or connect:
            self.live = rr.RecordingStream(APP_ID, recording_id=recording_id, send_properties=False)
            sinks: list[Any] = []
            if spawn:
                _check_viewer_can_start()
                try:
                    rr.spawn(connect=False, recording=self.live)
                except Exception as exc:  # noqa: BLE001 - the viewer is optional; the file is not
                    raise OutputError(f"cannot spawn the Rerun viewer: {' '.join(str(exc).split())}") from None
                sinks.append(rr.GrpcSink())
            if connect:
                sinks.append(rr.GrpcSink(normalise_address(connect)))
            try:
                self.live.set_sinks(*sinks, default_blueprint=blueprint())
            except Exception as exc:  # noqa: BLE001
                raise OutputError(f"cannot stream to the Rerun viewer: {' '.join(str(exc).split())}") from None
        self._sent = 0
        self._live_static = False

    # -- static ------------------------------------------------------------------------------

    def _log_static(self, rec: rr.RecordingStream, scenario: Any) -> None:
        """Series styles, geometry, ground and scenario: once per stream, before any sample."""
        for s in series_for(scenario.sim.dof):
            rec.log(s.entity, rr.SeriesLines(colors=[s.color], names=[s.name], widths=[1.5]), static=True)
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rec.log("world/ground", rr.Boxes3D(centers=[[0.0, 0.0, -0.05]], half_sizes=[[150.0, 150.0, 0.05]],
                                           colors=[[96, 98, 100]], fill_mode="solid"), static=True)
        rec.log("world/pad", rr.Cylinders3D(lengths=[0.02], radii=[12.0], centers=[[0.0, 0.0, 0.01]],
                                           colors=[[200, 200, 60]], fill_mode="solid"), static=True)
        gimbal_z = -self.drawing.gimbal_offset_m
        for shape in self.drawing.shapes:
            if shape.name == "nozzle":
                rel = (shape.pos_m[0], shape.pos_m[1], shape.pos_m[2] - gimbal_z)
                self._log_shape(rec, f"{GIMBAL_ENTITY}/nozzle", shape, rel)
            else:
                self._log_shape(rec, f"{POSE_ENTITY}/geoms/{shape.name}", shape, shape.pos_m)
        rec.log(GIMBAL_ENTITY, rr.Transform3D(translation=[0.0, 0.0, gimbal_z]), static=True)
        text = json.dumps(scenario.to_dict(), indent=2)
        rec.log(SCENARIO_JSON_ENTITY, rr.TextDocument(text, media_type=rr.MediaType.TEXT), static=True)
        rec.log("meta/scenario", rr.TextDocument(_scenario_markdown(scenario), media_type=rr.MediaType.MARKDOWN), static=True)

    def log_static(self, trace_or_scenario: Any) -> None:
        """The static part on the live stream (the file gets it at :meth:`finish`)."""
        if self.live is not None and not self._live_static:
            self._live_static = True
            self._log_static(self.live, getattr(trace_or_scenario, "scenario", trace_or_scenario))

    @staticmethod
    def _log_shape(rec: rr.RecordingStream, entity: str, shape: Shape, pos: tuple[float, float, float]) -> None:
        color = [_rgba8(shape.rgba)]
        quat = [quat_wxyz_to_xyzw(np.array(shape.quat_wxyz)).tolist()]
        if shape.kind == "cylinder":
            arch = rr.Cylinders3D(lengths=[2 * shape.size_m[1]], radii=[shape.size_m[0]], centers=[pos],
                                  quaternions=quat, colors=color, fill_mode="solid")
        elif shape.kind == "capsule":
            # Rerun's capsule starts at its translation and extends along its local +z.
            q = np.array(shape.quat_wxyz)
            w, x, y, z = q
            axis = np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])
            start = np.array(pos) - shape.size_m[1] * axis
            arch = rr.Capsules3D(lengths=[2 * shape.size_m[1]], radii=[shape.size_m[0]], translations=[start.tolist()],
                                 quaternions=quat, colors=color)
        elif shape.kind in ("ellipsoid", "sphere"):
            half = [shape.size_m[0]] * 3 if shape.kind == "sphere" else list(shape.size_m)
            arch = rr.Ellipsoids3D(half_sizes=[half], centers=[pos], quaternions=quat, colors=color, fill_mode="solid")
        else:
            arch = rr.Boxes3D(half_sizes=[list(shape.size_m)], centers=[pos], quaternions=quat, colors=color,
                              fill_mode="solid")
        rec.log(entity, arch, static=True)

    # -- time series ---------------------------------------------------------------------------

    @staticmethod
    def _send(rec: rr.RecordingStream, trace: Trace, start: int) -> None:
        """Send rows ``start:`` of ``trace`` in bulk (columns, not rows)."""
        n = len(trace)
        if n <= start:
            return
        sl = slice(start, n)
        times = rr.TimeColumn(TIMELINE, duration=trace.t_s[sl])
        for s in series_for(trace.scenario.sim.dof):
            rec.send_columns(s.entity, indexes=[times], columns=rr.Scalars.columns(scalars=s.values(trace)[sl]))
        pos = np.zeros((n - start, 3))
        pos[:, 2] = trace.altitude_m[sl]
        if trace.scenario.sim.dof == 6:  # the 3-D trajectory: downrange and crossrange too
            pos[:, 0], pos[:, 1] = trace.x_m[sl], trace.y_m[sl]
        rec.send_columns(POSE_ENTITY, indexes=[times], columns=rr.Transform3D.columns(
            translation=pos, quaternion=quat_wxyz_to_xyzw(trace.quat_wxyz[sl])))
        # The MJCF's nozzle, turned about the gimbal point by the angle the trace records (the delivered gimbal angle,
        # as far as the nozzle can turn): a positive angle turns it about +y (model.nozzle_quat_wxyz).
        rec.send_columns(GIMBAL_ENTITY, indexes=[times], columns=rr.Transform3D.columns(
            quaternion=_axis_y_quat_xyzw(trace.nozzle_rad[sl])))

    def on_progress(self, new_rows: Trace) -> None:
        """Live streaming: send rows recorded since the last call (``new_rows`` holds only those)."""
        if self.live is None:
            return
        self.log_static(new_rows)
        self._send(self.live, new_rows, 0)
        self._sent += len(new_rows)

    @property
    def samples_sent(self) -> int:
        return self._sent

    # -- at the end -----------------------------------------------------------------------------

    def _log_results(self, rec: rr.RecordingStream, trace: Trace, metrics_json: dict | None,
                     metrics_markdown: str | None, cross_check_png: Path | None, software: dict[str, str]) -> None:
        if len(trace):
            path = np.column_stack([np.zeros(len(trace)), np.zeros(len(trace)), trace.altitude_m])
            rec.log("world/trajectory", rr.LineStrips3D([path[:: max(1, len(path) // 2000)]], colors=[[255, 140, 0]],
                                                        radii=[0.15]), static=True)
        status = {"complete": trace.complete, "stop_reason": trace.stop_reason, "samples": len(trace)}
        rec.log(STATUS_ENTITY, rr.TextDocument(json.dumps(status), media_type=rr.MediaType.TEXT), static=True)
        if metrics_json is not None:
            rec.log(METRICS_JSON_ENTITY, rr.TextDocument(json.dumps(metrics_json, indent=2), media_type=rr.MediaType.TEXT),
                    static=True)
        md = metrics_markdown if metrics_markdown is not None else (
            f"# Run incomplete\n\n{trace.stop_reason}\n\n{len(trace)} samples recorded.")
        rec.log("meta/metrics", rr.TextDocument(md, media_type=rr.MediaType.MARKDOWN), static=True)
        if cross_check_png is not None and cross_check_png.exists():
            rec.log("meta/cross_check", rr.EncodedImage(contents=cross_check_png.read_bytes(), media_type="image/png"),
                    static=True)
        rec.log("meta/software", rr.TextDocument(
            "| package | version |\n|---|---|\n" + "\n".join(f"| {k} | {v} |" for k, v in software.items()),
            media_type=rr.MediaType.MARKDOWN), static=True)

    def begin(self, trace: Trace) -> Any:
        """The recording's first part, which needs only the trace (the vehicle and every sample);
        :meth:`end` adds the results and writes it. (A flight test logs the trace while its plots
        are drawn: the recording holds the cross-check figure.)"""
        rec = rr.RecordingStream(APP_ID, recording_id=self.recording_id, send_properties=False)
        if self.path is None:
            self.memory = rec.memory_recording()
            stream = None
        else:
            stream = rec.binary_stream()
        rec.send_blueprint(blueprint(trace.scenario.sim.dof))
        self._log_static(rec, trace.scenario)
        self._send(rec, trace, 0)
        return rec, stream

    def finish(self, trace: Trace, *, metrics_json: dict | None, metrics_markdown: str | None,
               cross_check_png: Path | None, software: dict[str, str], begun: Any = None) -> None:
        """Write the whole recording (file, atomically) and close the live stream, if any
        (``begun``: what :meth:`begin` returned for this trace, else it is begun here)."""
        data = self.encoded(trace, metrics_json=metrics_json, metrics_markdown=metrics_markdown,
                            cross_check_png=cross_check_png, software=software, begun=begun)
        if self.path is not None:
            write_recording(self.path, data)

    def encoded(self, trace: Trace, *, metrics_json: dict | None, metrics_markdown: str | None,
                cross_check_png: Path | None, software: dict[str, str], begun: Any = None) -> bytes | None:
        """The whole recording as Rerun's binary stream, the bytes of the ``.rrd`` file (None when it
        is kept in memory: ``path`` None), the live stream closed; :meth:`finish` without the write."""
        results = (metrics_json, metrics_markdown, cross_check_png, software)
        try:
            rec, stream = begun if begun is not None else self.begin(trace)
            self._log_results(rec, trace, *results)
            data = stream.read(flush=True, flush_timeout_sec=30.0) if stream is not None else None
            if stream is not None:
                rec.disconnect()
                data = (data or b"") + (stream.read(flush=True, flush_timeout_sec=30.0) or b"")
        finally:
            self._close_live(trace, results)
        return data

    def _close_live(self, trace: Trace, results: tuple) -> None:
        live, self.live = self.live, None
        if live is None:
            return
        try:
            self.log_static(trace)
            self._send(live, trace, self._sent)
            self._sent = len(trace)
            self._log_results(live, trace, *results)
            live.flush(timeout_sec=LIVE_FLUSH_TIMEOUT_S)
        except Exception as exc:  # noqa: BLE001 - a viewer that went away must not cost the results
            self.live_problem = " ".join(str(exc).split())
        finally:
            _disconnect_within(live, LIVE_FLUSH_TIMEOUT_S)

    def close(self) -> None:
        """Drop the live stream without sending more (the file is written only by :meth:`finish`)."""
        live, self.live = self.live, None
        if live is not None:
            _disconnect_within(live, LIVE_FLUSH_TIMEOUT_S)


def write_recording(path: Path, data: bytes | None) -> None:
    """A recording's bytes (:meth:`FlightRecording.encoded`) into ``path``, atomically."""
    if not data:
        raise OutputError(f"cannot write {str(path)!r}: Rerun produced no data for the recording")
    files.write_bytes(path, data)


def _disconnect_within(rec: rr.RecordingStream, timeout_s: float) -> None:
    """``rec.disconnect()`` in a daemon thread, waited on for at most ``timeout_s``: with no viewer
    listening a disconnect can wait for data that will never be taken, and must not hang the run."""
    import threading

    t = threading.Thread(target=rec.disconnect, daemon=True)
    t.start()
    t.join(timeout_s)


def _check_viewer_can_start() -> None:
    """``--spawn`` needs a Rerun viewer on PATH and a display to show it on; say so in one line."""
    import os
    import shutil
    import sys

    if shutil.which("rerun") is None and shutil.which("rerun", path=os.path.dirname(sys.executable)) is None:
        raise OutputError("--spawn: no Rerun viewer ('rerun') on PATH; install rerun-sdk where you can see a screen, or "
                          "open the run.rrd elsewhere with `rerun run.rrd`")
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise OutputError("--spawn: no display (DISPLAY and WAYLAND_DISPLAY unset) to show the Rerun viewer on; copy "
                          "run.rrd to a machine with a screen and open it with `rerun run.rrd`, or use --connect HOST:PORT")


def _scenario_markdown(scenario: Any) -> str:
    lines = [f"# Scenario `{scenario.name}`", ""]
    for section, values in scenario.to_dict().items():
        if not isinstance(values, dict):
            continue
        lines += [f"## [{section}]", "", "| key | value |", "|---|---|"]
        lines += [f"| `{k}` | {v} |" for k, v in values.items()]
        lines.append("")
    return "\n".join(lines)
