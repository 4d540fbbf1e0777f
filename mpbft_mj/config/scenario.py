"""The scenario: every table together, its TOML mapping, ``with_values`` and the reference TOML.

Part of :mod:`mpbft_mj.config` (units and sign conventions: its docstring).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping

from ..errors import ConfigError
from .controller import ControllerConfig
from .devices import ActuatorConfig, SensorConfig
from .fields import MAX_ALTITUDE_MSL_M, _choice, _from_mapping, _plain, _text, brief, read_toml
from .flight import Disturbance, InitialState, PitchCommand
from .guidance import GuidanceConfig
from .propulsion import FLIGHT_MODES, PropulsionConfig, TouchdownLimits
from .requirements import Site, Thresholds
from .simulation import SimOptions
from .vehicle import Geometry, Vehicle
from .wind import WindConfig


def parse_disturbances(items: Any, section: str, source: str) -> tuple[Disturbance, ...]:
    """A ``[[disturbance]]`` array of tables (a single table is taken as one) -> Disturbances."""
    if isinstance(items, Mapping):
        items = [items]
    if not isinstance(items, list):
        raise ConfigError(f"{source}: [[{section}]] must be an array of tables, got {brief(items)}")
    return tuple(_from_mapping(Disturbance, d, section) for d in items)


# --------------------------------------------------------------------------------------------
# the scenario

_SECTIONS = {
    "vehicle": ("vehicle", Vehicle),
    "geometry": ("geometry", Geometry),
    "controller": ("controller", ControllerConfig),
    "initial": ("initial", InitialState),
    "command": ("command", PitchCommand),
    "simulation": ("sim", SimOptions),
    "requirements": ("thresholds", Thresholds),
    "site": ("site", Site),
    "engine": ("engine", PropulsionConfig),
    "touchdown": ("touchdown", TouchdownLimits),
    "actuator": ("actuator", ActuatorConfig),
    "sensor": ("sensor", SensorConfig),
    "wind": ("wind", WindConfig),
    "guidance": ("guidance", GuidanceConfig),
}


#: the attribute names that differ from their TOML table names (``scenario.sim`` is ``[simulation]``)
_SECTION_BY_ATTR = {attr: section for section, (attr, _klass) in _SECTIONS.items() if attr != section}


@dataclass(frozen=True)
class Scenario:
    """Everything one flight test needs. TOML tables map 1:1 onto the attributes' fields."""

    name: str = "nominal-pitch-step"
    vehicle: Vehicle = field(default_factory=Vehicle)
    geometry: Geometry = field(default_factory=Geometry)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    initial: InitialState = field(default_factory=InitialState)
    command: PitchCommand = field(default_factory=PitchCommand)
    sim: SimOptions = field(default_factory=SimOptions)
    thresholds: Thresholds = field(default_factory=Thresholds)
    site: Site = field(default_factory=Site)
    engine: PropulsionConfig = field(default_factory=PropulsionConfig)
    touchdown: TouchdownLimits = field(default_factory=TouchdownLimits)
    actuator: ActuatorConfig = field(default_factory=ActuatorConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    wind: WindConfig = field(default_factory=WindConfig)
    guidance: GuidanceConfig = field(default_factory=GuidanceConfig)
    disturbances: tuple[Disturbance, ...] = ()
    mode: str = "pitch-step"

    @property
    def dry_mass_kg(self) -> float:
        """The vehicle's mass with its propellant gone, kg (``vehicle.mass_kg - engine.propellant_kg``)."""
        return self.vehicle.mass_kg - self.engine.propellant_kg

    def __post_init__(self) -> None:
        object.__setattr__(self, "disturbances", tuple(self.disturbances))
        _choice("scenario", "mode", self.mode, FLIGHT_MODES)
        if self.mode != "pitch-step" and self.engine.throttle not in ("vertical-speed", "flight-computer"):
            raise ConfigError(f"mode = {brief(self.mode)} needs [engine] throttle = 'vertical-speed' or "
                              f"'flight-computer' (got {brief(self.engine.throttle)})")
        if self.engine.throttle == "flight-computer" and self.controller.type != "external":
            raise ConfigError(f"engine.throttle = 'flight-computer' hands the thrust to an external flight computer's "
                              f"replies: it needs controller.type = 'external' (got {brief(self.controller.type)})")
        if self.sim.dof == 6:  # the mass split between body and nozzle, checked once, under the scenario's names
            from .vehicle6 import Vehicle6

            Vehicle6.from_scenario(self).check_scenario()
        if (self.touchdown.pad_x_m, self.touchdown.pad_y_m) != (0.0, 0.0) and self.sim.dof != 6:
            raise ConfigError(f"touchdown.pad_x_m, pad_y_m = {brief(self.touchdown.pad_x_m)}, "
                              f"{brief(self.touchdown.pad_y_m)} need simulation.dof = 6 (the planar model lands "
                              "where it starts: 0, 0)")
        moved = [f"initial.{f} = {brief(getattr(self.initial, f))}" for f in InitialState.HORIZONTAL
                 if getattr(self.initial, f) != 0.0]
        if moved and self.sim.dof != 6:
            raise ConfigError(f"{', '.join(moved)} needs simulation.dof = 6 (the planar vehicle starts over the pad "
                              "and cannot move sideways); valid for it: 0")
        self.guidance.check_scenario(self)
        if self.wind.direction_deg != 0.0 and self.sim.dof != 6:
            raise ConfigError(f"wind.direction_deg = {brief(self.wind.direction_deg)} needs simulation.dof = 6 (the "
                              "planar model's wind blows along x only: 0, or a negative speed_m_s for -x)")
        if self.command.axis != "pitch" and self.sim.dof != 6:
            raise ConfigError(f"command.axis = {brief(self.command.axis)} needs simulation.dof = 6 (the planar model "
                              "has the pitch axis only)")
        if self.engine.propellant_kg >= self.vehicle.mass_kg:
            raise ConfigError(f"engine.propellant_kg = {brief(self.engine.propellant_kg)} must be below vehicle.mass_kg = "
                              f"{brief(self.vehicle.mass_kg)}")
        for d in self.disturbances:
            if not isinstance(d, Disturbance):
                raise ConfigError(f"disturbances: {brief(d)} is not a Disturbance")
        _text("scenario", "name", self.name)
        if self.mode == "pitch-step" and self.command.step_deg == 0.0:
            raise ConfigError("command.step_deg = 0.0: a pitch-step flight test needs a step to score (a non-zero "
                              "step_deg, deg); to hold attitude through a descent, fly mode = 'landing'")
        period = self.sim.control_period_s
        for owner, cfg, fields_ in (("actuator", self.actuator, ("delay_s",)),
                                    ("sensor", self.sensor, ("delay_s", "sample_period_s"))):
            for f in fields_:
                if cfg.enabled and getattr(cfg, f) > self.sim.duration_s:
                    raise ConfigError(f"{owner}.{f} = {brief(getattr(cfg, f))} is longer than the run "
                                      f"(simulation.duration_s = {brief(self.sim.duration_s)}); valid: 0 to duration_s")
        if self.actuator.enabled and self.actuator.failure != "none" and self.actuator.failure_time_s >= self.sim.duration_s:
            raise ConfigError(f"actuator.failure_time_s = {brief(self.actuator.failure_time_s)} is not before the end of "
                              f"the run (simulation.duration_s = {brief(self.sim.duration_s)}): the failure would never "
                              "happen")
        w = self.wind
        if w.enabled and w.gust_amplitude_m_s != 0.0 and w.gust_start_s >= self.sim.duration_s:
            raise ConfigError(f"wind.gust_start_s = {brief(w.gust_start_s)} is not before the end of the run "
                              f"(simulation.duration_s = {brief(self.sim.duration_s)}): the gust would never blow")
        top = self.site.elevation_m + self.initial.altitude_m
        if top > MAX_ALTITUDE_MSL_M:
            raise ConfigError(f"initial.altitude_m = {brief(self.initial.altitude_m)}: {top:g} m above sea level is "
                              f"beyond the atmosphere model (US 1976, to {MAX_ALTITUDE_MSL_M:g} m)")
        for i, d in enumerate(self.disturbances):
            if d.start_s >= self.sim.duration_s:
                raise ConfigError(f"disturbance {i + 1}: start_s = {brief(d.start_s)} is not before the end of the run "
                                  f"(simulation.duration_s = {brief(self.sim.duration_s)}): it would never act")
        if self.sensor.enabled:
            self.sensor.periods_per_sample(period)
        if self.mode != "landing" and self.command.step_time_s + 2.0 * self.sim.control_period_s > self.sim.duration_s + 1e-12:
            raise ConfigError(
                f"command.step_time_s = {brief(self.command.step_time_s)} leaves no response to score before the end "
                f"of the run (simulation.duration_s = {brief(self.sim.duration_s)}); valid: at least two control "
                "periods before the end"
            )

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "scenario") -> "Scenario":
        """Build from a mapping shaped like the TOML file (tables ``[vehicle]``, ...)."""
        if not isinstance(data, Mapping):
            raise ConfigError(f"{source}: a scenario must be a table of tables, got {brief(data)}")
        unknown = sorted(map(str, set(data) - set(_SECTIONS) - {"name", "mode", "disturbance"}))
        if unknown:
            raise ConfigError(
                f"{source}: unknown table(s) {', '.join(map(brief, unknown))}; valid: name, mode, "
                + ", ".join(f"[{s}]" for s in _SECTIONS) + ", [[disturbance]]"
            )
        kwargs: dict[str, Any] = {}
        for key in ("name", "mode"):
            if key in data:
                kwargs[key] = data[key]
        for section, (attr, klass) in _SECTIONS.items():
            if section in data:
                kwargs[attr] = _from_mapping(klass, data[section], section)
        if "disturbance" in data:
            kwargs["disturbances"] = parse_disturbances(data["disturbance"], "disturbance", source)
        return cls(**kwargs)

    @classmethod
    def from_toml(cls, path: str | Path) -> "Scenario":
        """Load a scenario file. Keys missing from the file keep their defaults. A Python
        controller's relative ``file.py`` path is taken from the file's folder when it is there."""
        scenario = cls.from_dict(read_toml(path, "scenario file"), source=str(path))
        return scenario.with_values(_resolved_class(scenario.controller, Path(path).parent))


    def to_dict(self) -> dict[str, Any]:
        """The TOML-shaped mapping of this scenario (round-trips through :meth:`from_dict`)."""
        out: dict[str, Any] = {"name": self.name, "mode": self.mode}
        for section, (attr, _klass) in _SECTIONS.items():
            obj = getattr(self, attr)
            tables = getattr(obj, "_tables", ())
            unused = obj.unused_fields() if hasattr(obj, "unused_fields") else ()
            out[section] = {
                f.name: _plain(getattr(obj, f.name), f.name in tables)
                for f in fields(obj)
                if not f.name.startswith("_") and getattr(obj, f.name) is not None
                and getattr(obj, f.name) != ()  # empty matrices and tables: absent from the file
                and f.name not in unused
            }
        if self.disturbances:
            out["disturbance"] = [dataclasses.asdict(d) for d in self.disturbances]
        return out

    def to_toml(self) -> str:
        """The scenario as a TOML file's text (reads back to an equal scenario)."""
        import tomli_w

        return tomli_w.dumps(self.to_dict())

    def replace(self, **sections: Any) -> "Scenario":
        """A copy with whole sections replaced (validation runs again)."""
        return dataclasses.replace(self, **sections)

    def with_values(self, values: Mapping[str, Any], *, where: str = "with_values") -> "Scenario":
        """A copy with fields set by their TOML path, validated once at the end::

            scenario.with_values({"controller.kp": 20, "wind.speed_m_s": 8, "disturbance.0.start_s": 3})

        Keys are ``TABLE.FIELD`` with ``TABLE`` a scenario table as the TOML file names it
        (``simulation``, ``requirements``, ``controller``, ...), ``disturbance.N.FIELD`` for the
        N-th disturbance (0-based), or ``name`` / ``mode``. The one way to change a scenario: the
        CLI's ``--set``, robustness cases, Monte Carlo samples and stress sweeps all use it.
        Unknown paths are a :class:`ConfigError` naming the key and what is valid.
        """
        if not isinstance(values, Mapping):
            raise ConfigError(f"{where}: expected a table of TABLE.FIELD = value, got {brief(values)}")
        top: dict[str, Any] = {}
        sections: dict[str, dict[str, Any]] = {}
        dists = list(self.disturbances)
        for key, value in values.items():
            kind, owner, name = self._path(key, where)
            if kind == "top":
                top[name] = value
            elif kind == "disturbance":
                dists[owner] = dataclasses.replace(dists[owner], **{name: value})
            else:
                sections.setdefault(owner, {})[name] = value
        changed = {attr: dataclasses.replace(getattr(self, attr), **f) for attr, f in sections.items()}
        if dists != list(self.disturbances):
            changed["disturbances"] = tuple(dists)
        return dataclasses.replace(self, **top, **changed) if (top or changed) else self

    def value(self, key: str, *, where: str = "scenario") -> Any:
        """The value at a :meth:`with_values` path (``"controller.kp"``, ``"disturbance.0.start_s"``)."""
        kind, owner, name = self._path(key, where)
        if kind == "top":
            return getattr(self, name)
        if kind == "disturbance":
            return getattr(self.disturbances[owner], name)
        return getattr(getattr(self, owner), name)

    def _path(self, key: Any, where: str) -> tuple[str, Any, str]:
        """``key`` -> ("top", None, name) | ("disturbance", index, field) | ("section", attribute, field)."""
        if not isinstance(key, str):
            raise ConfigError(f"{where}: key {brief(key)}: expected TABLE.FIELD")
        if key in ("name", "mode"):
            return "top", None, key
        parts = key.split(".")
        if parts[0] == "disturbance":
            if len(parts) != 3 or not (parts[1].isascii() and parts[1].isdigit()):
                raise ConfigError(f"{where}: {brief(key)}: expected disturbance.N.FIELD")
            i = int(parts[1])
            if i >= len(self.disturbances):
                raise ConfigError(f"{where}: {brief(key)}: the scenario has {len(self.disturbances)} disturbance(s)")
            names = [f.name for f in fields(Disturbance) if not f.name.startswith("_")]
            if parts[2] not in names:
                raise ConfigError(f"{where}: {brief(key)}: a disturbance has no field {brief(parts[2])}; valid: "
                                  f"{', '.join(names)}")
            return "disturbance", i, parts[2]
        section = _SECTION_BY_ATTR.get(parts[0], parts[0])
        if len(parts) != 2 or section not in _SECTIONS:
            raise ConfigError(f"{where}: {brief(key)}: expected TABLE.FIELD with TABLE one of {', '.join(_SECTIONS)}, "
                              "disturbance.N.FIELD, name or mode")
        attr, klass = _SECTIONS[section]
        names = [f.name for f in fields(klass) if not f.name.startswith("_")]
        if parts[1] not in names:
            renamed = getattr(klass, "_renamed", {}).get(parts[1])
            hint = f" (renamed: use {renamed})" if renamed else f"; valid: {', '.join(names)}"
            raise ConfigError(f"{where}: {brief(key)}: [{section}] has no field {brief(parts[1])}{hint}")
        return "section", attr, parts[1]

    def canonical_key(self, key: str, *, where: str = "scenario") -> str:
        """The one name of the field at a :meth:`with_values` path: its TOML table's name
        (``sim.duration_s`` is ``simulation.duration_s``, ``thresholds.x`` is ``requirements.x``)."""
        kind, owner, name = self._path(key, where)
        if kind == "top":
            return name
        if kind == "disturbance":
            return f"disturbance.{owner}.{name}"
        return f"{_SECTION_BY_ATTR.get(owner, owner)}.{name}"

    def inert_reason(self, key: str) -> str | None:
        """Why setting the field at ``key`` (a :meth:`with_values` path) would change nothing in
        this scenario, or None when it counts: a field of a table that is switched off
        (``enabled = false``), a controller field the chosen law does not read, a 6-DOF field on
        the planar vehicle or a physical gimbal's field on the ideal one."""
        kind, attr, name = self._path(key, "inert_reason")
        if kind != "section" or name == "enabled":
            return None
        section = _SECTION_BY_ATTR.get(attr, attr)
        obj = getattr(self, attr)
        if getattr(obj, "enabled", True) is False:
            return f"[{section}] is disabled: it changes nothing without {section}.enabled = true"
        if attr == "controller":
            if name.startswith("roll_") and self.sim.dof != 6 and name not in obj.unused_fields():
                return "the roll loop flies on the 6-DOF vehicle only (simulation.dof = 6)"
            if name in obj.unused_fields():
                return f"controller.type = {obj.type!r} does not read it"
        if attr == "vehicle" and (name.startswith("nozzle_") or name.startswith("gimbal_servo_")) \
                and not (self.sim.dof == 6 and self.sim.gimbal == "thrust-force"):
            return "it belongs to the physical gimbal (simulation.dof = 6, simulation.gimbal = 'thrust-force')"
        if attr == "vehicle" and name == "roll_torque_limit_n_m" and self.sim.dof != 6:
            return "the roll loop flies on the 6-DOF vehicle only (simulation.dof = 6)"
        return None

    def inert_settings(self, given: Mapping[str, Any] | None = None) -> list[str]:
        """One line for each field set away from its default that changes nothing in this scenario
        (:meth:`inert_reason`): ``"wind.speed_m_s = 10.0 is set, but [wind] is disabled: ..."``.
        ``given``: the values as the user wrote them (a file's keys, ``--set``), by
        :meth:`with_values` path; a controller field another law does not read is put back to its
        default when the scenario is built, so only they show it. The command line prints the
        lines as warnings (``--strict``: errors)."""
        values: dict[str, Any] = {}
        for section, (attr, klass) in _SECTIONS.items():
            obj = getattr(self, attr)
            for f in fields(obj):
                if not f.name.startswith("_"):
                    values[f"{section}.{f.name}"] = getattr(obj, f.name)
        for key, value in (given or {}).items():
            try:
                values[self.canonical_key(key, where="inert_settings")] = value
            except ConfigError:
                continue
        out = []
        for key, value in values.items():
            section, _, name = key.partition(".")
            if section not in _SECTIONS or name == "enabled":
                continue
            default = getattr(_SECTIONS[section][1](), name, None)
            if _plain(value) == _plain(default):
                continue
            why = self.inert_reason(key)
            if why is not None:
                out.append(f"{key} = {brief(value)} is set, but {why}")
        return out

    def with_gains(self, *, kp: float | None = None, ki: float | None = None, kd: float | None = None) -> "Scenario":
        """A copy with some PID gains changed."""
        return self.with_values({f"controller.{k}": v for k, v in (("kp", kp), ("ki", ki), ("kd", kd)) if v is not None})



def _resolved_class(ctrl: "ControllerConfig", folder: Path) -> dict[str, str]:
    """A Python controller's relative ``file.py`` path, looked up in the scenario file's folder,
    then in the current folder, made absolute where it is found (so the flight does not depend on
    where it is run from later); one line naming both folders when it is in neither."""
    spec = ctrl.python_class
    if not spec or ":" not in spec:
        return {}
    where, _, name = spec.rpartition(":")
    if not where.endswith(".py") or Path(where).is_absolute():
        return {}
    candidates = [folder / where, Path.cwd() / where]
    found = next((p for p in candidates if p.is_file()), None)
    if found is None:
        raise ConfigError(f"controller.python_class = {spec!r}: no file {where!r} in the scenario file's folder "
                          f"({str(folder.resolve())!r}) or the current folder ({str(Path.cwd())!r}), looked up in that "
                          "order")
    return {"controller.python_class": f"{found.resolve()}:{name}"}


def reference_toml() -> str:
    """Every table and key of a scenario file with its default value and the first line of its
    documentation (``assets/scenarios/all-keys.toml`` is this text; a test keeps them equal).
    Optional keys without a default are shown commented out."""
    import re

    import tomli_w

    lines = ["# Every key of a scenario file, at its default, with what it is (generated from",
             "# mpbft_mj/config/ by mpbft_mj.config.reference_toml(); tests/test_params.py keeps it current).",
             "# A scenario file needs only the keys it changes: the others keep these values.", "",
             'name = "nominal-pitch-step"', 'mode = "pitch-step"                 # or "landing", "launch"', ""]
    for section, (attr, klass) in _SECTIONS.items():
        docs: dict[str, str] = {}
        for line in (klass.__doc__ or "").splitlines():
            m = re.match(r"\s{8}([a-z0-9_, ]+):\s+(.*)", line)
            if m:
                for name in m.group(1).split(","):
                    docs[name.strip()] = m.group(2).strip()
        lines.append(f"[{section}]")
        obj = klass()
        for f in fields(klass):
            if f.name.startswith("_"):
                continue
            value = getattr(obj, f.name)
            note = docs.get(f.name, "")
            if value is None or value == ():
                text = f"# {f.name} = (unset)"
            else:
                text = tomli_w.dumps({f.name: _plain(value, f.name in getattr(klass, "_tables", ()))}).strip()
            lines.append(f"{text:<40s}# {note}" if note else text)
        lines.append("")
    lines += ["# [[disturbance]]                     # any number of them: a torque about the pitch axis",
              '# kind = "step"                       # step, pulse or ramp',
              "# start_s = 5.0", "# magnitude_n_m = 5.0", "# duration_s = 0.0                   # pulse length or ramp rise time, s", ""]
    return "\n".join(lines)
