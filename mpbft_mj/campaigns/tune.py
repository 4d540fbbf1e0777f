"""Gain tuning on the linear model, verified in MuJoCo.

The search minimises a stated cost (the sum over the robustness cases of ITAE by default) subject to
every requirement threshold on every case, and optionally the gimbal limit, with
``scipy.optimize.differential_evolution`` over ``log10`` of the gains. Each evaluation scores the
exact sampled-data linear model of every case (the same model the flight test cross-checks to
1e-4 deg) with the same metrics code as the flights; responses are computed in closed form from the
eigen-decomposition of the discrete closed loop, so an evaluation of four 20 s cases takes a few
milliseconds. Thresholds are tightened by a margin during the search (5 % by default) so that the
nonlinear MuJoCo flights, which differ from the linear model by a few thousandths of a degree, still
pass. The winner is then flown in MuJoCo on every case and judged there.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from .. import linear
from ..config import ControllerConfig
from ..errors import ConfigError
from ..evaluation.metrics import StepMetrics
from ..evaluation.scoring import score_trace
from ..linear.sampled import Grid, _Unstable, fast_response, sampled_loop
from .robustness import Case

COSTS = ("itae", "iae")


@dataclass(frozen=True)
class Evaluation:
    cost: float
    violation: float
    binding: list[str]
    metrics: list[StepMetrics | None]


def evaluate_gains(cases: Sequence[Case], gains: ControllerConfig, *, cost: str = "itae", margin: float = 0.05,
                   gimbal_limit_rad: float | None = None, stride: int = 1,
                   grids: Sequence[Grid] | None = None) -> Evaluation:
    """Cost and constraint violation of ``gains`` on every case (linear, sampled-data), scored on
    every ``stride``-th sample and the samples at each input change (``grids``, when given, are
    the cases' precomputed :class:`Grid`)."""
    total, viol, binding, mets = 0.0, 0.0, [], []
    for n_case, case in enumerate(cases):
        s = case.scenario.replace(controller=gains)
        grid = grids[n_case] if grids is not None else Grid.of(s, stride)
        A, B, C, D = sampled_loop(s)
        t = grid.t_s[grid.idx]
        try:
            resp = fast_response(s, A, B, C, D, grid)
        except _Unstable:
            resp = None
        else:
            if resp is None:  # ramps or an ill-conditioned basis: the general (slower) route
                t = grid.t_s
                lr = linear.response(s, sampled_data=True, t_s=t)
                resp = (lr.theta_rad, lr.u_rad) if np.all(np.isfinite(lr.theta_rad)) else None
        if resp is None:
            mets.append(None)
            viol += 100.0
            binding.append(f"{case.name}: closed loop unstable")
            continue
        theta, u = resp
        m = score_trace(s, t, theta, u)
        mets.append(m)
        total += m.itae_deg_s2 if cost == "itae" else m.iae_deg_s
        th = s.thresholds
        f = 1.0 - margin
        checks = [
            ("rise time", m.rise_time_s, th.rise_time_s * f, "max"),
            ("settling time", m.settling_time_s, th.settling_time_s * f, "max"),
            ("overshoot", m.overshoot_pct, th.overshoot_pct * f, "max"),
            ("steady-state error", m.steady_state_error_deg, th.steady_state_error_deg * f, "max"),
            ("damping ratio", m.damping_ratio, th.damping_ratio_min * (1.0 + margin), "min"),
        ]
        if gimbal_limit_rad is not None:
            checks.append(("peak gimbal demand", m.peak_actuator_demand_rad, gimbal_limit_rad * f, "max"))
        for label, value, bound, kind in checks:
            if value is None:
                if label == "damping ratio":
                    continue  # no overshoot: zeta >= 1
                viol += 10.0
                binding.append(f"{case.name}: {label} never reached")
                continue
            excess = (value / bound - 1.0) if kind == "max" else (1.0 - value / bound)
            if excess > 0:
                viol += excess
                binding.append(f"{case.name}: {label} {value:.4g} vs {'<' if kind == 'max' else '>'} {bound:.4g}")
    return Evaluation(total, viol, binding, mets)


@dataclass
class TuneResult:
    gains: ControllerConfig
    evaluation: Evaluation
    feasible: bool
    evaluations: int
    by_mode: dict[str, dict[str, Any]]


def check_cases(cases) -> None:
    """What tune cannot search on, refused in one line before any work: no cases, actuator or
    sensor models, a 6-DOF plant other than the paper's (the physical gimbal, the roll loop), a
    controller other than the PID."""
    if not cases:
        raise ConfigError("tune: no cases")
    if any(c.scenario.actuator.enabled or c.scenario.sensor.enabled for c in cases):
        raise ConfigError("tune searches on the ideal-actuator, ideal-sensor linear model: switch [actuator] and "
                          "[sensor] off in the tuning cases (then fly the result with them on)")
    own = [c.name for c in cases if c.scenario.sim.dof == 6 and (c.scenario.sim.gimbal != "ideal-torque"
                                                                  or c.scenario.command.axis == "roll")]
    if own:
        raise ConfigError(f"tune searches on the paper's linear plant: case {own[0]!r} flies the 6-DOF vehicle's "
                          "physical gimbal or roll loop, a different plant (tune the pitch loop with "
                          "gimbal = 'ideal-torque', or by hand against linear.gimbal_plant)")
    base = cases[0].scenario.controller
    if base.type != "pid":
        raise ConfigError(f"mpbft tune tunes the PID's gains: controller.type = {base.type!r} is not a PID "
                          "(tune your own controller in its own design code; fly it with robustness and monte-carlo)")


def tune(cases: Sequence[Case], *, cost: str = "itae", margin: float = 0.05, gimbal_limit_rad: float | None = None,
         derivative_modes: Sequence[str] | None = None, tune_filter: bool = False, seed: int = 0,
         maxiter: int = 50, popsize: int = 10, search_stride: int = 10, polish_evals: int = 60,
         progress: bool | None = None) -> TuneResult:
    """Search the gains (and optionally the filter and derivative mode); see the module doc.
    ``progress``: a bar of the linear-model evaluations on stderr (default: when stderr is a
    terminal; the total is the search's most, it may stop sooner)."""
    import sys

    from scipy.optimize import differential_evolution, minimize
    from tqdm import tqdm

    if cost not in COSTS:
        raise ConfigError(f"--cost {cost!r}: must be one of {', '.join(COSTS)}")
    check_cases(cases)
    base = cases[0].scenario.controller
    modes = list(derivative_modes or [base.derivative_on])
    bounds = [(-1.0, 2.5), (-2.0, 2.3), (-2.0, 2.0)] + ([(math.log10(0.005), math.log10(0.5))] if tune_filter else [])
    # The grids do not depend on the gains: coarse ones for the global search, full ones to polish.
    coarse = [Grid.of(c.scenario, search_stride) for c in cases]
    fine = [Grid.of(c.scenario, 1) for c in cases]
    best: TuneResult | None = None
    by_mode = {}
    count = {"n": 0}
    ndim = len(bounds)
    bar = tqdm(total=len(modes) * ((maxiter + 1) * popsize * ndim + polish_evals), unit="eval",
               desc="tuning on the linear model", leave=False,
               disable=not (progress if progress is not None else sys.stderr.isatty()))
    for mode in modes:
        def gains_of(x: np.ndarray) -> ControllerConfig:
            kw = {"kp": 10 ** x[0], "ki": 10 ** x[1], "kd": 10 ** x[2], "derivative_on": mode, "output_limit_rad": None}
            if tune_filter:
                kw["derivative_filter_s"] = 10 ** x[3]
            return dataclasses.replace(base, **kw)

        def objective(x: np.ndarray, grids: Sequence[Grid]) -> float:
            count["n"] += 1
            bar.update(1)
            if np.any(x < [b[0] for b in bounds]) or np.any(x > [b[1] for b in bounds]):
                return 1e12
            ev = evaluate_gains(cases, gains_of(x), cost=cost, margin=margin, gimbal_limit_rad=gimbal_limit_rad,
                                grids=grids)
            return ev.cost + 1e4 * ev.violation

        res = differential_evolution(objective, bounds, args=(coarse,), seed=seed, maxiter=maxiter, popsize=popsize,
                                     tol=1e-8, polish=False, init="sobol", updating="deferred")
        x = res.x
        if polish_evals > 0:  # refine on every sample: the coarse grid misplaces a kick's peak slightly
            local = minimize(objective, x, args=(fine,), method="Nelder-Mead",
                             options={"maxfev": polish_evals, "xatol": 1e-4, "fatol": 1e-6})
            if local.fun <= objective(x, fine):
                x = local.x
        g = gains_of(x)
        ev = evaluate_gains(cases, g, cost=cost, margin=margin, gimbal_limit_rad=gimbal_limit_rad, grids=fine)
        by_mode[mode] = {"kp": g.kp, "ki": g.ki, "kd": g.kd, "tau_f": g.derivative_filter_s, "cost": ev.cost,
                         "violation": ev.violation, "binding": ev.binding}
        cand = TuneResult(g, ev, ev.violation <= 1e-3, count["n"], by_mode)  # 1e-3: inside the margin
        if best is None or (cand.feasible, -cand.evaluation.cost - 1e4 * cand.evaluation.violation) > (
                best.feasible, -best.evaluation.cost - 1e4 * best.evaluation.violation):
            best = cand
    bar.close()
    assert best is not None
    best.evaluations = count["n"]
    return best


def verify(cases: Sequence[Case], gains: ControllerConfig, out_dir, *, recordings: bool = True, into: list | None = None):
    """Fly every case in MuJoCo with ``gains`` (into ``out_dir``) and judge it there (appended to
    ``into`` as each ends, see :func:`~mpbft_mj.campaigns.robustness.run_cases`)."""
    from .robustness import run_cases

    tuned = [Case(c.name, c.scenario.replace(controller=dataclasses.replace(gains, gimbal_limit_deg=c.scenario.controller.gimbal_limit_deg)))
             for c in cases]
    return run_cases(tuned, out_dir, recordings=recordings, into=into)


def passes(case_result, gimbal_limit_rad: float | None) -> bool:
    """A verified case passes every threshold in MuJoCo, and the gimbal limit when one was asked."""
    if not case_result.passed:
        return False
    peak = case_result.result.metrics.peak_actuator_demand_rad
    return gimbal_limit_rad is None or (peak is not None and peak <= gimbal_limit_rad)


def format_comparison(tuned_results, paper_results, result: TuneResult, *, gimbal_limit_rad: float | None = None) -> str:
    from tabulate import tabulate

    def f(x: float | None, unit: str = "", none: str = "never") -> str:
        return none if x is None else f"{x:.4g}{unit}"

    rows = []
    for label, results in (("tuned", tuned_results), ("paper gains", paper_results)):
        for r in results:
            if r.result is None:
                rows.append([label, r.case.name, "-", "-", "-", "-", "-", "-", "FAIL (" + (r.error or "stopped") + ")"])
                continue
            m = r.result.metrics
            rows.append([label, r.case.name, f(m.rise_time_s, " s"), f(m.settling_time_s, " s"), f(m.overshoot_pct, " %"),
                         f(m.steady_state_error_deg, " deg"), f(m.damping_ratio, none="n/a (no overshoot)"),
                         f(m.peak_actuator_demand_rad, " rad"), "PASS" if passes(r, gimbal_limit_rad) else "FAIL"])
    g = result.gains
    head = (f"tuned gains: Kp={g.kp:.5g} Ki={g.ki:.5g} Kd={g.kd:.5g} tau_f={g.derivative_filter_s:.4g} s, derivative on "
            f"{g.derivative_on} ({result.evaluations} linear-model evaluations; cost "
            f"{result.evaluation.cost:.4g})")
    if gimbal_limit_rad is not None:
        head += f"; gimbal limit {math.degrees(gimbal_limit_rad):.4g} deg required"
    if not result.feasible:
        head += "\nNO gains in the search range meet every requirement on the linear model; binding: " + "; ".join(
            result.evaluation.binding[:6])
    table = tabulate(rows, headers=["gains", "case", "rise", "settling", "overshoot", "ss error", "zeta",
                                    "peak gimbal", "MuJoCo verdict"])
    return head + "\n\nverified in MuJoCo:\n" + table


def write_tuned(out_dir, cases: Sequence[Any], gains: Any, tuned: Sequence[Any], paper: Sequence[Any]) -> dict[str, Any]:
    """``tuned.toml`` (the first case's scenario with the tuned gains: fly it again with
    ``mpbft flight-test --config``) and ``tuned_vs_paper.png`` (that case's pitch with the tuned
    gains and with the paper's, as MuJoCo flew them)."""
    from pathlib import Path

    from .. import files
    from ..sinks.plots import figure

    out_dir = Path(out_dir)
    base = cases[0].scenario
    scenario = base.replace(name=f"{base.name}-tuned", controller=dataclasses.replace(
        gains, gimbal_limit_deg=base.controller.gimbal_limit_deg))
    paths = {"toml": out_dir / "tuned.toml", "plot": out_dir / "tuned_vs_paper.png"}
    files.write_text(paths["toml"], "# written by mpbft tune: the gains it found, in the first case's scenario\n"
                     + scenario.to_toml())
    fig = figure((9, 5))
    ax = fig.add_subplot()
    for label, results, style in (("tuned gains", tuned, "-"), ("paper's gains", paper, "--")):
        r = next((x for x in results if x.case.name == cases[0].name), None)
        trace = None if r is None else (r.result.trace if r.result is not None else r.partial)
        if trace is not None:
            ax.plot(trace.t_s, trace.theta_deg, style, lw=1.4, label=f"{label} (MuJoCo)")
            ref = trace
    if ax.get_lines():
        ax.plot(ref.t_s, ref.theta_ref_deg, "k:", lw=1, label="command")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("pitch (deg)")
    ax.set_title(f"{cases[0].name}: Kp={gains.kp:.4g} Ki={gains.ki:.4g} Kd={gains.kd:.4g} "
                 f"tau_f={gains.derivative_filter_s:.3g} s against the paper's")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    files.save_figure(fig, paths["plot"], dpi=100)
    return paths
