"""What the source-reading tests (test_layering.py, test_record_construction.py) share: where the
package's source lives, a module's dotted name, and the module a ``from ... import`` names. Read
with ``ast``; nothing of the package is imported."""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = "octoftc"


def module_name(path: Path, src: Path = SRC) -> str:
    """The dotted name of the module at ``path`` below ``src`` (a package's ``__init__`` is the package)."""
    parts = list(path.relative_to(src).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def resolve_from(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    """The absolute module that ``node`` (a ``from ... import``) in ``module`` imports from."""
    if node.level == 0:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    if node.level > 1:
        base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))
