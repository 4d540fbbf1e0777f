#!/usr/bin/env python3
"""Start FlightGear headless with the mpbft rocket, show a pitched, gimballed vehicle over the pad,
and save a screenshot (and FlightGear's log) for a person to look at.

    .venv/bin/python scripts/flightgear_screenshot.py [--out shot.png] [--pitch-deg 8] [--height-m 25]

Needs: apt-get install flightgear xvfb dbus imagemagick. The image is not kept in git.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from mpbft_mj import Scenario
from mpbft_mj.sinks import fg_harness
from mpbft_mj.sinks.flightgear import FlightGearStream, StreamSample


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="flightgear-screenshot.png")
    p.add_argument("--pitch-deg", type=float, default=8.0)
    p.add_argument("--height-m", type=float, default=25.0, help="CoM height above the pad")
    p.add_argument("--gimbal-rad", type=float, default=0.12)
    p.add_argument("--view-heading-deg", type=float, default=90.0, help="look at the vehicle from its side")
    args = p.parse_args()
    missing = fg_harness.missing_tools()
    if missing:
        print("missing: " + ", ".join(missing), file=sys.stderr)
        return 2
    out = Path(args.out).resolve()
    log = out.with_suffix(".fgfs.log")
    s = Scenario()
    with fg_harness.HeadlessFlightGear(s, log_path=log) as fgh:
        props = fgh.wait_ready(timeout_s=300)
        stream = FlightGearStream(f"127.0.0.1:{fgh.fdm_port}", s, realtime_factor=1.0)
        sample = StreamSample(0.0, math.radians(args.pitch_deg), 0.0, args.height_m, 0.0, 0.0, args.gimbal_rad,
                              s.vehicle.thrust_n)
        props.set("/sim/current-view/view-number", 1)  # helicopter (chase) view
        props.set("/sim/current-view/heading-offset-deg", args.view_heading_deg)
        t0 = time.perf_counter()
        k = 0
        while time.perf_counter() - t0 < 20.0:  # hold the pose while FlightGear renders
            stream.send(StreamSample(k * 0.02, *list(sample.__dict__.values())[1:]))
            k += 1
        pitch, agl = props.get_many("/orientation/pitch-deg", "/position/altitude-agl-ft")
        fgh.screenshot(out)
        stream.close()
        print(f"FlightGear shows pitch {float(pitch):.3f} deg, {float(agl) * 0.3048:.2f} m AGL; screenshot {out}; log {log}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
