"""Rerun recordings: round trip, pose, interrupted runs, replay's bad input (issue 3).

All in temporary files; no viewer is needed.
"""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
import rerun as rr
from scipy.spatial.transform import Rotation

from mpbft_mj.cli import main
from mpbft_mj.errors import RecordingError
from mpbft_mj.evaluation.metrics import METRIC_KEYS
from mpbft_mj.runner import run_flight_test
from mpbft_mj.trace import CSV_HEADER, PLANAR_CHANNELS
from mpbft_mj.sinks import rerun_sink
from mpbft_mj.sinks.rerun_replay import read_recording

from conftest import scenario_with


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    out = tmp_path_factory.mktemp("flight")
    s = scenario_with(simulation={"duration_s": 8.0}, initial={"pitch_deg": 1.0})
    outcome = run_flight_test(s, out, plots=True)
    assert outcome.error is None
    return out, outcome


def _read_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float)


def test_recorded_series_equal_trace_csv_at_every_sample(flown):
    out, _ = flown
    header, trace = _read_csv(out / "trace.csv")
    rec = read_recording(out / "run.rrd")
    rheader, rdata = rec.csv_table()
    assert rheader == header == list(CSV_HEADER)
    # every recorded channel is in trace.csv (a planar flight: all but the 6-DOF ones), the first
    # eight in the order earlier versions wrote them
    assert header == ["t_s", *(c.csv for c in PLANAR_CHANNELS)] and len(header) == 1 + len(PLANAR_CHANNELS)
    assert header[:8] == ["t_s", "theta_deg", "theta_ref_deg", "q_deg_s", "u_rad", "moment_nm", "altitude_m", "vz_m_s"]
    assert {"theta_meas_deg", "delta_rad", "nozzle_rad", "wind_x_m_s", "thrust_n", "mass_kg"} <= set(header)
    assert rdata.shape == trace.shape
    # Rerun stores float64 scalars, so they are equal; time is stored as integer nanoseconds (2.094 s
    # is 2093999999 ns), and read back as the sample time k * dt it stands for: equal too.
    np.testing.assert_array_equal(rdata, trace)


def test_replay_metrics_reproduces_metrics_json(flown, capsys):
    out, _ = flown
    stored = json.loads((out / "metrics.json").read_text())
    from mpbft_mj.sinks.rerun_replay import replay_metrics

    metrics, verdict = replay_metrics(read_recording(out / "run.rrd"))
    dt = 0.001
    for key in METRIC_KEYS:
        new, old = getattr(metrics, key), stored[key]
        if old is None:
            assert new is None, key
        elif key.endswith("_s"):
            assert new == pytest.approx(old, abs=dt), key  # times to one sample
        else:
            assert new == pytest.approx(old, rel=1e-6), key
    assert verdict.overall == stored["passed"]["overall"]
    assert main(["replay", str(out / "run.rrd"), "--metrics"]) == 0
    text = capsys.readouterr().out
    assert "recomputed from recording" in text and "NO" not in text


def test_replay_csv_exports_the_trace_columns(flown, tmp_path):
    out, _ = flown
    assert main(["replay", str(out / "run.rrd"), "--csv", str(tmp_path / "x.csv")]) == 0
    h1, a = _read_csv(tmp_path / "x.csv")
    h2, b = _read_csv(out / "trace.csv")
    assert h1 == h2
    np.testing.assert_array_equal(a, b)
    # round-trip text, t_s included: the same file byte for byte (2.094, not 2.093999999)
    assert (tmp_path / "x.csv").read_bytes() == (out / "trace.csv").read_bytes()
    assert b"\n2.094," in (tmp_path / "x.csv").read_bytes()


def test_recorded_pose_is_the_simulated_orientation_and_nose_up_is_drawn_nose_up(flown):
    out, outcome = flown
    tr = outcome.trace
    rec = read_recording(out / "run.rrd")
    np.testing.assert_allclose(rec.quat_xyzw, rerun_sink.quat_wxyz_to_xyzw(tr.quat_wxyz), atol=0)
    np.testing.assert_allclose(rec.translation_m[:, 2], tr.altitude_m, atol=0)
    # scipy reads scalar-last quaternions: an independent reading of the recorded order.
    nose = Rotation.from_quat(rec.quat_xyzw).apply([0.0, 0.0, 1.0])
    theta = tr.theta_rad
    np.testing.assert_allclose(nose[:, 0], -np.sin(theta), atol=1e-12)
    np.testing.assert_allclose(nose[:, 2], np.cos(theta), atol=1e-12)
    k = int(np.argmax(theta))
    assert theta[k] > math.radians(4) and nose[k, 0] < 0  # pitched nose-up: nose tilts to -x


def test_recording_holds_geometry_blueprint_and_results(flown):
    out, _ = flown
    from rerun.chunk import RrdReader

    reader = RrdReader(out / "run.rrd")
    entities = {str(c.entity_path).lstrip("/") for c in reader.stream()}
    for e in ("world/rocket/geoms/body", "world/rocket/geoms/nose", "world/rocket/gimbal/nozzle",
              "world/rocket/geoms/leg0", "world/ground", "world/trajectory", "meta/metrics",
              "meta/scenario", "meta/cross_check", "meta/software", "meta/metrics_json"):
        assert e in entities, e
    assert len(reader.blueprints()) == 1  # the default blueprint is stored in the file


def test_geometry_comes_from_the_compiled_mjcf():
    from mpbft_mj.physics.model import build, vehicle_shapes
    from mpbft_mj.config import Scenario

    s = scenario_with(geometry={"leg_count": 3})
    shapes = {sh.name: sh for sh in vehicle_shapes(build(s))}
    assert {"body", "nose", "nozzle", "leg0", "leg2", "foot2"} <= set(shapes) and "leg3" not in shapes
    assert shapes["body"].size_m[0] == pytest.approx(math.sqrt(12.6 / math.pi))
    assert Scenario().vehicle.moment_arm_m == pytest.approx(-(shapes["nozzle"].pos_m[2] + shapes["nozzle"].size_m[1]))


def test_interrupted_run_leaves_a_readable_recording_and_an_incomplete_metrics_json(tmp_path):
    s = scenario_with(simulation={"duration_s": 10.0})

    def interrupt(k, t):
        if t >= 5.0:
            raise KeyboardInterrupt

    outcome = run_flight_test(s, tmp_path, plots=False, on_sample=interrupt)
    assert isinstance(outcome.error, KeyboardInterrupt)
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["complete"] is False and "KeyboardInterrupt" in metrics["stop_reason"]
    rec = read_recording(tmp_path / "run.rrd")
    assert rec.status["complete"] is False
    # interrupted after the step that reached t = 5 s: samples 0 .. 4.999 s were recorded
    assert len(rec.t_s) == metrics["samples_recorded"] == 5000
    assert rec.t_s[-1] == pytest.approx(4.999)


def test_diverged_run_leaves_a_readable_recording(tmp_path):
    s = scenario_with(controller={"kp": 2000.0}, simulation={"duration_s": 6.0})
    outcome = run_flight_test(s, tmp_path, plots=False)
    assert outcome.error is not None
    rec = read_recording(tmp_path / "run.rrd")
    assert not rec.status["complete"] and "left the" in rec.status["stop_reason"]
    _, trace = _read_csv(tmp_path / "trace.csv")
    np.testing.assert_array_equal(rec.csv_table()[1][:, 1:], trace[:, 1:])


def test_memory_recording_needs_no_file():
    from mpbft_mj.physics.model import build, vehicle_drawing
    from mpbft_mj.engine import fly

    s = scenario_with(simulation={"duration_s": 1.5})
    rec = rerun_sink.FlightRecording(None, vehicle_drawing(build(s)))
    rec.finish(fly(s), metrics_json=None, metrics_markdown=None, cross_check_png=None, software={})
    assert rec.memory is not None and len(rec.memory.drain_as_bytes()) > 10_000


def _bad(capsys, path):
    code = main(["replay", str(path), "--metrics"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    return err


def test_replay_bad_input_is_one_line_exit_2(flown, tmp_path, capsys):
    out, _ = flown
    assert "does not exist" in _bad(capsys, tmp_path / "missing.rrd")
    (tmp_path / "text.rrd").write_text("not a recording at all\n")
    assert "not a readable .rrd" in _bad(capsys, tmp_path / "text.rrd")
    data = (out / "run.rrd").read_bytes()
    (tmp_path / "cut.rrd").write_bytes(data[: len(data) // 2])
    assert "cut.rrd" in _bad(capsys, tmp_path / "cut.rrd")
    other = rr.RecordingStream("someone-else")
    other.save(str(tmp_path / "other.rrd"))
    other.log("points", rr.Points3D([[0, 0, 0]]))
    other.disconnect()
    assert "not an mpbft flight recording" in _bad(capsys, tmp_path / "other.rrd")
    assert "is not a file" in _bad(capsys, tmp_path)


def test_connect_address_is_validated_before_flying(tmp_path, capsys):
    code = main(["flight-test", "--connect", "nohostport", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and "HOST:PORT" in err and not (tmp_path / "o").exists()
    assert rerun_sink.normalise_address("127.0.0.1:9876") == "rerun+http://127.0.0.1:9876/proxy"


def test_read_recording_error_type():
    with pytest.raises(RecordingError):
        read_recording("/nonexistent/run.rrd")


def test_the_simulator_does_not_import_rerun():
    import subprocess
    import sys

    code = "import sys, mpbft_mj.engine, mpbft_mj.evaluation.pitch_step, mpbft_mj.runner; print('rerun' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_replay_reads_a_recording_without_importing_pandas(flown):
    """pyarrow's ``to_numpy`` imports pandas (0.3 s) inside a shim that dropped a Ctrl-C landing in
    that import: ``mpbft replay`` ran on to exit 0 (SIGINT at random instants: 9 of 30). The
    replay reads the columns from their buffers instead; the same series as ``to_numpy`` gives."""
    import subprocess
    import sys

    code = ("import sys; from mpbft_mj.sinks.rerun_replay import read_recording; "
            f"f = read_recording({str(flown[0] / 'run.rrd')!r}); print(len(f.t_s), 'pandas' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == [str(len(read_recording(flown[0] / "run.rrd").t_s)), "False"]


@pytest.mark.parametrize("values, arrow_type", [([1.5, -2.25, 3.0, 4.75, 5.0], "float64"),
                                                ([1.5, -2.25, 3.0, 4.75, 5.0], "float32"),
                                                ([7, -3, 2**40, 0, 9], "int64"), ([7, 3, 250, 0, 9], "uint8"),
                                                ([1.0, None, 3.0, 4.0, 5.0], "float64")])
def test_recorded_columns_read_from_their_buffers_equal_pyarrows_own_conversion(values, arrow_type):
    import pyarrow as pa

    from mpbft_mj.sinks.rerun_replay import _numbers

    arr = pa.array(values, type=getattr(pa, arrow_type)())
    for piece in (arr, arr.slice(1), arr.slice(2, 2)):  # an offset into the buffer, as a flattened list has
        ours, theirs = _numbers(piece), piece.to_numpy(zero_copy_only=False)
        assert ours.dtype == theirs.dtype and np.array_equal(ours, theirs, equal_nan=True)
        assert ours.flags.writeable  # a copy, not a read-only view of Arrow's memory
