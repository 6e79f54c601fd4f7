"""The one thread that writes to the database: episode results and nightly reports.

A result is never dropped silently. A write that fails (full disk, read-only or immutable
file, I/O error, the file deleted) keeps the result, in order with the ones after it, and
is retried with back-off; while writes fail the writer is `failing` (the daemon's
``/health`` turns ``degraded`` with the reason and the systemd watchdog is no longer fed),
the held results are mirrored into the journal beside the database
(`gaitwatch.daemon.journal`), and the log names each episode held. At stop, what is still
held stays in the journal for the next start; where even that fails, each episode is
logged as lost, and `lost` tells the daemon to exit non-zero.

An episode gets its row when it is queued for a worker: `ResultWriter.queued` stores it
``processing``, and its result later updates that row. At start-up, before anything else
is written, rows a previous run left ``processing`` (it was killed) become ``interrupted``,
so a walk in progress is never absent.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections import deque
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from gaitwatch.daemon import journal
from gaitwatch.daemon.workers import EpisodeResult

logger = logging.getLogger(__name__)

_STOP = object()
RETRY_FIRST_S = 0.5
RETRY_MAX_S = 30.0
# Results held while the database refuses them: 2000 is more than a day of walks, and
# bounds the memory (a result is a few kB of numbers).
MAX_HELD = 2000
FILE_CHECK_S = 2.0  # how often an idle writer looks whether the database file is still there
PROCESSING = "processing"
QUEUED_REASON = "queued for measurement"
INTERRUPTED_REASON = "the daemon stopped before it was measured"

# Which episode a result belongs to: the daemon's episode numbers start again at each run,
# so its camera and start time go with it (a journal may hold results of the run before).
Key = tuple[int, str, float]


def key_of(result: EpisodeResult) -> Key:
    return (result.episode_id, result.camera, result.start)


def queued_result(result: EpisodeResult) -> EpisodeResult:
    """The ``processing`` marker of an episode handed to the workers (its row until done)."""
    return EpisodeResult(
        episode_id=result.episode_id,
        camera=result.camera,
        start=result.start,
        end=result.end,
        status=PROCESSING,
        reason=QUEUED_REASON,
        gait={"duration_s": result.gait.get("duration_s")},
    )


def settle_held(held: list[EpisodeResult]) -> list[EpisodeResult]:
    """Results a previous run left in the journal, with each ``processing`` marker whose
    result never came made ``interrupted`` (that run stopped before measuring it)."""
    finished = {key_of(r) for r in held if r.status != PROCESSING}
    out = []
    for r in held:
        if r.status == PROCESSING and key_of(r) not in finished:
            r = EpisodeResult(
                episode_id=r.episode_id,
                camera=r.camera,
                start=r.start,
                end=r.end,
                status="interrupted",
                reason=INTERRUPTED_REASON,
                gait=dict(r.gait),
            )
        out.append(r)
    return out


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


def describe(result: EpisodeResult) -> str:
    """How the log names an episode: its number, camera and start (never a gait value)."""
    start = datetime.fromtimestamp(result.start, UTC).isoformat(timespec="seconds")
    return f"episode {result.episode_id} ({result.camera}, {start}, {result.status})"


def _retryable(exc: BaseException) -> bool:
    """Faults of the storage (disk full, I/O, read-only, file gone) rather than of the row."""
    from sqlalchemy import exc as sa

    from gaitwatch.storage.db import DatabaseFileError

    if isinstance(exc, (sa.OperationalError, sa.TimeoutError, DatabaseFileError, OSError)):
        return True
    # the plain DatabaseError is "disk image is malformed" and kin; its subclasses
    # (IntegrityError, DataError...) are about the row and would fail forever
    return type(exc) is sa.DatabaseError


def _failed_copy(result: EpisodeResult, why: str) -> EpisodeResult:
    return EpisodeResult(
        episode_id=result.episode_id,
        camera=result.camera,
        start=result.start,
        end=result.end,
        status="failed",
        reason=f"result refused by storage: {why.splitlines()[0]}"[:200],
    )


class ResultWriter(threading.Thread):
    """Stores results in order, one transaction each; runs jobs (reports) in the same thread.

    Parameters
    ----------
    database : the `gaitwatch.storage.db.Database` written to.
    journal_file : where held results are mirrored (None: memory only).
    held : results a previous run left in the journal, stored first.
    """

    def __init__(
        self,
        database: Any,
        *,
        journal_file: Path | None = None,
        held: list[EpisodeResult] | None = None,
        retry_first_s: float = RETRY_FIRST_S,
        retry_max_s: float = RETRY_MAX_S,
    ) -> None:
        super().__init__(name="db-writer", daemon=True)
        self.database = database
        self.journal_file = journal_file
        self._queue: queue.Queue[Any] = queue.Queue()
        self._held: deque[EpisodeResult] = deque(settle_held(list(held or [])))
        self._rows: dict[Key, int] = {}  # row ids of the episodes stored processing
        self._interrupt_left = True  # rows a killed run left processing: done before writing
        self._announced: set[int] = set()
        self._retry_first_s = retry_first_s
        self._retry_max_s = retry_max_s
        self._delay = retry_first_s
        self._next_try = 0.0
        self._journal_ok = True
        self._journaled = bool(held)
        self.written: dict[str, int] = {}
        self.errors = 0
        self.last_ids: list[int] = []
        self.failing: str | None = None  # why writes fail now; None while they work
        self.failing_since: float | None = None
        self.notices: list[str] = []  # faults recovered from, kept for /health until restart
        self.lost = 0  # results neither stored nor journaled (only ever set at stop)
        self.dropped = 0  # results given up past MAX_HELD, each logged

    # -- the interface of the other threads --------------------------------------------------

    def put(self, result: EpisodeResult) -> None:
        self._queue.put(result)

    def queued(self, result: EpisodeResult) -> None:
        """Give an episode queued for a worker its row now (``processing``); the result
        that `put` brings later replaces it."""
        self._queue.put(queued_result(result))

    def call(self, job: Callable[[Any], Any]) -> None:
        """Run ``job(session)`` in the writer thread, inside one write session."""
        self._queue.put(job)

    def pending(self) -> int:
        """Results not stored yet: queued, or held while the database refuses them."""
        return self._queue.qsize() + len(self._held)

    def held(self) -> int:
        return len(self._held)

    def status(self) -> dict[str, Any]:
        """The writer's part of ``/health``: counts and reasons, no gait data."""
        return {
            "writing": self.failing is None,
            "failing": self.failing,
            "failing_since": self.failing_since,
            "held": len(self._held),
            "written": sum(self.written.values()),
            "written_by_status": dict(self.written),  # for /metrics' episodes_total{status}
            "errors": self.errors,
            "dropped": self.dropped,
            "notices": list(self.notices),
        }

    def stop(self, timeout: float = 10.0) -> None:
        """Write everything queued (one last try for what is held), then end."""
        self._queue.put(_STOP)
        self.join(timeout)

    # -- the thread --------------------------------------------------------------------------

    def run(self) -> None:
        self._idle_check()  # the rows a killed run left processing, before any new one
        while True:
            wait = max(self._next_try - time.monotonic(), 0.0) if self._held else FILE_CHECK_S
            try:
                item = self._queue.get(timeout=wait)
            except queue.Empty:
                item = None
            if item is _STOP:
                self._final()
                return
            if isinstance(item, EpisodeResult):
                self._hold(item)
            elif item is not None:
                self._job(item)
            if self._held and time.monotonic() >= self._next_try:
                self._flush()
            elif not self._held and item is None:
                self._idle_check()

    def _hold(self, result: EpisodeResult) -> None:
        if len(self._held) >= MAX_HELD:
            gone = self._held.popleft()
            self.dropped += 1
            logger.error(
                "%s dropped: %d results already wait for the database (%s)",
                describe(gone),
                MAX_HELD,
                self.failing,
            )
        if result.status != PROCESSING and self._held:
            # its marker not stored yet (the database refuses writes): the result replaces it
            key = key_of(result)
            for i, waiting in enumerate(self._held):
                if waiting.status == PROCESSING and key_of(waiting) == key:
                    del self._held[i]
                    break
        self._held.append(result)
        if self.failing is not None:
            self._announce()
            self._save_journal()

    def _job(self, job: Callable[[Any], Any]) -> None:
        try:
            self._check_file()
            with self.database.session(write=True) as session:
                job(session)
        except Exception:
            # jobs are catch-ups (reports, retention): the next run redoes what this one missed
            self.errors += 1
            logger.exception("database job failed (it is redone at the next nightly run)")

    def _flush(self) -> None:
        while self._held:
            result = self._held[0]
            try:
                self._store(result)
            except Exception as exc:
                self._failed(exc)
                return
            self._held.popleft()
            self._announced.discard(result.episode_id)
        if self.failing is not None:
            logger.warning("database writes work again: every held result is stored")
        self.failing = None
        self.failing_since = None
        self._delay = self._retry_first_s
        if self._journaled:
            self._save_journal()

    def _failed(self, exc: Exception) -> None:
        self.errors += 1
        first = self.failing is None
        self.failing = f"database writes fail: {str(exc).splitlines()[0][:200]}"
        if first:
            self.failing_since = time.time()
        self._announce()
        if not first:
            logger.warning(
                "%s (%d result(s) held, retry in %.1f s)",
                self.failing,
                len(self._held),
                self._delay,
            )
        self._next_try = time.monotonic() + self._delay
        self._delay = min(self._delay * 2, self._retry_max_s)
        self._save_journal()

    def _announce(self) -> None:
        """Name each held episode once in the log, with why it waits."""
        for result in self._held:
            if result.episode_id not in self._announced:
                self._announced.add(result.episode_id)
                logger.error(
                    "%s not stored yet: %s; held and retried", describe(result), self.failing
                )

    def _save_journal(self) -> None:
        if self.journal_file is None:
            return
        try:
            journal.save(self.journal_file, list(self._held))
        except OSError as exc:
            if self._journal_ok:
                logger.error(
                    "cannot keep the held results in %s either (%s): they wait in memory",
                    self.journal_file,
                    exc.strerror or exc,
                )
            self._journal_ok = False
            return
        self._journal_ok = True
        self._journaled = bool(self._held)

    def _final(self) -> None:
        if self._held:
            self._flush()
        if not self._held:
            return
        self._save_journal()
        for result in self._held:
            if self._journal_ok and self.journal_file is not None:
                logger.error(
                    "%s not stored: kept in %s, written at the next start",
                    describe(result),
                    self.journal_file,
                )
            else:
                self.lost += 1
                logger.error(
                    "%s LOST: %s, and no journal could hold it", describe(result), self.failing
                )

    # -- one write ---------------------------------------------------------------------------

    def _idle_check(self) -> None:
        try:
            self._check_file()
            self._interrupt_left_rows()
        except Exception as exc:
            self._failed(exc)
            return
        if self.failing is not None:
            logger.warning("the database can be written again")
            self.failing = self.failing_since = None
            self._delay = self._retry_first_s

    def _check_file(self) -> None:
        """A deleted or replaced database file is noticed, said, and opened anew."""
        from gaitwatch.storage.db import DatabaseGoneError

        try:
            self.database.check_file()
        except DatabaseGoneError as exc:
            notice = (
                f"{exc}; a new database was opened at {self.database.path} "
                f"({datetime.now(UTC).isoformat(timespec='seconds')}): what the old file "
                "held is not in it"
            )
            logger.error("%s", notice)
            self.database.reopen()  # raises, and the write is retried, when that fails too
            self.notices.append(notice)

    def _interrupt_left_rows(self) -> None:
        if not self._interrupt_left:
            return
        from gaitwatch.storage.repository import interrupt_processing

        with self.database.session(write=True) as session:
            count = interrupt_processing(session=session, reason=INTERRUPTED_REASON)
        self._interrupt_left = False
        if count:
            logger.warning(
                "%d episode(s) a previous run left being measured are now interrupted (%s)",
                count,
                INTERRUPTED_REASON,
            )

    def _store(self, result: EpisodeResult) -> None:
        self._check_file()
        self._interrupt_left_rows()
        try:
            create = episode_create(result)
        except ValueError as exc:
            # a result storage refuses is still an episode: keep when it happened, and why
            logger.error("%s: result refused by storage: %s", describe(result), exc)
            create = episode_create(_failed_copy(result, str(exc)))
        key = key_of(result)
        row = self._rows.get(key)
        try:
            row_id = self._record(create, row)
        except Exception as exc:
            if _retryable(exc):
                raise
            logger.exception("%s: the database refused the row", describe(result))
            create = episode_create(_failed_copy(result, str(exc)))
            row_id = self._record(create, row)
        if create.status == PROCESSING:
            self._rows[key] = row_id
            logger.debug("episode %d queued as #%d", result.episode_id, row_id)
            return
        self._rows.pop(key, None)
        # counted once, with what became of it (the processing row is the same episode)
        self.written[create.status] = self.written.get(create.status, 0) + 1
        self.last_ids.append(row_id)
        del self.last_ids[:-100]
        logger.info("episode %d stored as #%d (%s)", result.episode_id, row_id, create.status)

    def _record(self, create: Any, row: int | None) -> int:
        from gaitwatch.storage.repository import record_episode, update_episode

        with self.database.session(write=True) as session:
            if row is None:
                return int(record_episode(session=session, episode=create))
            return int(update_episode(session=session, episode_id=row, episode=create))
