"""The layers, held by a test (README "What is inside"):

    palletizer  (the command line: the only package that imports all the others)
      ├── hmi        → protocols (its pure declarations only), cellspec
      ├── protocols  → emulator, cellspec
      └── emulator   → cellspec
    cellspec    (what both sides read: the cell file, device names, catalogue limits, errors)

Each package is imported whole in a fresh interpreter and `sys.modules` is read, so an import
hidden behind a function or an importlib string still counts. Circles are found statically,
`TYPE_CHECKING` imports included.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
OURS = ("cellspec", "emulator", "hmi", "protocols", "palletizer")
# The modules of protocols/ that the HMI may import: pure declarations, no emulator.
PROTOCOLS_PURE = ("protocols.contract", "protocols.modbus_map")

LOADER = """
import importlib, json, pkgutil, sys
ours = sys.argv[1].split(",")
for name in sys.argv[2:]:
    mod = importlib.import_module(name)
    if hasattr(mod, "__path__"):
        for info in pkgutil.walk_packages(mod.__path__, prefix=name + "."):
            importlib.import_module(info.name)
print(json.dumps(sorted({m.split(".")[0] for m in sys.modules if m.split(".")[0] in ours})))
"""


def loaded_by(*names: str) -> set[str]:
    """Our top-level packages present in sys.modules after importing `names` (and, for a
    package, every module inside it) in a fresh interpreter."""
    out = subprocess.run(
        [sys.executable, "-c", LOADER, ",".join(OURS), *names],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    )
    return set(json.loads(out.stdout))


@pytest.mark.parametrize(
    ("package", "may_load"),
    [
        ("cellspec", {"cellspec"}),
        ("emulator", {"emulator", "cellspec"}),
        ("hmi", {"hmi", "protocols", "cellspec"}),
        ("protocols", {"protocols", "emulator", "cellspec"}),
    ],
)
def test_each_package_loads_only_the_layers_below_it(package: str, may_load: set[str]) -> None:
    loaded = loaded_by(package)
    assert loaded <= may_load, f"{package} loads {sorted(loaded - may_load)}"


def test_the_hmi_never_loads_the_emulator() -> None:
    """Everything the HMI knows it reads over Modbus, so it works against a real FX3U."""
    assert "emulator" not in loaded_by("hmi", *PROTOCOLS_PURE)


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _import_graph() -> dict[str, set[str]]:
    files = [p for pkg in OURS for p in (ROOT / pkg).rglob("*.py")]
    modules = {_module_name(p): p for p in files}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        edges: set[str] = set()
        is_pkg = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:  # relative
                    anchor = name.split(".") if is_pkg else name.split(".")[:-1]
                    anchor = anchor[: len(anchor) - node.level + 1]
                    base = ".".join([*anchor, base] if base else anchor)
                targets = [f"{base}.{a.name}" for a in node.names] + [base]
            for t in targets:
                while t and t not in modules:  # `from a.b import C`: the module is a.b
                    t = t.rpartition(".")[0]
                if t and t != name:
                    edges.add(t)
        graph[name] = edges
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = 0

    def visit(v: str) -> None:
        nonlocal counter
        index[v] = low[v] = counter
        counter += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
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
                out.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_no_import_circles_anywhere() -> None:
    graph = _import_graph()
    assert len(graph) > 50  # the walk found the tree
    assert _cycles(graph) == []


def test_the_circle_finder_finds_a_circle() -> None:
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_packages_import_no_layer_above_them_statically() -> None:
    """The same rule read from the source, so a TYPE_CHECKING import counts too."""
    below = {
        "cellspec": {"cellspec"},
        "emulator": {"emulator", "cellspec"},
        "protocols": {"protocols", "emulator", "cellspec"},
        "hmi": {"hmi", "protocols", "cellspec"},
    }
    for module, edges in _import_graph().items():
        top = module.split(".")[0]
        if top in below:
            bad = sorted(e for e in edges if e.split(".")[0] not in below[top])
            assert not bad, f"{module} imports {bad}"
