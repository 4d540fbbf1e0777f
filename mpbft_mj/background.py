"""Processes forked to work beside the flight (Linux): the cross-check's linear reference, the
trace's CSV text, the figures. Where a fork is not safe or fails, the caller does the work itself:
the same files, the same bits.
"""

from __future__ import annotations

import sys
from typing import Any, Callable

#: where a process with threads (Rerun's, BLAS's) can fork a copy of itself safely: Linux (macOS
#: forbids it in its system libraries; Windows has no fork)
_FORK_SAFE = sys.platform.startswith("linux")


def _forked(target: Callable[..., None], *args: Any) -> Any:
    """A process forked from this one to run ``target(*args)`` beside it (a daemon; it ignores
    Ctrl-C, exits 0 only when ``target`` returned, and skips the interpreter's shutdown: no atexit,
    nothing of the parent's sinks flushed twice); None where forking a process with threads is not
    safe (:data:`_FORK_SAFE`) or no process can be had. Ctrl-C is held over the fork
    (:func:`start_held`)."""
    if not _FORK_SAFE:
        return None
    import multiprocessing

    try:
        child = multiprocessing.get_context("fork").Process(target=_child_main, args=(target, *args), daemon=True)
        start_held(child)
    except (OSError, ValueError):
        return None
    return child


def forked_with_pipe(work: Callable[[Any], None], name: str) -> "tuple[Any, Any] | None":
    """A process forked from this one to serve ``work(pipe)`` beside it (as :func:`_forked`: a
    daemon that ignores Ctrl-C and exits 0 only when ``work`` returned), and this process's end of
    their pipe; None where forking is not safe or no process can be had. The child closes its copy
    of this process's end, so this process closing its own is an end of file there."""
    if not _FORK_SAFE:
        return None
    import multiprocessing

    ctx = multiprocessing.get_context("fork")
    parent, child = ctx.Pipe()
    try:
        process = ctx.Process(target=_child_main, args=(_served, work, child, parent), daemon=True, name=name)
        start_held(process)
    except (OSError, ValueError):
        return None
    child.close()
    return process, parent


def _served(work: Callable[[Any], None], pipe: Any, parents_end: Any) -> None:
    parents_end.close()  # (this copy of it)
    work(pipe)


def start_held(process: Any) -> None:
    """``process.start()`` with Ctrl-C held over the fork (:func:`mpbft_mj.interrupts.deferred_interrupt`):
    one that came inside Python's at-fork handlers (the logging module's lock) would be printed as
    "Exception ignored" with a traceback, and lost; held, it is raised here once the child runs."""
    from .interrupts import deferred_interrupt

    with deferred_interrupt():
        process.start()


def _child_main(target: Callable[..., None], *args: Any) -> None:
    import gc
    import os
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # one task, then the process is gone: no cyclic collections (each would walk every object
    # inherited from the parent and every one its imports make, 120-180 ms apiece here)
    gc.disable()
    try:
        target(*args)
    except BaseException:
        os._exit(1)
    os._exit(0)
