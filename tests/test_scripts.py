"""The scripts a user copies and edits still run (they are examples of the API, so they break
silently otherwise)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("script, extra", [("flight_test.py", []), ("record_and_view.py", ["--no-view"])])
def test_script_flies_and_writes_its_results(tmp_path, script, extra):
    out = tmp_path / "o"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / script), "--out", str(out), *extra], cwd=tmp_path,
                          env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert json.loads((out / "metrics.json").read_text())["complete"] is True
    assert (out / "run.rrd").stat().st_size > 0


def test_the_notebook_api_example_runs(tmp_path):
    out = tmp_path / "nb"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / "notebook_api.py"), "--out", str(out)], cwd=tmp_path,
                          env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "touchdown at" in done.stdout and "pitch step: overshoot" in done.stdout
    for name in ("landing.png", "trace_table.csv", "pitch.png", "error_control.png"):
        assert (out / name).stat().st_size > 0


def test_trace_to_pandas_has_every_channel_in_si_units():
    import numpy as np

    import mpbft_mj as mp
    from mpbft_mj.trace import CHANNELS, PLANAR_CHANNELS

    tr = mp.fly(mp.load_scenario("pitch-step").with_values({"simulation.duration_s": 2.0}))
    df = tr.to_pandas()
    # the planar vehicle's channels (a 6-DOF trace has every channel: yaw, roll, position too)
    assert list(df.columns[:len(PLANAR_CHANNELS)]) == [c.name for c in PLANAR_CHANNELS] and df.index.name == "t_s"
    six = mp.fly(mp.load_scenario("pitch-step").with_values({"simulation.duration_s": 2.0, "simulation.dof": 6}))
    assert list(six.to_pandas().columns[:len(CHANNELS)]) == [c.name for c in CHANNELS]
    assert np.array_equal(df["theta_rad"].to_numpy(), tr.theta_rad) and np.array_equal(df.index.to_numpy(), tr.t_s)
    assert np.array_equal(df[["quat_w", "quat_x", "quat_y", "quat_z"]].to_numpy(), tr.quat_wxyz)
    fig = mp.evaluate(tr).plot()
    assert fig.axes and "Pitch response" in fig.axes[0].get_title()
