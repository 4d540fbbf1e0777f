#!/usr/bin/env python3
"""Fly a flight test, keep its Rerun recording, and open it in the viewer.

    .venv/bin/python scripts/record_and_view.py [--out DIR] [--no-view]

The recording (run.rrd) holds the time series, the 3D vehicle, the scenario, the metrics and the
cross-check figure, with a default layout. Without a display (--no-view, or no DISPLAY), it prints the
command that opens the file later.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys

from mpbft_mj import Scenario
from mpbft_mj.files import prepare_out_dir
from mpbft_mj.sinks.report import format_report
from mpbft_mj.runner import run_flight_test


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None)
    parser.add_argument("--no-view", action="store_true", help="do not open the viewer")
    args = parser.parse_args()

    scenario = Scenario(name="recorded-flight").with_gains(kp=20.0, ki=4.0, kd=6.0)
    out_dir = prepare_out_dir(args.out)
    outcome = run_flight_test(scenario, out_dir)
    if outcome.result is not None:
        print(format_report(outcome.result))
    rrd = outcome.paths["recording"]
    if args.no_view or not os.environ.get("DISPLAY"):
        print(f"\nrecording: {rrd}\nopen it with: .venv/bin/mpbft replay {rrd} --spawn")
        return
    subprocess.Popen([sys.executable, "-m", "rerun", str(rrd)], start_new_session=True)
    print(f"\nopened {rrd} in the Rerun viewer")


if __name__ == "__main__":
    main()
