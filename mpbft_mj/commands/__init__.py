"""commands/: one orchestrator per ``mpbft`` command, each calling build -> run -> evaluate ->
sinks in that order: :mod:`.flight` (flight-test, replay, FlightGear), :mod:`.robustness`,
:mod:`.montecarlo`, :mod:`.tools` (tune, linear, paper, bench); :mod:`.common` holds what they
share (exit codes, the scenario options). Each module's ``add_parsers(sub)`` declares its
commands' options; :mod:`mpbft_mj.cli` only builds the parser and turns errors into one line.

A command may import anything of the package, lazily (``mpbft --help`` imports neither numba
nor python-control); nothing in the package imports a command.
"""
