"""Results are never lost or half written: refused runs, existing folders, Ctrl-C at any moment, a
full disk, damaged campaign folders, viewers that are not there (issue 11, items 5, 7 and 8)."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from mpbft_mj.assets import scenario_path
from mpbft_mj.cli import main

ROOT = Path(__file__).resolve().parent.parent
MPBFT = [sys.executable, "-m", "mpbft_mj.cli"]


def one_line_error(capsys, code: int, expected: int = 2) -> str:
    err = capsys.readouterr().err
    assert code == expected and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    return err


# -- item 8: an output folder that holds results ---------------------------------------------------


def test_out_folder_with_results_is_refused_without_overwrite(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["flight-test", "--duration", "2", "--no-plots", "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    capsys.readouterr()
    err = one_line_error(capsys, main(["flight-test", "--duration", "3", "--no-plots", "--out", str(out)]))
    assert "--overwrite" in err and "already holds results" in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # untouched
    assert main(["flight-test", "--duration", "3", "--no-plots", "--out", str(out), "--overwrite"]) == 0
    assert json.loads((out / "metrics.json").read_text())["complete"] is True
    assert (out / "trace.csv").read_bytes() != before["trace.csv"]


def _names(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def test_overwrite_leaves_only_the_new_result_set_beside_the_users_own_files(tmp_path, monkeypatch):
    """--overwrite replaces the earlier result set whole: a figure the new run does not draw (another
    mode, --no-plots, a run that stopped) is removed, never left beside the new files as if it were
    theirs; a file of the user's is kept."""
    out = tmp_path / "o"
    assert main(["flight-test", "--duration", "2", "--out", str(out)]) == 0
    assert _names(out) == ["error_control.png", "metrics.json", "pitch.png", "run.rrd", "trace.csv"]
    (out / "notes.txt").write_text("the user's own")
    assert main(["flight-test", "--scenario", "landing", "--duration", "3", "--out", str(out), "--overwrite"]) == 0
    assert _names(out) == ["flight.png", "metrics.json", "notes.txt", "run.rrd", "trace.csv"]
    assert main(["flight-test", "--duration", "2", "--no-plots", "--out", str(out), "--overwrite"]) == 0
    assert _names(out) == ["metrics.json", "notes.txt", "run.rrd", "trace.csv"]
    assert main(["flight-test", "--duration", "2", "--out", str(out), "--overwrite"]) == 0

    from mpbft_mj.physics import batch

    def interrupted(self):
        raise KeyboardInterrupt

    monkeypatch.setattr(batch.Batch, "reset", interrupted)  # Ctrl-C before the first sample
    assert main(["flight-test", "--duration", "2", "--out", str(out), "--overwrite"]) == 130
    assert json.loads((out / "metrics.json").read_text())["complete"] is False
    assert _names(out) == ["metrics.json", "notes.txt", "run.rrd", "trace.csv"]  # no figure of the run before
    assert (out / "notes.txt").read_text() == "the user's own"


def test_a_refused_scenario_never_touches_earlier_results_even_with_overwrite(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["flight-test", "--duration", "2", "--no-plots", "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    bad = tmp_path / "bad.toml"  # a sensor period that is not a multiple of the control period
    bad.write_text("[sensor]\nenabled = true\nsample_period_s = 0.0015\n")
    capsys.readouterr()
    err = one_line_error(capsys, main(["flight-test", "--config", str(bad), "--out", str(out), "--overwrite"]))
    assert "sensor.sample_period_s" in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_empty_output_paths_are_refused(tmp_path, capsys):
    one_line_error(capsys, main(["flight-test", "--duration", "2", "--out", ""]))
    rec = tmp_path / "o"
    assert main(["flight-test", "--duration", "2", "--no-plots", "--out", str(rec)]) == 0
    capsys.readouterr()
    one_line_error(capsys, main(["replay", str(rec / "run.rrd"), "--csv", ""]))


def test_read_only_and_too_long_output_paths_are_one_line_errors(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK):  # root ignores permissions: use a path under a file instead
            target = tmp_path / "afile"
            target.write_text("x")
            ro_out = target / "sub"
        else:
            ro_out = ro / "sub"
        one_line_error(capsys, main(["flightgear-model", "--out", str(ro_out)]))
    finally:
        ro.chmod(0o700)
    one_line_error(capsys, main(["flight-test", "--duration", "2", "--out", str(tmp_path / ("n" * 300))]))


# -- item 7: robustness case folders, resume, scheduler -----------------------------------------


def test_cases_that_would_share_a_folder_are_refused(tmp_path, capsys):
    f = tmp_path / "rb.toml"
    f.write_text('[simulation]\nduration_s = 3.0\n[[case]]\nname = "Heavy Case"\n[[case]]\nname = "heavy-case"\n')
    err = one_line_error(capsys, main(["robustness", "--config", str(f), "--cases", "paper", "--out", str(tmp_path / "o")]))
    assert "share the folder" in err


def _small_campaign(tmp_path) -> Path:
    f = tmp_path / "mc.toml"
    f.write_text("[simulation]\nduration_s = 3.0\n[[dispersion]]\nparameter = \"controller.kp\"\n"
                 "distribution = \"uniform\"\nlow = 10.0\nhigh = 14.0\n")
    return f


def test_resume_of_a_damaged_campaign_folder(tmp_path, capsys):
    f, out = _small_campaign(tmp_path), tmp_path / "mc"
    args = ["monte-carlo", "--config", str(f), "--runs", "6", "--batch-size", "2", "--workers", "1", "--json"]
    assert main([*args, "--out", str(out)]) == 0
    reference = pq.read_table(out / "results.parquet")
    capsys.readouterr()
    # a truncated part and a stray file: the part is flown again, the stray file left alone
    part = out / "parts" / "batch-00001.parquet"
    part.write_bytes(part.read_bytes()[:40])
    (out / "parts" / "batch-xyz.parquet").write_text("not ours")
    assert main([*args, "--out", str(out), "--resume"]) == 0
    assert pq.read_table(out / "results.parquet").equals(reference)
    assert (out / "parts" / "batch-00001.parquet.damaged").exists()
    capsys.readouterr()
    # a refused resume says what differs
    err = one_line_error(capsys, main([*args[:4], "7", *args[5:], "--out", str(out), "--resume"]))
    assert "--runs 7 contradicts the campaign in" in err and "(--runs 6 there)" in err
    # a corrupt campaign.json
    (out / "campaign.json").write_text("{not json")
    err = one_line_error(capsys, main([*args, "--out", str(out), "--resume"]))
    assert "damaged" in err and "--overwrite" in err


def test_a_damaged_or_missing_envelope_is_flown_again_and_overwrite_clears_stale_ones(tmp_path, capsys):
    """The envelope plot must hold every batch: a part whose envelope file was truncated (a kill
    while it was written) or lost is flown again on resume; --overwrite removes the old envelopes,
    so that a smaller campaign never draws a larger one's bands."""
    f, out = _small_campaign(tmp_path), tmp_path / "mc"
    args = ["monte-carlo", "--config", str(f), "--runs", "6", "--batch-size", "2", "--workers", "1", "--json"]
    assert main([*args, "--out", str(out)]) == 0
    reference = pq.read_table(out / "results.parquet")
    envelopes = {p.name: p.read_bytes() for p in (out / "parts").glob("envelope-*.npz")}
    assert sorted(envelopes) == [f"envelope-0000{b}.npz" for b in range(3)]
    (out / "parts" / "envelope-00001.npz").write_bytes(envelopes["envelope-00001.npz"][:300])
    (out / "parts" / "envelope-00002.npz").unlink()
    capsys.readouterr()
    assert main([*args, "--out", str(out), "--resume"]) == 0
    assert pq.read_table(out / "results.parquet").equals(reference)
    assert {p.name: p.read_bytes() for p in (out / "parts").glob("envelope-*.npz")} == envelopes
    assert (out / "parts" / "envelope-00001.npz.damaged").exists()
    assert (out / "parts" / "batch-00001.parquet.damaged").exists()
    assert (out / "parts" / "batch-00002.parquet.damaged").exists()
    assert main([*args[:4], "2", *args[5:], "--out", str(out), "--overwrite"]) == 0
    assert sorted(p.name for p in (out / "parts").iterdir()) == ["batch-00000.parquet", "envelope-00000.npz"]


def test_an_interrupt_caught_after_it_left_an_exec_still_exits_130(tmp_path):
    """CPython remembers a KeyboardInterrupt that left code run by exec of a string (dataclasses
    made during a lazy import) and, unless reset, kills the process with SIGINT at exit (-2) after
    main() returned 130 and wrote its results. Run as ``python -m`` (as ``python -m mpbft_mj.cli``
    is): ``-c`` and scripts leave through another exit path that does not look at that record."""
    (tmp_path / "probe.py").write_text("import sys\nfrom mpbft_mj import cli\nfrom mpbft_mj.commands import tools\n"
                                       "def interrupted(args):\n    exec('raise KeyboardInterrupt')\n"
                                       "tools.cmd_paper = interrupted\nsys.exit(cli.main(['paper']))\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(tmp_path)])}
    done = subprocess.run([sys.executable, "-m", "probe"], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 130 and done.stderr.strip() == "mpbft: interrupted", (done.returncode, done.stderr)


def test_a_refused_scheduler_leaves_nothing_behind(tmp_path, capsys, monkeypatch):
    from mpbft_mj.campaigns import montecarlo

    monkeypatch.setattr(montecarlo, "SCHEDULER_TIMEOUT_S", 2.0)  # nothing listens: the retries end sooner
    f, out = _small_campaign(tmp_path), tmp_path / "mc"
    port = _free_port()
    err = one_line_error(capsys, main(["monte-carlo", "--config", str(f), "--runs", "2", "--out", str(out),
                                       "--scheduler", f"tcp://127.0.0.1:{port}"]))
    assert "cannot connect" in err
    assert not (out / "campaign.json").exists()
    assert main(["monte-carlo", "--config", str(f), "--runs", "2", "--workers", "1", "--json", "--out", str(out)]) == 0


def test_truncnormal_with_zero_std_is_refused_before_anything_is_written(tmp_path, capsys):
    f = tmp_path / "mc.toml"
    f.write_text("[[dispersion]]\nparameter = \"controller.kp\"\ndistribution = \"truncnormal\"\nmean = 12.0\n"
                 "std = 0.0\nlow = 10.0\nhigh = 14.0\n")
    out = tmp_path / "mc"
    err = one_line_error(capsys, main(["monte-carlo", "--config", str(f), "--runs", "2", "--out", str(out)]))
    assert "std > 0" in err and not out.exists()


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# -- item 5: a sample re-flown alone equals its row --------------------------------------------


@pytest.mark.parametrize("kind", ["pitch-step", "devices-and-wind", "landing"])
def test_rerun_sample_equals_its_campaign_row_exactly(tmp_path, capsys, kind):
    if kind == "landing":
        # the dispersed landing campaign from a fifth of its height (the same laws, a fifth of the time)
        text = scenario_path("landing-monte-carlo").read_text()
        for a, b in (("altitude_m = 1500.0", "altitude_m = 300.0"), ("low = 1000.0", "low = 200.0"),
                     ("high = 2000.0", "high = 400.0"), ("mean = -60.0", "mean = -30.0")):
            assert a in text, a
            text = text.replace(a, b)
    else:
        text = (("[sensor]\nenabled = true\nnoise_deg = 0.05\n[actuator]\nenabled = true\nlag_time_constant_s = 0.02\n"
                 "[wind]\nenabled = true\nturbulence = \"light\"\n") if kind == "devices-and-wind" else "")
        text += ("[simulation]\nduration_s = 4.0\n[[dispersion]]\nparameter = \"vehicle.inertia_yy_kg_m2\"\n"
                 "distribution = \"normal\"\nmean = 4250.0\nstd = 200.0\n")
    f = tmp_path / "mc.toml"
    f.write_text(text)
    out = tmp_path / "mc"
    args = ["monte-carlo", "--config", str(f), "--runs", "3", "--seed", "11", "--workers", "1", "--json"]
    assert main([*args, "--out", str(out)]) == 0
    rows = {r["sample"]: r for r in pq.read_table(out / "results.parquet").to_pylist()}
    capsys.readouterr()
    assert main([*args, "--out", str(out), "--rerun-sample", "1"]) == 0
    stdout = capsys.readouterr().out
    assert "equals its row" in stdout
    row = json.loads((out / "sample-1" / "row.json").read_text())
    assert row == {k: v for k, v in rows[1].items() if k in row} and set(row) <= set(rows[1])
    metrics = json.loads((out / "sample-1" / "metrics.json").read_text())
    if kind == "landing":  # flown by the same engine as in the campaign: the very same touchdown
        assert metrics["touchdown"]["vertical_speed_m_s"] == rows[1]["td_vertical_speed_m_s"]
        assert metrics["touchdown"]["tilt_deg"] == rows[1]["td_tilt_deg"]
    elif kind == "devices-and-wind":
        assert metrics["itae_deg_s2"] == rows[1]["itae_deg_s2"]
    else:  # the campaign flies ideal pitch steps side by side; alone, the one-vehicle engine: 1e-12
        assert metrics["itae_deg_s2"] == pytest.approx(rows[1]["itae_deg_s2"], rel=1e-12)


# -- item 7: Ctrl-C at any moment ----------------------------------------------------------------


def _interrupt(args: list[str], after_s: float, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.Popen([*MPBFT, *args], cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(after_s)
    p.send_signal(signal.SIGINT)
    try:
        out, err = p.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        p.kill()
        out, err = p.communicate()
        pytest.fail(f"{args[0]} hung after Ctrl-C: {err[-500:]}")
    return subprocess.CompletedProcess(args, p.returncode, out, err)


def _started(out: Path, timeout_s: float = 60.0) -> None:
    """Wait until the command has created its output folder (imports done, flying)."""
    t0 = time.time()
    while not out.exists() and time.time() - t0 < timeout_s:
        time.sleep(0.05)


@pytest.mark.slow
@pytest.mark.parametrize("delay_s", [0.3, 1.2, 2.5])
def test_ctrl_c_during_a_flight_test_leaves_a_consistent_set(tmp_path, delay_s):
    out = tmp_path / "o"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.Popen([*MPBFT, "flight-test", "--duration", "60", "--out", str(out)], cwd=tmp_path, env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _started(out)
    time.sleep(delay_s)
    p.send_signal(signal.SIGINT)
    _out, err = p.communicate(timeout=120)
    assert "Traceback" not in err
    assert (out / "metrics.json").exists(), (p.returncode, err, list(out.iterdir()))
    metrics = json.loads((out / "metrics.json").read_text())
    if p.returncode == 130:
        rows = (out / "trace.csv").read_text().count("\n") - 1
        if not metrics["complete"]:
            assert "KeyboardInterrupt" in metrics["stop_reason"] and rows == metrics["samples_recorded"] <= 60001
            # the whole trace only when the flight had ended and the scoring was interrupted
            assert rows < 60001 or "while scoring" in metrics["stop_reason"]
            assert f"mpbft: interrupted; partial results in {out}" in err, err
        else:  # Ctrl-C came while the whole set was being written: it was finished first, and said so
            assert rows == 60001
            assert f"mpbft: interrupted; the results were complete and are in {out}/" in err, err
        if rows == 0:  # before the flight began (a busy machine still importing): nothing else to hold
            assert "before the flight started" in metrics["stop_reason"]
            return
        from mpbft_mj.sinks.rerun_replay import read_recording

        rec = read_recording(out / "run.rrd")  # readable, and says the same as metrics.json
        assert bool(rec.status.get("complete")) == metrics["complete"] and len(rec.t_s) == rows
    else:  # finished first (exit 0), or Ctrl-C came as the interpreter was shutting down after main()
        # returned (Python has restored SIGINT's default there: killed by it, the whole set written)
        assert p.returncode in (0, -signal.SIGINT) and metrics["complete"], (p.returncode, err)


_CTRL_C_IN_AN_AT_FORK_HANDLER = r"""
import os, signal, sys
import multiprocessing
from mpbft_mj import background, compiled

# A Ctrl-C that arrives while Python runs its at-fork handlers: the first handler sends it, the
# second runs bytecode, where Python handles it (as logging's lock release did in a flight test)
os.register_at_fork(after_in_parent=lambda: os.kill(os.getpid(), signal.SIGINT))
os.register_at_fork(after_in_parent=lambda: sum(range(1000)))
got = []
for name, fork in (("process", lambda: background.start_held(
                        multiprocessing.get_context("fork").Process(target=os._exit, args=(0,), daemon=True))),
                   ("compile job", lambda: compiled._fork_job(lambda: None)),
                   ("beside the flight", lambda: background._forked(os._exit, 0))):
    try:
        fork()
    except KeyboardInterrupt:
        got.append(name)
print(",".join(got))
"""


def test_a_ctrl_c_during_a_fork_is_raised_after_it_and_never_printed_as_ignored(tmp_path):
    # Seen in make test: a Ctrl-C inside Python's at-fork handlers was printed as "Exception
    # ignored" with a traceback, and lost. Every fork the package makes holds it over the fork.
    p = subprocess.run([sys.executable, "-c", _CTRL_C_IN_AN_AT_FORK_HANDLER], cwd=tmp_path, capture_output=True,
                       text=True, timeout=120, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "process,compile job,beside the flight", p.stdout
    assert "Traceback" not in p.stderr and "ignored" not in p.stderr, p.stderr


_CTRL_C_INSIDE_A_NUMBA_COMPILE = """
import os, signal, sys
import mpbft_mj.compiled  # numba, with the package's hold of Ctrl-C over its compiles
import numba
from numba.core.registry import cpu_target

engine = cpu_target.target_context.codegen()._engine._ee  # llvmlite's, whose object cache calls back into Python
notify = engine._object_cache_notify

def interrupted(module, buf):  # Ctrl-C arrives inside llvmlite's ctypes callback
    os.kill(os.getpid(), signal.SIGINT)
    return notify(module, buf)

engine._object_cache_notify = interrupted
try:
    numba.njit(lambda x: x + 1)(1)
except KeyboardInterrupt:
    print("raised")
    sys.exit(130)
print("lost")
"""


def test_a_ctrl_c_inside_a_numba_compile_is_raised_after_it_and_never_printed_as_ignored(tmp_path):
    # Seen in make test (a flight test interrupted 0.3 s into its first compile): numba runs part
    # of a compile inside llvmlite's ctypes callbacks, where a KeyboardInterrupt is printed as
    # "Exception ignored" and lost, and the flight went on. Numba's compiler lock holds it now.
    p = subprocess.run([sys.executable, "-c", _CTRL_C_INSIDE_A_NUMBA_COMPILE], cwd=tmp_path, capture_output=True,
                       text=True, timeout=120, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert (p.returncode, p.stdout.strip()) == (130, "raised"), (p.stdout, p.stderr)
    assert "Traceback" not in p.stderr and "ignored" not in p.stderr, p.stderr


def test_a_ctrl_c_held_over_a_fork_inside_a_result_sets_writing_waits_for_the_whole_set():
    # the flight test writes its set with Ctrl-C held, and forks trace.csv's writer inside that
    # block (its fork held too): the inner hold hands the interrupt on to the outer one, so the set
    # is written whole and only then interrupted
    from mpbft_mj.interrupts import deferred_interrupt

    written = []
    with pytest.raises(KeyboardInterrupt):
        with deferred_interrupt():
            with deferred_interrupt():  # the fork's
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.05)
            written.append("the rest of the set")
    assert written == ["the rest of the set"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_ctrl_c_during_a_heavy_import_is_raised_once_the_module_is_whole(tmp_path, monkeypatch):
    """Cut short inside a C extension's initialisation, an import raises ``ImportError:
    initialization failed`` that no Ctrl-C handler catches: a robustness set stopped in python-control's
    import (found by SIGINT at random instants: 6 of 16) said only "interrupted" and left no
    robustness.json. import_whole holds the Ctrl-C over the import and raises it after; the
    linear reference's lazy names are imported through it."""
    import importlib

    from mpbft_mj import interrupts, linear

    (tmp_path / "slow_heavy_module.py").write_text(
        "import os, signal, time\nos.kill(os.getpid(), signal.SIGINT)\ntime.sleep(0.05)\nWHOLE = True\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "slow_heavy_module", raising=False)
    with pytest.raises(KeyboardInterrupt):
        interrupts.import_whole("slow_heavy_module")
    assert sys.modules["slow_heavy_module"].WHOLE is True  # imported to its end, then raised
    assert interrupts.import_whole("slow_heavy_module") is sys.modules["slow_heavy_module"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler

    imported = []
    monkeypatch.setattr(interrupts, "import_whole", lambda name: imported.append(name) or importlib.import_module(name))
    assert linear.margins is not None  # a name of linear.model (names, unlike submodules, are never cached)
    assert imported == ["mpbft_mj.linear.model"]


def test_a_lock_that_holds_ctrl_c_delivers_it_once_released_and_is_never_left_held():
    import threading

    from mpbft_mj.interrupts import HeldWhileLocked

    lock = threading.RLock()
    held = HeldWhileLocked(lock.acquire, lock.release)
    held.acquire()
    held.acquire()  # nested: delivered when the outer one is released
    os.kill(os.getpid(), signal.SIGINT)
    time.sleep(0.05)  # (a signal is handled between bytecodes: not raised inside)
    held.release()
    with pytest.raises(KeyboardInterrupt):
        held.release()
    taken = []
    t = threading.Thread(target=lambda: taken.append(lock.acquire(timeout=5)) or lock.release())
    t.start()
    t.join()
    assert taken == [True]  # released before the interrupt was raised
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # ignored before: ignored after
    try:
        held.acquire()
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)
        held.release()
        assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, previous)


_CTRL_C_DURING_THE_FIRST_BUILD = """
import os, signal, sys, threading, time, uuid
from pathlib import Path
from mpbft_mj import compiled

compiled.CACHE_DIR = Path.cwd()  # its lock file lands here, not in the user's cache
pids = []
fork = compiled._fork_job
compiled._fork_job = lambda *job: pids.append(fork(*job)) or pids[-1]
threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT)).start()
t0 = time.monotonic()
try:
    compiled._build_once(f"test-{uuid.uuid4().hex}", (lambda: time.sleep(60), lambda: time.sleep(60)))
except KeyboardInterrupt:
    alive = []
    for pid in pids:
        try:
            os.kill(pid, 0)
            alive.append(pid)
        except ProcessLookupError:
            pass
    print(f"{len(pids)} {len(alive)} {time.monotonic() - t0:.2f}")
    sys.exit(130)
print("finished")
"""


def test_a_ctrl_c_during_the_first_compile_stops_at_once_and_leaves_no_compiler_running(tmp_path):
    # The first flight's laws compile in forked children while this process waits: Ctrl-C stops
    # the wait at once (not after the compile, up to 20 s) and the children are killed with it.
    p = subprocess.run([sys.executable, "-c", _CTRL_C_DURING_THE_FIRST_BUILD], cwd=tmp_path, capture_output=True,
                       text=True, timeout=120, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert p.returncode == 130, (p.stdout, p.stderr)
    forked, alive, seconds = p.stdout.split()
    assert (int(forked), int(alive)) == (2, 0), p.stdout
    assert float(seconds) < 30.0, p.stdout  # 0.5 s until the interrupt, not the 60 s the jobs would take
    assert "Traceback" not in p.stderr, p.stderr


def test_a_ctrl_c_that_lands_as_a_hold_begins_or_ends_is_not_lost(monkeypatch):
    # Found by Ctrl-C to a 2-worker campaign beside busy loops: it ran on to its end with exit 0 (2 in
    # 14 runs). The interrupt's handler ran inside the end of a hold, after the hold had read that no
    # interrupt came and before it put the handler back: noted, never delivered. Here each change of
    # handler is where the interrupt's Python handler runs (as a signal that arrives just then)
    from mpbft_mj import interrupts

    real = signal.signal
    before = real(signal.SIGINT, signal.default_int_handler)  # Python's own, whatever the test runner set

    def arriving_before(sig, handler):  # its handler runs just before the hold's handler is replaced
        current = signal.getsignal(sig)
        if isinstance(getattr(current, "__self__", None), interrupts._Held):
            current(sig, None)
        return real(sig, handler)

    def arriving_after(sig, handler):  # its handler runs just after the hold's handler went in
        previous = real(sig, handler)
        if isinstance(getattr(handler, "__self__", None), interrupts._Held):
            handler(sig, None)
        return previous

    try:
        for arriving in (arriving_before, arriving_after):
            monkeypatch.setattr(signal, "signal", arriving)
            try:
                with pytest.raises(KeyboardInterrupt):
                    with interrupts.deferred_interrupt():
                        pass
            finally:
                monkeypatch.setattr(signal, "signal", real)
            assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        real(signal.SIGINT, before)


#: what both scripts below run as `mpbft`'s command: their drop(), inside the command, then 5 s
#: of running on unless interrupted
_RUNS_ON_UNLESS_INTERRUPTED = """
def command(argv):
    drop()
    t0 = time.monotonic()
    while time.monotonic() - t0 < 5.0:
        time.sleep(0.01)
    print("ran on")
    return 0

cli._main = command
sys.exit(cli.main([]))
"""

_CTRL_C_INSIDE_A_FINALIZER = """
import gc, sys, time, weakref
from mpbft_mj import cli

class Collected:
    def __del__(self):
        raise KeyboardInterrupt  # as a Ctrl-C that lands while a library's object is collected

class Watched:
    pass

def drop():
    Collected()  # collected at once: Python drops what its __del__ raised
    watched = Watched()
    weakref.finalize(watched, lambda: (_ for _ in ()).throw(KeyboardInterrupt))
    del watched  # and what a weakref callback raised
""" + _RUNS_ON_UNLESS_INTERRUPTED


def _interrupted_script(script: str, tmp_path, *args: str) -> tuple[int, str, str]:
    p = subprocess.run([sys.executable, "-c", script, *args], cwd=tmp_path, capture_output=True, text=True,
                       timeout=60, env={**os.environ, "PYTHONPATH": str(ROOT)})
    return p.returncode, p.stdout, p.stderr


def test_a_ctrl_c_that_python_would_drop_inside_a_finalizer_still_stops_the_command(tmp_path):
    # Found by Ctrl-C to a robustness set while it wrote its cases: the interrupt landed in Rerun's
    # RecordingStream.__del__ (then in a WeakSet callback), was printed as "Exception ignored" and
    # lost, and the set ran on to its end with exit 0 (3 to 4 times in 8 beside two busy loops)
    assert _interrupted_script(_CTRL_C_INSIDE_A_FINALIZER, tmp_path) == (130, "", "mpbft: interrupted\n")


_CTRL_C_INSIDE_THE_HOOK = """
import sys, threading, time
from mpbft_mj import cli

WHERE, start, cut = sys.argv[1], threading.Timer.start, []

def start_cut_short(timer):  # a Ctrl-C that lands while the hook starts its resend timer, once:
    if WHERE == "before" and not cut:
        cut.append(1)
        raise KeyboardInterrupt  # before the timer's thread is made
    start(timer)
    if WHERE == "after" and not cut:
        cut.append(1)
        raise KeyboardInterrupt  # or once it is made, as start() waits for it to run

threading.Timer.start = start_cut_short

class Collected:
    def __del__(self):
        raise KeyboardInterrupt

def drop():
    Collected()
""" + _RUNS_ON_UNLESS_INTERRUPTED


@pytest.mark.parametrize("where", ["before", "after"])
def test_a_ctrl_c_that_lands_while_a_dropped_one_is_arranged_again_is_neither_lost_nor_printed(tmp_path, where):
    # Found beside two busy loops (make test, once): the resend of a dropped Ctrl-C fired before a
    # second drop's hook ran, and its KeyboardInterrupt landed inside the hook as it started the next
    # timer. Raised out of the hook it was printed ("Exception ignored in sys.unraisablehook") and
    # dropped, and when it landed before the timer's thread was made the command ran on. Both
    # moments, forced: one interrupt, exit 130, the one line
    assert _interrupted_script(_CTRL_C_INSIDE_THE_HOOK, tmp_path, where) == (130, "", "mpbft: interrupted\n")


@pytest.mark.slow
def test_ctrl_c_stops_a_whole_robustness_set(tmp_path):
    out = tmp_path / "o"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.Popen([*MPBFT, "robustness", "--cases", "paper", "--out", str(out)], cwd=tmp_path, env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _started(out)
    while not (out / "nominal" / "metrics.json").exists() and p.poll() is None:
        time.sleep(0.02)
    p.send_signal(signal.SIGINT)
    _out, err = p.communicate(timeout=120)
    if p.returncode == 0:
        pytest.skip("the set finished before the interrupt arrived")
    assert p.returncode == 130 and "Traceback" not in err
    data = json.loads((out / "robustness.json").read_text())
    if data["complete"]:  # Ctrl-C came while the whole set was being written: it was finished first
        assert len(data["cases"]) == 4
    else:
        assert len(data["cases"]) < 4 and len(data["cases_planned"]) == 4


@pytest.mark.slow
def test_ctrl_c_during_a_campaign_keeps_the_finished_batches_and_resumes(tmp_path):
    f, out = _small_campaign(tmp_path), tmp_path / "mc"
    args = ["monte-carlo", "--config", str(f), "--runs", "40", "--batch-size", "4", "--workers", "1", "--json"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.Popen([*MPBFT, *args, "--out", str(out)], cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    while not list((out / "parts").glob("batch-*.parquet")) and p.poll() is None:
        time.sleep(0.02)
    p.send_signal(signal.SIGINT)
    _out, err = p.communicate(timeout=120)
    if p.returncode == 0:
        pytest.skip("the campaign finished before the interrupt arrived")
    assert p.returncode == 130 and "Traceback" not in err and "--resume" in err
    summary = json.loads((out / "summary.json").read_text())
    if summary["complete"]:  # interrupted as the last file was written: the campaign is whole
        return
    assert not (out / "results.parquet").exists()
    assert main([*args, "--out", str(out), "--resume"]) == 0
    assert json.loads((out / "summary.json").read_text())["complete"] is True


# -- viewers that are not there, a full disk -------------------------------------------------------


def test_connect_to_no_viewer_does_not_hang(tmp_path, capfd):
    # Nothing listens there: one warning line, the flight and its files as without --connect (Rerun's
    # stream would retry through the flight, then fail to flush for about 10 s, with its own error
    # lines); --strict makes it the error, before any folder exists
    t0 = time.perf_counter()
    code = main(["flight-test", "--duration", "2", "--no-plots", "--connect", "127.0.0.1:1", "--out", str(tmp_path / "o")])
    assert code == 0 and time.perf_counter() - t0 < 60
    assert json.loads((tmp_path / "o" / "metrics.json").read_text())["complete"]
    assert (tmp_path / "o" / "run.rrd").stat().st_size > 0
    lines = capfd.readouterr().err.splitlines()  # the file descriptor: Rerun's own lines would come from Rust
    assert len(lines) == 1 and lines[0].startswith("mpbft: warning: --connect 127.0.0.1:1: no Rerun viewer answers"), lines
    code = main(["flight-test", "--duration", "2", "--no-plots", "--strict", "--connect", "127.0.0.1:1", "--out", str(tmp_path / "s")])
    assert code == 2 and not (tmp_path / "s").exists()
    assert one_line_error(capfd, code).startswith("mpbft: error: --connect 127.0.0.1:1: no Rerun viewer answers")


def test_connect_streams_to_a_running_rerun_server_with_no_warning(tmp_path, capfd):
    # A real Rerun gRPC server (`rerun --serve-grpc`, headless) takes the live stream: no warning,
    # and no wait for a viewer that is not there
    rerun = shutil.which("rerun", path=os.path.dirname(sys.executable)) or shutil.which("rerun")
    if rerun is None:
        pytest.skip("no rerun executable beside this Python")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = subprocess.Popen([rerun, "--serve-grpc", "--port", str(port)], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, env={**os.environ, "RERUN_TELEMETRY": "0"})
    try:
        t0 = time.monotonic()
        while time.monotonic() - t0 < 60:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1.0).close()
                break
            except OSError:
                time.sleep(0.2)
        else:
            pytest.fail("rerun --serve-grpc did not listen within 60 s")
        code = main(["flight-test", "--duration", "2", "--no-plots", "--connect", f"127.0.0.1:{port}", "--out", str(tmp_path / "o")])
        err = capfd.readouterr().err
        assert code == 0 and "warning" not in err and "ERROR" not in err, err
        assert json.loads((tmp_path / "o" / "metrics.json").read_text())["complete"]
    finally:
        server.terminate()
        server.wait(timeout=30)


def test_spawn_without_a_display_is_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    if sys.platform.startswith("linux"):
        err = one_line_error(capsys, main(["flight-test", "--duration", "2", "--spawn", "--out", str(tmp_path / "o")]))
        assert "rerun run.rrd" in err


@pytest.fixture
def full_disk(tmp_path):
    """A 200 kB tmpfs (needs root, as CI and this machine have); skipped where it cannot be mounted."""
    mnt = tmp_path / "small"
    mnt.mkdir()
    if shutil.which("mount") is None or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=200k", "tmpfs", str(mnt)],
                                                       capture_output=True).returncode != 0:
        pytest.skip("cannot mount a small tmpfs here (needs root)")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


@pytest.mark.parametrize("command", [
    ["flight-test", "--duration", "20"],
    ["robustness", "--cases", "paper"],
    ["monte-carlo", "--runs", "4", "--workers", "1"],
])
def test_a_full_disk_is_one_line_and_never_hangs(full_disk, capsys, command):
    t0 = time.perf_counter()
    code = main([*command, "--out", str(full_disk / "o")])
    err = capsys.readouterr().err
    assert time.perf_counter() - t0 < 120
    assert "Traceback" not in err
    if code == 2:
        assert len(err.strip().splitlines()) == 1 and "no space left" in err
    else:  # everything fitted (small results): then they are whole
        assert code == 0
    # no half-written file is left behind: every file is whole or absent
    for p in (full_disk / "o").rglob("*"):
        assert not p.name.endswith(".tmp"), p


def test_an_interrupt_while_the_run_is_set_up_still_writes_the_set(tmp_path, monkeypatch):
    # Ctrl-C before the first sample (the fuzz of signal timings found it: no trace was attached)
    from mpbft_mj.config import Scenario
    from mpbft_mj.physics import batch
    from mpbft_mj.runner import run_flight_test

    def interrupted(self):
        raise KeyboardInterrupt

    monkeypatch.setattr(batch.Batch, "reset", interrupted)
    outcome = run_flight_test(Scenario().with_values({"simulation.duration_s": 2.0}), tmp_path)
    assert isinstance(outcome.error, KeyboardInterrupt)
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["complete"] is False and "before the flight started" in metrics["stop_reason"]
    assert (tmp_path / "trace.csv").read_text().count("\n") == 1 and (tmp_path / "run.rrd").stat().st_size > 0
    from mpbft_mj.errors import RecordingError
    from mpbft_mj.sinks.rerun_replay import read_recording

    with pytest.raises(RecordingError, match="holds no samples: the run stopped before its first one "
                                              r"\(KeyboardInterrupt: before the flight started\)"):
        read_recording(tmp_path / "run.rrd")  # one true line, not "not an mpbft flight recording"
    import mujoco

    assert mujoco.get_mjcb_control() is None and mujoco.get_mjcb_passive() is None


def _ctrl_c_while(monkeypatch, owner, name, when=lambda *args: True):
    """``owner.name`` sends this process a Ctrl-C each time it is called (where ``when(*args)``),
    then does its work."""
    real = getattr(owner, name)

    def interrupted(*args, **kwargs):
        if when(*args):
            os.kill(os.getpid(), signal.SIGINT)
        return real(*args, **kwargs)

    monkeypatch.setattr(owner, name, interrupted)


@pytest.mark.parametrize("moment", ["metrics.json written", "figures' process closed"])
def test_a_ctrl_c_that_came_as_the_set_was_finished_names_the_whole_set(tmp_path, capsys, monkeypatch, moment):
    """A Ctrl-C while the result set is written is held off until the set is whole (found by sending
    SIGINT at random instants: 15 of 25 late ones): the command then exits 130 and says the set is
    complete and where, not a bare "interrupted" that reads as if it were lost. The same after the
    set, as the figures' process is waited for."""
    from mpbft_mj import runner

    if moment == "metrics.json written":  # inside the held write: delivered when the set is whole
        _ctrl_c_while(monkeypatch, runner, "write_json", lambda doc, path: path.name == "metrics.json")
    else:  # after it, not held: the wait for the figures' process to exit
        _ctrl_c_while(monkeypatch, runner.Plotter, "close")
    out = tmp_path / "o"
    assert main(["flight-test", "--duration", "2", "--out", str(out)]) == 130
    captured = capsys.readouterr()
    assert captured.err.strip() == f"mpbft: interrupted; the results were complete and are in {out}/"
    assert "results in" not in captured.out  # no report: the command stopped where it was asked to
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["complete"] is True
    assert sorted(p.name for p in out.iterdir()) == ["error_control.png", "metrics.json", "pitch.png", "run.rrd",
                                                     "trace.csv"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # put back


def test_a_ctrl_c_as_a_partial_set_is_written_names_it_and_json_still_prints_it(tmp_path, capsys, monkeypatch):
    """A first Ctrl-C stops the flight; a second one while its partial set is written is held off
    until that set is whole; the command says where the partial set is, and ``--json`` prints it."""
    from mpbft_mj import engine, runner

    real_run, real_write_json = engine.Flight.run, runner.write_json

    def run_then_interrupted(self):  # the engine's own way to stop on a Ctrl-C: the trace so far attached
        trace = real_run(self)
        trace.complete, trace.stop_reason = False, "KeyboardInterrupt"
        exc = KeyboardInterrupt()
        exc.trace = trace
        raise exc

    monkeypatch.setattr(engine.Flight, "run", run_then_interrupted)
    _ctrl_c_while(monkeypatch, runner, "write_json", lambda doc, path: path.name == "metrics.json")
    out = tmp_path / "o"
    assert main(["flight-test", "--duration", "2", "--out", str(out), "--json"]) == 130
    captured = capsys.readouterr()
    assert captured.err.strip() == f"mpbft: interrupted; partial results in {out}"
    assert json.loads(captured.out)["complete"] is False
    assert json.loads((out / "metrics.json").read_text())["complete"] is False

    # a sample re-flown alone: the same (it printed "flight stopped: " and exited 0)
    monkeypatch.setattr(runner, "write_json", real_write_json)
    f = tmp_path / "mc.toml"
    f.write_text("[simulation]\nduration_s = 2.0\n[[dispersion]]\nparameter = \"vehicle.inertia_yy_kg_m2\"\n"
                 "distribution = \"normal\"\nmean = 4250.0\nstd = 200.0\n")
    assert main(["monte-carlo", "--config", str(f), "--runs", "2", "--out", str(tmp_path / "mc"),
                 "--rerun-sample", "1"]) == 130
    captured = capsys.readouterr()
    assert captured.err.strip() == f"mpbft: interrupted; partial results in {tmp_path / 'mc' / 'sample-1'}"
    assert "flight stopped" not in captured.out and "results in" not in captured.out


def test_a_ctrl_c_as_the_run_begins_names_the_folder_it_wrote(tmp_path, capsys, monkeypatch):
    """A Ctrl-C between the folder's creation and the run's start: the folder gets the set of a run
    that had not started, and the one line names it (it said a bare "interrupted")."""
    from mpbft_mj import runner

    def cut_short(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(runner, "run_flight_test", cut_short)
    out = tmp_path / "o"
    assert main(["flight-test", "--out", str(out), "--json"]) == 130
    captured = capsys.readouterr()
    assert captured.err.strip() == f"mpbft: interrupted; partial results in {out}"
    assert "before the flight started" in json.loads(captured.out)["stop_reason"]
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "trace.csv"]


def test_a_ctrl_c_as_a_robustness_case_is_written_lists_that_case(tmp_path, monkeypatch):
    """The set stops at the case whose files a Ctrl-C came during; those files were finished first,
    so the set's summary lists that case with its scores (before, its folder was whole but the
    summary left it out)."""
    from mpbft_mj import runner
    from mpbft_mj.campaigns import robustness as rb
    from mpbft_mj.config import Scenario

    base = Scenario().with_values({"simulation.duration_s": 2.0})
    cases = [rb.Case("first", base), rb.Case("second", base.with_values({"controller.kp": 14.0}))]
    second = str(tmp_path / "second" / "metrics.json")
    _ctrl_c_while(monkeypatch, runner, "write_json", lambda doc, path: str(path) == second)
    results = []
    with pytest.raises(KeyboardInterrupt):
        rb.run_cases(cases, tmp_path, recordings=False, into=results)
    assert [r.case.name for r in results] == ["first", "second"]
    assert all(r.result is not None and r.error is None for r in results)
    assert json.loads((tmp_path / "second" / "metrics.json").read_text())["complete"] is True


def test_a_long_trace_csv_written_beside_the_plots_is_the_same_file(tmp_path, monkeypatch):
    # A long trace's CSV is formatted by a forked process while the plots are drawn; the file must
    # be byte for byte what writing it here gives, a child that fails must leave it to the caller,
    # and an error writing it must reach the caller.
    import multiprocessing

    from mpbft_mj import background
    from mpbft_mj.sinks import report
    from mpbft_mj.engine import fly
    from mpbft_mj.errors import OutputError
    from mpbft_mj.config import Scenario

    trace = fly(Scenario().with_values({"simulation.duration_s": 6.0}))
    assert len(trace) * 21 >= report.BACKGROUND_CSV_VALUES
    report.write_trace_csv(trace, tmp_path / "here.csv")
    finish = report.start_trace_csv(trace, tmp_path / "beside.csv")
    if sys.platform.startswith("linux"):
        assert multiprocessing.active_children()  # written by a process of its own
    finish()
    assert (tmp_path / "beside.csv").read_bytes() == (tmp_path / "here.csv").read_bytes()
    monkeypatch.setattr(background, "_child_main", lambda *args: os._exit(1))  # the child fails
    report.start_trace_csv(trace, tmp_path / "again.csv")()
    assert (tmp_path / "again.csv").read_bytes() == (tmp_path / "here.csv").read_bytes()
    monkeypatch.undo()

    def full(path, text):
        raise OutputError(f"cannot write {str(path)!r}: no space left on device")

    monkeypatch.setattr(report.files, "write_text", full)
    finish = report.start_trace_csv(trace, tmp_path / "full.csv")
    with pytest.raises(OutputError, match="no space left"):
        finish()
    assert not (tmp_path / "full.csv").exists()


def test_the_linear_responses_computed_during_the_flight_are_the_cross_checks_own(tmp_path, monkeypatch):
    # The flight test computes the cross-check's linear responses in a forked process while it
    # flies; metrics.json must be what scoring the trace here gives, and (Linux) this process must
    # not have computed them again.
    from mpbft_mj import linear
    from mpbft_mj.evaluation import evaluate, pitch_step
    from mpbft_mj.config import Scenario
    from mpbft_mj.runner import run_flight_test

    scenario = Scenario().with_values({"simulation.duration_s": 12.0})
    calls = []
    original = linear.response
    monkeypatch.setattr(linear, "response", lambda *a, **k: calls.append(1) or original(*a, **k))
    outcome = run_flight_test(scenario, tmp_path, plots=False)
    if sys.platform.startswith("linux"):
        assert not calls
    here = evaluate(outcome.trace)  # computed here
    assert calls and json.loads((tmp_path / "metrics.json").read_text())["cross_check"] == \
        json.loads(json.dumps(here.to_json()))["cross_check"]
    assert not pitch_step._AHEAD  # each taken once


def test_the_figures_are_drawn_by_the_process_forked_before_the_flight(tmp_path):
    # The plotter child imports matplotlib while the vehicle flies and draws the figures; where it
    # fails the flight test draws them itself (the same files), so only this test sees a child
    # that fails every time (a module it imports was moved, say).
    from mpbft_mj.evaluation import evaluate
    from mpbft_mj.config import Scenario
    from mpbft_mj.engine import fly
    from mpbft_mj.runner import Plotter

    plotter = Plotter.start()
    if not sys.platform.startswith("linux"):
        assert plotter is None
        return
    try:
        result = evaluate(fly(Scenario().with_values({"simulation.duration_s": 2.0})))
        paths = plotter.draw(result, tmp_path)()
    finally:
        plotter.close()
    assert paths is not None and {p.name for p in paths.values()} == {"pitch.png", "error_control.png"}
    assert all(p.stat().st_size > 10_000 for p in paths.values())


def test_an_error_a_ctrl_c_caused_is_reported_as_the_interruption(capsys, monkeypatch):
    """A Ctrl-C inside a C extension's import is turned by CPython into ``ImportError:
    initialization failed`` (mujoco's, found by sending SIGINT at random instants); main() noted
    the Ctrl-C, so it says "interrupted" (130), not "internal error ... a bug" (70). The same error
    without a Ctrl-C is still a bug."""
    import signal

    from mpbft_mj import cli
    from mpbft_mj.commands import tools

    def cut_short(args):
        try:
            os.kill(os.getpid(), signal.SIGINT)  # delivered here, to main()'s handler
            time.sleep(1.0)
        except KeyboardInterrupt:
            raise ImportError("initialization failed") from None
        raise AssertionError("the Ctrl-C did not come")

    monkeypatch.setattr(tools, "cmd_paper", cut_short)
    assert cli.main(["paper"]) == 130
    assert capsys.readouterr().err.strip() == "mpbft: interrupted"
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # put back

    monkeypatch.setattr(tools, "cmd_paper", lambda args: (_ for _ in ()).throw(ImportError("initialization failed")))
    assert cli.main(["paper"]) == 70 and "internal error: ImportError" in capsys.readouterr().err


def test_the_program_renders_nothing_with_mujoco(monkeypatch):
    """``mpbft`` (cli.run) leaves MuJoCo's OpenGL contexts out unless MUJOCO_GL is set: GLFW's
    import starts a second interpreter at every ``import mujoco``."""
    from mpbft_mj import cli

    seen = []
    monkeypatch.setattr(cli, "main", lambda argv=None: seen.append(os.environ.get("MUJOCO_GL")) or 0)
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    assert cli.run() == 0
    monkeypatch.setenv("MUJOCO_GL", "egl")
    assert cli.run() == 0
    assert seen == ["disable", "egl"]


def test_a_ctrl_c_in_the_programs_exit_work_changes_nothing(tmp_path):
    """After the command has ended (its output printed, its exit code decided) Python runs its
    atexit callbacks: a Ctrl-C there printed "Exception ignored in atexit callback" with a
    traceback (found by SIGINT at random instants: 1 of 12 late ones), or killed the process with
    SIGINT (exit -2). The program ignores Ctrl-C once main() has returned."""
    code = ("import atexit, os, signal, sys, time\n"
            "from mpbft_mj import cli\n"
            "def late():\n"
            "    os.kill(os.getpid(), signal.SIGINT)\n"
            "    time.sleep(0.2)\n"
            "    print('exit work done', file=sys.stderr)\n"
            "atexit.register(late)\n"
            "sys.argv = ['mpbft', *sys.argv[1:]]\n"
            "sys.exit(cli.run())\n")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    for args in (["flightgear-command"], ["--version"]):
        p = subprocess.run([sys.executable, "-c", code, *args], cwd=tmp_path, env=env, capture_output=True,
                           text=True, timeout=120)
        assert p.returncode == 0 and p.stderr.strip().endswith("exit work done"), (args, p.returncode, p.stderr)
        assert "Traceback" not in p.stderr and "Exception ignored" not in p.stderr, p.stderr
