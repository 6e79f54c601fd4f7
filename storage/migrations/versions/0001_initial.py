"""Initial schema: cameras, episodes, steps and strides.

Revision ID: 0001
Revises:
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0001"
down_revision: str | None = None
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

# Times and dates are TEXT here (see gaitwatch.storage.types): a migration must not change
# when the model's Python types do.


def upgrade() -> None:
    op.create_table(
        "cameras",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("name", sa.Text(), nullable=False),
        sa.Column("created_at", sa.Text(), nullable=False),
        sa.CheckConstraint("length(name) BETWEEN 1 AND 64", name=op.f("ck_cameras_name_length")),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_cameras")),
        sa.UniqueConstraint("name", name=op.f("uq_cameras_name")),
        sqlite_strict=True,
    )
    op.create_table(
        "episodes",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("camera_id", sa.Integer(), nullable=False),
        sa.Column("start_utc", sa.Text(), nullable=False),
        sa.Column("end_utc", sa.Text(), nullable=False),
        sa.Column("status", sa.Text(), nullable=False),
        sa.Column("reason", sa.Text(), nullable=True),
        sa.Column("created_at", sa.Text(), nullable=False),
        sa.Column("speed_mps", sa.REAL(), nullable=True),
        sa.Column("cadence_spm", sa.REAL(), nullable=True),
        sa.Column("step_length_m", sa.REAL(), nullable=True),
        sa.Column("step_length_l_m", sa.REAL(), nullable=True),
        sa.Column("step_length_r_m", sa.REAL(), nullable=True),
        sa.Column("stride_length_m", sa.REAL(), nullable=True),
        sa.Column("step_width_m", sa.REAL(), nullable=True),
        sa.Column("stride_time_s", sa.REAL(), nullable=True),
        sa.Column("stride_time_cv_pct", sa.REAL(), nullable=True),
        sa.Column("stance_pct", sa.REAL(), nullable=True),
        sa.Column("swing_pct", sa.REAL(), nullable=True),
        sa.Column("double_support_pct", sa.REAL(), nullable=True),
        sa.Column("knee_rom_l_deg", sa.REAL(), nullable=True),
        sa.Column("knee_rom_r_deg", sa.REAL(), nullable=True),
        sa.Column("hip_rom_l_deg", sa.REAL(), nullable=True),
        sa.Column("hip_rom_r_deg", sa.REAL(), nullable=True),
        sa.Column("step_asymmetry_pct", sa.REAL(), nullable=True),
        sa.Column("steps", sa.Integer(), nullable=True),
        sa.Column("strides", sa.Integer(), nullable=True),
        sa.Column("duration_s", sa.REAL(), nullable=True),
        sa.Column("distance_m", sa.REAL(), nullable=True),
        sa.Column("quality", sa.REAL(), nullable=True),
        sa.CheckConstraint(
            "status IN ('measured', 'too_short', 'skipped', 'failed', 'interrupted')",
            name=op.f("ck_episodes_status_known"),
        ),
        sa.CheckConstraint("end_utc >= start_utc", name=op.f("ck_episodes_end_after_start")),
        sa.CheckConstraint(
            "quality IS NULL OR (quality >= 0 AND quality <= 1)",
            name=op.f("ck_episodes_quality_range"),
        ),
        sa.CheckConstraint(
            "reason IS NULL OR length(reason) <= 500", name=op.f("ck_episodes_reason_length")
        ),
        sa.CheckConstraint("steps IS NULL OR steps >= 0", name=op.f("ck_episodes_steps_count")),
        sa.CheckConstraint(
            "strides IS NULL OR strides >= 0", name=op.f("ck_episodes_strides_count")
        ),
        sa.ForeignKeyConstraint(
            ["camera_id"],
            ["cameras.id"],
            name=op.f("fk_episodes_camera_id_cameras"),
            ondelete="RESTRICT",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_episodes")),
        sqlite_strict=True,
    )
    with op.batch_alter_table("episodes", schema=None) as batch_op:
        batch_op.create_index("ix_episodes_start_utc", ["start_utc"], unique=False)

    op.create_table(
        "steps",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("episode_id", sa.Integer(), nullable=False),
        sa.Column("seq", sa.Integer(), nullable=False),
        sa.Column("side", sa.Text(), nullable=True),
        sa.Column("heel_strike_s", sa.REAL(), nullable=True),
        sa.Column("toe_off_s", sa.REAL(), nullable=True),
        sa.Column("time_s", sa.REAL(), nullable=True),
        sa.Column("length_m", sa.REAL(), nullable=True),
        sa.Column("width_m", sa.REAL(), nullable=True),
        sa.CheckConstraint("side IS NULL OR side IN ('L', 'R')", name=op.f("ck_steps_side_known")),
        sa.ForeignKeyConstraint(
            ["episode_id"],
            ["episodes.id"],
            name=op.f("fk_steps_episode_id_episodes"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_steps")),
        sqlite_strict=True,
    )
    with op.batch_alter_table("steps", schema=None) as batch_op:
        batch_op.create_index("ix_steps_episode_id", ["episode_id"], unique=False)

    op.create_table(
        "strides",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("episode_id", sa.Integer(), nullable=False),
        sa.Column("seq", sa.Integer(), nullable=False),
        sa.Column("side", sa.Text(), nullable=True),
        sa.Column("start_s", sa.REAL(), nullable=True),
        sa.Column("end_s", sa.REAL(), nullable=True),
        sa.Column("time_s", sa.REAL(), nullable=True),
        sa.Column("length_m", sa.REAL(), nullable=True),
        sa.Column("speed_mps", sa.REAL(), nullable=True),
        sa.Column("stance_pct", sa.REAL(), nullable=True),
        sa.Column("swing_pct", sa.REAL(), nullable=True),
        sa.Column("double_support_pct", sa.REAL(), nullable=True),
        sa.CheckConstraint(
            "side IS NULL OR side IN ('L', 'R')", name=op.f("ck_strides_side_known")
        ),
        sa.ForeignKeyConstraint(
            ["episode_id"],
            ["episodes.id"],
            name=op.f("fk_strides_episode_id_episodes"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_strides")),
        sqlite_strict=True,
    )
    with op.batch_alter_table("strides", schema=None) as batch_op:
        batch_op.create_index("ix_strides_episode_id", ["episode_id"], unique=False)


def downgrade() -> None:
    op.drop_table("strides")
    op.drop_table("steps")
    op.drop_table("episodes")
    op.drop_table("cameras")
