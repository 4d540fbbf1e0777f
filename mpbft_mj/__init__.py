"""mpbft-mj: a virtual flight-test bench for reusable-rocket attitude control.

MuJoCo flies the MJCF rocket, the PID runs in MuJoCo's control callback, python-control gives the
analytic linear model the run is cross-checked against, and the run is scored against requirements.
"""

from .errors import ConfigError, MpbftError, OutputError, RecordingError, SimulationDiverged
from .params import (
    ControllerConfig,
    Geometry,
    InitialState,
    PitchCommand,
    Scenario,
    SimOptions,
    Site,
    Thresholds,
    Vehicle,
)

__all__ = [
    "ConfigError", "MpbftError", "OutputError", "RecordingError", "SimulationDiverged",
    "ControllerConfig", "Geometry", "InitialState", "PitchCommand", "Scenario", "SimOptions", "Site",
    "Thresholds", "Vehicle", "__version__",
]
__version__ = "0.1.0"
