"""One module per node kind, each wiring a core piece to the bus.

A node kind ``foo-bar`` lives in ``sarw_edge/kinds/foo_bar.py`` (the kind
with ``-`` for ``_``) and exposes its class as ``NODE``, whose ``KIND`` is
``"foo-bar"``. :func:`node_class` finds it by kind, so adding a node needs no
edit here. Modules named ``_*`` are shared helpers, not kinds; only kinds
named ``sim-*`` may use :mod:`sarw_edge.sim`.
"""

from __future__ import annotations

import importlib
import pkgutil
from typing import Any

from sarw_edge.errors import ConfigError
from sarw_edge.node.base import Node


def node_class(kind: str) -> type[Node[Any]]:
    """The node class of ``kind`` (e.g. ``"vpt-worker"``)."""
    module = kind.replace("-", "_")
    if not module.replace("_", "").isalnum():
        raise ConfigError(f"node kind {kind!r}: not a valid name", field="kind")
    try:
        mod = importlib.import_module(f"sarw_edge.kinds.{module}")
    except ModuleNotFoundError as err:
        if err.name == f"sarw_edge.kinds.{module}":
            raise ConfigError(f"unknown node kind {kind!r} (known: {', '.join(kinds())})", field="kind") from None
        raise
    cls = getattr(mod, "NODE", None)
    if cls is None:
        raise ConfigError(f"module sarw_edge.kinds.{module} has no NODE", field="kind")
    return cls  # type: ignore[no-any-return]


def kinds() -> list[str]:
    """Every node kind this build has."""
    import sarw_edge.kinds as pkg

    return sorted(m.name.replace("_", "-") for m in pkgutil.iter_modules(pkg.__path__) if not m.name.startswith("_"))
