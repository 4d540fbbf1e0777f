"""FlightGear's native-FDM packet (FGNetFDM v24): its fields, their encoding, and the packet of
each sample of a flight (:class:`PacketBuilder`: the vehicle's state in FlightGear's units and
frames, positioned at the scenario's site). The stream that sends them is
:mod:`mpbft_mj.sinks.flightgear`.
"""

from __future__ import annotations

import math
import struct
import time
from dataclasses import dataclass
from typing import Iterator, Sequence

import numpy as np

from ..config import Scenario
from ..errors import ConfigError

FDM_VERSION = 24
FT_PER_M = 1.0 / 0.3048
KT_PER_M_S = 3600.0 / 1852.0
RHO0_KG_M3 = 1.225  # sea-level density of the 1976 standard, for calibrated airspeed

#: (field name with unit, struct code, count). The one declaration of the wire layout.
FIELDS: tuple[tuple[str, str, int], ...] = (
    ("version", "I", 1), ("padding", "I", 1),
    ("longitude_rad", "d", 1), ("latitude_rad", "d", 1), ("altitude_m", "d", 1),
    ("agl_m", "f", 1), ("phi_rad", "f", 1), ("theta_rad", "f", 1), ("psi_rad", "f", 1),
    ("alpha_rad", "f", 1), ("beta_rad", "f", 1),
    ("phidot_rad_s", "f", 1), ("thetadot_rad_s", "f", 1), ("psidot_rad_s", "f", 1),
    ("vcas_kt", "f", 1), ("climb_rate_ft_s", "f", 1),
    ("v_north_ft_s", "f", 1), ("v_east_ft_s", "f", 1), ("v_down_ft_s", "f", 1),
    ("v_body_u_ft_s", "f", 1), ("v_body_v_ft_s", "f", 1), ("v_body_w_ft_s", "f", 1),
    ("a_x_pilot_ft_s2", "f", 1), ("a_y_pilot_ft_s2", "f", 1), ("a_z_pilot_ft_s2", "f", 1),
    ("stall_warning", "f", 1), ("slip_deg", "f", 1),
    ("num_engines", "I", 1), ("eng_state", "I", 4), ("rpm", "f", 4), ("fuel_flow_gph", "f", 4),
    ("fuel_px_psi", "f", 4), ("egt_degf", "f", 4), ("cht_degf", "f", 4), ("mp_osi", "f", 4),
    ("tit_degf", "f", 4), ("oil_temp_degf", "f", 4), ("oil_px_psi", "f", 4),
    ("num_tanks", "I", 1), ("fuel_quantity_gal", "f", 4),
    ("num_wheels", "I", 1), ("wow", "I", 3), ("gear_pos_norm", "f", 3), ("gear_steer_norm", "f", 3),
    ("gear_compression_norm", "f", 3),
    ("cur_time_s", "I", 1), ("warp_s", "i", 1), ("visibility_m", "f", 1),
    ("elevator_norm", "f", 1), ("elevator_trim_tab_norm", "f", 1), ("left_flap_norm", "f", 1),
    ("right_flap_norm", "f", 1), ("left_aileron_norm", "f", 1), ("right_aileron_norm", "f", 1),
    ("rudder_norm", "f", 1), ("nose_wheel_norm", "f", 1), ("speedbrake_norm", "f", 1), ("spoilers_norm", "f", 1),
)

PACKET = struct.Struct(">" + "".join(f"{n}{c}" if n > 1 else c for _, c, n in FIELDS))
PACKET_SIZE = 408
if PACKET.size != PACKET_SIZE:  # pragma: no cover - a wrong table must never ship
    raise ImportError(f"FGNetFDM v24 layout is {PACKET.size} bytes, expected {PACKET_SIZE}")

#: phi, theta, psi: three float32 in a row, read back from each packet sent (the stream's log)
_EULER = struct.Struct(">3f")
_EULER_OFFSET = struct.calcsize(">" + "".join(f"{n}{c}" for _, c, n in FIELDS[:FIELDS.index(("phi_rad", "f", 1))]))

_SLOTS: dict[str, tuple[int, int]] = {}
_pos = 0
for _name, _code, _n in FIELDS:
    _SLOTS[_name] = (_pos, _n)
    _pos += _n
_N_VALUES = _pos

#: FGNetFDM engine states.
ENGINE_OFF, ENGINE_CRANKING, ENGINE_RUNNING = 0, 1, 2

#: The FlightGear versions the stream and the aircraft were tested with (tests/test_flightgear_real.py).
TESTED_FLIGHTGEAR_VERSIONS = ("2020.3.16 (Debian 12 package flightgear 1:2020.3.16+dfsg-1)",)


_ZEROS: tuple[float | int, ...] = tuple(0 if code in "Ii" else 0.0 for _, code, n in FIELDS for _ in range(n))


def encode(values: dict[str, float | int | Sequence[float]]) -> bytes:
    """Pack a mapping of :data:`FIELDS` names to values (missing ones are 0) into 408 bytes.
    Integer fields (``I``/``i``) take ints."""
    flat = list(_ZEROS)
    for name, value in values.items():
        try:
            start, n = _SLOTS[name]
        except KeyError:
            raise ConfigError(f"unknown FGNetFDM field {name!r}") from None
        if n == 1:
            flat[start] = value  # type: ignore[assignment]
        else:
            seq = list(value)  # type: ignore[arg-type]
            flat[start:start + len(seq)] = seq
    flat[0] = FDM_VERSION
    return PACKET.pack(*flat)


def decode(packet: bytes) -> dict[str, float | int | tuple]:
    """Unpack 408 bytes into a mapping of :data:`FIELDS` names (arrays as tuples)."""
    if len(packet) != PACKET_SIZE:
        raise ValueError(f"FGNetFDM packet must be {PACKET_SIZE} bytes, got {len(packet)}")
    flat = PACKET.unpack(packet)
    return {name: (flat[s] if n == 1 else tuple(flat[s:s + n])) for name, (s, n) in _SLOTS.items()}


# --------------------------------------------------------------------------------------------
# from the simulation's state to the packet


@dataclass(frozen=True)
class StreamSample:
    """What one packet says, in the simulation's units (SI, rad)."""

    t_s: float
    theta_rad: float
    q_rad_s: float
    altitude_m: float  # CoM height above the ground
    vz_m_s: float  # up positive
    az_m_s2: float  # vertical acceleration, up positive
    u_rad: float  # the nozzle's gimbal angle (as the actuator delivered it), rad
    thrust_n: float
    x_m: float = 0.0  # 6-DOF: downrange from the start (along the site's heading), m
    y_m: float = 0.0  # 6-DOF: crossrange from the start (to the left of downrange), m
    psi_rad: float = 0.0  # 6-DOF: yaw, the package's second Euler angle (mpbft_mj.physics.model6.attitude_euler_rad)
    phi_rad: float = 0.0  # 6-DOF: roll, the package's third Euler angle
    yaw_rate_rad_s: float = 0.0  # 6-DOF: body rate about the body x axis
    roll_rate_rad_s: float = 0.0  # 6-DOF: body rate about the long (z) axis
    vx_m_s: float = 0.0  # 6-DOF: downrange velocity
    vy_m_s: float = 0.0  # 6-DOF: crossrange velocity
    ax_m_s2: float = 0.0  # 6-DOF: downrange acceleration
    ay_m_s2: float = 0.0  # 6-DOF: crossrange acceleration
    u_yaw_rad: float = 0.0  # 6-DOF: the nozzle's yaw gimbal angle, rad

    @property
    def six_dof(self) -> bool:
        """Whether anything off the pitch plane is set (then the packet carries the whole attitude)."""
        return any((self.x_m, self.y_m, self.psi_rad, self.phi_rad, self.yaw_rate_rad_s, self.roll_rate_rad_s,
                    self.vx_m_s, self.vy_m_s, self.ax_m_s2, self.ay_m_s2, self.u_yaw_rad))


def _slot(name: str) -> int:
    return _SLOTS[name][0]


class PacketBuilder:
    """Builds the packet of a :class:`StreamSample` for one scenario. The fields that do not change
    during a flight are filled once; the stream builds 50 packets a second."""

    def __init__(self, scenario: Scenario) -> None:
        site = scenario.site
        self.elevation_m = site.elevation_m
        base = list(_ZEROS)
        for name, value in {
            "version": FDM_VERSION,
            "longitude_rad": math.radians(site.longitude_deg),
            "latitude_rad": math.radians(site.latitude_deg),
            "phi_rad": 0.0,
            "psi_rad": math.radians(site.heading_deg % 360.0),
            "num_engines": 1,
            "num_tanks": 0,
            "num_wheels": 0,
            "warp_s": 0,
            "visibility_m": 20000.0,
        }.items():
            base[_slot(name)] = value
        self._base = base
        self.lat0_rad, self.lon0_rad = math.radians(site.latitude_deg), math.radians(site.longitude_deg)
        self.heading_rad = math.radians(site.heading_deg % 360.0)
        self.limit_rad = math.radians(scenario.controller.gimbal_limit_deg)
        self.g = scenario.sim.gravity_m_s2
        from ..physics.air import density_lookup  # the flight's own table (numba: imported when a packet is built)

        self.rho = density_lookup(offset_m=site.elevation_m)

    def north_east_m(self, x_m: float, y_m: float) -> tuple[float, float]:
        """A downrange ``x`` (along the site's heading) and crossrange ``y`` (to its left) offset as
        north and east, m."""
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        return x_m * c + y_m * s, x_m * s - y_m * c

    def nozzle_norm(self, angle_rad: float) -> float:
        """The nozzle angle as ``/surface-positions/elevator-pos-norm``: over the gimbal limit, in [-1, 1]
        (the aircraft model turns its nozzle by that times the limit)."""
        return max(-1.0, min(1.0, angle_rad / self.limit_rad))

    def packet(self, sample: StreamSample, *, wall_time_s: float | None = None) -> bytes:
        """The 408-byte packet for one sample, in FlightGear's units."""
        theta = sample.theta_rad
        sin_t, cos_t = math.sin(theta), math.cos(theta)
        v_down = -sample.vz_m_s
        f_up = sample.az_m_s2 + self.g  # specific force (what an accelerometer reads), up
        eas = abs(sample.vz_m_s) * math.sqrt(self.rho(sample.altitude_m) / RHO0_KG_M3)  # ~ CAS at low Mach
        flat = self._base.copy()
        if sample.x_m or sample.y_m:  # a 6-DOF flight's drift: downrange along the heading, crossrange to its left
            north, east = self.north_east_m(sample.x_m, sample.y_m)
            flat[_I_LAT] = self.lat0_rad + north / EARTH_RADIUS_M
            flat[_I_LON] = self.lon0_rad + east / (EARTH_RADIUS_M * math.cos(self.lat0_rad))
        flat[_I_ALT] = self.elevation_m + sample.altitude_m  # MSL, m
        flat[_I_AGL] = sample.altitude_m
        flat[_I_THETA] = theta
        flat[_I_THETADOT] = sample.q_rad_s
        flat[_I_VCAS] = eas * KT_PER_M_S
        flat[_I_CLIMB] = sample.vz_m_s * FT_PER_M
        flat[_I_VDOWN] = v_down * FT_PER_M
        # body axes (x fwd, z down) of a vehicle moving straight up or down
        flat[_I_U] = -sin_t * v_down * FT_PER_M
        flat[_I_W] = cos_t * v_down * FT_PER_M
        flat[_I_AX] = sin_t * f_up * FT_PER_M
        flat[_I_AZ] = -cos_t * f_up * FT_PER_M
        if sample.six_dof:
            self._attitude_3d(sample, flat)
        flat[_I_ENG] = ENGINE_RUNNING if sample.thrust_n > 0 else ENGINE_OFF
        flat[_I_TIME] = int(wall_time_s if wall_time_s is not None else time.time())
        # The gimbal deflection normalised to the gimbal's limit: the aircraft model turns the
        # nozzle by /surface-positions/elevator-pos-norm.
        flat[_I_ELEV] = self.nozzle_norm(sample.u_rad)
        return PACKET.pack(*flat)


    def body_to_ned(self, theta_rad: float, psi_rad: float, phi_rad: float) -> np.ndarray:
        """FlightGear's body-to-NED matrix of the package's (pitch, yaw, roll): ``Rz(heading) C R C``
        (see the module)."""
        ct, st = math.cos(theta_rad), math.sin(theta_rad)
        cp, sp = math.cos(psi_rad), math.sin(psi_rad)
        cf, sf = math.cos(phi_rad), math.sin(phi_rad)
        ry = np.array([[ct, 0.0, -st], [0.0, 1.0, 0.0], [st, 0.0, ct]])  # about y by -theta
        rx = np.array([[1.0, 0.0, 0.0], [0.0, cp, -sp], [0.0, sp, cp]])
        rz = np.array([[cf, -sf, 0.0], [sf, cf, 0.0], [0.0, 0.0, 1.0]])
        c = np.diag([1.0, -1.0, -1.0])
        ch, sh = math.cos(self.heading_rad), math.sin(self.heading_rad)
        heading = np.array([[ch, -sh, 0.0], [sh, ch, 0.0], [0.0, 0.0, 1.0]])
        return heading @ c @ (ry @ rx @ rz) @ c

    def _attitude_3d(self, sample: StreamSample, flat: list) -> None:
        """A 6-DOF sample's Euler angles and rates, NED and body velocity and specific force."""
        m = self.body_to_ned(sample.theta_rad, sample.psi_rad, sample.phi_rad)
        theta = math.asin(max(-1.0, min(1.0, -m[2, 0])))
        phi = math.atan2(m[2, 1], m[2, 2])
        psi = math.atan2(m[1, 0], m[0, 0]) % (2.0 * math.pi)
        north, east = self.north_east_m(sample.vx_m_s, sample.vy_m_s)
        v_ned = np.array([north, east, -sample.vz_m_s])
        a_north, a_east = self.north_east_m(sample.ax_m_s2, sample.ay_m_s2)
        f_ned = np.array([a_north, a_east, -sample.az_m_s2 - self.g])  # specific force: a - g
        u, v, w = m.T @ v_ned
        fx, fy, fz = m.T @ f_ned
        p, q, r = sample.yaw_rate_rad_s, sample.q_rad_s, -sample.roll_rate_rad_s  # C omega
        cf, sf, ct = math.cos(phi), math.sin(phi), math.cos(theta)
        turn = q * sf + r * cf
        flat[_I_PHI], flat[_I_THETA], flat[_I_PSI] = phi, theta, psi
        flat[_I_PHIDOT] = p + turn * math.tan(theta)
        flat[_I_THETADOT] = q * cf - r * sf
        flat[_I_PSIDOT] = turn / ct if abs(ct) > 1e-9 else 0.0
        flat[_I_VNORTH], flat[_I_VEAST] = north * FT_PER_M, east * FT_PER_M
        flat[_I_U], flat[_I_V], flat[_I_W] = u * FT_PER_M, v * FT_PER_M, w * FT_PER_M
        flat[_I_AX], flat[_I_AY], flat[_I_AZ] = fx * FT_PER_M, fy * FT_PER_M, fz * FT_PER_M
        speed = math.sqrt(north * north + east * east + sample.vz_m_s ** 2)
        flat[_I_VCAS] = speed * math.sqrt(self.rho(sample.altitude_m) / RHO0_KG_M3) * KT_PER_M_S
        # the yaw axis' nozzle deflection: the aircraft model's rudder (the pitch axis' is its elevator)
        flat[_I_RUDDER] = self.nozzle_norm(sample.u_yaw_rad)


(_I_PHI, _I_PSI, _I_PHIDOT, _I_PSIDOT, _I_VNORTH, _I_VEAST, _I_V, _I_AY, _I_RUDDER) = (_slot(n) for n in (
    "phi_rad", "psi_rad", "phidot_rad_s", "psidot_rad_s", "v_north_ft_s", "v_east_ft_s", "v_body_v_ft_s",
    "a_y_pilot_ft_s2", "rudder_norm"))
(_I_ALT, _I_AGL, _I_THETA, _I_THETADOT, _I_VCAS, _I_CLIMB, _I_VDOWN, _I_U, _I_W, _I_AX, _I_AZ, _I_ENG, _I_TIME,
 _I_ELEV, _I_LAT, _I_LON) = (_slot(n) for n in (
    "altitude_m", "agl_m", "theta_rad", "thetadot_rad_s", "vcas_kt", "climb_rate_ft_s", "v_down_ft_s",
    "v_body_u_ft_s", "v_body_w_ft_s", "a_x_pilot_ft_s2", "a_z_pilot_ft_s2", "eng_state", "cur_time_s", "elevator_norm",
    "latitude_rad", "longitude_rad"))

#: the sphere FlightGear's geodetic position is converted on for a flight's few hundred metres of
#: drift (WGS-84's mean radius; the ellipsoid's flattening moves a 1 km offset by under 4 m), m
EARTH_RADIUS_M = 6_371_008.8


def fields_for(sample: StreamSample, scenario: Scenario, *, wall_time_s: float | None = None) -> dict[str, object]:
    """The packet of one sample of ``scenario``, decoded back to named fields (for inspection)."""
    return decode(PacketBuilder(scenario).packet(sample, wall_time_s=wall_time_s))


def samples_from_arrays(t_s: np.ndarray, theta_rad: np.ndarray, q_rad_s: np.ndarray, altitude_m: np.ndarray,
                        vz_m_s: np.ndarray, u_rad: np.ndarray, thrust_n: np.ndarray | float,
                        *, period_s: float = 0.02, six_dof: dict[str, np.ndarray] | None = None,
                        ) -> Iterator[StreamSample]:
    """One :class:`StreamSample` per ``period_s`` of recorded time (a trace or a recording);
    ``six_dof``: a 6-DOF flight's channels by trace name (:data:`SIX_DOF_CHANNELS`; NaN or absent: 0),
    the horizontal accelerations differentiated from its velocities as the vertical one is."""
    t_s = np.asarray(t_s, dtype=float)
    if len(t_s) < 2:
        return
    dt = float(np.median(np.diff(t_s)))
    every = max(1, int(round(period_s / dt)))
    az = np.gradient(np.asarray(vz_m_s, dtype=float), t_s)
    thrust = np.broadcast_to(np.asarray(thrust_n, dtype=float), t_s.shape)
    extra: dict[str, np.ndarray] = {}
    if six_dof:
        for field_name, channel in SIX_DOF_CHANNELS.items():
            values = six_dof.get(channel)
            if values is not None:
                extra[field_name] = np.nan_to_num(np.asarray(values, dtype=float))
        for a, v in (("ax_m_s2", "vx_m_s"), ("ay_m_s2", "vy_m_s")):
            if v in extra:
                extra[a] = np.gradient(extra[v], t_s)
    for i in range(0, len(t_s), every):
        yield StreamSample(float(t_s[i]), float(theta_rad[i]), float(q_rad_s[i]), float(altitude_m[i]),
                           float(vz_m_s[i]), float(az[i]), float(u_rad[i]), float(thrust[i]),
                           **{k: float(v[i]) for k, v in extra.items()})


#: a 6-DOF sample's fields and the trace channels they come from
SIX_DOF_CHANNELS = {"x_m": "x_m", "y_m": "y_m", "psi_rad": "psi_rad", "phi_rad": "phi_rad",
                    "yaw_rate_rad_s": "yaw_rate_rad_s", "roll_rate_rad_s": "roll_rate_rad_s",
                    "vx_m_s": "vx_m_s", "vy_m_s": "vy_m_s", "u_yaw_rad": "u_yaw_rad"}


# --------------------------------------------------------------------------------------------
# the UDP stream and its pacing


