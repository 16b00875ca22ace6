"""The import graph of a package tree, read from source (nothing is imported).

Used by the layer contract (``tests/test_layers.py``). An edge ``a -> b``
means module ``a`` imports ``b`` somewhere (at the top, in a function, under
``TYPE_CHECKING``, or through ``importlib.import_module`` with a literal or
f-string name): a dependency is a dependency wherever it is written.
Importing ``p.q.r`` also runs ``p`` and ``p.q``, so those are edges too.

Hand-written rather than import-linter: the contract has per-module rules
(every ``kinds/*`` module not named ``sim_*``) that import-linter expresses
only as lists to keep up to date by hand, and the whole graph builds in a
fraction of a second with :mod:`ast`.
"""

from __future__ import annotations

import ast
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class Graph:
    """Modules of one package (dotted names) and what each imports."""

    package: str
    #: module -> modules of the package it imports
    internal: dict[str, set[str]] = field(default_factory=dict)
    #: module -> top-level names of outside packages it imports (``asyncio``)
    external: dict[str, set[str]] = field(default_factory=dict)
    files: dict[str, Path] = field(default_factory=dict)

    def chain(self, start: str, bad: set[str]) -> list[str] | None:
        """The shortest import chain from ``start`` to a module in ``bad`` (or
        to a module whose name starts with one of them plus a dot)."""

        def hit(m: str) -> bool:
            return any(m == b or m.startswith(b + ".") for b in bad)

        parent: dict[str, str | None] = {start: None}
        todo = deque([start])
        while todo:
            m = todo.popleft()
            for n in sorted(self.internal.get(m, ())):
                if n in parent:
                    continue
                parent[n] = m
                if hit(n):
                    out = [n]
                    p: str | None = m
                    while p is not None:
                        out.append(p)
                        p = parent[p]
                    return out[::-1]
                todo.append(n)
        return None

    def external_chain(self, start: str, bad: set[str]) -> list[str] | None:
        """The shortest chain from ``start`` through the package to an import of
        an outside package in ``bad``; its last element is that package."""
        parent: dict[str, str | None] = {start: None}
        todo = deque([start])
        while todo:
            m = todo.popleft()
            found = self.external.get(m, set()) & bad
            if found:
                out = [min(found), m]
                p = parent[m]
                while p is not None:
                    out.append(p)
                    p = parent[p]
                return out[::-1]
            for n in sorted(self.internal.get(m, ())):
                if n not in parent:
                    parent[n] = m
                    todo.append(n)
        return None


def module_name(root: Path, path: Path) -> str:
    rel = path.relative_to(root.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _literal_prefix(node: ast.expr) -> str | None:
    """A module name written as a literal, or the literal head of an f-string."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    if isinstance(node, ast.JoinedStr) and node.values:
        head = node.values[0]
        if isinstance(head, ast.Constant) and isinstance(head.value, str):
            return head.value.rstrip(".")
    return None


def build(root: Path) -> Graph:
    """The graph of the package whose directory is ``root``."""
    pkg = root.name
    g = Graph(pkg)
    for path in sorted(root.rglob("*.py")):
        g.files[module_name(root, path)] = path
    known = set(g.files)
    for mod, path in g.files.items():
        is_pkg = path.name == "__init__.py"
        here = mod if is_pkg else mod.rpartition(".")[0]
        names: set[str] = set()
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = here.split(".")
                    base = base[: len(base) - (node.level - 1)]
                    target = ".".join([*base, node.module] if node.module else base)
                else:
                    target = node.module or ""
                names.add(target)
                # ``from p import q`` imports the submodule p.q when there is one
                names.update(f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in known)
            elif (
                isinstance(node, ast.Call)
                and node.args
                and (
                    (isinstance(node.func, ast.Attribute) and node.func.attr == "import_module")
                    or (isinstance(node.func, ast.Name) and node.func.id == "import_module")
                )
            ):
                lit = _literal_prefix(node.args[0])
                if lit:
                    names.add(lit)
        internal: set[str] = set()
        external: set[str] = set()
        for n in names:
            if n == pkg or n.startswith(pkg + "."):
                parts = n.split(".")
                for i in range(1, len(parts) + 1):  # the parents run first
                    p = ".".join(parts[:i])
                    if p in known and p != mod:
                        internal.add(p)
            elif n:
                external.add(n.split(".")[0])
        g.internal[mod] = internal
        g.external[mod] = external
    return g
