#!/usr/bin/env python3
"""The paper's Table 2 claims beside this simulation of the paper's own model and gains.

    .venv/bin/python scripts/paper_reproduction.py

Same as `mpbft paper`. The claims are quoted as claims; every other number is computed.
"""

from __future__ import annotations

from mpbft_mj import Scenario
from mpbft_mj.evaluation.pitch_step import evaluate
from mpbft_mj.sinks.paper import format_table2
from mpbft_mj.engine import fly


def main() -> None:
    result = evaluate(fly(Scenario(name="paper-nominal")))
    print(format_table2(result))


if __name__ == "__main__":
    main()
