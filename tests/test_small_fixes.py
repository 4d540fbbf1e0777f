"""The smaller items of issue 25: figures that cut nothing, legends that name the model compared,
the Python-class lookup order, the C client outside the tracked files."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

import mpbft_mj as mp
from mpbft_mj.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]


def _inside(fig) -> list[str]:
    """What of ``fig`` reaches past its edge, as drawn at the dpi the PNG is written at: the figure's
    tight bounding box (every drawn text, label, tick label and legend) against the figure."""
    fig.set_dpi(110)
    fig.canvas.draw()
    tight = fig.get_tightbbox(fig.canvas.get_renderer())  # inches
    w, h = fig.get_size_inches()
    eps = 0.5 / 110  # half a pixel
    return [f"{side} {value:.3f} in" for side, value, ok in (
        ("left", tight.x0, tight.x0 >= -eps), ("bottom", tight.y0, tight.y0 >= -eps),
        ("right", tight.x1, tight.x1 <= w + eps), ("top", tight.y1, tight.y1 <= h + eps)) if not ok]


@pytest.mark.parametrize("values", [{}, {"controller.type": "python",
                                          "controller.python_class": str(ROOT / "scripts/controllers/lqr.py:LQRWithIntegral")}])
def test_no_title_label_or_legend_is_cut_at_a_figures_edge(values):
    from mpbft_mj.sinks.plots import flight_figures

    sc = mp.load_scenario("pitch-step").with_values({"simulation.duration_s": 3.0, **values})
    result = mp.evaluate(mp.fly(sc))
    for name, fig in flight_figures(result).items():
        assert _inside(fig) == [], name
    landing = mp.evaluate(mp.fly(mp.load_scenario("landing").with_values({"initial.altitude_m": 100.0,
                                                                        "initial.vertical_speed_m_s": -15.0})))
    assert _inside(landing.plot()) == []


def test_a_state_space_laws_legend_and_cross_check_name_its_own_loop(tmp_path):
    from mpbft_mj.sinks.report import format_report
    from mpbft_mj.sinks.plots import flight_figures

    ss = mp.load_scenario("pitch-step").with_values({"simulation.duration_s": 3.0, "controller.type": "statespace",
                                                     "controller.num": [2.0, 1.0], "controller.den": [0.05, 1.0]})
    r = mp.evaluate(mp.fly(ss))
    labels = [t.get_text() for t in flight_figures(r)["pitch_plot"].axes[0].get_legend().get_texts()]
    assert any("state-space law's closed loop" in x for x in labels) and not any("Eq. 14" in x for x in labels)
    assert "Eq. 14" not in format_report(r) and "state-space law's closed loop" in format_report(r)
    assert "Eq. 14" not in r.to_json()["cross_check"]["linear_model"]
    pid = mp.evaluate(mp.fly(mp.load_scenario("pitch-step").with_values({"simulation.duration_s": 3.0})))
    assert "Eq. 14" in format_report(pid) and "Eq. 14" in pid.to_json()["cross_check"]["linear_model"]


def test_a_python_class_file_is_looked_up_beside_the_scenario_then_in_the_current_folder(tmp_path, monkeypatch):
    scen, here = tmp_path / "scen", tmp_path / "here"
    scen.mkdir(), here.mkdir()
    code = "class C:\n    def reset(self): pass\n    def step(self, t, m, r): return 0.0\n"
    toml = '[controller]\ntype = "python"\npython_class = "ctrl.py:C"\n'
    (scen / "s.toml").write_text(toml)
    monkeypatch.chdir(here)
    with pytest.raises(ConfigError) as exc:  # in neither: one line naming both folders, in the order looked
        mp.load_scenario(str(scen / "s.toml"))
    msg = str(exc.value)
    assert str(scen) in msg and str(here) in msg and msg.index(str(scen)) < msg.index(str(here)) and "\n" not in msg
    (here / "ctrl.py").write_text(code)  # the current folder: found there
    assert mp.load_scenario(str(scen / "s.toml")).controller.python_class == f"{here / 'ctrl.py'}:C"
    (scen / "ctrl.py").write_text(code)  # the scenario's folder first
    assert mp.load_scenario(str(scen / "s.toml")).controller.python_class == f"{scen / 'ctrl.py'}:C"


def test_the_readmes_c_client_build_leaves_nothing_for_git_to_track(tmp_path):
    cmd = next(line for line in (ROOT / "README.md").read_text().splitlines() if "pid_client.c -lm" in line
               and line.startswith("mkdir"))
    out = subprocess.run(["git", "check-ignore", "-q", "build/pid_client"], cwd=ROOT)
    assert out.returncode == 0, f"{cmd!r} writes build/pid_client, which .gitignore must cover"
