"""The seed paper's Table 2, quoted as claims, beside what this simulation and the linear model give.

The claims below are the paper's printed numbers and appear only in this comparison, always
labelled as claims. Every other number in the comparison is computed. (The paper's results are not
reproducible from its own model and gains; this view shows by how much.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tabulate import tabulate

from ..evaluation.pitch_step import FlightTestResult

#: Paper, Table 2 (claims): metric key -> (label, claimed value, unit).
TABLE2_CLAIMS: dict[str, tuple[str, float, str]] = {
    "rise_time_s": ("Rise time (10-90 %)", 1.24, "s"),
    "settling_time_s": ("Settling time (2 %)", 3.87, "s"),
    "overshoot_pct": ("Maximum overshoot", 8.2, "%"),
    "steady_state_error_deg": ("Steady-state error", 0.014, "deg"),
    "peak_time_s": ("Peak time", 2.15, "s"),
    "damping_ratio": ("Damping ratio", 0.62, ""),
    "natural_frequency_rad_s": ("Natural frequency", 2.35, "rad/s"),
    "iae_deg_s": ("IAE", 8.42, "deg s"),
    "itae_deg_s2": ("ITAE", 12.76, "deg s^2"),
    "u_rms_rad": ("Control effort, RMS of u", 3.21, "N m (sic)"),
}

#: A computed value within this relative distance of the claim counts as reproducing it.
RELATIVE_TOLERANCE = 0.10


@dataclass(frozen=True)
class ClaimRow:
    key: str
    label: str
    claim: float
    unit: str
    simulated: float | None
    linear: float | None
    verdict: str


def _verdict(claim: float, value: float | None) -> str:
    if value is None:
        return "not reproduced (simulation: never)"
    if math.isclose(value, claim, rel_tol=RELATIVE_TOLERANCE):
        return "reproduced (within 10 %)"
    return f"not reproduced ({value / claim:.3g}x the claim)" if claim else "not reproduced"


def compare_table2(result: FlightTestResult) -> list[ClaimRow]:
    """Row by row: the paper's claim, the MuJoCo flight, the linear model, a verdict."""
    if result.linear_metrics is None or result.poles is None:
        from ..errors import ConfigError

        raise ConfigError("the paper comparison is of the paper's PID: controller.type = "
                          f"{result.scenario.controller.type!r} has no linear model to set beside the claims")
    sim, lin = result.metrics.as_dict(), result.linear_metrics.as_dict()
    rows = []
    for key, (label, claim, unit) in TABLE2_CLAIMS.items():
        rows.append(ClaimRow(key, label, claim, unit, sim[key], lin[key], _verdict(claim, sim[key])))
    return rows


def implied_by_claims() -> dict[str, float]:
    """What the paper's own claimed zeta and wn imply for a second-order system (computed)."""
    zeta = TABLE2_CLAIMS["damping_ratio"][1]
    wn = TABLE2_CLAIMS["natural_frequency_rad_s"][1]
    wd = wn * math.sqrt(1.0 - zeta**2)
    return {
        "overshoot_pct": 100.0 * math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta**2)),
        "peak_time_s": math.pi / wd,
        "settling_time_s_4_over_zeta_wn": 4.0 / (zeta * wn),
    }


def _sim_unit(row) -> str:
    return "rad" if row.unit == "N m (sic)" else row.unit


def format_table2(result: FlightTestResult) -> str:
    rows = compare_table2(result)

    def f(x: float | None, unit: str) -> str:
        return "never" if x is None else f"{x:.4g} {unit}".strip()

    # every value with its unit; the paper's control effort is in its own (wrong) unit, ours in rad
    table = tabulate(
        [[r.label, f"{r.claim:g} {r.unit}".strip(), f(r.simulated, _sim_unit(r)), f(r.linear, _sim_unit(r)), r.verdict]
         for r in rows],
        headers=["metric", "paper claims (Table 2)", "MuJoCo", "linear model", "verdict"],
    )
    imp = implied_by_claims()
    p = result.poles
    notes = [
        "",
        "The paper's claims are quoted; every other number is computed from the paper's model (Table 1) and gains.",
        f"Linear model: closed-loop poles {', '.join(f'{z.real:.4g}{z.imag:+.4g}j' if z.imag else f'{z.real:.4g}' for z in p.poles)}; "
        f"the slowest is a {1.0 / -p.dominant_pole.real:.3g} s integrator mode, so the step cannot settle in 20 s.",
        f"Table 2 is not self-consistent either: its own zeta={TABLE2_CLAIMS['damping_ratio'][1]:g} and "
        f"wn={TABLE2_CLAIMS['natural_frequency_rad_s'][1]:g} rad/s imply {imp['overshoot_pct']:.3g} % overshoot, "
        f"peak time {imp['peak_time_s']:.3g} s and settling time ~{imp['settling_time_s_4_over_zeta_wn']:.3g} s "
        "(second-order formulas).",
        f"The paper reports control effort in N m; u is a deflection in rad. The simulated control-moment RMS is "
        f"{result.metrics.control_moment_rms_nm:.4g} N m.",
    ]
    return table + "\n" + "\n".join(notes)


#: Paper, Table 3 (claims): case -> (overshoot %, settling time s, steady-state error deg, stability).
TABLE3_CLAIMS: dict[str, tuple[float, float, float, str]] = {
    "nominal": (8.2, 3.87, 0.014, "Stable"),
    "+20% I_yy": (10.3, 4.52, 0.018, "Stable"),
    "+15% C_q": (6.8, 4.21, 0.012, "Stable"),
    "step disturbance 5 N m at 5 s": (12.4, 4.98, 0.021, "Stable (recovered)"),
}


def format_table3(results) -> str:
    """The paper's Table 3 claims beside the robustness set flown here (cases matched by name)."""
    if any(r.case.scenario.command.profile for r in results):
        return "The paper's Table 3 is of its 5 deg step: not compared for a command profile."

    def f(x: float | None) -> str:
        return "never" if x is None else f"{x:.4g}"

    rows = []
    for r in results:
        claim = TABLE3_CLAIMS.get(r.case.name)
        if claim is None or r.result is None:
            continue
        m = r.result.metrics
        stab = "no linear model" if r.poles is None else ("stable" if r.poles.stable else "UNSTABLE")
        if r.disturbance is not None:
            stab += ", recovered" if r.disturbance["recovery_time_s"] is not None else ", not back in the 2 % band"
        rows.append([r.case.name, f"{claim[0]:g} / {f(m.overshoot_pct)}", f"{claim[1]:g} / {f(m.settling_time_s)}",
                     f"{claim[2]:g} / {f(m.steady_state_error_deg)}", f"{claim[3]} / {stab}",
                     "reproduced" if all(
                         v is not None and math.isclose(v, c, rel_tol=RELATIVE_TOLERANCE)
                         for v, c in ((m.overshoot_pct, claim[0]), (m.settling_time_s, claim[1]),
                                      (m.steady_state_error_deg, claim[2]))) else "not reproduced"])
    if not rows:
        return "(no case of the paper's Table 3 in this set)"
    return tabulate(rows, headers=["case", "overshoot % (paper claims / here)", "settling s (claims / here)",
                                   "steady-state error deg (claims / here)", "stability (claims / here)", "verdict"])
