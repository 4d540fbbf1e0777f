"""Where the package keeps what it can compute again: a folder of the user's own, never beside the
installed package (a wheel may be installed read-only). No heavy import here.

``$XDG_CACHE_HOME/mpbft-mj``, else ``~/.cache/mpbft-mj``, else the temporary folder's
``mpbft-mj-<uid>``: the first one this process can write in. The compiled laws keep their numba
cache under it (:mod:`mpbft_mj.compiled`), the cross-check its linear responses
(:mod:`mpbft_mj.linear_cache`). Everything in it is checked before use and rebuilt when it does
not check, so deleting it is always safe.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".probe-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
        return True
    except OSError:
        return False


def candidates(extra: Path | None = None) -> list[Path]:
    """The folders tried, in order (``extra`` first when given)."""
    bases = [extra] if extra is not None else []
    xdg = os.environ.get("XDG_CACHE_HOME")
    bases += [Path(xdg) / "mpbft-mj"] if xdg else []
    bases += [Path.home() / ".cache" / "mpbft-mj",
              Path(tempfile.gettempdir()) / f"mpbft-mj-{getattr(os, 'getuid', lambda: 0)()}"]
    return bases


def folder(name: str, *, extra: Path | None = None) -> Path | None:
    """A writable folder ``name`` under the first usable cache root, made if missing (None: no
    folder can be written anywhere; the caller then keeps nothing)."""
    for base in candidates(extra):
        path = base / name
        if _writable(path):
            return path
    return None
