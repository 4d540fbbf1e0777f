"""The package's exceptions: one place, each a subclass of the matching built-in."""

from __future__ import annotations


class MpbftError(Exception):
    """Base of every error this package raises on purpose."""


class ConfigError(MpbftError, ValueError):
    """A parameter, scenario file or command-line value is invalid.

    The message names the bad value and says what would be valid.
    """


class SimulationDiverged(MpbftError, RuntimeError):
    """The simulation produced a non-finite or runaway state, or MuJoCo warned.

    Raised instead of letting MuJoCo silently reset the data.
    """


class LinkError(SimulationDiverged):
    """An external flight computer (software in the loop) did not answer: no hello, or no reply
    to a frame within the lockstep timeout. A flight ends with it (partial results kept); a
    campaign stops at it, since every later flight would wait for the same silent link."""


class OutputError(MpbftError, OSError):
    """Results could not be written where the user asked."""


class RecordingError(MpbftError, ValueError):
    """A recording (.rrd) is missing, unreadable or lacks the expected entities."""


class InertSettingWarning(UserWarning):
    """A scenario sets a field that changes nothing in it (a field of a disabled table, a
    controller field the chosen law does not read): :meth:`mpbft_mj.config.Scenario.inert_settings`."""


class CompiledLawsError(MpbftError, RuntimeError):
    """The compiled flight laws cannot run here: a MuJoCo whose ``mjData`` layout is not the one
    they read, or a numba that cannot compile them. The command line says so in one line and exits
    with code 69 (EX_UNAVAILABLE)."""


class Stopped(BaseException):
    """A run ended because another thread asked it to (a campaign stopping: Ctrl-C, an error in a
    batch beside it). Like ``KeyboardInterrupt``, not an error: ``except Exception`` lets it pass."""


class InterruptedAfterWriting(KeyboardInterrupt):
    """Ctrl-C that came while a flight test's result set was being written: held off until the set
    was on disk, then raised with what was written, so that the caller can say where it is.
    ``outcome`` is that set's :class:`~mpbft_mj.runner.FlightTestOutcome` (``outcome.result`` is
    None for a partial set, whose ``outcome.error`` says why the flight stopped). Caught as a
    ``KeyboardInterrupt`` by code that does not know it."""

    def __init__(self, outcome) -> None:
        super().__init__()
        self.outcome = outcome
