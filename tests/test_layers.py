"""The package's import graph: layers import only downwards, and no two modules import each other.

Every ``import`` in ``src/dexmanip`` counts, also those inside functions (a lazy import is still a dependency);
only imports under ``if TYPE_CHECKING:`` (type hints) are left out. The layers, lowest first, are the ones
the README's "Code layout" describes.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parent.parent / "src" / "dexmanip"

#: Lowest first; a module is in the layer of its longest matching prefix.
LAYERS: tuple[tuple[str, ...], ...] = (
    (
        "errors",
        "vocabulary",
        "formatting",
        "present",
        "resources",
        "untrusted",
        "sandbox",
        "directions",
        "contacts",
        "run",
    ),
    ("objects",),
    ("hand",),
    ("manipulability", "collision", "geometry_shapes", "geometry_report", "geometry_collision", "ik", "tangency"),
    (
        "grasp",
        "analysis",
        "friction",
        "quality",
        "placement",
        "report",
        "capacity.limits",
        "capacity.generators",
        "capacity.highs",
        "capacity.lp",
        "capacity.polytope",
        "capacity.present",
        "trajectory.path",
        "trajectory.follow",
    ),
    ("studies", "capacity.ranking"),
    ("io",),
    # running a study writes its rows (io) as they arrive: above io, which only reads and writes files
    ("studies.study_run",),
    ("distributed", "api", "viz", "reproduce"),
    # "" is the package itself (its lazy public names reach the whole API); "capacity" is the capacity
    # package's __init__, a facade callable as dexmanip.api.capacity (its modules sit with grasp)
    # "trajectory" likewise: its package __init__ is callable as dexmanip.api.trajectory
    ("cli", "", "capacity", "trajectory"),
)


def module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


MODULES = {module_name(p): p for p in SRC.rglob("*.py")}


def layer(module: str) -> int:
    best, depth = None, -1
    for i, names in enumerate(LAYERS):
        for name in names:
            hit = module == name or module.startswith(name + ".") if name else module == ""
            if hit and len(name) > depth:
                best, depth = i, len(name)
    assert best is not None, f"module {module!r} is in no layer: add it to LAYERS"
    return best


def imports_of(module: str) -> set[str]:
    """The package's modules that ``module`` imports (outside ``if TYPE_CHECKING:``)."""
    path = MODULES[module]
    tree = ast.parse(path.read_text())
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    type_only = {
        id(n)
        for node in ast.walk(tree)
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)
        for n in ast.walk(node)
    }
    found: set[str] = set()
    for node in ast.walk(tree):
        if id(node) in type_only:
            continue
        if isinstance(node, ast.Import):
            names = [a.name.removeprefix("dexmanip").lstrip(".") for a in node.names if a.name.startswith("dexmanip")]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".") if package else []
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            elif (node.module or "").startswith("dexmanip"):
                target = node.module.removeprefix("dexmanip").lstrip(".")  # type: ignore[union-attr]
            else:
                continue
            if target == "" and all(a.name == "__version__" for a in node.names):
                continue  # the version string of the package
            names = [target] + [f"{target}.{a.name}".lstrip(".") for a in node.names]
        else:
            continue
        found.update(n for n in names if n in MODULES and n != module)
    return found


GRAPH = {m: imports_of(m) for m in MODULES}


def test_the_graph_is_read():
    # a known edge each way, so that a parser that finds nothing fails here
    assert "grasp" in GRAPH["analysis"] and "manipulability.assembly" in GRAPH["analysis"]
    assert "io.files" in GRAPH["api"] and "io.schemas" in GRAPH["io.files"]


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_import_goes_up_a_layer(module):
    up = sorted(t for t in GRAPH[module] if layer(t) > layer(module))
    assert not up, f"{module or 'dexmanip'} (layer {layer(module)}) imports higher layers: {up}"


def test_no_import_circle():
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    circles: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in GRAPH[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                circles.append(sorted(component))

    for v in sorted(GRAPH):
        if v not in index:
            visit(v)
    assert not circles, f"import circles: {circles}"
