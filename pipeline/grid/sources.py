"""The project files a stage's command runs: the modules its entry point imports, followed
through every `import` of the project's own packages (at any depth, including imports
inside functions). A stage is out of date when one of these changes, not when any file of
a package it never loads does.

Standard library only: the Makefile runs pipeline.run.makefile with the system Python.
"""

from __future__ import annotations

import ast
from functools import cache
from pathlib import Path

from infra.paths import ROOT


@cache
def project_packages(root: Path = ROOT) -> frozenset[str]:
    """The checkout's top-level packages (folders holding an __init__.py): the code whose
    files decide a stage's freshness (third-party code is pinned by the lock files)."""
    return frozenset(p.parent.name for p in root.glob("*/__init__.py"))


def module_file(module: str, root: Path = ROOT) -> Path | None:
    """The file of a project module (`pkg.mod` -> pkg/mod.py or pkg/mod/__init__.py), or
    None when it is not one of the project's."""
    if module.split(".", 1)[0] not in project_packages(root):
        return None
    base = root.joinpath(*module.split("."))
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


def _parents(module: str) -> list[str]:
    """`a.b.c` -> [a, a.b]: the packages Python imports before a module."""
    parts = module.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts))]


@cache
def _imported(path: Path, root: Path) -> tuple[str, ...]:
    """The project modules one file names in its imports (a `from pkg import name` counts
    pkg.name when that is a module, and pkg otherwise)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    found: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append(node.module)
            found += [f"{node.module}.{alias.name}" for alias in node.names
                      if module_file(f"{node.module}.{alias.name}", root) is not None]
    return tuple(m for m in dict.fromkeys(found) if module_file(m, root) is not None)


def import_closure(entry: str, root: Path = ROOT) -> list[str]:
    """Every project file `python -m <entry>` may load (its __main__ for a package), as
    paths relative to `root`, sorted. An entry outside the checkout (an installed package)
    has none: its code is pinned by the environment, as third-party code is."""
    start = module_file(f"{entry}.__main__", root) or module_file(entry, root)
    if start is None:
        return []
    seen: set[Path] = set()
    todo = [start, *(module_file(p, root) for p in _parents(entry))]
    while todo:
        path = todo.pop()
        if path is None or path in seen:
            continue
        seen.add(path)
        for module in _imported(path, root):
            todo += [module_file(m, root) for m in (*_parents(module), module)]
    return sorted(str(p.relative_to(root)) for p in seen)


def module_constant(module: str, name: str, root: Path = ROOT) -> object:
    """The value of a top-level constant `name = <literal>` of a project module, read from
    its source without importing it (for modules whose package imports what the grid's
    standard-library Python does not have); ValueError if it is not a literal there."""
    path = module_file(module, root)
    if path is None:
        raise ValueError(f"{module!r} is not a module of the project's packages")
    for node in ast.parse(path.read_text(), filename=str(path)).body:
        targets = (node.targets if isinstance(node, ast.Assign)
                   else [node.target] if isinstance(node, ast.AnnAssign) else [])
        if any(isinstance(t, ast.Name) and t.id == name for t in targets) and node.value:
            return ast.literal_eval(node.value)
    raise ValueError(f"{path}: no literal constant {name}")
