"""Serialised answers of the costly read routes, reused until the database changes.

``/api/v1/summary`` and ``/api/v1/balance`` read weeks of episodes and cost tens of
milliseconds each (`scripts/load_api.py`); many clients asking the same question between
two walks get the bytes computed once. An entry is dropped when any connection, in any
process, commits to the database (SQLite's ``PRAGMA data_version`` on a connection kept
for that), when the database file is replaced, and after ``ttl_s`` seconds (answers that
depend on the clock, such as the balance's windows, move with it).

`ResponseCache.answer` is what a route calls: a hit is answered on the event loop with no
thread and no database session; a miss computes in a thread of its own small pool
(`COMPUTE_SESSIONS`, each with its own session), and the requests that miss the same key
at the same data version meanwhile wait for that one computation instead of each
repeating it (after a walk is stored, 50 dashboards asking at once cost one summary).
"""

from __future__ import annotations

import asyncio
import sqlite3
import threading
import time
from collections.abc import Callable, Hashable
from pathlib import Path

import anyio.to_thread
from anyio import CapacityLimiter

from gaitwatch.storage.db import file_identity

DEFAULT_TTL_S = 10.0
MAX_ENTRIES = 256
#: Bytes kept in all (a page of 500 episodes is about half a megabyte).
MAX_BYTES = 32 * 1024 * 1024
#: Misses computed at once, each in a thread with its own read session (counted in the
#: database pool by `gaitwatch.api.deps`); on 2 cores more would only share the same CPU.
COMPUTE_SESSIONS = 4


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
        # touched on the event loop only: the computation under way per (key, version)
        self._flights: dict[tuple[Hashable, int], asyncio.Task[bytes]] = {}
        self._limiter: CapacityLimiter | None = None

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

    def lookup(self, key: Hashable) -> tuple[bytes | None, int | None]:
        """The bytes stored under ``key`` while still valid (else None), and the data
        version now (None when the database cannot be read: nothing is cached then)."""
        with self._lock:
            try:
                version = self._data_version()
            except sqlite3.Error:
                version = None
            if version is None:
                self._entries.clear()
                return None, None
            if version != self._version:
                self._entries.clear()
                self._version = version
            entry = self._entries.get(key)
            if entry is None or entry[0] < time.monotonic() or entry[1] != version:
                return None, version
            return entry[2], version

    def get(self, key: Hashable) -> bytes | None:
        """The bytes stored under ``key`` while still valid, else None."""
        return self.lookup(key)[0]

    def put(self, key: Hashable, body: bytes, version: int | None) -> None:
        """Keep ``body`` under ``key`` if the data version is still ``version``."""
        with self._lock:
            if version is None or version != self._version:
                return  # the database changed while the answer was computed
            if len(body) > MAX_BYTES:
                return
            held = sum(len(entry[2]) for entry in self._entries.values())
            if len(self._entries) >= MAX_ENTRIES or held + len(body) > MAX_BYTES:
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

    async def answer(self, key: Hashable, compute: Callable[[], bytes]) -> bytes:
        """The bytes under ``key``, computed by ``compute()`` in a thread when not cached.

        ``compute`` opens its own read session (it runs after the data version is read,
        so a write meanwhile makes `put` drop its answer rather than keep a stale one).
        Its exceptions (an `HTTPException` included) reach every request waiting on it.
        """
        body, version = self.lookup(key)
        if body is not None:
            return body
        if version is None:  # unreadable database: no sharing, the route says why
            return await anyio.to_thread.run_sync(compute, limiter=self._compute_limiter())
        flight = (key, version)
        task = self._flights.get(flight)
        if task is None:
            task = asyncio.ensure_future(self._compute(key, version, compute))
            self._flights[flight] = task
            task.add_done_callback(lambda done: self._landed(flight, done))
        # shield: a client that hangs up must not cancel the others' answer
        return await asyncio.shield(task)

    async def _compute(self, key: Hashable, version: int, compute: Callable[[], bytes]) -> bytes:
        body = await anyio.to_thread.run_sync(compute, limiter=self._compute_limiter())
        self.put(key, body, version)
        return body

    def _landed(self, flight: tuple[Hashable, int], task: asyncio.Task[bytes]) -> None:
        if self._flights.get(flight) is task:
            del self._flights[flight]
        if not task.cancelled():
            task.exception()  # retrieved here too, in case every waiter hung up

    def _compute_limiter(self) -> CapacityLimiter:
        if self._limiter is None:  # made in the event loop's context (anyio needs one)
            self._limiter = CapacityLimiter(COMPUTE_SESSIONS)
        return self._limiter

    def close(self) -> None:
        with self._lock:
            if self._conn is not None:
                self._conn.close()
                self._conn = None
