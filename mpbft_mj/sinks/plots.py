"""PNG plots of a flight test, like the paper's Figures 4-5 (matplotlib, no display needed)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from ..files import save_figure

if TYPE_CHECKING:  # the results' types only: a result draws itself through this module
    from ..evaluation.pitch_step import FlightTestResult
    from ..evaluation.vertical import VerticalResult


def figure(figsize: tuple[float, float]) -> Figure:
    """A figure for a PNG: off-screen (Agg) and laid out by matplotlib's constrained layout, so no
    title, label or legend is cut at its edge. Every figure the package draws is one of these."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def warm_up() -> None:
    """Draw a small throw-away figure with a title, labels, ticks and a legend into memory: the
    fonts loaded and their text metrics cached, which a process's first figure otherwise pays for
    (about 0.4 s here), so that a figure drawn later in the same process costs only its drawing."""
    import io

    fig = figure((3, 2))
    axes = fig.subplots(2, 1, sharex=True)
    axes[0].plot([0.0, 1.0], [0.0, 1.0], "k--", label="warm-up")
    axes[0].set_title("warm-up: 0.1 deg", fontsize=10)
    axes[0].legend(loc="best", fontsize=8)
    axes[1].plot([0.0, 1.0], [1.0e-4, 3.0e-4], label="warm-up")  # an offset tick label (mathtext)
    axes[1].set(xlabel="t (s)", ylabel="pitch (deg)")
    axes[1].legend(loc="best")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.suptitle("warm-up: PASS")
    fig.savefig(io.BytesIO(), format="png", dpi=110)


def _save(fig: Figure, path: Path) -> None:
    save_figure(fig, path, dpi=110)


def plot_flight(result: "FlightTestResult", out_dir: Path) -> dict[str, Path]:
    """Write ``pitch.png`` (pitch, command, linear model) and ``error_control.png``."""
    paths = {"pitch_plot": out_dir / "pitch.png", "error_control_plot": out_dir / "error_control.png"}
    for key, fig in flight_figures(result).items():
        _save(fig, paths[key])
    return paths


#: each stepped axis' recorded angle, reference, command and delivered command, and their names
_AXES = {"pitch": ("theta_rad", "theta_ref_rad", "u_rad", "delta_rad", "pitch", "u (gimbal command)"),
         "yaw": ("psi_rad", "psi_ref_rad", "u_yaw_rad", "delta_yaw_rad", "yaw", "u_yaw (gimbal command)"),
         "roll": ("phi_rad", "phi_ref_rad", "roll_torque_n_m", None, "roll", "roll torque (N m)")}


def flight_figures(result: "FlightTestResult") -> dict[str, Figure]:
    """The response of the stepped axis (pitch; a 6-DOF vehicle's yaw or roll) with the command and
    the linear model, and its tracking error and control signal (matplotlib Figures; the files
    keep their names, ``pitch.png`` and ``error_control.png``, on every axis)."""
    tr, lin, s = result.trace, result.linear_response, result.scenario
    angle, ref, command, delivered, name, command_label = _AXES[s.command.axis]
    t = tr.t_s
    angle_deg, ref_deg = np.degrees(getattr(tr, angle)), np.degrees(getattr(tr, ref))
    figures = {}

    fig = figure((8, 4.5))
    ax = fig.add_subplot()
    ax.plot(t, ref_deg, "k--", lw=1.2, label="command")
    ax.plot(t, angle_deg, lw=1.8, label="MuJoCo")
    if lin is not None:
        label = (f"linear model ({result.check.model})" if result.check.max_abs_error_deg is not None else
                 "linear model (exact sampled-data)")
        ax.plot(lin.t_s, np.degrees(lin.theta_rad), ":", lw=1.5, label=label)
    if not s.command.profile:  # a step's settling band (a profile has none)
        band = s.thresholds.settling_band * abs(s.command.step_deg)
        target = s.command.initial_deg + s.command.step_deg
        ax.axhspan(target - band, target + band, color="tab:green", alpha=0.12, label=f"{s.thresholds.settling_band:.0%} band")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(f"{name} (deg)")
    title = f"{name.capitalize()} response"
    if s.controller.type == "pid" and name != "roll":
        ax.set_title(f"{title}: Kp={s.controller.kp:g}, Ki={s.controller.ki:g}, Kd={s.controller.kd:g}")
    elif s.controller.type == "pid":
        ax.set_title(f"{title}: roll PID Kp={s.controller.roll_kp:g}, Ki={s.controller.roll_ki:g}, "
                     f"Kd={s.controller.roll_kd:g} N m per rad")
    else:  # a law's own description, whole, over as many lines as it needs
        import textwrap

        ax.set_title("\n".join(textwrap.wrap(f"{title}: {result.controller or s.controller.type}", 90)), fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    figures["pitch_plot"] = fig

    fig = figure((8, 6))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    ax1.plot(t, ref_deg - angle_deg, lw=1.5)
    ax1.set_ylabel(f"{name} tracking error (deg)")
    ax1.grid(alpha=0.3)
    ax2.plot(t, getattr(tr, command), lw=1.2, label=command_label)
    if delivered is not None and s.actuator.enabled:  # what the servo delivered, beside what was asked
        ax2.plot(t, getattr(tr, delivered), lw=1.0, ls="--", label="delivered gimbal angle")
    if name == "roll":
        lim = s.vehicle.roll_torque_limit_n_m
        ax2.axhline(lim, color="tab:red", ls="--", lw=1, label="roll torque limit")
        ax2.axhline(-lim, color="tab:red", ls="--", lw=1)
        ax2.set_ylabel("roll torque (N m)")
    else:
        lim = result.gimbal_limit_rad
        ax2.axhline(lim, color="tab:red", ls="--", lw=1, label="gimbal limit")
        ax2.axhline(-lim, color="tab:red", ls="--", lw=1)
        ax2.set_yscale("symlog", linthresh=max(lim, 1e-3))
        ax2.set_ylabel(f"{command_label.split()[0]} (rad, symlog)")
    ax2.set_xlabel("time (s)")
    ax2.grid(alpha=0.3)
    ax2.legend(loc="upper right")
    fig.suptitle(f"{name.capitalize()} tracking error and control signal")
    figures["error_control_plot"] = fig
    return figures


def plot_vertical(r: VerticalResult, out_dir: Path) -> dict[str, Path]:
    """Write ``flight.png`` (:func:`vertical_figure`)."""
    path = out_dir / "flight.png"
    save_figure(vertical_figure(r), path, dpi=100)
    return {"flight_plot": path}


def vertical_figure(r: VerticalResult):
    """Altitude, vertical speed, thrust and mass, and pitch against time; a 6-DOF vehicle's
    horizontal position and velocity against time and its ground track over the pad and the
    touchdown's limit circle too (a matplotlib Figure)."""
    tr = r.trace
    six = r.scenario.sim.dof == 6
    fig = figure((14, 10) if six else (9, 9))
    grid = fig.add_gridspec(4, 2 if six else 1)
    axes = [fig.add_subplot(grid[0, 0])]
    axes += [fig.add_subplot(grid[i, 0], sharex=axes[0]) for i in range(1, 4)]
    axes[0].plot(tr.t_s, tr.altitude_m)
    axes[0].set_ylabel("altitude (m)")
    axes[1].plot(tr.t_s, tr.vz_m_s)
    axes[1].set_ylabel("vertical speed (m/s)")
    thrust = axes[2].plot(tr.t_s, tr.thrust_n / 1e3, label="thrust (kN)")
    ax_m = axes[2].twinx()
    mass = ax_m.plot(tr.t_s, tr.mass_kg, color="tab:orange", label="mass (kg)")
    axes[2].set_ylabel("thrust (kN)")
    ax_m.set_ylabel("mass (kg)")
    axes[2].legend(thrust + mass, [ln.get_label() for ln in thrust + mass], loc="best", fontsize=8)
    axes[3].plot(tr.t_s, tr.theta_ref_deg, "k--", lw=1, label="command")
    axes[3].plot(tr.t_s, tr.theta_deg, label="pitch")
    axes[3].set_ylabel("pitch (deg)")
    axes[3].set_xlabel("time (s)")
    axes[3].legend(loc="best")
    if six:
        axes += _horizontal_axes(fig, grid, r, axes[0])
    td = r.touchdown
    for ax in axes[:6]:
        ax.grid(alpha=0.3)
        if td is not None:
            ax.axvline(td["time_s"], color="tab:red", ls=":", lw=1)
    fig.suptitle(f"{r.scenario.mode}: " + ("PASS" if r.passed else "FAIL"))
    return fig


def _horizontal_axes(fig, grid, r: VerticalResult, share) -> list:
    """The 6-DOF landing's horizontal position and velocity against time (relative to the pad)
    and its ground track: the pad, the limit circle (``touchdown.max_position_error_m``) and
    where the feet came down."""
    tr, td_lim = r.trace, r.scenario.touchdown
    x, y = tr.x_m - td_lim.pad_x_m, tr.y_m - td_lim.pad_y_m
    pos, vel = fig.add_subplot(grid[0, 1], sharex=share), fig.add_subplot(grid[1, 1], sharex=share)
    pos.plot(tr.t_s, x, label="x (downrange)")
    pos.plot(tr.t_s, y, label="y (crossrange)")
    pos.set_ylabel("from the pad (m)")
    pos.legend(loc="best", fontsize=8)
    vel.plot(tr.t_s, tr.vx_m_s, label="vx")
    vel.plot(tr.t_s, tr.vy_m_s, label="vy")
    vel.set_ylabel("horizontal velocity (m/s)")
    vel.set_xlabel("time (s)")
    vel.legend(loc="best", fontsize=8)
    track = fig.add_subplot(grid[2:, 1])
    track.plot(x, y, lw=1, label="centre of mass")
    limit = td_lim.max_position_error_m
    angle = np.linspace(0.0, 2.0 * np.pi, 200)
    track.plot(limit * np.cos(angle), limit * np.sin(angle), "r--", lw=1, label=f"limit {limit:g} m")
    track.plot([0.0], [0.0], "k+", ms=12, label="pad")
    td = r.touchdown
    if td is not None:
        track.plot([td["x_m"] - td_lim.pad_x_m], [td["y_m"] - td_lim.pad_y_m], "rx", ms=9,
                   label=f"touchdown, {td['position_error_m']:.3g} m off")
    track.set_aspect("equal", adjustable="datalim")
    track.set_xlabel("x from the pad (m)")
    track.set_ylabel("y from the pad (m)")
    track.set_title("ground track", fontsize=10)
    track.legend(loc="best", fontsize=8)
    track.grid(alpha=0.3)
    return [pos, vel, track]
