"""The linear model described: ``mpbft linear``'s matrices, transfer functions, Routh table, poles
and margins as a dict and as text, and :func:`linear_model`, the API's handle on the model's
python-control systems.
"""

from __future__ import annotations

from dataclasses import dataclass
import control
import numpy as np
from ..gnc.controllers import roll_config
from ..config import Scenario
from .records import PoleSummary, has_linear_loop, pole_summary
from .model import _gimbal_loop, _statespace_controller, closed_loop, closed_loop_poles, controller, controller_tf, gimbal_plant, loop_tf, margins, plant, plant_matrices, plant_tf, reference_loop_tf
from .routh import characteristic_polynomial, routh_hurwitz


def _poly_str(coeffs: np.ndarray) -> str:
    n = len(coeffs) - 1
    terms = []
    for i, c in enumerate(coeffs):
        p = n - i
        var = "" if p == 0 else ("s" if p == 1 else f"s^{p}")
        terms.append(f"{c:.6g} {var}".strip())
    return " + ".join(terms).replace("+ -", "- ")


def describe(scenario: Scenario) -> dict:
    """Everything ``mpbft linear`` prints, as plain data (JSON-ready)."""
    v, c = scenario.vehicle, scenario.controller
    a, b, cc, d = plant_matrices(v)
    gp, gc = plant_tf(v), controller_tf(c)
    t_cl = reference_loop_tf(scenario)
    ideal = characteristic_polynomial(v, c, ideal=True)
    filt = characteristic_polynomial(v, c, ideal=False)
    poles = pole_summary(closed_loop_poles(scenario))
    poles_ideal = pole_summary(np.roots(ideal))
    mg = margins(scenario)

    def tf_dict(sys: control.TransferFunction) -> dict:
        return {"num": np.asarray(sys.num[0][0], dtype=float).tolist(), "den": np.asarray(sys.den[0][0], dtype=float).tolist()}

    def routh_dict(coeffs: np.ndarray) -> dict:
        r = routh_hurwitz(coeffs)
        return {"coefficients": coeffs.tolist(), "polynomial": _poly_str(coeffs), "table": r.table,
                "sign_changes": r.sign_changes, "stable": r.stable, "note": r.special}

    def pole_dict(p: PoleSummary) -> dict:
        return {
            "poles": [[z.real, z.imag] for z in p.poles],
            "dominant_pole": [p.dominant_pole.real, p.dominant_pole.imag],
            "dominant_damping_ratio": p.dominant_damping_ratio,
            "dominant_natural_frequency_rad_s": p.dominant_natural_frequency_rad_s,
            "least_damped_ratio": p.least_damped_ratio,
            "least_damped_frequency_rad_s": p.least_damped_frequency_rad_s,
            "stable": p.stable,
        }

    return {
        "state_space": {"A": a.tolist(), "B": b.tolist(), "C": cc.tolist(), "D": d.tolist(),
                        "states": ["theta_rad", "q_rad_s"], "input": "delta_rad"},
        "plant_tf": tf_dict(gp),
        "controller_tf": tf_dict(gc),
        "closed_loop_tf": tf_dict(t_cl),
        "characteristic_ideal_derivative": routh_dict(ideal),
        "characteristic_filtered_derivative": routh_dict(filt),
        "poles_filtered": pole_dict(poles),
        "poles_ideal": pole_dict(poles_ideal),
        "margins": {
            "gain_margin": mg.gain_margin, "gain_margin_db": mg.gain_margin_db,
            "phase_margin_deg": mg.phase_margin_deg, "phase_crossover_rad_s": mg.phase_crossover_rad_s,
            "gain_crossover_rad_s": mg.gain_crossover_rad_s,
        },
        "parameters": {"vehicle": scenario.to_dict()["vehicle"], "controller": scenario.to_dict()["controller"]},
    }


def format_description(desc: dict) -> str:
    """Human-readable text of :func:`describe`."""
    from tabulate import tabulate

    ss = desc["state_space"]
    out = ["Linearised pitch plant (Eq. 6-7), x = [theta, q], u = delta:"]
    for name in ("A", "B", "C", "D"):
        rows = ss[name]
        out.append(f"  {name} = " + "; ".join("[" + ", ".join(f"{x:.6g}" for x in r) + "]" for r in rows))

    def tf_line(label: str, tfd: dict) -> str:
        return f"{label} = ({_poly_str(np.array(tfd['num']))}) / ({_poly_str(np.array(tfd['den']))})"

    out += ["", tf_line("G_p(s) (Eq. 11-12)", desc["plant_tf"]), tf_line("G_c(s) (Eq. 13)", desc["controller_tf"]),
            tf_line("T(s) (Eq. 14)", desc["closed_loop_tf"]), ""]
    for key, label in (("characteristic_ideal_derivative", "ideal derivative (Eq. 15-16)"),
                       ("characteristic_filtered_derivative", "filtered derivative")):
        r = desc[key]
        out.append(f"Characteristic polynomial, {label}: {r['polynomial']}")
        n = len(r["table"])
        rows = [[f"s^{n - 1 - i}"] + [f"{x:.6g}" for x in row] for i, row in enumerate(r["table"])]
        out.append(tabulate(rows, tablefmt="plain"))
        verdict = "stable (no sign change in the first column)" if r["stable"] else (
            f"NOT stable: {r['sign_changes']} sign change(s) in the first column")
        out.append(f"Routh-Hurwitz: {verdict}" + (f"; {r['note']}" if r["note"] else ""))
        out.append("")
    for key, label in (("poles_filtered", "with the filter"), ("poles_ideal", "ideal derivative")):
        p = desc[key]
        poles = ", ".join(f"{re:.5g}{im:+.5g}j" if im else f"{re:.5g}" for re, im in p["poles"])
        out.append(f"Closed-loop poles, {label}: {poles}")
        out.append(
            f"  dominant pole {p['dominant_pole'][0]:.5g}{p['dominant_pole'][1]:+.5g}j: zeta {p['dominant_damping_ratio']:.4g}, "
            f"wn {p['dominant_natural_frequency_rad_s']:.4g} rad/s (time constant {1.0 / max(-p['dominant_pole'][0], 1e-300):.4g} s); "
            f"least damped zeta {p['least_damped_ratio']:.4g} at {p['least_damped_frequency_rad_s']:.4g} rad/s"
        )
    m = desc["margins"]

    if m["gain_margin_db"] is None:
        gm = "gain margin: infinite (the phase never crosses -180 deg)"
    else:
        gm = f"gain margin: {m['gain_margin_db']:.4g} dB at {m['phase_crossover_rad_s']:.4g} rad/s"
    if m["phase_margin_deg"] is None:
        pm = "phase margin: infinite (the gain never crosses 0 dB)"
    else:
        pm = f"phase margin: {m['phase_margin_deg']:.4g} deg at {m['gain_crossover_rad_s']:.4g} rad/s"
    out += ["", f"Loop margins of Gc Gp: {gm}; {pm}"]
    return "\n".join(out)


@dataclass(frozen=True)
class LinearModel:
    """A scenario's linear model as python-control objects, for designing a controller on the
    bench's own plant (:func:`linear_model`). Signals in SI units: ``delta`` the gimbal angle (rad;
    the roll loop: the roll torque, N m), ``m_dist`` a disturbance torque (N m), ``theta`` the
    attitude angle of the loop's axis (rad, pitch nose-up +), ``q`` its rate (rad/s), ``r`` the
    commanded angle (rad).

    Attributes:
        plant: the plant, inputs ``delta, m_dist`` (the roll loop: ``delta``), outputs ``theta,
            q``: Eq. 7 (``plant.A``, ``plant.B[:, :1]`` are its A and B), the physical gimbal's
            (:func:`gimbal_plant`) or the bare roll inertia's.
        controller: the attitude law, inputs ``r, theta``, output ``delta`` (the PID of Eq. 13
            with its derivative filter, or the state-space law, continuous; discrete at the
            control period for a law given in discrete time); None for a Python class or an
            external flight computer (no linear law).
        loop: the continuous loop gain ``L = G_c G_p`` (a transfer function) where it is defined
            (the pitch loop of a continuous law), else None.
        closed_loop: the closed loop, inputs ``r, m_dist`` (roll: ``r``), outputs ``theta, q,
            delta``, with the actuator model's servo where it has one: continuous, or discrete at
            the control period for a law given in discrete time; None without a linear law.
        sampled_closed_loop: the exact sampled-data closed loop at the control period (the model
            the flight is cross-checked against to 1e-9 deg); None without a linear law.
        poles: the closed loop's poles, rad/s: those ``mpbft linear`` prints (a discrete law's as
            ``ln(z) / T``); empty without a linear law.
    """

    plant: control.StateSpace
    controller: control.StateSpace | None
    loop: control.TransferFunction | None
    closed_loop: control.StateSpace | None
    sampled_closed_loop: control.StateSpace | None
    poles: np.ndarray


def _roll_plant(scenario: Scenario) -> control.StateSpace:
    i = scenario.vehicle.roll_inertia_kg_m2()
    return control.ss([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0 / i]], np.eye(2), np.zeros((2, 1)),
                      inputs=["delta"], outputs=["theta", "q"], states=["theta", "q"], name="roll")


def linear_model(scenario: Scenario) -> LinearModel:
    """The linear model of ``scenario``'s attitude loop on the axis it steps (see
    :class:`LinearModel`): for the PID and state-space laws the plant, the law and the loops; for
    a Python class or an external flight computer the plant alone."""
    if not isinstance(scenario, Scenario):
        from ..errors import ConfigError

        raise ConfigError(f"linear_model(): expected a Scenario (mpbft_mj.load_scenario), got {type(scenario).__name__}")
    period = scenario.sim.control_period_s
    c = scenario.controller
    roll = scenario.sim.dof == 6 and scenario.command.axis == "roll"
    gimbal = scenario.sim.dof == 6 and scenario.sim.gimbal != "ideal-torque" and not roll
    plant_sys = _roll_plant(scenario) if roll else gimbal_plant(scenario) if gimbal else plant(scenario.vehicle)
    if roll and c.type in ("pid", "statespace"):  # the roll PID holds roll under either law
        law = controller(roll_config(c))
        closed = control.interconnect([plant_sys, law], inplist=["r"], outlist=["theta", "q", "delta"], inputs=["r"],
                                      outputs=["theta", "q", "delta"], name="roll_loop")
        sampled = control.interconnect([control.c2d(plant_sys, period, "zoh"), control.c2d(law, period, "zoh")],
                                       inplist=["r"], outlist=["theta", "q", "delta"], inputs=["r"],
                                       outputs=["theta", "q", "delta"], name="roll_loop")
        loop = controller_tf(roll_config(c)) * control.tf([1.0], [scenario.vehicle.roll_inertia_kg_m2(), 0.0, 0.0])
        return LinearModel(plant_sys, law, loop, closed, sampled, np.asarray(closed_loop_poles(scenario)))
    if not has_linear_loop(scenario):
        return LinearModel(plant_sys, None, None, None, None, np.zeros(0, dtype=complex))
    if gimbal:
        closed, sampled = _gimbal_loop(scenario, None), _gimbal_loop(scenario, period)
        return LinearModel(plant_sys, controller(c), None, closed, sampled, np.asarray(closed_loop_poles(scenario)))
    discrete = c.type == "statespace" and c.discrete
    law = _statespace_controller(c, period if discrete else None) if c.type == "statespace" else controller(c)
    sampled = closed_loop(scenario, sample_period_s=period)
    closed = sampled if discrete else closed_loop(scenario)
    loop = None if discrete else loop_tf(scenario)
    return LinearModel(plant_sys, law, loop, closed, sampled, np.asarray(closed_loop_poles(scenario)))
