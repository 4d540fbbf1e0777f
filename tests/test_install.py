"""The package as users and Dask workers get it: a wheel built from the source, installed into a fresh
venv, run from a folder outside the checkout, and a campaign on a real ``dask scheduler`` with two
``dask worker`` processes started from that venv.

This is slow (a venv install, about 30 s from pip's cache), so it is marked ``slow``; ``make test``
runs it.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import time
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.slow


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _run(args: list[str], cwd: Path, timeout: float = 600, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(args, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env)


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """A fresh venv holding only the wheel built from a copy of the source tree (and its dependencies)."""
    tmp = tmp_path_factory.mktemp("install")
    src = tmp / "src"
    files = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=ROOT, capture_output=True, check=True).stdout
    for rel in filter(None, files.decode().split("\0")):
        target = src / rel
        if (ROOT / rel).is_file():
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / rel, target)
    wheels = tmp / "wheels"
    built = _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels), str(src)], cwd=tmp)
    assert built.returncode == 0, built.stderr
    (wheel,) = wheels.glob("mpbft_mj-*.whl")
    env_dir = tmp / "venv"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    pip = _run([str(env_dir / "bin" / "python"), "-m", "pip", "install", "-q", str(wheel)], cwd=tmp)
    assert pip.returncode == 0, pip.stderr
    return env_dir


def _env(env_dir: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["PATH"] = f"{env_dir / 'bin'}:{env.get('PATH', '')}"
    return env


def test_wheel_holds_every_subpackage_and_the_assets(installed: Path, tmp_path: Path) -> None:
    code = ("import mpbft_mj, mpbft_mj.campaigns.montecarlo, mpbft_mj.sinks.rerun_sink, mpbft_mj.sinks.flightgear;"
            "from mpbft_mj.assets import assets_dir, builtin_scenarios;"
            "print(mpbft_mj.__file__); print(assets_dir()); print(','.join(builtin_scenarios()))")
    out = _run([str(installed / "bin" / "python"), "-c", code], cwd=tmp_path, env=_env(installed))
    assert out.returncode == 0, out.stderr
    module, assets, names = out.stdout.split()
    assert str(installed) in module and str(ROOT) not in module  # imported from the wheel, not the checkout
    assert assets.startswith(str(installed)) and (Path(assets) / "scene.xml").is_file()
    assert {"pitch-step", "landing", "monte-carlo", "landing-monte-carlo"} <= set(names.split(","))


def test_installed_package_flies_a_pitch_step_and_a_landing_from_another_folder(installed: Path, tmp_path: Path) -> None:
    # As from a system location: the installed package read-only, and an empty cache of the
    # user's own (the compiled laws are compiled there on the first flight, never beside the package)
    mpbft = str(installed / "bin" / "mpbft")
    site = next((installed / "lib").glob("python*/site-packages"))
    env = {**_env(installed), "XDG_CACHE_HOME": str(tmp_path / "cache"), "HOME": str(tmp_path / "home")}
    env.pop("NUMBA_CACHE_DIR", None)
    env.pop("MPBFT_NUMBA_CACHE_DIR", None)
    modes = {p: p.stat().st_mode for p in [site / "mpbft_mj", *(site / "mpbft_mj").rglob("*")]}
    for p in modes:
        p.chmod(modes[p] & ~0o222)
    try:
        step = _run([mpbft, "flight-test", "--duration", "4", "--no-plots", "--out", "step"], cwd=tmp_path, env=env)
        assert step.returncode == 0, step.stderr
        assert not list((site / "mpbft_mj").rglob("*.nbi"))  # nothing written beside the package
        assert list((tmp_path / "cache" / "mpbft-mj" / "numba").rglob("*.nbi"))  # the laws compiled into the user's cache
        land = _run([mpbft, "flight-test", "--scenario", "landing", "--no-plots", "--out", "land"], cwd=tmp_path, env=env)
    finally:
        for p, mode in sorted(modes.items(), key=lambda kv: -len(kv[0].parts)):
            p.chmod(mode)
    metrics = json.loads((tmp_path / "step" / "metrics.json").read_text())
    assert metrics["complete"] is True and metrics["overshoot_pct"] > 0
    assert (tmp_path / "step" / "run.rrd").stat().st_size > 0
    assert land.returncode == 0, land.stderr
    landing = json.loads((tmp_path / "land" / "metrics.json").read_text())
    assert landing["touchdown"] is not None and landing["touchdown"]["vertical_speed_m_s"] < 0


def test_campaign_on_a_real_dask_scheduler_with_two_workers_equals_the_local_one(installed: Path, tmp_path: Path) -> None:
    env = _env(installed)
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    dask = str(installed / "bin" / "dask")
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        time.sleep(1.0)
        for i in range(2):
            procs.append(subprocess.Popen([dask, "worker", address, "--nthreads", "1", "--no-dashboard",
                                           "--name", f"w{i}"], cwd=tmp_path, env=env,
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        code = ("import sys, time; from distributed import Client;"
                f"c = Client('{address}', timeout=60); t0 = time.time();"
                "\nwhile len(c.scheduler_info()['workers']) < 2 and time.time() - t0 < 90: time.sleep(0.5)"
                "\nsys.exit(0 if len(c.scheduler_info()['workers']) == 2 else 1)")
        ready = _run([str(installed / "bin" / "python"), "-c", code], cwd=tmp_path, env=env, timeout=120)
        assert ready.returncode == 0, "two dask workers did not join the scheduler: " + ready.stderr
        mpbft = str(installed / "bin" / "mpbft")
        common = ["monte-carlo", "--runs", "6", "--seed", "3", "--batch-size", "3", "--json"]
        remote = _run([mpbft, *common, "--scheduler", address, "--out", "remote"], cwd=tmp_path, env=env)
        assert remote.returncode == 0, remote.stderr
        local = _run([mpbft, *common, "--workers", "1", "--out", "local"], cwd=tmp_path, env=env)
        assert local.returncode == 0, local.stderr
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
    import pyarrow.parquet as pq

    a = pq.read_table(tmp_path / "remote" / "results.parquet")
    b = pq.read_table(tmp_path / "local" / "results.parquet")
    assert a.num_rows == 6 and a.equals(b)
