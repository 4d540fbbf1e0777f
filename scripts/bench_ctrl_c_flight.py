"""Ctrl-C inside a compiled flight, timed: a long windy flight (actuator, sensor, light
turbulence) is interrupted with SIGINT at a random moment, and the time until the run loop raises
``KeyboardInterrupt`` is measured (MuJoCo steps in chunks of about 50 ms of wall time; Python sees
the signal when a chunk returns). The issue's target: within 0.2 s.

    python scripts/bench_ctrl_c_flight.py            # 15 interrupts
    python scripts/bench_ctrl_c_flight.py --n 50

Wall-clock figures: run it on an idle machine; no test asserts them.
"""

from __future__ import annotations

import argparse
import random
import signal
import statistics
import threading
import time

import mpbft_mj as mp
from mpbft_mj.engine import Flight

WINDY = {"wind.enabled": True, "wind.speed_m_s": 5.0, "wind.turbulence": "light", "actuator.enabled": True,
         "sensor.enabled": True}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=15, help="interrupts to time")
    args = ap.parse_args()
    s = mp.load_scenario("pitch-step").with_values({**WINDY, "simulation.duration_s": 200.0})
    Flight(s.with_values({"simulation.duration_s": 2.0})).run()  # compiled and loaded before timing
    latencies = []
    for _ in range(args.n):
        sent = [0.0]

        def fire() -> None:
            time.sleep(0.3 + random.random() * 0.5)
            sent[0] = time.perf_counter()
            signal.pthread_kill(threading.main_thread().ident, signal.SIGINT)

        threading.Thread(target=fire, daemon=True).start()
        try:
            Flight(s).run()
        except KeyboardInterrupt:
            latencies.append(time.perf_counter() - sent[0])
    print(f"{len(latencies)} interrupts: SIGINT to KeyboardInterrupt median {statistics.median(latencies) * 1e3:.1f} ms, "
          f"max {max(latencies) * 1e3:.1f} ms (target: 200 ms)")


if __name__ == "__main__":
    main()
