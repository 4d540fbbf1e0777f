"""Robustness sets: the same flight test under perturbed vehicles, gains and disturbances.

Each case is a full flight test (MuJoCo run, metrics, cross-check against the linear model, its own
``run.rrd``), plus the closed-loop poles of the perturbed linear model with the stability verdict.

Disturbance cases are also scored on what matters for them, after the first disturbance onset
``t_d`` (definitions, also in the README):

* ``peak_deviation_deg``: the largest ``|command - pitch|`` from ``t_d`` to the end;
* ``disturbance_effect_deg``: the largest ``|pitch - pitch_undisturbed|`` from ``t_d`` on, where the
  undisturbed pitch is the same case flown without its disturbances: what the torque itself did;
* ``recovery_time_s``: from ``t_d`` until the pitch is back within the settling band (2 % of the
  step) of the command and stays there to the end; ``None`` when it never is (for a response that
  had not settled before the disturbance, that is not the disturbance's doing; see the effect);
* ``final_error_deg``: ``|command - pitch|`` at the end.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .. import linear
from ..errors import ConfigError, InterruptedAfterWriting, LinkError
from ..files import save_figure
from ..evaluation.pitch_step import FlightTestResult
from ..sinks.report import write_json
from ..evaluation.metrics import time_into_band
from ..config import Disturbance, Scenario, brief, parse_disturbances, read_toml
from ..runner import RecordingOptions, run_flight_test
from ..trace import Trace



@dataclass(frozen=True)
class Case:
    """One robustness case: a name and the scenario it flies."""

    name: str
    scenario: Scenario

    @property
    def slug(self) -> str:
        """The case's folder name: letters and digits, lower case, at most 80 characters."""
        return re.sub(r"[^A-Za-z0-9]+", "-", self.name).strip("-").lower()[:80].strip("-") or "case"


def modify(base: Scenario, *, scale: Mapping[str, float] | None = None, set_: Mapping[str, Any] | None = None,
           where: str = "case") -> Scenario:
    """``base`` with parameters scaled or set; keys are :meth:`Scenario.with_values` paths
    (``vehicle.inertia_yy_kg_m2``, ``controller.kp``, ...). Non-numeric scales are errors naming the key."""
    values: dict[str, Any] = {}
    for mapping, op in ((scale or {}, "scale"), (set_ or {}, "set")):
        if not isinstance(mapping, Mapping):
            raise ConfigError(f"{where}: {op} must be a table of TABLE.FIELD = value, got {brief(mapping)}")
        for key, value in mapping.items():
            if op == "scale":
                if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                    raise ConfigError(f"{where}: scale {brief(key)} = {brief(value)}: expected a finite number")
                current = values[key] if key in values else base.value(key) if isinstance(key, str) else None
                if isinstance(current, bool) or not isinstance(current, (int, float)):
                    raise ConfigError(f"{where}: scale {brief(key)}: the field is not numeric")
                value = current * value
            values[key] = value
    return base.with_values(values, where=where)


def paper_cases(base: Scenario | None = None) -> list[Case]:
    """The paper's set (its Table 3): nominal, +20 % I_yy, +15 % C_q, a 5 N m step torque at 5 s."""
    base = base or Scenario()
    return [
        Case("nominal", base),
        Case("+20% I_yy", modify(base, scale={"vehicle.inertia_yy_kg_m2": 1.2})),
        Case("+15% C_q", modify(base, scale={"vehicle.pitch_damping_n_m_s_rad": 1.15})),
        Case("step disturbance 5 N m at 5 s",
             base.replace(disturbances=base.disturbances + (Disturbance("step", 5.0, 5.0),))),
    ]


#: the link-fault cases: (name, the [controller] fields set; the seed fixed so each is reproducible)
LINK_FAULTS = (
    ("clean link", {}),
    ("10 % of frames lost", {"controller.sil_loss": 0.10}),
    ("10 % of frames duplicated", {"controller.sil_duplicate": 0.10}),
    ("0-3 frames of jitter", {"controller.sil_jitter_frames": 3}),
    ("2 frames of delay", {"controller.sil_delay_frames": 2}),
)


def link_cases(base: Scenario, address: str, *, seed: int = 1) -> list[Case]:
    """The link-fault cases for an external flight computer at ``address`` (lockstep, seeded):
    a clean link, then each fault alone, so the table shows what each does to the metrics."""
    ext = base.with_values({"controller.type": "external", "controller.sil_address": address,
                            "controller.sil_seed": seed})
    return [Case(name, ext.with_values(v).replace(name=re.sub(r"[^A-Za-z0-9]+", "-", name).strip("-")))
            for name, v in LINK_FAULTS]


def fidelity_cases(base: Scenario | None = None) -> list[Case]:
    """The built-in fidelity cases, one per :func:`~mpbft_mj.campaigns.stress.builtin_stresses`
    knob at its nominal value: a 50 ms servo lag, a 60 deg/s gimbal rate limit, 0.05 deg of pitch
    sensor noise, and a moderate (3-sigma) 1-cos crosswind gust at 5 s."""
    from .stress import builtin_stresses

    base = base or Scenario()
    out = []
    for stress in builtin_stresses(base):
        name = stress.case
        out.append(Case(name, stress.apply(base, stress.nominal, 0).replace(name=re.sub(r"[^A-Za-z0-9]+", "-", name).strip("-"))))
    return out


def load_cases(path: str | Path) -> list[Case]:
    """The cases of a robustness file (see :func:`load_set`)."""
    return load_set(path)[1]


def load_set(path: str | Path, *, cases: bool = True) -> tuple[Scenario, list[Case]]:
    """A robustness file: the base scenario's tables plus ``[[case]]`` entries, each with ``name``,
    optional ``scale = {...}``, ``set = {...}`` and ``[[case.disturbance]]``. Without cases, the
    paper's set is flown on the file's base scenario. Returns the base and the cases (none when
    ``cases`` is false: only the base is wanted)."""
    path = Path(path)
    data = read_toml(path, "robustness file")
    raw_cases = data.pop("case", [])
    base = Scenario.from_dict(data, source=str(path))
    if isinstance(raw_cases, Mapping):
        raw_cases = [raw_cases]
    if not isinstance(raw_cases, list):
        raise ConfigError(f"{path}: [[case]] must be an array of tables, got {brief(raw_cases)}")
    if base.mode != "pitch-step":
        raise ConfigError(f"{path}: mode = {base.mode!r}: robustness sets and tuning score pitch steps; fly "
                          "landings and launches with flight-test or monte-carlo")
    if not cases:
        return base, []
    if not raw_cases:
        return base, paper_cases(base)
    out: list[Case] = []
    for i, raw in enumerate(raw_cases):
        where = f"{path}: case {i + 1}"
        if not isinstance(raw, Mapping):
            raise ConfigError(f"{where}: must be a table (name = ..., scale = {{...}}, set = {{...}}), got {brief(raw)}")
        unknown = sorted(set(raw) - {"name", "scale", "set", "disturbance"})
        if unknown:
            raise ConfigError(f"{where}: unknown key(s) {', '.join(map(repr, unknown))}; valid: name, scale, set, disturbance")
        name = raw.get("name")
        if not isinstance(name, str) or not name:
            raise ConfigError(f"{where}: needs a non-empty name")
        scenario = modify(base, scale=raw.get("scale"), set_=raw.get("set"), where=where)
        extra = parse_disturbances(raw.get("disturbance", []), "case.disturbance", where)
        out.append(Case(name, scenario.replace(name=name, disturbances=scenario.disturbances + extra)))
    check_folders(out, where=str(path))
    return base, out


def check_folders(cases: list[Case], where: str = "robustness set") -> None:
    """Each case gets a folder of its own: refuse names that differ only in case and punctuation."""
    seen: dict[str, str] = {}
    for c in cases:
        if c.slug in seen:
            raise ConfigError(f"{where}: cases {seen[c.slug]!r} and {c.name!r} would share the folder {c.slug!r}; "
                              "give names that differ in more than case and punctuation")
        seen[c.slug] = c.name


@dataclass
class CaseResult:
    case: Case
    result: FlightTestResult | None
    poles: linear.PoleSummary
    disturbance: dict[str, float | None] | None
    error: str | None = None
    paths: dict[str, Path] = field(default_factory=dict)
    #: the samples flown of a case that stopped early (drawn clipped and flagged in the overlay)
    partial: Any = None

    @property
    def passed(self) -> bool:
        return self.result is not None and self.result.verdict.overall


def disturbance_scores(result: FlightTestResult, undisturbed_theta_rad: np.ndarray) -> dict[str, float | None]:
    """The disturbance metrics of the module docstring."""
    s = result.scenario
    t_d = min(d.start_s for d in s.disturbances)
    tr = result.trace
    after = tr.t_s >= t_d - 1e-9
    err = np.degrees(tr.theta_ref_rad - tr.theta_rad)
    band = s.thresholds.settling_band * abs(s.command.step_deg)
    rec = time_into_band(tr.t_s[after] - t_d, np.abs(err[after]), band)
    effect = np.degrees(np.abs(tr.theta_rad - undisturbed_theta_rad))[after]
    return {
        "onset_s": t_d,
        "peak_deviation_deg": float(np.max(np.abs(err[after]))),
        "disturbance_effect_deg": float(np.max(effect)),
        "recovery_time_s": rec,
        "final_error_deg": float(abs(err[-1])),
    }


def _case_result(case: Case, outcome: Any, calm: Trace | None) -> CaseResult:
    """What a case's written flight test (``outcome``) scores as; ``calm``: its undisturbed twin's
    trace, for a disturbed case's recovery scores."""
    poles = _poles(case.scenario)
    if outcome.result is None:
        return CaseResult(case, None, poles, None, error=str(outcome.error) or type(outcome.error).__name__,
                          partial=outcome.trace, paths=outcome.paths)
    dist = None
    if case.scenario.disturbances and calm is not None and calm.complete:  # else nothing to score against
        dist = disturbance_scores(outcome.result, calm.theta_rad)
    return CaseResult(case, outcome.result, poles, dist, paths=outcome.paths)


def run_cases(cases: list[Case], out_dir: Path, *, recordings: bool = True,
              into: list[CaseResult] | None = None, progress: bool | None = None) -> list[CaseResult]:
    """Fly every case into ``out_dir/<case>/`` and score it. Results are appended to ``into`` (a
    new list by default) as each case ends, so a caller that catches ``KeyboardInterrupt`` still
    holds the cases done; Ctrl-C stops the whole set (every case keeps its partial results and is
    listed as stopped), it is then raised again. A silent external flight computer
    (:class:`~mpbft_mj.errors.LinkError`) stops the set at its case: the cases flown before it are
    scored and written as usual, that one as stopped, the rest not flown; then it is raised. ``progress``: a bar on stderr (default: when
    stderr is a terminal)."""
    from ..engine import fly_many
    from ..files import prepare_out_dir

    check_folders(cases)
    results = [] if into is None else into
    # The cases fly side by side in the one engine (and the calm twins of the disturbed ones,
    # for their recovery scores); then each case's results are scored and written in turn.
    calm_of = [i for i, case in enumerate(cases) if case.scenario.disturbances]
    flights = [case.scenario for case in cases] + [cases[i].scenario.replace(disturbances=()) for i in calm_of]
    import sys

    from tqdm import tqdm

    bar = tqdm(total=sum(f.sim.n_samples for f in flights), unit="sample", unit_scale=True, desc="robustness set",
               disable=not (progress if progress is not None else sys.stderr.isatty()), leave=False)
    try:  # a case the engine refuses stops the set here, before any folder is written
        traces = fly_many(flights, progress=bar.update)
    except KeyboardInterrupt as exc:
        bar.close()
        traces = getattr(exc, "traces", [])
        # every case keeps what was flown of it (the cases fly side by side), listed as stopped
        for case, trace in zip(cases, traces):
            folder = prepare_out_dir(out_dir / case.slug, overwrite=True)
            trace.complete = False
            trace.stop_reason = trace.stop_reason or "KeyboardInterrupt"
            outcome = run_flight_test(case.scenario, folder, plots=False, recording=RecordingOptions(enabled=recordings),
                                      flown=trace)
            results.append(CaseResult(case, None, _poles(case.scenario), None, error="KeyboardInterrupt",
                                      paths=outcome.paths, partial=trace))
        raise
    except LinkError as exc:  # an external flight computer went silent: the cases before it stand
        traces, silent = list(getattr(exc, "traces", [])), exc
    else:
        silent = None
    finally:
        bar.close()
    calm = {i: traces[len(cases) + j] for j, i in enumerate(calm_of) if len(cases) + j < len(traces)}
    for i, case in enumerate(cases[:len(traces)]):
        folder = prepare_out_dir(out_dir / case.slug, overwrite=True)  # the set's own folder, refused or not above
        try:
            outcome = run_flight_test(case.scenario, folder, plots=False,
                                      recording=RecordingOptions(enabled=recordings), flown=traces[i])
        except InterruptedAfterWriting as exc:  # Ctrl-C as its files were written: they are whole, and listed
            results.append(_case_result(case, exc.outcome, calm.get(i)))
            raise
        results.append(_case_result(case, outcome, calm.get(i)))
        if outcome.result is None and isinstance(outcome.error, KeyboardInterrupt):
            raise KeyboardInterrupt
    if silent is not None:
        raise silent
    return results


def fidelity_verdicts(results: list[CaseResult], base_verdicts: Mapping[str, bool],
                      names: set[str]) -> dict[str, dict[str, list[str]]]:
    """For each case named in ``names``: the requirements it fails, and those of them that the
    base scenario (``base_verdicts``, the same flight without the case's change) meets."""
    from .stress import REQUIREMENTS

    out = {}
    for r in results:
        if r.case.name not in names:
            continue
        v = r.result.verdict.as_dict() if r.result is not None else {k: False for k in REQUIREMENTS}
        fails = [k for k in REQUIREMENTS if v[k] is False]  # None: does not apply
        out[r.case.name] = {"fails": fails, "newly_failed": [k for k in fails if base_verdicts[k]]}
    return out


def _poles(scenario):
    """The linear loop's poles, None for a controller without a linear model."""
    return linear.pole_summary(linear.closed_loop_poles(scenario)) if linear.has_linear_loop(scenario) else None


def _linear_label(r: CaseResult) -> str:
    """The linear model's verdict, with what it leaves out of this case beside it, and a word
    when the flown vehicle did what the linear model cannot (swung wide to the end of the run)."""
    from ..evaluation.pitch_step import linear_model_gaps

    if r.poles is None:
        return "no linear model"
    text = "stable" if r.poles.stable else "UNSTABLE"
    gaps = [g.split(" (")[0] for g in linear_model_gaps(r.case.scenario)]
    if gaps:
        text += f" without {', '.join(gaps)}"
    if r.result is not None:
        tr, s = r.result.trace, r.case.scenario
        tail = tr.t_s >= tr.t_s[-1] - 0.25 * (tr.t_s[-1] - tr.t_s[0])
        swing = float(np.ptp(tr.theta_deg[tail])) if tail.any() else 0.0
        if r.result.metrics.settling_time_s is None and swing > abs(s.command.step_deg or 1.0):
            text += f"; flown: still swinging {swing:.3g} deg peak to peak at the end"
    from ..linear import describing

    if describing.applies(r.case.scenario):  # what the actuator's limits can sustain
        cycles = [c for c in describing.limit_cycles(r.case.scenario) if c.stable]
        text += "; describing function: " + ("; ".join(c.brief() for c in cycles) if cycles else "no limit cycle")
    return text


def to_json(results: list[CaseResult]) -> dict[str, Any]:
    cases = []
    for r in results:
        entry: dict[str, Any] = {
            "name": r.case.name,
            "linear_poles": None if r.poles is None else [[p.real, p.imag] for p in r.poles.poles],
            "linear_stable": None if r.poles is None else r.poles.stable,
            "error": r.error,
        }
        if r.result is not None:
            entry["metrics"] = r.result.to_json()
        from ..linear import describing

        if describing.applies(r.case.scenario):
            entry["describing_function"] = describing.to_json(r.case.scenario)
        if r.disturbance is not None:
            entry["disturbance"] = r.disturbance
            entry["recovered"] = r.disturbance["recovery_time_s"] is not None
        entry["passed"] = r.passed
        cases.append(entry)
    return {"cases": cases, "all_passed": all(r.passed for r in results)}


def table_rows(results: list[CaseResult]) -> list[list[str]]:
    def f(x: float | None, unit: str = "") -> str:
        return "never" if x is None else f"{x:.4g}{unit}"

    rows = []
    for r in results:
        if r.result is None:
            rows.append([r.case.name, "-", "-", "-", "-", "UNSTABLE" if r.poles is not None and not r.poles.stable
                         else "stopped", "FAIL"])
            continue
        m = r.result.metrics
        stab = _linear_label(r)
        if r.disturbance is not None:
            rec = r.disturbance["recovery_time_s"]
            stab += ", recovered" if rec is not None else ", not back in band"
        rows.append([r.case.name, f(m.overshoot_pct, " %"), f(m.settling_time_s, " s"), f(m.steady_state_error_deg, " deg"),
                     f(m.peak_actuator_demand_rad, " rad"), stab, "PASS" if r.passed else "FAIL"])
    return rows


def format_table(results: list[CaseResult]) -> str:
    from tabulate import tabulate

    out = [tabulate(table_rows(results), headers=["case", "overshoot", "settling", "steady-state error",
                                                   "peak gimbal demand", "linear model", "verdict"])]
    for r in results:
        if r.disturbance is not None:
            d = r.disturbance
            rec = "never" if d["recovery_time_s"] is None else f"{d['recovery_time_s']:.3g} s"
            out.append(f"{r.case.name}: after the onset at {d['onset_s']:g} s, peak deviation from the command "
                       f"{d['peak_deviation_deg']:.4g} deg, of which the torque itself caused at most "
                       f"{d['disturbance_effect_deg']:.3g} deg; back in the band: {rec}; final error "
                       f"{d['final_error_deg']:.4g} deg")
        if r.error:
            out.append(f"{r.case.name}: {r.error}")
    return "\n".join(out)


def overlay_plot(results: list[CaseResult], path: Path) -> Path:
    """Every case's pitch on one axis. The axis is scaled to the command and the cases that stay
    near it, so one case that diverges or swings wide does not flatten the others: it is drawn
    clipped, dashed, and flagged where it leaves the axis (and where a diverged one stopped)."""
    from ..sinks.plots import figure

    fig = figure((9, 5))
    ax = fig.add_subplot()
    flown = [(r, r.result.trace if r.result is not None else r.partial) for r in results]
    flown = [(r, tr) for r, tr in flown if tr is not None and len(tr.t_s)]
    if flown:
        ref = flown[0][1]
        ax.plot(ref.t_s, ref.theta_ref_deg, "k--", lw=1, label="command")
        span = max(float(np.ptp(ref.theta_ref_deg)), 1.0)
        lo, hi = float(np.min(ref.theta_ref_deg)) - span, float(np.max(ref.theta_ref_deg)) + span
        # widen to every case that stays within three command spans: those are drawn whole
        for r, tr in flown:
            y = tr.theta_deg
            if r.result is not None and np.all(np.isfinite(y)) and y.min() > lo - 2 * span and y.max() < hi + 2 * span:
                lo, hi = min(lo, float(y.min())), max(hi, float(y.max()))
        pad = 0.05 * (hi - lo)
        lo, hi = lo - pad, hi + pad
        for r, tr in flown:
            y = tr.theta_deg
            outside = ~((y >= lo) & (y <= hi))
            label = r.case.name
            style = {"lw": 1.4}
            if r.result is None:
                label += f" (stopped at t={tr.t_s[-1]:.2f} s)"
                style = {"lw": 1.2, "ls": "--"}
            elif outside.any():
                label += f" (leaves the axis at t={tr.t_s[np.argmax(outside)]:.2f} s)"
                style = {"lw": 1.2, "ls": "--"}
            line, = ax.plot(tr.t_s, np.clip(y, lo, hi), label=label, **style)
            if outside.any() or r.result is None:
                k = int(np.argmax(outside)) if outside.any() else len(y) - 1
                ax.plot([tr.t_s[k]], [float(np.clip(y[k], lo, hi))], "x", color=line.get_color(), ms=9, mew=2)
        ax.set_ylim(lo, hi)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("pitch (deg)")
    ax.set_title("Robustness set: pitch response of every case (MuJoCo)")
    ax.grid(alpha=0.3)
    if ax.get_lines():
        ax.legend(loc="lower right", fontsize=8)
    else:
        ax.text(0.5, 0.5, "no case flew", transform=ax.transAxes, ha="center")
    save_figure(fig, path, dpi=110)
    return path


def write_outputs(results: list[CaseResult], out_dir: Path, *, extra: Mapping[str, Any] | None = None) -> dict[str, Path]:
    paths = {"json": out_dir / "robustness.json", "overlay": out_dir / "overlay.png"}
    overlay_plot(results, paths["overlay"])
    write_json({**to_json(results), **(extra or {})}, paths["json"])  # last: its presence means the set is whole
    return paths
