"""Layering: the import graph of ``src/octoftc`` has no cycle (issue 24, item 4).

The graph is computed from the source with ``ast``, not by importing anything: every
``import`` and ``from ... import`` statement counts, at module level and inside functions,
methods and ``if TYPE_CHECKING`` blocks alike (a function-local import is still a dependency:
it only moves the moment the cycle bites). An edge goes from a module to each module it
names: ``from a.b import c`` is an edge to ``a.b.c`` when that is a module of the package,
else to ``a.b``. Only edges inside ``octoftc`` are kept.

The one allowed exception is the CLI's Typer registration: ``octoftc.cli`` (the package,
which owns ``app``) imports its sub-command modules in ``_register()`` so that each registers
its commands, and each sub-command module imports ``app`` (and the exit helpers) from the
package. Those edges, ``octoftc.cli -> octoftc.cli.<sub>``, are left out of the graph;
nothing else in the CLI may close a cycle.
"""

from __future__ import annotations

import ast
from pathlib import Path

from package_ast import PACKAGE, SRC, module_name, resolve_from

#: Cycles that are known and owned by someone, each as the set of its modules. Each entry says
#: who removes it. A cycle not listed here fails the test, and so does an entry that no longer
#: matches a cycle (so the list cannot go stale).
KNOWN_CYCLES: list[tuple[frozenset[str], str]] = [
    # none: sim/coupled.py takes the Simulator class as an argument instead of importing the engine
]


def package_modules() -> dict[str, Path]:
    """Every module of the package, by dotted name."""
    return {module_name(p): p for p in sorted((SRC / PACKAGE).rglob("*.py"))}


def imports_of(module: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The package's modules that ``module`` imports anywhere in its source."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    is_package = path.name == "__init__.py"
    out: set[str] = set()

    def add(name: str) -> None:
        # `import a.b.c` imports a, a.b and a.b.c; the target that matters is the deepest
        # module of the package the name reaches
        while name and name not in modules:
            name = name.rpartition(".")[0]
        if name and name != module:
            out.add(name)

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == PACKAGE:
                    add(alias.name)
        elif isinstance(node, ast.ImportFrom):
            target = resolve_from(module, is_package, node)
            if target.split(".")[0] != PACKAGE:
                continue
            for alias in node.names:
                full = f"{target}.{alias.name}"
                add(full if full in modules else target)
    return out


def _is_cli_registration(src: str, dst: str) -> bool:
    return src == f"{PACKAGE}.cli" and dst.startswith(f"{PACKAGE}.cli.")


def import_graph() -> dict[str, set[str]]:
    modules = package_modules()
    graph = {}
    for name, path in modules.items():
        graph[name] = {d for d in imports_of(name, path, modules) if not _is_cli_registration(name, d)}
    return graph


def strongly_connected(graph: dict[str, set[str]]) -> list[set[str]]:
    """Tarjan's strongly connected components with more than one module (or a self-loop)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[set[str]] = []
    counter = [0]

    def visit(v: str) -> None:  # recursive: the package's import depth is far below the limit
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1 or v in graph.get(v, ()):
                out.append(comp)

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _a_cycle(graph: dict[str, set[str]], comp: set[str]) -> list[str]:
    """A shortest cycle through the first module of ``comp`` (for the message): [a, b, ..., a]."""
    start = min(comp)
    parent: dict[str, str | None] = {start: None}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(graph[v] & comp):
                if w == start:  # back at the start: walk the parents
                    path = [v]
                    while parent[path[-1]] is not None:
                        path.append(parent[path[-1]])
                    return path[::-1] + [start]
                if w not in parent:
                    parent[w] = v
                    nxt.append(w)
        frontier = nxt
    return sorted(comp)


def _cycle_text(graph, comp) -> str:
    return "{" + ", ".join(sorted(comp)) + "}\n      e.g. " + " -> ".join(_a_cycle(graph, comp))


def test_the_graph_sees_module_level_and_function_local_imports():
    graph = import_graph()
    # module level: the CLI's run module imports the package's error types
    assert "octoftc.errors" in graph["octoftc.cli.run"]
    # inside a function: `octoftc run` imports the engine only when it flies
    assert "octoftc.sim.engine" in graph["octoftc.cli.run"]
    # `from . import x` of a submodule inside a function (the root package's lazy names)
    assert {"octoftc.api", "octoftc.plant", "octoftc.errors"} <= graph["octoftc"]
    # `from .x import name` of a name defined in x (not a module): an edge to x
    assert "octoftc.campaign.presets" in graph["octoftc.campaign.spec"]
    # the registration edges are the documented exception, and only they are dropped
    assert "octoftc.cli.run" not in graph["octoftc.cli"]
    assert "octoftc.cli" in graph["octoftc.cli.run"]


def test_a_cycle_is_found():
    g = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": {"e"}}
    assert sorted(map(sorted, strongly_connected(g))) == [["a", "b", "c"], ["e"]]
    assert _a_cycle(g, {"a", "b", "c"}) == ["a", "b", "c", "a"]
    assert _a_cycle(g, {"e"}) == ["e", "e"]


def test_the_package_root_is_imported_by_no_module_of_the_package():
    """``octoftc/__init__.py`` is the top layer (its lazy names reach the engine): a module that
    imports it would close a cycle through the whole stack, or pull it in at import time."""
    graph = import_graph()
    assert not sorted(m for m, deps in graph.items() if PACKAGE in deps)


def test_no_import_cycle():
    graph = import_graph()
    comps = strongly_connected(graph)
    known = {cyc for cyc, _ in KNOWN_CYCLES}
    new = [c for c in comps if frozenset(c) not in known]
    assert not new, ("import cycles in src/octoftc (function-local imports included; move the shared "
                     "definitions to a lower module):\n  " + "\n  ".join(_cycle_text(graph, c) for c in new))


def test_each_allowed_cycle_still_exists():
    """An allow-list entry that no longer matches a cycle must be deleted (it would hide a new one)."""
    comps = [frozenset(c) for c in strongly_connected(import_graph())]
    for cycle, owner in KNOWN_CYCLES:
        assert cycle in comps, f"the allowed cycle {sorted(cycle)} ({owner}) is gone: delete it from KNOWN_CYCLES"
