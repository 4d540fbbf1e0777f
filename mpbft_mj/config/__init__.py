"""config/: the scenario as frozen, validated parameter objects, and their 1:1 TOML mapping.

One module per TOML table (or a few related ones): :mod:`.vehicle` (``[vehicle]``, ``[geometry]``),
:mod:`.controller`, :mod:`.flight` (``[initial]``, ``[command]``, ``[[disturbance]]``),
:mod:`.simulation`, :mod:`.requirements` (``[requirements]``, ``[site]``), :mod:`.propulsion`
(``[engine]``, ``[touchdown]``), :mod:`.devices` (``[actuator]``, ``[sensor]``), :mod:`.wind`; the
validation helpers every table uses in :mod:`.fields`; the :class:`Scenario` that holds them all,
its TOML reading and writing and ``with_values`` in :mod:`.scenario`; ``HOST:PORT`` in
:mod:`.address`. This folder may import only :mod:`mpbft_mj.errors` and the standard library (numpy
inside a function): everything downstream reads it, it reads nothing downstream.

Every physical field carries its unit in its name. Sign conventions, used throughout the package:

* Pitch ``theta`` is the rotation of the vehicle about its body y axis, positive nose-up in the
  aerospace sense (right-hand rule about the axis pointing to the vehicle's right). ``theta = 0``
  is the vehicle standing vertical, the paper's equilibrium. In the MuJoCo world (x downrange,
  y left, z up) positive pitch tilts the nose towards -x.
* Altitude is the height of the vehicle's centre of mass above the ground plane, metres, z up;
  vertical speed is positive upwards.
* The gimbal (thrust-vector) deflection ``u`` is in radians; the control moment is
  ``k_delta * u`` newton-metres about the pitch axis.
"""

from .address import parse_host_port
from .controller import CONTROLLER_TYPES, DERIVATIVE_MODES, MAX_CONTROLLER_STATES, ControllerConfig
from .devices import FAILURES, ActuatorConfig, SensorConfig
from .fields import (MAX_ALTITUDE_MSL_M, MAX_CONTROL_SAMPLES, MAX_MAGNITUDE, MAX_PHYSICS_STEPS, MAX_SEED, brief,
                     read_toml)
from .flight import (DISTURBANCE_KINDS, MAX_PROFILE_POINTS, PROFILE_INTERPOLATIONS, Disturbance, InitialState,
                     PitchCommand)
from .propulsion import FLIGHT_MODES, STANDARD_GRAVITY_M_S2, THROTTLE_LAWS, PropulsionConfig, TouchdownLimits
from .requirements import METRIC_REFERENCES, Site, Thresholds
from .scenario import _SECTIONS, Scenario, parse_disturbances, reference_toml  # noqa: F401 - the tables, for tests
from .simulation import AXES, GIMBALS, INTEGRATORS, SIX_DOF_INTEGRATORS, SimOptions
from .vehicle import Geometry, Vehicle
from .wind import GUST_AXES, TURBULENCE_INTENSITIES, WIND_PROFILES, WindConfig

__all__ = [
    "parse_host_port",
    "MAX_MAGNITUDE",
    "MAX_CONTROL_SAMPLES",
    "MAX_PHYSICS_STEPS",
    "MAX_SEED",
    "MAX_ALTITUDE_MSL_M",
    "brief",
    "read_toml",
    "Vehicle",
    "Geometry",
    "DERIVATIVE_MODES",
    "CONTROLLER_TYPES",
    "MAX_CONTROLLER_STATES",
    "ControllerConfig",
    "InitialState",
    "PROFILE_INTERPOLATIONS",
    "MAX_PROFILE_POINTS",
    "PitchCommand",
    "DISTURBANCE_KINDS",
    "Disturbance",
    "INTEGRATORS",
    "SIX_DOF_INTEGRATORS",
    "GIMBALS",
    "AXES",
    "SimOptions",
    "METRIC_REFERENCES",
    "Thresholds",
    "Site",
    "THROTTLE_LAWS",
    "FLIGHT_MODES",
    "STANDARD_GRAVITY_M_S2",
    "PropulsionConfig",
    "TouchdownLimits",
    "FAILURES",
    "ActuatorConfig",
    "SensorConfig",
    "WIND_PROFILES",
    "TURBULENCE_INTENSITIES",
    "GUST_AXES",
    "WindConfig",
    "parse_disturbances",
    "Scenario",
    "reference_toml",
]
