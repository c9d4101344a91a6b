"""Imports run one way: between the four packages, and between the rooms of ``navigation``.

The static import graph (module-level and function-level imports, read with ``ast``) of every
module must have no cycle, and no edge that points up the layers below. The checks are tested on
small graphs first, so that a broken checker cannot pass a broken tree.
"""

import ast
from collections.abc import Iterable, Mapping
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("mbase_driver", "vision", "texture", "navigation")

# what each package may import besides itself (DESIGN.md: navigation uses the other three;
# vision may use texture; nothing imports navigation)
ALLOWED = {
    "mbase_driver": set(),
    "texture": set(),
    "vision": {"texture"},
    "navigation": {"mbase_driver", "vision", "texture"},
}

# navigation's rooms, top to bottom: a room imports only from rooms below it (and itself); the
# leaves may import each other (their own order is kept by the cycle check)
NAVIGATION_LAYERS = (
    ("cli",),
    ("api",),  # `mailbot serve` (cli) starts the daemon's web side (api) over the daemon
    ("daemon",),
    ("config", "eval"),
    ("report",),  # eval writes its reports with report's helpers (report.markdown)
    ("sim",),
    ("record",),  # what a mission saw and did, recorded (MCAP): over the mission's types
    ("mission",),
    ("perception",),
    ("world", "geometry", "io", "parallel", "_validate", "_lazy", "errors"),
)
LEAVES = NAVIGATION_LAYERS[-1]


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_of(path: Path, known: set[str]) -> set[str]:
    """The project modules that ``path`` imports, anywhere in the file (relative imports are
    resolved; ``from pkg import mod`` counts as an import of ``pkg.mod`` when that is a module)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    here = module_name(path)
    package = here if path.name == "__init__.py" else here.rpartition(".")[0]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            names = [
                f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names
            ]
        else:
            continue
        for name in names:
            while name and name not in known:
                name = name.rpartition(".")[0]
            if name and name != here:
                out.add(name)
    return out


def import_graph() -> dict[str, set[str]]:
    files = [p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")]
    known = {module_name(p) for p in files}
    return {module_name(p): imports_of(p, known) for p in files}


def cycles(graph: Mapping[str, Iterable[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module, or of one that imports
    itself (Tarjan's algorithm, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(graph.get(root, ())))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, edges = work[-1]
            for nxt in edges:
                if nxt not in index:
                    index[nxt] = low[nxt] = len(index)
                    stack.append(nxt)
                    on_stack.add(nxt)
                    work.append((nxt, iter(graph.get(nxt, ()))))
                    break
                if nxt in on_stack:
                    low[node] = min(low[node], index[nxt])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        m = stack.pop()
                        on_stack.discard(m)
                        component.append(m)
                        if m == node:
                            break
                    if len(component) > 1 or node in graph.get(node, ()):
                        found.append(sorted(component))
    return found


def _layer(module: str) -> int | None:
    parts = module.split(".")
    if parts[0] != "navigation" or len(parts) == 1:
        return None  # the package face: lazy, it names modules in strings only
    for i, rooms in enumerate(NAVIGATION_LAYERS):
        if parts[1] in rooms:
            return i
    raise AssertionError(f"{module}: not in a layer; add its room to NAVIGATION_LAYERS")


def violations(graph: Mapping[str, Iterable[str]]) -> list[str]:
    """Edges that break the package rules or point up navigation's layers."""
    bad = []
    for src, targets in graph.items():
        for dst in targets:
            a, b = src.split(".")[0], dst.split(".")[0]
            if a != b:
                if b not in ALLOWED[a]:
                    bad.append(f"{src} -> {dst}: {a} may not import {b}")
                continue
            la, lb = _layer(src), _layer(dst)
            if la is None or lb is None or src.split(".")[1] == dst.split(".")[1]:
                continue
            if lb < la or (lb == la and la != len(NAVIGATION_LAYERS) - 1):
                bad.append(
                    f"{src} -> {dst}: {src.split('.')[1]} may not import {dst.split('.')[1]}"
                )
    return bad


def test_the_cycle_finder_finds_cycles_and_only_cycles():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"a"}}) == [["a"]]
    assert cycles({"a": {"b", "c"}, "b": {"c"}, "c": set()}) == []


@pytest.mark.parametrize(
    ("edge", "broken"),
    [
        (("navigation.sim.render", "navigation.cli.main"), True),  # upwards
        (("navigation.mission.runner", "navigation.sim.records"), True),  # upwards
        (("navigation.sim.delivery", "navigation.eval.dataset"), True),  # sideways, same layer
        (("navigation.report.mission", "navigation.eval.dataset"), True),  # upwards
        (("vision.camera", "navigation.world"), True),  # a package into navigation
        (("mbase_driver.driver", "vision.camera"), True),
        (("texture.glcm", "vision.camera"), True),
        (("navigation.cli.main", "navigation.sim.render"), False),  # downwards
        (("navigation.mission.runner", "navigation.perception.plates"), False),
        (("navigation.world", "navigation.geometry"), False),  # leaf to leaf
        (("navigation.mission.fsm", "navigation.mission.records"), False),  # inside a room
        (("vision.plate.detect", "texture.glcm"), False),
    ],
)
def test_the_layer_rules_on_single_edges(edge, broken):
    src, dst = edge
    assert bool(violations({src: {dst}})) is broken


def test_the_import_graph_sees_function_level_imports():
    tree = import_graph()
    # the CLI's commands import the library inside their handlers: the graph must see it
    assert any(dst.startswith("navigation.sim") for dst in tree["navigation.cli.simulate"])
    assert "navigation.errors" in tree["navigation.world"]


def test_no_import_cycles_in_any_package():
    assert cycles(import_graph()) == []


def test_imports_point_down_the_layers():
    assert violations(import_graph()) == []
