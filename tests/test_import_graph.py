"""The package's import graph: data flows forward through the floors, and nothing imports back.

Every ``import`` of a ``skillprior`` module (at module level, inside a function, or for
annotations only under ``if TYPE_CHECKING:``) is an edge.
A module may import its own package's modules and those of LOWER floors only; modules of one
floor's different packages do not import each other; and the module graph has no cycle.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "skillprior"

FLOORS = (
    ("names", "geometry", "cores", "point_clouds"),  # single sources, no skillprior import
    ("data",),                                       # the contract every stage reads and writes
    ("robot", "dmp", "prior", "ssvs", "features"),   # the method's pieces
    ("skill", "perception"),
    ("sim", "learn"),
    ("runs",),
    ("reports",),
    ("experiments",),
    ("apps",),
)
"""Top-level modules and packages of ``skillprior``, lowest floor first."""
SIM_FLOORS = (("world",), ("tasks", "fake"), ("teach",), ("execute",))
"""The simulator's own floors: the world, the tasks, teaching (demonstrations), execution."""


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    """ids of the nodes inside ``if TYPE_CHECKING:`` blocks (imports for annotations only)."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and getattr(node.test, "id", None) == "TYPE_CHECKING":
            out |= {id(n) for stmt in node.body for n in ast.walk(stmt)}
    return out


def _imports(path: Path, runtime_only: bool = False) -> set[str]:
    """The skillprior modules ``path`` imports (``from a import b``: ``a.b`` if it is a module);
    ``runtime_only``: without those under ``if TYPE_CHECKING:``."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    tree = ast.parse(path.read_text(), str(path))
    skip = _type_checking_nodes(tree) if runtime_only else set()
    out = set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            for a in node.names:
                sub = f"{module}.{a.name}"
                out.add(sub if _is_module(sub) else module)
    return {m for m in out if m == "skillprior" or m.startswith("skillprior.")}


def _is_module(name: str) -> bool:
    path = PACKAGE.parent.joinpath(*name.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def _graph(runtime_only: bool = False) -> dict[str, set[str]]:
    return {_module_name(p): _imports(p, runtime_only) for p in sorted(PACKAGE.rglob("*.py"))}


def _floor(module: str, floors=FLOORS, depth: int = 1) -> tuple[int, str] | None:
    parts = module.split(".")
    if len(parts) <= depth:
        return None  # the package itself
    for i, floor in enumerate(floors):
        if parts[depth] in floor:
            return i, parts[depth]
    raise AssertionError(f"{module}: not on any floor; add {parts[depth]!r} to FLOORS")


def _violation(a: str, b: str) -> str | None:
    fa, fb = _floor(a), _floor(b)
    if fa is None:
        return None  # the package's own __init__: the public entry points, imported lazily
    if fb is None:
        return f"{a} imports the package {b} (import the module that holds the name)"
    if fa[1] == fb[1]:
        if fa[1] != "sim":
            return None
        sa, sb = _floor(a, SIM_FLOORS, 2), _floor(b, SIM_FLOORS, 2)
        if sa is None or sb is None or sa[1] == sb[1] or sb[0] < sa[0]:
            return None
        return f"{a} (sim floor {sa[0]}) imports {b} (sim floor {sb[0]})"
    if fb[0] < fa[0]:
        return None
    return f"{a} (floor {fa[0]}: {fa[1]}) imports {b} (floor {fb[0]}: {fb[1]})"


def test_every_module_is_on_a_floor():
    for module in _graph():
        _floor(module)  # raises for a module on no floor


def test_no_import_runs_against_the_floors():
    graph = _graph()
    bad = sorted(v for a, bs in graph.items() for b in bs if (v := _violation(a, b)))
    assert not bad, "imports against the data flow:\n" + "\n".join(bad)


def _find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` (module → the modules it imports) as a path, or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for n in sorted(graph.get(m, ())):
            if n == m or n not in graph:
                continue
            if state.get(n) == 1:
                return [*stack[stack.index(n):], n]
            if n not in state and (cycle := visit(n)):
                return cycle
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (cycle := visit(m)):
            return cycle
    return None


def test_the_module_graph_has_no_cycle():
    """Among the imports that run (an annotation-only import may point back: it never runs)."""
    cycle = _find_cycle(_graph(runtime_only=True))
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_the_checks_catch_what_they_should():
    assert _violation("skillprior.data.task_file", "skillprior.sim.world.render")
    assert _violation("skillprior.perception.parts", "skillprior.skill.plan")  # siblings
    assert _violation("skillprior.sim.world.scene", "skillprior.sim.execute.executor")
    assert _violation("skillprior.sim.execute.executor", "skillprior.sim.world.scene") is None
    assert _violation("skillprior.experiments.execution", "skillprior.sim.tasks") is None
    assert _violation("skillprior.ssvs.select", "skillprior")
    assert _floor("skillprior.ssvs.select") == (2, "ssvs")
    assert _find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None
    with pytest.raises(AssertionError, match="not on any floor"):
        _floor("skillprior.somewhere.new")


def test_the_data_package_loads_no_stage_above_it():
    code = ("import json, sys; import skillprior.data; "
            "print(json.dumps(sorted(sys.modules)))")
    loaded = json.loads(subprocess.run([sys.executable, "-c", code], check=True,
                                       capture_output=True, text=True).stdout)
    above = [m for m in loaded if m.split(".")[0] == "sapien" or (
        m.startswith("skillprior.") and m.split(".")[1] not in ("data", *FLOORS[0]))]
    assert "skillprior.data.hdf5" in loaded
    assert not above, f"import skillprior.data loaded {above}"
