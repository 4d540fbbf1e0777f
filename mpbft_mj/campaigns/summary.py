"""What a campaign says together: the pass rate with its confidence interval, percentiles, each
dispersion's influence on the metrics, and the campaign's figures.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any
import numpy as np
from ..files import save_figure
from ..evaluation.metrics import METRIC_KEYS
from ..config import Scenario
from .campaign import Campaign
from .folder import _ENVELOPE, _read_envelope, envelope_stride


def summarise(campaign: Campaign, table) -> dict[str, Any]:
    from scipy import stats

    rows = table.to_pylist()
    n = len(rows)
    passes = sum(1 for r in rows if r["passed"])
    ci = stats.binomtest(passes, n).proportion_ci(confidence_level=0.95, method="wilson")
    status: dict[str, int] = {}
    for r in rows:
        status[r["status"]] = status.get(r["status"], 0) + 1
    pct = {}
    keys = METRIC_KEYS + ("peak_actuator_demand_rad",)
    if campaign.base.mode == "landing":  # the touchdown is what a landing is scored on
        keys = landing_quantities(campaign.base)
    for key in keys:
        vals = np.array([r.get(key) for r in rows if r.get(key) is not None], dtype=float)
        pct[key] = {"n": int(vals.size), "missing": n - int(vals.size)}
        if vals.size:
            for p in (5, 50, 95, 99):
                pct[key][f"p{p}"] = float(np.percentile(vals, p))
    landing = campaign.base.mode == "landing"
    key_metric = landing_key_metric(campaign.base, rows) if landing else "itae_deg_s2"
    infl = influence(campaign, rows, key_metric)
    ok_rows = [r for r in rows if r["status"] == "ok"]
    if landing:  # every landing quantity is worse the larger it is
        worst = sorted(ok_rows, key=lambda r: -(r[key_metric] if r[key_metric] is not None else math.inf))[:5]
    else:
        worst = sorted(ok_rows, key=lambda r: -(r["itae_deg_s2"] or 0.0))[:5]
    failures = [r for r in rows if r["status"] != "ok" or (landing and not r["passed"])][:10]
    outcomes: dict[str, int] = {}
    for r in rows:
        if "outcome" in r:
            outcomes[r["outcome"] or r["status"]] = outcomes.get(r["outcome"] or r["status"], 0) + 1
    out = {
        "runs": n, "seed": campaign.seed, "passed": passes, "pass_rate": passes / n,
        "pass_rate_ci95_wilson": [float(ci.low), float(ci.high)], "status": status,
        "percentiles": pct, "key_metric": key_metric, "influence_on_itae": infl, "outcomes": outcomes,
        "worst_by_itae": [{k: r.get(k) for k in ("sample", key_metric, "overshoot_pct", "steady_state_error_deg",
                                                  "settling_time_s", "outcome", "passed")} for r in worst],
        "failures": [{"sample": r["sample"], "status": r["status"], "error": r["error"] or r.get("outcome"),
                      "inputs": {k[3:]: v for k, v in r.items() if k.startswith("in:")}} for r in failures],
    }
    if landing:
        from .landing_report import clopper_pearson_lower, landing_report

        out["pass_rate_lower_90_clopper_pearson"] = clopper_pearson_lower(passes, n)
        out.update(landing_report(campaign, rows))
    return out


def landing_quantities(base: Scenario) -> tuple[str, ...]:
    """The scored quantities of a landing campaign (the table's columns)."""
    keys = ("td_sink_rate_m_s", "td_lateral_speed_m_s", "td_tilt_deg", "td_tilt_rate_deg_s", "propellant_used_kg")
    return keys + (("td_position_error_m",) if base.sim.dof == 6 else ())


def landing_key_metric(base: Scenario, rows: list[dict[str, Any]]) -> str:
    """A landing campaign's key metric: the quantity of the criterion that fails most (where one
    fails), else the miss distance (6-DOF), else the quantity nearest its limit at the 95th
    percentile (the planar vehicle's: it cannot miss the pad)."""
    from .landing_report import CRITERION_COLUMN, criteria

    six = base.sim.dof == 6
    fails = {c: sum(1 for r in rows if r.get(f"pass:{c}") is False) for c in criteria(six)}
    worst = max(fails, key=lambda c: fails[c])
    if fails[worst]:
        return CRITERION_COLUMN[worst] or ("td_position_error_m" if six else "td_sink_rate_m_s")
    if six:
        return "td_position_error_m"
    labels = _histogram_labels(base)

    def used(key: str) -> float:
        vals = [abs(r[key]) for r in rows if r.get(key) is not None]
        limit = labels[key][1]
        return float(np.percentile(vals, 95)) / limit if vals and limit else -1.0

    return max(landing_quantities(base), key=used)


def influence(campaign: Campaign, rows: list[dict[str, Any]], metric: str) -> list[dict[str, Any]]:
    """Spearman rank correlation of each dispersed input with ``metric`` (over samples that have it)."""
    from scipy import stats

    out = []
    for d in campaign.dispersions:
        pairs = [(r[f"in:{d.parameter}"], r[metric]) for r in rows if r.get(metric) is not None]
        if len(pairs) < 3:
            continue
        x, y = np.array(pairs).T
        if np.ptp(x) == 0 or np.ptp(y) == 0:
            rho = 0.0
        else:
            rho = float(stats.spearmanr(x, y).statistic)
        out.append({"parameter": d.parameter, "spearman_rho": rho})
    return sorted(out, key=lambda e: -abs(e["spearman_rho"]))


def format_summary(s: dict[str, Any]) -> str:
    from tabulate import tabulate

    lo, hi = s["pass_rate_ci95_wilson"]
    bound = s.get("pass_rate_lower_90_clopper_pearson")
    lines = [f"{s['runs']} dispersed flights (seed {s['seed']}): {s['passed']} passed every requirement, "
             f"pass rate {s['pass_rate']:.1%} (95 % CI {lo:.1%} - {hi:.1%}, Wilson"
             + (f"; 90 % lower bound {bound:.2%}, Clopper-Pearson" if bound is not None else "") + "); status: "
             + ", ".join(f"{k} {v}" for k, v in sorted(s["status"].items())), ""]
    rows = []
    for key, p in s["percentiles"].items():
        if p["n"]:
            rows.append([key, p["n"], *(f"{p[f'p{q}']:.4g}" for q in (5, 50, 95, 99))])
        else:
            rows.append([key, 0, "-", "-", "-", "-"])
    lines.append(tabulate(rows, headers=["metric", "samples", "p5", "p50", "p95", "p99"]))
    key = s["key_metric"]
    if s["influence_on_itae"]:
        top = s["influence_on_itae"][0]
        lines.append(f"\nmost influential on {key}: {top['parameter']} (Spearman rho {top['spearman_rho']:+.3f})")
    if s["worst_by_itae"]:
        lines.append(f"worst samples by {key}: " + ", ".join(
            f"#{w['sample']} ({w[key]:.4g})" for w in s["worst_by_itae"] if w[key] is not None))
    if s["outcomes"]:
        lines.append("outcomes: " + "; ".join(f"{v} x {k}" for k, v in sorted(s["outcomes"].items(), key=lambda kv: -kv[1])))
    for f in s["failures"]:
        lines.append(f"failed sample #{f['sample']} ({f['status']}): {f['error']}")
    if "requirements" in s:
        from .landing_report import format_report

        lines += format_report(s)
    return "\n".join(lines)


def _histogram_labels(base: Scenario) -> dict[str, tuple[str, float | None, str]]:
    """Each histogram's axis label (quantity and unit), its requirement (None: reported only)
    and what a missing value means."""
    th, td = base.thresholds, base.touchdown
    return {
        "overshoot_pct": ("overshoot (%)", th.overshoot_pct, "no value"),
        "settling_time_s": (f"settling time, {th.settling_band:.0%} band (s)", th.settling_time_s, "never settled"),
        "steady_state_error_deg": ("steady-state error (deg)", th.steady_state_error_deg, "no value"),
        "rise_time_s": ("rise time, 10-90 % (s)", th.rise_time_s, "never rose to 90 %"),
        "itae_deg_s2": ("ITAE (deg s^2)", None, "no value"),
        "peak_actuator_demand_rad": ("peak gimbal demand (rad)", math.radians(base.controller.gimbal_limit_deg), "no value"),
        "td_vertical_speed_m_s": ("touchdown vertical speed (m/s, up +)", None, "no touchdown"),
        "td_sink_rate_m_s": ("sink rate at first contact (m/s)", td.max_vertical_speed_m_s, "no touchdown"),
        "td_lateral_speed_m_s": ("touchdown lateral speed (m/s)", td.max_lateral_speed_m_s, "no touchdown"),
        "td_tilt_deg": ("touchdown tilt (deg)", td.max_tilt_deg, "no touchdown"),
        "td_tilt_rate_deg_s": ("touchdown tilt rate (deg/s)", td.max_tilt_rate_deg_s, "no touchdown"),
        "td_position_error_m": ("touchdown distance from the pad (m)", td.max_position_error_m, "no touchdown"),
        "propellant_used_kg": ("propellant used (kg)", base.engine.propellant_kg, "no value"),
    }


def _envelope_plot(campaign: Campaign, out_dir: Path) -> Path | None:
    """Pitch against time: the campaign's min-max and 5-95 % bands, the nominal flight over them."""
    from ..sinks.plots import figure

    from ..engine import fly

    if campaign.base.mode != "pitch-step":
        return None
    # this campaign's batches only (a stale file of another campaign is never drawn)
    blocks = [b for b in (_read_envelope(out_dir / "parts" / _ENVELOPE.format(i))
                          for i in range(len(campaign.batches()))) if b is not None and b.size]
    if not blocks:
        return None
    n = max(b.shape[1] for b in blocks)
    theta = np.vstack([np.pad(b, ((0, 0), (0, n - b.shape[1])), constant_values=np.nan) for b in blocks])
    stride = envelope_stride(campaign.base)
    t = np.arange(n) * stride * campaign.base.sim.control_period_s
    with np.errstate(all="ignore"):
        lo, hi = np.nanmin(theta, axis=0), np.nanmax(theta, axis=0)
        p5, p95 = np.nanpercentile(theta, 5, axis=0), np.nanpercentile(theta, 95, axis=0)
    fig = figure((9, 5))
    ax = fig.add_subplot()
    ax.fill_between(t, lo, hi, color="tab:blue", alpha=0.15, label="min-max")
    ax.fill_between(t, p5, p95, color="tab:blue", alpha=0.35, label="5-95 %")
    try:
        nominal = fly(campaign.base)
        ax.plot(nominal.t_s, nominal.theta_deg, color="k", lw=1.2, label="nominal (undispersed)")
        ax.plot(nominal.t_s, nominal.theta_ref_deg, "k--", lw=0.8, label="command")
    except Exception:  # noqa: BLE001 - a nominal that does not fly is drawn as absent, the bands stay
        pass
    ax.set_xlabel("time (s)")
    ax.set_ylabel("pitch (deg)")
    ax.set_title(f"Pitch envelope of {theta.shape[0]} flights (kept every {stride * campaign.base.sim.control_period_s:g} s)")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    path = out_dir / "envelope.png"
    save_figure(fig, path, dpi=100)
    return path


def plots(campaign: Campaign, table, summary: dict[str, Any], out_dir: Path) -> dict[str, Path]:
    from matplotlib.ticker import MaxNLocator

    from ..sinks.plots import figure

    rows = table.to_pylist()
    paths = {"histograms": out_dir / "histograms.png"}
    keys = ("overshoot_pct", "settling_time_s", "steady_state_error_deg", "rise_time_s", "itae_deg_s2",
            "peak_actuator_demand_rad")
    if campaign.base.mode == "landing":
        keys = landing_quantities(campaign.base)
    fig = figure((12, 7))
    labels = _histogram_labels(campaign.base)
    for n, key in enumerate(keys):
        ax = fig.add_subplot(2, 3, n + 1)
        vals = np.array([r.get(key) for r in rows if r.get(key) is not None], dtype=float)
        vals = vals[np.isfinite(vals)]
        label, limit, never = labels.get(key, (key, None, "none"))
        if vals.size:  # bins over the values and the limit together, so neither is a sliver
            lo, hi = float(vals.min()), float(vals.max())
            if limit is not None:
                lo, hi = min(lo, limit), max(hi, limit)
            if hi <= lo:
                lo, hi = lo - 0.5 * (abs(lo) or 1.0), hi + 0.5 * (abs(hi) or 1.0)
            edges = np.histogram_bin_edges(vals, bins="fd")  # Freedman-Diaconis: width 2 IQR n^(-1/3)
            width = (edges[-1] - edges[0]) / max(len(edges) - 1, 1) if len(edges) > 1 else 0.0
            count = int(min(max(round((hi - lo) / width), 5), 200)) if width > 0 else 20
            ax.hist(vals, bins=np.linspace(lo, hi, count + 1), color="tab:blue", alpha=0.8)
        if limit is not None:  # the requirement, and how many samples fail it
            over = int(np.sum(vals >= limit))
            ax.axvline(limit, color="tab:red", ls="--", lw=1.2, label=f"limit {limit:.4g} ({over} at or beyond)")
            ax.legend(fontsize=7, loc="upper right")
        flown = sum(1 for r in rows if r.get("status") == "ok")
        missing = sum(1 for r in rows if r.get("status") == "ok" and r.get(key) is None)
        if missing:  # e.g. never settled: a count, not an empty panel
            ax.text(0.02, 0.95, f"{missing} of {flown} flights: {never}", transform=ax.transAxes, fontsize=8,
                    va="top", color="tab:red")
        ax.set_xlabel(label, fontsize=9)
        ax.set_ylabel("flights", fontsize=9)
        ax.xaxis.set_major_locator(MaxNLocator(5))
        ax.tick_params(labelsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle(f"Monte Carlo, {len(rows)} flights (bins: the Freedman-Diaconis width, over the values and the limit)")
    save_figure(fig, paths["histograms"], dpi=100)
    if summary.get("dispersion"):
        from .landing_report import dispersion_plot

        paths["dispersion"] = dispersion_plot(rows, summary["dispersion"], campaign.base, out_dir)
    env = _envelope_plot(campaign, out_dir)
    if env is not None:
        paths["envelope"] = env
    infl = summary["influence_on_itae"]
    key = summary["key_metric"]
    if infl:
        param = infl[0]["parameter"]
        paths["scatter"] = out_dir / "scatter.png"
        fig = figure((7, 5))
        ax = fig.add_subplot()
        for ok, color, label in ((True, "tab:green", "passed"), (False, "tab:red", "failed")):
            pts = [(r[f"in:{param}"], r[key]) for r in rows if r[key] is not None and bool(r["passed"]) == ok]
            if pts:
                x, y = np.array(pts).T
                ax.scatter(x, y, s=8, color=color, label=label)
        ax.set_xlabel(param)
        ax.set_ylabel(key)
        ax.set_title(f"most influential parameter (Spearman rho {infl[0]['spearman_rho']:+.2f})")
        ax.grid(alpha=0.3)
        ax.legend()
        save_figure(fig, paths["scatter"], dpi=100)
    return paths
