"""The compiled laws' toolchain: numba, its cache, and raw-memory views (no MuJoCo here).

Every law that runs inside MuJoCo's callbacks is an ``@njit`` function (:func:`law`), compiled
once and cached on disk. The cache lives in a folder of the user's own (``$NUMBA_CACHE_DIR``, else
``$XDG_CACHE_HOME/mpbft-mj``, else ``~/.cache/mpbft-mj``, else the temporary folder), never beside
the installed package, so a wheel installed read-only works. The folder's name carries a hash of
the compiled modules' sources, so code that changed (a law, a layout of the arrays it reads) is
compiled again instead of loading an old build: numba by itself checks only each function's own
file. A damaged cache file is numba's to reject; it then compiles again.

Compiled code reaches the arrays it works on through their addresses: :func:`f64` and :func:`i64`
view ``n`` numbers at an address as an array (the callbacks receive only MuJoCo's ``mjModel*``
and ``mjData*``; everything else is found through the data's ``userdata``, see
:mod:`mpbft_mj.physics.abi`).
"""

from __future__ import annotations

import hashlib
import os
import sys
import tempfile
from pathlib import Path

#: the modules holding compiled code, and the tables it is generated from (their sources' hash
#: names the cache folder: a change in any of them compiles every law again)
_COMPILED_SOURCES = ("compiled.py", "trace.py", "gnc/laws.py", "gnc/devices.py", "gnc/computer.py", "physics/air.py",
                     "physics/forces.py", "physics/plant.py", "physics/planar.py", "physics/six.py")
#: the file in the cache folder that says every law compiled there once (the next run loads them)
_READY = "compiled.ok"


def _sources_hash() -> str:
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for entry in _COMPILED_SOURCES:
        h.update(entry.encode())
        h.update((root / entry).read_bytes())
    return h.hexdigest()[:16]


def _cache_dir() -> Path:
    import platform

    tag = f"py{sys.version_info[0]}{sys.version_info[1]}-{platform.machine()}-{_sources_hash()}"
    if os.environ.get("MPBFT_NUMBA_CACHE_DIR"):
        return Path(os.environ["MPBFT_NUMBA_CACHE_DIR"])
    user = os.environ.get("NUMBA_CACHE_DIR")
    bases = [Path(user) / "mpbft-mj"] if user else []
    xdg = os.environ.get("XDG_CACHE_HOME")
    bases += [Path(xdg) / "mpbft-mj"] if xdg else []
    bases += [Path.home() / ".cache" / "mpbft-mj", Path(tempfile.gettempdir()) / f"mpbft-mj-{getattr(os, 'getuid', lambda: 0)()}"]
    for base in bases:
        folder = base / tag
        try:
            folder.mkdir(parents=True, exist_ok=True)
            probe = folder / f".probe-{os.getpid()}"
            probe.write_bytes(b"")
            probe.unlink()
            return folder
        except OSError:
            continue
    return Path(tempfile.mkdtemp(prefix="mpbft-mj-numba-"))  # nowhere lasting: compile each run


CACHE_DIR = _cache_dir()
# numba reads its cache folder from the environment when it is first imported
os.environ["MPBFT_NUMBA_CACHE_DIR"] = str(CACHE_DIR)
os.environ["NUMBA_CACHE_DIR"] = str(CACHE_DIR)

import numba  # noqa: E402 - after the cache folder is set
from numba import types  # noqa: E402
from numba.extending import intrinsic  # noqa: E402

if Path(numba.config.CACHE_DIR) != CACHE_DIR:  # numba was imported before us: point it here all the same
    numba.config.CACHE_DIR = str(CACHE_DIR)


def law(fn=None, **options):
    """``@law``: a compiled law, ``numba.njit(cache=True, nogil=True, error_model="numpy")``;
    callable from Python and from the other laws and MuJoCo's callbacks alike (the one
    implementation). A division by zero gives IEEE's inf or NaN, as numpy does: compiled code inside
    a callback cannot raise."""
    opts = {"cache": True, "nogil": True, "error_model": "numpy", **options}
    return numba.njit(**opts) if fn is None else numba.njit(**opts)(fn)


@intrinsic
def _as_f64_pointer(typingctx, address):
    sig = types.CPointer(types.float64)(types.intp)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.float64)))

    return sig, codegen


@intrinsic
def _as_i64_pointer(typingctx, address):
    sig = types.CPointer(types.int64)(types.intp)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.int64)))

    return sig, codegen


@intrinsic
def _as_i32_pointer(typingctx, address):
    sig = types.CPointer(types.int32)(types.intp)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.int32)))

    return sig, codegen


@intrinsic
def call_model_data(typingctx, function, model, data):
    """Call the C function at address ``function`` as ``void f(const mjModel* m, mjData* d)`` (a
    MuJoCo API function; the addresses are integers, so the compiled code caches)."""
    sig = types.void(types.intp, types.intp, types.intp)

    def codegen(context, builder, signature, args):
        from llvmlite import ir

        fn, m, d = args
        voidptr = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [voidptr, voidptr])
        builder.call(builder.inttoptr(fn, fnty.as_pointer()), [builder.inttoptr(m, voidptr), builder.inttoptr(d, voidptr)])
        return context.get_dummy_value()

    return sig, codegen


@numba.njit(inline="always", cache=True)
def f64(address, n):
    """The ``n`` float64 numbers at ``address`` as a 1-D array (a view, no copy)."""
    return numba.carray(_as_f64_pointer(address), (n,))


@numba.njit(inline="always", cache=True)
def f64_2d(address, rows, cols):
    """``rows x cols`` float64 numbers at ``address``, row-major, as a 2-D array view."""
    return numba.carray(_as_f64_pointer(address), (rows, cols))


@numba.njit(inline="always", cache=True)
def i64(address, n):
    """The ``n`` int64 numbers at ``address`` as a 1-D array view."""
    return numba.carray(_as_i64_pointer(address), (n,))


@numba.njit(inline="always", cache=True)
def i32(address, n):
    """The ``n`` int32 numbers at ``address`` as a 1-D array view (MuJoCo's ``int`` arrays)."""
    return numba.carray(_as_i32_pointer(address), (n,))


def first_compile() -> bool:
    """Whether the laws have not been compiled into this cache folder yet (the first run after an
    install or a change: it takes a while, and a terminal is told so)."""
    return not (CACHE_DIR / _READY).exists()


def mark_compiled() -> None:
    """Record that every law compiled into the cache folder (the next run loads them)."""
    try:
        (CACHE_DIR / _READY).write_text(numba.__version__ + "\n")
    except OSError:
        pass


def layout(name: str, fields: "tuple[str, ...]"):
    """A declared table of names as a named tuple of their indices, ``0 .. len - 1``: the one
    place a compiled array's columns are defined (compiled code reads ``L.field`` as a constant)."""
    from collections import namedtuple

    if len(set(fields)) != len(fields):
        raise ValueError(f"{name}: duplicate field names")  # pragma: no cover - a table must never ship so
    return namedtuple(name, fields)(*range(len(fields)))
