"""``mpbft tune``, ``linear``, ``paper`` and ``bench``: gain tuning, the linear model, the paper's
claims, and the speed benchmark.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from ..errors import ConfigError
from .common import (EXIT_INTERRUPTED, EXIT_OK, _add_scenario_args, _add_strict_arg, _float, _inert, _load_scenario,
                     _positive_float)


def cmd_tune(args: argparse.Namespace) -> int:
    import math

    from ..campaigns import robustness as rb
    from ..campaigns import tune as tn
    from ..files import deferred_interrupt, prepare_out_dir
    from ..sinks.report import write_json

    cases = rb.load_cases(args.config) if args.config else rb.paper_cases()
    modes = {"error": ["error"], "measurement": ["measurement"], "both": ["error", "measurement"],
             None: None}[args.derivative]
    if not 0.0 <= args.margin < 0.5:
        raise ConfigError(f"--margin {args.margin}: must be within [0, 0.5)")
    from ..config import MAX_SEED

    if not 0 <= args.seed <= MAX_SEED:
        raise ConfigError(f"--seed {args.seed}: must be within 0..{MAX_SEED}")
    limit = math.radians(args.gimbal_limit_deg) if args.gimbal_limit_deg is not None else None
    tn.check_cases(cases)  # refused in one line before any folder or work
    _inert(args, [f"case {c.name!r}: {line}" for c in cases for line in c.scenario.inert_settings()])
    out_dir = prepare_out_dir(args.out, overwrite=args.overwrite)
    summary: dict = {"complete": False, "stop_reason": "KeyboardInterrupt", "stage": "searching gains on the linear model"}
    tuned: list = []
    paper: list = []
    try:
        print("searching gains on the linear model ...", file=sys.stderr)
        result = tn.tune(cases, cost=args.cost, margin=args.margin, gimbal_limit_rad=limit, derivative_modes=modes,
                         tune_filter=args.tune_filter, seed=args.seed)
        summary.update({
            "stage": "verifying in MuJoCo",
            "gains": {"kp": result.gains.kp, "ki": result.gains.ki, "kd": result.gains.kd,
                      "derivative_filter_s": result.gains.derivative_filter_s,
                      "derivative_on": result.gains.derivative_on},
            "cost": args.cost, "linear_cost": result.evaluation.cost, "linear_feasible": result.feasible,
            "binding": result.evaluation.binding, "by_mode": result.by_mode, "evaluations": result.evaluations,
            "gimbal_limit_rad": limit,
        })
        print("verifying in MuJoCo on every case ...", file=sys.stderr)
        tn.verify(cases, result.gains, out_dir / "tuned", into=tuned)
        rb.run_cases(cases, out_dir / "paper-gains", recordings=False, into=paper)
    except KeyboardInterrupt:
        with deferred_interrupt():
            summary.update({"verified_in_mujoco": rb.to_json(tuned), "paper_gains_in_mujoco": rb.to_json(paper)})
            write_json(summary, out_dir / "tune.json")
        print(f"mpbft: interrupted while {summary['stage']}; what is known is in {out_dir}/tune.json "
              "(complete: false)", file=sys.stderr)
        return EXIT_INTERRUPTED
    summary.update({"complete": True, "stop_reason": None, "verified_in_mujoco": rb.to_json(tuned),
                    "paper_gains_in_mujoco": rb.to_json(paper),
                    "all_cases_pass_in_mujoco": all(tn.passes(r, limit) for r in tuned)})
    del summary["stage"]
    with deferred_interrupt():
        tn.write_tuned(out_dir, cases, result.gains, tuned, paper)
        write_json(summary, out_dir / "tune.json")
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(tn.format_comparison(tuned, paper, result, gimbal_limit_rad=limit))
        print(f"\nresults in {out_dir}/: tune.json, tuned.toml (fly it again: mpbft flight-test --config "
              f"{out_dir}/tuned.toml), tuned_vs_paper.png, tuned/<case>/ (run.rrd, metrics.json, trace.csv)")
    return EXIT_OK


def cmd_linear(args: argparse.Namespace) -> int:
    from ..linear import describe, format_description

    scenario = _load_scenario(args)
    kind = scenario.controller.type
    if kind in ("python", "external"):
        raise ConfigError(f"mpbft linear: controller.type = {kind!r} has no linear model (a nonlinear or external "
                          "law); the plant's is the same as for the PID: run it without the controller change")
    six_own = scenario.sim.dof == 6 and (scenario.sim.gimbal != "ideal-torque" or scenario.command.axis == "roll")
    if six_own:  # a 6-DOF loop with a plant of its own: the physical gimbal's, or the roll loop's
        desc = _describe_six_dof_loop(scenario, args)
    elif kind == "statespace":
        desc = _describe_statespace(scenario, args)
    else:
        desc = describe(scenario)
        if not args.json:
            print(format_description(desc))
    from ..linear import describing

    if describing.applies(scenario):  # what the actuator's limits can sustain (harmonic balance)
        desc["describing_function"] = describing.to_json(scenario)
        if not args.json:
            print(describing.summary(scenario))
    if scenario.guidance.active(scenario):  # the landing guidance's position loop around the attitude loop
        from ..linear import guidance

        why = guidance.applies(scenario)
        desc["guidance"] = guidance.margins(scenario).as_dict() if why is None else {"missing": why}
        if not args.json:
            print(guidance.summary(scenario) if why is None else f"Landing guidance: no linear model: {why}")
    if args.json:
        print(json.dumps(desc, indent=2))
    if args.plots:
        from ..engine import fly
        from ..files import prepare_out_dir
        from ..sinks.linear_plots import check_drawable, write_linear_plots

        check_drawable(scenario)  # refused before the folder is made
        out_dir = prepare_out_dir(args.out, overwrite=args.overwrite)
        paths = write_linear_plots(scenario, out_dir, fly(scenario))
        print(f"plots in {out_dir}/: {', '.join(p.name for p in paths.values())}", file=sys.stderr if args.json else sys.stdout)
    return EXIT_OK



def _describe_six_dof_loop(scenario, args: argparse.Namespace) -> dict:
    """``mpbft linear`` for a 6-DOF loop with a plant of its own (the physical gimbal's, or the
    roll loop's): the plant's matrices and the closed-loop poles, printed unless ``--json``."""
    import numpy as np

    from .. import linear
    from ..gnc.controllers import describe as describe_law

    kind = scenario.controller.type
    # the roll loop is the roll PID's under a state-space law too; the physical gimbal's, the PID's only
    if not linear.has_linear_loop(scenario) or (kind != "pid" and scenario.command.axis != "roll"):
        raise ConfigError("mpbft linear: the 6-DOF vehicle's physical gimbal has a linear model for the built-in "
                          "PID only (without ramp disturbances); the roll loop for the PID or a state-space law")
    if args.plots:
        raise ConfigError("mpbft linear --plots draws the paper's plant; the 6-DOF vehicle's physical gimbal and "
                          "roll loop have their poles printed, not these plots yet")
    if scenario.command.axis == "roll":
        what = (f"roll loop: the roll PID (Kp {scenario.controller.roll_kp:g}, Ki {scenario.controller.roll_ki:g}, "
                f"Kd {scenario.controller.roll_kd:g} N m per rad) on the roll inertia "
                f"{scenario.vehicle.roll_inertia_kg_m2():.5g} kg m^2 (linear.roll_response)")
        plant = None
    else:
        what = ("physical thrust-force gimbal: the body and the nozzle linearised at small angles, its servo, the "
                "damping and the nozzle's reaction (linear.gimbal_plant), x = [theta, q, delta, delta_rate]")
        plant = linear.gimbal_plant(scenario)
    poles = linear.pole_summary(linear.closed_loop_poles(scenario))
    desc = {"controller": describe_law(scenario.controller), "model": what,
            "closed_loop_poles": [[z.real, z.imag] for z in poles.poles], "stable": poles.stable}
    if plant is not None:
        desc["plant"] = {"A": np.asarray(plant.A).tolist(), "B": np.asarray(plant.B).tolist()}
    if not args.json:
        print(f"{desc['controller']}\n{what}")
        if plant is not None:
            print("  A = " + "; ".join("[" + ", ".join(f"{v:.6g}" for v in row) + "]" for row in desc["plant"]["A"]))
            print("  B (delta, m_dist) = " + "; ".join("[" + ", ".join(f"{v:.6g}" for v in row) + "]"
                                                      for row in desc["plant"]["B"]))
        print("closed-loop poles: " + ", ".join(f"{z.real:.4g}{z.imag:+.4g}j" for z in poles.poles)
              + f" ({'stable' if poles.stable else 'UNSTABLE'}); least damped zeta {poles.least_damped_ratio:.3g}")
    return desc


def _describe_statespace(scenario, args: argparse.Namespace) -> dict:
    """``mpbft linear`` for a state-space law: the PID's transfer functions and Routh tables do not
    apply; the closed-loop poles and the margins do."""
    from .. import linear
    from ..gnc.controllers import describe as describe_law

    poles = linear.pole_summary(linear.closed_loop_poles(scenario))
    desc = {"controller": describe_law(scenario.controller),
            "closed_loop_poles": [[z.real, z.imag] for z in poles.poles], "stable": poles.stable}
    if linear.has_continuous_loop(scenario):
        m = linear.margins(scenario)
        desc["margins"] = {"gain_margin_db": m.gain_margin_db, "phase_margin_deg": m.phase_margin_deg,
                           "gain_crossover_rad_s": m.gain_crossover_rad_s}
    if not args.json:
        print(f"{desc['controller']}\nclosed-loop poles: " + ", ".join(f"{z.real:.4g}{z.imag:+.4g}j" for z in poles.poles)
              + f" ({'stable' if poles.stable else 'UNSTABLE'}; from the exact sampled-data loop as ln(z)/T when "
              "the controller is discrete)")
        if "margins" in desc:
            mm = desc["margins"]
            gm = ("infinite (the phase never crosses -180 deg)" if mm["gain_margin_db"] is None else
                  f"{mm['gain_margin_db']:.3g} dB")
            print(f"loop margins: gain margin {gm}; phase margin {mm['phase_margin_deg']:.4g} deg at "
                  f"{mm['gain_crossover_rad_s']:.4g} rad/s")
    return desc

def cmd_paper(args: argparse.Namespace) -> int:
    from ..config import Scenario
    from ..engine import fly
    from ..evaluation import evaluate
    from ..sinks.paper import format_table2

    result = evaluate(fly(Scenario()))
    print("Paper Table 2 (claims) beside this simulation of the paper's own model and gains\n")
    print(format_table2(result))
    return EXIT_OK


def cmd_bench(args: argparse.Namespace) -> int:
    from ..bench import format_bench, run_bench

    if not 1 <= args.repeats <= 100:
        raise ConfigError(f"--repeats {args.repeats}: must be within 1..100")
    say = (lambda text: print(text + " ...", file=sys.stderr, flush=True)) if sys.stderr.isatty() else None
    results = run_bench(_load_scenario(args), repeats=args.repeats, flightgear_timing_s=0.0 if args.quick else 10.5,
                        campaign_runs=0 if args.quick else 1000, say=say)
    print(json.dumps(results, indent=2) if args.json else format_bench(results))
    return EXIT_OK


def add_parsers(sub: Any) -> None:
    """Declare tune, linear, paper, bench on the subparsers ``sub``."""
    _parser_tune(sub)
    _parser_linear(sub)
    _parser_paper(sub)
    _parser_bench(sub)


def _parser_tune(sub: Any) -> None:
    """``mpbft tune``'s options."""
    p = sub.add_parser("tune", help="search PID gains that meet every requirement on the robustness set")
    p.add_argument("--config", metavar="FILE.toml", help="robustness file (default: the paper's four cases)")
    _add_strict_arg(p)
    p.add_argument("--cost", default="itae", choices=("itae", "iae"), help="minimised: the sum over the cases")
    p.add_argument("--margin", type=_float, default=0.05, help="thresholds tightened by this fraction in the search")
    p.add_argument("--gimbal-limit-deg", type=_positive_float, default=None, help="also require peak |u| below this")
    p.add_argument("--derivative", choices=("error", "measurement", "both"), default=None,
                   help="derivative mode(s) to search (default: the scenario's)")
    p.add_argument("--tune-filter", action="store_true", help="also search the derivative filter time constant")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", metavar="DIR")
    p.add_argument("--overwrite", action="store_true", help="replace the results already in --out (refused otherwise)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_tune)


def _parser_linear(sub: Any) -> None:
    """``mpbft linear``'s options."""
    p = sub.add_parser("linear", help="the analytic linear model: matrices, transfer functions, Routh, poles, margins")
    _add_scenario_args(p)
    p.add_argument("--json", action="store_true")
    p.add_argument("--plots", action="store_true",
                   help="also draw bode.png (margins marked), root_locus.png (Kp swept), nyquist.png and step.png "
                        "(the linear model beside MuJoCo)")
    p.add_argument("--out", metavar="DIR", help="with --plots: output folder (default runs/<timestamp>/)")
    p.add_argument("--overwrite", action="store_true", help="replace the plots already in --out")
    p.set_defaults(func=cmd_linear)


def _parser_paper(sub: Any) -> None:
    """``mpbft paper``'s options."""
    p = sub.add_parser("paper", help="the paper's Table 2 claims beside this simulation and the linear model")
    p.set_defaults(func=cmd_paper)


def _parser_bench(sub: Any) -> None:
    """``mpbft bench``'s options."""
    p = sub.add_parser("bench", help="simulation speed against a plain mj_step loop, in one run")
    _add_scenario_args(p, gains=False)
    p.add_argument("--repeats", type=int, default=3, help="best of N (default 3)")
    p.add_argument("--quick", action="store_true", help="skip the 10 s paced FlightGear timing and the campaign")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_bench)
