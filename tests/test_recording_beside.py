"""The flight test's recording encoded by a process forked beside the flight
(:mod:`mpbft_mj.sinks.recording_beside`): the same recording as one encoded in the process that
flies, written by that process, and encoded there when the child cannot do it.

The reference is the recording encoded in-process (:class:`~mpbft_mj.sinks.rerun_sink.FlightRecording`),
read back by the replay's reader: every series, the times, the status and the metrics must be
equal (exactly: the same float64 values go into both), except the metrics' ``wall_time_s``, which
is measured for each flight.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np
import pytest

from mpbft_mj import runner
from mpbft_mj.background import _FORK_SAFE
from mpbft_mj.runner import run_flight_test
from mpbft_mj.sinks import recording_beside
from mpbft_mj.sinks.rerun_replay import read_recording

from conftest import scenario_with

pytestmark = pytest.mark.skipif(not _FORK_SAFE, reason="the recording is encoded beside the flight on Linux only")


@pytest.fixture
def beside(monkeypatch):
    """Every flight test encodes its recording beside the flight (in a test process Rerun is
    imported already, where the runner would encode it here); the encoders started are listed."""
    started = []
    start = recording_beside.RecordingBeside.start

    def tracked(*args, **kwargs):
        got = start(*args, **kwargs)
        started.append(got)
        return got

    monkeypatch.setattr(runner, "recording_beside", lambda recording: True)
    monkeypatch.setattr(recording_beside.RecordingBeside, "start", classmethod(lambda cls, *a, **k: tracked(*a, **k)))
    return started


def _same_recording(a_path, b_path) -> None:
    a, b = read_recording(a_path), read_recording(b_path)
    assert a.series.keys() == b.series.keys()
    for key in a.series:
        np.testing.assert_array_equal(a.series[key], b.series[key], err_msg=key)
    np.testing.assert_array_equal(a.t_s, b.t_s)
    np.testing.assert_array_equal(a.quat_xyzw, b.quat_xyzw)
    assert a.status == b.status
    assert {k: v for k, v in a.metrics.items() if k != "wall_time_s"} == \
        {k: v for k, v in b.metrics.items() if k != "wall_time_s"}


def test_a_recording_encoded_beside_the_flight_equals_one_encoded_here(tmp_path, beside, monkeypatch):
    s = scenario_with(simulation={"duration_s": 3.0}, initial={"pitch_deg": 1.0})
    (tmp_path / "beside").mkdir()
    outcome = run_flight_test(s, tmp_path / "beside", plots=True)
    assert outcome.error is None and len(beside) == 1 and beside[0] is not None
    assert beside[0].finished and not beside[0].process.is_alive()  # it answered, and exited
    monkeypatch.setattr(runner, "recording_beside", lambda recording: False)
    (tmp_path / "here").mkdir()
    assert run_flight_test(s, tmp_path / "here", plots=True).error is None
    _same_recording(tmp_path / "beside" / "run.rrd", tmp_path / "here" / "run.rrd")
    from rerun.chunk import RrdReader

    entities = [sorted({str(c.entity_path) for c in RrdReader(tmp_path / d / "run.rrd").stream()}) for d in ("beside", "here")]
    assert entities[0] == entities[1] and "/meta/cross_check" in entities[0]  # the figure went in too


def test_an_interrupted_flight_leaves_the_same_readable_recording(tmp_path, beside):
    s = scenario_with(simulation={"duration_s": 4.0})

    def interrupt(k, t):
        if t >= 2.0:
            raise KeyboardInterrupt

    outcome = run_flight_test(s, tmp_path, plots=False, on_sample=interrupt)
    assert isinstance(outcome.error, KeyboardInterrupt) and beside[0] is not None
    rec = read_recording(tmp_path / "run.rrd")
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert rec.status["complete"] is False and len(rec.t_s) == metrics["samples_recorded"] == 2000


def test_a_recording_whose_process_died_is_encoded_here(tmp_path, beside, monkeypatch):
    """The child killed before it could answer: the flight test encodes the recording itself."""
    finish = recording_beside.RecordingBeside.finish

    def killed_first(self, *args, **kwargs):
        self.process.kill()
        self.process.join(5.0)
        return finish(self, *args, **kwargs)

    monkeypatch.setattr(recording_beside.RecordingBeside, "finish", killed_first)
    s = scenario_with(simulation={"duration_s": 2.0})
    assert run_flight_test(s, tmp_path, plots=False).error is None
    rec = read_recording(tmp_path / "run.rrd")
    assert rec.status["complete"] is True and len(rec.t_s) == 2001


def test_a_child_that_failed_to_encode_is_not_trusted(tmp_path, beside, monkeypatch):
    """The child's encoding raised: its answer is an error, and the recording is encoded here
    instead, whole (the patch is inherited by the child, which fails; this process does not)."""
    import os

    from mpbft_mj.sinks import rerun_sink

    parent, encoded = os.getpid(), rerun_sink.FlightRecording.encoded

    def fails_in_the_child(self, *args, **kwargs):
        if os.getpid() != parent:
            raise RuntimeError("no encoder here")
        return encoded(self, *args, **kwargs)

    monkeypatch.setattr(rerun_sink.FlightRecording, "encoded", fails_in_the_child)
    s = scenario_with(simulation={"duration_s": 2.0})
    assert run_flight_test(s, tmp_path, plots=False).error is None
    assert beside[0] is not None and beside[0].finished
    assert read_recording(tmp_path / "run.rrd").status["complete"] is True


def test_an_encoder_that_was_never_asked_is_ended_at_once(tmp_path):
    enc = recording_beside.RecordingBeside.start(tmp_path / "run.rrd", "x")
    assert enc is not None and enc.process.is_alive()
    t0 = time.monotonic()
    enc.close()
    assert not enc.process.is_alive() and time.monotonic() - t0 < 1.5  # killed, not waited for
    assert not (tmp_path / "run.rrd").exists()


def test_a_refused_flight_ends_its_encoder_and_writes_nothing(tmp_path, beside):
    from mpbft_mj.errors import MpbftError

    s = scenario_with(controller={"type": "python", "python_class": "no_such_module:Nope"})
    t0 = time.monotonic()
    with pytest.raises(MpbftError):
        run_flight_test(s, tmp_path, plots=False)
    assert time.monotonic() - t0 < 10.0
    assert beside and not beside[0].process.is_alive()
    assert list(tmp_path.iterdir()) == []


def test_the_process_that_flies_a_flight_test_never_imports_rerun(tmp_path):
    """A fresh ``mpbft flight-test`` (the CLI's own code, in a fresh interpreter): the results are
    whole and Rerun was imported only by the process that encoded the recording."""
    probe = ("import sys\nfrom mpbft_mj.cli import main\n"
             f"code = main(['flight-test', '--duration', '2', '--no-plots', '--out', {str(tmp_path / 'out')!r}])\n"
             "print('rerun imported:', 'rerun' in sys.modules, 'exit', code)\n")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=300)
    assert "rerun imported: False exit 0" in done.stdout, done.stdout + done.stderr
    assert read_recording(tmp_path / "out" / "run.rrd").status["complete"] is True
    assert json.loads((tmp_path / "out" / "metrics.json").read_text())["complete"] is True
