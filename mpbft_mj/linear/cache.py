"""The cross-check's linear responses and poles, kept between runs so that a flight test of a
scenario seen before needs no python-control at all (importing it takes 1-3 s, more than the
whole flight).

An entry is keyed on everything the responses depend on: the scenario (every field, so any
change is a new entry), the sources of the linear reference (:mod:`.model`, :mod:`.records`, and
the controllers' and servo's matrices), and the versions of python-control, numpy and scipy. It
lives in the user's cache folder (:mod:`mpbft_mj.cache`), one ``.npz`` per scenario, written
atomically. An entry that cannot be read, or whose arrays are not what the key promises, is
ignored (and replaced); nothing here is trusted unchecked. With no writable folder nothing is
kept and every run computes.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import numpy as np

from ..config import Scenario
from .records import LinearResponse, PoleSummary

_SOURCES = ("linear/model.py", "linear/records.py", "gnc/controllers.py", "gnc/servo.py", "gnc/command.py")
_FIELDS = ("t_s", "theta_rad", "q_rad_s", "u_rad")


@dataclass(frozen=True)
class Reference:
    """A scenario's linear reference on its whole sample grid: the sampled-data response, the
    continuous loop's (None where the law is given in discrete time) and the closed-loop poles."""

    sampled: LinearResponse
    continuous: LinearResponse | None
    poles: PoleSummary


def _folder() -> Path | None:
    from ..cache import folder

    return folder("linear")


def key(scenario: Scenario) -> str:
    """The entry's name: a hash of the scenario, the reference's sources and the libraries' versions."""
    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256(json.dumps(scenario.to_dict(), sort_keys=True, default=repr).encode())
    for src in _SOURCES:
        h.update(src.encode())
        h.update((root / src).read_bytes())
    for dist in ("control", "numpy", "scipy"):
        try:
            h.update(f"{dist}={metadata.version(dist)}".encode())
        except metadata.PackageNotFoundError:  # pragma: no cover
            h.update(f"{dist}=?".encode())
    return h.hexdigest()[:32]


def load(scenario: Scenario) -> Reference | None:
    """The scenario's kept reference, or None (none kept, or one that does not check)."""
    where = _folder()
    if where is None:
        return None
    path = where / f"{key(scenario)}.npz"
    try:
        with np.load(path, allow_pickle=False) as z:
            n = scenario.sim.n_samples
            grid = np.arange(n) * scenario.sim.control_period_s
            sampled = _response(z, "sampled", n)
            continuous = _response(z, "continuous", n) if "continuous_t_s" in z.files else None
            if not (np.array_equal(sampled.t_s, grid) and (continuous is None or np.array_equal(continuous.t_s, grid))):
                return None
            poles = z["poles"].astype(complex)
            meta = json.loads(str(z["meta"]))
            summary = PoleSummary(poles=tuple(complex(p) for p in poles), dominant_pole=complex(*meta["dominant"]),
                                  dominant_damping_ratio=float(meta["zeta"]),
                                  dominant_natural_frequency_rad_s=float(meta["wn"]),
                                  least_damped_ratio=float(meta["zeta_min"]),
                                  least_damped_frequency_rad_s=float(meta["wn_min"]), stable=bool(meta["stable"]))
    except (OSError, KeyError, ValueError, TypeError, json.JSONDecodeError, EOFError):
        return None
    return Reference(sampled, continuous, summary)


def _response(z, name: str, n: int) -> LinearResponse:
    arrays = [np.asarray(z[f"{name}_{f}"], dtype=float) for f in _FIELDS]
    if any(a.shape != (n,) for a in arrays) or not all(np.all(np.isfinite(a)) for a in arrays):
        raise ValueError("not this scenario's grid")
    return LinearResponse(*arrays)


def store(scenario: Scenario, ref: Reference) -> None:
    """Keep ``ref`` for the next run of ``scenario`` (quietly nothing where nothing can be written)."""
    where = _folder()
    if where is None:
        return
    data: dict[str, np.ndarray] = {}
    for name, resp in (("sampled", ref.sampled), ("continuous", ref.continuous)):
        if resp is not None:
            for f in _FIELDS:
                data[f"{name}_{f}"] = np.asarray(getattr(resp, f), dtype=float)
    p = ref.poles
    data["poles"] = np.asarray(p.poles, dtype=complex)
    data["meta"] = np.array(json.dumps({"dominant": [p.dominant_pole.real, p.dominant_pole.imag],
                                        "zeta": p.dominant_damping_ratio, "wn": p.dominant_natural_frequency_rad_s,
                                        "zeta_min": p.least_damped_ratio, "wn_min": p.least_damped_frequency_rad_s,
                                        "stable": p.stable}))
    path = where / f"{key(scenario)}.npz"
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            np.savez(f, **data)
        os.replace(tmp, path)
    except OSError:
        tmp.unlink(missing_ok=True)
