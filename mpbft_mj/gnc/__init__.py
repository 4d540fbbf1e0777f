"""gnc/: the flight computer, everything that decides a command (no MuJoCo import).

The measurement and command records, the attitude laws, the sensor and actuator models, the
throttle law and the link to an external flight computer. It may import ``config`` (the validated
parameters) and ``trace``; never ``physics``, ``engine`` or a sink.
"""

from .lanes_computer import (Command, FlightComputer, Measurement, attitude_deviation_rad, quaternion_deviation_rad,
                       reference_quat_wxyz)

__all__ = ["Command", "FlightComputer", "Measurement", "attitude_deviation_rad", "quaternion_deviation_rad",
           "reference_quat_wxyz"]
