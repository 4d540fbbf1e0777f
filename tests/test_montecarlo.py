"""Monte Carlo campaigns: determinism across workers and Dask, resume, failures, bad files, and the
every sample against the linear model."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mpbft_mj.campaigns import montecarlo as mc
from mpbft_mj.cli import main
from mpbft_mj.engine import Engine


SHORT = """
name = "mc-test"
[simulation]
duration_s = 2.0
[command]
step_time_s = 0.5
[[disturbance]]
kind = "step"
start_s = 1.0
magnitude_n_m = 5.0
[[dispersion]]
parameter = "vehicle.inertia_yy_kg_m2"
distribution = "normal"
mean = 4250.0
std = 200.0
[[dispersion]]
parameter = "controller.kp"
distribution = "uniform"
low = 8.0
high = 30.0
[[dispersion]]
parameter = "disturbance.0.magnitude_n_m"
distribution = "truncnormal"
mean = 0.0
std = 100.0
low = -150.0
high = 150.0
[[dispersion]]
parameter = "initial.pitch_deg"
distribution = "normal"
mean = 0.0
std = 0.5
"""


@pytest.fixture
def short_campaign(tmp_path):
    f = tmp_path / "mc.toml"
    f.write_text(SHORT)
    return f


def test_every_sample_of_a_campaign_agrees_with_the_linear_model(short_campaign):
    from mpbft_mj import linear

    camp = mc.load_campaign(short_campaign, runs=30, seed=3)
    seeds = camp.seeds()
    scenarios = [mc.apply_values(camp.base, camp.sample_values(i, seeds[i])) for i in range(30)]
    traces = Engine(scenarios).run()
    for j, s in enumerate(scenarios):
        lin = linear.response(s, sampled_data=False)
        err = np.max(np.abs(np.degrees(traces[j].theta_rad - lin.theta_rad)))
        assert err < 0.05, (j, err)


def _campaign_bytes(tmp, name, **kw):
    out = tmp / name
    out.mkdir()
    camp = mc.load_campaign(tmp / "mc.toml", runs=1000, seed=11, batch_size=250)
    path = mc.run_campaign(camp, out, progress=False, **kw)
    return path.read_bytes()


@pytest.mark.slow
def test_a_1000_sample_campaign_is_byte_identical_with_1_and_2_workers_threads_and_dask(short_campaign):
    tmp = short_campaign.parent
    one = _campaign_bytes(tmp, "w1", workers=1)
    two = _campaign_bytes(tmp, "w2", workers=2)
    assert one == two
    assert _campaign_bytes(tmp, "t2", workers=1, threads=2) == one  # two batches at once in one process
    assert _campaign_bytes(tmp, "w2t2", workers=2, threads=2) == one
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        dask = _campaign_bytes(tmp, "dask", scheduler=cluster.scheduler_address)
    assert dask == one
    import pyarrow.parquet as pq

    t = pq.read_table(tmp / "w1" / "results.parquet")
    assert t.num_rows == 1000 and t.column("sample").to_pylist() == list(range(1000))


def test_local_workers_start_with_one_blas_thread_unless_the_user_chose(short_campaign, tmp_path, monkeypatch):
    # Each spawned worker inherits the environment at its start: one OpenBLAS thread (its spinning
    # threads took the CPU of the other worker's flight), unless the user set the variable; this
    # process's own environment is as it was after.
    import multiprocessing.context as mpc
    import os

    from mpbft_mj.campaigns.workers import WORKER_ENV

    seen = []
    start = mpc.SpawnProcess.start

    def recording_start(self):
        seen.append({k: os.environ.get(k) for k in WORKER_ENV})
        return start(self)

    monkeypatch.setattr(mpc.SpawnProcess, "start", recording_start)
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    monkeypatch.setenv("OMP_NUM_THREADS", "3")  # the user's choice
    camp = mc.load_campaign(short_campaign, runs=4, seed=2, batch_size=2)
    (tmp_path / "out").mkdir()
    mc.run_campaign(camp, tmp_path / "out", progress=False, workers=2)
    assert seen == [{"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "3"}] * 2
    assert "OPENBLAS_NUM_THREADS" not in os.environ and os.environ["OMP_NUM_THREADS"] == "3"


@pytest.mark.parametrize("mode", ["pitch-step", "landing"])
def test_the_default_batches_are_as_large_as_memory_allows_and_a_whole_number_per_worker(mode):
    cap = mc.DEFAULT_BATCH["pitch-step" if mode == "pitch-step" else "other"]
    for runs in (1, 7, 99, 100, 200, 250, 999, 1000, 1500, 5000, 10001):
        for workers in (1, 2, 3, 8):
            size = mc.default_batch_size(mode, runs, workers)
            batches = -(-runs // size)
            assert 1 <= size <= cap, (runs, workers, size)
            fewest = -(-runs // cap)  # the fewest batches memory allows
            per_worker = -(-fewest // workers)
            # as few batches as memory allows, in whole rounds of the workers where there are enough runs
            assert batches <= per_worker * workers, (runs, workers, size)
            if runs >= workers:
                assert batches > (per_worker - 1) * workers, (runs, workers, size)  # every worker flies each round
    assert mc.default_batch_size("landing", 1000, 2) == 250  # 4 batches: 2 each
    assert mc.default_batch_size("pitch-step", 1500, 2) == 375  # not 3 batches of 500 (one worker flying two)
    assert mc.default_batch_size(mode, 1000, None) == cap  # a scheduler: the largest


def test_sample_i_does_not_depend_on_the_batch_size(short_campaign):
    a = mc.load_campaign(short_campaign, runs=12, seed=5, batch_size=5)
    b = mc.load_campaign(short_campaign, runs=12, seed=5, batch_size=12)
    ra = [r for batch in a.batches() for r in mc.run_batch(a.to_json(), list(batch), [a.seeds()[i] for i in batch])]
    rb = mc.run_batch(b.to_json(), list(range(12)), b.seeds())
    assert mc.rows_to_table(a, ra).equals(mc.rows_to_table(b, rb))


def test_interrupted_campaign_resumes_to_the_same_table(short_campaign, tmp_path, monkeypatch):
    camp = mc.load_campaign(short_campaign, runs=60, seed=2, batch_size=20)
    full = tmp_path / "full"
    full.mkdir()
    reference = mc.run_campaign(camp, full, progress=False).read_bytes()

    part = tmp_path / "part"
    part.mkdir()
    calls = {"n": 0}
    real = mc.run_batch

    def flaky(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt  # Ctrl-C after the first batch
        return real(*args, **kwargs)

    monkeypatch.setattr(mc, "run_batch", flaky)
    with pytest.raises(KeyboardInterrupt):
        mc.run_campaign(camp, part, progress=False)
    assert len(list((part / "parts").glob("*.parquet"))) == 1
    monkeypatch.setattr(mc, "run_batch", real)
    resumed = mc.run_campaign(camp, part, resume=True, progress=False).read_bytes()
    assert resumed == reference


def test_failures_are_rows_with_their_inputs_and_never_stop_the_campaign(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(SHORT.replace('low = 8.0\nhigh = 30.0', 'low = 8.0\nhigh = 4000.0').replace(
        'mean = 4250.0\nstd = 200.0', 'mean = 4250.0\nstd = 4000.0'))
    camp = mc.load_campaign(f, runs=40, seed=1, batch_size=40)
    rows = mc.run_batch(camp.to_json(), list(range(40)), camp.seeds())
    status = {r["status"] for r in rows}
    assert "ok" in status and ("invalid" in status or "diverged" in status)
    for r in rows:
        assert r["in:vehicle.inertia_yy_kg_m2"] is not None
        if r["status"] != "ok":
            assert r["error"] and r["passed"] is False
    invalid = [r for r in rows if r["status"] == "invalid"]
    assert all("inertia_yy_kg_m2" in r["error"] for r in invalid)


def test_summary_has_ci_percentiles_and_influence(short_campaign, tmp_path):
    camp = mc.load_campaign(short_campaign, runs=50, seed=4, batch_size=50)
    out = tmp_path / "o"
    out.mkdir()
    import pyarrow.parquet as pq

    table = pq.read_table(mc.run_campaign(camp, out, progress=False))
    s = mc.summarise(camp, table)
    lo, hi = s["pass_rate_ci95_wilson"]
    assert 0.0 <= lo <= s["pass_rate"] <= hi <= 1.0
    from scipy.stats import binomtest

    ci = binomtest(s["passed"], 50).proportion_ci(method="wilson")
    assert (lo, hi) == pytest.approx((ci.low, ci.high))
    p = s["percentiles"]["overshoot_pct"]
    vals = np.array([v for v in table.column("overshoot_pct").to_pylist() if v is not None])
    assert p["p50"] == pytest.approx(np.median(vals))
    # kp varies 8-30 and dominates the response; the disturbance is small
    assert s["influence_on_itae"][0]["parameter"] == "controller.kp"
    figs = mc.plots(camp, table, s, out)
    assert figs["histograms"].stat().st_size > 10_000 and figs["scatter"].exists()


@pytest.mark.parametrize("text, needle", [
    ('[[dispersion]]\nparameter = "vehicle.inertia"\ndistribution = "normal"\nmean = 1.0\nstd = 1.0\n', "inertia"),
    ('[[dispersion]]\nparameter = "vehicle.mass_kg"\ndistribution = "normal"\nmean = 1.0\nstd = -1.0\n', "std = -1.0"),
    ('[[dispersion]]\nparameter = "vehicle.mass_kg"\ndistribution = "uniform"\nlow = 5.0\nhigh = 5.0\n', "empty range"),
    ('[[dispersion]]\nparameter = "vehicle.mass_kg"\ndistribution = "gauss"\nmean = 1.0\nstd = 1.0\n', "gauss"),
    ('[[dispersion]]\nparameter = "disturbance.3.start_s"\ndistribution = "uniform"\nlow = 1.0\nhigh = 2.0\n', "disturbance"),
])
def test_bad_dispersion_files_are_one_line_errors_and_write_nothing(tmp_path, capsys, text, needle):
    f = tmp_path / "d.toml"
    f.write_text(text)
    out = tmp_path / "o"
    code = main(["monte-carlo", "--runs", "10", "--config", str(f), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


@pytest.mark.parametrize("runs", ["0", "-5"])
def test_non_positive_runs_is_an_error(tmp_path, capsys, runs):
    code = main(["monte-carlo", "--runs", runs, "--out", str(tmp_path / "o")])
    assert code == 2 and "--runs" in capsys.readouterr().err and not (tmp_path / "o").exists()


def test_rerun_sample_flies_that_sample_alone_with_its_recording(short_campaign, tmp_path, capsys):
    camp = mc.load_campaign(short_campaign, runs=20, seed=9)
    rows = mc.run_batch(camp.to_json(), [13], [camp.seeds()[13]])
    code = main(["monte-carlo", "--runs", "20", "--seed", "9", "--config", str(short_campaign), "--out", str(tmp_path),
                 "--rerun-sample", "13"])
    assert code == 0
    metrics = json.loads((tmp_path / "sample-13" / "metrics.json").read_text())
    assert (tmp_path / "sample-13" / "run.rrd").exists()
    assert metrics["itae_deg_s2"] == pytest.approx(rows[0]["itae_deg_s2"], rel=1e-9)
    assert metrics["parameters"]["controller"]["kp"] == pytest.approx(rows[0]["in:controller.kp"])


def test_campaign_rows_take_their_poles_from_the_loop_with_the_servo(tmp_path):
    # A sample flown with a servo lag is judged on the closed loop that includes the servo (the
    # bench's one pole function), not on the ideal-actuator polynomial.
    import numpy as np

    from mpbft_mj import linear
    from mpbft_mj.campaigns import montecarlo as mc

    f = tmp_path / "mc.toml"
    f.write_text("[simulation]\nduration_s = 3.0\n[actuator]\nenabled = true\nlag_time_constant_s = 0.2\n"
                 "[[dispersion]]\nparameter = \"controller.kd\"\ndistribution = \"uniform\"\nlow = 5.0\nhigh = 6.0\n")
    camp = mc.load_campaign(f, runs=1, seed=1)
    row = mc.run_batch(camp.to_json(), [0], camp.seeds())[0]
    with_servo = linear.closed_loop(camp.sample_scenario(0)[1]).poles()
    assert row["linear_slowest_pole_real"] == pytest.approx(float(np.max(with_servo.real)), rel=1e-9)
    assert row["linear_stable"] == bool(np.all(with_servo.real < 0))


def test_a_batch_reports_its_progress_and_its_rows_do_not_change(short_campaign):
    camp = mc.load_campaign(short_campaign, runs=6, seed=2)
    seeds = camp.seeds()
    quiet = mc.run_batch(camp.to_json(), list(range(6)), seeds)
    told: list[int] = []
    loud = mc.run_batch(camp.to_json(), list(range(6)), seeds, progress=told.append)
    assert json.dumps(quiet, sort_keys=True) == json.dumps(loud, sort_keys=True)
    assert len(told) > 1 and sum(told) == 6 * camp.base.sim.n_samples  # every sample of every flight


@pytest.mark.parametrize("workers", [1, 2])
def test_a_campaign_on_a_terminal_shows_progress_within_its_batches(short_campaign, tmp_path, capsys, monkeypatch,
                                                                     workers):
    # On a terminal the bar follows the flights inside each batch (the workers report over a
    # queue); the table is the one flown without it, byte for byte.
    camp = mc.load_campaign(short_campaign, runs=6, seed=2, batch_size=3)
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    quiet = mc.run_campaign(camp, tmp_path / "a", workers=workers, progress=False).read_bytes()
    capsys.readouterr()
    monkeypatch.setattr(type(__import__("sys").stderr), "isatty", lambda self: True, raising=False)
    loud = mc.run_campaign(camp, tmp_path / "b", workers=workers, progress=True).read_bytes()
    err = capsys.readouterr().err
    assert quiet == loud
    assert "Monte Carlo" in err and "6/6 flights" in err
