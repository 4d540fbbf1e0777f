"""A landing campaign's report: where the vehicles came down (CEP, probability ellipses,
``dispersion.png``), each touchdown criterion as a requirement met "in at least p of cases with
90 % confidence" (Clopper-Pearson), and each dispersed parameter's share of the variance of the
miss distance and the sink rate (standardised linear regression, with Spearman's rank correlation
beside it).

The statistics are the textbook ones, named where they are computed: the sample covariance with
``ddof = 1``; an ellipse holding probability ``p`` of a bivariate normal has semi-axes
``sqrt(lambda_i chi2_2(p))`` (``lambda_i`` the covariance's eigenvalues, ``chi2_2`` the chi-square
quantile with 2 degrees of freedom); the CEP is the empirical quantile of the radial miss about the
pad (numpy's linear interpolation), not a normal approximation.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..files import save_figure

#: the touchdown criteria of a landing, each a ``pass:<criterion>`` column (``position``: 6-DOF)
LANDING_CRITERIA = ("touchdown", "vertical_speed", "lateral_speed", "tilt", "tilt_rate", "position", "upright",
                    "propellant")
#: the quantity each criterion is judged on (its table column), None where it is yes or no
CRITERION_COLUMN = {"touchdown": None, "vertical_speed": "td_sink_rate_m_s", "lateral_speed": "td_lateral_speed_m_s",
                    "tilt": "td_tilt_deg", "tilt_rate": "td_tilt_rate_deg_s", "position": "td_position_error_m",
                    "upright": None, "propellant": "propellant_used_kg"}
#: the confidence of every requirement statement
CONFIDENCE = 0.90
#: the probabilities of the dispersion ellipses
ELLIPSE_PROBABILITIES = (0.50, 0.95, 0.99)


def criteria(six: bool) -> tuple[str, ...]:
    """The criteria a landing is scored on (the miss distance for the 6-DOF vehicle only)."""
    return tuple(c for c in LANDING_CRITERIA if six or c != "position")


def criterion_passes(r, six: bool) -> dict[str, bool]:
    """Each criterion's verdict for one evaluated landing (:class:`~mpbft_mj.evaluation.vertical.VerticalResult`):
    ``touchdown`` whether it came down within the run and the flight completed; the others as
    scored (False where there was no touchdown to score)."""
    touched = r.touchdown is not None and r.trace.complete
    out = {"touchdown": touched}
    for c in criteria(six)[1:]:
        out[c] = bool(r.checks.get(c, False)) if r.touchdown is not None or c == "propellant" else False
    return out


# -- the lower bound, and the samples it takes ----------------------------------------------------

def clopper_pearson_lower(successes: int, n: int, confidence: float = CONFIDENCE) -> float:
    """The one-sided Clopper-Pearson lower bound of a success probability: the ``p`` with
    ``P(X >= successes | n, p) = 1 - confidence`` (0 for no successes)."""
    from scipy import stats

    if n <= 0 or successes <= 0:
        return 0.0
    return float(stats.beta.ppf(1.0 - confidence, successes, n - successes + 1))


def samples_at_zero_failures(p: float, confidence: float = CONFIDENCE) -> int | None:
    """The fewest samples, all passing, that show "met in >= p of cases" at ``confidence``:
    ``n = ceil(ln(1 - confidence) / ln(p))`` (the success-run theorem; None for p >= 1)."""
    if not 0.0 < p < 1.0:
        return None
    return int(math.ceil(math.log(1.0 - confidence) / math.log(p) - 1e-12))


def requirement_statements(rows: list[dict[str, Any]], six: bool, required: float) -> list[dict[str, Any]]:
    """Each criterion (and every criterion together) as "met in >= p of cases with 90 %
    confidence" over the samples flown, with the samples that statement needs at zero failures
    and the samples that ``required`` (a success rate) needs at zero failures."""
    out = []
    n = len(rows)
    for c in ("all", *criteria(six)):
        k = sum(1 for r in rows if (r["passed"] if c == "all" else r.get(f"pass:{c}")))
        lo = clopper_pearson_lower(k, n)
        out.append({"criterion": c, "met": k, "samples": n, "lower_bound_90": lo,
                    "samples_needed_at_zero_failures": samples_at_zero_failures(lo),
                    "statement": f"met in >= {lo:.2%} of cases with {CONFIDENCE:.0%} confidence ({k} of {n} met)"})
    return out


# -- where they came down -------------------------------------------------------------------------

def dispersion(rows: list[dict[str, Any]], pad_x_m: float, pad_y_m: float) -> dict[str, Any] | None:
    """The touchdown points' statistics (:mod:`this module's docstring <.landing_report>`):
    ``cep50_m``, ``cep90_m`` (about the pad), ``center_x_m``, ``center_y_m`` (the mean point) and
    the ``ellipses`` about it; None with fewer than 3 touchdowns."""
    from scipy import stats

    pts = np.array([(r["td_x_m"], r["td_y_m"]) for r in rows if r.get("td_x_m") is not None], dtype=float)
    if pts.shape[0] < 3:
        return None
    miss = np.hypot(pts[:, 0] - pad_x_m, pts[:, 1] - pad_y_m)
    center = pts.mean(axis=0)
    cov = np.cov(pts.T, ddof=1)
    values, vectors = np.linalg.eigh(cov)  # ascending
    major = vectors[:, 1]
    angle = math.degrees(math.atan2(major[1], major[0]))
    angle = (angle + 90.0) % 180.0 - 90.0  # the axis' direction, within (-90, 90]
    ellipses = []
    for p in ELLIPSE_PROBABILITIES:
        k = float(stats.chi2.ppf(p, 2))
        ellipses.append({"probability": p, "semi_major_m": float(math.sqrt(max(values[1], 0.0) * k)),
                         "semi_minor_m": float(math.sqrt(max(values[0], 0.0) * k)), "angle_deg": angle})
    return {"touchdowns": int(pts.shape[0]), "cep50_m": float(np.quantile(miss, 0.5)),
            "cep90_m": float(np.quantile(miss, 0.9)), "center_x_m": float(center[0]), "center_y_m": float(center[1]),
            "ellipses": ellipses}


def dispersion_plot(rows: list[dict[str, Any]], disp: dict[str, Any], base, out_dir: Path) -> Path:
    """``dispersion.png``: every touchdown over the pad (failures marked), the limit circle, the
    probability ellipses about the mean point and the CEP circles about the pad."""
    from matplotlib.patches import Circle, Ellipse

    from ..sinks.plots import figure

    td = base.touchdown
    fig = figure((8, 8))
    ax = fig.add_subplot()
    for ok, style, label in ((True, dict(c="tab:green", marker="o", s=10), "passed"),
                             (False, dict(c="tab:red", marker="x", s=28), "failed")):
        pts = [(r["td_x_m"] - td.pad_x_m, r["td_y_m"] - td.pad_y_m) for r in rows
               if r.get("td_x_m") is not None and bool(r["passed"]) == ok]
        if pts:
            x, y = np.array(pts).T
            ax.scatter(x, y, label=f"{label} ({len(pts)})", zorder=3, **style)
    limit = td.max_position_error_m
    ax.add_patch(Circle((0, 0), limit, fill=False, color="tab:red", ls="--", lw=1.2, label=f"limit {limit:g} m"))
    for name, color in (("cep50_m", "tab:blue"), ("cep90_m", "tab:purple")):
        ax.add_patch(Circle((0, 0), disp[name], fill=False, color=color, lw=1.2,
                            label=f"CEP{name[3:5]} about the pad: {disp[name]:.3g} m"))
    cx, cy = disp["center_x_m"] - td.pad_x_m, disp["center_y_m"] - td.pad_y_m
    for e, ls in zip(disp["ellipses"], (":", "-.", "-")):
        ax.add_patch(Ellipse((cx, cy), 2 * e["semi_major_m"], 2 * e["semi_minor_m"], angle=e["angle_deg"], fill=False,
                             color="k", ls=ls, lw=1.0,
                             label=f"{e['probability']:.0%} probability ellipse ({e['semi_major_m']:.3g} x "
                                   f"{e['semi_minor_m']:.3g} m)"))
    ax.plot([0], [0], "k+", ms=14, label="pad")
    ax.plot([cx], [cy], "k.", ms=6, label="mean touchdown point")
    reach = max(limit, disp["cep90_m"], *(e["semi_major_m"] + math.hypot(cx, cy) for e in disp["ellipses"]))
    ax.set_xlim(-1.15 * reach, 1.15 * reach)
    ax.set_ylim(-1.15 * reach, 1.15 * reach)
    ax.set_aspect("equal")
    ax.set_xlabel("downrange from the pad (m)")
    ax.set_ylabel("crossrange from the pad (m)")
    ax.set_title(f"Touchdown dispersion, {disp['touchdowns']} touchdowns of {len(rows)} samples")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=7)
    path = out_dir / "dispersion.png"
    save_figure(fig, path, dpi=100)
    return path


# -- what moves the miss and the sink rate --------------------------------------------------------

def _regressors(campaign, rows: list[dict[str, Any]]) -> list[tuple[str, list[np.ndarray]]]:
    """Each dispersed parameter's regressor columns: its value, or a direction's cosine and sine
    (a circular quantity: 359 deg is next to 0)."""
    out = []
    for d in campaign.dispersions:
        x = np.array([r[f"in:{d.parameter}"] for r in rows], dtype=float)
        if d.parameter.endswith("direction_deg"):
            out.append((d.parameter, [np.cos(np.radians(x)), np.sin(np.radians(x))]))
        else:
            out.append((d.parameter, [x]))
    return out


def sensitivity(campaign, rows: list[dict[str, Any]], metric: str) -> dict[str, Any] | None:
    """Each dispersed parameter's share of the variance of ``metric`` over the samples that have
    it: the standardised regression ``z_y = sum_j beta_j z_j`` (least squares), the share
    ``beta_j^2`` (a direction: its cosine's and sine's together), its ``R^2`` (a poor fit shows as a
    small one), and Spearman's rank correlation of the raw parameter with the metric."""
    from scipy import stats

    have = [r for r in rows if r.get(metric) is not None and np.isfinite(r[metric])]
    regs = _regressors(campaign, have)
    if len(have) < 3 + sum(len(cols) for _, cols in regs) or not regs:
        return None
    y = np.array([r[metric] for r in have], dtype=float)
    if np.ptp(y) == 0.0:
        return {"metric": metric, "samples": len(have), "r_squared": None, "parameters": [],
                "note": "the metric is the same in every sample"}
    cols, owner = [], []
    for name, xs in regs:
        for x in xs:
            if np.ptp(x) > 0.0:
                cols.append((x - x.mean()) / x.std(ddof=1))
                owner.append(name)
    zy = (y - y.mean()) / y.std(ddof=1)
    if not cols:
        return None
    a = np.column_stack(cols)
    beta, *_ = np.linalg.lstsq(a, zy, rcond=None)
    resid = zy - a @ beta
    r2 = float(1.0 - resid @ resid / (zy @ zy))
    out = []
    for name, _xs in regs:
        share = float(sum(b * b for b, o in zip(beta, owner) if o == name))
        raw = np.array([r[f"in:{name}"] for r in have], dtype=float)
        rho = float(stats.spearmanr(raw, y).statistic) if np.ptp(raw) > 0 else 0.0
        out.append({"parameter": name, "variance_share": share, "spearman_rho": rho,
                    "circular": name.endswith("direction_deg")})
    out.sort(key=lambda e: -e["variance_share"])
    return {"metric": metric, "samples": len(have), "r_squared": r2, "parameters": out}


def format_report(rep: dict[str, Any]) -> list[str]:
    """The landing report's lines for the campaign's printed summary."""
    lines = []
    d = rep.get("dispersion")
    if d:
        lines.append(f"\ntouchdown dispersion ({d['touchdowns']} touchdowns): CEP50 {d['cep50_m']:.3g} m, CEP90 "
                     f"{d['cep90_m']:.3g} m about the pad; mean point ({d['center_x_m']:.3g}, {d['center_y_m']:.3g}) m")
        for e in d["ellipses"]:
            lines.append(f"  {e['probability']:.0%} probability ellipse about it: {e['semi_major_m']:.3g} x "
                         f"{e['semi_minor_m']:.3g} m (semi-axes), major axis at {e['angle_deg']:.3g} deg from downrange")
    lines.append(f"\nrequirements ({CONFIDENCE:.0%} confidence, Clopper-Pearson):")
    for s in rep["requirements"]:
        need = s["samples_needed_at_zero_failures"]
        lines.append(f"  {s['criterion']:<15} {s['statement']}" + (f"; {need} samples would show it with no failure"
                                                                  if need else ""))
    lines.append(f"  a success rate of {rep['required_success_rate']:.0%} at {CONFIDENCE:.0%} confidence takes "
                 f"{rep['samples_for_required']} samples with no failure")
    for sens in rep["sensitivity"]:
        if not sens or not sens["parameters"]:
            continue
        lines.append(f"\nshare of the variance of {sens['metric']} (standardised linear regression, R^2 "
                     f"{sens['r_squared']:.3f}{'; a poor fit: the shares explain little' if sens['r_squared'] < 0.5 else ''}):")
        for p in sens["parameters"]:
            lines.append(f"  {p['parameter']:<34} {p['variance_share']:7.1%}   Spearman rho {p['spearman_rho']:+.3f}"
                         + ("  (circular: cos and sin together)" if p["circular"] else ""))
    return lines


def landing_report(campaign, rows: list[dict[str, Any]], required: float = 0.99) -> dict[str, Any]:
    """The landing campaign's report (summary.json's ``dispersion``, ``requirements``,
    ``sensitivity``)."""
    base = campaign.base
    six = base.sim.dof == 6
    flown = [r for r in rows if r["status"] == "ok"]
    rep: dict[str, Any] = {
        "requirements": requirement_statements(rows, six, required),
        "required_success_rate": required, "samples_for_required": samples_at_zero_failures(required),
        "sensitivity": [sensitivity(campaign, flown, m) for m in (("td_position_error_m",) if six else ())
                        + ("td_sink_rate_m_s",)],
    }
    if six:
        rep["dispersion"] = dispersion(rows, base.touchdown.pad_x_m, base.touchdown.pad_y_m)
    return rep
