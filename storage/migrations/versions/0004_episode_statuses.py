"""Two more episode statuses: ``unmeasurable`` (tracked, but no gait could be measured, with
the reason) and ``processing`` (queued for a worker; left so by a crash, then ``interrupted``).

Revision ID: 0004
Revises: 0003
"""

from collections.abc import Sequence

from alembic import op

revision: str = "0004"
down_revision: str | None = "0003"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

CONSTRAINT = "ck_episodes_status_known"
BEFORE = ("measured", "too_short", "skipped", "failed", "interrupted")
AFTER = ("measured", "unmeasurable", "too_short", "skipped", "failed", "interrupted", "processing")
# What a downgrade makes of the new statuses: the nearest status the old schema knows.
DOWNGRADED = {"unmeasurable": "failed", "processing": "interrupted"}


def _check(statuses: tuple[str, ...]) -> str:
    return "status IN (" + ", ".join(f"'{s}'" for s in statuses) + ")"


def _rebuild(statuses: tuple[str, ...]) -> None:
    # SQLite cannot alter a CHECK constraint: batch mode copies the table into a new one.
    # STRICT is a table option the copy would lose, so it is named again. The daemon's
    # `gaitwatch.storage.db.upgrade` runs this with foreign keys off, else dropping the old
    # table would cascade to every step and stride.
    with op.batch_alter_table(
        "episodes", recreate="always", table_kwargs={"sqlite_strict": True}
    ) as batch_op:
        batch_op.drop_constraint(op.f(CONSTRAINT), type_="check")
        batch_op.create_check_constraint(op.f(CONSTRAINT), _check(statuses))


def upgrade() -> None:
    _rebuild(AFTER)


def downgrade() -> None:
    for new, old in DOWNGRADED.items():
        op.execute(f"UPDATE episodes SET status = '{old}' WHERE status = '{new}'")
    _rebuild(BEFORE)
