"""Durable coordinator state (an adapter: the only place that touches SQLite)."""

from sarw_edge.store.sqlite import Journal, Store, StoredModel

__all__ = ["Journal", "Store", "StoredModel"]
