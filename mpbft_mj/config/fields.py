"""The validation helpers every table uses, the run's size limits, and TOML reading.

Part of :mod:`mpbft_mj.config` (units and sign conventions: its docstring).
"""

from __future__ import annotations

import math
import reprlib
import tomllib
from dataclasses import fields
from pathlib import Path
from typing import Any, Mapping

from ..errors import ConfigError

# --------------------------------------------------------------------------------------------
# validation helpers


#: Largest magnitude any number in a scenario may have. Far beyond every physical value of a
#: vehicle of this class, and far below where the linear model (python-control) or the physics
#: overflow (gains of 1e308 did).
MAX_MAGNITUDE = 1e9
#: Largest run: control samples (1000 s at 1 kHz) and physics steps. Beyond them a run cannot hold
#: its trace in memory or finish in reasonable time; the message names the limit.
MAX_CONTROL_SAMPLES = 1_000_000
MAX_PHYSICS_STEPS = 10_000_000
#: Seeds: numpy's SeedSequence takes any size, but results tables and other tools expect 32 bits.
MAX_SEED = 2**32 - 1
#: the top of the US 1976 standard atmosphere's lower model (mpbft_mj.physics.atmosphere.MAX_ALTITUDE_M), m
MAX_ALTITUDE_MSL_M = 86_000.0

_brief_repr = reprlib.Repr()
_brief_repr.maxlevel, _brief_repr.maxstring, _brief_repr.maxother = 3, 60, 60
_brief_repr.maxlist = _brief_repr.maxdict = _brief_repr.maxtuple = 4


def brief(value: Any) -> str:
    """A short, safe ``repr`` for error messages (deep or huge values are cut, never recursed into)."""
    try:
        return _brief_repr.repr(value)
    except Exception:  # noqa: BLE001 - a repr must never be what fails
        return f"<{type(value).__name__}>"


def _number(owner: str, name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{owner}.{name} = {brief(value)}: expected a number")
    try:
        value = float(value)
    except OverflowError:  # an integer too large for a float
        raise ConfigError(f"{owner}.{name} = {brief(value)}: must be within +/-{MAX_MAGNITUDE:g}") from None
    if not math.isfinite(value):
        raise ConfigError(f"{owner}.{name} = {brief(value)}: must be a finite number")
    if abs(value) > MAX_MAGNITUDE:
        raise ConfigError(f"{owner}.{name} = {brief(value)}: must be within +/-{MAX_MAGNITUDE:g}")
    return value + 0.0  # -0.0 -> 0.0


def _seed(owner: str, name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= MAX_SEED:
        raise ConfigError(f"{owner}.{name} = {brief(value)}: must be an integer within 0..{MAX_SEED}")
    return value


def _flag(owner: str, name: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(f"{owner}.{name} = {brief(value)}: must be true or false")
    return value


def _text(owner: str, name: str, value: Any, *, max_len: int = 200, what: str = "a non-empty printable string") -> str:
    if not isinstance(value, str) or not value.strip() or len(value) > max_len or not value.isprintable():
        raise ConfigError(f"{owner}.{name} = {brief(value)}: must be {what} of at most {max_len} characters")
    return value


def _positive(owner: str, name: str, value: Any) -> float:
    value = _number(owner, name, value)
    if value <= 0.0:
        raise ConfigError(f"{owner}.{name} = {brief(value)}: must be > 0")
    return value


def _non_negative(owner: str, name: str, value: Any) -> float:
    value = _number(owner, name, value)
    if value < 0.0:
        raise ConfigError(f"{owner}.{name} = {brief(value)}: must be >= 0")
    return value


def _choice(owner: str, name: str, value: Any, choices: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in choices:
        raise ConfigError(f"{owner}.{name} = {brief(value)}: must be one of {', '.join(choices)}")
    return value


def _check_fields(obj: Any, rules: Mapping[str, Any]) -> None:
    """Apply ``rules[field](owner, field, value)`` and store the normalised value."""
    owner = getattr(type(obj), "_section", type(obj).__name__)
    for name, rule in rules.items():
        value = getattr(obj, name)
        if value is None and name in getattr(obj, "_optional", ()):
            continue
        object.__setattr__(obj, name, rule(owner, name, value))


def _from_mapping(cls: type, data: Mapping[str, Any], section: str) -> Any:
    """Build ``cls`` from a TOML table whose keys are exactly its field names."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"[{section}] must be a table, got {brief(data)}")
    names = [f.name for f in fields(cls) if not f.name.startswith("_")]
    unknown = sorted(map(str, set(data) - set(names)))
    renamed = getattr(cls, "_renamed", {})
    for key in unknown:
        if key in renamed:
            raise ConfigError(f"[{section}] {key} was renamed: use {renamed[key]}")
    if unknown:
        raise ConfigError(
            f"unknown key(s) {', '.join(map(brief, unknown))} in [{section}]; "
            f"valid keys: {', '.join(names)}"
        )
    return cls(**dict(data))


def _plain(value: Any, table: bool = False) -> Any:
    """A field's value as TOML writes it: tuples as arrays, a pairs field as a table."""
    if table:
        return {k: _plain(v) for k, v in value}
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


def read_toml(path: str | Path, what: str) -> dict[str, Any]:
    """The tables of a TOML file; a missing, unreadable or invalid file is a one-line ConfigError
    naming ``what`` it should have been (``"scenario file"``, ``"campaign file"``, ...)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{what} {str(path)!r} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{what} {str(path)!r} cannot be read: {exc}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{what} {str(path)!r} is not valid TOML: {' '.join(str(exc).split())}") from None
    except RecursionError:
        raise ConfigError(f"{what} {str(path)!r}: nested too deeply to read") from None


# --------------------------------------------------------------------------------------------
# the vehicle


