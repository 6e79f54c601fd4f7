"""The one thread that writes to the database: episode results and nightly reports."""

from __future__ import annotations

import logging
import queue
import threading
from collections.abc import Callable
from datetime import UTC, datetime
from typing import Any

from gaitwatch.daemon.workers import EpisodeResult

logger = logging.getLogger(__name__)

_STOP = object()


def episode_create(result: EpisodeResult) -> Any:
    """The storage schema of a result (timestamps become aware UTC datetimes)."""
    from gaitwatch.storage.schemas import EpisodeCreate

    gait = dict(result.gait)
    return EpisodeCreate(
        camera=result.camera,
        start=datetime.fromtimestamp(result.start, UTC),
        end=datetime.fromtimestamp(max(result.end, result.start), UTC),
        status=result.status,  # type: ignore[arg-type]
        reason=result.reason,
        quality=result.quality,
        gait=gait,
        steps=result.steps,
        strides=result.strides,
    )


class ResultWriter(threading.Thread):
    """Stores results in order, one transaction each; runs jobs (reports) in the same thread.

    The queue is unbounded on purpose: a finished result is never dropped (results are
    a few kB of numbers, so memory is not the concern it is for silhouettes).
    """

    def __init__(self, database: Any) -> None:
        super().__init__(name="db-writer", daemon=True)
        self.database = database
        self._queue: queue.Queue[Any] = queue.Queue()
        self.written: dict[str, int] = {}
        self.errors = 0
        self.last_ids: list[int] = []

    def put(self, result: EpisodeResult) -> None:
        self._queue.put(result)

    def call(self, job: Callable[[Any], Any]) -> None:
        """Run ``job(session)`` in the writer thread, inside one write session."""
        self._queue.put(job)

    def pending(self) -> int:
        return self._queue.qsize()

    def stop(self, timeout: float = 10.0) -> None:
        """Write everything queued, then end."""
        self._queue.put(_STOP)
        self.join(timeout)

    def run(self) -> None:
        while True:
            item = self._queue.get()
            if item is _STOP:
                return
            try:
                if isinstance(item, EpisodeResult):
                    self._write(item)
                else:
                    with self.database.session(write=True) as session:
                        item(session)
            except Exception:
                self.errors += 1
                logger.exception("database write failed")

    def _write(self, result: EpisodeResult) -> None:
        from gaitwatch.storage.repository import record_episode

        try:
            create = episode_create(result)
        except ValueError as exc:
            # a result storage refuses is still an episode: keep when it happened, and why
            logger.error("episode %d: result refused by storage: %s", result.episode_id, exc)
            create = episode_create(
                EpisodeResult(
                    episode_id=result.episode_id,
                    camera=result.camera,
                    start=result.start,
                    end=result.end,
                    status="failed",
                    reason=f"result refused by storage: {str(exc).splitlines()[0]}"[:200],
                )
            )
        with self.database.session(write=True) as session:
            row_id = record_episode(session=session, episode=create)
        self.written[create.status] = self.written.get(create.status, 0) + 1
        self.last_ids.append(row_id)
        del self.last_ids[:-100]
        logger.info("episode %d stored as #%d (%s)", result.episode_id, row_id, create.status)
