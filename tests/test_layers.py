"""The package's architecture (docs/architecture.md), checked on its source: every module
imports only from its own layer and the layers below (function-level imports included), no two
modules need each other, and no module is past 500 lines."""

import ast
import importlib
import os
from pathlib import Path

import pytest

import symse3

PACKAGE = Path(symse3.__file__).resolve().parent

#: Bottom to top, as in docs/architecture.md: a module of a layer may import from its own layer
#: and the layers below it. A prefix names a module and everything under it.
LAYERS = [
    ("foundations", ["symse3._checks", "symse3._series", "symse3._threads", "symse3._spd",
                     "symse3.codegen"]),
    ("front doors", ["symse3._dual", "symse3._numeric"]),
    ("Lie groups", ["symse3.so3", "symse3.se3"]),
    ("metric and curves", ["symse3.metric", "symse3.casteljau"]),
    ("robot and control", ["symse3.robot", "symse3.control", "symse3.redundancy",
                           "symse3.limits", "symse3.replay"]),
    ("inverse kinematics", ["symse3.ik"]),
    ("simulator", ["symse3.sim"]),
    ("optimal control", ["symse3.ocp"]),
    ("figures, report and command line", ["symse3.figures", "symse3.report", "symse3.cli",
                                          "symse3.codegen_robot"]),
]
MAX_LINES = 500


def _modules() -> dict[str, Path]:
    """Module name -> file, for every module of the package (ocp/ and figures/ included: they
    are linked into it)."""
    out = {}
    for folder, _, files in os.walk(PACKAGE, followlinks=True):
        for name in files:
            if name.endswith(".py"):
                parts = (Path(folder) / name).relative_to(PACKAGE).with_suffix("").parts
                module = ".".join(("symse3", *parts)).removesuffix(".__init__")
                out[module] = Path(folder) / name
    return out


MODULES = _modules()


def _imports(path: Path) -> set[str]:
    """The symse3 modules a file imports, anywhere in it (``from symse3 import so3`` names the
    module ``symse3.so3``)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("symse3")}
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("symse3"):
            for a in node.names:
                full = f"{node.module}.{a.name}"
                found.add(full if full in MODULES else node.module)
    return {_known(name) for name in found}


def _known(name: str) -> str:
    while name not in MODULES:
        name = name.rpartition(".")[0]
    return name


GRAPH = {m: _imports(p) - {m} for m, p in MODULES.items()}


def _layer(module: str) -> int | None:
    best = None
    for i, (_, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            if module == prefix or module.startswith(prefix + "."):
                best = i
    return best


def test_every_module_has_a_layer():
    assert [m for m in MODULES if m != "symse3" and _layer(m) is None] == []


@pytest.mark.parametrize("module", sorted(m for m in MODULES if m != "symse3"))
def test_a_module_imports_only_its_layer_and_below(module):
    upward = [(other, LAYERS[_layer(other)][0]) for other in sorted(GRAPH[module])
              if other != "symse3" and _layer(other) > _layer(module)]
    assert upward == [], f"{module} ({LAYERS[_layer(module)][0]}) imports from above"


def _circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on_stack, circles = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while not component or component[-1] != v:
                component.append(stack.pop())
                on_stack.discard(component[-1])
            if len(component) > 1:
                circles.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return circles


def test_no_import_circle():
    assert _circles(GRAPH) == []


def test_the_checks_would_see_a_circle_and_an_import():
    """The checks can fail: a circle through three modules is found, and the graph has the
    imports it should (the simulator reads the IK; codegen its C function wrapper)."""
    assert _circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert "symse3.ik" in GRAPH["symse3.sim"] and _layer("symse3.sim") > _layer("symse3.ik")
    assert "symse3.codegen.cfunction" in GRAPH["symse3.codegen"]


def test_no_module_past_500_lines():
    long = {m: n for m, p in MODULES.items() if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert long == {}


@pytest.mark.parametrize("old, new", sorted(symse3.MOVED.items()))
def test_a_moved_module_keeps_its_old_import_name(old, new):
    assert importlib.import_module(old) is importlib.import_module(new)
    assert getattr(symse3, old.rpartition(".")[2]) is importlib.import_module(new)
