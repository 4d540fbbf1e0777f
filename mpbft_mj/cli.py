"""``mpbft``: the command line. It builds the parser from the commands' own options
(:mod:`mpbft_mj.commands`), runs the command asked for, and turns every error into one line: exit 2
for bad input, 69 where the compiled laws cannot run here, 1 for a failed run, 130 for Ctrl-C, 70
(with ``MPBFT_DEBUG=1`` the traceback) for a bug."""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any, Sequence

from .commands.common import (EXIT_FAILED, EXIT_INTERNAL, EXIT_INTERRUPTED,  # noqa: F401; (the exit codes, for callers)
                              EXIT_OK, EXIT_REQUIREMENTS, EXIT_UNAVAILABLE, EXIT_USAGE, _one_line, _Parser)
from .errors import CompiledLawsError, ConfigError, MpbftError, OutputError, RecordingError


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = _Parser(prog="mpbft", description="Virtual flight-test bench for reusable-rocket attitude control.")
    parser.add_argument("--version", action="version", version=f"mpbft-mj {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    from .commands import flight, montecarlo, robustness, tools

    for commands in (flight, robustness, montecarlo, tools):
        commands.add_parsers(sub)
    return parser


def run() -> int:
    """The ``mpbft`` program (its console script, and ``python -m mpbft_mj.cli``): :func:`main` on
    the command line's arguments, in a process of its own. MuJoCo's OpenGL contexts are left out
    (``MUJOCO_GL=disable`` unless it is set): the package renders nothing with MuJoCo, and the
    default context's library, GLFW, starts a second Python interpreter at every ``import mujoco``
    to read its version (about 50 ms, and a Ctrl-C that lands in that interpreter's start-up prints
    its traceback).

    Once :func:`main` has returned, Ctrl-C is ignored: the command has ended and its exit code is
    decided. In Python's exit work that follows (atexit callbacks, finalizers, 0.1-0.9 s here) a
    Ctrl-C printed "Exception ignored in atexit callback" with a traceback, or killed the process
    with SIGINT instead of the exit code."""
    import signal

    os.environ.setdefault("MUJOCO_GL", "disable")
    try:
        code = main()
    except KeyboardInterrupt:  # in the instant main() put Python's own handler back
        print("mpbft: interrupted", file=sys.stderr)
        code = EXIT_INTERRUPTED
    finally:  # also after --help, --version or a usage error (SystemExit)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    return code


#: the times (monotonic, s) of the Ctrl-Cs :func:`main` has seen in the command it runs
_CTRL_C: list[float] = []


def main(argv: Sequence[str] | None = None) -> int:
    """Run one ``mpbft`` command; its exit code. A Ctrl-C is noted as it comes (then raised as
    Python's own handler does), so that an error it caused, such as a C extension's import that it
    cut short ("initialization failed"), is reported as the interruption it is (exit 130), not as
    a bug. One that Python would drop (raised inside a ``__del__`` or a weakref callback) is sent
    again :data:`RESEND_AFTER_S` later (:func:`_interrupt_not_dropped`)."""
    import signal
    import threading
    import time

    _CTRL_C.clear()
    ours = (threading.current_thread() is threading.main_thread()
            and signal.getsignal(signal.SIGINT) is signal.default_int_handler)

    def noted(signum: int, frame: Any) -> None:
        _CTRL_C.append(time.monotonic())
        raise KeyboardInterrupt

    if ours:
        signal.signal(signal.SIGINT, noted)
        sys.unraisablehook = _interrupt_not_dropped(sys.unraisablehook)
    try:
        return _main(argv)
    except KeyboardInterrupt:  # while the parser was built, before the command ran
        print("mpbft: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        _cancel_resends()
        if ours:
            signal.signal(signal.SIGINT, signal.default_int_handler)
            sys.unraisablehook = getattr(sys.unraisablehook, "previous", sys.unraisablehook)
        _forget_handled_interrupt()


#: how long after a Ctrl-C that Python dropped it is sent again, s
RESEND_AFTER_S = 0.01


def _interrupt_not_dropped(previous: Any) -> Any:
    """A ``sys.unraisablehook`` that sends a dropped Ctrl-C again (:func:`_send_again_soon`)
    instead of printing it, and hands anything else to ``previous``. Python drops, with an
    "Exception ignored" traceback, a ``KeyboardInterrupt`` raised where no caller can take it: in
    an object's ``__del__`` or a weakref callback (a library's object, such as Rerun's recording
    stream, collected at a moment no hold covers); a robustness set then ran on to its end.

    A Ctrl-C can land inside this hook too (another one, or the one sent again coming back while
    the next is being arranged): raised out of the hook it would be printed and dropped as well,
    so it is taken here as the same request, and the resend is arranged again."""

    def hook(unraisable: Any) -> None:
        if isinstance(unraisable.exc_value, KeyboardInterrupt):
            for _attempt in range(1000):  # each try takes well under the resend's delay
                try:
                    if _send_again_soon():
                        return
                    break
                except KeyboardInterrupt:
                    continue
        previous(unraisable)

    hook.previous = previous  # type: ignore[attr-defined]
    return hook


def _send_again_soon() -> bool:
    """SIGINT sent to this process again in :data:`RESEND_AFTER_S` (by then the finalizer has
    returned); False where no thread can be started (the interpreter shutting down).

    Every call notes that a Ctrl-C is owed and starts a timer of its own (listed before it starts,
    so :func:`_cancel_resends` finds it even if a Ctrl-C cut its start short). The first timer to
    fire after the note pays it; the others find nothing owed. So a call cut short and made again
    sends at most the one Ctrl-C, and a Ctrl-C dropped again after a timer sent it is owed anew."""
    import threading

    _OWED[0] = True
    timer = threading.Timer(RESEND_AFTER_S, _pay_owed)
    timer.daemon = True
    _RESENDS.append(timer)
    try:
        timer.start()
    except RuntimeError:
        _RESENDS.remove(timer)
        return False
    return True


def _pay_owed() -> None:
    """A resend timer's work: SIGINT to this process, if a Ctrl-C is still owed."""
    import signal

    if _OWED[0]:
        _OWED[0] = False
        os.kill(os.getpid(), signal.SIGINT)


#: whether a dropped Ctrl-C is still to be sent again; the timers that may send it
_OWED: list[bool] = [False]
_RESENDS: list[Any] = []


def _cancel_resends() -> None:
    """As :func:`main` returns, the Ctrl-Cs still to be sent again are not (the command ended
    meanwhile: nothing is left to interrupt), and one that is being sent is taken here, so that no
    ``KeyboardInterrupt`` reaches the caller after the exit code."""
    _OWED[0] = False
    if not _RESENDS:
        return
    import signal

    previous = signal.signal(signal.SIGINT, lambda _signum, _frame: None)
    try:
        for timer in _RESENDS:
            timer.cancel()
            try:
                timer.join()
            except RuntimeError:  # not started (a Ctrl-C cut its start short): cancelled, it sends nothing
                pass
    finally:
        signal.signal(signal.SIGINT, previous)
        _RESENDS.clear()


def _forget_handled_interrupt() -> None:
    """Clear CPython's record of an unhandled Ctrl-C, which is stale once :func:`main` returns.

    CPython (3.11) sets that record whenever a ``KeyboardInterrupt`` leaves code run by
    ``exec``/``eval`` of a string (a dataclass or named tuple being made during a lazy import does
    this), even if the interrupt is then caught; at exit it kills the process with SIGINT (status
    -2, no traceback) instead of the exit code :func:`main` returned. The next string run by
    ``exec`` resets it."""
    exec("None")  # noqa: S102 - a constant: nothing but the interpreter's bookkeeping runs


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ConfigError, OutputError, RecordingError) as exc:
        print(f"mpbft: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except CompiledLawsError as exc:
        print(f"mpbft: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_UNAVAILABLE
    except MpbftError as exc:
        print(f"mpbft: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print("mpbft: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as exc:  # a file or socket the package did not wrap: still one line, still an input problem
        from .files import describe_os_error

        where = f" {exc.filename!r}" if getattr(exc, "filename", None) else ""
        print(f"mpbft: error:{where} {describe_os_error(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except Exception as exc:  # noqa: BLE001 - a bug: one line for the user, the traceback on request
        if _CTRL_C and not os.environ.get("MPBFT_DEBUG"):  # what the Ctrl-C broke, not a bug
            print("mpbft: interrupted", file=sys.stderr)
            return EXIT_INTERRUPTED
        if os.environ.get("MPBFT_DEBUG"):
            raise
        print(f"mpbft: internal error: {type(exc).__name__}: {_one_line(exc)} (a bug: please report it; "
              "MPBFT_DEBUG=1 shows the traceback)", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(run())
