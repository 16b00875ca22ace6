"""Every ``sarw_edge.x.y`` a docstring under ``sarw_edge/`` names exists: a
module that imports, or an attribute of one. Names are taken from Sphinx
roles (``:mod:``, ``:class:``, ``:func:``, ``:meth:``, ``:attr:``, ``:data:``,
``:exc:``, ``:obj:``) and from plain dotted text alike."""

from __future__ import annotations

import ast
import importlib
import re
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "sarw_edge"

ROLE = re.compile(r":(?:mod|class|func|meth|attr|data|exc|obj):`~?(sarw_edge(?:\.\w+)+)`")
DOTTED = re.compile(r"(?<![\w./])sarw_edge(?:\.[A-Za-z_]\w*)+")


def names_in(text: str) -> set[str]:
    """The ``sarw_edge...`` names a docstring mentions (a trailing ``.`` of a
    sentence, or a ``.py`` of a path, is not part of the name)."""
    out = {m.group(1) for m in ROLE.finditer(text)}
    for m in DOTTED.finditer(text):
        if m.group(0).endswith(".py") or text[m.end() : m.end() + 1] in ("{", "/"):
            continue  # a file's name, or a pattern (``sarw_edge.kinds.{name}``)
        out.add(m.group(0))
    return out


def docstrings(path: Path) -> list[tuple[int, str]]:
    """``(line, text)`` of the module's, every class's and every function's docstring."""
    tree = ast.parse(path.read_text(), filename=str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            doc = ast.get_docstring(node, clean=False)
            if doc:
                first = node.body[0]
                out.append((first.lineno, doc))
    return out


@cache
def resolves(name: str) -> bool:
    """Whether ``name`` is a module that imports or an attribute of one."""
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj: object = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for n, attr in enumerate(parts[i:], i + 1):
            if isinstance(obj, type) and not hasattr(obj, attr) and n == len(parts):
                return _instance_attribute(obj, attr)
            if not hasattr(obj, attr):
                try:  # a submodule its package does not import itself
                    obj = importlib.import_module(f"{getattr(obj, '__name__', '')}.{attr}")
                    continue
                except ImportError:
                    return False
            obj = getattr(obj, attr)
        return True
    return False


def _instance_attribute(cls: type, attr: str) -> bool:
    """Whether instances of ``cls`` have ``attr``: annotated on the class, or
    set by its ``__init__`` (``self.guard = ...``)."""
    for k in cls.__mro__:
        if attr in getattr(k, "__annotations__", {}) or attr in getattr(k, "__slots__", ()):
            return True
        init = k.__dict__.get("__init__")
        if init is not None and attr in getattr(getattr(init, "__code__", None), "co_names", ()):
            return True
    return False


def dead_names(files: list[Path], root: Path) -> list[str]:
    out = []
    for path in files:
        for line, doc in docstrings(path):
            for name in sorted(names_in(doc)):
                if not resolves(name):
                    out.append(f"{path.relative_to(root.parent)}:{line}: {name}")
    return out


def test_every_module_a_docstring_names_exists() -> None:
    files = [p for p in sorted(ROOT.rglob("*.py")) if "vendor" not in p.parts]
    assert dead_names(files, ROOT) == []


def test_the_check_finds_dead_names(tmp_path: Path) -> None:
    pkg = tmp_path / "sarw_edge"
    pkg.mkdir()
    (pkg / "a.py").write_text(
        '"""See :mod:`sarw_edge.viewer.render` and :func:`sarw_edge.data.models.read_model_file`;\n'
        "not :mod:`sarw_edge.viewer.foxglove`, nor sarw_edge.holograms.files, nor\n"
        ':class:`~sarw_edge.holograms.model.NoSuchModel`. A pattern: sarw_edge.kinds.{name}."""\n'
        "def f():\n"
        '    """Calls sarw_edge.protocol.codec.decode. Reads sarw_edge/protocol/keys.py."""\n'
    )
    assert dead_names([pkg / "a.py"], pkg) == [
        "sarw_edge/a.py:1: sarw_edge.holograms.files",
        "sarw_edge/a.py:1: sarw_edge.holograms.model.NoSuchModel",
        "sarw_edge/a.py:1: sarw_edge.viewer.foxglove",
    ]


@pytest.mark.parametrize(
    ("text", "names"),
    [
        ("(:mod:`sarw_edge.bus.zenoh_bus`).", {"sarw_edge.bus.zenoh_bus"}),
        ("in sarw_edge.kinds.robot_agent.", {"sarw_edge.kinds.robot_agent"}),
        ("``sarw_edge/kinds/gateway.py``", set()),
        ("sarw_edge.kinds.vpt_worker.py", set()),
    ],
)
def test_names_are_read_as_written(text: str, names: set[str]) -> None:
    assert names_in(text) == names
