"""One flight test with all its outputs: fly, score, write files, record, whatever happens.

An interrupted or diverged flight still leaves ``trace.csv``, a ``metrics.json`` that says the run
was incomplete (and why), and a readable ``run.rrd`` holding everything up to the interruption.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from .errors import InterruptedAfterWriting, SimulationDiverged
from .files import deferred_interrupt, remove_results
from .evaluation import evaluate
from .evaluation.pitch_step import FlightTestResult, start_linear_responses
from .sinks.report import format_report, incomplete_json, start_trace_csv, write_json, write_trace_csv
from .evaluation.results import software_versions
from .config import Scenario
from .engine import Flight, diverged
from .trace import Trace, empty as empty_trace


@dataclass(frozen=True)
class RecordingOptions:
    """Where the Rerun recording goes: always ``run.rrd``; optionally a viewer too."""

    enabled: bool = True
    spawn: bool = False
    connect: str | None = None
    live_every_s: float = 0.1  # streaming period (simulated seconds) when a viewer is attached


@dataclass
class FlightTestOutcome:
    """What :func:`run_flight_test` produced. ``result`` is None when the flight stopped early."""

    trace: Trace
    result: FlightTestResult | None
    paths: dict[str, Path]
    error: BaseException | None


#: every file a flight test's result set can hold (``metrics.json`` first: it is written last), all
#: removed from the folder as a run begins to write its own set there (:func:`remove_results`)
RESULT_FILES = ("metrics.json", "trace.csv", "run.rrd", "pitch.png", "error_control.png", "flight.png")


def run_flight_test(
    scenario: Scenario,
    out_dir: Path,
    *,
    plots: bool = True,
    recording: RecordingOptions = RecordingOptions(),
    on_sample: Callable[[int, float], None] | None = None,
    flightgear: Any = None,
    flown: Trace | None = None,
    progress: bool | None = False,
) -> FlightTestOutcome:
    """Fly ``scenario`` and write every output into ``out_dir`` (which must exist).

    ``on_sample(k, t_s)`` is called after each control period (outside the physics), for sinks
    that follow the run as it goes. ``flightgear`` (a
    :class:`~mpbft_mj.sinks.flightgear.FlightGearStream`) paces the run to wall clock and sends
    one packet per 20 ms of simulated time. ``flown``: the trace of this scenario already flown
    (in a batch, by :func:`mpbft_mj.engine.fly_many`): it is scored and written, not flown again.
    ``progress``: a bar of simulated time on stderr for a long flight (:data:`LONG_FLIGHT_STEPS`)
    and for a FlightGear stream: ``None`` on a terminal only, ``True`` always, ``False`` never
    (the default for callers that show their own progress); a stream's bar follows ``None`` when False.

    Order, so that no result is lost and none is half written: everything that can refuse the
    scenario (model build, devices) runs before any file is touched; then the flight; then the
    scoring; then the result set is written with Ctrl-C held off (each file atomically,
    ``metrics.json`` last), after the files of an earlier set in ``out_dir`` are removed
    (:data:`RESULT_FILES`: a figure of another mode, or of a complete run, would otherwise be left
    beside the new set's files). A :class:`SimulationDiverged` or ``KeyboardInterrupt`` during the
    flight or the scoring is caught, the partial results are written (``metrics.json`` says
    ``complete: false`` and why), and the exception is returned in ``error`` (not raised). A
    Ctrl-C while a result set is written (or after it, as the helper processes are waited for) is
    raised once the set is on disk, as :class:`~mpbft_mj.errors.InterruptedAfterWriting`, a
    ``KeyboardInterrupt`` whose ``outcome`` is that set's.
    """
    from .gnc.guidance import check_reach

    check_reach(scenario)  # a guided landing beyond the vehicle's reach: refused before anything is written
    # Rerun and matplotlib imported beside the flight, not after it (the recording's process first: it
    # must not hold a copy of the plotter's pipe, whose end of file stops the plotter)
    beside = _recording_beside(recording, out_dir) if flown is None else None
    plotter = Plotter.start() if plots else None
    written = None  # once a result set is on disk, a Ctrl-C from here on says where it is
    try:
        written = _run_flight_test(scenario, out_dir, plots, recording, on_sample, flightgear, flown, progress,
                                   plotter, beside)
    except InterruptedAfterWriting as exc:
        written = exc.outcome
        raise
    finally:
        try:
            for child in (plotter, beside):
                if child is not None:
                    child.close()
        except KeyboardInterrupt as exc:  # waiting for a child that had done its part
            if written is None:
                raise
            raise InterruptedAfterWriting(written) from exc
    return written


#: whether this process has had a recording encoded beside its flight (:func:`_recording_beside`)
_BESIDE_ONCE: list[bool] = []


def recording_beside(recording: RecordingOptions) -> bool:
    """Whether this process's next flight test would have its recording encoded by a process forked
    beside the flight (:class:`~mpbft_mj.sinks.recording_beside.RecordingBeside`), which saves this
    process Rerun's imports: a recording to the file only (no live viewer), on Linux (forking a
    process with threads is safe there), in a process that has not imported Rerun and has not had
    a recording encoded beside it before (a process that flies again encodes its later recordings
    itself: Rerun imported once)."""
    import sys

    from .background import _FORK_SAFE

    return (recording.enabled and not recording.spawn and not recording.connect and _FORK_SAFE
            and "rerun" not in sys.modules and not _BESIDE_ONCE)


def _recording_beside(recording: RecordingOptions, out_dir: Path) -> Any:
    """The recording's encoder, forked now, where :func:`recording_beside`; else None (encoded here)."""
    if not recording_beside(recording):
        return None
    from .sinks.recording_beside import RecordingBeside

    _BESIDE_ONCE.append(True)
    return RecordingBeside.start(out_dir / "run.rrd", out_dir.name)


def _run_flight_test(scenario: Scenario, out_dir: Path, plots: bool, recording: RecordingOptions,
                     on_sample: Callable[[int, float], None] | None, flightgear: Any, flown: Trace | None,
                     progress: bool | None, plotter: Any, beside: Any) -> FlightTestOutcome:
    try:
        flight, rec, paths, bars = _prepare(scenario, out_dir, recording, on_sample, flightgear, progress, beside)
    except KeyboardInterrupt as exc:  # before the flight began: say so, in the folder asked for
        empty, paths = interrupted_before_flight(scenario, out_dir)
        return FlightTestOutcome(empty, None, paths, exc)

    if flown is not None:  # not flown here: an external flight computer's link is not needed
        flight.close()
    try:
        try:
            if flown is None:
                linear_done = start_linear_responses(scenario)  # on the other core, while it flies
                try:
                    trace = flight.run()
                finally:
                    linear_done()
            elif not flown.complete:
                raise diverged(flown)
            else:
                trace = flown
        finally:
            for close in bars:  # a flight that ends early (a landing settled) ends its bar too
                close()
    except (SimulationDiverged, KeyboardInterrupt) as exc:
        trace = getattr(exc, "trace", None)
        if trace is None:  # interrupted while the run was being set up: no sample yet
            trace = empty_trace(scenario, f"{type(exc).__name__}: before the flight started")
        return _write_incomplete(trace, exc, out_dir, paths, rec)

    if scenario.mode == "pitch-step":
        report, figure = format_report, "pitch_plot"
    else:
        from .sinks.report import format_vertical

        report, figure = format_vertical, "flight_plot"
    try:
        result = evaluate(trace)
    except KeyboardInterrupt as exc:
        trace.complete, trace.stop_reason = False, "KeyboardInterrupt: interrupted while scoring the flight"
        return _write_incomplete(trace, exc, out_dir, paths, rec)
    except BaseException:
        if rec is not None:
            rec.close()
        raise
    return _held_write(lambda: _write_complete(trace, result, out_dir, paths, rec, plotter, plots, report, figure))


def _held_write(write: Callable[[], FlightTestOutcome]) -> FlightTestOutcome:
    """``write()`` (a result set) with Ctrl-C held off: one that came meanwhile is raised once the
    set is on disk, as :class:`~mpbft_mj.errors.InterruptedAfterWriting` carrying what was written
    (a plain ``KeyboardInterrupt`` said only "interrupted", though the set was whole)."""
    written = None
    try:
        with deferred_interrupt():
            written = write()
    except KeyboardInterrupt as exc:
        if written is None:  # raised by the writing itself: nothing whole to point to
            raise
        raise InterruptedAfterWriting(written) from exc
    return written


def _write_complete(trace: Trace, result: Any, out_dir: Path, paths: dict[str, Path], rec: Any, plotter: Any,
                    plots: bool, report: Callable[..., str], figure: str) -> FlightTestOutcome:
    """The whole result set of a scored flight (the caller holds Ctrl-C off)."""
    try:
        remove_results(out_dir, RESULT_FILES)
        paths["trace"] = out_dir / "trace.csv"
        csv_written = start_trace_csv(trace, paths["trace"])  # beside the plots and the recording
        try:
            drawing = plotter.draw(result, out_dir) if plotter is not None and plots else None
            begun = rec.begin(trace) if rec is not None else None  # while the figures are drawn
            drawn = drawing() if drawing is not None else None
            paths.update(drawn if drawn is not None else _write_plots(result, out_dir, plots))
            if rec is not None:
                rec.finish(trace, metrics_json=result.to_json(), metrics_markdown=report(result, fmt="github"),
                           cross_check_png=paths.get(figure), software=software_versions(), begun=begun)
        finally:
            csv_written()
            # Rerun's stream let go of here, with Ctrl-C held: its __del__ runs Python code, and an
            # interrupt that landed there was printed as "Exception ignored" and lost
            begun = None
        paths["metrics"] = out_dir / "metrics.json"
        write_json(result.to_json(), paths["metrics"])  # last: its presence means the set is whole
    except BaseException:
        if rec is not None:
            rec.close()
        raise
    return FlightTestOutcome(trace, result, paths, None)


def interrupted_before_flight(scenario: Scenario, out_dir: Path) -> tuple[Trace, dict[str, Path]]:
    """The result set of a run interrupted before its first sample: the trace header and a
    metrics.json that says so."""
    empty = empty_trace(scenario, "KeyboardInterrupt: before the flight started")
    paths = {"trace": out_dir / "trace.csv", "metrics": out_dir / "metrics.json"}
    with deferred_interrupt():
        remove_results(out_dir, RESULT_FILES)
        write_trace_csv(empty, paths["trace"])  # the header: no sample was flown
        write_json(incomplete_json(empty), paths["metrics"])
    return empty, paths


def _write_incomplete(trace: Trace, exc: BaseException, out_dir: Path, paths: dict[str, Path],
                      rec: Any) -> FlightTestOutcome:
    """The result set of a run that stopped: trace.csv, run.rrd and a metrics.json that says so."""

    def write() -> FlightTestOutcome:
        remove_results(out_dir, RESULT_FILES)
        paths["trace"] = out_dir / "trace.csv"
        paths["metrics"] = out_dir / "metrics.json"
        write_trace_csv(trace, paths["trace"])
        summary = incomplete_json(trace)
        if rec is not None:
            rec.finish(trace, metrics_json=summary, metrics_markdown=None, cross_check_png=None,
                       software=software_versions())
        write_json(summary, paths["metrics"])
        return FlightTestOutcome(trace, None, paths, exc)

    return _held_write(write)


class Plotter:
    """The flight test's figures drawn in a process forked before the flight, which imports
    matplotlib while the vehicle flies (about a third of a second) and draws when the result comes
    (while this process writes the recording). Where no process can be forked (not Linux), or the
    child fails, the figures are drawn here as before (:func:`_write_plots`): the same files."""

    def __init__(self, process: Any, pipe: Any) -> None:
        self.process, self.pipe = process, pipe

    @classmethod
    def start(cls) -> "Plotter | None":
        from .background import forked_with_pipe

        got = forked_with_pipe(_plotter_work, "mpbft-plots")
        return None if got is None else cls(*got)

    def draw(self, result: Any, out_dir: Path) -> Callable[[], dict[str, Path] | None]:
        """Send ``result`` to be drawn into ``out_dir``; the returned ``wait()`` gives the figures'
        paths (None: the child failed, draw them here)."""
        try:
            self.pipe.send((result, out_dir))
        except (OSError, ValueError, EOFError):
            return lambda: None

        def wait() -> dict[str, Path] | None:
            try:
                got = self.pipe.recv() if self.pipe.poll(120.0) else None
            except (EOFError, OSError):
                return None
            return got if isinstance(got, dict) else None

        return wait

    def close(self) -> None:
        try:
            self.pipe.close()
        finally:
            self.process.join(2.0)
            if self.process.is_alive():  # pragma: no cover - a child that never finished
                self.process.kill()


def _plotter_work(pipe: Any) -> None:
    """The plotter's process (Ctrl-C is the parent's; it writes what it has): draw each result sent
    until the parent closes its end."""
    from .sinks import plots  # matplotlib, now, while the vehicle flies

    plots.warm_up()  # and the fonts
    while True:
        try:
            result, out_dir = pipe.recv()
        except EOFError:
            return
        try:
            pipe.send(_write_plots(result, out_dir, True))
        except Exception as exc:  # noqa: BLE001 - the parent draws them itself
            pipe.send(f"{type(exc).__name__}: {exc}")


def _write_plots(result: Any, out_dir: Path, plots: bool) -> dict[str, Path]:
    """The plots of a scored flight (trace.csv and metrics.json are written by the caller)."""
    paths: dict[str, Path] = {}
    if not plots:
        return paths
    if result.scenario.mode == "pitch-step":
        from .sinks.plots import plot_flight

        paths.update(plot_flight(result, out_dir))
    else:
        from .sinks.plots import plot_vertical

        paths.update(plot_vertical(result, out_dir))
    return paths


#: a flight of at least this many physics steps shows a progress bar on a terminal (about a
#: second of flying here; the default 20 s pitch step has 20 000)
LONG_FLIGHT_STEPS = 40_000


def _stream_progress(stream: Any, scenario: Scenario, *, on: bool | None = None) -> Callable[[int, float], None]:
    """On a terminal (or when ``on``): a bar of simulated time; with a FlightGear ``stream``, first
    where the flight streams, at what pace, and that Ctrl-C stops it (the results are kept)."""
    import sys

    from tqdm import tqdm

    on = sys.stderr.isatty() if on is None else on
    if on and stream is not None:
        pace = getattr(getattr(stream, "pacer", None), "factor", None)
        print(f"streaming to FlightGear at {stream.host}:{stream.port}, "
              + (f"{pace:g}x real time" if pace else "unpaced") + "; Ctrl-C stops the flight (the results so far are kept)",
              file=sys.stderr)
    bar = tqdm(total=round(scenario.sim.duration_s, 3), unit="sim s", desc="flight", disable=not on, leave=False,
               bar_format="{desc}: {n:.1f}/{total:.1f} sim s {bar} {elapsed}")
    def hook(k: int, t_s: float) -> None:
        bar.update(round(t_s - bar.n, 3))
        if k >= scenario.sim.n_samples - 2:
            bar.close()

    hook.every = max(1, int(round(0.5 / scenario.sim.control_period_s)))  # type: ignore[attr-defined]
    hook.close = bar.close  # type: ignore[attr-defined]
    return hook


def _prepare(scenario: Scenario, out_dir: Path, recording: RecordingOptions,
             on_sample: Callable[[int, float], None] | None, flightgear: Any,
             progress: bool | None = None, beside: Any = None,
             ) -> tuple[Flight, Any, dict[str, Path], list[Callable[[], None]]]:
    """The flight and its sinks, built before anything is written (a refused scenario stops here),
    and the closers of its progress bars. ``beside``: the recording's forked encoder, if it has one
    (:func:`_recording_beside`)."""
    flight = Flight(scenario)  # validates the devices before anything is written
    rec = None
    paths: dict[str, Path] = {}
    if beside is not None:
        paths["recording"] = beside.path
        beside.attach(flight.drawing)
        rec = beside
    elif recording.enabled:
        from .sinks.rerun_sink import FlightRecording

        paths["recording"] = out_dir / "run.rrd"
        rec = FlightRecording(paths["recording"], flight.drawing, spawn=recording.spawn, connect=recording.connect,
                              recording_id=out_dir.name)
        rec.log_static(scenario)
    hooks = [on_sample] if on_sample is not None else []
    if flightgear is not None:
        from .sinks.flightgear import stream_live

        hooks.append(stream_live(flightgear, flight))
        hooks.append(_stream_progress(flightgear, scenario, on=None if progress is False else progress))
    elif progress is not False and scenario.sim.n_samples * scenario.sim.substeps >= LONG_FLIGHT_STEPS:
        hooks.append(_stream_progress(None, scenario, on=progress))  # a long flight: its simulated time
    bars = [h.close for h in hooks if hasattr(h, "close")]
    if rec is not None and (recording.spawn or recording.connect):
        every = max(1, int(round(recording.live_every_s / scenario.sim.control_period_s)))

        def stream(k: int, _t: float) -> None:
            rec.on_progress(flight.snapshot(rec.samples_sent))

        stream.every = every  # type: ignore[attr-defined]
        hooks.append(stream)
    flight.observers = hooks
    return flight, rec, paths, bars
