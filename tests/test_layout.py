"""The architecture, kept honest: data flows one way (config -> physics and gnc -> engine ->
evaluation -> sinks), so no module imports one downstream of it, there is no import cycle, and the
flight computer and the linear reference never load MuJoCo.

Every import counts: at module level and inside functions (a lazy import is still a dependency).
Only ``if TYPE_CHECKING:`` blocks are left out: they never run (a sink may name a result's type
that way, while the result draws itself through the sink)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parent.parent / "mpbft_mj"


def _module(path: Path) -> str:
    parts = list(path.relative_to(PKG.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module(p): p for p in sorted(PKG.rglob("*.py"))}


def _resolve(name: str) -> str | None:
    """The package's module that ``name`` (a module, or a name in one) belongs to."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _runtime_nodes(tree: ast.AST):
    """Every node except those under ``if TYPE_CHECKING:``."""
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            stack.extend(node.orelse)
            continue
        yield node
        stack.extend(ast.iter_child_nodes(node))


def _imports(module: str) -> tuple[set[str], set[str]]:
    """(the package's modules, the outside top-level packages) that ``module`` imports."""
    path = MODULES[module]
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    inside, outside = set(), set()
    for node in _runtime_nodes(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for a in node.names:
                (inside.add(_resolve(a.name)) if a.name.startswith("mpbft_mj") else outside.add(a.name.split(".")[0]))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[:len(parts) - node.level + 1]) + (f".{node.module}" if node.module else "")
            else:
                base = node.module or ""
            if not base.startswith("mpbft_mj"):
                outside.add(base.split(".")[0])
                continue
            for a in node.names:
                inside.add(_resolve(f"{base}.{a.name}"))
    inside.discard(None)
    inside.discard(module)
    return inside, outside


GRAPH = {m: _imports(m) for m in MODULES}


def _reach(module: str) -> tuple[set[str], set[str]]:
    """Everything ``module`` loads, directly or through the package's modules it imports."""
    seen, outside, todo = set(), set(), [module]
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        seen.add(m)
        todo.extend(GRAPH[m][0])
        outside |= GRAPH[m][1]
        # importing a.b.c runs a/__init__ and a/b/__init__ first
        parent = m.rpartition(".")[0]
        while parent and parent != "mpbft_mj":
            todo.append(parent)
            parent = parent.rpartition(".")[0]
    seen.discard(module)
    return seen, outside


def _in(module: str, *folders: str) -> bool:
    return any(module == f"mpbft_mj.{f}" or module.startswith(f"mpbft_mj.{f}.") for f in folders)


def test_every_module_is_covered():
    # the folders the README's Layout section draws, and nothing else at the top
    assert len(MODULES) > 60
    top = {m.split(".")[1] for m in MODULES if m != "mpbft_mj"}
    assert {"config", "physics", "gnc", "linear", "evaluation", "campaigns", "sinks"} <= top


def test_no_import_cycles():
    index, low, stack, on, cycles, counter = {}, {}, [], set(), [], [0]

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(GRAPH[v][0]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in sorted(GRAPH):
        if v not in index:
            visit(v)
    assert not cycles, f"import cycles: {cycles}"


SINKS = ("sinks", "evaluation", "campaigns", "runner", "cli", "bench")
SINK_LIBRARIES = {"rerun", "matplotlib", "tabulate", "tqdm", "pyarrow", "distributed"}  # pandas: Trace.to_pandas


@pytest.mark.parametrize("module", [m for m in MODULES if _in(m, "physics", "gnc", "config", "engine", "trace")])
def test_the_physics_and_the_laws_import_no_sink(module):
    inside, outside = _reach(module)
    bad = sorted(m for m in inside if _in(m, *SINKS)) + sorted(outside & SINK_LIBRARIES)
    assert not bad, f"{module} loads {bad}"


@pytest.mark.parametrize("module", [m for m in MODULES if _in(m, "gnc", "linear", "config")])
def test_the_flight_computer_and_the_linear_reference_do_not_load_mujoco(module):
    # the flight computer is where users' software goes; the linear reference is independent of the
    # flight's code; the configuration is read by everything
    inside, outside = _reach(module)
    bad = sorted(m for m in inside if _in(m, "physics", "engine")) + sorted(outside & {"mujoco"})
    assert not bad, f"{module} loads {bad}"


@pytest.mark.parametrize("module", [m for m in MODULES if _in(m, "config")])
def test_the_configuration_reads_nothing_downstream(module):
    inside, _ = _reach(module)
    bad = sorted(m for m in inside if not (_in(m, "config") or m == "mpbft_mj.errors"))
    assert not bad, f"{module} loads {bad}"


@pytest.mark.parametrize("folder", sorted({p.parent for p in PKG.rglob("*.py") if p.parent != PKG}))
def test_each_folder_opens_with_what_lives_there_and_what_it_may_import(folder):
    doc = ast.get_docstring(ast.parse((folder / "__init__.py").read_text())) or ""
    assert doc.startswith(f"{folder.name}/"), f"{folder.name}/__init__.py: the docstring names the folder first"
    assert "import" in doc, f"{folder.name}/__init__.py: the docstring says what the folder may import"


MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 80


@pytest.mark.parametrize("module", sorted(MODULES))
def test_modules_and_functions_stay_short(module):
    text = MODULES[module].read_text()
    assert len(text.splitlines()) <= MAX_MODULE_LINES, f"{module}: {len(text.splitlines())} lines"
    long = [f"{n.name} ({n.end_lineno - n.lineno + 1} lines)" for n in ast.walk(ast.parse(text))
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) and n.end_lineno - n.lineno + 1 > MAX_FUNCTION_LINES]
    assert not long, f"{module}: {long}"


@pytest.mark.parametrize("module", [m for m in MODULES if _in(m, "sinks")])
def test_the_sinks_get_the_trace_and_the_result_not_the_engine_or_the_model(module):
    # a sink draws the vehicle from the trace's VehicleDrawing, which physics made once; it never
    # flies, builds a model or runs a campaign
    inside, outside = _reach(module)
    bad = sorted(m for m in inside if _in(m, "engine", "campaigns", "commands", "runner", "cli") or
                 m in ("mpbft_mj.physics.model", "mpbft_mj.physics.model6", "mpbft_mj.physics.batch"))
    bad += sorted(outside & {"mujoco"})
    assert not bad, f"{module} loads {bad}"


@pytest.mark.parametrize("module", [m for m in MODULES if _in(m, "evaluation")])
def test_the_evaluation_reads_the_trace_not_the_physics(module):
    inside, outside = _reach(module)
    bad = sorted(m for m in inside if _in(m, "engine", "physics", "campaigns", "commands", "runner", "cli"))
    bad += sorted(outside & {"mujoco"})
    assert not bad, f"{module} loads {bad}"


def test_every_package_folder_is_installed():
    # pyproject.toml lists the packages a wheel holds: a folder left out installs without it
    import tomllib

    listed = set(tomllib.loads((PKG.parent / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    folders = {_module(p) for p in PKG.rglob("__init__.py")}
    assert folders <= listed, f"not in pyproject.toml's packages: {sorted(folders - listed)}"


def test_every_module_with_compiled_code_names_the_cache():
    # the compiled cache's folder is named by a hash of these sources: a compiled module left out
    # would load its old build after a change
    from mpbft_mj.compiled import _COMPILED_SOURCES

    import re

    marks = re.compile(r"^@law\b|@cfunc\(|= layout\(", re.M)  # a compiled law, a callback, a compiled table
    compiled = {str(p.relative_to(PKG)) for p in PKG.rglob("*.py") if marks.search(p.read_text())}
    compiled -= {"compiled.py"} if "compiled.py" in _COMPILED_SOURCES else set()
    assert compiled <= set(_COMPILED_SOURCES), sorted(compiled - set(_COMPILED_SOURCES))


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_closure_reaches_for_more_than_twelve_names(module):
    import symtable

    path = MODULES[module]
    table = symtable.symtable(path.read_text(), str(path), "exec")
    wide, todo = [], [table]
    while todo:
        t = todo.pop()
        for child in t.get_children():
            if child.get_type() == "function" and len(child.get_frees()) > 12:
                wide.append(f"{child.get_name()} (line {child.get_lineno()}: {len(child.get_frees())} names)")
            todo.append(child)
    assert not wide, f"{module}: {wide}"
