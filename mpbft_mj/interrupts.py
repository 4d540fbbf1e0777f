"""Ctrl-C held off where it must not land: while a result set is written (so it is written whole),
over a fork (where Python's at-fork handlers would print it as ignored and lose it), and while
numba compiles or loads a law (:class:`HeldWhileLocked`: inside llvmlite's ctypes callbacks it
would be lost too). Standard library only: the compiled laws' toolchain and the sinks both use it."""

from __future__ import annotations

import contextlib
import signal
import threading
from typing import Iterator


@contextlib.contextmanager
def deferred_interrupt() -> Iterator[None]:
    """Hold off Ctrl-C (SIGINT) while the block runs (a result set written whole, a fork); an
    interrupt that came meanwhile is raised as ``KeyboardInterrupt`` when the block ends. A no-op
    outside the main thread (where Python cannot install signal handlers)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, _frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught:
        raise KeyboardInterrupt



class HeldWhileLocked:
    """Ctrl-C held off, in the main thread, while a lock is held (``acquire``/``release``, nested
    or not), and delivered when it is released: to the SIGINT handler that was in place before
    (Python's own raises ``KeyboardInterrupt``; one that ignores it, or notes it, does so then).

    For numba's compiler lock (:mod:`mpbft_mj.compiled`): numba runs part of every compile and
    cache load inside llvmlite's ctypes callbacks, where a ``KeyboardInterrupt`` is printed as
    "Exception ignored" and lost, so the flight goes on as if Ctrl-C had not been pressed."""

    def __init__(self, acquire, release) -> None:
        self._acquire, self._release = acquire, release
        self._depth, self._previous, self._caught = 0, None, False

    def _note(self, _signum, _frame) -> None:
        self._caught = True

    def acquire(self, *args, **kwargs):
        # the handler goes in before the lock is taken and comes out after it is given back, so a
        # Ctrl-C can never land between the two and leave the lock held
        main = threading.current_thread() is threading.main_thread()
        if main:
            if self._depth == 0:
                self._previous, self._caught = signal.signal(signal.SIGINT, self._note), False
            self._depth += 1
        try:
            return self._acquire(*args, **kwargs)
        except BaseException:
            if main:
                self._leave()
            raise

    def release(self) -> None:
        self._release()
        if threading.current_thread() is threading.main_thread() and self._depth > 0:
            self._leave()

    def _leave(self) -> None:
        self._depth -= 1
        if self._depth > 0:
            return
        previous, caught = self._previous, self._caught
        self._previous, self._caught = None, False
        signal.signal(signal.SIGINT, previous)
        if not caught or previous == signal.SIG_IGN:
            return
        if callable(previous):
            previous(signal.SIGINT, None)
        else:  # SIG_DFL (not Python's handler): what Python's own would do here
            raise KeyboardInterrupt
