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

import contextlib
import hashlib
import os
import sys
import tempfile
from pathlib import Path

#: the modules holding compiled code, and the tables it is generated from (their sources' hash
#: names the cache folder: a change in any of them compiles every law again)
_COMPILED_SOURCES = ("compiled.py", "trace.py", "gnc/laws.py", "gnc/devices.py", "gnc/guidance.py", "gnc/computer.py",
                     "physics/air.py", "physics/forces.py", "physics/plant.py", "physics/mass.py", "physics/contact.py",
                     "physics/sampling.py", "physics/callbacks.py", "physics/planar.py", "physics/six.py")


def _sources_hash() -> str:
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for entry in _COMPILED_SOURCES:
        h.update(entry.encode())
        h.update((root / entry).read_bytes())
    return h.hexdigest()[:16]


def _versions_hash() -> str:
    """A hash of the numba, llvmlite, numpy and mujoco versions installed (read from their metadata:
    nothing is imported): another version compiles into a folder of its own."""
    from importlib import metadata

    parts = []
    for dist in ("numba", "llvmlite", "numpy", "mujoco"):
        try:
            parts.append(f"{dist}={metadata.version(dist)}")
        except metadata.PackageNotFoundError:  # pragma: no cover - a broken install
            parts.append(f"{dist}=?")
    return hashlib.sha256(";".join(parts).encode()).hexdigest()[:8]


def _cache_dir() -> Path:
    import platform

    from .cache import folder

    tag = f"py{sys.version_info[0]}{sys.version_info[1]}-{platform.machine()}-{_sources_hash()}-{_versions_hash()}"
    if os.environ.get("MPBFT_NUMBA_CACHE_DIR"):
        return Path(os.environ["MPBFT_NUMBA_CACHE_DIR"])
    user = os.environ.get("NUMBA_CACHE_DIR")
    found = folder(f"numba/{tag}", extra=Path(user) / "mpbft-mj" if user else None)
    return found if found is not None else Path(tempfile.mkdtemp(prefix="mpbft-mj-numba-"))  # nowhere lasting


CACHE_DIR = _cache_dir()
# numba reads its cache folder from the environment when it is first imported
os.environ["MPBFT_NUMBA_CACHE_DIR"] = str(CACHE_DIR)
os.environ["NUMBA_CACHE_DIR"] = str(CACHE_DIR)

import numba  # noqa: E402 - after the cache folder is set
from numba import types  # noqa: E402
from numba.extending import intrinsic, lower_builtin, type_callable  # noqa: E402

if Path(numba.config.CACHE_DIR) != CACHE_DIR:  # numba was imported before us: point it here all the same
    numba.config.CACHE_DIR = str(CACHE_DIR)


def _hold_ctrl_c_while_compiling() -> None:
    """Every numba compile and cache load holds numba's compiler lock; while the main thread holds
    it, Ctrl-C is held off and delivered when it is released
    (:class:`mpbft_mj.interrupts.HeldWhileLocked`: raised inside llvmlite's ctypes callbacks it
    would be printed as ignored and lost). The long first compiles run in forked children
    (:func:`_build_once`), so the lock is held here for a load's milliseconds, or the fraction of
    a second a helper called from Python takes to compile the first time. A numba without that
    lock (another version) is left as it is."""
    from numba.core import compiler_lock

    from .interrupts import HeldWhileLocked

    lock = getattr(compiler_lock, "global_compiler_lock", None)
    if lock is None or getattr(lock, "_mpbft_held", False) or not (hasattr(lock, "acquire") and hasattr(lock, "release")):
        return
    held = HeldWhileLocked(lock.acquire, lock.release)
    lock.acquire, lock.release, lock._mpbft_held = held.acquire, held.release, True


_hold_ctrl_c_while_compiling()


def law(fn=None, **options):
    """``@law``: a compiled law, ``numba.njit(cache=True, nogil=True, error_model="numpy",
    no_cfunc_wrapper=True)``; callable from Python and from the other laws and MuJoCo's callbacks
    alike (the one implementation). A division by zero gives IEEE's inf or NaN, as numpy does:
    compiled code inside a callback cannot raise. A law is called, never passed as a first-class
    function value, so it needs no C-callable twin (numba's cfunc wrapper, which would add about a
    twentieth to the first compile)."""
    opts = {"cache": True, "nogil": True, "error_model": "numpy", "no_cfunc_wrapper": True, **options}
    return numba.njit(**opts) if fn is None else numba.njit(**opts)(fn)


def _pointer_cast(element):
    """A compiled cast of an integer address to a pointer to ``element`` numbers (an intrinsic:
    ``inttoptr`` in the caller's code, no call)."""

    @intrinsic
    def as_pointer(typingctx, address):
        sig = types.CPointer(element)(types.intp)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], context.get_value_type(types.CPointer(element)))

        return sig, codegen

    return as_pointer


_as_f64_pointer = _pointer_cast(types.float64)
_as_i64_pointer = _pointer_cast(types.int64)
_as_i32_pointer = _pointer_cast(types.int32)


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


@numba.njit(inline="always", cache=True, no_cfunc_wrapper=True)
def f64(address, n):
    """The ``n`` float64 numbers at ``address`` as a 1-D array (a view, no copy)."""
    return numba.carray(_as_f64_pointer(address), (n,))


@numba.njit(inline="always", cache=True, no_cfunc_wrapper=True)
def f64_2d(address, rows, cols):
    """``rows x cols`` float64 numbers at ``address``, row-major, as a 2-D array view."""
    return numba.carray(_as_f64_pointer(address), (rows, cols))


@numba.njit(inline="always", cache=True, no_cfunc_wrapper=True)
def f64_3d(address, a, b, c):
    """``a x b x c`` float64 numbers at ``address``, row-major, as a 3-D array view (built with its
    shape, never by ``reshape``, which costs 25 ns a call where a view costs 1)."""
    return numba.carray(_as_f64_pointer(address), (a, b, c))


@numba.njit(inline="always", cache=True, no_cfunc_wrapper=True)
def f64_4d(address, a, b, c, e):
    """``a x b x c x e`` float64 numbers at ``address``, row-major, as a 4-D array view."""
    return numba.carray(_as_f64_pointer(address), (a, b, c, e))


@numba.njit(inline="always", cache=True, no_cfunc_wrapper=True)
def i64_2d(address, rows, cols):
    """``rows x cols`` int64 numbers at ``address``, row-major, as a 2-D array view."""
    return numba.carray(_as_i64_pointer(address), (rows, cols))


@numba.njit(inline="always", cache=True, no_cfunc_wrapper=True)
def i64(address, n):
    """The ``n`` int64 numbers at ``address`` as a 1-D array view."""
    return numba.carray(_as_i64_pointer(address), (n,))


@numba.njit(inline="always", cache=True, no_cfunc_wrapper=True)
def i32(address, n):
    """The ``n`` int32 numbers at ``address`` as a 1-D array view (MuJoCo's ``int`` arrays)."""
    return numba.carray(_as_i32_pointer(address), (n,))


def build_once(kind: str, jobs: "tuple", ahead: "tuple" = ()) -> tuple:
    """:func:`_build_once`, with a cache that cannot be loaded emptied and the laws compiled again
    (numba unpickles its cache files: a damaged one is never trusted), and a numba that cannot
    compile them refused in one line (:class:`~mpbft_mj.errors.CompiledLawsError`)."""
    from .errors import CompiledLawsError

    with collector_paused():
        try:
            return _build_once(kind, jobs, ahead)
        except (KeyboardInterrupt, CompiledLawsError):
            raise
        except Exception as exc:  # noqa: BLE001 - numba's errors are many; each is this one problem
            failure: Exception = exc
        if _clear_cache():
            try:
                return _build_once(kind, jobs, ahead)
            except (KeyboardInterrupt, CompiledLawsError):
                raise
            except Exception as exc:  # noqa: BLE001
                failure = exc
    first = " ".join(str(failure).split())[:300]
    raise CompiledLawsError(f"numba {numba.__version__} could not compile the flight laws ({type(failure).__name__}: "
                            f"{first}); this mpbft-mj is tested with numba 0.68") from None


@contextlib.contextmanager
def collector_paused():
    """Python's cyclic garbage collector paused over a burst of long-lived objects (numba's
    registries and the cached laws as they load: tens of thousands, none of them garbage), which
    are then frozen (``gc.freeze``: later full collections pass them by). A full collection walks
    every object the collector tracks; in the middle of the load one took 120-200 ms here."""
    import gc

    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        gc.freeze()
        if enabled:
            gc.enable()


def _clear_cache() -> bool:
    """Empty the cache folder (its files could not be loaded: numba unpickles what it finds there);
    True when there was something to remove."""
    import shutil

    entries = list(CACHE_DIR.iterdir()) if CACHE_DIR.is_dir() else []
    for entry in entries:
        try:
            shutil.rmtree(entry) if entry.is_dir() else entry.unlink()
        except OSError:
            pass
    return bool(entries)


def _build_once(kind: str, jobs: "tuple", ahead: "tuple" = ()) -> tuple:
    """Build a vehicle kind's compiled callbacks (``jobs``: zero-argument functions, each returning
    one) and return them. The first time in a cache folder (no ``built-<kind>.ok`` there) a
    terminal is told so, and every job compiles in a forked process of its own (two cores: about
    half the wait) while this one waits, where Ctrl-C stops it at once (the children are killed;
    numba writes each cache file whole, so none is left half written); once they are done each
    job loads from the cache here. ``ahead[j]``, where given (a zero-argument function or None),
    runs before job ``j`` in its child only: a part of another job's laws compiled there first, to
    share the compiling out (this process never runs it: loading it would only cost time). A child
    that fails only costs the time: its job then compiles here. Where nothing can be forked, the
    jobs compile here.

    Processes that start at once on an empty cache (a test run's workers, a campaign's) build one
    at a time (:func:`_build_lock`): the first compiles, the others wait for it, then load what it
    built instead of compiling the same laws beside it on the same cores."""
    import sys

    where = hashlib.sha256(str(Path(__file__).resolve().parent).encode()).hexdigest()[:8]  # numba keys on the path
    marker = CACHE_DIR / f"built-{kind}-{where}.ok"
    first = not marker.exists()
    lock = -1
    if first and sys.stderr.isatty():
        what = {"planar": "the planar vehicle's", "six": "the 6-DOF vehicle's"}.get(kind, kind)
        print(f"compiling the flight laws, first run only ({what}, under a minute)", file=sys.stderr, flush=True)
    try:
        if first:
            lock = _build_lock(CACHE_DIR / f"build-{kind}-{where}.lock")
            first = not marker.exists()  # another process built it while this one waited
        children = []
        if first and hasattr(os, "fork"):
            befores = tuple(ahead) + (None,) * (len(jobs) - len(ahead))
            children = [pid for pid in (_fork_job(job, before) for job, before in zip(jobs, befores)) if pid]
        _wait_for(children)
        results = [job() for job in jobs]
        if first:
            try:
                marker.write_text(numba.__version__ + "\n")
            except OSError:
                pass
    finally:
        if lock >= 0:
            os.close(lock)  # releases the lock
    return tuple(results)


#: how long a build waits for another process's build before it compiles beside it (s): a build
#: takes 10-25 s here; a holder that stopped (Ctrl-Z) must not make every later command hang
BUILD_WAIT_S = 120.0


def _build_lock(path: Path, wait_s: float = BUILD_WAIT_S) -> int:
    """Wait for, and take, the exclusive lock on ``path`` (``flock``: the system releases it when
    its holder exits, however it ends, so no lock is ever left stale) and return its descriptor;
    -1 where locks cannot be taken, or after ``wait_s`` seconds of waiting: the build then goes on
    without one, as if it were alone. Ctrl-C stops the wait."""
    import time

    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        return -1
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError:
        return -1
    deadline = time.monotonic() + wait_s
    try:
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                return fd
            except BlockingIOError:  # held by another process's build
                if time.monotonic() >= deadline:
                    break
                time.sleep(0.05)
    except OSError:
        pass
    except BaseException:
        os.close(fd)
        raise
    os.close(fd)
    return -1


def _wait_for(children: "list[int]") -> None:
    """Wait for the compiling children; on Ctrl-C (or any error) kill them first, then raise."""
    import signal

    try:
        for pid in children:
            try:
                os.waitpid(pid, 0)
            except ChildProcessError:  # pragma: no cover - reaped elsewhere
                pass
    except BaseException:
        for pid in children:
            try:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
            except (ProcessLookupError, ChildProcessError):
                pass
        raise


def _fork_job(job, before=None) -> int:
    """Run ``before`` (unless None), then ``job``, in a forked child that exits right after (0:
    could not fork). Ctrl-C is held over the fork (:func:`mpbft_mj.interrupts.deferred_interrupt`):
    one that came inside Python's at-fork handlers would be printed as ignored and lost; held, it
    is raised here once the child runs."""
    from .interrupts import deferred_interrupt

    with deferred_interrupt():
        try:
            pid = os.fork()
        except OSError:
            return 0
        if pid == 0:  # the child: compile into the cache, then leave without running any cleanup of the parent's
            code = 1
            try:
                import gc
                import signal

                signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
                # numba's compiler leaves cycles by the thousand, and each full collection walks
                # every object the imports made: with none, a compile takes 0.85-0.91x the time
                # and about 110 MB more, freed as the child exits
                gc.disable()
                if before is not None:
                    before()
                job()
                code = 0
            finally:
                os._exit(code)
    return pid


def layout(name: str, fields: "tuple[str, ...]"):
    """A declared table of names as an ``IntEnum`` of their indices, ``0 .. len - 1``: the one
    place a compiled array's columns are defined. Compiled code reads ``L.field`` as a constant and
    ``len(L)`` as the table's width; ``L._fields`` is the names in order. (An enum, not a named
    tuple: numba types each attribute of a named tuple anew, four times slower to compile.)"""
    import enum

    if len(set(fields)) != len(fields):
        raise ValueError(f"{name}: duplicate field names")  # pragma: no cover - a table must never ship so
    table = enum.IntEnum(name, {f: i for i, f in enumerate(fields)}, module=__name__)
    table._fields = tuple(fields)
    return table


@type_callable(len)
def _type_layout_len(context):
    """``len(L)`` of a :func:`layout` in compiled code is an integer (typed here, lowered by
    :func:`_layout_len`: a constant, with no function compiled per table as an ``overload`` would)."""

    def typer(table):
        if isinstance(table, types.IntEnumClass):
            return types.intp
        return None

    return typer


@lower_builtin(len, types.IntEnumClass)
def _layout_len(context, builder, signature, args):
    """``len(L)`` of a :func:`layout`: its width, a constant in the caller's code."""
    return context.get_constant(types.intp, len(signature.args[0].instance_class))
