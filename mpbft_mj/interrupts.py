"""Ctrl-C held off where it must not land: while a result set is written (so it is written whole)
and over a fork (where Python's at-fork handlers would print it as ignored and lose it). Standard
library only: the compiled laws' fork and the sinks both use it."""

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

