"""Ctrl-C held off where it must not land: while a result set is written (so it is written whole),
over a fork (where Python's at-fork handlers would print it as ignored and lose it), over a heavy
import that may be cut short inside a C extension (:func:`import_whole`), and while
numba compiles or loads a law (:class:`HeldWhileLocked`: inside llvmlite's ctypes callbacks it
would be lost too). Standard library only: the compiled laws' toolchain and the sinks both use it."""

from __future__ import annotations

import contextlib
import signal
import threading
from typing import Iterator


class _Held:
    """SIGINT noted instead of raised from :meth:`hold` to :meth:`let_go` (nested pairs count as
    the outermost one), in the main thread."""

    def __init__(self) -> None:
        self.depth, self._previous, self._caught = 0, None, False

    def _note(self, _signum, _frame) -> None:
        self._caught = True

    def hold(self) -> None:
        if self.depth == 0:
            self._caught = False  # before the handler goes in: an interrupt it notes at once is kept
            self._previous = signal.signal(signal.SIGINT, self._note)
        self.depth += 1

    def let_go(self):
        """The handler in place before put back once the outermost hold ends; it is returned
        when an interrupt came meanwhile (to :func:`_deliver` it to), else None."""
        self.depth -= 1
        if self.depth > 0:
            return None
        previous = self._previous
        # the handler goes back before the note is read: an interrupt whose handler runs up to that
        # moment is noted and read here, one after it goes to ``previous`` itself (read first, a
        # note made between the read and the put-back was lost: a campaign ran on to its end)
        signal.signal(signal.SIGINT, previous)
        caught, self._previous, self._caught = self._caught, None, False
        return previous if caught else None


def _deliver(handler) -> None:
    """A held interrupt handed to the handler that was in place before: Python's own raises
    ``KeyboardInterrupt``, an enclosing hold notes it (so it is raised when that one ends), one
    that ignores SIGINT ignores it."""
    if handler is None or handler == signal.SIG_IGN:
        return
    if callable(handler):
        handler(signal.SIGINT, None)
    else:  # SIG_DFL (not Python's handler): what Python's own would do here
        raise KeyboardInterrupt


@contextlib.contextmanager
def deferred_interrupt() -> Iterator[None]:
    """Hold off Ctrl-C (SIGINT) while the block runs (a result set written whole, a fork); an
    interrupt that came meanwhile is handed, when the block ends, to the handler in place before
    (:func:`_deliver`: ``KeyboardInterrupt`` from Python's own; inside another held block, that
    block's, so a fork held inside a result set's writing does not cut the writing short). A no-op
    outside the main thread (where Python cannot install signal handlers)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held = _Held()
    held.hold()
    try:
        yield
    finally:
        handler = held.let_go()
    _deliver(handler)


def import_whole(name: str):
    """The module ``name``, imported with Ctrl-C held off over its import when it is not loaded yet
    (:func:`deferred_interrupt`; the Ctrl-C is raised once the import is done). A ``KeyboardInterrupt``
    inside a C extension's initialisation comes out as ``ImportError: initialization failed``, which
    no Ctrl-C handler catches: a robustness set stopped in python-control's import (matplotlib's
    ``_path``) left no ``robustness.json``."""
    import importlib
    import sys

    module = sys.modules.get(name)
    if module is not None:
        return module
    with deferred_interrupt():
        module = importlib.import_module(name)
    return module


class HeldWhileLocked:
    """Ctrl-C held off, in the main thread, while a lock is held (``acquire``/``release``, nested
    or not), and delivered when it is released (:func:`_deliver`).

    For numba's compiler lock (:mod:`mpbft_mj.compiled`): numba runs part of every compile and
    cache load inside llvmlite's ctypes callbacks, where a ``KeyboardInterrupt`` is printed as
    "Exception ignored" and lost, so the flight goes on as if Ctrl-C had not been pressed."""

    def __init__(self, acquire, release) -> None:
        self._acquire, self._release = acquire, release
        self._held = _Held()

    def acquire(self, *args, **kwargs):
        # the hold begins before the lock is taken and ends after it is given back, so a Ctrl-C can
        # never land between the two and leave the lock held
        main = threading.current_thread() is threading.main_thread()
        if main:
            self._held.hold()
        try:
            return self._acquire(*args, **kwargs)
        except BaseException:
            if main:
                _deliver(self._held.let_go())
            raise

    def release(self) -> None:
        self._release()
        if threading.current_thread() is threading.main_thread() and self._held.depth > 0:
            _deliver(self._held.let_go())
