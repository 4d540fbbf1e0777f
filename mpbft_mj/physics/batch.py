"""A batch of vehicles in one compiled MuJoCo model, ready for the compiled callbacks: the plant
the run loop steps (:mod:`mpbft_mj.engine`).

:class:`Batch` builds the model (one vehicle kind; :mod:`.planar` or :mod:`.six`), the arrays the
compiled laws read (the plant's :data:`~.plant.VP`/:data:`~.plant.VS` rows, indices, feet, wind,
disturbances, the density table, the trace table; the flight computer's, :mod:`mpbft_mj.gnc.computer`)
and the block that points at them from the data's ``userdata``. Its methods are the interface the
loop uses: :meth:`reset`, :meth:`install` / :meth:`remove` (MuJoCo's callbacks are process-global),
:meth:`step` (a chunk of physics steps), :meth:`finish` (the last sample), and after a chunk
:meth:`pending_touchdowns` and :meth:`traces`.
"""

from __future__ import annotations

import ctypes
import math
import threading
import time
from typing import Any, Sequence

import mujoco
import numpy as np

from .. import trace as tr
from ..errors import ConfigError
from ..gnc import computer as gc
from ..config import INTEGRATORS, Scenario
from . import abi, air, touchdown
from .plant import (BLOCK, CH, KIND_PLANAR, KIND_SIX, REASON_DIVERGED, REASON_GROUND, VP, VS)

#: how a pitch-step flight that reached the ground says so (its stop reason starts with this)
GROUND_STOP = "hit the ground at"
#: the state columns Python reads after every chunk (an IntEnum member costs an index lookup)
_ACTIVE, _PEND, _SAMPLED_K = int(VS.active), int(VS.pend), int(VS.sampled_k)
#: the longest chunk of physics steps the noise buffers hold the normals of
MAX_CHUNK_STEPS = 4096
#: the smallest batch whose samples are taken before their steps when a body burns propellant
#: (:attr:`Batch.sample_before`): below it the Python call per period costs about what the second
#: pass saves (CPU time of 1, 2, 4 and 8 windy landings: 1.02, 1.02, 0.98 and 0.85 of it)
SAMPLE_BEFORE_MIN = 4
#: simulation options every vehicle of one model shares
SHARED_SIM = ("duration_s", "physics_dt_s", "control_period_s", "integrator", "linearized", "gravity_m_s2", "drag",
              "dof", "gimbal")


class _Installed:
    """Which compiled callbacks MuJoCo calls (its ``mjcb_passive`` and ``mjcb_control`` are
    process-wide) and how many flights use them now: flights of one vehicle kind share them in any
    number of threads; a flight of the other kind waits until they are done."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._callbacks: Any = None
        self._users = 0
        self._checked = False
        self._timer = 0

    def acquire(self, callbacks: tuple) -> None:
        with self._cond:
            while self._users and self._callbacks is not callbacks:
                self._cond.wait()
            if self._users == 0:
                passive, control = callbacks
                if mujoco.get_mjcb_passive() is not None or mujoco.get_mjcb_control() is not None:
                    raise ConfigError("another MuJoCo callback is installed (mujoco.set_mjcb_passive or "
                                      "set_mjcb_control): the compiled flight laws need both; unset them first")
                if not self._checked:
                    _check_callback_path(passive.address, control.address)
                    self._checked = True
                abi.set_callbacks(passive.address, control.address)
                self._timer = abi.timer(0)  # MuJoCo's stage profiler off while the laws fly (mjData.timer unused)
                self._callbacks = callbacks
            self._users += 1

    def release(self) -> None:
        with self._cond:
            self._users -= 1
            if self._users == 0:
                abi.set_callbacks(0, 0)
                abi.timer(self._timer)
                self._callbacks = None
                self._cond.notify_all()


_CALLBACKS = _Installed()


def _check_callback_path(passive_address: int, control_address: int) -> None:
    """Prove that MuJoCo, as the bindings step it, calls the callbacks written into the library's
    globals (:func:`~.abi.set_callbacks`): a probe model with an empty block is evaluated once;
    the passive callback's stage count must have moved. Otherwise refuse, in one line."""
    from ..errors import CompiledLawsError

    spec = mujoco.MjSpec()
    spec.nuserdata = abi.USERDATA_SLOTS
    spec.worldbody.add_body().add_freejoint()
    spec.body("world").first_body().add_geom(size=[0.1, 0.1, 0.1])
    m = spec.compile()
    d = mujoco.MjData(m)
    block = np.zeros(len(BLOCK), dtype=np.int64)
    block[BLOCK.stages] = block[BLOCK.substeps] = 1  # no vehicle, no sample: only the stage count moves
    abi.attach(d, block)
    abi.set_callbacks(passive_address, control_address)
    try:
        mujoco.mj_forward(m, d)
    finally:
        abi.set_callbacks(0, 0)
        abi.detach(d)
    if block[BLOCK.next_step] != 1:
        raise CompiledLawsError(f"mujoco {mujoco.__version__}: the library found beside the bindings is not the one "
                                "they step (the compiled callbacks were not called); reinstall mujoco")


def batch_key(scenario: Scenario) -> tuple:
    """Scenarios with equal keys can fly in one model."""
    return tuple(getattr(scenario.sim, f) for f in SHARED_SIM)


class Batch:
    """``scenarios`` (sharing :data:`SHARED_SIM`) flown side by side in one model.

    Args:
        scenarios: what to fly.
        channels: the trace channels to record (default: every one the vehicle kind has, and the
            body quaternion); the others read back as NaN. The flight is the same.
    """

    def __init__(self, scenarios: Sequence[Scenario], *, channels: Sequence[str] | None = None) -> None:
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
        sim = scenarios[0].sim
        self.sim = sim
        from .vehicles import PlanarKind, SixKind

        self.kind = (SixKind if sim.dof == 6 else PlanarKind)(scenarios)
        self.model = self.kind.model
        self.data = mujoco.MjData(self.model)
        names = tuple((tr.NAMES if sim.dof == 6 else tr.PLANAR_NAMES) if channels is None else channels)
        unknown = [c for c in names if c not in tr.NAMES]
        if unknown:
            raise ConfigError(f"unknown trace channel(s) {', '.join(unknown)}; valid: {', '.join(tr.NAMES)}")
        self.channels = names
        self.record_quat = channels is None
        layout = abi.data_layout()
        self._callbacks = self.kind.callbacks(layout.time, layout.userdata)
        self._arrays()
        self.computer = self._build_computer()
        self.block = self._block()
        #: each period's sample taken before its steps (:meth:`step`) in a batch of
        #: :data:`SAMPLE_BEFORE_MIN` or more where a body's mass changes at the samples: MuJoCo's
        #: first evaluation of the step then has it, where a sample inside the step has that
        #: evaluation's position and velocity stages done again for the whole model
        #: (:func:`~.mass.remass`). The same bits either way (tests/test_engine.py)
        self.sample_before = self.n >= SAMPLE_BEFORE_MIN and bool(np.any(self.vp[:, VP.isp_g0] > 0.0))
        self._control_c = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)(self._callbacks[1].address)
        self.events: list[dict] = [{} for _ in scenarios]
        self.steps_done = 0
        self._scratch: dict = {}  # the touchdown search's own data
        self._flown = False  # reset once already: the computer's state is no longer its start
        self._installed = False

    # -- arrays --------------------------------------------------------------------------------

    def _build_computer(self) -> gc.ComputerArrays:
        """The flight computer's arrays, with the Dryden filters' noise streams in its buffer."""
        streams = []
        for i, s in enumerate(self.scenarios):
            if s.wind.enabled and s.wind.turbulence != "none" and s.wind.turbulence_scale > 0.0:
                for j, rng in zip((gc.DRYDEN_UW, gc.DRYDEN_V), air.dryden_generators(s.wind, lateral=self.sim.dof == 6)):
                    streams.append((i, j, rng))
        return gc.build(self.scenarios, noise_capacity=3 * (MAX_CHUNK_STEPS + 2), streams=streams)

    def _arrays(self) -> None:
        n, sim, kind = self.n, self.sim, self.kind
        self.vp = np.zeros((n, len(VP)))
        self.vs = np.zeros((n, len(VS)))
        self.ix = np.asarray(kind.indices, dtype=np.int64)
        feet = kind.feet
        maxfeet = max([len(f) for f in feet] + [1])
        self.feet = np.full((n, maxfeet), -1, dtype=np.int64)
        self.feet_body = np.zeros((n, maxfeet), dtype=np.int64)
        for i, mine in enumerate(feet):
            self.feet[i, :len(mine)] = mine
            self.feet_body[i, :len(mine)] = [int(self.model.geom_bodyid[g]) for g in mine]
        self.wind_p = np.zeros((n, len(air.WIND_P)))
        self.wind_s = np.zeros((n, len(air.WIND_S)))
        maxdist = max([len(s.disturbances) for s in self.scenarios] + [1])
        self.dist = np.zeros((n, maxdist, 4))
        kinds = {"step": 0.0, "pulse": 1.0, "ramp": 2.0}
        for i, s in enumerate(self.scenarios):
            self._vehicle_params(i, s)
            for j, dd in enumerate(s.disturbances):
                self.dist[i, j] = (dd.start_s, dd.magnitude_n_m, dd.duration_s, kinds[dd.kind])
            if s.wind.enabled:
                self.wind_p[i] = air.wind_params(s.wind)
        self.density = air.density_table()
        self.cols = np.full(len(CH), -1, dtype=np.int64)
        for j, name in enumerate(self.channels):
            self.cols[CH._fields.index(name)] = j
        n_samples = sim.n_samples
        self.table = np.zeros((n, n_samples, len(self.channels)))
        self.quat = np.zeros((n, n_samples if self.record_quat else 0, 4))

    def _vehicle_params(self, i: int, s: Scenario) -> None:
        p, sim, v, r = self.vp[i], s.sim, s.vehicle, self.kind.rockets[i]
        p[VP.period_s], p[VP.h_s] = sim.control_period_s, sim.physics_dt_s
        p[VP.damping] = v.pitch_damping_n_m_s_rad
        p[VP.half_cd_a] = 0.5 * v.drag_coefficient * v.reference_area_m2
        p[VP.thrust_nominal_n], p[VP.k_delta], p[VP.arm_m] = v.thrust_n, v.control_effectiveness_n_m_rad, v.moment_arm_m
        p[VP.foot_depth_m], p[VP.reach_m] = r.foot_depth_m, r.bounding_radius_m
        p[VP.gimbal_limit_rad] = math.radians(s.controller.gimbal_limit_deg)
        p[VP.q_max_rad_s] = math.radians(sim.max_pitch_rate_deg_s)
        p[VP.site_elevation_m] = s.site.elevation_m
        p[VP.linearized], p[VP.drag], p[VP.windy] = float(sim.linearized), float(sim.drag), float(s.wind.enabled)
        p[VP.half_s] = 0.5 * v.reference_area_m2
        p[VP.slope], p[VP.cross] = s.wind.normal_force_slope_per_rad, s.wind.crossflow_drag_coefficient
        p[VP.cop_m], p[VP.still_air] = s.wind.cop_offset_m, float(s.wind.still_air_moment)
        p[VP.isp_g0] = s.engine.exhaust_speed_m_s
        p[VP.floor_kg] = s.dry_mass_kg
        p[VP.landing], p[VP.launch] = float(s.mode == "landing"), float(s.mode == "launch")
        p[VP.pitch_step], p[VP.cutoff] = float(s.mode == "pitch-step"), float(s.engine.cutoff_at_touchdown)
        p[VP.settle_periods] = int(round(s.touchdown.settle_s / sim.control_period_s))
        p[VP.tip_over_deg] = s.touchdown.tip_over_deg
        p[VP.n_dist] = len(s.disturbances)
        p[VP.has_ramps] = float(any(d.kind == "ramp" for d in s.disturbances))
        self.kind.vehicle_params(i, s, p)

    def _block(self) -> np.ndarray:
        b = np.zeros(len(BLOCK), dtype=np.int64)
        m, d, sim = self.model, self.data, self.sim
        b[BLOCK.n], b[BLOCK.substeps], b[BLOCK.n_samples] = self.n, sim.substeps, sim.n_samples
        b[BLOCK.stages] = INTEGRATORS[sim.integrator][1]
        b[BLOCK.ncols], b[BLOCK.kind] = len(self.channels), KIND_SIX if sim.dof == 6 else KIND_PLANAR
        for name, array in (("qpos", d.qpos), ("qvel", d.qvel), ("ctrl", d.ctrl), ("qfrc", d.qfrc_passive),
                            ("xmat", d.xmat), ("xquat", d.xquat), ("geom_xpos", d.geom_xpos),
                            ("body_mass", m.body_mass), ("body_inertia", m.body_inertia), ("dof_m0", m.dof_M0),
                            ("geom_conaffinity", m.geom_conaffinity), ("body_conaffinity", m.body_conaffinity),
                            ("ix", self.ix), ("vp", self.vp), ("vs", self.vs), ("feet", self.feet),
                            ("feet_body", self.feet_body), ("wind_p", self.wind_p), ("wind_s", self.wind_s),
                            ("dist", self.dist), ("density", self.density), ("trace", self.table), ("quat", self.quat),
                            ("cols", self.cols), ("computer", self.computer.block)):
            if not (array.flags.c_contiguous and array.dtype in (np.float64, np.int64, np.int32)):
                raise RuntimeError(f"{name}: not a C-ordered array the compiled laws can read")  # pragma: no cover
            b[BLOCK._fields.index(name)] = array.ctypes.data
        b[BLOCK.fn_fwd_position] = abi.function_address("mj_fwdPosition")
        b[BLOCK.fn_fwd_velocity] = abi.function_address("mj_fwdVelocity")
        b[BLOCK.fn_kinematics] = abi.function_address("mj_kinematics")
        b[BLOCK.nq], b[BLOCK.nv], b[BLOCK.nu] = m.nq, m.nv, m.nu
        b[BLOCK.nbody], b[BLOCK.ngeom] = m.nbody, m.ngeom
        b[BLOCK.nix], b[BLOCK.maxfeet], b[BLOCK.maxdist] = self.ix.shape[1], self.feet.shape[1], self.dist.shape[1]
        b[BLOCK.ndensity], b[BLOCK.record_quat] = self.density.shape[0], int(self.record_quat)
        b[BLOCK.nwind_p], b[BLOCK.nwind_s] = self.wind_p.shape[1], self.wind_s.shape[1]
        return b

    # -- the interface of the run loop -------------------------------------------------------------

    def reset(self) -> None:
        """Every vehicle at its initial state, every law's state at its start (the flight
        computer's arrays and noise streams built afresh after a run)."""
        m, d = self.model, self.data
        if self._flown:
            self.computer = self._build_computer()
            self.block = self._block()
        self._flown = True
        mujoco.mj_resetData(m, d)
        self.kind.initial_state(d)
        self.vs[:] = 0.0
        self.vs[:, VS.active] = 1.0
        self.vs[:, [VS.tipped_t_s, VS.cutoff_t_s, VS.exhausted_t_s]] = math.nan
        self.vs[:, VS.settle_k] = -1.0
        self.vs[:, VS.sampled_k] = -1.0
        for i, s in enumerate(self.scenarios):
            self.vs[i, VS.mass_kg] = s.vehicle.mass_kg
            self.vs[i, VS.thrust_n] = s.vehicle.thrust_n
            self.vs[i, VS.thrust_arm_n_m] = s.vehicle.thrust_n * s.vehicle.moment_arm_m
        self.wind_s[:] = 0.0
        self.kind.contact_masks(self, on=[s.mode == "launch" for s in self.scenarios])
        self.block[BLOCK.stage] = self.block[BLOCK.next_step] = 0
        self.block[BLOCK.before] = self.block[BLOCK.sampled_step] = 0
        self.steps_done = 0
        self.events = [{} for _ in self.scenarios]
        self.wall0 = time.perf_counter()
        abi.attach(d, self.block)

    def install(self) -> None:
        """MuJoCo's callbacks set to this vehicle kind's compiled laws (process-wide: every thread
        flying this kind shares them; another kind waits until they are done)."""
        if not self._installed:
            _CALLBACKS.acquire(self._callbacks)
            self._installed = True

    def remove(self) -> None:
        """The callbacks released (unset when no other flight uses them) and the model as compiled
        (idempotent)."""
        if self._installed:
            _CALLBACKS.release()
            self._installed = False
        self.kind.restore(self)

    #: the most physics steps one :meth:`step` may take
    max_chunk_steps = MAX_CHUNK_STEPS

    def pre_sample(self, k: int) -> np.ndarray:
        """Sample ``k``'s measurement of the vehicles whose law Python decides, before the step
        (:func:`mpbft_mj.physics.planar.pre_sample`); which of them fly on (a mask over all)."""
        gc.refill_noise(self.computer, 6)
        self.kind.pre_sample(self.block, k)
        return self.vs[:, _SAMPLED_K] == k

    def step(self, n_steps: int) -> None:
        """``n_steps`` physics steps (at most :data:`MAX_CHUNK_STEPS`; whole control periods) in one
        call into MuJoCo; or, in a batch whose vehicles burn propellant (:attr:`sample_before`),
        each period's sample taken first (the compiled ``mjcb_control``, called here with
        ``BLOCK.before`` set), then its steps in one call."""
        gc.refill_noise(self.computer, 3 * (n_steps + 2))
        block, m, d = self.block, self.model, self.data
        block[BLOCK.stage] = 0
        block[BLOCK.next_step] = self.steps_done
        if not self.sample_before:
            mujoco.mj_step(m, d, nstep=n_steps)
        else:
            sub, control, addresses = self.sim.substeps, self._control_c, (m._address, d._address)
            for _ in range(n_steps // sub):
                block[BLOCK.before] = 1
                control(*addresses)
                mujoco.mj_step(m, d, nstep=sub)
        self.steps_done += n_steps

    def finish(self) -> None:
        """The last sample (an evaluation of the dynamics, no step)."""
        gc.refill_noise(self.computer, 6)
        self.block[BLOCK.stage] = 0
        self.block[BLOCK.next_step] = self.steps_done
        mujoco.mj_forward(self.model, self.data)

    @property
    def active(self) -> np.ndarray:
        return self.vs[:, _ACTIVE] != 0.0

    def any_active(self) -> bool:
        """Whether a vehicle still flies."""
        return np.count_nonzero(self.vs[:, _ACTIVE]) > 0  # count_nonzero: a C call, ndarray.any a Python one

    def record_touchdowns(self) -> None:
        """The touchdown record of each vehicle whose first contact the last chunk found
        (:func:`mpbft_mj.physics.touchdown.record`)."""
        pending = self.vs[:, _PEND]
        if not np.count_nonzero(pending):
            return
        for i in np.flatnonzero(pending != 0.0):
            self.events[int(i)]["touchdown"] = touchdown.record(self, int(i), self._scratch)

    def rows(self, i: int) -> int:
        """How many samples vehicle ``i`` has recorded."""
        return int(self.vs[i, VS.rows])

    def columns(self, i: int) -> dict[str, np.ndarray]:
        """Vehicle ``i``'s recorded channels (views of the whole table, every sample's row)."""
        return {name: self.table[i, :, j] for j, name in enumerate(self.channels)}

    def linearize(self, *, eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
        """Continuous ``A`` (2x2) and ``B`` (2x1) of vehicle 0's pitch dynamics about ``theta = q =
        delta = 0``: central differences of ``qacc`` from ``mj_forward`` with the compiled passive
        forces installed and the flight computer held off (planar vehicles only)."""
        if self.sim.dof != 2:
            raise ConfigError("linearize: the planar vehicle only (simulation.dof = 2)")
        m, d, r = self.model, self.data, self.kind.rockets[0]
        self.reset()
        self.block[BLOCK.n_samples] = 0  # no sample: the command is the one set below
        self.install()
        try:
            def pitch_accel(theta: float, q: float, delta: float) -> float:
                d.qpos[r.pitch_qpos], d.qvel[r.pitch_dof], d.ctrl[r.tvc_actuator] = theta, q, delta
                self.block[BLOCK.stage] = 0
                mujoco.mj_forward(m, d)
                return float(d.qacc[r.pitch_dof])

            cols = []
            for j in range(3):
                plus, minus = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
                plus[j], minus[j] = eps, -eps
                cols.append((pitch_accel(*plus) - pitch_accel(*minus)) / (2 * eps))
        finally:
            self.remove()
            self.block[BLOCK.n_samples] = self.sim.n_samples
        return np.array([[0.0, 1.0], [cols[0], cols[1]]]), np.array([[0.0], [cols[2]]])

    # -- the traces -----------------------------------------------------------------------------------

    def stop_reason(self, i: int) -> str | None:
        """Vehicle ``i``'s stop reason, as the trace and the reports say it (None: it flew its run)."""
        v = self.vs[i]
        if v[VS.reason] == REASON_DIVERGED:
            return (f"SimulationDiverged: pitch {math.degrees(v[VS.stop_theta_rad]):.6g} deg, rate "
                    f"{math.degrees(v[VS.stop_q_rad_s]):.6g} deg/s at t={v[VS.stop_t_s]:.4f} s: "
                    "the vehicle left the (-90, 90) deg envelope or the state diverged")
        if v[VS.reason] == REASON_GROUND:
            vz = v[VS.stop_vz_m_s]
            return (f"{GROUND_STOP} t = {v[VS.stop_t_s]:.4f} s, {abs(vz):.4g} m/s {'down' if vz <= 0.0 else 'up'}: a "
                    "pitch-step flight is flown clear of the ground (give it the height or the duration it needs, or "
                    "fly mode = 'landing')")
        return None

    def vehicle_events(self, i: int) -> dict:
        """What happened to vehicle ``i`` on the way (the touchdown record, set by the loop, first)."""
        ev, v = self.events[i], self.vs[i]
        out = dict(ev)
        for key, slot in (("engine_cutoff_s", VS.cutoff_t_s), ("tipped_over_s", VS.tipped_t_s),
                          ("propellant_exhausted_s", VS.exhausted_t_s)):
            if v[slot] == v[slot]:
                out[key] = float(v[slot])
        if "tipped_over_s" in out:
            out["end"] = "tipped over"
        return out

    def trace(self, i: int, reason: str | None = None, *, start: int = 0, stop: int | None = None) -> Any:
        """Vehicle ``i``'s trace of the rows ``start:stop`` recorded so far (``reason``: why the
        whole run stopped, when this vehicle did not stop by itself)."""
        rows = int(self.vs[i, VS.rows]) if stop is None else min(stop, int(self.vs[i, VS.rows]))
        cols = {name: self.table[i, :rows, j] for j, name in enumerate(self.channels)}
        nan = np.full(rows, np.nan)
        for name in tr.NAMES:
            cols.setdefault(name, nan)
        quat = self.quat[i, :rows] if self.record_quat else np.full((rows, 4), np.nan)
        why = (self.stop_reason(i) if stop is None else None) or reason
        t = tr.from_columns(self.scenarios[i], cols, quat, complete=why is None, stop_reason=why, start=start)
        t.wall_time_s = time.perf_counter() - self.wall0
        t.events = self.vehicle_events(i)
        return t
