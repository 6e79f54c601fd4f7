"""Per-step and per-stride rows keep their straight bout; strides their knee and hip ROM.

Revision ID: 0003
Revises: 0002
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0003"
down_revision: str | None = "0002"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

# ALTER TABLE ADD COLUMN keeps the tables STRICT (a batch copy would not).
ADDED = (
    ("steps", "bout", sa.Integer()),
    ("strides", "bout", sa.Integer()),
    ("strides", "knee_rom_deg", sa.REAL()),
    ("strides", "hip_rom_deg", sa.REAL()),
)


def upgrade() -> None:
    for table, column, kind in ADDED:
        op.add_column(table, sa.Column(column, kind, nullable=True))


def downgrade() -> None:
    for table, column, _ in reversed(ADDED):
        op.execute(f"ALTER TABLE {table} DROP COLUMN {column}")
