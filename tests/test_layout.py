"""The architecture the folders are moving to, kept honest: data flows one way, so the physics and
the laws never import a sink (Rerun, FlightGear, plots, reports) or a campaign."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parent.parent / "mpbft_mj"

# modules of the physics and the control laws, and what they must never import
# (linear.py is the independent reference; it still holds its own text report, so it is not listed)
CORE = ("engine", "model", "model6", "atmosphere", "params", "trace", "errors", "assets", "controllers", "sil",
        "compiled", *(f"gnc/{p.stem}" for p in sorted((PKG / "gnc").glob("*.py"))),
        *(f"physics/{p.stem}" for p in sorted((PKG / "physics").glob("*.py"))))
# the flight computer and the laws in it must not know the physics engine: users' software goes there
NO_MUJOCO = ("controllers", "params", "trace", "errors", "sil", "compiled",
             *(f"gnc/{p.stem}" for p in sorted((PKG / "gnc").glob("*.py"))))
SINKS = ("mpbft_mj.telemetry", "mpbft_mj.plots", "mpbft_mj.flighttest", "mpbft_mj.runner", "mpbft_mj.cli",
         "mpbft_mj.campaigns", "mpbft_mj.vertical", "mpbft_mj.evaluation", "rerun", "matplotlib", "tabulate", "tqdm")


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: resolve against the module's package
                package = ["mpbft_mj", *path.relative_to(PKG).parts[:-1]][:len(path.relative_to(PKG).parts) - node.level + 1]
                base = ".".join(package) + ("." + base if base else "")
                out |= {f"{base}.{a.name}" if not node.module else base for a in node.names}
            else:
                out.add(base)
    return out


@pytest.mark.parametrize("module", CORE)
def test_physics_and_laws_import_no_sink(module):
    imported = _imports(PKG / f"{module}.py")
    bad = sorted(i for i in imported if any(i == s or i.startswith(s + ".") for s in SINKS))
    assert not bad, f"mpbft_mj.{module} imports {bad}"


@pytest.mark.parametrize("module", NO_MUJOCO)
def test_the_flight_computer_does_not_import_mujoco(module):
    imported = _imports(PKG / f"{module}.py")
    bad = sorted(i for i in imported if i == "mujoco" or i.startswith("mujoco.") or i in ("mpbft_mj.engine", "mpbft_mj.model")
                 or i.startswith("mpbft_mj.physics"))
    assert not bad, f"mpbft_mj.{module} imports {bad}"
