"""Durable state (adapters: the only places that touch SQLite): the
coordinator's journal and the game referee's."""

from sarw_edge.store.referee import GameRecord, JournalWriteError, RefereeJournal
from sarw_edge.store.sqlite import ENV_RUN_DIR, Journal, Store, StoredModel, check_db_path, journal_path

__all__ = [
    "ENV_RUN_DIR",
    "GameRecord",
    "Journal",
    "JournalWriteError",
    "RefereeJournal",
    "Store",
    "StoredModel",
    "check_db_path",
    "journal_path",
]
