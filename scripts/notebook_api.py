"""The Python API as a notebook uses it, end to end: load a scenario, change it, fly it, look at
the trace as a table, score it, plot it. Copy the lines into a notebook cell by cell.

    python scripts/notebook_api.py --out runs/notebook
"""

from __future__ import annotations

import argparse
from pathlib import Path

import mpbft_mj as mp


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="runs/notebook", help="folder for the figure and the table")
    out = Path(parser.parse_args().out)
    out.mkdir(parents=True, exist_ok=True)

    sc = mp.load_scenario("landing")                                   # a built-in scenario
    sc = sc.with_values({"wind.enabled": True, "wind.speed_m_s": 6.0})  # one way to change it
    trace = mp.fly(sc)                                                 # the flight, SI units
    df = trace.to_pandas()                                             # a pandas DataFrame
    print(df[["altitude_m", "vz_m_s", "thrust_n", "theta_rad"]].describe().loc[["min", "max"]])
    result = mp.evaluate(trace)                                        # landing results
    td = result.touchdown
    print(f"touchdown at {td['time_s']:.2f} s, {td['vertical_speed_m_s']:.3f} m/s, tilt {td['tilt_deg']:.3f} deg: "
          + ("PASS" if result.passed else "FAIL"))
    fig = result.plot()                                                # a matplotlib Figure
    fig.savefig(out / "landing.png", dpi=90)
    df.to_csv(out / "trace_table.csv")
    step = mp.evaluate(mp.fly(mp.load_scenario("pitch-step")))         # and a pitch step
    print(f"pitch step: overshoot {step.metrics.overshoot_pct:.2f} %, cross-check "
          f"{step.check.sampled_data_max_abs_error_deg:.2g} deg against the sampled-data model")
    step.plot(out)                                                     # pitch.png, error_control.png
    print(f"figures and table in {out}/")


if __name__ == "__main__":
    main()
