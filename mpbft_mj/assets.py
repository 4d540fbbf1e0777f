"""The one place that knows where the package's assets (MJCF, scenarios, FlightGear model) live.

In a checkout (or an editable install) they are the repository's top-level ``assets/``; an
installed wheel carries the same files as ``mpbft_mj/_assets`` (see ``pyproject.toml``).
"""

from __future__ import annotations

from pathlib import Path

from .errors import ConfigError

_PACKAGE = Path(__file__).resolve().parent
_CHECKOUT = _PACKAGE.parent / "assets"
_INSTALLED = _PACKAGE / "_assets"
# The checkout's folder wins when this module is imported from a checkout (it is the one being
# edited); otherwise the copy inside the installed package.
_ROOT = _CHECKOUT if (_CHECKOUT / "scene.xml").is_file() else _INSTALLED


def assets_dir() -> Path:
    """The assets folder: the checkout's ``assets/``, or the installed package's copy."""
    return _ROOT


def asset_path(*parts: str) -> Path:
    """Path of an asset, e.g. ``asset_path("scene.xml")``; raises if it does not exist."""
    path = _ROOT.joinpath(*parts)
    if not path.exists():
        raise ConfigError(f"asset {'/'.join(parts)!r} not found under {str(_ROOT)!r} (a broken install: "
                          "reinstall mpbft-mj)")
    return path


def scenario_path(name: str) -> Path:
    """A built-in scenario by name (``assets/scenarios/NAME.toml``)."""
    if not isinstance(name, str) or not name or "/" in name or "\\" in name or name.startswith("."):
        raise ConfigError(f"unknown scenario {name!r}; built-in scenarios: {', '.join(builtin_scenarios())}")
    path = _ROOT / "scenarios" / f"{name}.toml"
    if not path.is_file():
        raise ConfigError(f"unknown scenario {name!r}; built-in scenarios: {', '.join(builtin_scenarios())}")
    return path


def builtin_scenarios() -> list[str]:
    """Names of the built-in scenarios."""
    return sorted(p.stem for p in (_ROOT / "scenarios").glob("*.toml"))
