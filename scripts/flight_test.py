#!/usr/bin/env python3
"""A script-driven flight test: copy this file, edit the scenario, run it.

    .venv/bin/python scripts/flight_test.py [--out DIR]

It flies the paper's vehicle with a PID of your choice, scores it, cross-checks it against the
linear model and writes metrics.json, trace.csv and the plots, exactly like `mpbft flight-test`.
"""

from __future__ import annotations

import argparse
import dataclasses

from mpbft_mj import ControllerConfig, Scenario
from mpbft_mj.files import prepare_out_dir
from mpbft_mj.sinks.report import format_report
from mpbft_mj.runner import run_flight_test


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None, help="output folder (default runs/<timestamp>/)")
    args = parser.parse_args()

    # Edit here: any field of mpbft_mj.config can be changed the same way.
    scenario = Scenario(name="my-flight-test")
    scenario = scenario.replace(
        controller=ControllerConfig(kp=20.0, ki=4.0, kd=6.0, derivative_filter_s=0.05, derivative_on="measurement"),
        sim=dataclasses.replace(scenario.sim, duration_s=20.0),
    )

    out_dir = prepare_out_dir(args.out)  # a folder that already holds results is refused
    outcome = run_flight_test(scenario, out_dir)  # recording, trace.csv, plots, metrics.json
    if outcome.result is None:
        raise SystemExit(f"flight stopped: {outcome.error}; partial results in {out_dir}/")
    print(format_report(outcome.result))
    print(f"\nresults in {out_dir}/")


if __name__ == "__main__":
    main()
