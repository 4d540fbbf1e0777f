"""mpbft-mj: a virtual flight-test bench for reusable-rocket attitude control.

MuJoCo flies the MJCF rocket; the flight computer (the paper's PID, a state-space law, your own
Python class, or flight software in another process over UDP) decides the commands between its
steps; python-control gives the analytic linear model the run is cross-checked against; the run
is scored against requirements.

In a notebook::

    import mpbft_mj as mp
    sc = mp.load_scenario("landing")                      # a built-in name or a TOML file
    sc = sc.with_values({"wind.enabled": True, "wind.speed_m_s": 6})
    trace = mp.fly(sc)                                    # mpbft_mj.trace.Trace, SI units
    df = trace.to_pandas()                                # every channel, indexed by t_s
    result = mp.evaluate(trace)                           # pitch step, landing or launch
    result.plot()                                         # a matplotlib Figure
    lin = mp.linear_model(sc)                             # python-control: plant, controller, loops

``scripts/notebook_api.py`` runs these steps end to end.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .errors import ConfigError, InertSettingWarning, LinkError, MpbftError, OutputError, RecordingError, SimulationDiverged

if TYPE_CHECKING:
    from .config import (ControllerConfig, Geometry, InitialState, PitchCommand, Scenario, SimOptions, Site, Thresholds,
                         Vehicle)

#: the configuration's classes, imported from :mod:`mpbft_mj.config` when first asked for: importing
#: the package costs almost nothing, so ``mpbft`` starts its command (and its Ctrl-C handling) at once
_CONFIG = ("ControllerConfig", "Geometry", "InitialState", "PitchCommand", "Scenario", "SimOptions", "Site",
           "Thresholds", "Vehicle")


def __getattr__(name: str) -> Any:
    if name in _CONFIG:
        from . import config

        return getattr(config, name)
    raise AttributeError(f"module 'mpbft_mj' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_CONFIG))



def load_scenario(name_or_path: str) -> Scenario:
    """A built-in scenario by name (``"landing"``, see :func:`mpbft_mj.assets.builtin_scenarios`)
    or a scenario file by path."""
    from pathlib import Path

    from .assets import builtin_scenarios, scenario_path
    from .config import Scenario

    if not isinstance(name_or_path, (str, Path)):
        raise ConfigError(f"load_scenario(): expected a scenario name or a file path, got {type(name_or_path).__name__}")
    name_or_path = str(name_or_path)
    if name_or_path in builtin_scenarios():
        return Scenario.from_toml(scenario_path(name_or_path))
    if Path(name_or_path).suffix == ".toml" or Path(name_or_path).exists():
        return Scenario.from_toml(name_or_path)
    raise ConfigError(f"{name_or_path!r} is neither a built-in scenario ({', '.join(builtin_scenarios())}) nor a "
                      "scenario file")


def fly(scenario: Scenario):
    """Fly ``scenario`` once; returns its :class:`~mpbft_mj.trace.Trace` (raises
    :class:`SimulationDiverged`, with the partial trace on ``.trace``, if the flight stops). A
    setting that changes nothing (a field of a disabled table, ...) gives an
    :class:`InertSettingWarning` first."""
    import warnings

    from .config import Scenario
    from .engine import fly as _fly

    if not isinstance(scenario, Scenario):
        raise ConfigError(f"fly(): expected a Scenario (mpbft_mj.load_scenario), got {type(scenario).__name__}")
    for line in scenario.inert_settings():
        warnings.warn(line, InertSettingWarning, stacklevel=2)
    return _fly(scenario)


def evaluate(trace):
    """Score a trace by its mode (pitch step, landing, launch): see :mod:`mpbft_mj.evaluation`."""
    from .evaluation import evaluate as _evaluate
    from .trace import Trace

    if not isinstance(trace, Trace):
        raise ConfigError(f"evaluate(): expected a Trace (from mpbft_mj.fly), got {type(trace).__name__}")
    return _evaluate(trace)


def linear_model(scenario: Scenario):
    """The scenario's linear model as python-control objects: ``plant``, ``controller``, ``loop``,
    ``closed_loop``, ``sampled_closed_loop`` and ``poles`` (those ``mpbft linear`` prints); see
    :class:`mpbft_mj.linear.LinearModel`. For a Python class or an external flight computer, the
    plant alone (the others None)."""
    from .linear import linear_model as _linear_model

    return _linear_model(scenario)


__all__ = [
    "ConfigError", "InertSettingWarning", "LinkError", "MpbftError", "OutputError", "RecordingError",
    "SimulationDiverged",
    "ControllerConfig", "Geometry", "InitialState", "PitchCommand", "Scenario", "SimOptions", "Site",
    "Thresholds", "Vehicle", "__version__", "load_scenario", "fly", "evaluate", "linear_model",
]
__version__ = "0.1.0"
