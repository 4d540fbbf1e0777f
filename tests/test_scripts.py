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
