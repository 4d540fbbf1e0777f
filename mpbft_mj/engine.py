"""The one engine: MuJoCo flies ``N`` vehicles (one up to a few hundred) in one compiled model,
the flight computer (:mod:`mpbft_mj.gnc`) decides their commands, and the package's passive forces
(pitch restoring moment, pitch damping, disturbances, the wind's normal force, drag) act on them.

A single flight is ``N = 1`` through the same code. Every law is written once over lanes
(:mod:`mpbft_mj.lanes`): Python floats for one vehicle, numpy arrays for many, bit-identical lane
by lane; each vehicle is its own kinematic tree and the collision filter keeps vehicles apart, so
a vehicle's trace does not depend on the batch it flew in (MuJoCo solves each contact island on
its own; ``tests/test_engine.py`` holds ``N = 1`` and ``N = 200`` to bit equality).

Only this module knows time, and the only clock is the count of physics steps. The flight
computer is outside the physics: the loop calls it once per control period, before the period's
first ``mj_step``, with the state at the sample time; its command goes into ``ctrl``, which MuJoCo
holds over the period's physics steps (every stage of each, under RK4 as under the one-stage
integrators). The passive forces (which depend on the state at each stage) are MuJoCo's passive
callback, the only callback installed.

Each vehicle stops on its own: when it leaves the attitude envelope (its trace ends there with the
reason), when its landing has settled or it tipped over; the others fly on. A stopped vehicle is
parked (held at rest, unpowered, clear of the ground) until the batch ends. MuJoCo's warnings cannot be
traced to a vehicle: in a batch of several, a warning flies each vehicle of that batch again alone,
where it stops only the vehicle it belongs to.

MuJoCo's callbacks are process-global: the passive callback is installed after the model is
compiled, guards on the model's address, and is always removed in a ``finally``
(:class:`PassiveCallback`).
"""

from __future__ import annotations

import bisect
import ctypes
import math
import struct
import sys
import time
from typing import Any, Callable, Sequence

import mujoco
import numpy as np

from . import atmosphere
from .errors import ConfigError, LinkError, SimulationDiverged
from .gnc import FlightComputer, Measurement
from .lanes import backend, item, lane
from .model import RocketModel, build_many
from .params import STANDARD_GRAVITY_M_S2, Scenario
from .trace import NAMES, PLANAR_NAMES, Trace, from_columns
from .wind import Wind, normal_force_moment_n_m

#: simulation options every vehicle of one model shares
SHARED_SIM = ("duration_s", "physics_dt_s", "control_period_s", "integrator", "linearized", "gravity_m_s2", "drag",
              "dof", "gimbal")


#: how the stop reason of a pitch-step flight that reached the ground begins
GROUND_STOP = "hit the ground at"

#: where a stopped vehicle waits for the rest of its batch, m (clear of the ground, inside the
#: atmosphere table)
PARK_ALTITUDE_M = 10_000.0


def batch_key(scenario: Scenario) -> tuple:
    """Scenarios with equal keys can fly in one model."""
    return tuple(getattr(scenario.sim, f) for f in SHARED_SIM)


#: the channels in the order the control sample writes its row
ROW = ("t_s", "theta_rad", "theta_ref_rad", "q_rad_s", "u_rad", "moment_n_m", "altitude_m", "vz_m_s",
       "theta_meas_rad", "delta_rad", "nozzle_rad", "p_term_rad", "i_term_rad", "d_term_rad", "thrust_n",
       "mass_kg", "wind_x_m_s", "wind_z_m_s", "aero_moment_n_m", "link_round_trip_s", "link_status")


class Recorder:
    """Columns written once per control sample, one per :data:`mpbft_mj.trace.NAMES` entry, and
    the body quaternion, for ``n_vehicles`` vehicles: arrays ``(n_samples,)`` for one vehicle,
    ``(n_samples, N)`` for several. ``rows[i]`` counts vehicle ``i``'s complete rows."""

    def __init__(self, n_samples: int = 0, n_vehicles: int = 1, channels: Sequence[str] | None = None,
                 dof: int = 2) -> None:
        shape = (n_samples,) if n_vehicles == 1 else (n_samples, n_vehicles)
        self.n_vehicles = n_vehicles
        #: the recorded channels (by default all that the vehicle model ``dof`` has); the others read back as NaN
        self.channels = tuple((NAMES if dof == 6 else PLANAR_NAMES) if channels is None else channels)
        unknown = [c for c in self.channels if c not in NAMES]
        if unknown:
            raise ConfigError(f"unknown trace channel(s) {', '.join(unknown)}; valid: {', '.join(NAMES)}")
        #: one vehicle recording every channel of its model: one row of a table per sample (the
        #: columns are its views), written in one assignment where the channels are in the table's order
        self.table = np.zeros((n_samples, len(self.channels))) if n_vehicles == 1 and channels is None else None
        if self.table is not None:
            self.cols: dict[str, np.ndarray] = {k: self.table[:, j] for j, k in enumerate(self.channels)}
        else:
            self.cols = {k: np.zeros(shape) for k in self.channels}
        self.record_quat = channels is None
        rows = n_samples if self.record_quat else 0
        self.quat = np.zeros((rows, 4) if n_vehicles == 1 else (rows, n_vehicles, 4))
        self.rows = np.zeros(n_vehicles, dtype=int)
        self._nan: dict[tuple[int, int], np.ndarray] = {}

    def _unrecorded(self, stop: int, width: int) -> np.ndarray:
        """The NaN column (``width`` 1) or quaternion rows (4) of a channel not recorded, ``stop``
        rows: one read-only array shared by every trace and channel (a batch's traces would
        otherwise allocate one per channel and vehicle, a second of page faults at 250 x 20,000)."""
        out = self._nan.get((stop, width))
        if out is None:
            out = np.full(stop if width == 1 else (stop, width), np.nan)
            out.flags.writeable = False
            self._nan[(stop, width)] = out
        return out

    def trace(self, scenario: Scenario, i: int = 0, *, complete: bool, stop_reason: str | None,
              start: int = 0) -> Trace:
        """Vehicle ``i``'s rows ``start:`` recorded so far."""
        stop = int(self.rows[i])
        if self.n_vehicles == 1:
            cols, quat = dict(self.cols), self.quat
        else:
            cols = {k: v[:, i] for k, v in self.cols.items()}
            quat = self.quat[:, i]
        for name in NAMES:
            if name not in cols:
                cols[name] = self._unrecorded(stop, 1)
        if not self.record_quat:
            quat = self._unrecorded(stop, 4)
        return from_columns(scenario, cols, quat, complete=complete, stop_reason=stop_reason, start=start,
                            stop=stop)


class Engine:
    """Fly ``scenarios`` side by side in one model; :meth:`run` returns one :class:`Trace` each.

    Args:
        scenarios: what to fly; they must share the simulation options of :data:`SHARED_SIM`.
        rockets: an already compiled model for these scenarios (:func:`mpbft_mj.model.build_many`).
        on_sample: optional ``f(k, t_s)`` called by the loop after each control period, outside
            the physics; used by sinks that follow a run as it grows (e.g. a real-time pacer).
        channels: the trace channels to record (default: all, and the attitude quaternion).
            Campaigns record only what their scoring reads (a batch of 250 flights of 20 s holds
            800 MB of full traces); the others read back as NaN. The flight is the same.
        on_done: optional ``f(i, trace)`` called with vehicle ``i``'s final trace as soon as its
            run ends (it stopped, its landing settled, or the batch reached its end), while the
            others may still fly: a campaign scores and keeps each sample then, so an interrupt
            loses only the flights still in the air. A vehicle flown again (a batch that must be
            flown with its contact geoms, or one vehicle at a time after a MuJoCo warning) is
            reported again, with the same trace.
    """

    def __init__(self, scenarios: Sequence[Scenario], *, rockets: Sequence[RocketModel] | None = None,
                 on_sample: Callable[[int, float], None] | None = None,
                 channels: Sequence[str] | None = None,
                 on_done: Callable[[int, Trace], None] | None = None) -> None:
        scenarios = list(scenarios)
        if not scenarios:
            raise ConfigError("the engine needs at least one scenario")
        key = batch_key(scenarios[0])
        for s in scenarios[1:]:
            if batch_key(s) != key:
                bad = [f for f, a, b in zip(SHARED_SIM, batch_key(s), key) if a != b]
                raise ConfigError(f"vehicles flown in one model must share simulation.{', simulation.'.join(bad)}")
        self.scenarios = scenarios
        self.n = len(scenarios)
        self.rockets, self._contact_geoms = self._build(scenarios, rockets)
        if len(self.rockets) != self.n:
            raise ConfigError(f"{len(self.rockets)} compiled vehicles for {self.n} scenarios")
        self.model = self.rockets[0].model
        self.data = mujoco.MjData(self.model)
        self.xp = backend(self.n)
        #: the flight software: sensor, attitude law, actuator and throttle law (mpbft_mj.gnc)
        self.computer = FlightComputer(scenarios if self.n > 1 else scenarios[0])
        sim = scenarios[0].sim
        #: the windy vehicles' indices, and their wind over lanes (one Wind for all of them)
        self.windy = [i for i, s in enumerate(scenarios) if s.wind.enabled]
        one = len(self.windy) == 1  # one windy vehicle: its wind over floats
        self.wind = None if not self.windy else Wind(
            scenarios[self.windy[0]].wind if one else [scenarios[i].wind for i in self.windy],
            reference_area_m2=scenarios[self.windy[0]].vehicle.reference_area_m2 if one else
            [scenarios[i].vehicle.reference_area_m2 for i in self.windy],
            dt_s=sim.physics_dt_s, n_steps=sim.n_samples * sim.substeps, lateral=sim.dof == 6)
        self._windy_z = np.array([self.rockets[i].altitude_qpos for i in self.windy], dtype=int)
        self._windy_vz = np.array([self.rockets[i].altitude_dof for i in self.windy], dtype=int)
        self._all_windy = len(self.windy) == self.n
        self.on_sample = on_sample
        self.on_done = on_done
        self._wall0 = time.perf_counter()
        self.channels = None if channels is None else tuple(channels)
        self.recorder = Recorder(0, self.n, self.channels, dof=scenarios[0].sim.dof)
        self._k = 0
        self.events: list[dict] = [{} for _ in scenarios]
        self.stop_reason: list[str | None] = [None] * self.n

    def __new__(cls, scenarios: Any = (), *args: Any, **kwargs: Any) -> "Engine":
        # A 6-DOF scenario flies the same loop with the 6-DOF plant's laws (mpbft_mj.engine6).
        if isinstance(scenarios, Scenario):
            first = scenarios
        elif isinstance(scenarios, Sequence):
            first = scenarios[0] if len(scenarios) else None
        else:  # an iterator could not be looked into without losing its first scenario
            raise ConfigError(f"the engine takes a list of scenarios, not {type(scenarios).__name__}")
        if cls in (Engine, Flight) and isinstance(first, Scenario) and first.sim.dof == 6:
            from .engine6 import SIX_DOF

            cls = SIX_DOF[cls]
        return super().__new__(cls)

    def _build(self, scenarios: list[Scenario], rockets: Sequence[RocketModel] | None,
               contact: bool | None = None) -> tuple[list, bool]:
        """The compiled vehicles and whether their contact geoms are in the model. Several vehicles
        fly in a model without the parts only drawing needs, and pitch steps (flown clear of the
        ground) without the feet too; should a vehicle come within reach of the ground, the batch
        is flown again with them (``contact=True``: the flight up to there is the same)."""
        feet = (len(scenarios) == 1 or any(s.mode != "pitch-step" for s in scenarios)) if contact is None else contact
        built = list(rockets) if rockets is not None else build_many(scenarios, visual=len(scenarios) == 1, contact=feet)
        return built, feet or rockets is not None

    def _mass_dofs(self, r: Any) -> tuple[int, ...]:
        """The degrees of freedom whose diagonal mass (``dof_M0``) scales with a burning vehicle's mass."""
        return (r.altitude_dof, r.pitch_dof)

    def _engine_available(self) -> Callable[[Any], Any]:
        """``available(active)``: the lanes whose engine can fire (not cut off, propellant left,
        the vehicle flying), kept while nothing it depends on changes (a burning engine's mass
        changes every period; :meth:`_invalidate_available` forgets it on a cut-off or a stop)."""
        xp = self.xp
        floor = self._vehicle_lane(lambda s: s.vehicle.mass_kg - s.engine.propellant_kg)
        burns = any(s.engine.isp_s > 0.0 for s in self.scenarios)
        cache = [None]
        self._invalidate_available = lambda: cache.__setitem__(0, None)

        def available(active: Any) -> Any:
            if burns or cache[0] is None:
                cache[0] = xp.logical_not(self._engine_off | (self._mass <= floor + 1e-9)) & active
            return cache[0]

        return available

    def _body_mass_kg(self, vehicle_mass_kg: Any) -> Any:
        """The mass of the body that burns, for the vehicle's whole mass (the planar model's body is
        the whole vehicle)."""
        return vehicle_mass_kg

    def _tilt_deg(self, i: int) -> float:
        """Vehicle ``i``'s tilt from the vertical now, deg (the tip-over check after touchdown)."""
        return abs(math.degrees(self.data.qpos.item(self.rockets[i].pitch_qpos)))

    def _touchdown_state(self, i: int, qc: np.ndarray, vc: np.ndarray) -> dict[str, float]:
        """The touchdown record's state at the contact instant (``qc``, ``vc``: the model's
        positions and velocities then)."""
        r = self.rockets[i]
        theta, q = float(qc[r.pitch_qpos]), float(vc[r.pitch_dof])
        return {
            "vertical_speed_m_s": float(vc[r.altitude_dof]),
            # planar model: the CoM does not move sideways; the feet do, by q times their lever arm
            "lateral_speed_m_s": abs(q) * r.foot_depth_m,
            "tilt_deg": math.degrees(theta),
            "tilt_rate_deg_s": math.degrees(q),
        }

    # -- the vehicles' indices as lanes ----------------------------------------------------------

    def _index(self, attr: str) -> Any:
        values = [getattr(r, attr) for r in self.rockets]
        return values[0] if self.n == 1 else np.array(values)

    def _vehicle_lane(self, f: Callable[[Scenario], Any], dtype: type = float) -> Any:
        return lane([f(s) for s in self.scenarios], dtype)

    def _initial_state(self) -> None:
        """Each vehicle's initial state and thrust in the reset MjData."""
        d = self.data
        for r, s in zip(self.rockets, self.scenarios):
            d.qpos[r.altitude_qpos] = s.initial.altitude_m
            d.qvel[r.altitude_dof] = s.initial.vertical_speed_m_s
            d.qpos[r.pitch_qpos] = math.radians(s.initial.pitch_deg)
            d.qvel[r.pitch_dof] = math.radians(s.initial.pitch_rate_deg_s)
            d.ctrl[r.thrust_actuator] = s.vehicle.thrust_n

    def _initialise(self) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self._initial_state()
        self._quat_due: list[int | None] = [None]  # the sample whose quaternion is still to be taken
        self.computer.reset()
        if self.wind is not None:
            self.wind.reset()
        sim = self.scenarios[0].sim
        self.recorder = Recorder(sim.n_samples, self.n, self.channels, dof=sim.dof)
        self._k = 0
        self.events = [{} for _ in self.scenarios]
        for i, kind, _ in self.computer.laws:
            if kind == "python":  # the user's class names itself (describe()) in reports
                self.events[i]["controller"] = self.computer.describe(i)
        if self.computer.six:  # the 6-DOF vehicle's loops: each law and the axes it flies
            for i in range(self.n):
                self.events[i]["controller"] = self.computer.describe(i)
        self.stop_reason = [None] * self.n
        v = self._vehicle_lane
        zero = v(lambda s: 0.0)
        self._thrust = v(lambda s: s.vehicle.thrust_n)  # thrust decided at the last sample, N
        self._thrust_arm = self._thrust * v(lambda s: s.vehicle.moment_arm_m)  # its T l, N m
        self._mass = v(lambda s: s.vehicle.mass_kg)  # mass now, kg
        self._engine_off = v(lambda s: False, bool)
        self._air_x, self._air_z = zero, zero  # the air's velocity over the current physics step, m/s
        self._air_y = zero  # (crossrange: the 6-DOF vehicle's)
        self._active = v(lambda s: True, bool)
        #: the pitch-step vehicles (a lane; False when there is none), which stop at the ground
        steps = [s.mode == "pitch-step" for s in self.scenarios]
        self._pitch_steps = lane(steps, bool) if any(steps) else False
        self._alive = list(range(self.n))
        self._stopping: set[int] = set()  # vehicles with a sample to stop at
        self._step_start = 0.0
        self._rho = self._density()  # both callbacks use the same lookup
        self._aero_moment = self._aero() if self.windy else None

    # -- the plant, read and written as lanes ----------------------------------------------------

    def _accessors(self) -> tuple[Callable, ...]:
        """``read() -> (theta, q, z, vz)`` (copies), ``peek()`` (the same as live views into
        MjData for many vehicles: valid only until the state changes), and the readers and writers
        of the pitch and altitude passive forces, for one vehicle (scalar ``.item`` reads) or many
        (strided views)."""
        d = self.data
        qpos, qvel, qfrc = d.qpos, d.qvel, d.qfrc_passive
        ip, iv, iz, izv = (self._index(a) for a in ("pitch_qpos", "pitch_dof", "altitude_qpos", "altitude_dof"))
        if self.n == 1:
            def read() -> tuple[float, float, float, float]:
                return qpos.item(ip), qvel.item(iv), qpos.item(iz), qvel.item(izv)

            peek = read

            def pitch_force() -> float:
                return qfrc.item(iv)

            def altitude_force() -> float:
                return qfrc.item(izv)

            def set_pitch_force(value: float) -> None:
                qfrc[iv] = value

            def set_altitude_force(value: float) -> None:
                qfrc[izv] = value
        else:
            # Each vehicle's slide and hinge follow each other in qpos, qvel and qfrc, so strided
            # slices are live views into MjData: no gather or scatter in the callbacks.
            pairs = np.arange(0, 2 * self.n, 2)
            if not all(np.array_equal(a, pairs) for a in (iz, izv)) or not all(np.array_equal(a, pairs + 1) for a in (ip, iv)):
                raise RuntimeError("unexpected layout of the vehicles' joints")  # pragma: no cover
            th_v, z_v, q_v, vz_v = qpos[1::2], qpos[0::2], qvel[1::2], qvel[0::2]
            fq_v, fz_v = qfrc[1::2], qfrc[0::2]

            def read() -> tuple[np.ndarray, ...]:
                return th_v.copy(), q_v.copy(), z_v.copy(), vz_v.copy()

            def peek() -> tuple[np.ndarray, ...]:  # live views: for reading within a callback only
                return th_v, q_v, z_v, vz_v

            def pitch_force() -> np.ndarray:
                return fq_v

            def altitude_force() -> np.ndarray:
                return fz_v

            def set_pitch_force(value: np.ndarray) -> None:
                fq_v[:] = value

            def set_altitude_force(value: np.ndarray) -> None:
                fz_v[:] = value

        return read, peek, pitch_force, set_pitch_force, altitude_force, set_altitude_force

    # -- the laws over lanes -----------------------------------------------------------------------

    def _disturbance_slots(self) -> tuple[list[tuple], list[tuple]]:
        """The disturbances as slots of lanes ``(start, magnitude, duration, is_pulse)``, jumps
        (steps, pulses) and ramps apart; vehicles with fewer get empty slots (start far in the
        future, magnitude 0), which add exactly 0."""
        jumps = [[x for x in s.disturbances if x.kind != "ramp"] for s in self.scenarios]
        ramps = [[x for x in s.disturbances if x.kind == "ramp"] for s in self.scenarios]

        def slots(per_vehicle: list[list]) -> list[tuple]:
            out = []
            for j in range(max(len(x) for x in per_vehicle)):
                rows = [x[j] if j < len(x) else None for x in per_vehicle]
                out.append((
                    lane([1e300 if r is None else r.start_s for r in rows]),
                    lane([0.0 if r is None else r.magnitude_n_m for r in rows]),
                    lane([1.0 if r is None else r.duration_s for r in rows]),
                    lane([r is not None and r.kind == "pulse" for r in rows], bool),
                ))
            return out

        return slots(jumps), slots(ramps)

    def _disturbance_law(self) -> Callable[[float], Any] | None:
        """``m_dist(t_stage)``: the disturbance torque about the pitch axis over lanes, N m (None
        when no vehicle has one). Steps and pulses are held over each physics step at their value
        at the step's start (RK4's last stage sits at t+h: a jump there belongs to the next step);
        ramps, continuous, are evaluated at the stage time. 1e-9 s puts an onset on the grid at its
        step."""
        xp = self.xp
        jumps, ramps = self._disturbance_slots()
        if not (jumps or ramps):
            return None
        # The jumps' torque is piecewise constant in t: every comparison below keeps its outcome
        # while no onset and no pulse end lies in (t_then, t_now]: counting the onsets and ends at
        # or before t (two bisections) tells when it must be evaluated again (the same bits).
        onsets = sorted(float(x) for start, _, _, _ in jumps for x in np.atleast_1d(start))
        ends = sorted(float(x) for start, _, dur, _ in jumps for x in np.atleast_1d(start + dur))
        held = [None, 0.0, None]  # (step start the jumps were evaluated at, their torque, outcomes)

        def m_dist(t_stage: float) -> Any:
            t0 = self._step_start
            if held[0] != t0:
                t = t0 + 1e-9
                outcomes = (bisect.bisect_right(onsets, t), bisect.bisect_right(ends, t))
                if outcomes != held[2]:
                    total = 0.0
                    for start, mag, dur, pulse in jumps:
                        total = total + xp.where(t < start, 0.0, xp.where(pulse & (t >= start + dur), 0.0, mag))
                    held[1], held[2] = total, outcomes
                held[0] = t0
            if not ramps:
                return held[1]  # (held + 0.0 would be the same bits: the sum starts from +0.0)
            ramp = 0.0
            for start, mag, dur, _ in ramps:
                ramp = ramp + xp.where(t_stage < start, 0.0, mag * xp.minimum(1.0, (t_stage - start) / dur))
            return held[1] + ramp

        return m_dist

    def _density(self) -> Callable[[Any], Any]:
        """``rho(z)`` over lanes: the air density at a CoM height above each vehicle's site, kg/m^3."""
        offsets = [s.site.elevation_m for s in self.scenarios]
        if self.n == 1:
            return atmosphere.density_lookup(offset_m=offsets[0])
        return atmosphere.density_lanes(np.array(offsets, dtype=float))

    def _quat_taker(self) -> Callable[[], None]:
        """``take()``: the body quaternion of the sample just recorded (``_quat_due``), from
        MuJoCo's kinematics of the sampled state, which the passive callback's first evaluation
        after the sample sees; called once per control period."""
        quat_due, xquat, ibody = self._quat_due, self.data.xquat, self._index("body_id")
        record, quat = self.recorder.record_quat, self.recorder.quat

        def take() -> None:
            if record:
                quat[quat_due[0]] = xquat[ibody]
            quat_due[0] = None

        return take

    def _make_passive(self) -> Callable[[int, int], None]:
        """``passive(model_address, data_address)``: the package's passive forces, added to
        ``qfrc_passive`` at every evaluation of the dynamics (:class:`PassiveCallback` installs it)."""
        xp, v = self.xp, self._vehicle_lane
        address, data = self.model._address, self.data
        # the state's live views (forces() reads them all before the callback writes qfrc_passive)
        _, peek, pitch_force, set_pitch_force, altitude_force, set_altitude_force = self._accessors()
        damping = v(lambda s: s.vehicle.pitch_damping_n_m_s_rad)
        sim = self.scenarios[0].sim
        linear, drag_on = sim.linearized, sim.drag
        half_cd_a = v(lambda s: 0.5 * s.vehicle.drag_coefficient * s.vehicle.reference_area_m2)
        rho = self._rho
        m_dist = self._disturbance_law()
        has_dist = m_dist is not None
        aero = self._aero_moment
        sin = xp.sin
        needs_rho = drag_on or aero is not None
        still_air = not self.windy  # the air's velocity stays the zero lane: v - 0.0 is v, bit for bit
        quat_due, take_quat = self._quat_due, self._quat_taker()

        def forces(th: Any, q: Any, z: Any, vz: Any, f_pitch: Any, f_alt: Any, t_stage: float) -> tuple[Any, Any]:
            """The passive generalized forces on the pitch hinge and the altitude slide, added to
            what MuJoCo has there already (``f_pitch``, ``f_alt``)."""
            density = rho(z) if needs_rho else None
            # Eq. 3-5: restoring moment -T l sin(theta) (T the actual thrust) and damping -C_q q.
            f = f_pitch - self._thrust_arm * (th if linear else sin(th)) - damping * q
            if has_dist:
                f = f + m_dist(t_stage)
            if aero is not None:  # the wind's normal force at the centre of pressure
                f = f + aero(th, vz, self._air_x, self._air_z, density)
            if drag_on:
                # Eq. 2, drag opposing the vertical velocity through the air: -1/2 rho V|V| C_D A.
                w = vz if still_air else vz - self._air_z
                f_alt = f_alt - half_cd_a * density * w * xp.abs(w)
            return f, f_alt

        if self.n == 1:
            r = self.rockets[0]
            ip, iv, iz, izv = r.pitch_qpos, r.pitch_dof, r.altitude_qpos, r.altitude_dof
            qpos, qvel, qfrc = self.data.qpos, self.data.qvel, self.data.qfrc_passive

            if (self.model.nq, self.model.nv, iz, ip, izv, iv) != (2, 2, 0, 1, 0, 1):  # slide then hinge: one read per array
                raise RuntimeError("unexpected layout of the vehicle's joints")  # pragma: no cover
            # both forces written in one call into MjData's own buffer (the bits numpy's item writes
            # give, in a third of the time; the callback runs at every RK4 stage)
            pack_forces, frc_bytes = struct.Struct("=2d").pack_into, memoryview(qfrc).cast("B")

            def passive(m: int, d: int) -> None:
                if m != address:
                    return
                if quat_due[0] is not None:  # the first evaluation at a sample: fresh kinematics
                    take_quat()
                z, th = qpos.tolist()
                vz, q = qvel.tolist()
                f_alt, f_pitch = qfrc.tolist()
                f, f_alt = forces(th, q, z, vz, f_pitch, f_alt, data.time if has_dist else 0.0)
                pack_forces(frc_bytes, 0, f_alt, f)  # qfrc_passive = (slide, hinge)
        else:
            def passive(m: int, d: int) -> None:
                if m != address:
                    return
                if quat_due[0] is not None:
                    take_quat()
                th, q, z, vz = peek()
                f, f_alt = forces(th, q, z, vz, pitch_force(), altitude_force(), data.time if has_dist else 0.0)
                set_pitch_force(f)
                if drag_on:
                    set_altitude_force(f_alt)

        return passive

    def _aero(self) -> Callable[..., Any]:
        """The wind's pitch moment over lanes (zero for the vehicles flying in still air)."""
        xp, v = self.xp, self._vehicle_lane
        windy = set(self.windy)
        half_s = lane([0.5 * s.vehicle.reference_area_m2 if i in windy else 0.0 for i, s in enumerate(self.scenarios)])
        slope = v(lambda s: s.wind.normal_force_slope_per_rad)
        cross = v(lambda s: s.wind.crossflow_drag_coefficient)
        cop = v(lambda s: s.wind.cop_offset_m)
        still = v(lambda s: s.wind.still_air_moment, bool)
        all_still = all(s.wind.still_air_moment for s in self.scenarios)

        def aero(th: Any, vz: Any, wx: Any, wz: Any, rho: Any) -> Any:
            m = normal_force_moment_n_m(xp, th, 0.0 - wx, vz - wz, rho, half_s, slope, cross, cop)
            if all_still:
                return m
            return m - xp.where(still, 0.0, normal_force_moment_n_m(xp, th, 0.0, vz, rho, half_s, slope, cross, cop))

        return aero

    def _make_control(self) -> Callable[[], None]:
        """The sample of each control period, called by the loop before the period's first physics
        step: sample the plant into the flight computer's :class:`~mpbft_mj.gnc.Measurement`,
        take its command, apply it (MuJoCo holds ``ctrl`` over the period's steps: sample and
        hold) and record the row. The body quaternion of the row is MuJoCo's own, taken by the
        passive callback of the step's first evaluation (:meth:`_make_passive`)."""
        xp, n, v = self.xp, self.n, self._vehicle_lane
        d = self.data
        ctrl = d.ctrl
        read = self._accessors()[0]
        itvc, ithr = self._index("tvc_actuator"), self._index("thrust_actuator")
        period = self.scenarios[0].sim.control_period_s
        k_delta = v(lambda s: s.vehicle.control_effectiveness_n_m_rad)
        arm = v(lambda s: s.vehicle.moment_arm_m)
        thrust_nominal = v(lambda s: s.vehicle.thrust_n)
        foot = lane([r.foot_depth_m for r in self.rockets])
        q_max = v(lambda s: math.radians(s.sim.max_pitch_rate_deg_s))
        half_pi = 0.5 * math.pi
        computer = self.computer
        meas = Measurement()
        cols = self.recorder.cols
        col = [(j, cols[name]) for j, name in enumerate(ROW) if name in cols]
        table = self.recorder.table if self.recorder.channels == ROW else None  # the row is the table's
        if table is not None:
            # the row's 8-byte floats packed straight into the table's buffer (as numpy converts them:
            # the same bits, in half the time of an assignment from a tuple); a row that holds what
            # is not a number goes through numpy (NaN for None)
            if not (table.flags.c_contiguous and table.dtype == np.float64 and table.shape[1] == len(ROW)):
                raise RuntimeError("the recorder's table is not a C-ordered float64 table of the row")  # pragma: no cover
            pack, buffer, row_bytes = struct.Struct(f"={len(ROW)}d").pack_into, memoryview(table).cast("B"), 8 * len(ROW)

            def write_row(k: int, row: tuple) -> None:
                try:
                    pack(buffer, k * row_bytes, *row)
                except (struct.error, TypeError):
                    table[k] = row
        rows = self.recorder.rows
        quat_due = self._quat_due
        limit = v(lambda s: math.radians(s.controller.gimbal_limit_deg))
        rho, aero = self._rho, self._aero_moment
        zeros3 = 0.0 * limit
        if ROW != PLANAR_NAMES:  # the row below is written in the table's order
            raise RuntimeError("mpbft_mj.trace.NAMES changed: update the engine's row")  # pragma: no cover
        # Several vehicles: the derived channels are computed only when recorded.
        want = set(cols)
        need_nozzle = n == 1 or "nozzle_rad" in want
        need_moment, need_aero = "moment_n_m" in want, "aero_moment_n_m" in want and aero is not None
        available = self._engine_available()
        pairs = np.arange(0, 2 * n, 2)
        if n > 1 and np.array_equal(ithr, pairs) and np.array_equal(itvc, pairs + 1):
            thr_v, tvc_v = ctrl[0::2], ctrl[1::2]

            def set_ctrl(tvc: np.ndarray, thrust: np.ndarray) -> None:
                tvc_v[:] = tvc
                thr_v[:] = thrust
        else:
            def set_ctrl(tvc: Any, thrust: Any) -> None:
                ctrl[itvc] = tvc
                ctrl[ithr] = thrust

        def control() -> None:
            k = self._k
            t = k * period
            th, q, z, vz = read()
            active = self._stop_outside(k, t, (xp.abs(th) < half_pi) & (xp.abs(q) < q_max), th, q)
            active = self._stop_on_ground(t, z - foot, vz, active)
            mass = self._mass
            meas.t_s, meas.theta_rad, meas.q_rad_s, meas.mass_kg, meas.thrust_n = t, th, q, mass, self._thrust
            meas.position_m, meas.velocity_m_s, meas.height_feet_m = (zeros3, zeros3, z), (zeros3, zeros3, vz), z - foot
            meas.engine_available = available(active)
            cmd = computer.step(k, meas)
            delta, thrust = cmd.gimbal_pitch_rad, cmd.thrust_n
            if n > 1:  # a stopped vehicle is parked: no command
                delta = xp.where(active, delta, 0.0)
            self._thrust = thrust
            self._thrust_arm = thrust * arm  # T l of the restoring moment, held with the thrust
            # the gimbal moment scales with the thrust it deflects: k_delta at the nominal thrust
            set_ctrl(delta * (thrust / thrust_nominal), thrust)
            # the drawn nozzle follows the delivered angle (as far as it can turn)
            nozzle = xp.where(delta > limit, limit, xp.where(delta < -limit, -limit, delta)) if need_nozzle else None
            if n == 1:
                row = (t, th, cmd.theta_ref_rad, q, cmd.u_rad, k_delta * delta * (thrust / thrust_nominal), z, vz,
                       cmd.theta_meas_rad, delta, nozzle, cmd.p_term_rad, cmd.i_term_rad, cmd.d_term_rad, thrust,
                       mass, self._air_x, self._air_z,
                       0.0 if aero is None else aero(th, vz, self._air_x, self._air_z, rho(z)),
                       cmd.link_round_trip_s, cmd.link_status)
            else:
                row = (t, th, cmd.theta_ref_rad, q, cmd.u_rad,
                       k_delta * delta * (thrust / thrust_nominal) if need_moment else None, z, vz,
                       cmd.theta_meas_rad, delta, nozzle, cmd.p_term_rad, cmd.i_term_rad, cmd.d_term_rad, thrust,
                       mass, self._air_x, self._air_z,
                       (aero(th, vz, self._air_x, self._air_z, rho(z)) if need_aero else 0.0),
                       cmd.link_round_trip_s, cmd.link_status)
            if table is not None:
                write_row(k, row)
            else:
                for j, c in col:
                    c[k] = row[j]
            quat_due[0] = k  # the passive callback of the next evaluation records the quaternion
            if n == 1:
                rows[0] = k + 1
            else:
                rows[active] = k + 1

        return control

    # -- per-vehicle stops -------------------------------------------------------------------------

    def _stop_outside(self, k: int, t_s: float, inside: Any, theta: Any, q: Any) -> Any:
        """Stop every active vehicle not ``inside`` its envelope at sample ``k`` (the lanes of its
        pitch and rate give the reason); returns the active lane after it, and raises
        :class:`_AllStopped` when no vehicle is left flying."""
        active = self._active
        if self.n == 1:
            if active and not inside:
                self._stop(0, k, t_s, float(theta), float(q))
                raise _AllStopped()
            return active
        gone = active & ~inside
        if gone.any():
            for i in np.flatnonzero(gone):
                self._stop(int(i), k, t_s, float(theta[i]), float(q[i]))
            active = self._active
            if not active.any():
                raise _AllStopped()
        return active

    def _stop(self, i: int, k: int, t_s: float, theta: float, q: float) -> None:
        self.stop_reason[i] = (
            f"SimulationDiverged: pitch {math.degrees(theta):.6g} deg, rate {math.degrees(q):.6g} deg/s at t={t_s:.4f} s: "
            "the vehicle left the (-90, 90) deg envelope or the state diverged")
        self._deactivate(i)

    def _stop_on_ground(self, t_s: float, height_feet_m: Any, vz_m_s: Any, active: Any) -> Any:
        """Stop every active pitch-step vehicle whose feet are at or below the ground at this
        sample (a pitch step is flown clear of the ground: its scores would be a crash's); returns
        the active lane after it, and raises :class:`_AllStopped` when no vehicle is left."""
        steps = self._pitch_steps
        if steps is False:
            return active
        low = (height_feet_m <= 0.0) & steps & active
        if not (low if self.n == 1 else low.any()):
            return active
        for i in ([0] if self.n == 1 else np.flatnonzero(low)):
            vz = float(item(vz_m_s, int(i)))
            self.stop_reason[int(i)] = (
                f"{GROUND_STOP} t = {t_s:.4f} s, {abs(vz):.4g} m/s {'down' if vz <= 0.0 else 'up'}: a pitch-step flight "
                "is flown clear of the ground (give it the height or the duration it needs, or fly mode = 'landing')")
            self._deactivate(int(i))
        if not (self._active if self.n == 1 else self._active.any()):
            raise _AllStopped()
        return self._active

    def _deactivate(self, i: int) -> None:
        self._invalidate_available()
        self._alive.remove(i)
        self._stopping.discard(i)
        if self.n == 1:
            self._active = False
        else:
            self._active[i] = False
            self._park.append(self.rockets[i])
        if self.on_done is not None:  # its trace is final: the rows stop at its last sample
            self.on_done(i, self._trace(i, None, self._wall0))

    def _hold_parked(self) -> None:
        """Stopped vehicles are held upright, at rest and unpowered, high above the ground (a
        landed vehicle left standing would keep MuJoCo solving its contacts for nothing): one
        assignment per target of :meth:`_park_targets`, whose index arrays are made again only
        when another vehicle stops."""
        if len(self._park) != self._parked[0]:
            self._parked = (len(self._park), self._park_targets(self._park))
        for array, index, value in self._parked[1]:
            array[index] = value

    def _park_targets(self, rockets: list) -> tuple[tuple[np.ndarray, np.ndarray, Any], ...]:
        """``(MjData array, indices, value)`` that hold the parked ``rockets``: the slide at the
        parking height, the hinge upright, both at rest, thrust and gimbal off."""
        d = self.data
        return ((d.qpos, np.array([r.altitude_qpos for r in rockets]), PARK_ALTITUDE_M),
                (d.qpos, np.array([r.pitch_qpos for r in rockets]), 0.0),
                (d.qvel, np.array([r.altitude_dof for r in rockets] + [r.pitch_dof for r in rockets]), 0.0),
                (d.ctrl, np.array([r.thrust_actuator for r in rockets] + [r.tvc_actuator for r in rockets]), 0.0))

    # -- the loop --------------------------------------------------------------------------------

    def run(self) -> list[Trace]:
        """Fly every vehicle; one trace each (``complete`` False and ``stop_reason`` set for a
        vehicle that stopped early). In a batch of several, a MuJoCo warning flies each vehicle
        again alone.

        Raises:
            SimulationDiverged: one vehicle only, on a MuJoCo warning or reset; the exception's
                ``trace`` attribute holds the samples recorded up to then.
            KeyboardInterrupt: passed through, with ``traces`` (and, for one vehicle, ``trace``)
                attached.
        """
        complete = False
        try:
            traces = self._run_once()
            complete = all(t.complete for t in traces)
            return traces
        finally:
            self.computer.close(complete=complete)  # an external flight computer is told the flight ended

    def _run_once(self) -> list[Trace]:
        try:
            try:
                return self._run()
            except _NeedsContact:  # a vehicle can reach the ground: fly the batch with the feet
                self.rockets, self._contact_geoms = self._build(self.scenarios, None, contact=True)
                self.model = self.rockets[0].model
                self.data = mujoco.MjData(self.model)
                return self._run()
        except _MujocoWarned as exc:
            if self.n == 1:
                raise exc.error from None
            traces = []
            for i, s in enumerate(self.scenarios):
                traces.append(_fly_alone(s))
                if self.on_done is not None:
                    self.on_done(i, traces[-1])
            return traces

    def _run(self) -> list[Trace]:
        self._park: list[RocketModel] = []
        self._parked: tuple = (0,)
        self._initialise()
        passive = self._passive = PassiveCallback(self._make_passive())
        check = passive.check
        control = self._make_control()
        model, d, xp, n_v = self.model, self.data, self.xp, self.n
        scenarios, rockets = self.scenarios, self.rockets
        sim = scenarios[0].sim
        n, sub, period, h = sim.n_samples, sim.substeps, sim.control_period_s, sim.physics_dt_s
        step, forward = mujoco.mj_step, mujoco.mj_forward
        on_sample = self.on_sample
        winds = bool(self.windy)
        track_step = any(s.disturbances for s in scenarios) or winds
        peek = self._accessors()[1]
        # Contact detection costs about a third of a plain RK4 step; it is switched on only once
        # some vehicle's bounding sphere can reach the ground within the next control period.
        reach_all = np.array([r.bounding_radius_m for r in rockets])
        reach = reach_all if n_v > 1 else float(reach_all[0])
        no_contact = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        # clear of the ground the model has no constraint at all (no limits, no equalities): the
        # constraint stage is skipped with the contacts (the same accelerations, 3 % less work)
        free = no_contact | int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
        flags0 = model.opt.disableflags

        # pitch-step vehicles never take part in contact: one that reaches the ground stops at the
        # first sample below it, with the speed it flew in at (_stop_on_ground), alone or in any batch
        can_touch = xp.logical_not(self._pitch_steps) if self._pitch_steps is not False else True

        def near() -> Any:  # the flying vehicles whose bounding sphere can reach the ground this period
            _, _, z, vz = peek()
            return (z - reach < 1.0 + 4.0 * period * xp.abs(vz)) & self._active & can_touch

        def near_ground() -> bool:
            return bool(xp.any(near()))

        # With several vehicles, only those near the ground take part in contact detection (the
        # others' geoms are switched out of it: the same contacts, the same bits, a broad phase
        # over the few that can touch)
        #: the geoms' collision masks as compiled (the switch below changes the model's)
        self._collidable = (model.geom_contype.copy(), model.geom_conaffinity.copy())
        switch = self._contact_switch() if n_v > 1 and self._contact_geoms else None

        if not self._contact_geoms:
            if near_ground():
                raise _NeedsContact()
            model.opt.disableflags = flags0 | free  # no contact geoms: nothing to detect
            flags0 = model.opt.disableflags
        contact_off = not flags0 & no_contact and not near_ground()
        # Mass depletion (Eq. 1's instantaneous mass): over each control period the body carries its
        # mid-period mass, from the thrust last decided (exact for a constant thrust, second order
        # otherwise); the pitch inertia scales with the mass.
        v = self._vehicle_lane
        bodies = self._index("body_id")
        mass0 = model.body_mass[bodies].copy() if n_v > 1 else float(model.body_mass[bodies])
        inertia0 = model.body_inertia[bodies].copy()
        # MuJoCo keeps the diagonal mass of a "simple" body (joints through its CoM) in dof_M0,
        # computed when compiling: a changing mass must update it too, or qM stays the old one.
        dofs = np.array([self._mass_dofs(r) for r in rockets])
        if n_v == 1:
            dofs = dofs[0]
        m0_diag = model.dof_M0[dofs].copy()
        isp_g0 = v(lambda s: s.engine.isp_s * STANDARD_GRAVITY_M_S2)
        burns = any(s.engine.isp_s > 0.0 for s in scenarios)
        safe_isp_g0 = xp.where(isp_g0 > 0.0, isp_g0, 1.0)
        floor = v(lambda s: s.vehicle.mass_kg - s.engine.propellant_kg)
        landing = [s.mode == "landing" for s in scenarios]
        full_state = mujoco.mjtState.mjSTATE_INTEGRATION
        before = np.empty(mujoco.mj_stateSize(model, full_state))  # the state at the start of a watched step
        stop_k: list[int | None] = [None] * n_v
        events = self.events
        alive = self._alive  # indices of the vehicles still flying (kept by _deactivate)
        stopping = self._stopping  # vehicles with a sample to stop at (the set itself: it changes as they do)
        landers = {i for i in range(n_v) if landing[i]}  # landing vehicles not yet in contact
        z_index = np.array([r.altitude_qpos for r in rockets])
        groups: list[Any] = [None, [], []]  # (sizes), landers still flying, landed ones still flying
        wall0 = self._wall0 = time.perf_counter()
        warned = MujocoWarnings()
        try:
            # inside the try: whatever interrupts from here on, the finally puts everything back
            passive.install()
            warned.install()
            if contact_off:
                model.opt.disableflags = flags0 | free
            elif switch is not None:
                switch(near())
            for k in range(n):
                self._k = k
                # vehicles whose run ends at this sample: it is recorded, then they are parked
                ends = [i for i in stopping if stop_k[i] <= k] if stopping else ()
                if winds:  # the air over the period's first step (the sample records it)
                    self._step_start = k * sub * h
                    self._sample_wind(self._step_start)
                control()  # the flight computer at the sample; its command is held over the period
                if k == n - 1 or (ends and len(ends) == len(alive)):
                    # the final sample (its air that of the step it would start, as for a vehicle
                    # whose run ends while others fly on): evaluated for its quaternion
                    forward(model, d)
                    check()
                    break
                if burns:
                    burning = isp_g0 > 0.0
                    m_mid = xp.maximum(self._mass - 0.5 * period * self._thrust / safe_isp_g0, floor)
                    m_mid = xp.where(burning, self._body_mass_kg(m_mid), mass0)
                    model.body_mass[bodies] = m_mid
                    ratio = m_mid / mass0
                    if n_v == 1:
                        model.body_inertia[bodies] = inertia0 * ratio
                        model.dof_M0[dofs] = m0_diag * ratio
                    else:
                        model.body_inertia[bodies] = inertia0 * ratio[:, None]
                        model.dof_M0[dofs] = m0_diag * ratio[:, None]
                if not contact_off and groups[0] != (len(alive), len(landers)):
                    # who can touch down this period, and who is down: both sets only shrink
                    groups[0] = (len(alive), len(landers))
                    groups[1] = sorted(landers.intersection(alive))
                    groups[2] = [i for i in alive if landing[i] and i not in landers]
                watching = [] if contact_off else groups[1]
                if track_step or watching:
                    for j in range(sub):
                        t_step = self._step_start = (k * sub + j) * h
                        if winds and j:  # the air over this step, from the state at its start
                            self._sample_wind(t_step)
                        if watching:
                            mujoco.mj_getState(model, d, before, full_state)
                        step(model, d)
                        check()
                        if watching:
                            # only a vehicle whose bounding sphere reaches the ground can touch it
                            w = np.array(watching)
                            low = w[d.qpos[z_index[w]] - reach_all[w] <= 0.0].tolist()
                            touched = [i for i, gap in zip(low, self._contact_gaps_m(low, d.qpos)) if gap <= 0.0] if low else []
                            if touched:
                                self._first_contact(before, k, touched)
                                landers.difference_update(touched)
                                watching = [i for i in watching if i not in touched]
                else:
                    for _ in range(sub):
                        step(model, d)
                    check()  # after the period's steps: they are not recorded before the next sample
                for i in ends:
                    self._deactivate(i)
                expected = (k + 1) * period
                if abs(d.time - expected) > 0.25 * h:
                    raise _MujocoWarned(SimulationDiverged(_warning_text(d, expected, warned.first)))
                if warned.first is not None:  # checked every control period, as dm_control does
                    raise _MujocoWarned(SimulationDiverged(warned.message(k * period)))
                if self._park:
                    self._hold_parked()
                if burns:
                    burning = (isp_g0 > 0.0) & (self._mass > floor)
                    if xp.any(burning):
                        new = xp.maximum(self._mass - period * self._thrust / safe_isp_g0, floor)
                        self._mass = xp.where(burning, new, self._mass)
                        out = burning & self._active & (self._mass <= floor)
                        for i in (np.flatnonzero(out) if n_v > 1 and out.any() else [0] * bool(n_v == 1 and out)):
                            events[int(i)]["propellant_exhausted_s"] = expected
                if not self._contact_geoms and near_ground():
                    raise _NeedsContact()
                if not flags0 & no_contact:
                    low = near()
                    if contact_off == bool(xp.any(low)):
                        # on while some flying vehicle can reach the ground within the next period, off
                        # again once none can (landed vehicles are parked clear of it): detection alone
                        # costs twice a contact-free step, and without contacts the dynamics are the same
                        contact_off = not contact_off
                        model.opt.disableflags = flags0 | free if contact_off else flags0
                    if switch is not None and not contact_off:
                        switch(low)
                if not contact_off:
                    if groups[0] != (len(alive), len(landers)):
                        groups[0] = (len(alive), len(landers))
                        groups[1] = sorted(landers.intersection(alive))
                        groups[2] = [i for i in alive if landing[i] and i not in landers]
                    for i in groups[2]:  # in contact
                        stop_k[i] = self._after_touchdown(i, k, expected, stop_k[i])
                        if stop_k[i] is not None:
                            self._stopping.add(i)
                if on_sample is not None:
                    on_sample(k, expected)
            if warned.first is not None:  # a warning in the final evaluation
                raise _MujocoWarned(SimulationDiverged(warned.message((n - 1) * period)))
        except _AllStopped:
            pass
        except _NeedsContact:
            raise
        except _MujocoWarned as exc:
            exc.error.trace = self._trace(0, f"SimulationDiverged: {exc.error}", wall0)  # type: ignore[attr-defined]
            raise
        except BaseException as exc:
            reason = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
            traces = [self._trace(i, reason, wall0) for i in range(n_v)]
            exc.traces = traces  # type: ignore[attr-defined]
            if n_v == 1:
                exc.trace = traces[0]  # type: ignore[attr-defined]
            raise
        finally:
            warned.remove()
            passive.remove()
            model.opt.disableflags = flags0
            if switch is not None:
                switch(None)
            model.body_mass[bodies] = mass0
            model.body_inertia[bodies] = inertia0
            model.dof_M0[dofs] = m0_diag
        traces = [self._trace(i, None, wall0) for i in range(n_v)]
        if self.on_done is not None:  # the vehicles that flew to the end (the others were reported as they stopped)
            for i in alive:
                self.on_done(i, traces[i])
        return traces

    def _trace(self, i: int, reason: str | None, wall0: float) -> Trace:
        """Vehicle ``i``'s trace: complete unless it stopped early or ``reason`` says why not."""
        why = self.stop_reason[i] or reason
        trace = self.recorder.trace(self.scenarios[i], i, complete=why is None, stop_reason=why)
        trace.wall_time_s = time.perf_counter() - wall0
        trace.events = dict(self.events[i])
        link = self.computer.link_stats()
        if link is not None:  # software in the loop: what happened on the link
            trace.events["sil_link"] = link
        return trace

    def snapshot(self, start: int = 0, i: int = 0) -> Trace:
        """Vehicle ``i``'s rows ``start:`` recorded so far, for sinks that follow a run as it grows."""
        return self.recorder.trace(self.scenarios[i], i, complete=False, stop_reason="running", start=start)

    #: the air's velocity components the engine holds over a physics step (its attributes)
    _AIR = ("_air_x", "_air_z")

    def _sample_wind(self, t_s: float) -> None:
        """The air velocity over the physics step starting at ``t_s``, each windy vehicle's from
        its own state at the step's start (:meth:`_wind_values`), into the lanes of :data:`_AIR`."""
        values = self._wind_values(t_s)
        if self._all_windy:
            for name, value in zip(self._AIR, values):
                setattr(self, name, value)
            return
        for name, value in zip(self._AIR, values):
            lanes = np.array(getattr(self, name), dtype=float)
            lanes[self.windy] = value
            setattr(self, name, lanes)

    def _wind_values(self, t_s: float) -> tuple:
        """The windy vehicles' air velocity ``(w_x, w_z)`` (floats for one windy vehicle)."""
        d = self.data
        if len(self.windy) == 1:
            r = self.rockets[self.windy[0]]
            return self.wind.sample(t_s, d.qpos.item(r.altitude_qpos), d.qvel.item(r.altitude_dof))
        return self.wind.sample(t_s, d.qpos[self._windy_z], d.qvel[self._windy_vz])

    # -- touchdown ---------------------------------------------------------------------------

    def _contact_switch(self) -> Callable[[Any], None]:
        """``switch(near)``: only the vehicles of the bool lane ``near`` take part in MuJoCo's
        contact detection (``switch(None)``: all of them again, as compiled).

        A vehicle out of it has its geoms' and bodies' ``contype`` and ``conaffinity`` zero, so the
        broad phase does not look at it. The loop switches out only vehicles that cannot reach the
        ground within the period (they would have no contact anyway): the contacts, their order
        within each vehicle, and so the flight are the same, bit for bit (tested), while the
        detection's cost follows the few vehicles near the ground rather than the whole batch.
        """
        m = self.model
        geoms = [self._contact_geoms_of(i) for i in range(self.n)]
        bodies = [sorted({int(m.geom_bodyid[g]) for g in mine}) for mine in geoms]
        g_idx = np.array([g for mine in geoms for g in mine], dtype=int)
        g_of = np.array([i for i, mine in enumerate(geoms) for _ in mine], dtype=int)
        b_idx = np.array([b for mine in bodies for b in mine], dtype=int)
        b_of = np.array([i for i, mine in enumerate(bodies) for _ in mine], dtype=int)
        compiled = tuple((array, index, array[index].copy()) for array, index in (
            (m.geom_contype, g_idx), (m.geom_conaffinity, g_idx), (m.body_contype, b_idx), (m.body_conaffinity, b_idx)))
        owner = (g_of, g_of, b_of, b_of)
        last: list[Any] = [None]

        def switch(near: Any) -> None:
            if near is None:
                for array, index, value in compiled:
                    array[index] = value
                last[0] = None
                return
            if last[0] is not None and np.array_equal(near, last[0]):
                return
            last[0] = np.array(near, dtype=bool)
            for (array, index, value), of in zip(compiled, owner):
                array[index] = np.where(last[0][of], value, 0)

        return switch

    def _contact_geoms_of(self, i: int) -> list[int]:
        """Vehicle ``i``'s geoms that take part in contact, as compiled (:attr:`_collidable`)."""
        contype, conaffinity = self._collidable
        return [g for g in self.rockets[i].geom_ids if contype[g] or conaffinity[g]]

    def _contact_pairs(self, i: int) -> tuple[mujoco.MjData, tuple[tuple[int, int], ...]]:
        """A scratch MjData for kinematics, and vehicle ``i``'s (ground geom, vehicle geom) pairs
        that can collide."""
        if not hasattr(self, "_scratch"):
            self._scratch = mujoco.MjData(self.model)
            self._pairs: dict[int, tuple] = {}
        if i not in self._pairs:
            m = self.model
            contype, conaffinity = self._collidable  # as compiled (the loop switches some out)
            mine = self._contact_geoms_of(i)
            ground = [g for g in range(m.ngeom) if m.geom_bodyid[g] == 0 and (contype[g] or conaffinity[g])]
            self._pairs[i] = tuple((a, b) for a in ground for b in mine
                                   if (contype[a] & conaffinity[b]) or (contype[b] & conaffinity[a]))
        return self._scratch, self._pairs[i]

    def _contact_gap_m(self, i: int, qpos: np.ndarray) -> float:
        """The smallest signed distance between vehicle ``i``'s contact geoms and the ground at the
        configuration ``qpos``, m (negative: they overlap). Kinematics only, on a scratch MjData."""
        return self._contact_gaps_m([i], qpos)[0]

    def _contact_gaps_m(self, vehicles: list[int], qpos: np.ndarray) -> list[float]:
        """:meth:`_contact_gap_m` of several vehicles, from one kinematics pass."""
        scratch, _ = self._contact_pairs(vehicles[0])
        scratch.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, scratch)
        dist = mujoco.mj_geomDistance
        return [min((dist(self.model, scratch, a, b, 10.0, None) for a, b in self._contact_pairs(i)[1]), default=10.0)
                for i in vehicles]

    def _first_contact(self, before: np.ndarray, k: int, touched: list[int]) -> None:
        """Record, for each vehicle in ``touched``, the state at its moment of first contact within
        the physics step that just ended.

        The step that crossed the ground may already carry contact forces (RK4's later stages see
        the feet below the ground), so the state after it is not the impact state. The step is flown
        again from its start with contact disabled, which gives the free-flight end state; the
        motion over the step is the cubic Hermite interpolant of the two ends (positions and
        velocities: fourth-order accurate in the step), and the contact instant is the root of the
        ground gap along it (bisection to 1e-12 of a step). Then the real state is put back, so the
        flight itself is unchanged. Vehicles are separate trees: each one's free step is its own.
        """
        m, d = self.model, self.data
        kind = mujoco.mjtState.mjSTATE_INTEGRATION
        after = np.empty_like(before)
        mujoco.mj_getState(m, d, after, kind)
        mujoco.mj_setState(m, d, before, kind)
        q0, v0, t0 = d.qpos.copy(), d.qvel.copy(), float(d.time)
        flags = m.opt.disableflags
        m.opt.disableflags = flags | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        try:
            mujoco.mj_step(m, d)
            self._passive.check()
        finally:
            m.opt.disableflags = flags
        q1, v1, h = d.qpos.copy(), d.qvel.copy(), float(d.time) - t0
        mujoco.mj_setState(m, d, after, kind)
        for i in touched:
            self._record_contact(i, k, q0, v0, q1, v1, t0, h)

    def _hermite(self, q0: np.ndarray, v0: np.ndarray, q1: np.ndarray, v1: np.ndarray,
                 h: float) -> tuple[Callable[[float], np.ndarray], Callable[[float], np.ndarray]]:
        """``pos(x)``, ``vel(x)``: the cubic Hermite interpolant of a step of length ``h`` from
        ``(q0, v0)`` to ``(q1, v1)``, at the fraction ``x`` of it (the planar model's positions are
        its velocities' integrals, coordinate by coordinate)."""
        def pos(x: float) -> np.ndarray:
            h00, h10, h01, h11 = 2 * x**3 - 3 * x**2 + 1, x**3 - 2 * x**2 + x, -2 * x**3 + 3 * x**2, x**3 - x**2
            return h00 * q0 + h10 * h * v0 + h01 * q1 + h11 * h * v1

        def vel(x: float) -> np.ndarray:
            d00, d10, d01, d11 = 6 * x**2 - 6 * x, 3 * x**2 - 4 * x + 1, -6 * x**2 + 6 * x, 3 * x**2 - 2 * x
            return (d00 * q0 + d01 * q1) / h + d10 * v0 + d11 * v1

        return pos, vel

    def _record_contact(self, i: int, k: int, q0: np.ndarray, v0: np.ndarray, q1: np.ndarray, v1: np.ndarray,
                        t0: float, h: float) -> None:
        s = self.scenarios[i]
        pos, vel = self._hermite(q0, v0, q1, v1, h)
        lo, hi = 0.0, 1.0
        if self._contact_gap_m(i, q0) <= 0.0:  # already touching at the start of the step
            hi = 0.0
        else:
            while hi - lo > 1e-12:
                mid = 0.5 * (lo + hi)
                if self._contact_gap_m(i, pos(mid)) > 0.0:
                    lo = mid
                else:
                    hi = mid
        qc, vc = pos(hi), vel(hi)
        t_c = t0 + hi * h
        isp_g0 = s.engine.isp_s * STANDARD_GRAVITY_M_S2
        thrust = float(item(self._thrust, i))
        burnt = (t_c - k * s.sim.control_period_s) * thrust / isp_g0 if isp_g0 > 0 else 0.0
        mass = max(float(item(self._mass, i)) - burnt, s.vehicle.mass_kg - s.engine.propellant_kg)  # at contact
        self.events[i]["touchdown"] = {
            "time_s": t_c,
            **self._touchdown_state(i, qc, vc),
            "mass_kg": mass,
            "propellant_used_kg": s.vehicle.mass_kg - mass,
        }

    def _after_touchdown(self, i: int, k: int, t_s: float, stop_k: int | None) -> int | None:
        """Landing, after each control period: once vehicle ``i``'s first contact is recorded, cut
        its engine and end its run ``settle_s`` later, or at once if it tips over. Returns the
        sample to stop it at."""
        s, td, events = self.scenarios[i], self.scenarios[i].touchdown, self.events[i]
        if "touchdown" not in events:
            return stop_k
        if stop_k is None:
            if s.engine.cutoff_at_touchdown and "engine_cutoff_s" not in events:
                if self.n == 1:
                    self._engine_off = True
                else:
                    self._engine_off[i] = True
                self._invalidate_available()
                events["engine_cutoff_s"] = t_s
            return k + 1 + int(round(td.settle_s / s.sim.control_period_s))
        if self._tilt_deg(i) > td.tip_over_deg and "tipped_over_s" not in events:
            events["tipped_over_s"] = t_s
            events["end"] = "tipped over"
            return k + 1
        return stop_k


class _AllStopped(Exception):
    """Every vehicle has stopped: the loop ends (internal)."""


class _NeedsContact(Exception):
    """A vehicle of a model without contact geoms came within reach of the ground (internal)."""


class _MujocoWarned(Exception):
    """MuJoCo warned or reset the data (internal: carries the SimulationDiverged)."""

    def __init__(self, error: SimulationDiverged) -> None:
        super().__init__(str(error))
        self.error = error


def _fly_alone(scenario: Scenario) -> Trace:
    try:
        return Engine([scenario]).run()[0]
    except SimulationDiverged as exc:
        return exc.trace  # type: ignore[attr-defined]


_WARNINGS = tuple(
    (name, int(value)) for name, value in mujoco.mjtWarning.__members__.items() if name != "mjNWARNING"
)


#: MuJoCo's ``mjfGeneric``, ``void (const mjModel*, mjData*)``: the passive callback's C type
_PASSIVE_FN = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)


class PassiveCallback:
    """The engine's passive forces as MuJoCo's ``mjcb_passive``, installed as a C function pointer
    (a ctypes callback) rather than a Python callable.

    ``fn(model_address, data_address)`` is called at every evaluation of the dynamics (four a step
    under RK4) with the raw addresses as ints; it compares the model's with its own and reads and
    writes MjData through views made once. MuJoCo's bindings call a Python callable through a
    trampoline that looks up the Python wrappers of both structs at every call; called as a C
    function it costs about half as much (measured: 0.23 against 0.53 us a call, a tenth of a
    20 s flight's time at 1 kHz).

    An exception cannot cross C: ctypes hands it to ``sys.unraisablehook``, which this object
    replaces while installed (the hooks of other sources are passed on). The first exception is
    kept (a Ctrl-C that arrives during a step is one) and :meth:`check`, which the loop calls right
    after each physics step, raises it there; MuJoCo has finished that step with whatever forces it
    had, and the step is never recorded (the loop records the state at the next sample only).
    """

    def __init__(self, fn: Callable[[int, int], None]) -> None:
        self._python = fn
        self._c = _PASSIVE_FN(fn)
        self._previous: Any = None
        #: the exception raised in ``fn`` since the last :meth:`check` (the first one), or None
        self.pending: BaseException | None = None

    def _unraisable(self, unraisable: Any) -> None:
        # Python 3.11-3.12 name the callable as the object; 3.13 puts its repr in the message
        ours = unraisable.object is self._python or (
            unraisable.object is None and repr(self._python) in str(unraisable.err_msg or ""))
        if not ours:
            self._previous(unraisable)
        elif self.pending is None:
            self.pending = unraisable.exc_value

    def install(self) -> None:
        self.pending = None
        self._previous = sys.unraisablehook
        sys.unraisablehook = self._unraisable
        mujoco.set_mjcb_passive(self._c)

    def remove(self) -> None:
        mujoco.set_mjcb_passive(None)
        if self._previous is not None:
            sys.unraisablehook, self._previous = self._previous, None

    def check(self) -> None:
        """Raise the exception the callback raised since the last check, if any."""
        exc, self.pending = self.pending, None
        if exc is not None:
            raise exc


class MujocoWarnings:
    """Catches MuJoCo's warnings while a flight runs (``mju_user_warning``, process-global like the
    callbacks: installed by the run loop, always removed in its ``finally``). MuJoCo then neither
    prints them nor writes ``MUJOCO_LOG.TXT``; the loop checks ``first`` after every control period
    and stops the flight at the first one (a bad control is zeroed by MuJoCo, a diverged state reset:
    neither may go on silently)."""

    def __init__(self) -> None:
        self.first: str | None = None
        self.count = 0
        self._previous = None

    def _catch(self, text: str) -> None:  # called from C: must not raise
        self.count += 1
        if self.first is None:
            self.first = " ".join(str(text).split())  # one line

    def install(self) -> None:
        self._previous = mujoco.get_mju_user_warning()
        mujoco.set_mju_user_warning(self._catch)

    def remove(self) -> None:
        mujoco.set_mju_user_warning(self._previous)

    def message(self, t_s: float) -> str:
        more = f" ({self.count - 1} more after it)" if self.count > 1 else ""
        return f"MuJoCo warned in the control period from t={t_s:.4f} s: {self.first}{more}; the flight stopped there"


def _active_warnings(d: mujoco.MjData) -> list[str]:
    return [f"{name} ({d.warning[i].number} times)" for name, i in _WARNINGS if d.warning[i].number > 0]


def _warning_text(d: mujoco.MjData, expected_time_s: float, first: str | None = None) -> str:
    what = ", ".join(_active_warnings(d)) or "none recorded"
    return (
        f"MuJoCo reset the simulation near t={expected_time_s:.4f} s (time now {d.time:.4f} s): "
        f"the state diverged; MuJoCo warnings: {what}" + (f" (first: {first})" if first else "")
    )


class Flight(Engine):
    """One flight of ``scenario`` (the engine with one vehicle).

    Args:
        scenario: what to fly.
        rocket: an already compiled model for this scenario (built when omitted).
        on_sample: as for :class:`Engine`.
    """

    def __init__(self, scenario: Scenario, *, rocket: RocketModel | None = None,
                 on_sample: Callable[[int, float], None] | None = None) -> None:
        super().__init__([scenario], rockets=None if rocket is None else [rocket], on_sample=on_sample)
        self.scenario = scenario
        self.rocket = self.rockets[0]

    def run(self) -> Trace:  # type: ignore[override]
        """Fly the whole scenario and return its trace.

        Raises:
            SimulationDiverged: on a non-finite or runaway state or a MuJoCo warning; the
                exception's ``trace`` attribute holds the samples recorded up to then.
            KeyboardInterrupt: passed through, with ``trace`` attached likewise.
        """
        trace = super().run()[0]
        if not trace.complete:
            raise diverged(trace)
        return trace


def diverged(trace: Trace) -> SimulationDiverged:
    """The :class:`SimulationDiverged` of a trace that stopped early, the trace attached."""
    exc = SimulationDiverged((trace.stop_reason or "stopped").removeprefix("SimulationDiverged: "))
    exc.trace = trace  # type: ignore[attr-defined]
    return exc


def fly(scenario: Scenario, *, rocket: RocketModel | None = None) -> Trace:
    """Fly ``scenario`` once and return the :class:`Trace` (see :class:`Flight`)."""
    return Flight(scenario, rocket=rocket).run()


def fly_many(scenarios: Sequence[Scenario], *, batch_size: int = 200,
             channels: Sequence[str] | None = None, progress: Callable[[int], None] | None = None,
             on_done: Callable[[int, Trace], None] | None = None) -> list[Trace]:
    """Fly ``scenarios`` in batches of up to ``batch_size`` per model (consecutive scenarios that
    share the simulation options); one trace each, in order, whatever the batching (a vehicle's
    trace does not depend on its batch). A scenario flown by an external flight computer flies
    alone, in its turn (its link serves one vehicle); a :class:`~mpbft_mj.errors.LinkError` (no
    hello, or no reply in time) stops the list there, the traces so far attached as ``traces``. ``progress(n)`` is told of every ``n``
    vehicle-samples flown (for a progress bar; the total is the sum of the scenarios' ``n_samples``).
    ``on_done(j, trace)`` is told of scenario ``j``'s final trace as soon as its run ends
    (:class:`Engine`'s ``on_done``)."""
    out: list[Trace] = []
    i = 0
    scenarios = list(scenarios)
    try:
        while i < len(scenarios):
            key = batch_key(scenarios[i])
            limit = batch_size
            j = i + 1
            while j < len(scenarios) and j - i < limit and batch_key(scenarios[j]) == key \
                    and scenarios[j].controller.type != "external":
                j += 1
            if scenarios[i].controller.type == "external":  # one flight computer per link: alone, in turn
                out.append(_fly_alone(scenarios[i]))
                if (out[-1].stop_reason or "").startswith("LinkError: "):
                    # a silent flight computer: every later flight would wait for the same link
                    raise LinkError(out[-1].stop_reason.removeprefix("LinkError: "))
                if on_done is not None:
                    on_done(i, out[-1])
                if progress is not None:
                    progress(scenarios[i].sim.n_samples)
                i += 1
                continue
            hook = None
            if progress is not None:
                every, width = 250, j - i

                def hook(k: int, _t: float, every: int = every, width: int = width) -> None:
                    if (k + 1) % every == 0:
                        progress(every * width)
            done = None if on_done is None else (lambda v, trace, first=i: on_done(first + v, trace))
            out.extend(Engine(scenarios[i:j], channels=channels, on_sample=hook, on_done=done).run())
            if progress is not None:  # the rest of the batch (its last samples, runs that ended early)
                n = scenarios[i].sim.n_samples
                progress((n - (n - 1) // 250 * 250) * (j - i))
            i = j
    except BaseException as exc:  # the traces so far: whole batches, then the interrupted one's
        exc.traces = out + list(getattr(exc, "traces", []))  # type: ignore[attr-defined]
        raise
    return out


def linearize_mujoco(scenario: Scenario, *, eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time ``A`` (2x2) and ``B`` (2x1) of the MuJoCo pitch dynamics about
    ``theta = q = delta = 0``, by central differences of ``qacc`` from ``mj_forward`` with the
    package's passive forces installed. Independent of :mod:`mpbft_mj.linear`, so the two can be
    compared.
    """
    flight = Flight(scenario)
    m, d, r = flight.model, flight.data, flight.rocket
    flight._initialise()
    passive = PassiveCallback(flight._make_passive())

    def pitch_accel(theta: float, q: float, delta: float) -> float:
        d.qpos[r.pitch_qpos] = theta
        d.qvel[r.pitch_dof] = q
        d.ctrl[r.tvc_actuator] = delta
        mujoco.mj_forward(m, d)
        passive.check()
        return float(d.qacc[r.pitch_dof])

    passive.install()
    try:
        cols = []
        for i in range(3):
            plus, minus = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
            plus[i], minus[i] = eps, -eps
            cols.append((pitch_accel(*plus) - pitch_accel(*minus)) / (2 * eps))
    finally:
        passive.remove()
    a = np.array([[0.0, 1.0], [cols[0], cols[1]]])
    b = np.array([[0.0], [cols[2]]])
    return a, b
