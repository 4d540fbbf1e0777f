"""The run loop: MuJoCo steps a plant whose laws are compiled into its callbacks, in chunks, and
stops only where Python must act.

:func:`run` flies a :class:`~mpbft_mj.physics.batch.Batch` (one model, N vehicles; the plant)
with the attitude laws that Python decides (:class:`~mpbft_mj.gnc.provided.ProvidedLaws`: a
user's class, an external flight computer) and observers (a recorder's live view, the FlightGear
pacer, a progress bar): ``mj_step(m, d, nstep=...)`` runs as many physics steps as it can at once,
up to the next sample an observer or a Python law needs, about 50 ms of wall time at most (so
Ctrl-C stops a run within a fifth of a second). Everything a control period does (sensor, law,
actuator, throttle, the trace row, the stops) happens inside MuJoCo's ``mjcb_control`` (in a batch
of burning vehicles called just before the period's step: :meth:`~mpbft_mj.physics.batch.Batch.step`),
every force beside MuJoCo's own inside ``mjcb_passive`` (:mod:`mpbft_mj.physics`).

:class:`Engine` (N vehicles) and :class:`Flight` (one) are the objects callers hold; :func:`fly`
and :func:`fly_many` the functions most use.
"""

from __future__ import annotations

import threading
import time
from typing import Any, Callable, Protocol, Sequence

import mujoco
import numpy as np

from .errors import ConfigError, LinkError, SimulationDiverged, Stopped
from .config import Scenario
from .physics.batch import GROUND_STOP, SHARED_SIM, Batch, batch_key
from .trace import Trace

__all__ = ["Engine", "Flight", "Observer", "fly", "fly_many", "run", "diverged", "batch_key", "SHARED_SIM",
           "GROUND_STOP", "linearize_mujoco"]

#: the wall time one chunk of physics steps aims at, s (Ctrl-C waits for the chunk to end)
CHUNK_WALL_S = 0.05


class Observer(Protocol):
    """Something that follows a run as it flies: called as ``observer(k, t_s)`` after control
    period ``k`` (its end at ``t_s``, s), outside the physics, every ``every`` periods (the
    attribute; 1 when absent)."""

    def __call__(self, k: int, t_s: float) -> None: ...


def _every(observer: Any) -> int:
    return max(1, int(getattr(observer, "every", 1)))


class _Warnings:
    """MuJoCo's warnings while flights run (``mju_user_warning`` is process-wide: installed once
    for all the threads flying, each thread's first warning kept). MuJoCo then neither prints them
    nor writes ``MUJOCO_LOG.TXT``; each data's own counters say which flight warned."""

    _lock = threading.Lock()
    _users = 0
    _previous: Any = None
    _first: dict[int, str] = {}
    _mine: set[int] = set()  # the threads that installed it and have not removed it

    @classmethod
    def _catch(cls, text: str) -> None:  # called from C: must not raise
        cls._first.setdefault(threading.get_ident(), " ".join(str(text).split()))

    @classmethod
    def install(cls) -> None:
        with cls._lock:
            if cls._users == 0:
                cls._previous = mujoco.get_mju_user_warning()
                mujoco.set_mju_user_warning(cls._catch)
            cls._users += 1
            cls._mine.add(threading.get_ident())
        cls._first.pop(threading.get_ident(), None)

    @classmethod
    def remove(cls) -> None:
        me = threading.get_ident()
        with cls._lock:
            if me not in cls._mine:
                return
            cls._mine.discard(me)
            cls._users -= 1
            if cls._users == 0:
                mujoco.set_mju_user_warning(cls._previous)

    @classmethod
    def first(cls) -> str | None:
        return cls._first.get(threading.get_ident())


def _warned(d: mujoco.MjData) -> list[str]:
    """The warnings MuJoCo counted in ``d``, by name and count (empty, in about a microsecond, when
    there are none: this is asked after every chunk)."""
    counts = d.warning.number
    if not np.count_nonzero(counts):
        return []
    return [f"{name} ({counts[i]} times)" for name, i in _WARNINGS if counts[i] > 0]


_WARNINGS = tuple((name, int(value)) for name, value in mujoco.mjtWarning.__members__.items() if name != "mjNWARNING")


class _Diverged(Exception):
    """MuJoCo warned or reset the data in a chunk (internal)."""


def _chunk_periods(batch: Batch, wall_per_step: float, limit: int) -> int:
    """How many control periods the next chunk flies: about :data:`CHUNK_WALL_S` of wall time,
    at most ``limit`` (the next sample Python must see) and what the noise buffers hold."""
    sub = batch.sim.substeps
    cap = max(1, batch.max_chunk_steps // sub)
    want = int(CHUNK_WALL_S / wall_per_step) // sub if wall_per_step > 0.0 else 1
    return max(1, min(limit, cap, want))


def run(batch: Batch, laws: Any = None, observers: Sequence[Observer] = (),
        on_done: Callable[[int, Trace], None] | None = None, *, per_period: bool = False,
        stop: threading.Event | None = None) -> list[Trace]:
    """Fly every vehicle of ``batch``; one :class:`Trace` each, in order.

    ``laws`` (:class:`~mpbft_mj.gnc.provided.ProvidedLaws`) decide the commands of the vehicles
    whose law Python runs, at each of their samples; ``observers`` follow the run; ``on_done(i,
    trace)`` is told of vehicle ``i``'s final trace as its run ends. ``per_period``: one chunk per
    control period (how a flight that made MuJoCo warn is flown again, to stop at that period).
    ``stop``: set by another thread to end the run at its next chunk (raises ``Stopped``).

    Raises:
        _Diverged: MuJoCo warned (the caller flies again per period or alone).
        BaseException: whatever a law, an observer or Ctrl-C raised, with ``traces`` attached.
    """
    sim = batch.sim
    n, sub, period = sim.n_samples, sim.substeps, sim.control_period_s
    batch.reset()
    if laws:
        laws.reset()
    for i in range(batch.n):
        batch.events[i].update(laws.events(i) if laws is not None else {})
    cadence = [(o, _every(o)) for o in observers]
    reported = [False] * batch.n
    k, wall_per_step = 0, 0.0
    _Warnings.install()
    batch.install()
    try:
        each_period = bool(laws) or per_period
        arrays = batch.computer.by_name
        while True:
            flying = batch.any_active()
            if laws and flying:
                laws.decide(arrays, k, batch.pre_sample(k))
                flying = batch.any_active()
            if k >= n - 1 or not flying:
                break
            limit = 1 if each_period else min([e - k % e for _, e in cadence] + [n - 1 - k])
            periods = 1 if each_period else _chunk_periods(batch, wall_per_step, min(limit, n - 1 - k))
            t0 = time.perf_counter()
            batch.step(periods * sub)
            wall_per_step = (time.perf_counter() - t0) / (periods * sub)
            k += periods
            batch.record_touchdowns()
            if _Warnings.first() is not None or _warned(batch.data) or abs(batch.data.time - k * period) > 1e-6 * period:
                raise _Diverged(k)
            if on_done is not None:
                _report_done(batch, on_done, reported)
            if stop is not None and stop.is_set():
                raise Stopped("stopped: another thread of the campaign stopped")
            for observer, every in cadence:
                if k % every == 0:
                    observer(k - 1, k * period)
        if batch.any_active():
            batch.finish()
            if _Warnings.first() is not None or _warned(batch.data):
                raise _Diverged(k)
    except _Diverged:
        raise
    except BaseException as exc:
        reason = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        exc.traces = [batch.trace(i, reason) for i in range(batch.n)]  # type: ignore[attr-defined]
        if batch.n == 1:
            exc.trace = exc.traces[0]  # type: ignore[attr-defined]
        raise
    finally:
        _put_away(batch)
    traces = [batch.trace(i) for i in range(batch.n)]
    if on_done is not None:
        for i, t in enumerate(traces):
            if not reported[i]:
                on_done(i, t)
    return traces


def _put_away(batch: Batch) -> None:
    """MuJoCo's callbacks and warning handler put back, even if Ctrl-C lands while it is done (the
    interrupt is raised again after)."""
    interrupted = None
    for _ in range(100):
        try:
            batch.remove()
            _Warnings.remove()
            break
        except KeyboardInterrupt as exc:  # each step is idempotent: do the rest, then pass it on
            interrupted = exc
    if interrupted is not None:
        raise interrupted


def _report_done(batch: Batch, on_done: Callable, reported: list[bool]) -> None:
    """Tell ``on_done`` of the vehicles whose run ended in the last chunk."""
    for i in np.flatnonzero(~batch.active):
        if not reported[i]:
            reported[i] = True
            on_done(int(i), batch.trace(int(i)))


def _diverged_trace(batch: Batch, laws: Any) -> Trace:
    """The one vehicle of ``batch`` flown again one control period at a time, to the period in
    which MuJoCo warned or reset its data: its trace up to that sample, and why."""
    try:
        run(batch, laws, per_period=True)
    except _Diverged as exc:
        k = int(exc.args[0])  # the periods flown when it was seen: the warning came in period k - 1
        d, t_s = batch.data, (k - 1) * batch.sim.control_period_s
        first = _Warnings.first()
        if abs(d.time - k * batch.sim.control_period_s) > 1e-6 * batch.sim.control_period_s:
            what = ", ".join(_warned(d)) or "none recorded"
            why = (f"MuJoCo reset the simulation near t={k * batch.sim.control_period_s:.4f} s (time now {d.time:.4f} s): "
                   f"the state diverged; MuJoCo warnings: {what}" + (f" (first: {first})" if first else ""))
        else:
            count = sum(d.warning[i].number for _, i in _WARNINGS)
            more = f" ({count - 1} more after it)" if count > 1 else ""
            why = f"MuJoCo warned in the control period from t={t_s:.4f} s: {first or ', '.join(_warned(d))}{more}; " \
                  "the flight stopped there"
        return batch.trace(0, "SimulationDiverged: " + why, stop=k)
    raise RuntimeError("a flight that made MuJoCo warn flew without a warning the second time")  # pragma: no cover


class Engine:
    """Fly ``scenarios`` side by side in one model; :meth:`run` returns one :class:`Trace` each.

    Args:
        scenarios: what to fly; they must share the simulation options of :data:`SHARED_SIM`.
        on_sample: an observer (``f(k, t_s)`` after control period ``k``, every ``f.every``
            periods; :class:`Observer`), e.g. a real-time pacer.
        channels: the trace channels to record (default: all, and the attitude quaternion).
            Campaigns record only what their scoring reads; the others read back as NaN. The
            flight is the same.
        on_done: ``f(i, trace)``, called with vehicle ``i``'s final trace as soon as its run ends
            (it stopped, its landing settled, or the batch reached its end). A vehicle flown again
            (one vehicle at a time after a MuJoCo warning) is reported again, with the same trace.
    """

    def __init__(self, scenarios: Sequence[Scenario], *, on_sample: Observer | None = None,
                 channels: Sequence[str] | None = None, on_done: Callable[[int, Trace], None] | None = None) -> None:
        if isinstance(scenarios, Scenario) or not isinstance(scenarios, Sequence):
            raise ConfigError(f"the engine takes a list of scenarios, not {type(scenarios).__name__}")
        from .gnc.provided import ProvidedLaws

        self.scenarios = list(scenarios)
        self.n = len(self.scenarios)
        self.channels = None if channels is None else tuple(channels)
        #: the plant: the vehicles' model and data, and the arrays the compiled laws fly
        self.plant = Batch(self.scenarios, channels=self.channels)
        #: the attitude laws Python decides (a user's class, an external flight computer)
        self.laws = ProvidedLaws(self.scenarios)
        #: what follows the run as it flies (:class:`Observer`)
        self.observers: list[Observer] = [] if on_sample is None else [on_sample]
        self.on_done = on_done
        #: set by another thread to stop this run at its next chunk (:func:`fly_many` with threads)
        self.stop: threading.Event | None = None

    @property
    def model(self) -> mujoco.MjModel:
        return self.plant.model

    @property
    def data(self) -> mujoco.MjData:
        return self.plant.data

    @property
    def rockets(self) -> list:
        """The built vehicles (their shapes and indices in the model)."""
        return self.plant.kind.rockets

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
            traces = self._run()
            complete = all(t.complete for t in traces)
            return traces
        finally:
            self.laws.close(complete=complete)  # an external flight computer is told the flight ended

    def _run(self) -> list[Trace]:
        try:
            traces = run(self.plant, self.laws, self.observers, self.on_done, stop=self.stop)
        except _Diverged:
            if self.n == 1:
                raise diverged(self._link(_diverged_trace(self.plant, self.laws))) from None
            traces = []
            for i, s in enumerate(self.scenarios):
                traces.append(_fly_alone(s, self.channels))
                if self.on_done is not None:
                    self.on_done(i, traces[-1])
            return traces
        except BaseException as exc:
            for t in getattr(exc, "traces", ()):
                self._link(t)
            raise
        return [self._link(t) for t in traces]

    def _link(self, trace: Trace) -> Trace:
        stats = self.laws.link_stats()
        if stats is not None:  # software in the loop: what happened on the link
            trace.events["sil_link"] = stats
        return trace

    def snapshot(self, start: int = 0, i: int = 0) -> Trace:
        """Vehicle ``i``'s rows ``start:`` recorded so far, for sinks that follow a run as it grows."""
        return self.plant.trace(i, "running", start=start)

    def newest(self, i: int = 0) -> tuple[int, dict[str, np.ndarray]]:
        """Vehicle ``i``'s count of recorded rows and its columns (views, by channel name)."""
        return self.plant.rows(i), self.plant.columns(i)

    def close(self) -> None:
        """Release what the laws hold (an external flight computer's link) without flying."""
        self.laws.close()


class Flight(Engine):
    """One flight of ``scenario`` (the engine with one vehicle)."""

    def __init__(self, scenario: Scenario, *, on_sample: Observer | None = None) -> None:
        if not isinstance(scenario, Scenario):
            raise ConfigError(f"a flight takes a Scenario, not {type(scenario).__name__}")
        super().__init__([scenario], on_sample=on_sample)
        self.scenario = scenario

    @property
    def rocket(self) -> Any:
        return self.rockets[0]

    @property
    def drawing(self) -> Any:
        """What the sinks draw of the vehicle (:class:`~mpbft_mj.trace.VehicleDrawing`: the planar
        model's geoms; a 6-DOF flight is drawn on the planar vehicle's shapes)."""
        from .physics.model import build, vehicle_drawing

        return vehicle_drawing(self.rocket if self.scenario.sim.dof != 6 else build(self.scenario))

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


def _fly_alone(scenario: Scenario, channels: Sequence[str] | None = None) -> Trace:
    try:
        return Engine([scenario], channels=channels).run()[0]
    except SimulationDiverged as exc:
        return exc.trace  # type: ignore[attr-defined]


def fly(scenario: Scenario) -> Trace:
    """Fly ``scenario`` once and return the :class:`Trace` (see :class:`Flight`)."""
    return Flight(scenario).run()


def fly_many(scenarios: Sequence[Scenario], *, batch_size: int = 200,
             channels: Sequence[str] | None = None, progress: Callable[[int], None] | None = None,
             on_done: Callable[[int, Trace], None] | None = None, threads: int = 1,
             stop: threading.Event | None = None) -> list[Trace]:
    """Fly ``scenarios`` in batches of up to ``batch_size`` per model (consecutive scenarios that
    share the simulation options); one trace each, in order, whatever the batching (a vehicle's
    trace does not depend on its batch). A scenario flown by an external flight computer flies
    alone, in its turn (its link serves one vehicle); a :class:`~mpbft_mj.errors.LinkError` (no
    hello, or no reply in time) stops the list there, the traces so far attached as ``traces``.
    ``progress(n)`` is told of every ``n`` vehicle-samples flown (for a progress bar; the total is
    the sum of the scenarios' ``n_samples``). ``on_done(j, trace)`` is told of scenario ``j``'s
    final trace as soon as its run ends (:class:`Engine`'s ``on_done``).

    ``threads``: batches flown at once, each in a thread of its own (MuJoCo's step and the
    compiled laws run without the GIL; the batches are then at most ``len / threads`` vehicles).
    The traces are the same bits whatever the thread count; the callbacks are called one at a time.
    ``stop``: set by another thread to end the flights at their next chunk."""
    scenarios = list(scenarios)
    if threads > 1 and len(scenarios) > 1 and not any(s.controller.type == "external" for s in scenarios):
        return _fly_threads(scenarios, min(batch_size, -(-len(scenarios) // threads)), channels, progress, on_done,
                            threads)
    out: list[Trace] = []
    i = 0
    try:
        while i < len(scenarios):
            j = _batch_end(scenarios, i, batch_size)
            if scenarios[i].controller.type == "external":  # one flight computer per link: alone, in turn
                out.append(_fly_alone(scenarios[i]))
                if (out[-1].stop_reason or "").startswith("LinkError: "):
                    # a silent flight computer: every later flight would wait for the same link
                    raise LinkError(out[-1].stop_reason.removeprefix("LinkError: "))
                if on_done is not None:
                    on_done(i, out[-1])
                told = 0
            else:
                done = None if on_done is None else (lambda v, trace, first=i: on_done(first + v, trace))
                hook = None if progress is None else _ProgressHook(progress, j - i)
                engine = Engine(scenarios[i:j], channels=channels, on_sample=hook, on_done=done)
                engine.stop = stop
                out.extend(engine.run())
                told = 0 if hook is None else hook.told
            if progress is not None:  # the rest of the batch (its last samples, runs that ended early)
                progress(scenarios[i].sim.n_samples * (j - i) - told)
            i = j
    except BaseException as exc:  # the traces so far: whole batches, then the interrupted one's
        exc.traces = out + list(getattr(exc, "traces", []))  # type: ignore[attr-defined]
        raise
    return out


def _fly_threads(scenarios: list[Scenario], batch_size: int, channels: Sequence[str] | None,
                 progress: Callable[[int], None] | None, on_done: Callable[[int, Trace], None] | None,
                 threads: int) -> list[Trace]:
    """:func:`fly_many`'s batches shared out over ``threads`` threads. Ctrl-C (or an error in one)
    stops every thread at its next chunk; the traces flown so far are attached as ``traces``."""
    spans, i = [], 0
    while i < len(scenarios):
        j = _batch_end(scenarios, i, batch_size)
        spans.append((i, j))
        i = j
    lock, stop = threading.Lock(), threading.Event()
    done: dict[int, list[Trace]] = {}
    partial: dict[int, list[Trace]] = {}
    failed: list[BaseException] = []
    queue = list(reversed(spans))

    def told(n: int) -> None:
        with lock:
            progress(n)  # type: ignore[misc]

    def finished(start: int) -> Callable[[int, Trace], None] | None:
        if on_done is None:
            return None

        def call(v: int, trace: Trace) -> None:
            with lock:
                on_done(start + v, trace)
        return call

    def worker() -> None:
        while not stop.is_set():
            with lock:
                if not queue:
                    return
                start, end = queue.pop()
            hook = None if progress is None else _ProgressHook(told, end - start)
            engine = Engine(scenarios[start:end], channels=channels, on_sample=hook, on_done=finished(start))
            engine.stop = stop
            try:
                done[start] = engine.run()
            except BaseException as exc:  # noqa: BLE001 - passed to the caller's thread
                partial[start] = list(getattr(exc, "traces", []))
                if not isinstance(exc, Stopped):
                    failed.append(exc)
                stop.set()
                return
            if hook is not None:
                told(scenarios[start].sim.n_samples * (end - start) - hook.told)

    pool = [threading.Thread(target=worker, name=f"mpbft-fly-{t}", daemon=True) for t in range(min(threads, len(spans)))]
    try:
        for t in pool:
            t.start()
        for t in pool:
            while t.is_alive():
                t.join(0.05)  # short waits: Ctrl-C reaches this thread at once
    except BaseException as exc:
        stop.set()
        for t in pool:
            t.join()
        exc.traces = _in_order(done, partial)  # type: ignore[attr-defined]
        raise
    if failed:
        exc = failed[0]
        exc.traces = _in_order(done, partial)  # type: ignore[attr-defined]
        raise exc
    return [tr for start, _ in spans for tr in done[start]]


def _in_order(done: dict[int, list[Trace]], partial: dict[int, list[Trace]]) -> list[Trace]:
    return [tr for start in sorted({**done, **partial}) for tr in done.get(start, partial.get(start, []))]


def _batch_end(scenarios: list[Scenario], i: int, batch_size: int) -> int:
    """The end of the batch that starts at ``i``: consecutive scenarios sharing the simulation
    options, up to ``batch_size``; an external flight computer's scenario alone."""
    if scenarios[i].controller.type == "external":
        return i + 1
    key, j = batch_key(scenarios[i]), i + 1
    while j < len(scenarios) and j - i < batch_size and batch_key(scenarios[j]) == key \
            and scenarios[j].controller.type != "external":
        j += 1
    return j


class _ProgressHook:
    """``progress(n)`` told of every 250 samples a batch of ``width`` vehicles flies."""

    every = 250

    def __init__(self, progress: Callable[[int], None], width: int) -> None:
        self.progress, self.width, self.told = progress, width, 0

    def __call__(self, k: int, _t_s: float) -> None:
        self.progress(self.every * self.width)
        self.told += self.every * self.width


def linearize_mujoco(scenario: Scenario, *, eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time ``A`` (2x2) and ``B`` (2x1) of the MuJoCo pitch dynamics about
    ``theta = q = delta = 0``, by central differences of ``qacc`` from ``mj_forward`` with the
    package's passive forces (compiled) installed and the flight computer held off. Independent
    of :mod:`mpbft_mj.linear`, so the two can be compared."""
    return Batch([scenario]).linearize(eps=eps)
