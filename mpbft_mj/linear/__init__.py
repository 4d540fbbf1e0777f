"""linear/: the independent linear reference (the paper's Eq. 6-16), against which every flight is
cross-checked. It may import :mod:`mpbft_mj.config` and, of the flight computer, only the pure
numbers :mod:`mpbft_mj.gnc.controllers`, :mod:`mpbft_mj.gnc.servo` and :mod:`mpbft_mj.gnc.command`
derive from the configuration; never MuJoCo, the engine, the physics or a sink.

:mod:`.records` (the results, and which loops have a model: numpy only) is imported with this
package; :mod:`.model` (the loops built with python-control, 1-3 s to import), :mod:`.routh` (the
characteristic polynomial and its Routh table), :mod:`.summary` (``mpbft linear``'s description,
:func:`linear_model`), :mod:`.sampled` (the PID loop's sampled-data model in closed form, for tune's
search) and :mod:`.describing` (limit cycles of the actuator's limits) only when
one of their names is first used, so a flight test whose responses are cached (:mod:`.cache`)
never imports python-control.
"""

from __future__ import annotations

from typing import Any

from .records import (LinearResponse, PoleSummary, has_continuous_loop, has_linear_loop, pole_summary,
                      reference_samples)

__all__ = ["LinearResponse", "PoleSummary", "has_continuous_loop", "has_linear_loop", "pole_summary",
           "reference_samples"]


def __getattr__(name: str) -> Any:
    """A name of :mod:`.model` (python-control's loops), imported on first use, with Ctrl-C held
    off over the import (:func:`mpbft_mj.interrupts.import_whole`: cut short inside one of its C
    extensions, it was an ``ImportError`` no Ctrl-C handler caught)."""
    from ..interrupts import import_whole

    if name in _SUBMODULES:  # the submodules themselves (``from .linear import cache``)
        return import_whole(f"{__name__}.{name}")
    if name.startswith("__"):
        raise AttributeError(name)
    for where in ("model", "summary", "routh"):
        value = getattr(import_whole(f"{__name__}.{where}"), name, _MISSING)
        if value is not _MISSING:
            return value
    raise AttributeError(f"module 'mpbft_mj.linear' has no attribute {name!r}")


_SUBMODULES = ("cache", "describing", "guidance", "model", "records", "routh", "sampled", "summary")
_MISSING = object()
