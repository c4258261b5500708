"""Records are built by keyword (issue 24, item 3 "One record discipline").

A record is a ``typing.NamedTuple`` class defined in ``src/octoftc``. Built positionally,
``Params(a, b, c)``, two fields of the same type can be swapped with no error, and a field
inserted in the middle of the class silently shifts every later value. So every construction of
a record in ``src/octoftc`` names its fields: ``Params(gain=a, limit=b, rate=c)``.

The test reads the source with ``ast`` (nothing is imported). A call is a construction of a
record when its callee resolves, by name, to a record class: a class defined in the module, a
name imported from another module of the package (``from .x import P``, re-exports followed),
or an attribute of an imported module (``contracts.P``). It is flagged when it passes more
than one positional argument, or any ``*args``, or goes through ``P._make(...)`` (positional
by construction). A one-argument call is let through: it cannot swap two fields.

Two ways out, each visible at the site or here:

- a ``# positional: <reason>`` comment on one of the call's lines (or the line above), for a
  site that cannot take keywords (a compiled kernel that rejects them, say);
- an entry of :data:`ALLOWED`, by file, record class and enclosing function, with the number of
  sites it covers. An entry that no longer matches exactly that many sites fails the test, so
  the list cannot go stale.
"""

from __future__ import annotations

import ast
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from package_ast import PACKAGE, SRC, module_name, resolve_from

#: (file relative to src/octoftc, record class, enclosing function or "*" for any) -> number of
#: positional sites it allows. Keep each entry commented with who converts it and when.
#: None today: every record of the package is built by keyword.
ALLOWED: dict[tuple[str, str, str], int] = {}


@dataclass(frozen=True)
class Site:
    path: str  # relative to src/octoftc
    line: int
    record: str  # qualified name of the record class
    function: str  # dotted enclosing scope, "<module>" at top level
    why: str

    def __str__(self) -> str:
        return f"src/{PACKAGE}/{self.path}:{self.line}: {self.record.rpartition('.')[2]}({self.why}) in {self.function}"


def _is_namedtuple_base(base: ast.expr) -> bool:
    return (isinstance(base, ast.Name) and base.id == "NamedTuple") or (
        isinstance(base, ast.Attribute) and base.attr == "NamedTuple"
    )


class _Module:
    """What one module binds at its top level, as far as record names go."""

    def __init__(self, name: str, path: Path, src: Path) -> None:
        self.name = name
        self.path = path
        self.rel = path.relative_to(src / PACKAGE).as_posix()
        self.source = path.read_text(encoding="utf-8")
        self.tree = ast.parse(self.source, filename=str(path))
        is_package = path.name == "__init__.py"
        self.records: set[str] = set()  # NamedTuple classes defined here
        self.subclasses: dict[str, list[ast.expr]] = {}  # other classes, by their bases
        self.imported: dict[str, tuple[str, str]] = {}  # local name -> (module, name)
        self.modules: dict[str, str] = {}  # local name -> dotted module it is bound to
        self.aliases: dict[str, str] = {}  # `Alias = Name` at top level
        for node in self.tree.body:
            if isinstance(node, ast.ClassDef):
                if any(_is_namedtuple_base(b) for b in node.bases):
                    self.records.add(node.name)
                else:
                    self.subclasses[node.name] = node.bases
            elif isinstance(node, ast.Assign) and isinstance(node.value, ast.Call):
                f = node.value.func
                if (isinstance(f, ast.Name) and f.id in ("NamedTuple", "namedtuple")) or (
                    isinstance(f, ast.Attribute) and f.attr in ("NamedTuple", "namedtuple")
                ):
                    self.records.update(t.id for t in node.targets if isinstance(t, ast.Name))
            elif isinstance(node, ast.Assign) and isinstance(node.value, ast.Name):
                for t in node.targets:
                    if isinstance(t, ast.Name):
                        self.aliases[t.id] = node.value.id
        # imports anywhere in the file (function-local ones bind the same names where used)
        for node in ast.walk(self.tree):
            if isinstance(node, ast.Import):
                for a in node.names:
                    if a.asname:
                        self.modules[a.asname] = a.name
                    else:
                        self.modules.setdefault(a.name.split(".")[0], a.name.split(".")[0])
            elif isinstance(node, ast.ImportFrom):
                target = resolve_from(name, is_package, node)
                for a in node.names:
                    self.imported[a.asname or a.name] = (target, a.name)


class RecordIndex:
    def __init__(self, src: Path = SRC) -> None:
        self.src = src
        self.mods = {
            module_name(p, src): _Module(module_name(p, src), p, src)
            for p in sorted((src / PACKAGE).rglob("*.py"))
        }

    def resolve(self, module: str, name: str, seen: frozenset = frozenset()) -> str | None:
        """Qualified name of the record class that ``name`` denotes in ``module``, or None."""
        key = (module, name)
        if key in seen:
            return None
        seen = seen | {key}
        m = self.mods.get(module)
        if m is None:
            return None
        if name in m.records:
            return f"{module}.{name}"
        if name in m.subclasses:  # a class deriving from a record is constructed like one
            for b in m.subclasses[name]:
                if isinstance(b, ast.Name) and (q := self.resolve(module, b.id, seen)):
                    return q
            return None
        if name in m.aliases:
            return self.resolve(module, m.aliases[name], seen)
        if name in m.imported:
            target, orig = m.imported[name]
            if f"{target}.{orig}" in self.mods:  # a module, not a class
                return None
            return self.resolve(target, orig, seen)
        return None

    def _module_of(self, module: str, expr: ast.expr) -> str | None:
        """The dotted module an expression such as ``contracts`` or ``octoftc.sim.x`` names."""
        m = self.mods[module]
        if isinstance(expr, ast.Name):
            if expr.id in m.modules:
                return m.modules[expr.id]
            if expr.id in m.imported:
                target, orig = m.imported[expr.id]
                full = f"{target}.{orig}"
                return full if full in self.mods else None
            return None
        if isinstance(expr, ast.Attribute):
            base = self._module_of(module, expr.value)
            if base is not None and f"{base}.{expr.attr}" in self.mods:
                return f"{base}.{expr.attr}"
        return None

    def callee(self, module: str, func: ast.expr) -> tuple[str | None, bool]:
        """(record class the callee constructs, whether it goes through ``_make``)."""
        make = False
        if isinstance(func, ast.Attribute) and func.attr == "_make":
            func, make = func.value, True
        if isinstance(func, ast.Name):
            return self.resolve(module, func.id), make
        if isinstance(func, ast.Attribute):
            owner = self._module_of(module, func.value)
            if owner is not None:
                return self.resolve(owner, func.attr), make
        return None, make

    def _own_class_calls(self, mod: _Module) -> dict[int, str]:
        """Calls that build a record from inside its own class: ``cls(...)`` in a classmethod,
        ``type(self)(...)`` and ``self.__class__(...)`` in a method (by id of the call node)."""
        out: dict[int, str] = {}
        for node in mod.tree.body:
            if not isinstance(node, ast.ClassDef) or (record := self.resolve(mod.name, node.name)) is None:
                continue
            for fn in node.body:
                if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)) or not fn.args.args:
                    continue
                first = fn.args.args[0].arg
                is_cm = any(isinstance(d, ast.Name) and d.id == "classmethod" for d in fn.decorator_list)
                for call in ast.walk(fn):
                    if not isinstance(call, ast.Call):
                        continue
                    f = call.func
                    if isinstance(f, ast.Attribute) and f.attr == "_make":
                        f = f.value
                    own = (is_cm and isinstance(f, ast.Name) and f.id == first) or (
                        not is_cm and isinstance(f, ast.Call) and isinstance(f.func, ast.Name)
                        and f.func.id == "type" and len(f.args) == 1
                        and isinstance(f.args[0], ast.Name) and f.args[0].id == first) or (
                        not is_cm and isinstance(f, ast.Attribute) and f.attr == "__class__"
                        and isinstance(f.value, ast.Name) and f.value.id == first)
                    if own:
                        out[id(call)] = record
        return out

    def sites(self) -> list[Site]:
        """Every construction of a record with more than one positional argument."""
        out: list[Site] = []
        for mod in self.mods.values():
            lines = mod.source.splitlines()
            own = self._own_class_calls(mod)
            for call, scope in _calls_with_scope(mod.tree):
                record, make = self.callee(mod.name, call.func)
                if id(call) in own:
                    record = own[id(call)]
                    make = isinstance(call.func, ast.Attribute) and call.func.attr == "_make"
                if record is None:
                    continue
                star = any(isinstance(a, ast.Starred) for a in call.args)
                if make:
                    why = "_make"
                elif star:
                    why = "*args"
                elif len(call.args) > 1:
                    why = f"{len(call.args)} positional"
                else:
                    continue
                span = lines[max(call.lineno - 2, 0): call.end_lineno]
                if any("# positional:" in ln and ln.split("# positional:", 1)[1].strip() for ln in span):
                    continue
                out.append(Site(mod.rel, call.lineno, record, scope, why))
        return out


def _calls_with_scope(tree: ast.Module):
    """Each call of the module with the dotted name of the function or class around it."""
    stack: list[tuple[ast.AST, str]] = [(tree, "<module>")]
    while stack:
        node, scope = stack.pop()
        for child in ast.iter_child_nodes(node):
            inner = scope
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                inner = child.name if scope == "<module>" else f"{scope}.{child.name}"
            if isinstance(child, ast.Call):
                yield child, scope
            stack.append((child, inner))


def _allowed_key(site: Site) -> tuple[str, str, str] | None:
    cls = site.record.rpartition(".")[2]
    for path, record, function in ALLOWED:
        if path == site.path and record in ("*", cls) and function in ("*", site.function):
            return (path, record, function)
    return None


def test_records_are_built_by_keyword():
    sites = RecordIndex().sites()
    used: Counter = Counter()
    bad: list[Site] = []
    for s in sites:
        key = _allowed_key(s)
        if key is None:
            bad.append(s)
        else:
            used[key] += 1
    assert not bad, (
        f"{len(bad)} record construction(s) pass fields by position; name them "
        "(or add `# positional: <reason>` where keywords cannot work):\n" + "\n".join(map(str, sorted(bad, key=str)))
    )
    stale = {k: (n, used[k]) for k, n in ALLOWED.items() if used[k] != n}
    assert not stale, f"ALLOWED entries whose count (expected, found) no longer matches: {stale}"


def test_the_scan_sees_records(tmp_path):
    """The scan can fail: positional, star and ``_make`` constructions of a record are all found,
    through a direct name, an import, a re-export and a module attribute; keyword calls, one
    positional argument and a justified site are not."""
    pkg = tmp_path / PACKAGE
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("from .recs import P\n")
    (pkg / "sub" / "recs.py").write_text(
        "from typing import NamedTuple\n"
        "class P(NamedTuple):\n    a: float\n    b: float\n"
        "class Q(P):\n    pass\n"
        "def f():\n    return P(1.0, 2.0)\n"  # line 8
        "class R(NamedTuple):\n    a: float\n    b: float\n"
        "    @classmethod\n    def of(cls, v):\n        return cls(v, v)\n"  # line 14
        "    def copy(self):\n        return type(self)(*self)\n"  # line 16
        "    def same(self):\n        return self.__class__(a=self.a, b=self.b)\n"
    )
    (pkg / "user.py").write_text(
        "from .sub import P\n"
        "from .sub import recs\n"
        "def g(v):\n"
        "    x = P(a=1.0, b=2.0)\n"  # fine
        "    y = P(v)\n"  # one positional: fine
        "    z = recs.P(1.0,\n             2.0)\n"  # line 6
        "    w = P(*v)\n"  # line 8
        "    u = recs.Q._make(v)\n"  # line 9
        "    t = P(1.0, 2.0)  # positional: a compiled site that rejects keywords\n"
        "    return x, y, z, w, u, t\n"
    )
    found = {(s.path, s.line, s.why) for s in RecordIndex(tmp_path).sites()}
    assert found == {
        ("sub/recs.py", 8, "2 positional"),
        ("sub/recs.py", 14, "2 positional"),
        ("sub/recs.py", 16, "*args"),
        ("user.py", 6, "2 positional"),
        ("user.py", 8, "*args"),
        ("user.py", 9, "_make"),
    }
