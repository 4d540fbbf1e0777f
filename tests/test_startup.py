"""Start-up and the compiled laws' cache: what a user's first command costs and says, and that a
cache is never trusted blindly (:mod:`mpbft_mj.compiled`, :mod:`mpbft_mj.physics.abi`)."""

from __future__ import annotations

import os
import pty
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
FLY = ("import mpbft_mj as mp\n"
       "from mpbft_mj.engine import fly\n"
       "t = fly(mp.load_scenario('pitch-step').with_values({'simulation.duration_s': 2.0}))\n"
       "print(repr(float(t.theta_rad[-1])), len(t))\n")


def _env(cache: Path | None = None) -> dict:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    if cache is not None:
        env["MPBFT_NUMBA_CACHE_DIR"] = str(cache)
    return env


@pytest.mark.parametrize("flag", ["--help", "--version"])
def test_help_and_version_import_neither_numba_nor_python_control(flag):
    done = subprocess.run([sys.executable, "-X", "importtime", "-m", "mpbft_mj.cli", flag], capture_output=True,
                          text=True, env=_env(), cwd=ROOT)
    assert done.returncode == 0
    imported = {line.rsplit("|", 1)[-1].strip() for line in done.stderr.splitlines() if line.startswith("import time:")}
    assert not {"numba", "control", "mujoco", "matplotlib", "rerun"} & imported


def _on_a_terminal(code: str, env: dict) -> tuple[int, str]:
    """Run ``python -c code`` with its stderr (and stdout) on a pseudo-terminal; its exit status and output."""
    leader, follower = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=follower, stderr=follower, env=env, cwd=ROOT)
    os.close(follower)
    out = b""
    while True:
        try:
            chunk = os.read(leader, 4096)
        except OSError:  # the child closed the terminal
            break
        if not chunk:
            break
        out += chunk
    os.close(leader)
    return proc.wait(), out.decode(errors="replace")


@pytest.mark.slow
def test_the_first_flight_compiles_from_an_empty_cache_says_so_and_a_damaged_cache_is_rebuilt(tmp_path):
    # An empty cache: the laws compile (the terminal is told, once) and fly; the second run loads
    # them and says nothing. Then every cached file is damaged: the laws are compiled again, not
    # trusted, and fly the same bits.
    cache = tmp_path / "cache"
    code, first = _on_a_terminal(FLY, _env(cache))
    assert code == 0, first
    assert "compiling the flight laws, first run only" in first
    assert list(cache.glob("built-planar-*.ok")) and list(cache.rglob("*.nbi"))
    # the passive's process compiled the kind's command ahead (callbacks.COMMAND_ARGS) and the
    # control's process loaded it: one build, so the signature given ahead is the one the control
    # callback calls (a wrong one would be a second build, and the whole compile again)
    assert len(list(cache.rglob("planar.command-*.nbc"))) == 1
    code, second = _on_a_terminal(FLY, _env(cache))
    assert code == 0 and "compiling" not in second
    assert first.splitlines()[-1] == second.splitlines()[-1]
    for f in cache.rglob("*.nbc"):
        f.write_bytes(b"not a numba cache file")
    again = subprocess.run([sys.executable, "-c", FLY], capture_output=True, text=True, env=_env(cache), cwd=ROOT)
    assert again.returncode == 0, again.stderr
    assert again.stdout.splitlines()[-1] == first.splitlines()[-1].strip()


def test_a_job_ahead_runs_in_the_compiling_child_only(monkeypatch, tmp_path):
    # build_once's ``ahead``: a part of the laws compiled in a job's child before that job, never
    # in this process (where it would only load what the child compiled, at every start)
    from mpbft_mj import compiled

    if not hasattr(os, "fork"):
        pytest.skip("no fork here: every job compiles in this process")
    monkeypatch.setattr(compiled, "CACHE_DIR", tmp_path)
    ran = tmp_path / "ahead-ran-in"
    parent = os.getpid()
    first = (lambda: ran.write_text(str(os.getpid())), None)
    assert compiled.build_once("test-kind", (lambda: "passive", lambda: "control"), ahead=first) == ("passive", "control")
    assert ran.read_text() not in ("", str(parent))
    ran.unlink()
    assert compiled.build_once("test-kind", (lambda: "passive", lambda: "control"), ahead=first) == ("passive", "control")
    assert not ran.exists()  # built: nothing forks, nothing runs ahead


BUILD = ("import os, sys, time\n"
         "from pathlib import Path\n"
         "from mpbft_mj import compiled\n"
         "folder = Path(sys.argv[1]); compiled.CACHE_DIR = folder\n"
         "(folder / f'started-{os.getpid()}').touch()\n"
         "def ahead():  # the compiling child's first job: log who compiled, once both processes run\n"
         "    with open(folder / 'compiled-by', 'a') as log: log.write(f'{os.getppid()}\\n')\n"
         "    t = time.monotonic()\n"
         "    while len(list(folder.glob('started-*'))) < 2 and time.monotonic() - t < 30: time.sleep(0.05)\n"
         "    time.sleep(0.5)  # the other process is now waiting on the lock\n"
         "print(compiled.build_once('test-kind', (lambda: 'passive', lambda: 'control'), ahead=(ahead, None)))\n")


def test_processes_that_start_at_once_on_an_empty_cache_compile_once(tmp_path):
    # The first to take the build's lock compiles; the other waits, then finds the build done and
    # loads it (a test run's two workers, a campaign's, starting together)
    procs = [subprocess.Popen([sys.executable, "-c", BUILD, str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, env=_env(), cwd=ROOT) for _ in range(2)]
    outs = [p.communicate(timeout=120) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    assert [o.strip() for o, _ in outs] == ["('passive', 'control')"] * 2
    assert len((tmp_path / "compiled-by").read_text().split()) == 1


def test_a_build_lock_held_too_long_is_given_up_not_waited_on_for_ever(tmp_path):
    # A process that holds the build's lock and stops (Ctrl-Z) must not hang every later command:
    # after the wait the build goes on without the lock, as if it were alone
    import fcntl
    import time

    from mpbft_mj import compiled

    path = tmp_path / "build.lock"
    holder = os.open(path, os.O_RDWR | os.O_CREAT)
    fcntl.flock(holder, fcntl.LOCK_EX)
    try:
        t0 = time.monotonic()
        assert compiled._build_lock(path, wait_s=0.3) == -1
        assert 0.3 <= time.monotonic() - t0 < 5.0
    finally:
        os.close(holder)
    fd = compiled._build_lock(path, wait_s=0.3)  # free again: taken at once
    assert fd >= 0
    os.close(fd)


def test_a_mujoco_whose_mjdata_layout_does_not_match_is_refused_in_one_line(monkeypatch, tmp_path, capsys):
    # The offsets of mjData.time and mjData.userdata are found and then checked against the
    # bindings on fresh data; a MuJoCo where they do not agree must never be read: one line, exit 69
    from mpbft_mj.commands.common import EXIT_UNAVAILABLE
    from mpbft_mj.cli import main
    from mpbft_mj.physics import abi

    abi.data_layout.cache_clear()
    monkeypatch.setattr(abi, "_agrees", lambda layout, data: False)
    try:
        code = main(["flight-test", "--duration", "2", "--no-plots", "--out", str(tmp_path / "o")])
    finally:
        abi.data_layout.cache_clear()
    err = capsys.readouterr().err
    assert code == EXIT_UNAVAILABLE == 69
    assert len(err.strip().splitlines()) == 1 and "mjData layout" in err and "mujoco" in err


def test_a_numba_that_cannot_compile_the_laws_is_refused_in_one_line(monkeypatch, tmp_path, capsys):
    from mpbft_mj import compiled
    from mpbft_mj.commands.common import EXIT_UNAVAILABLE
    from mpbft_mj.cli import main
    from mpbft_mj.physics import callbacks

    def broken(*_args):
        raise TypeError("a numba this package does not know")

    callbacks.compiled.cache_clear()
    monkeypatch.setattr(callbacks, "make_passive", broken)
    monkeypatch.setattr(compiled, "_clear_cache", lambda: False)  # (the real cache stays as it is)
    try:
        code = main(["flight-test", "--duration", "2", "--no-plots", "--out", str(tmp_path / "o")])
    finally:
        callbacks.compiled.cache_clear()
    err = capsys.readouterr().err
    assert code == EXIT_UNAVAILABLE
    assert len(err.strip().splitlines()) == 1 and "could not compile the flight laws" in err


def test_len_of_a_table_in_compiled_code_is_its_width():
    # len(L) of a layout is put in place as a constant (compiled.py types and lowers it; no function
    # is compiled per table): two tables of different widths in one law, with numba's own len()
    # of an array and of a tuple beside them
    import numpy as np

    from mpbft_mj.compiled import law, layout

    two, five = layout("Two", ("x", "y")), layout("Five", tuple("abcde"))

    @law(cache=False)
    def widths(values):
        return len(two), len(five), len(values), len((1.0, 2.0, 3.0))

    assert widths(np.zeros(7)) == (2, 5, 7, 3)


@pytest.mark.parametrize("enabled", [True, False], ids=["collector on", "collector off"])
def test_the_collector_is_paused_over_the_laws_load_and_what_it_made_is_frozen(enabled):
    # compiled.collector_paused: no cyclic collection inside, every object made there frozen after
    # (later full collections pass them by), and the collector left as it was found
    import gc

    from mpbft_mj.compiled import collector_paused

    was = gc.isenabled()
    (gc.enable if enabled else gc.disable)()
    try:
        frozen = gc.get_freeze_count()
        with collector_paused():
            inside = gc.isenabled()
            made = [[i] for i in range(1000)]
        assert not inside and gc.isenabled() is enabled
        assert gc.get_freeze_count() >= frozen + len(made)
    finally:
        (gc.enable if was else gc.disable)()
