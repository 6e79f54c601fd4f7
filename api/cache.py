"""Serialised answers of the costly read routes, reused until the database changes.

``/api/v1/summary`` and ``/api/v1/balance`` read weeks of episodes and cost tens of
milliseconds each (`scripts/load_api.py`); many clients asking the same question between
two walks get the bytes computed once. An entry is dropped when any connection, in any
process, commits to the database (SQLite's ``PRAGMA data_version`` on a connection kept
for that), when the database file is replaced, and after ``ttl_s`` seconds (answers that
depend on the clock, such as the balance's windows, move with it).
"""

from __future__ import annotations

import sqlite3
import threading
import time
from collections.abc import Hashable
from pathlib import Path

from gaitwatch.storage.db import file_identity

DEFAULT_TTL_S = 10.0
MAX_ENTRIES = 256


class ResponseCache:
    """Bytes by key, valid while the database's data version and file stay the same."""

    def __init__(self, path: Path, *, ttl_s: float = DEFAULT_TTL_S) -> None:
        self.path = Path(path)
        self.ttl_s = ttl_s
        self._lock = threading.Lock()
        self._conn: sqlite3.Connection | None = None
        self._identity: tuple[int, int] | None = None
        self._version: int | None = None
        self._entries: dict[Hashable, tuple[float, int, bytes]] = {}

    def _data_version(self) -> int | None:
        identity = file_identity(self.path)
        if identity is None:
            return None
        if self._conn is None or identity != self._identity:
            if self._conn is not None:
                self._conn.close()
            self._conn = sqlite3.connect(
                f"file:{self.path}?mode=ro", uri=True, check_same_thread=False
            )
            self._identity = identity
            self._entries.clear()
        version: int = self._conn.execute("PRAGMA data_version").fetchone()[0]
        return version

    def get(self, key: Hashable) -> bytes | None:
        """The bytes stored under ``key`` while still valid, else None."""
        with self._lock:
            try:
                version = self._data_version()
            except sqlite3.Error:
                version = None
            if version is None:
                self._entries.clear()
                return None
            if version != self._version:
                self._entries.clear()
                self._version = version
            entry = self._entries.get(key)
            if entry is None or entry[0] < time.monotonic() or entry[1] != version:
                return None
            return entry[2]

    def put(self, key: Hashable, body: bytes, version: int | None) -> None:
        """Keep ``body`` under ``key`` if the data version is still ``version``."""
        with self._lock:
            if version is None or version != self._version:
                return  # the database changed while the answer was computed
            if len(self._entries) >= MAX_ENTRIES:
                self._entries.clear()
            self._entries[key] = (time.monotonic() + self.ttl_s, version, body)

    def version(self) -> int | None:
        """The data version now: take it before computing an answer to `put` after."""
        with self._lock:
            try:
                version = self._data_version()
            except sqlite3.Error:
                return None
            if version != self._version:
                self._entries.clear()
                self._version = version
            return version

    def close(self) -> None:
        with self._lock:
            if self._conn is not None:
                self._conn.close()
                self._conn = None
