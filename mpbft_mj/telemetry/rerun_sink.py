"""Rerun recordings of flights: a sink fed from the recorded :class:`~mpbft_mj.sim.Trace`.

The simulator never imports this module. Everything on the ``sim_time`` timeline (seconds) goes in
with ``send_columns``; static data (geometry, scenario, metrics, software) is logged once.

Entities:

* ``plots/...``: the time series listed in :data:`SERIES` (pitch, command, error, rate, u, control
  moment, P/I/D terms, altitude, vertical speed), each a named, coloured line;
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

from ..errors import ConfigError, OutputError
from ..model import RocketModel, Shape, vehicle_shapes
from ..sim import Trace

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


SERIES: tuple[Series, ...] = (
    Series("plots/pitch/theta_deg", "pitch (deg)", (31, 119, 180), lambda t: t.theta_rad * _DEG),
    Series("plots/pitch/theta_ref_deg", "command (deg)", (40, 40, 40), lambda t: t.theta_ref_rad * _DEG),
    Series("plots/error/tracking_error_deg", "tracking error (deg)", (214, 39, 40), lambda t: (t.theta_ref_rad - t.theta_rad) * _DEG),
    Series("plots/rate/q_deg_s", "pitch rate (deg/s)", (148, 103, 189), lambda t: t.q_rad_s * _DEG),
    Series("plots/control/u_rad", "u, gimbal command (rad)", (255, 127, 14), lambda t: t.u_rad),
    Series("plots/control/delta_rad", "gimbal angle delivered (rad)", (31, 119, 180), lambda t: t.delta_rad),
    Series("plots/control/nozzle_rad", "nozzle angle in the MJCF (rad)", (44, 160, 44), lambda t: t.nozzle_rad),
    Series("plots/pitch/theta_measured_deg", "measured pitch (deg)", (148, 103, 189), lambda t: t.theta_meas_rad * _DEG),
    Series("plots/pid/p_term_rad", "P term (rad)", (44, 160, 44), lambda t: t.p_term_rad),
    Series("plots/pid/i_term_rad", "I term (rad)", (188, 189, 34), lambda t: t.i_term_rad),
    Series("plots/pid/d_term_rad", "D term (rad)", (23, 190, 207), lambda t: t.d_term_rad),
    Series("plots/moment/moment_nm", "control moment (N m)", (140, 86, 75), lambda t: t.moment_n_m),
    Series("plots/altitude/altitude_m", "altitude (m)", (31, 119, 180), lambda t: t.altitude_m),
    Series("plots/vertical_speed/vz_m_s", "vertical speed (m/s, up +)", (227, 119, 194), lambda t: t.vz_m_s),
    Series("plots/thrust/thrust_n", "thrust (N)", (255, 127, 14), lambda t: t.thrust_n),
    Series("plots/mass/mass_kg", "mass (kg)", (23, 190, 207), lambda t: t.mass_kg),
    Series("plots/wind/wind_x_m_s", "wind, horizontal (m/s, +x)", (31, 119, 180), lambda t: t.wind_x_m_s),
    Series("plots/wind/wind_z_m_s", "wind, vertical (m/s, up +)", (255, 127, 14), lambda t: t.wind_z_m_s),
    Series("plots/moment/aero_moment_nm", "wind's aerodynamic moment (N m)", (214, 39, 40), lambda t: t.aero_moment_n_m),
)

#: ``trace.csv`` column -> the entity that holds it (``t_s`` is the timeline itself).
CSV_ENTITIES: dict[str, str] = {
    "theta_deg": "plots/pitch/theta_deg",
    "theta_ref_deg": "plots/pitch/theta_ref_deg",
    "q_deg_s": "plots/rate/q_deg_s",
    "u_rad": "plots/control/u_rad",
    "moment_nm": "plots/moment/moment_nm",
    "altitude_m": "plots/altitude/altitude_m",
    "vz_m_s": "plots/vertical_speed/vz_m_s",
}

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


def blueprint() -> rrb.Blueprint:
    """3D view beside stacked time-series panels, with the metrics and parameters in tabs."""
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
    host, sep, port = addr.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(f"--connect {addr!r}: expected HOST:PORT (e.g. 127.0.0.1:9876) or a rerun+http:// URL")
    return f"rerun+http://{host}:{port}/proxy"


class FlightRecording:
    """One flight's recording stream and what goes into it.

    Args:
        path: the ``.rrd`` file to write (None: memory only, for tests).
        rocket: the compiled model, for the geometry.
        spawn: also stream to a newly spawned viewer.
        connect: also stream to a running viewer (``HOST:PORT`` or URL).
        recording_id: stable id (a run's folder name, say).
    """

    def __init__(
        self,
        path: Path | None,
        rocket: RocketModel,
        *,
        spawn: bool = False,
        connect: str | None = None,
        recording_id: str | None = None,
    ) -> None:
        self.rocket = rocket
        self.path = path
        self.rec = rr.RecordingStream(APP_ID, recording_id=recording_id, send_properties=False)
        self.memory = None
        sinks: list[Any] = []
        if spawn:
            try:
                rr.spawn(connect=False, recording=self.rec)
            except Exception as exc:  # noqa: BLE001 - the viewer is optional; the file is not
                raise OutputError(f"cannot spawn the Rerun viewer: {exc}") from None
            sinks.append(rr.GrpcSink())
        if connect:
            sinks.append(rr.GrpcSink(normalise_address(connect)))
        if path is not None:
            sinks.append(rr.FileSink(str(path)))
        if sinks:
            try:
                self.rec.set_sinks(*sinks, default_blueprint=blueprint())
            except Exception as exc:  # noqa: BLE001
                raise OutputError(f"cannot open the recording {str(path)!r}: {exc}") from None
        else:
            self.memory = self.rec.memory_recording()
            self.rec.send_blueprint(blueprint())
        self._sent = 0
        self._static_done = False

    # -- static ------------------------------------------------------------------------------

    def log_static(self, trace_or_scenario: Any) -> None:
        """Series styles, geometry, ground and scenario: once, before any sample."""
        if self._static_done:
            return
        self._static_done = True
        rec = self.rec
        scenario = getattr(trace_or_scenario, "scenario", trace_or_scenario)
        for s in SERIES:
            rec.log(s.entity, rr.SeriesLines(colors=[s.color], names=[s.name], widths=[1.5]), static=True)
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rec.log("world/ground", rr.Boxes3D(centers=[[0.0, 0.0, -0.05]], half_sizes=[[150.0, 150.0, 0.05]],
                                           colors=[[96, 98, 100]], fill_mode="solid"), static=True)
        rec.log("world/pad", rr.Cylinders3D(lengths=[0.02], radii=[12.0], centers=[[0.0, 0.0, 0.01]],
                                           colors=[[200, 200, 60]], fill_mode="solid"), static=True)
        gimbal_z = -self.rocket.gimbal_offset_m
        for shape in vehicle_shapes(self.rocket):
            if shape.name == "nozzle":
                rel = (shape.pos_m[0], shape.pos_m[1], shape.pos_m[2] - gimbal_z)
                self._log_shape(f"{GIMBAL_ENTITY}/nozzle", shape, rel)
            else:
                self._log_shape(f"{POSE_ENTITY}/geoms/{shape.name}", shape, shape.pos_m)
        rec.log(GIMBAL_ENTITY, rr.Transform3D(translation=[0.0, 0.0, gimbal_z]), static=True)
        text = json.dumps(scenario.to_dict(), indent=2)
        rec.log(SCENARIO_JSON_ENTITY, rr.TextDocument(text, media_type=rr.MediaType.TEXT), static=True)
        rec.log("meta/scenario", rr.TextDocument(_scenario_markdown(scenario), media_type=rr.MediaType.MARKDOWN), static=True)

    def _log_shape(self, entity: str, shape: Shape, pos: tuple[float, float, float]) -> None:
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
        self.rec.log(entity, arch, static=True)

    # -- time series ---------------------------------------------------------------------------

    def _send(self, trace: Trace, start: int) -> None:
        """Send rows ``start:`` of ``trace`` in bulk (columns, not rows)."""
        self.log_static(trace)
        n = len(trace)
        if n <= start:
            return
        sl = slice(start, n)
        times = rr.TimeColumn(TIMELINE, duration=trace.t_s[sl])
        rec = self.rec
        for s in SERIES:
            rec.send_columns(s.entity, indexes=[times], columns=rr.Scalars.columns(scalars=s.values(trace)[sl]))
        pos = np.zeros((n - start, 3))
        pos[:, 2] = trace.altitude_m[sl]
        rec.send_columns(POSE_ENTITY, indexes=[times], columns=rr.Transform3D.columns(
            translation=pos, quaternion=quat_wxyz_to_xyzw(trace.quat_wxyz[sl])))
        # The MJCF's hinged nozzle, at the angle the flight turned it to (the delivered gimbal angle,
        # as far as the nozzle can turn): a positive angle turns it about +y (model.nozzle_quat_wxyz).
        rec.send_columns(GIMBAL_ENTITY, indexes=[times], columns=rr.Transform3D.columns(
            quaternion=_axis_y_quat_xyzw(trace.nozzle_rad[sl])))

    def on_progress(self, new_rows: Trace) -> None:
        """Live streaming: send rows recorded since the last call (``new_rows`` holds only those)."""
        self._send(new_rows, 0)
        self._sent += len(new_rows)

    @property
    def samples_sent(self) -> int:
        return self._sent

    # -- at the end -----------------------------------------------------------------------------

    def finish(self, trace: Trace, *, metrics_json: dict | None, metrics_markdown: str | None,
               cross_check_png: Path | None, software: dict[str, str]) -> None:
        """Log the samples not sent yet, the trajectory and the results; flush and close."""
        self._send(trace, self._sent)
        self._sent = len(trace)
        rec = self.rec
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
        self.close()

    def close(self) -> None:
        self.rec.flush()
        if self.memory is None:
            self.rec.disconnect()


def _scenario_markdown(scenario: Any) -> str:
    lines = [f"# Scenario `{scenario.name}`", ""]
    for section, values in scenario.to_dict().items():
        if not isinstance(values, dict):
            continue
        lines += [f"## [{section}]", "", "| key | value |", "|---|---|"]
        lines += [f"| `{k}` | {v} |" for k, v in values.items()]
        lines.append("")
    return "\n".join(lines)
