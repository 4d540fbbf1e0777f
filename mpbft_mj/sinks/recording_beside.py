"""A flight test's Rerun recording encoded by a process forked before the flight (Linux), which
imports Rerun (with the pandas that pyarrow imports at its first conversion, about half a second
together) while the vehicle flies, and encodes the recording while this process draws and writes the
rest. This process still writes the file (atomically, :func:`mpbft_mj.files.write_bytes`), so a refused
write, a full disk or a Ctrl-C behave as when it encodes the recording itself. Where no process
can be forked, or the child fails, the recording is encoded here as before
(:class:`~mpbft_mj.sinks.rerun_sink.FlightRecording`): the same recording.

This module does not import Rerun: the process that flies never pays for it.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from .. import files

#: how long :meth:`RecordingBeside.finish` waits for the child before encoding the recording itself
#: (a child that died is noticed at once; this bounds one that stopped answering: encoding a
#: 20 s flight at 1 kHz takes about 0.1 s here), s
ENCODE_TIMEOUT_S = 120.0


class RecordingBeside:
    """The flight's recording for ``path`` (id ``recording_id``), encoded in a forked child; the
    same calls as :class:`~mpbft_mj.sinks.rerun_sink.FlightRecording` without a live viewer
    (:meth:`begin`, :meth:`finish`, :meth:`close`). :meth:`attach` gives it the vehicle's drawing
    once the flight is built."""

    def __init__(self, process: Any, pipe: Any, path: Path, recording_id: str | None) -> None:
        self.process, self.pipe, self.path, self.recording_id = process, pipe, path, recording_id
        self.drawing: Any = None
        self.begun = False
        self.ready = False  # the child said it has imported Rerun and reads the pipe
        self.finished = False  # it answered finish (and exits)
        self.deadline = float("inf")

    @classmethod
    def start(cls, path: Path, recording_id: str | None) -> "RecordingBeside | None":
        """The child forked now (it starts importing Rerun); None where a process with threads cannot
        be forked safely or no process can be had."""
        from ..background import forked_with_pipe

        got = forked_with_pipe(_encoder_work, "mpbft-recording")
        return None if got is None else cls(*got, path, recording_id)

    def attach(self, drawing: Any) -> None:
        self.drawing = drawing

    def log_static(self, trace_or_scenario: Any) -> None:
        """Nothing: the static part goes into the file at :meth:`finish` (no live viewer here)."""

    def begin(self, trace: Any) -> bool:
        """The child starts encoding ``trace`` (while the figures are drawn), once it is ready."""
        self.deadline = time.monotonic() + ENCODE_TIMEOUT_S
        self.begun = self._send(("begin", trace, self.drawing, self.path, self.recording_id))
        return self.begun

    def finish(self, trace: Any, *, metrics_json: dict | None, metrics_markdown: str | None,
               cross_check_png: Path | None, software: dict[str, str], begun: Any = None) -> None:
        """Write the whole recording (file, atomically): the child's bytes, or, if it has none to
        give, the recording encoded here."""
        results = {"metrics_json": metrics_json, "metrics_markdown": metrics_markdown,
                   "cross_check_png": cross_check_png, "software": software}
        if not self.begun:
            self.deadline = time.monotonic() + ENCODE_TIMEOUT_S
        data = None
        if self._send(("finish", None if self.begun else trace, self.drawing, self.path, self.recording_id, results)):
            data = self._reply()
            self.finished = True
        self.begun = False
        if data is None:  # the child failed or is gone: encoded here, as without it
            from .rerun_sink import FlightRecording

            FlightRecording(self.path, self.drawing, recording_id=self.recording_id).finish(trace, **results)
            return
        files.write_bytes(self.path, data)  # (the child's bytes are never empty: :meth:`_reply`)

    def close(self) -> None:
        """The child ended: it exits once it has answered :meth:`finish`; one that has not (the flight
        was refused or failed) holds nothing of value and is killed at once."""
        try:
            self.pipe.close()
        finally:
            if self.finished:
                self.process.join(2.0)
            if self.process.is_alive():
                self.process.kill()
                self.process.join(2.0)

    def _send(self, message: tuple) -> bool:
        """``message`` to the child once it reads the pipe (never a send that waits on a child still
        importing, or stuck); False if it cannot take it."""
        if not self.ready:
            got = self._receive()
            self.ready = got is not None and got[0] == "ready"
            if not self.ready:
                return False
        try:
            self.pipe.send(message)
        except (OSError, ValueError, EOFError):
            return False
        return True

    def _receive(self) -> tuple | None:
        """The child's next message; None if it died, or sent nothing by the deadline."""
        try:
            while not self.pipe.poll(0.05):
                if not self.process.is_alive() or time.monotonic() > self.deadline:
                    return None
            got = self.pipe.recv()
        except (EOFError, OSError, ValueError, TypeError):
            return None
        return got if isinstance(got, tuple) and len(got) == 2 else None

    def _reply(self) -> bytes | None:
        """The child's bytes; None if it failed, died, or gave nothing by the deadline."""
        got = self._receive()
        if got is None or got[0] != "ok" or not isinstance(got[1], bytes) or not got[1]:
            return None
        return got[1]


def _encoder_work(pipe: Any) -> None:
    """The encoder's process (Ctrl-C is the parent's; it writes what it has): Rerun imported, then
    one recording encoded (:func:`_serve`)."""
    from . import rerun_sink

    rerun_sink.blueprint()  # Rerun's blueprint, and pandas (pyarrow's first conversion), now
    pipe.send(("ready", None))
    _serve(pipe, rerun_sink.FlightRecording)


def _serve(pipe: Any, recording: Any) -> None:
    """Answer the parent: ``begin`` starts a recording of a trace; ``finish`` completes it (or,
    given the trace, encodes one whole), sends back ``("ok", bytes)`` or ``("error", why)``, and
    ends the process's work."""
    started: tuple | None = None  # (recording, its trace, what its begin returned), or the begin's error
    while True:
        try:
            message = pipe.recv()
        except EOFError:
            return
        if message[0] == "begin":
            _, trace, drawing, path, recording_id = message
            try:
                rec = recording(path, drawing, recording_id=recording_id)
                started = (rec, trace, rec.begin(trace))
            except Exception as exc:  # noqa: BLE001 - said at finish; the parent encodes it itself
                started = (f"{type(exc).__name__}: {exc}",)
            continue
        _, trace, drawing, path, recording_id, results = message
        try:
            if trace is not None:  # a whole recording
                data = recording(path, drawing, recording_id=recording_id).encoded(trace, **results)
            elif started is None or len(started) == 1:
                raise RuntimeError(started[0] if started else "finish without begin")
            else:
                rec, trace, begun = started
                data = rec.encoded(trace, begun=begun, **results)
            pipe.send(("ok", data))
        except Exception as exc:  # noqa: BLE001 - the parent encodes it itself
            pipe.send(("error", f"{type(exc).__name__}: {exc}"))
        return  # one recording per process (no end of file to wait for: later forks hold copies of the pipe)
