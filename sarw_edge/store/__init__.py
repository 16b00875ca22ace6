"""Durable coordinator state (an adapter: the only place that touches SQLite)."""

from sarw_edge.store.sqlite import ENV_RUN_DIR, Journal, Store, StoredModel, check_db_path, journal_path

__all__ = ["ENV_RUN_DIR", "Journal", "Store", "StoredModel", "check_db_path", "journal_path"]
