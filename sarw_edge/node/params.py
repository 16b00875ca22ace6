"""A node's parameters: a frozen dataclass (``Params`` on the node class),
parsed strictly from a device file's ``params:`` by
:func:`sarw_edge.params.parse_params` (which lives below the node kit, so the
pure core can parse its own files with it)."""

from __future__ import annotations

import dataclasses

from sarw_edge.params import parse_params

__all__ = ["NoParams", "parse_params"]


@dataclasses.dataclass(frozen=True)
class NoParams:
    """For nodes that take none."""
