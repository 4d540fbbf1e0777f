"""An interrupted Monte Carlo campaign keeps every sample that finished, also those in batches that
were still flying, stops its workers, and `--resume --out DIR` alone finishes it to the bytes of
the uninterrupted campaign (issue 25). Timing is measured by scripts/bench_ctrl_c.py, not here."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from mpbft_mj.campaigns import montecarlo as mc
from mpbft_mj.cli import main

ROOT = Path(__file__).resolve().parents[1]

#: landings from dispersed heights: the vehicles of one batch land (and their runs end) one by one
LANDINGS = """
name = "short-landings"
mode = "landing"
[initial]
altitude_m = 60.0
vertical_speed_m_s = -12.0
pitch_deg = 1.0
[command]
initial_deg = 0.0
step_deg = 0.0
step_time_s = 0.0
[engine]
throttle = "vertical-speed"
min_thrust_n = 8000.0
max_thrust_n = 48000.0
isp_s = 280.0
propellant_kg = 700.0
[touchdown]
settle_s = 0.5
[simulation]
duration_s = 40.0
[[dispersion]]
parameter = "initial.altitude_m"
distribution = "uniform"
low = 30.0
high = 120.0
"""

STEPS = """
[simulation]
duration_s = 2.0
[[dispersion]]
parameter = "controller.kp"
distribution = "uniform"
low = 10.0
high = 14.0
"""


def _campaign(tmp_path: Path, text: str, runs: int, batch_size: int) -> mc.Campaign:
    f = tmp_path / "mc.toml"
    f.write_text(text)
    return mc.load_campaign(f, runs=runs, seed=3, batch_size=batch_size)


def _interrupt_after(monkeypatch, rows: int) -> None:
    """Ctrl-C right after the ``rows``-th row of the campaign was kept (inside the engine's loop,
    while the rest of that batch flies on)."""
    real, seen = mc.run_batch, {"n": 0}

    def run_batch(*args, emit=None, **kwargs):
        def counting(row):
            emit(row)
            seen["n"] += 1
            if seen["n"] == rows:
                raise KeyboardInterrupt

        return real(*args, emit=counting, **kwargs)

    monkeypatch.setattr(mc, "run_batch", run_batch)


@pytest.mark.slow
@pytest.mark.parametrize("text,runs,batch,after", [(LANDINGS, 9, 6, 1), (LANDINGS, 9, 6, 4), (LANDINGS, 9, 4, 6),
                                                   (STEPS, 10, 10, 3), (STEPS, 10, 4, 5)],
                         ids=["landing-first", "landing-mid-batch", "landing-second-batch", "steps-mid", "steps-later"])
def test_an_interrupt_keeps_each_finished_sample_and_resume_gives_the_same_bytes(tmp_path, monkeypatch, text,
                                                                                   runs, batch, after):
    camp = _campaign(tmp_path, text, runs, batch)
    full = tmp_path / "full"
    full.mkdir()
    reference = mc.run_campaign(camp, full, progress=False).read_bytes()

    part = tmp_path / "part"
    part.mkdir()
    with monkeypatch.context() as m:
        _interrupt_after(m, after)
        with pytest.raises(KeyboardInterrupt):
            mc.run_campaign(camp, part, progress=False)
    whole, in_flight = mc.flights_kept(camp, part)
    assert whole + in_flight == after  # every row that was final, and nothing else
    partials = sorted((part / "parts").glob("batch-*.partial.parquet"))
    kept = sum(pq.read_table(p).num_rows for p in partials)
    assert kept == in_flight and (in_flight > 0) == bool(partials)
    if text is STEPS:  # a step campaign's envelope keeps them too
        assert len(list((part / "parts").glob("envelope-*.partial.npz"))) == len(partials)
    # the resumed campaign gives the uninterrupted bytes. A pitch-step batch flies only its samples
    # not kept (a vehicle that never touches the ground flies the same bits in any batch); a landing
    # batch flies all its samples again, side by side as before (contact couples a batch's vehicles
    # by rounding), which gives the same rows
    flown = []
    real = mc.run_batch
    monkeypatch.setattr(mc, "run_batch", lambda cj, idx, seeds, **kw: flown.extend(idx) or real(cj, idx, seeds, **kw))
    assert mc.run_campaign(camp, part, resume=True, progress=False).read_bytes() == reference
    assert len(flown) == (runs - after if text is STEPS else runs - whole)
    assert not list((part / "parts").glob("*.partial.*"))


def test_a_damaged_partial_part_is_set_aside_and_its_samples_flown_again(tmp_path, monkeypatch):
    camp = _campaign(tmp_path, STEPS, 6, 6)
    full = tmp_path / "full"
    full.mkdir()
    reference = mc.run_campaign(camp, full, progress=False).read_bytes()
    part = tmp_path / "part"
    part.mkdir()
    with monkeypatch.context() as m:
        _interrupt_after(m, 2)
        with pytest.raises(KeyboardInterrupt):
            mc.run_campaign(camp, part, progress=False)
    p = part / "parts" / "batch-00000.partial.parquet"
    p.write_bytes(p.read_bytes()[:30])
    assert mc.run_campaign(camp, part, resume=True, progress=False).read_bytes() == reference
    assert (part / "parts" / "batch-00000.partial.parquet.damaged").exists()


@pytest.mark.slow
def test_resume_needs_only_the_folder_and_refuses_a_contradicting_option(tmp_path, capsys, monkeypatch):
    """``--resume --out DIR`` alone continues; an option that contradicts the folder is refused
    with one line naming both values; one that agrees is accepted."""
    f = tmp_path / "mc.toml"
    f.write_text(STEPS)
    out = tmp_path / "mc"
    args = ["monte-carlo", "--config", str(f), "--runs", "8", "--seed", "5", "--batch-size", "3", "--workers", "1",
            "--json", "--out", str(out)]
    assert main(args[:-2] + ["--out", str(tmp_path / "ref")]) == 0
    reference = (tmp_path / "ref" / "results.parquet").read_bytes()
    capsys.readouterr()
    with monkeypatch.context() as m:
        _interrupt_after(m, 4)
        assert main(args) == 130
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "4 of 8 flights kept" in err and f"--resume --out {out}" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and summary["flights_done"] == 4
    assert f"mpbft monte-carlo --resume --out {out}" == summary["continue_with"]
    for bad, needle in ((["--runs", "9"], "--runs 9 contradicts"), (["--seed", "6"], "--seed 6 contradicts"),
                        (["--batch-size", "4"], "--batch-size 4 contradicts"),
                        (["--sil", "127.0.0.1:5999"], "--sil '127.0.0.1:5999' contradicts")):
        assert main(["monte-carlo", "--resume", "--out", str(out), *bad]) == 2
        line = capsys.readouterr().err.strip()
        assert needle in line and "there)" in line and len(line.splitlines()) == 1, line
    other = tmp_path / "other.toml"
    other.write_text(STEPS.replace("high = 14.0", "high = 15.0"))
    assert main(["monte-carlo", "--resume", "--out", str(out), "--config", str(other)]) == 2
    line = capsys.readouterr().err.strip()
    assert "contradicts the campaign" in line and "14.0 in the folder, 15.0 now" in line
    # the same options as before are not a contradiction; and the folder alone finishes it
    assert main(["monte-carlo", "--resume", "--out", str(out), "--workers", "2", "--seed", "5", "--config", str(f),
                 "--json"]) == 0
    assert (out / "results.parquet").read_bytes() == reference


@pytest.mark.slow
def test_ctrl_c_to_the_process_group_stops_two_workers_and_resume_finishes_the_same_table(tmp_path):
    """As a terminal sends it: SIGINT to the whole process group. Exit 130 with one line, no worker
    left, no traceback from a worker; resumed from the folder alone, the table is the uninterrupted
    one byte for byte."""
    f = tmp_path / "mc.toml"
    f.write_text(STEPS.replace("duration_s = 2.0", "duration_s = 4.0"))
    common = ["monte-carlo", "--config", str(f), "--runs", "60", "--seed", "1", "--batch-size", "10", "--json"]
    assert main([*common, "--workers", "1", "--out", str(tmp_path / "ref")]) == 0
    reference = (tmp_path / "ref" / "results.parquet").read_bytes()
    out = tmp_path / "mc"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.Popen([sys.executable, "-m", "mpbft_mj.cli", *common, "--workers", "2", "--out", str(out)],
                         cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)
    while not list((out / "parts").glob("batch-*.parquet")) and p.poll() is None:
        time.sleep(0.02)
    os.killpg(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=120)
    if p.returncode == 0:
        pytest.skip("the campaign finished before the interrupt arrived")
    assert p.returncode == 130 and "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1 and "--resume --out" in err
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and _processes_in_group(p.pid):
        time.sleep(0.1)
    assert not _processes_in_group(p.pid), "a worker was left running"
    summary = json.loads((out / "summary.json").read_text())
    whole, in_flight = mc.flights_kept(mc.campaign_from_json(json.loads((out / "campaign.json").read_text())), out)
    assert summary["flights_done"] == whole + in_flight >= 10
    assert main(["monte-carlo", "--resume", "--out", str(out), "--json"]) == 0
    assert (out / "results.parquet").read_bytes() == reference


def _processes_in_group(pgid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            out.append(int(stat.parent.name))
    return out


#: a script whose two local workers flood the main process with rows of 200 kB (each read in
#: several pieces) until they are stopped; it prints "flying" when the first row has come
FLOOD = '''
import sys
from mpbft_mj.campaigns import workers


def run(campaign_json, indices, seeds, progress=None, emit=None, stop=None):
    while not stop.is_set():
        emit({"batch": indices[0], "blob": b"x" * 200_000})


def on_row(batch, row, seen=[]):
    if not seen:
        seen.append(1)
        print("flying", flush=True)


if __name__ == "__main__":
    try:
        workers.fly_local(run, {}, [(b, [b], [b]) for b in range(8)], workers=2, addresses=None, on_row=on_row,
                          on_progress=None, on_done=lambda b: None)
    except KeyboardInterrupt:
        sys.exit(130)
'''


@pytest.mark.slow
def test_ctrl_c_at_any_instant_of_a_flood_of_rows_stops_the_workers_and_exits(tmp_path):
    """Ctrl-C to the process group at random instants while the workers send large rows: every time
    the process exits with 130 within seconds, prints nothing, and leaves no process behind. An
    interrupt that landed inside the reading of a message left the pipe mid-message: the stop then
    waited for ever (about 1 run in 10 here), or failed and left the workers to hold the process at
    its exit; and a task queue's feeder thread ending at exit made Python's resource tracker warn of
    a leaked semaphore now and then."""
    import random

    script = tmp_path / "flood.py"
    script.write_text(FLOOD)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(tmp_path)])}
    rng = random.Random(26)
    for attempt in range(8):
        p = subprocess.Popen([sys.executable, str(script)], cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, start_new_session=True)
        assert p.stdout.readline() == "flying\n", p.communicate()[1]
        time.sleep(rng.uniform(0.0, 0.4))
        os.killpg(p.pid, signal.SIGINT)
        try:
            _, err = p.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.communicate()
            pytest.fail(f"attempt {attempt}: still running 30 s after Ctrl-C")
        assert (p.returncode, err) == (130, ""), f"attempt {attempt}"
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and _processes_in_group(p.pid):
            time.sleep(0.1)
        assert not _processes_in_group(p.pid), f"attempt {attempt}: a process was left running"
