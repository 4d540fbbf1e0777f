"""Ctrl-C in a Monte Carlo campaign, timed as a user meets it: how long `mpbft monte-carlo` takes to
exit after SIGINT, how many flights it kept, that no worker is left running, and that
`--resume --out DIR` alone then finishes it to the same results.parquet as an uninterrupted run.

    python scripts/bench_ctrl_c.py                       # 48 windy landings, batches of 6, 2 workers
    python scripts/bench_ctrl_c.py --group --after 20    # SIGINT to the process group, as a terminal sends it
    python scripts/bench_ctrl_c.py --reference           # also fly it uninterrupted and compare the bytes

Wall-clock figures: run it on an idle machine; no test asserts them.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
WINDY = """
[wind]
enabled = true
speed_m_s = 6.0
turbulence = "light"
[actuator]
enabled = true
lag_time_constant_s = 0.05
rate_limit_deg_s = 60.0
[sensor]
enabled = true
noise_deg = 0.02
"""


def _mpbft() -> list[str]:
    exe = shutil.which("mpbft")
    return [exe] if exe else [sys.executable, "-m", "mpbft_mj.cli"]


def _children(pid: int) -> set[int]:
    """Every descendant of ``pid`` now (Linux /proc)."""
    out, todo = set(), [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                kids = [int(x) for x in (task / "children").read_text().split()]
            except OSError:
                continue
            for k in kids:
                if k not in out:
                    out.add(k)
                    todo.append(k)
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split()[2]
    except OSError:
        return False
    return state != "Z"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(ROOT / "assets/scenarios/landing-monte-carlo.toml"))
    ap.add_argument("--calm", action="store_true", help="no wind, servo or sensor added to the config")
    ap.add_argument("--runs", type=int, default=48)
    ap.add_argument("--batch-size", type=int, default=6)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--after", type=float, default=30.0, help="seconds before the SIGINT")
    ap.add_argument("--group", action="store_true", help="SIGINT to the whole process group (a terminal's Ctrl-C)")
    ap.add_argument("--reference", action="store_true", help="also fly the campaign uninterrupted and compare")
    args = ap.parse_args()

    tmp = Path(tempfile.mkdtemp(prefix="mpbft-ctrl-c-"))
    config = tmp / "campaign.toml"
    config.write_text(Path(args.config).read_text() + ("" if args.calm else WINDY))
    common = ["monte-carlo", "--config", str(config), "--runs", str(args.runs), "--seed", "7",
              "--batch-size", str(args.batch_size), "--workers", str(args.workers), "--json"]
    out = tmp / "interrupted"
    p = subprocess.Popen([*_mpbft(), *common, "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, start_new_session=True)
    time.sleep(args.after)
    kids = _children(p.pid)
    t0 = time.monotonic()
    if args.group:
        os.killpg(p.pid, signal.SIGINT)
    else:
        p.send_signal(signal.SIGINT)
    _, err = p.communicate()
    exit_s = time.monotonic() - t0
    time.sleep(0.2)
    left = sorted(k for k in kids if _alive(k))
    if not (out / "summary.json").is_file():
        print(f"no summary.json: exit {p.returncode}: {err.strip()}", file=sys.stderr)
        return 1
    summary = json.loads((out / "summary.json").read_text())
    report = {"signal_to": "process group" if args.group else "main process", "after_s": args.after,
              "exit_code": p.returncode, "exit_after_sigint_s": round(exit_s, 3),
              "flights_kept": summary.get("flights_done"), "of": args.runs,
              "kept_from_batches_still_flying": summary.get("flights_in_unfinished_batches"),
              "workers_before": len(kids), "processes_left_running": left, "stderr": err.strip().splitlines()}
    t1 = time.monotonic()
    resumed = subprocess.run([*_mpbft(), "monte-carlo", "--resume", "--out", str(out), "--json"],
                             capture_output=True, text=True)
    report["resume_exit_code"] = resumed.returncode
    report["resume_s"] = round(time.monotonic() - t1, 2)
    if resumed.returncode != 0:
        report["resume_stderr"] = resumed.stderr.strip().splitlines()
    if args.reference:
        ref = tmp / "reference"
        subprocess.run([*_mpbft(), *common, "--out", str(ref)], capture_output=True, text=True, check=True)
        report["results_byte_identical"] = (ref / "results.parquet").read_bytes() == \
            (out / "results.parquet").read_bytes()
    print(json.dumps(report, indent=2))
    shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
