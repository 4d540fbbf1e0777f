"""The one trace schema: every recorded channel, with its unit, CSV column, Rerun entity and colour.

:data:`CHANNELS` is the single declaration. The :class:`Trace` the engine returns has one array per
channel (its fields are generated from the table), ``trace.csv`` has one column per channel (the
first eight in the order earlier versions wrote them), the Rerun recording one series per channel,
and replay and the FlightGear stream read them back by channel name. A new recorded quantity is one
row here plus the line in the run loop that records it.

Units: a channel's name carries its SI unit (``theta_rad``); its CSV column and Rerun series carry
the unit engineers read (``theta_deg``), ``scale`` converting one to the other.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

_DEG = 180.0 / math.pi


@dataclass(frozen=True)
class Shape:
    """One geom of the compiled vehicle, in the body frame (what sinks draw: :class:`VehicleDrawing`).

    Attributes:
        name: geom name (``body``, ``nose``, ``nozzle``, ``leg0``, ``foot0``, ...).
        kind: ``"cylinder"``, ``"capsule"``, ``"ellipsoid"``, ``"sphere"`` or ``"box"``.
        size_m: MuJoCo's size triple (radius/half-sizes/half-length, m).
        pos_m: centre in the body frame, m.
        quat_wxyz: orientation in the body frame (MuJoCo order).
        rgba: colour, 0..1.
    """

    name: str
    kind: str
    size_m: tuple[float, float, float]
    pos_m: tuple[float, float, float]
    quat_wxyz: tuple[float, float, float, float]
    rgba: tuple[float, float, float, float]


@dataclass(frozen=True)
class VehicleDrawing:
    """The vehicle as the sinks draw it (Rerun, FlightGear's aircraft), from the compiled MJCF:
    physics makes it once per flight (:func:`mpbft_mj.physics.model.vehicle_drawing`), so a sink
    needs neither MuJoCo nor the model builder.

    Attributes:
        shapes: the geoms, in the body frame, the nozzle at zero gimbal angle.
        gimbal_offset_m: how far the gimbal point is below the centre of mass, m.
        bounding_radius_m: the radius of a sphere about the centre of mass holding every geom, m.
    """

    shapes: tuple[Shape, ...]
    gimbal_offset_m: float
    bounding_radius_m: float


@dataclass(frozen=True)
class Channel:
    """One recorded quantity, sampled once per control period.

    Attributes:
        name: the :class:`Trace` attribute, SI unit in the name (rad, m, N, kg, s).
        csv: its ``trace.csv`` column, unit in the name.
        scale: CSV and Rerun value = ``scale`` x the Trace value (180/pi for rad -> deg).
        entity: its Rerun entity path (the CSV column's unit).
        label: the legend of its Rerun series.
        color: RGB of its Rerun series.
        description: what it is, frame and sign.
        six_dof: recorded for the 6-DOF vehicle only (``[simulation] dof = 6``); a planar flight's
            trace holds NaN there, and its ``trace.csv`` and recording leave it out.
    """

    name: str
    csv: str
    scale: float
    entity: str
    label: str
    color: tuple[int, int, int]
    description: str
    six_dof: bool = False


#: the sample time column (the Rerun timeline itself, not a series)
TIME = "t_s"

CHANNELS: tuple[Channel, ...] = (
    Channel("theta_rad", "theta_deg", _DEG, "plots/pitch/theta_deg", "pitch (deg)", (31, 119, 180),
            "pitch, rotation about body y, nose-up positive; 0 is vertical"),
    Channel("theta_ref_rad", "theta_ref_deg", _DEG, "plots/pitch/theta_ref_deg", "command (deg)", (40, 40, 40),
            "commanded pitch"),
    Channel("q_rad_s", "q_deg_s", _DEG, "plots/rate/q_deg_s", "pitch rate (deg/s)", (148, 103, 189),
            "pitch rate, nose-up positive"),
    Channel("u_rad", "u_rad", 1.0, "plots/control/u_rad", "u, gimbal command (rad)", (255, 127, 14),
            "the controller's gimbal command, computed at the sample and held until the next"),
    Channel("moment_n_m", "moment_nm", 1.0, "plots/moment/moment_nm", "control moment (N m)", (140, 86, 75),
            "the gimbal's control moment, k_delta x delivered angle x thrust / nominal thrust"),
    Channel("altitude_m", "altitude_m", 1.0, "plots/altitude/altitude_m", "altitude (m)", (31, 119, 180),
            "height of the centre of mass above the ground"),
    Channel("vz_m_s", "vz_m_s", 1.0, "plots/vertical_speed/vz_m_s", "vertical speed (m/s, up +)", (227, 119, 194),
            "vertical speed, up positive"),
    Channel("theta_meas_rad", "theta_meas_deg", _DEG, "plots/pitch/theta_measured_deg", "measured pitch (deg)",
            (148, 103, 189), "the pitch the controller saw (the true pitch with the ideal sensor)"),
    Channel("delta_rad", "delta_rad", 1.0, "plots/control/delta_rad", "gimbal angle delivered (rad)", (31, 119, 180),
            "the gimbal angle the actuator delivered (u with the ideal actuator)"),
    Channel("nozzle_rad", "nozzle_rad", 1.0, "plots/control/nozzle_rad", "nozzle angle drawn (rad)",
            (44, 160, 44), "the angle the drawn nozzle turns to about the gimbal point (delivered angle within the gimbal limit)"),
    Channel("p_term_rad", "p_term_rad", 1.0, "plots/pid/p_term_rad", "P term (rad)", (44, 160, 44),
            "the PID's proportional term"),
    Channel("i_term_rad", "i_term_rad", 1.0, "plots/pid/i_term_rad", "I term (rad)", (188, 189, 34),
            "the PID's integral term"),
    Channel("d_term_rad", "d_term_rad", 1.0, "plots/pid/d_term_rad", "D term (rad)", (23, 190, 207),
            "the PID's filtered derivative term"),
    Channel("thrust_n", "thrust_n", 1.0, "plots/thrust/thrust_n", "thrust (N)", (255, 127, 14),
            "engine thrust decided at the sample"),
    Channel("mass_kg", "mass_kg", 1.0, "plots/mass/mass_kg", "mass (kg)", (23, 190, 207),
            "vehicle mass (falls with the propellant burnt)"),
    Channel("wind_x_m_s", "wind_x_m_s", 1.0, "plots/wind/wind_x_m_s", "wind, horizontal (m/s, +x)", (31, 119, 180),
            "the air's velocity at the vehicle, world x (downrange): steady + gust + turbulence"),
    Channel("wind_z_m_s", "wind_z_m_s", 1.0, "plots/wind/wind_z_m_s", "wind, vertical (m/s, up +)", (255, 127, 14),
            "the air's velocity at the vehicle, world z (up)"),
    Channel("aero_moment_n_m", "aero_moment_nm", 1.0, "plots/moment/aero_moment_nm", "wind's aerodynamic moment (N m)",
            (214, 39, 40), "the wind's normal-force moment about the pitch axis (0 in still air)"),
    Channel("link_round_trip_s", "link_round_trip_s", 1.0, "plots/link/round_trip_s", "SIL round trip (s)",
            (127, 127, 127), "software in the loop: the wall-clock time from sending the state to the command "
            "that answered it (NaN without an external flight computer, or when no reply came in time)"),
    Channel("link_status", "link_status", 1.0, "plots/link/status", "SIL frame status", (214, 39, 40),
            "software in the loop: 0 answered in its control period, 2 not answered in it (the last command was "
            "held; a reply that came later is counted late in metrics.json); NaN without an external flight computer"),
    # the 6-DOF vehicle's other axes and horizontal motion (Euler angles: pitch about -y first, then
    # yaw about the pitched x, then roll about the body's long axis; mpbft_mj.physics.model6.attitude_euler_rad)
    Channel("psi_rad", "psi_deg", _DEG, "plots/yaw/psi_deg", "yaw (deg)", (31, 119, 180),
            "yaw, rotation about the pitched body x (nose toward -y positive)", True),
    Channel("psi_ref_rad", "psi_ref_deg", _DEG, "plots/yaw/psi_ref_deg", "yaw command (deg)", (40, 40, 40),
            "commanded yaw", True),
    Channel("phi_rad", "phi_deg", _DEG, "plots/roll/phi_deg", "roll (deg)", (31, 119, 180),
            "roll, rotation about the body's long axis (+z)", True),
    Channel("phi_ref_rad", "phi_ref_deg", _DEG, "plots/roll/phi_ref_deg", "roll command (deg)", (40, 40, 40),
            "commanded roll", True),
    Channel("yaw_rate_rad_s", "yaw_rate_deg_s", _DEG, "plots/rate/yaw_rate_deg_s", "yaw rate (deg/s)",
            (255, 127, 14), "body angular rate about +x", True),
    Channel("roll_rate_rad_s", "roll_rate_deg_s", _DEG, "plots/rate/roll_rate_deg_s", "roll rate (deg/s)",
            (44, 160, 44), "body angular rate about +z (the long axis)", True),
    Channel("u_yaw_rad", "u_yaw_rad", 1.0, "plots/control/u_yaw_rad", "u yaw, gimbal command (rad)", (214, 39, 40),
            "the yaw loop's gimbal command, before the actuator model", True),
    Channel("roll_torque_n_m", "roll_torque_nm", 1.0, "plots/moment/roll_torque_nm", "roll torque (N m)",
            (188, 189, 34), "the roll actuator's torque about +z, within its limit", True),
    Channel("x_m", "x_m", 1.0, "plots/position/x_m", "downrange x (m)", (31, 119, 180),
            "centre of mass downrange (world x) from the start", True),
    Channel("y_m", "y_m", 1.0, "plots/position/y_m", "crossrange y (m)", (255, 127, 14),
            "centre of mass crossrange (world y) from the start", True),
    Channel("vx_m_s", "vx_m_s", 1.0, "plots/velocity/vx_m_s", "downrange speed (m/s)", (31, 119, 180),
            "velocity, world x", True),
    Channel("vy_m_s", "vy_m_s", 1.0, "plots/velocity/vy_m_s", "crossrange speed (m/s)", (255, 127, 14),
            "velocity, world y", True),
    Channel("wind_y_m_s", "wind_y_m_s", 1.0, "plots/wind/wind_y_m_s", "wind, crossrange (m/s, +y)", (44, 160, 44),
            "the air's velocity at the vehicle, world y (crossrange)", True),
    Channel("delta_yaw_rad", "delta_yaw_rad", 1.0, "plots/control/delta_yaw_rad", "yaw gimbal angle delivered (rad)",
            (148, 103, 189), "the yaw gimbal angle the actuator model delivers (u_yaw_rad without one)", True),
)

BY_NAME: dict[str, Channel] = {c.name: c for c in CHANNELS}
NAMES: tuple[str, ...] = (TIME, *BY_NAME)
#: the planar vehicle's channels (every one but the 6-DOF ones), its names and its trace.csv header
PLANAR_CHANNELS: tuple[Channel, ...] = tuple(c for c in CHANNELS if not c.six_dof)
PLANAR_NAMES: tuple[str, ...] = (TIME, *(c.name for c in PLANAR_CHANNELS))
CSV_HEADER: tuple[str, ...] = (TIME, *(c.csv for c in PLANAR_CHANNELS))


def channels_for(dof: int) -> tuple[Channel, ...]:
    """The channels a vehicle model records (``[simulation] dof``)."""
    return CHANNELS if dof == 6 else PLANAR_CHANNELS


def csv_header(dof: int) -> tuple[str, ...]:
    """``trace.csv``'s header for a vehicle model."""
    return (TIME, *(c.csv for c in channels_for(dof)))

if len(set(NAMES)) != len(NAMES) or len({c.csv for c in CHANNELS}) != len(CHANNELS) \
        or len({c.entity for c in CHANNELS}) != len(CHANNELS):  # pragma: no cover - a wrong table must never ship
    raise RuntimeError("trace.CHANNELS: names, CSV columns and entities must be unique")


def _theta_deg(self) -> np.ndarray:
    return self.theta_rad * _DEG


def _theta_ref_deg(self) -> np.ndarray:
    return self.theta_ref_rad * _DEG


def _to_pandas(self) -> Any:
    """A ``pandas.DataFrame`` of every channel its vehicle model records (SI units, the :class:`Trace` names), indexed by
    ``t_s``, with the body quaternion as ``quat_w`` ... ``quat_z`` (NaN where not recorded)."""
    import pandas as pd

    data = {c.name: getattr(self, c.name) for c in channels_for(self.scenario.sim.dof)}
    q = np.asarray(self.quat_wxyz, dtype=float).reshape(len(self.t_s), 4) if len(self.t_s) else np.zeros((0, 4))
    for j, axis in enumerate("wxyz"):
        data[f"quat_{axis}"] = q[:, j]
    return pd.DataFrame(data, index=pd.Index(np.asarray(self.t_s), name=TIME))


def _csv_table(self) -> tuple[list[str], np.ndarray]:
    """Header and ``(n, 1 + channels)`` array of the ``trace.csv`` columns (the channels its
    vehicle model records: :func:`channels_for`)."""
    dof = self.scenario.sim.dof
    data = np.column_stack([self.t_s, *(getattr(self, c.name) * c.scale for c in channels_for(dof))])
    return list(csv_header(dof)), data


def _len(self) -> int:
    return len(self.t_s)


_DOC = """What a flight produced, one row per control sample (the sample at ``t = 0`` and the one at
the end included). State values are those at the sample time, before the step; commands are those
computed at that sample and held until the next one. Generated from :data:`CHANNELS`:

    t_s: sample times, s.
""" + "".join(f"    {c.name}: {c.description}.\n" for c in CHANNELS) + """    quat_wxyz: body orientation from MuJoCo, (n, 4), w first.
    complete: False when the run stopped early; ``stop_reason`` then says why.
    events: what happened on the way (``touchdown``: time and state at first ground contact;
        ``engine_cutoff_s``, ``propellant_exhausted_s``, ``tipped_over_s``, ``end``).
"""

Trace = dataclasses.make_dataclass(
    "Trace",
    [("scenario", Any), (TIME, np.ndarray), *((c.name, np.ndarray) for c in CHANNELS), ("quat_wxyz", np.ndarray),
     ("complete", bool, field(default=True)), ("stop_reason", "str | None", field(default=None)),
     ("wall_time_s", float, field(default=0.0, compare=False)),
     ("events", dict, field(default_factory=dict, compare=False))],
    namespace={"__len__": _len, "csv_table": _csv_table, "to_pandas": _to_pandas, "theta_deg": property(_theta_deg),
               "theta_ref_deg": property(_theta_ref_deg), "__doc__": _DOC, "__module__": __name__},
)


def from_columns(scenario: Any, columns: dict[str, list[float] | np.ndarray], quat: Any, *, complete: bool,
                 stop_reason: str | None, start: int = 0, stop: int | None = None) -> Any:
    """A :class:`Trace` from recorded columns (every name in :data:`NAMES`), rows ``start:stop``."""
    missing = [n for n in NAMES if n not in columns]
    if missing:
        raise KeyError(f"trace columns missing: {', '.join(missing)}")
    arrays = {n: np.asarray(columns[n][start:stop], dtype=float) for n in NAMES}
    q = np.asarray(quat[start:stop], dtype=float).reshape(-1, 4)
    return Trace(scenario=scenario, quat_wxyz=q, complete=complete, stop_reason=stop_reason, **arrays)


def empty(scenario: Any, stop_reason: str) -> Any:
    """The :class:`Trace` of a run that stopped before its first sample (no rows)."""
    return from_columns(scenario, {n: () for n in NAMES}, np.zeros((0, 4)), complete=False, stop_reason=stop_reason)
