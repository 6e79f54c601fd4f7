"""Storage faults under the result writer, on a real SQLite file: a full filesystem, an
immutable database file, the file deleted. For each, the results offered equal the rows
stored (or held in the journal and stored at the next start): nothing lost."""

from __future__ import annotations

import contextlib
import os
import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from sqlalchemy import func, select

from gaitwatch.daemon import journal
from gaitwatch.daemon.workers import EpisodeResult
from gaitwatch.daemon.writer import ResultWriter
from gaitwatch.storage.db import Database, DatabaseFileError, check_writable, open_database
from gaitwatch.storage.models import Episode

T0 = 1_780_000_000.0


def _result(i: int) -> EpisodeResult:
    return EpisodeResult(
        episode_id=i,
        camera="hallway",
        start=T0 + 60 * i,
        end=T0 + 60 * i + 8,
        status="measured",
        quality=0.8,
        gait={"speed_mps": 1.1 + 0.01 * i, "cadence_spm": 104.0, "steps": 12},
    )


def _rows(db: Database) -> list[float]:
    with db.session() as s:
        return sorted(s.execute(select(Episode.speed_mps)).scalars())


def _wait(pred: Callable[[], bool], timeout: float = 20.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.02)
    return False


def _writer(db: Database, **kw: object) -> ResultWriter:
    w = ResultWriter(
        db, journal_file=journal.journal_path(db.path), retry_first_s=0.05, retry_max_s=0.2, **kw
    )  # type: ignore[arg-type]
    w.start()
    return w


@contextlib.contextmanager
def _small_fs(where: Path, size: str) -> Iterator[Path]:
    where.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)], capture_output=True
    )
    if done.returncode != 0:
        pytest.skip("mounting a small tmpfs needs root (CAP_SYS_ADMIN)")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], check=False)


def _chattr(flag: str, *paths: Path) -> None:
    done = subprocess.run(["chattr", flag, *map(str, paths)], capture_output=True)
    if done.returncode != 0:
        pytest.skip(f"chattr {flag} needs root (CAP_LINUX_IMMUTABLE): {done.stderr!r}")


def test_full_disk_holds_results_and_stores_them_when_space_returns(tmp_path: Path) -> None:
    with _small_fs(tmp_path / "fs", "2m") as fs:
        db = open_database(fs / "g.db")
        w = _writer(db)
        w.put(_result(0))
        assert _wait(lambda: w.pending() == 0)
        filler = fs / "filler"
        with contextlib.suppress(OSError), filler.open("wb") as f:
            while True:
                f.write(b"\0" * 65536)
                f.flush()
        for i in range(1, 6):
            w.put(_result(i))
        assert _wait(lambda: w.failing is not None and w.held() == 5)
        assert "full" in w.failing
        assert w.status()["writing"] is False
        filler.unlink()
        assert _wait(lambda: w.pending() == 0 and w.failing is None)
        w.stop()
        assert _rows(db) == pytest.approx([1.1 + 0.01 * i for i in range(6)])
        assert not journal.journal_path(db.path).exists()
        db.close()


def test_immutable_database_results_kept_in_the_journal_and_stored_at_next_start(
    tmp_path: Path,
) -> None:
    db = open_database(tmp_path / "g.db")
    w = _writer(db)
    w.put(_result(0))
    assert _wait(lambda: w.pending() == 0)
    files = [p for p in tmp_path.iterdir() if p.name.startswith("g.db")]
    _chattr("+i", *files)
    try:
        for i in range(1, 4):
            w.put(_result(i))
        assert _wait(lambda: w.held() == 3 and w.failing is not None)
        w.stop()
        assert w.lost == 0 and w.held() == 3
        kept = journal.load(journal.journal_path(db.path))
        assert [r.episode_id for r in kept] == [1, 2, 3]
        with pytest.raises(DatabaseFileError, match="not writable"):
            check_writable(db.path)
    finally:
        _chattr("-i", *files)
    db.close()
    # the next start: the journal's results are stored first
    db = open_database(tmp_path / "g.db")
    w = _writer(db, held=journal.load(journal.journal_path(db.path)))
    assert _wait(lambda: w.pending() == 0)
    w.stop()
    assert len(_rows(db)) == 4
    assert not journal.journal_path(db.path).exists()
    db.close()


def test_deleted_database_is_noticed_and_opened_anew(tmp_path: Path) -> None:
    db = open_database(tmp_path / "g.db")
    w = _writer(db)
    w.put(_result(0))
    assert _wait(lambda: w.pending() == 0)
    for p in tmp_path.glob("g.db*"):
        p.unlink()
    # noticed while idle, not only at the next write
    assert _wait(lambda: bool(w.notices))
    assert "was deleted" in w.notices[0]
    w.put(_result(1))
    assert _wait(lambda: w.pending() == 0)
    w.stop()
    assert (tmp_path / "g.db").exists()
    assert _rows(db) == pytest.approx([1.11])
    with db.session() as s:
        assert s.execute(select(func.count()).select_from(Episode)).scalar_one() == 1
    db.close()


def test_a_row_the_database_refuses_is_stored_as_failed_not_retried_forever(
    tmp_path: Path,
) -> None:
    db = open_database(tmp_path / "g.db")
    w = _writer(db)
    bad = _result(0)
    bad.steps = [{"seq": 0, "no_such_column": 1.0}]
    w.put(bad)
    w.put(_result(1))
    assert _wait(lambda: w.pending() == 0)
    w.stop()
    with db.session() as s:
        statuses = sorted(s.execute(select(Episode.status)).scalars())
    assert statuses == ["failed", "measured"]
    db.close()


def test_read_only_state_folder_is_refused(tmp_path: Path) -> None:
    state = tmp_path / "state"
    state.mkdir()
    _chattr("+i", state)
    try:
        with pytest.raises(DatabaseFileError, match="cannot write in the database folder"):
            check_writable(state / "g.db")
    finally:
        _chattr("-i", state)


def test_a_folder_as_database_path_is_refused_untouched(tmp_path: Path) -> None:
    folder = tmp_path / "db"
    folder.mkdir(mode=0o755)
    with pytest.raises(DatabaseFileError, match="is a folder"):
        open_database(folder)
    assert folder.stat().st_mode & 0o777 == 0o755
    assert os.listdir(folder) == []


def _episodes(db: Database) -> list[tuple[int, str, str | None, float | None]]:
    with db.session() as s:
        rows = s.execute(
            select(Episode.id, Episode.status, Episode.reason, Episode.duration_s).order_by(
                Episode.id
            )
        )
        return [tuple(r) for r in rows]  # type: ignore[misc]


def test_unmeasurable_is_stored_with_its_reason_and_what_was_measured(tmp_path: Path) -> None:
    db = open_database(tmp_path / "g.db")
    w = _writer(db)
    w.put(
        EpisodeResult(
            episode_id=1,
            camera="hallway",
            start=T0,
            end=T0 + 6.5,
            status="unmeasurable",
            reason="no alternating steps: the heel strikes found were all of one foot",
            gait={"duration_s": 6.5, "quality": 0.31, "steps": 0, "speed_mps": 0.9},
        )
    )
    assert _wait(lambda: w.pending() == 0)
    w.stop()
    with db.session() as s:
        row = s.execute(select(Episode)).scalar_one()
        assert (row.status, row.reason) == (
            "unmeasurable",
            "no alternating steps: the heel strikes found were all of one foot",
        )
        assert (row.duration_s, row.quality, row.steps, row.speed_mps) == (6.5, 0.31, 0, 0.9)
        assert row.cadence_spm is None
    assert w.status()["written_by_status"] == {"unmeasurable": 1}
    db.close()


def test_a_queued_episode_has_its_row_at_once_and_the_result_updates_it(tmp_path: Path) -> None:
    db = open_database(tmp_path / "g.db")
    w = _writer(db)
    r = _result(1)
    r.gait["duration_s"] = 8.0
    r.steps = [{"seq": 0, "side": "L", "heel_strike_s": 0.4}, {"seq": 1, "side": "R"}]
    w.queued(r)
    assert _wait(lambda: w.pending() == 0)
    assert _episodes(db) == [(1, "processing", "queued for measurement", 8.0)]
    w.put(r)
    assert _wait(lambda: w.pending() == 0)
    w.stop()
    assert _episodes(db) == [(1, "measured", None, 8.0)]  # the same row, not a second one
    assert _rows(db) == pytest.approx([1.11])
    with db.session() as s:
        (row,) = s.execute(select(Episode)).scalars()
        assert [step.side for step in row.step_rows] == ["L", "R"]
    assert w.status()["written_by_status"] == {"measured": 1}  # one episode, counted once
    db.close()


def test_rows_a_killed_run_left_processing_are_interrupted_at_the_next_start(
    tmp_path: Path,
) -> None:
    db = open_database(tmp_path / "g.db")
    w = _writer(db)
    w.queued(_result(1))
    w.queued(_result(2))
    w.put(_result(2))
    assert _wait(lambda: w.pending() == 0)
    w.stop()  # episode 1's result never comes: the daemon was killed while measuring it
    assert [r[1] for r in _episodes(db)] == ["processing", "measured"]
    # its journal held a marker too, whose row never reached the database
    marker = journal.journal_path(db.path)
    from gaitwatch.daemon.writer import queued_result

    journal.save(marker, [queued_result(_result(3))])
    w = _writer(db, held=journal.load(marker))
    w.queued(_result(4))  # this run's own walk stays processing until measured
    assert _wait(lambda: w.pending() == 0)
    w.stop()
    reason = "the daemon stopped before it was measured"
    assert [r[1:3] for r in _episodes(db)] == [
        ("interrupted", reason),
        ("measured", None),
        ("interrupted", reason),
        ("processing", "queued for measurement"),
    ]
    assert not marker.exists()
    db.close()


def test_a_held_marker_is_replaced_by_its_result_while_writes_fail(tmp_path: Path) -> None:
    db = open_database(tmp_path / "g.db")
    w = _writer(db)
    w.put(_result(0))
    assert _wait(lambda: w.pending() == 0)
    files = [p for p in tmp_path.iterdir() if p.name.startswith("g.db")]
    _chattr("+i", *files)
    try:
        w.queued(_result(1))
        assert _wait(lambda: w.held() == 1 and w.failing is not None)
        w.put(_result(1))
        assert _wait(lambda: w.pending() == 1)  # one held result, not the marker and it
        kept = journal.load(journal.journal_path(db.path))
        assert [(r.episode_id, r.status) for r in kept] == [(1, "measured")]
    finally:
        _chattr("-i", *files)
    assert _wait(lambda: w.pending() == 0 and w.failing is None)
    w.stop()
    assert [r[1] for r in _episodes(db)] == ["measured", "measured"]
    db.close()
