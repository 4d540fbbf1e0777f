"""gnc/: the flight computer, everything that decides a command (no MuJoCo import).

The measurement and command records (:mod:`.records`), the compiled laws (:mod:`.laws`: PID,
state-space, throttle; :mod:`.devices`: sensor and actuator; :mod:`.computer`: the chain sensor ->
law -> actuator -> throttle at each sample) and the laws Python decides (:mod:`.provided`: a
user's class, an external flight computer). It may import ``params`` (the validated parameters),
``compiled`` and ``trace``; never ``physics``, ``engine``, MuJoCo or a sink.
"""

from .records import AttitudeLaw, Command, Measurement

__all__ = ["AttitudeLaw", "Command", "Measurement"]
