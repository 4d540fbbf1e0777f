"""What every result has in common: :class:`Result`, the base of the pitch step's
:class:`~mpbft_mj.evaluation.pitch_step.FlightTestResult` and the landing's and launch's
:class:`~mpbft_mj.evaluation.vertical.VerticalResult`, and the software versions every result's
JSON carries.
"""

from __future__ import annotations

import platform
from importlib import metadata
from pathlib import Path
from typing import Any


class Result:
    """A scored flight, whatever its mode.

    Attributes:
        trace: the flight (:class:`~mpbft_mj.trace.Trace`), with its scenario.
        passed: whether it met every requirement of its mode (pitch step: every metric's threshold
            and the gimbal limit; landing: the touchdown limits; launch: lift-off and the pitch-over).
    """

    trace: Any
    passed: bool

    @property
    def scenario(self) -> Any:
        """The scenario that flew (:class:`~mpbft_mj.config.Scenario`)."""
        return self.trace.scenario

    def to_json(self) -> dict[str, Any]:
        """Everything the result says, as ``metrics.json`` holds it."""
        raise NotImplementedError

    def plot(self, out_dir: Path | str | None = None) -> Any:
        """The result's main figure (a matplotlib Figure); with ``out_dir``, written there."""
        raise NotImplementedError


def software_versions() -> dict[str, str]:
    """The versions of Python and of the packages that produced a result."""
    out = {"python": platform.python_version()}
    for dist in ("mpbft-mj", "mujoco", "control", "numpy", "scipy", "rerun-sdk", "fluids", "numba"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out
