"""Daily summaries and nightly reports.

Revision ID: 0002
Revises: 0001
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0002"
down_revision: str | None = "0001"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

# Times and dates are TEXT here (see gaitwatch.storage.types): a migration must not change
# when the model's Python types do.


def upgrade() -> None:
    op.create_table(
        "daily_summaries",
        sa.Column("day", sa.Text(), nullable=False),
        sa.Column("timezone", sa.Text(), nullable=False),
        sa.Column("episodes", sa.Integer(), nullable=False),
        sa.Column("measured", sa.Integer(), nullable=False),
        sa.Column("walking_s", sa.REAL(), nullable=True),
        sa.Column("distance_m", sa.REAL(), nullable=True),
        sa.Column("computed_at", sa.Text(), nullable=False),
        sa.Column("speed_mps", sa.REAL(), nullable=True),
        sa.Column("cadence_spm", sa.REAL(), nullable=True),
        sa.Column("step_length_m", sa.REAL(), nullable=True),
        sa.Column("stride_length_m", sa.REAL(), nullable=True),
        sa.Column("step_width_m", sa.REAL(), nullable=True),
        sa.Column("stride_time_s", sa.REAL(), nullable=True),
        sa.Column("stride_time_cv_pct", sa.REAL(), nullable=True),
        sa.Column("double_support_pct", sa.REAL(), nullable=True),
        sa.Column("step_asymmetry_pct", sa.REAL(), nullable=True),
        sa.Column("quality", sa.REAL(), nullable=True),
        sa.CheckConstraint(
            "length(timezone) <= 64", name=op.f("ck_daily_summaries_timezone_length")
        ),
        sa.PrimaryKeyConstraint("day", name=op.f("pk_daily_summaries")),
        sqlite_strict=True,
    )
    op.create_table(
        "nightly_reports",
        sa.Column("day", sa.Text(), nullable=False),
        sa.Column("timezone", sa.Text(), nullable=False),
        sa.Column("report_json", sa.Text(), nullable=False),
        sa.Column("computed_at", sa.Text(), nullable=False),
        sa.CheckConstraint(
            "length(report_json) <= 65536 AND json_valid(report_json)",
            name=op.f("ck_nightly_reports_report_json_valid"),
        ),
        sa.CheckConstraint(
            "length(timezone) <= 64", name=op.f("ck_nightly_reports_timezone_length")
        ),
        sa.PrimaryKeyConstraint("day", name=op.f("pk_nightly_reports")),
        sqlite_strict=True,
    )


def downgrade() -> None:
    op.drop_table("nightly_reports")
    op.drop_table("daily_summaries")
