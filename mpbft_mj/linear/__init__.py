"""linear/: the independent linear reference (the paper's Eq. 6-16), against which every flight is
cross-checked. It may import ``params``, ``controllers`` and ``gnc.servo`` (numbers of the
configuration); never MuJoCo, the engine, the physics or a sink.

:mod:`.records` (the results, and which loops have a model: numpy only) is imported with this
package; :mod:`.model` (the loops built with python-control, 1-3 s to import) only when one of
its names is first used, so a flight test whose responses are cached (:mod:`.cache`) never
imports python-control.
"""

from __future__ import annotations

from typing import Any

from .records import (LinearResponse, PoleSummary, has_continuous_loop, has_linear_loop, pole_summary,
                      reference_samples)

__all__ = ["LinearResponse", "PoleSummary", "has_continuous_loop", "has_linear_loop", "pole_summary",
           "reference_samples"]


def __getattr__(name: str) -> Any:
    """A name of :mod:`.model` (python-control's loops), imported on first use."""
    import importlib

    if name in ("cache", "model", "records"):  # the submodules themselves (``from .linear import cache``)
        return importlib.import_module(f"{__name__}.{name}")
    if name.startswith("__"):
        raise AttributeError(name)

    model = importlib.import_module(__name__ + ".model")
    try:
        return getattr(model, name)
    except AttributeError:
        raise AttributeError(f"module 'mpbft_mj.linear' has no attribute {name!r}") from None
