"""The house holds: no import cycle, no upward import between the floors, no function-level import
of a package module (only the optional extras and the plotting modules are imported where used), and
``import anic`` changes nothing in the process (docs/architecture.md)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "anic"

#: the floors, bottom up: a module may import only from its floor or those below it
FLOORS = [
    ("anic._version", "anic._pytree", "anic._types", "anic._setup", "anic.errors", "anic._registration"),
    ("anic.codegen",),
    ("anic.world",),
    ("anic.control",),
    ("anic.metrics", "anic.engine", "anic.cengine"),
    ("anic.scenario",),
    ("anic.results",),
    ("anic.studies",),
    ("anic.rtstep", "anic.export"),
    ("anic.realtime", "anic.twin", "anic.envs", "anic.report"),
    ("anic.cli", "anic"),
]
#: the scenario floor's own order: schema data below the syntaxes and the arm, below the pieces of a
#: model, the registrations, validation, resolution and the builder
SCENARIO = ["registry", "schema", "specs", "arm", "parts", "blocks", "validate", "design", "resolve", "build"]
#: modules that import heavy or optional packages: imported where they are needed (plotting, extras)
LAZY_MODULES = {"anic.results.figures", "anic.results.animate"}
LAZY_PACKAGES = {"mujoco", "pinocchio", "dask", "matplotlib", "mpl_toolkits", "PIL", "gymnasium", "plotly"}


def _module(path: Path) -> str:
    parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path):
    """(target module, line, nested) of every import of ``path``; relative imports resolved."""
    mod = _module(path)
    pkg = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
    tree = ast.parse(path.read_text())
    nested = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            for sub in ast.walk(node):
                if isinstance(sub, (ast.Import, ast.ImportFrom)):
                    nested.add(id(sub))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, node.lineno, id(node) in nested
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if node.module is None:  # from . import x: each name is a module
                for a in node.names:
                    yield f"{target}.{a.name}", node.lineno, id(node) in nested
            else:
                yield target, node.lineno, id(node) in nested


def _graph():
    modules = {_module(p): p for p in SRC.rglob("*.py")}
    edges = {}
    for mod, path in modules.items():
        out = []
        for target, line, nested in _imports(path):
            if target == "anic" or target.startswith("anic."):
                # "from .x import name": the module is x, or x.name if that is a module
                t = target if target in modules else target.rpartition(".")[0] if target.rpartition(".")[0] in modules else target
                out.append((t, line, nested))
            else:
                out.append((target, line, nested))
        edges[mod] = out
    return modules, edges


def _floor(mod: str) -> int:
    best = (-1, -1)
    for i, floor in enumerate(FLOORS):
        for prefix in floor:
            if mod == prefix or mod.startswith(prefix + "."):
                best = max(best, (len(prefix), i))
    assert best[1] >= 0, f"{mod} is on no floor of FLOORS; add it"
    return best[1]


def test_every_module_is_on_a_floor_and_imports_nothing_above_it():
    modules, edges = _graph()
    bad = []
    for mod, out in edges.items():
        for target, line, _ in out:
            if target in modules and _floor(target) > _floor(mod):
                bad.append(f"{mod}:{line} imports {target} (floor {_floor(target)} > {_floor(mod)})")
            a, b = mod.split("."), target.split(".")
            if target in modules and a[:2] == b[:2] == ["anic", "scenario"] and len(a) > 2 and len(b) > 2:
                if SCENARIO.index(b[2]) > SCENARIO.index(a[2]):
                    bad.append(f"{mod}:{line} imports {target}, above it in the scenario floor's order")
    assert not bad, "\n".join(bad)


def test_no_import_cycle():
    modules, edges = _graph()
    graph = {m: sorted({t for t, _, _ in out if t in modules and t != m}) for m, out in edges.items()}
    # a package's __init__ re-exporting its modules is not a cycle of code: skip edges into a package from inside it
    graph = {m: [t for t in ts if not m.startswith(t + ".")] for m, ts in graph.items()}
    state, stack, cycles = {}, [], []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for t in graph[m]:
            if state.get(t) == 1:
                cycles.append(stack[stack.index(t) :] + [t])
            elif t not in state:
                visit(t)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)
    assert not cycles, "\n".join(" -> ".join(c) for c in cycles)


def test_function_level_imports_are_only_the_extras_and_plotting():
    modules, edges = _graph()
    bad = []
    for mod, out in edges.items():
        for target, line, nested in out:
            if not nested:
                continue
            top = target.split(".")[0]
            if target in LAZY_MODULES or top in LAZY_PACKAGES:
                continue
            bad.append(f"{mod}:{line} imports {target} inside a function")
    assert not bad, "\n".join(bad)


def test_import_has_no_global_side_effect():
    """``import anic`` leaves float64 off and XLA_FLAGS alone; the first entry point (or configure) sets them."""
    code = (
        "import os, jax\n"
        "os.environ.pop('XLA_FLAGS', None)\n"
        "import anic\n"
        "assert not jax.config.jax_enable_x64, 'x64 switched on by import'\n"
        "assert 'XLA_FLAGS' not in os.environ, os.environ.get('XLA_FLAGS')\n"
        "anic.resolve('case1')\n"
        "assert jax.config.jax_enable_x64\n"
        "print('ok')\n"
    )
    env = {k: v for k, v in __import__("os").environ.items() if k != "XLA_FLAGS"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=env)
    assert out.stdout.strip() == "ok", out.stderr[-3000:]


@pytest.mark.parametrize("name", ["anic.world", "anic.control"])
def test_world_and_control_never_read_a_scenario_key(name):
    """The physical side and the blocks see pytrees, never the flat scenario dict: no string of the form
    ``"<section>.<key>"`` of the schema appears in their code."""
    from anic.scenario.schema import SCHEMA

    root = SRC / Path(*name.split(".")[1:])
    found = []
    for path in root.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value in SCHEMA:
                found.append(f"{path.relative_to(SRC)}:{node.lineno}: {node.value!r}")
    assert not found, "\n".join(found)


def test_the_controllers_room_reads_as_short_stages():
    """Every function of the ANIC's room (control/controller.py and its contact laws) is at most 60 lines: the
    step is a row of named stages, not one body with the laws woven through it (issue 28)."""
    files = [SRC / "control" / "controller.py", *sorted((SRC / "control" / "laws").glob("*.py"))]
    long = []
    for path in files:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno - node.lineno + 1 > 60:
                long.append(f"{path.name}:{node.name} ({node.end_lineno - node.lineno + 1} lines)")
    assert not long, long
