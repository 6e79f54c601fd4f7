"""The SQLite database: one engine per process, WAL, foreign keys, a busy timeout, and the
schema migrated to the newest Alembic revision when it is opened.

Use::

    from gaitwatch.storage.db import open_database

    db = open_database("/var/lib/gaitwatch/gaitwatch.db")   # creates (mode 0600) and migrates
    with db.session(write=True) as session:                 # commits on exit, rolls back on error
        ...
    db.close()

`Database(path)` only connects; `open_database(path)` connects and runs the migrations of
this package (``gaitwatch/storage/migrations``), so no ``alembic.ini`` is needed at run time.

Transactions: pysqlite's own transaction handling is switched off and every session
transaction starts with an explicit ``BEGIN``, so reads see one consistent snapshot and
writes are atomic. ``session(write=True)`` starts with ``BEGIN IMMEDIATE``: it takes the
write lock up front (waiting up to the busy timeout for another writer) instead of failing
with ``SQLITE_BUSY`` when a read-then-write transaction meets a concurrent commit. Readers
never block the writer, and the writer never blocks readers (WAL).
"""

from __future__ import annotations

import logging
import os
import sqlite3
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.orm import Session

if TYPE_CHECKING:
    from alembic.config import Config

logger = logging.getLogger(__name__)
# Alembic announces each of its plugins at INFO whenever it loads: noise in the daemon's log.
logging.getLogger("alembic.runtime.plugins").setLevel(logging.WARNING)

MIGRATIONS_DIR = Path(__file__).resolve().parent / "migrations"
DEFAULT_BUSY_TIMEOUT_S = 10.0
# Connections kept open: the API's request threads (`gaitwatch.api.server.API_THREADS`) plus
# the writer, the scheduler and a margin, so a request never waits on the pool (at 15, 80
# concurrent clients got pool time-outs, issue 19).
DEFAULT_POOL_SIZE = 24
_BEGIN_OPTION = "gaitwatch_begin"


class DatabaseFileError(OSError):
    """The database file was deleted or replaced while it was open, or cannot be written."""


class DatabaseGoneError(DatabaseFileError):
    """The file at the database's path is not the one opened: deleted, or replaced."""


def file_identity(path: Path) -> tuple[int, int] | None:
    """``(st_dev, st_ino)`` of ``path``, or None when it does not exist."""
    try:
        st = path.stat()
    except FileNotFoundError:
        return None
    return st.st_dev, st.st_ino


def check_writable(path: Path) -> None:
    """Refuse a database that could be opened but never written (read-only folder or file).

    SQLite opens such a file read-only without complaint, and every write then fails;
    the folder must be writable too, since SQLite creates ``-wal`` and ``-shm`` beside it.

    Raises
    ------
    DatabaseFileError
        Naming the path that is not writable and how to fix it.
    """
    if path.is_dir():
        raise DatabaseFileError(
            f"the database path {path} is a folder; set [storage] database to a file path "
            "such as /var/lib/gaitwatch/gaitwatch.db"
        )
    folder = path.parent
    if not os.access(folder, os.W_OK | os.X_OK):
        raise DatabaseFileError(
            f"cannot write in the database folder {folder} (read-only, or not owned by this "
            "user); make it writable or set [storage] database to a writable folder"
        )
    for file in (path, Path(f"{path}-wal"), Path(f"{path}-shm")):
        if file.exists() and not os.access(file, os.W_OK):
            raise DatabaseFileError(
                f"the database file {file} is not writable (read-only or immutable); "
                "make it writable by this user"
            )


def _create_private_file(path: Path) -> None:
    """Create an empty database file readable by its owner only (0600), if it is absent.

    SQLite creates its ``-wal`` and ``-shm`` files with the permissions of the database
    file, so they are private too.
    """
    if path.is_dir():
        raise DatabaseFileError(
            f"the database path {path} is a folder; set [storage] database to a file path"
        )
    if path.exists():
        mode = path.stat().st_mode & 0o777
        if mode & 0o077:
            logger.warning(
                "database %s is readable by others (mode %o); setting it to 0600", path, mode
            )
            path.chmod(0o600)
        return
    if not path.parent.is_dir():
        raise FileNotFoundError(
            f"cannot create the database {path}: the folder {path.parent} does not exist; "
            "create it or set [storage] database to a path in an existing folder"
        )
    try:
        fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600)
    except FileExistsError:
        return  # another process created it meanwhile
    os.close(fd)
    path.chmod(0o600)  # in case the umask removed owner bits


class Database:
    """One SQLite database file, with an engine configured for WAL and a busy timeout.

    Parameters
    ----------
    path
        The database file; created mode 0600 when absent (its folder must exist).
    busy_timeout_s
        How long a statement waits for a lock held by another connection before failing.
    pool_size
        Connections kept open; no more are opened (a caller waits for a free one).

    The file's identity (device and inode) is noted when it is opened: `check_file` tells
    when the file at ``path`` was deleted or replaced since, and `reopen` starts over on
    whatever file is there now.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        busy_timeout_s: float = DEFAULT_BUSY_TIMEOUT_S,
        pool_size: int = DEFAULT_POOL_SIZE,
    ):
        self.path = Path(path)
        self.busy_timeout_s = busy_timeout_s
        self.pool_size = pool_size
        self._connect()

    def _connect(self) -> None:
        _create_private_file(self.path)
        self.identity = file_identity(self.path)
        self.engine: Engine = create_engine(
            f"sqlite:///{self.path}",
            connect_args={"timeout": self.busy_timeout_s, "check_same_thread": False},
            pool_size=self.pool_size,
            max_overflow=0,
            pool_timeout=self.busy_timeout_s,
        )
        event.listen(self.engine, "connect", self._on_connect)
        event.listen(self.engine, "begin", _on_begin)
        self._write_engine = self.engine.execution_options(**{_BEGIN_OPTION: "IMMEDIATE"})

    def check_file(self) -> None:
        """Raise `DatabaseFileError` when the file at ``path`` is gone, is another file, or
        cannot be written any more.

        SQLite would go on writing into the deleted file (still open), so every later row
        would vanish at the next start without a word.
        """
        now = file_identity(self.path)
        if now is None:
            raise DatabaseGoneError(f"the database file {self.path} was deleted while open")
        if now != self.identity:
            raise DatabaseGoneError(
                f"the database file {self.path} was replaced by another file while open"
            )
        # An immutable -shm is mapped in memory: writing it kills the process with SIGBUS,
        # so a file that became read-only is refused before SQLite touches it.
        check_writable(self.path)

    def reopen(self) -> None:
        """Close every connection and open (creating and migrating it if absent) ``path`` again."""
        self.engine.dispose()
        self._connect()
        upgrade(self)

    def _on_connect(self, dbapi_connection: sqlite3.Connection, _record: Any) -> None:
        # Let SQLAlchemy's "begin" event emit BEGIN, rather than pysqlite guessing.
        dbapi_connection.isolation_level = None
        cursor = dbapi_connection.cursor()
        try:
            cursor.execute("PRAGMA journal_mode=WAL")
            cursor.execute("PRAGMA foreign_keys=ON")
            cursor.execute(f"PRAGMA busy_timeout={int(self.busy_timeout_s * 1000)}")
            # NORMAL is safe in WAL: a crash loses no committed transaction that the
            # OS flushed, and never leaves a half one; power loss may drop the last few.
            cursor.execute("PRAGMA synchronous=NORMAL")
        finally:
            cursor.close()

    @contextmanager
    def session(self, *, write: bool = False) -> Iterator[Session]:
        """A session in one transaction: committed on normal exit, rolled back on error.

        Pass ``write=True`` for a session that writes (it takes the write lock at BEGIN).
        """
        bind = self._write_engine if write else self.engine
        with Session(bind, expire_on_commit=False) as session:
            try:
                yield session
                session.commit()
            except BaseException:
                session.rollback()
                raise

    def revision(self) -> str | None:
        """The schema revision the database is at (Alembic's), or None for an empty file."""
        # Plain SQL rather than Alembic's MigrationContext: no log lines for a plain read.
        with self.engine.connect() as conn:
            has_table = conn.exec_driver_sql(
                "SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = 'alembic_version'"
            ).first()
            if has_table is None:
                return None
            row = conn.exec_driver_sql("SELECT version_num FROM alembic_version").first()
            return None if row is None else str(row[0])

    def close(self) -> None:
        """Close every pooled connection (a checkpoint folds the WAL back into the file)."""
        if self.path.exists():
            try:
                check_writable(self.path)
            except DatabaseFileError as exc:
                # the closing checkpoint would write the mapped -shm: SIGBUS when immutable
                logger.error("%s: leaving the database without a checkpoint", exc)
                return
        self.engine.dispose()

    def __enter__(self) -> Database:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"Database({str(self.path)!r})"


def _on_begin(conn: Any) -> None:
    mode = conn.get_execution_options().get(_BEGIN_OPTION, "DEFERRED")
    conn.exec_driver_sql(f"BEGIN {mode}")


def alembic_config() -> Config:
    """An Alembic configuration pointing at this package's migrations (no ini file)."""
    # Imported here, after the plugin logger is quieted: importing alembic logs at INFO.
    from alembic.config import Config

    config = Config()
    config.set_main_option("script_location", str(MIGRATIONS_DIR))
    return config


def head_revision() -> str:
    """The newest schema revision this version of gaitwatch knows."""
    from alembic.script import ScriptDirectory

    head = ScriptDirectory.from_config(alembic_config()).get_current_head()
    if head is None:
        raise RuntimeError(f"no migration found in {MIGRATIONS_DIR}; the install is broken")
    return head


def upgrade(database: Database, revision: str = "head") -> None:
    """Migrate the database to ``revision`` (default: the newest), in one transaction."""
    before = database.revision()
    if revision == "head" and before == head_revision():
        return  # nothing to do: do not wait for the write lock a running writer may hold
    _migrate(database, "upgrade", revision)


def downgrade(database: Database, revision: str) -> None:
    """Take the database back to the older ``revision``, in one transaction (for tests and
    for an operator going back to an older gaitwatch)."""
    _migrate(database, "downgrade", revision)


def _migrate(database: Database, direction: str, revision: str) -> None:
    from alembic import command

    config = alembic_config()
    before = database.revision()
    with database._write_engine.connect() as conn:
        # A migration that rebuilds a table (SQLite's way to change a constraint) drops the
        # old one, and with foreign keys on that cascades to the rows referring to it. The
        # pragma is a no-op inside a transaction, so it is set on the raw connection first.
        raw = conn.connection.dbapi_connection
        assert raw is not None
        raw.execute("PRAGMA foreign_keys=OFF")
        try:
            with conn.begin():
                config.attributes["connection"] = conn
                getattr(command, direction)(config, revision)
                broken = conn.exec_driver_sql("PRAGMA foreign_key_check").fetchall()
                if broken:
                    raise RuntimeError(
                        f"migrating {database.path} to {revision} left {len(broken)} row(s) "
                        f"whose reference is gone (first: {tuple(broken[0])}); nothing was "
                        "changed: report this with the database's revision"
                    )
        finally:
            raw.execute("PRAGMA foreign_keys=ON")
    after = database.revision()
    if before != after:
        logger.info("database %s migrated from %s to %s", database.path, before, after)


def open_database(
    path: str | os.PathLike[str],
    *,
    busy_timeout_s: float = DEFAULT_BUSY_TIMEOUT_S,
    pool_size: int = DEFAULT_POOL_SIZE,
) -> Database:
    """Open (creating it mode 0600 if needed) and migrate the database at ``path``."""
    database = Database(path, busy_timeout_s=busy_timeout_s, pool_size=pool_size)
    try:
        upgrade(database)
    except Exception:
        database.close()
        raise
    return database
