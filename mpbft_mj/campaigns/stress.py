"""Fidelity stresses: how much servo lag, rate limiting, sensor noise or gust a controller takes
before each requirement breaks, and which one breaks first.

A :class:`Stress` is one knob of the actuator, sensor or wind model with a severity grid. The
sweep flies the scenario in MuJoCo at no stress and at each grid level (more severe along the grid),
judges every requirement at each, and for each requirement that holds without the stress finds the
first grid level at which it fails, then narrows the boundary by bisection between that level and
the last one where it held. "Breaks first" is the requirement whose boundary comes first.

Noise is random: a noise level counts as met only if every one of ``seeds`` noise realisations
meets the requirement. A requirement that fails without any stress is reported as failing already
(the paper's gains fail three in the ideal case), not as broken by the stress. The boundary is the
first crossing along the grid; a requirement that failed and recovered between two grid levels is
not seen (the grid is stated in the output).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

from ..evaluation.scoring import score
from ..config import Scenario
from ..physics.wind import dryden_scales

REQUIREMENTS = ("rise_time_s", "settling_time_s", "overshoot_pct", "steady_state_error_deg", "damping_ratio")
REQUIREMENT_NAMES = {"rise_time_s": "rise time", "settling_time_s": "settling time", "overshoot_pct": "overshoot",
                     "steady_state_error_deg": "steady-state error", "damping_ratio": "damping ratio"}


@dataclass(frozen=True)
class Stress:
    """One knob and how to sweep it.

    Attributes:
        name: what it is (``servo lag``).
        unit: the unit of its values.
        nominal: the value of the built-in robustness case.
        grid: values in order of increasing severity (the sweep's levels).
        apply: ``f(base, value, seed_index)`` -> the stressed scenario.
        seeds: noise realisations per level (1 for deterministic knobs).
        worse: ``"higher"`` or ``"lower"``: which direction along the values is more severe.
    """

    name: str
    unit: str
    nominal: float
    grid: tuple[float, ...]
    apply: Callable[[Scenario, float, int], Scenario] = field(compare=False)
    seeds: int = 1
    worse: str = "higher"
    case_name: str = ""

    def label(self, value: float) -> str:
        return f"{value:.4g} {self.unit}"

    @property
    def case(self) -> str:
        """The built-in robustness case's name."""
        return self.case_name or f"{self.name} {self.label(self.nominal)}"


def _set(base: Scenario, section: str, **changes: Any) -> Scenario:
    return base.with_values({f"{section}.{k}": v for k, v in changes.items()}, where="stress")


def servo_lag(nominal_s: float = 0.05) -> Stress:
    grid = (0.001, 0.002, 0.005, 0.01, 0.02, 0.03, 0.05, 0.075, 0.1, 0.15, 0.2, 0.3)
    return Stress("servo lag", "s", nominal_s, grid,
                  lambda b, v, _i: _set(b, "actuator", enabled=True, lag_time_constant_s=v, natural_frequency_rad_s=0.0))


def rate_limit(nominal_deg_s: float = 60.0) -> Stress:
    grid = (2000.0, 1000.0, 500.0, 250.0, 120.0, 60.0, 30.0, 15.0, 8.0, 4.0)
    return Stress("gimbal rate limit", "deg/s", nominal_deg_s, grid,
                  lambda b, v, _i: _set(b, "actuator", enabled=True, rate_limit_deg_s=v), worse="lower")


def sensor_noise(nominal_deg: float = 0.05, seeds: int = 3) -> Stress:
    grid = (0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0)

    def apply(b: Scenario, v: float, i: int) -> Scenario:
        seed = (b.sensor.seed + 7919 * (i + 1)) % (2**31)
        return _set(b, "sensor", enabled=True, noise_deg=v, seed=seed)

    return Stress("pitch sensor noise (1 sigma)", "deg", nominal_deg, grid, apply, seeds=seeds)


def moderate_gust_amplitude_m_s(base: Scenario) -> float:
    """The built-in gust: three times the longitudinal intensity of moderate turbulence
    (MIL-F-8785C) at the vehicle's starting height: a 3-sigma discrete gust."""
    return 3.0 * dryden_scales("moderate", base.initial.altitude_m)[0]


def gust(base: Scenario, *, start_s: float = 5.0, duration_s: float = 2.0) -> Stress:
    nominal = moderate_gust_amplitude_m_s(base)
    grid = (0.5, 1.0, 2.0, 3.0, 5.0, 7.5, 10.0, 15.0, 20.0, 30.0)
    return Stress(f"1-cos crosswind gust ({duration_s:g} s long at {start_s:g} s)", "m/s", nominal, grid,
                  lambda b, v, _i: _set(b, "wind", enabled=True, gust_amplitude_m_s=v, gust_start_s=start_s,
                                        gust_duration_s=duration_s, gust_axis="horizontal"),
                  case_name=f"moderate gust {nominal:.3g} m/s (3 sigma, 1-cos, {duration_s:g} s at {start_s:g} s)")


def builtin_stresses(base: Scenario) -> list[Stress]:
    """The four fidelity cases of ``mpbft robustness``."""
    # the gust at 5 s, or at half the run when the run is shorter than 10 s (it must act within it)
    return [servo_lag(), rate_limit(), sensor_noise(), gust(base, start_s=min(5.0, 0.5 * base.sim.duration_s))]


@dataclass
class Boundary:
    """Where one requirement breaks along a stress.

    Attributes:
        requirement: the Verdict field.
        fails_without: it fails with no stress at all.
        last_met: the most severe value at which it still held (None if it never held).
        first_failed: the least severe value found failing (None if it held over the whole grid).
    """

    requirement: str
    fails_without: bool
    last_met: float | None
    first_failed: float | None


@dataclass
class SweepResult:
    stress: Stress
    baseline: dict[str, bool]
    boundaries: dict[str, Boundary]
    flights: int
    errors: list[str]

    @property
    def breaks_first(self) -> Boundary | None:
        """The requirement (held without the stress) that fails at the least severe value."""
        broken = [b for b in self.boundaries.values() if not b.fails_without and b.first_failed is not None]
        if not broken:
            return None
        key = (lambda b: b.first_failed) if self.stress.worse == "higher" else (lambda b: -b.first_failed)
        return min(broken, key=key)

    @property
    def all_met_up_to(self) -> float | None:
        """The most severe value at which every requirement still held; None when some requirement
        fails without the stress (then no amount of it is "still met")."""
        if not all(self.baseline.values()):
            return None
        first = self.breaks_first
        if first is None:
            return self.stress.grid[-1]
        return first.last_met

    def to_json(self) -> dict[str, Any]:
        bf = self.breaks_first
        return {
            "stress": self.stress.name, "unit": self.stress.unit, "nominal": self.stress.nominal,
            "grid": list(self.stress.grid), "more_severe": self.stress.worse, "seeds_per_level": self.stress.seeds,
            "without_stress": self.baseline,
            "breaks_first": None if bf is None else {"requirement": bf.requirement, "last_met": bf.last_met,
                                                     "first_failed": bf.first_failed},
            "all_requirements_met_up_to": self.all_met_up_to,
            "requirements": {k: dataclasses.asdict(b) for k, b in self.boundaries.items()},
            "flights": self.flights, "errors": self.errors,
        }


def verdicts(scenario: Scenario) -> dict[str, bool]:
    """Fly ``scenario`` in MuJoCo and judge each requirement (a flight that stops early fails all)."""
    return verdicts_many([scenario])[0]


def verdicts_many(scenarios: list[Scenario]) -> list[dict[str, bool]]:
    """:func:`verdicts` of several scenarios, flown side by side in the one engine."""
    from ..engine import fly_many

    out = []
    for scenario, tr in zip(scenarios, fly_many(scenarios, channels=("t_s", "theta_rad", "u_rad"))):
        if not tr.complete:
            out.append({k: False for k in REQUIREMENTS})
            continue
        v = score(scenario, tr.t_s, tr.theta_rad, tr.u_rad).verdict.as_dict()
        out.append({k: bool(v[k]) for k in REQUIREMENTS})
    return out


def sweep(base: Scenario, stress: Stress, *, bisections: int = 5,
          progress: Callable[[str], None] | None = None) -> SweepResult:
    """Sweep ``stress`` on ``base`` (module docstring)."""
    count = [0]
    cache: dict[float, dict[str, bool]] = {}

    def fly_levels(values: list[float]) -> None:
        """Every seed of every level in ``values``, as one batch."""
        values = [v for v in dict.fromkeys(values) if v not in cache]
        flights = [stress.apply(base, value, i) for value in values for i in range(stress.seeds)]
        results = verdicts_many(flights) if flights else []
        count[0] += len(flights)
        for j, value in enumerate(values):
            met = {k: True for k in REQUIREMENTS}
            for v in results[j * stress.seeds:(j + 1) * stress.seeds]:
                met = {k: met[k] and v[k] for k in REQUIREMENTS}
            cache[value] = met
            if progress is not None:
                progress(f"{stress.name} {stress.label(value)}: "
                         + ", ".join(f"{REQUIREMENT_NAMES[k]} {'ok' if ok else 'FAIL'}" for k, ok in met.items()))

    def at(value: float) -> dict[str, bool]:
        if value not in cache:
            fly_levels([value])
        return cache[value]

    baseline = verdicts(base)
    count[0] += 1
    fly_levels(list(stress.grid))  # the whole grid side by side; the bisections one level at a time
    levels = [at(v) for v in stress.grid]
    boundaries = {}
    for req in REQUIREMENTS:
        if not baseline[req]:
            boundaries[req] = Boundary(req, True, None, None)
            continue
        idx = next((i for i, lv in enumerate(levels) if not lv[req]), None)
        if idx is None:
            boundaries[req] = Boundary(req, False, stress.grid[-1], None)
            continue
        lo = stress.grid[idx - 1] if idx > 0 else None  # held here (None: held only without the stress)
        if lo is None and stress.worse == "higher":
            lo = 0.0  # no stress is the value 0 of a "higher is worse" knob: bisect from there
        hi = stress.grid[idx]
        if lo is not None:
            geometric = lo > 0 and hi > 0
            for _ in range(bisections):
                mid = math.sqrt(lo * hi) if geometric else 0.5 * (lo + hi)
                if at(mid)[req]:
                    lo = mid
                else:
                    hi = mid
        boundaries[req] = Boundary(req, False, lo, hi)
    return SweepResult(stress, baseline, boundaries, count[0], [])


def format_sweeps(results: list[SweepResult], *, gains: str = "") -> str:
    """One line per stress: which requirement breaks first, and where."""
    lines = []
    for r in results:
        s = r.stress
        already = [REQUIREMENT_NAMES[k] for k, ok in r.baseline.items() if not ok]
        pre = f"{s.name}:"
        if already:
            pre += f" (already failing without it: {', '.join(already)})"
        bf = r.breaks_first
        if bf is None:
            lines.append(f"{pre} nothing more breaks over the grid up to {s.label(s.grid[-1])}")
            continue
        held = "no stress at all" if bf.last_met is None else s.label(bf.last_met)
        others = sorted((b for b in r.boundaries.values() if b is not bf and not b.fails_without and b.first_failed is not None),
                        key=(lambda b: b.first_failed) if s.worse == "higher" else (lambda b: -b.first_failed))
        then = "; then " + ", ".join(f"{REQUIREMENT_NAMES[b.requirement]} at {s.label(b.first_failed)}" for b in others) if others else ""
        lines.append(f"{pre} breaks {REQUIREMENT_NAMES[bf.requirement]} first, at {s.label(bf.first_failed)} "
                     f"(held at {held}){then}")
        if all(r.baseline.values()):
            up = r.all_met_up_to
            word = "up to" if s.worse == "higher" else "down to"
            lines.append(f"    every requirement met {word} {s.label(up)}" if up is not None
                         else "    no level of it on the grid keeps every requirement")
    head = f"Which requirement each stress breaks first{(' (' + gains + ')') if gains else ''}, swept in MuJoCo:"
    return "\n".join([head, *lines])


def sweeps_json(results: list[SweepResult]) -> list[Mapping[str, Any]]:
    return [r.to_json() for r in results]
