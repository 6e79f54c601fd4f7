"""The database file: privacy (0600), pragmas, migrations, and a schema that holds no image."""

from __future__ import annotations

import sqlite3
from datetime import UTC, date, datetime
from pathlib import Path

import numpy as np
import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from episode_factory import make_episode
from sqlalchemy import text

from gaitwatch.storage import repository
from gaitwatch.storage.db import Database, downgrade, head_revision, open_database, upgrade
from gaitwatch.storage.models import Base
from gaitwatch.storage.reports import compute_nightly_report


def _mode(path: Path) -> int:
    return path.stat().st_mode & 0o777


def test_database_and_wal_files_are_private(db: Database, db_path: Path) -> None:
    rng = np.random.default_rng(1)
    with db.session(write=True) as session:
        repository.record_episode(session=session, episode=make_episode(rng, datetime.now(UTC)))
    assert _mode(db_path) == 0o600
    wal = db_path.with_name(db_path.name + "-wal")
    shm = db_path.with_name(db_path.name + "-shm")
    assert wal.exists() and shm.exists()
    assert _mode(wal) == 0o600 and _mode(shm) == 0o600


def test_existing_database_readable_by_others_is_made_private(db_path: Path) -> None:
    db_path.touch(mode=0o644)
    db_path.chmod(0o644)
    open_database(db_path).close()
    assert _mode(db_path) == 0o600


def test_connection_pragmas(db: Database) -> None:
    with db.session() as session:
        assert session.execute(text("PRAGMA journal_mode")).scalar_one() == "wal"
        assert session.execute(text("PRAGMA foreign_keys")).scalar_one() == 1
        assert session.execute(text("PRAGMA busy_timeout")).scalar_one() == 10000


def test_open_migrates_to_head_and_is_idempotent(db: Database, db_path: Path) -> None:
    assert head_revision() == "0004"
    assert db.revision() == "0004"
    again = open_database(db_path)
    assert again.revision() == "0004"
    again.close()


def test_missing_folder_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="folder .* does not exist"):
        open_database(tmp_path / "absent" / "gaitwatch.db")


def test_models_match_the_migrations(db: Database) -> None:
    with db.engine.connect() as conn:
        diff = compare_metadata(MigrationContext.configure(conn), Base.metadata)
    assert diff == []


def test_upgrade_of_a_database_made_by_the_first_revision(db_path: Path) -> None:
    first = Database(db_path)
    upgrade(first, "0001")
    assert first.revision() == "0001"
    with first.engine.begin() as conn:
        tables = {r[0] for r in conn.execute(text("SELECT name FROM sqlite_master"))}
        assert "episodes" in tables and "nightly_reports" not in tables
        conn.execute(
            text(
                "INSERT INTO cameras (id, name, created_at) "
                "VALUES (1, 'hallway', '2026-11-30T08:00:00.000000Z')"
            )
        )
        conn.execute(
            text(
                "INSERT INTO episodes (id, camera_id, start_utc, end_utc, status, created_at, "
                "speed_mps, stride_time_cv_pct, steps, strides, quality) VALUES (1, 1, "
                "'2026-11-30T09:00:00.000000Z', '2026-11-30T09:00:08.000000Z', 'measured', "
                "'2026-11-30T09:00:09.000000Z', 0.95, 2.5, 2, 0, 0.9)"
            )
        )
        conn.execute(
            text(
                "INSERT INTO steps (episode_id, seq, side, length_m) VALUES "
                "(1, 0, 'L', 0.55), (1, 1, 'R', 0.57)"
            )
        )
    first.close()

    migrated = open_database(db_path)
    assert migrated.revision() == head_revision()
    with migrated.session(write=True) as session:
        episode = repository.get_episode(session=session, episode_id=1)
        assert episode is not None
        assert episode.start_utc == datetime(2026, 11, 30, 9, 0, tzinfo=UTC)
        assert [s.length_m for s in episode.step_rows] == [0.55, 0.57]
        assert [s.bout for s in episode.step_rows] == [None, None]  # column added by 0003
        assert episode.gait()["speed_mps"] == 0.95
        report = compute_nightly_report(session=session, day=date(2026, 11, 30), tz=UTC)
        assert report.medians["speed_mps"] == 0.95
    with migrated.session() as session:
        assert repository.count_rows(session=session)["nightly_reports"] == 1
    migrated.close()


def test_schema_has_no_column_that_can_hold_an_image(db: Database, db_path: Path) -> None:
    conn = sqlite3.connect(db_path)
    try:
        tables = conn.execute("SELECT name, sql FROM sqlite_master WHERE type = 'table'").fetchall()
        assert {name for name, _ in tables} >= {
            "cameras",
            "episodes",
            "steps",
            "strides",
            "daily_summaries",
            "nightly_reports",
            "alembic_version",
        }
        for name, sql in tables:
            for column in conn.execute(f"PRAGMA table_info({name})").fetchall():
                declared = column[2].upper()
                assert declared in {"INTEGER", "REAL", "TEXT", "VARCHAR(32)"}, (name, column)
            if name != "alembic_version":  # Alembic's own table
                assert sql.rstrip().endswith("STRICT"), name
        # STRICT tables refuse binary data in every column, not just by declaration.
        conn.execute(
            "INSERT INTO cameras (id, name, created_at) "
            "VALUES (1, 'c', '2026-01-01T00:00:00.000000Z')"
        )
        with pytest.raises(sqlite3.IntegrityError, match="cannot store BLOB"):
            conn.execute(
                "INSERT INTO episodes (camera_id, start_utc, end_utc, status, reason, created_at) "
                "VALUES (1, 'a', 'b', 'failed', ?, 'c')",
                (b"\x89PNG\r\n\x1a\n" + bytes(64),),
            )
        with pytest.raises(sqlite3.IntegrityError, match="cannot store BLOB"):
            conn.execute(
                "INSERT INTO nightly_reports (day, timezone, report_json, computed_at) "
                "VALUES ('2026-01-01', 'UTC', ?, 'x')",
                (b"\xff\xd8\xff" + bytes(64),),
            )
    finally:
        conn.close()


def test_foreign_keys_are_enforced(db: Database) -> None:
    from sqlalchemy.exc import IntegrityError

    with pytest.raises(IntegrityError, match="FOREIGN KEY"):
        with db.session(write=True) as session:
            session.execute(text("INSERT INTO steps (episode_id, seq) VALUES (999, 0)"))


def test_migration_0004_keeps_every_row_and_admits_the_new_statuses(db_path: Path) -> None:
    old = Database(db_path)
    upgrade(old, "0003")
    rng = np.random.default_rng(4)
    with old.session(write=True) as session:
        kept = repository.record_episode(
            session=session, episode=make_episode(rng, datetime(2026, 11, 30, 9, tzinfo=UTC))
        )
    with old.session() as session:
        before = repository.count_rows(session=session)
    assert before["steps"] == 8 and before["strides"] > 0
    with pytest.raises(Exception, match="CHECK constraint failed"):
        with old.session(write=True) as session:
            session.execute(text("UPDATE episodes SET status = 'unmeasurable'"))
    old.close()

    db = open_database(db_path)
    assert db.revision() == "0004"
    with db.session() as session:
        # the table was rebuilt: its steps and strides must not have cascaded away with it
        assert repository.count_rows(session=session) == before
    for status in ("unmeasurable", "processing"):
        with db.session(write=True) as session:
            session.execute(text(f"UPDATE episodes SET status = '{status}', reason = 'x'"))
    with pytest.raises(Exception, match="CHECK constraint failed"):
        with db.session(write=True) as session:
            session.execute(text("UPDATE episodes SET status = 'lost'"))
    with db.session() as session:
        assert session.execute(text("PRAGMA foreign_keys")).scalar_one() == 1
        (sql,) = session.execute(
            text("SELECT sql FROM sqlite_master WHERE name = 'episodes'")
        ).one()
        assert sql.rstrip().endswith("STRICT")
        (index,) = session.execute(
            text("SELECT name FROM sqlite_master WHERE type = 'index' AND tbl_name = 'episodes'")
        ).one()
        assert index == "ix_episodes_start_utc"
        assert repository.get_episode(session=session, episode_id=kept).status == "processing"

    downgrade(db, "0003")  # and back: the new statuses become the nearest old ones
    with db.session() as session:
        assert repository.get_episode(session=session, episode_id=kept).status == "interrupted"
        assert repository.count_rows(session=session) == before
    db.close()
