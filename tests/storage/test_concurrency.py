"""A writer process and readers at once, and a writer killed with SIGKILL: never a half
episode, never a lost committed one, readers never blocked."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import threading
from pathlib import Path

from sqlalchemy import func, select

from gaitwatch.storage import repository
from gaitwatch.storage.db import Database, open_database
from gaitwatch.storage.models import Episode, Step, Stride

WRITER = Path(__file__).resolve().parent / "writer_process.py"


def _writer(db_path: Path, mode: str, count: int) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, str(WRITER), str(db_path), mode, str(count)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )


def _expect(proc: subprocess.Popen[str], prefix: str) -> str:
    assert proc.stdout is not None
    line = proc.stdout.readline()
    assert line.startswith(prefix), f"writer said {line!r}, expected {prefix!r}"
    return line.strip()


def _check_consistent(db_path: Path) -> dict[int, tuple[int, int]]:
    """Every episode has exactly its declared steps and strides; returns them by id."""
    conn = sqlite3.connect(db_path)
    try:
        assert conn.execute("PRAGMA integrity_check").fetchone() == ("ok",)
        assert conn.execute("PRAGMA foreign_key_check").fetchall() == []
    finally:
        conn.close()
    database = open_database(db_path)
    try:
        with database.session() as session:
            declared = dict(session.execute(select(Episode.id, Episode.steps)).all())
            steps = dict(
                session.execute(
                    select(Step.episode_id, func.count()).group_by(Step.episode_id)
                ).all()
            )
            strides = dict(
                session.execute(
                    select(Stride.episode_id, func.count()).group_by(Stride.episode_id)
                ).all()
            )
    finally:
        database.close()
    for episode_id, n_steps in declared.items():
        assert steps.get(episode_id, 0) == n_steps, episode_id
        assert strides.get(episode_id, 0) == n_steps - 2, episode_id
    assert set(steps) <= set(declared) and set(strides) <= set(declared)
    return {i: (steps.get(i, 0), strides.get(i, 0)) for i in declared}


def test_writer_killed_inside_a_transaction_leaves_no_half_episode(db_path: Path) -> None:
    proc = _writer(db_path, "pause", 5)
    try:
        _expect(proc, "ready")
        committed = [int(_expect(proc, "committed").split()[1]) for _ in range(5)]
        _expect(proc, "flushed")  # episode 6 and its rows are written, not committed
        # A reader is not blocked by the open write transaction and sees only committed data.
        reader = open_database(db_path)
        with reader.session() as session:
            assert [e.id for e in repository.list_episodes(session=session)] == committed[::-1]
            assert repository.count_rows(session=session)["steps"] == sum(
                6 + i % 5 for i in range(5)
            )
        reader.close()
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL
    rows = _check_consistent(db_path)
    assert sorted(rows) == committed
    # The database is fully usable afterwards.
    after = open_database(db_path)
    with after.session() as session:
        assert repository.count_rows(session=session)["episodes"] == 5
    after.close()


def test_writer_killed_at_a_random_moment_keeps_every_committed_episode(db_path: Path) -> None:
    open_database(db_path).close()
    proc = _writer(db_path, "loop", 0)
    try:
        _expect(proc, "ready")
        committed = [int(_expect(proc, "committed").split()[1]) for _ in range(25)]
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    rows = _check_consistent(db_path)
    assert set(committed) <= set(rows)


def test_readers_in_threads_while_a_writer_process_writes(db: Database, db_path: Path) -> None:
    n = 20
    proc = _writer(db_path, "pause", n)
    stop = threading.Event()
    errors: list[BaseException] = []
    counts: list[list[int]] = [[], []]

    def read(out: list[int]) -> None:
        try:
            while True:
                with db.session() as session:
                    page = repository.list_episodes(session=session, limit=5)
                    for item in page:
                        episode = repository.get_episode(session=session, episode_id=item.id)
                        assert episode is not None
                        assert len(episode.step_rows) == episode.steps
                        assert len(episode.stride_rows) == episode.strides
                    out.append(repository.count_rows(session=session)["episodes"])
                if stop.wait(0.005):  # the pause leaves the writer some CPU on a small box
                    return
        except BaseException as exc:  # reported by the main thread
            errors.append(exc)

    threads = [threading.Thread(target=read, args=(c,)) for c in counts]
    try:
        _expect(proc, "ready")  # readers start once the writer is up, then run throughout
        for t in threads:
            t.start()
        for _ in range(n):
            _expect(proc, "committed")
        _expect(proc, "flushed")
        assert proc.stdin is not None
        proc.stdin.write("go\n")  # let the held episode commit
        proc.stdin.flush()
        held = int(_expect(proc, "committed").split()[1])
        assert proc.wait(timeout=10) == 0
    finally:
        stop.set()
        for t in threads:
            if t.is_alive():
                t.join(timeout=30)
        if proc.poll() is None:
            proc.kill()
    assert errors == []
    for seen in counts:
        assert seen, "a reader thread never completed a read"
        assert seen == sorted(seen)  # each snapshot is at least as new as the one before
        assert seen[-1] <= n + 1
    rows = _check_consistent(db_path)
    assert len(rows) == n + 1 and rows[held] == (12, 10)
