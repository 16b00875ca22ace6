"""Durable coordinator state (an adapter: the only place that touches SQLite)."""

from sarw_edge.store.sqlite import Journal, Store, StoredModel, check_db_path

__all__ = ["Journal", "Store", "StoredModel", "check_db_path"]
