"""``mpbft linear --plots``: what a control engineer draws of the linear model, beside MuJoCo.

* ``bode.png``: the loop ``L = Gc Gp`` (magnitude and phase), the gain and phase crossovers and
  the margins marked;
* ``root_locus.png``: the closed-loop poles as ``Kp`` sweeps (the other gains held), the
  scenario's ``Kp`` marked;
* ``nyquist.png``: ``L(jw)`` for positive and negative frequencies, and the critical point -1;
* ``step.png``: the linear model's step response (continuous loop and exact sampled-data loop)
  beside MuJoCo's flight of the same scenario.

A sink of :mod:`mpbft_mj.linear`: every number comes from there (one source of poles and margins).
"""

from __future__ import annotations

from pathlib import Path

import control
import numpy as np
from matplotlib.figure import Figure

from .. import linear
from ..files import save_figure
from .plots import figure
from ..config import Scenario
from ..trace import Trace


def _figure(size=(8, 5)) -> Figure:
    return figure(size)


def check_drawable(scenario: Scenario) -> None:
    """Refuse, in one line, a scenario whose controller has no continuous linear loop to draw."""
    if not linear.has_continuous_loop(scenario):
        from ..errors import ConfigError

        raise ConfigError(f"mpbft linear --plots: controller.type = {scenario.controller.type!r} has no continuous "
                          "linear loop to draw (a PID or a continuous state-space controller has)")


def write_linear_plots(scenario: Scenario, out_dir: Path, trace: Trace) -> dict[str, Path]:
    """The four figures into ``out_dir`` (which must exist); ``trace``: the scenario flown in MuJoCo,
    drawn beside the linear model's step response."""
    check_drawable(scenario)
    out_dir = Path(out_dir)
    paths = {k: out_dir / f"{k}.png" for k in ("bode", "root_locus", "nyquist", "step")}
    loop = linear.loop_tf(scenario)
    w = np.logspace(-2, 4, 2000)
    resp = control.frequency_response(loop, w)
    _bode(scenario, w, resp, paths["bode"])
    _root_locus(scenario, paths["root_locus"])
    _nyquist(resp, paths["nyquist"])
    _step(scenario, trace, paths["step"])
    return paths


def _bode(scenario: Scenario, w: np.ndarray, resp, path: Path) -> None:
    """The loop's Bode plot with its margins marked."""
    m = linear.margins(scenario)
    mag, phase = np.abs(resp.complex).ravel(), np.unwrap(np.angle(resp.complex).ravel())
    fig = _figure((8, 6))
    a1, a2 = fig.subplots(2, 1, sharex=True)
    a1.semilogx(w, 20 * np.log10(mag))
    a1.axhline(0, color="k", lw=0.8)
    a1.set_ylabel("|L| (dB)")
    a2.semilogx(w, np.degrees(phase))
    a2.axhline(-180, color="k", lw=0.8)
    a2.set_ylabel("phase of L (deg)")
    a2.set_xlabel("frequency (rad/s)")
    if m.gain_crossover_rad_s is not None and m.phase_margin_deg is not None:
        for ax in (a1, a2):
            ax.axvline(m.gain_crossover_rad_s, color="tab:green", ls="--", lw=1)
        a2.annotate(f"phase margin {m.phase_margin_deg:.1f} deg at {m.gain_crossover_rad_s:.3g} rad/s",
                    (m.gain_crossover_rad_s, -180 + m.phase_margin_deg), fontsize=8, color="tab:green")
    if m.phase_crossover_rad_s is not None and m.gain_margin_db is not None:
        for ax in (a1, a2):
            ax.axvline(m.phase_crossover_rad_s, color="tab:red", ls="--", lw=1)
        a1.annotate(f"gain margin {m.gain_margin_db:.1f} dB", (m.phase_crossover_rad_s, -m.gain_margin_db), fontsize=8,
                    color="tab:red")
    else:
        a1.set_title("gain margin: infinite (the phase never crosses -180 deg)", fontsize=9)
    for ax in (a1, a2):
        ax.grid(alpha=0.3, which="both")
    fig.suptitle(f"Bode of the loop L = Gc Gp ({scenario.name})")
    save_figure(fig, path)


def _root_locus(scenario: Scenario, path: Path) -> None:
    """The closed-loop poles as Kp sweeps (a PID), or the controller's own."""
    fig = _figure()
    ax = fig.add_subplot()
    if scenario.controller.type == "pid":
        kp0 = scenario.controller.kp
        kps = np.concatenate([np.linspace(0.0, kp0, 60), np.linspace(kp0, 10 * max(kp0, 1.0), 120)[1:]])
        poles = np.array([np.sort_complex(linear.closed_loop_poles(scenario.with_gains(kp=k))) for k in kps])
        for j in range(poles.shape[1]):
            ax.plot(poles[:, j].real, poles[:, j].imag, ".", ms=2, color="tab:blue")
        now = linear.closed_loop_poles(scenario)
        ax.plot(now.real, now.imag, "x", color="tab:red", ms=9, mew=2, label=f"Kp = {kp0:g} (the scenario)")
        ax.set_title(f"Closed-loop poles as Kp sweeps 0 .. {kps[-1]:g} (Ki, Kd, tau_f held)")
    else:
        now = linear.closed_loop_poles(scenario)
        ax.plot(now.real, now.imag, "x", color="tab:red", ms=9, mew=2, label="the controller's closed-loop poles")
        ax.set_title("Closed-loop poles (a state-space controller: no gain to sweep)")
    ax.axvline(0, color="k", lw=0.8)
    ax.set_xlabel("real (1/s)")
    ax.set_ylabel("imaginary (rad/s)")
    ax.grid(alpha=0.3)
    ax.legend(loc="best")
    save_figure(fig, path)


def _nyquist(resp, path: Path) -> None:
    """The loop's Nyquist plot, zoomed on -1."""
    fig = _figure((6, 6))
    ax = fig.add_subplot()
    z = resp.complex.ravel()
    ax.plot(z.real, z.imag, color="tab:blue", label="L(jw), w > 0")
    ax.plot(z.real, -z.imag, color="tab:blue", ls="--", lw=0.8, label="w < 0")
    ax.plot([-1], [0], "r+", ms=12, mew=2, label="-1")
    lim = 3.0
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xlabel("real")
    ax.set_ylabel("imaginary")
    ax.set_title("Nyquist of L (zoomed on -1)")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower left", fontsize=8)
    save_figure(fig, path)


def _step(scenario: Scenario, tr: Trace, path: Path) -> None:
    """MuJoCo's step response beside both linear models'."""
    cont = linear.response(scenario, sampled_data=False, t_s=tr.t_s)
    disc = linear.response(scenario, sampled_data=True, t_s=tr.t_s)
    fig = _figure()
    ax = fig.add_subplot()
    ax.plot(tr.t_s, tr.theta_ref_deg, "k--", lw=1, label="command")
    ax.plot(tr.t_s, tr.theta_deg, lw=1.8, label="MuJoCo")
    ax.plot(cont.t_s, np.degrees(cont.theta_rad), ":", lw=1.5, label="linear, continuous (Eq. 14)")
    ax.plot(disc.t_s, np.degrees(disc.theta_rad), "-.", lw=1.0, label="linear, exact sampled-data")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("pitch (deg)")
    gap = float(np.max(np.abs(np.degrees(tr.theta_rad - disc.theta_rad))))
    ax.set_title(f"Step response: MuJoCo within {gap:.2g} deg of the sampled-data model")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    save_figure(fig, path)
