"""The one place that knows where the package's assets (MJCF, scenarios, FlightGear model) live."""

from __future__ import annotations

from pathlib import Path

from .errors import ConfigError

_ROOT = Path(__file__).resolve().parent.parent / "assets"


def assets_dir() -> Path:
    """The ``assets/`` folder shipped with the repository."""
    return _ROOT


def asset_path(*parts: str) -> Path:
    """Path of an asset, e.g. ``asset_path("scene.xml")``; raises if it does not exist."""
    path = _ROOT.joinpath(*parts)
    if not path.exists():
        raise ConfigError(f"asset {'/'.join(parts)!r} not found under {str(_ROOT)!r}")
    return path


def scenario_path(name: str) -> Path:
    """A built-in scenario by name (``assets/scenarios/NAME.toml``)."""
    folder = _ROOT / "scenarios"
    path = folder / f"{name}.toml"
    if not path.exists():
        known = sorted(p.stem for p in folder.glob("*.toml"))
        raise ConfigError(f"unknown scenario {name!r}; built-in scenarios: {', '.join(known)}")
    return path
