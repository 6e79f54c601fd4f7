"""The database tables (SQLAlchemy 2 ORM): cameras, episodes, steps, strides, daily summaries
and nightly reports; Alembic keeps the schema version in its own ``alembic_version`` table.

Every table is a SQLite STRICT table whose columns are INTEGER, REAL or TEXT only, so no
column can hold an image: SQLite itself refuses a BLOB value in any of them. Text columns
carry length checks. Times are aware UTC datetimes (see `gaitwatch.storage.types`); local
days (of daily summaries and reports) are dates in the person's time zone.

Episode columns are named by the gait keys of INTERFACES.md section 5 (`GAIT_KEYS`), so a
``gait`` object maps one-to-one onto a row.
"""

from __future__ import annotations

from datetime import date, datetime

from sqlalchemy import REAL, CheckConstraint, ForeignKey, Index, Integer, MetaData, Text
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship

from gaitwatch.storage.types import IsoDate, UTCDateTime
from gaitwatch.tracker.gait.parameters import PARAMETER_KEYS

#: Episode parameters of INTERFACES.md section 5, in the order of the spec (``quality``
#: last): defined once, beside the code that computes them.
GAIT_KEYS: tuple[str, ...] = PARAMETER_KEYS
#: The gait keys that are counts (INTEGER columns); every other key is REAL.
INTEGER_GAIT_KEYS: frozenset[str] = frozenset({"steps", "strides"})

#: The parameters whose daily medians make the daily summary, the trends and the report.
MAIN_PARAMETERS: tuple[str, ...] = (
    "speed_mps",
    "cadence_spm",
    "step_length_m",
    "stride_length_m",
    "step_width_m",
    "stride_time_s",
    "stride_time_cv_pct",
    "double_support_pct",
    "step_asymmetry_pct",
    "quality",
)

#: What became of a walking episode: ``measured``; ``unmeasurable`` (tracked, but its gait
#: could not be measured: the reason says why); ``too_short``, ``skipped``, ``failed``,
#: ``interrupted`` (never measured); ``processing`` (queued for a worker, not done yet).
EPISODE_STATUSES: tuple[str, ...] = (
    "measured",
    "unmeasurable",
    "too_short",
    "skipped",
    "failed",
    "interrupted",
    "processing",
)

STRICT = {"sqlite_strict": True}
NAME_MAX = 64
REASON_MAX = 500
REPORT_MAX = 65536

# Deterministic constraint names, so that Alembic migrations can refer to them.
NAMING_CONVENTION = {
    "ix": "ix_%(column_0_label)s",
    "uq": "uq_%(table_name)s_%(column_0_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}


class Base(DeclarativeBase):
    """Declarative base with the naming convention."""

    metadata = MetaData(naming_convention=NAMING_CONVENTION)


def _real() -> Mapped[float | None]:
    return mapped_column(REAL, nullable=True)


class Camera(Base):
    """A camera by its configured name; episodes refer to it."""

    __tablename__ = "cameras"
    __table_args__ = (
        CheckConstraint(f"length(name) BETWEEN 1 AND {NAME_MAX}", name="name_length"),
        STRICT,
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(Text, unique=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime)

    episodes: Mapped[list[Episode]] = relationship(back_populates="camera")


class Episode(Base):
    """One walking episode seen by a camera, and what became of it."""

    __tablename__ = "episodes"
    __table_args__ = (
        CheckConstraint(
            "status IN (" + ", ".join(f"'{s}'" for s in EPISODE_STATUSES) + ")",
            name="status_known",
        ),
        CheckConstraint("end_utc >= start_utc", name="end_after_start"),
        CheckConstraint(f"reason IS NULL OR length(reason) <= {REASON_MAX}", name="reason_length"),
        CheckConstraint("quality IS NULL OR (quality >= 0 AND quality <= 1)", name="quality_range"),
        CheckConstraint("steps IS NULL OR steps >= 0", name="steps_count"),
        CheckConstraint("strides IS NULL OR strides >= 0", name="strides_count"),
        Index("ix_episodes_start_utc", "start_utc"),
        STRICT,
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    camera_id: Mapped[int] = mapped_column(ForeignKey("cameras.id", ondelete="RESTRICT"))
    start_utc: Mapped[datetime] = mapped_column(UTCDateTime)
    end_utc: Mapped[datetime] = mapped_column(UTCDateTime)
    status: Mapped[str] = mapped_column(Text)
    reason: Mapped[str | None] = mapped_column(Text, nullable=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime)

    speed_mps: Mapped[float | None] = _real()
    cadence_spm: Mapped[float | None] = _real()
    step_length_m: Mapped[float | None] = _real()
    step_length_l_m: Mapped[float | None] = _real()
    step_length_r_m: Mapped[float | None] = _real()
    stride_length_m: Mapped[float | None] = _real()
    step_width_m: Mapped[float | None] = _real()
    stride_time_s: Mapped[float | None] = _real()
    stride_time_cv_pct: Mapped[float | None] = _real()
    stance_pct: Mapped[float | None] = _real()
    swing_pct: Mapped[float | None] = _real()
    double_support_pct: Mapped[float | None] = _real()
    knee_rom_l_deg: Mapped[float | None] = _real()
    knee_rom_r_deg: Mapped[float | None] = _real()
    hip_rom_l_deg: Mapped[float | None] = _real()
    hip_rom_r_deg: Mapped[float | None] = _real()
    step_asymmetry_pct: Mapped[float | None] = _real()
    steps: Mapped[int | None] = mapped_column(Integer, nullable=True)
    strides: Mapped[int | None] = mapped_column(Integer, nullable=True)
    duration_s: Mapped[float | None] = _real()
    distance_m: Mapped[float | None] = _real()
    quality: Mapped[float | None] = _real()

    camera: Mapped[Camera] = relationship(back_populates="episodes")
    step_rows: Mapped[list[Step]] = relationship(
        back_populates="episode",
        cascade="all, delete-orphan",
        passive_deletes=True,
        order_by="Step.seq",
    )
    stride_rows: Mapped[list[Stride]] = relationship(
        back_populates="episode",
        cascade="all, delete-orphan",
        passive_deletes=True,
        order_by="Stride.seq",
    )

    def gait(self) -> dict[str, float | int | None]:
        """The section-5 ``gait`` object of this episode."""
        return {key: getattr(self, key) for key in GAIT_KEYS}


class Step(Base):
    """One step (heel strike to the next heel strike of the other foot) of an episode."""

    __tablename__ = "steps"
    __table_args__ = (
        CheckConstraint("side IS NULL OR side IN ('L', 'R')", name="side_known"),
        Index("ix_steps_episode_id", "episode_id"),
        STRICT,
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    episode_id: Mapped[int] = mapped_column(ForeignKey("episodes.id", ondelete="CASCADE"))
    seq: Mapped[int] = mapped_column(Integer)
    side: Mapped[str | None] = mapped_column(Text, nullable=True)
    bout: Mapped[int | None] = mapped_column(Integer, nullable=True)
    heel_strike_s: Mapped[float | None] = _real()
    toe_off_s: Mapped[float | None] = _real()
    time_s: Mapped[float | None] = _real()
    length_m: Mapped[float | None] = _real()
    width_m: Mapped[float | None] = _real()

    episode: Mapped[Episode] = relationship(back_populates="step_rows")


class Stride(Base):
    """One stride (two consecutive heel strikes of the same foot) of an episode."""

    __tablename__ = "strides"
    __table_args__ = (
        CheckConstraint("side IS NULL OR side IN ('L', 'R')", name="side_known"),
        Index("ix_strides_episode_id", "episode_id"),
        STRICT,
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    episode_id: Mapped[int] = mapped_column(ForeignKey("episodes.id", ondelete="CASCADE"))
    seq: Mapped[int] = mapped_column(Integer)
    side: Mapped[str | None] = mapped_column(Text, nullable=True)
    bout: Mapped[int | None] = mapped_column(Integer, nullable=True)
    start_s: Mapped[float | None] = _real()
    end_s: Mapped[float | None] = _real()
    time_s: Mapped[float | None] = _real()
    length_m: Mapped[float | None] = _real()
    speed_mps: Mapped[float | None] = _real()
    stance_pct: Mapped[float | None] = _real()
    swing_pct: Mapped[float | None] = _real()
    double_support_pct: Mapped[float | None] = _real()
    knee_rom_deg: Mapped[float | None] = _real()
    hip_rom_deg: Mapped[float | None] = _real()

    episode: Mapped[Episode] = relationship(back_populates="stride_rows")


#: Per-step and per-stride column names accepted from the gait computation: the
#: tables' own columns, less the keys the database assigns.
_ROW_KEYS_ASSIGNED = ("id", "episode_id")
STEP_FIELDS: tuple[str, ...] = tuple(
    c.name for c in Step.__table__.columns if c.name not in _ROW_KEYS_ASSIGNED
)
STRIDE_FIELDS: tuple[str, ...] = tuple(
    c.name for c in Stride.__table__.columns if c.name not in _ROW_KEYS_ASSIGNED
)
#: Per-row keys that are whole numbers.
INTEGER_ROW_FIELDS: frozenset[str] = frozenset({"seq", "bout"})


class DailySummary(Base):
    """Medians of one local day's measured episodes; kept when old episodes are pruned."""

    __tablename__ = "daily_summaries"
    __table_args__ = (
        CheckConstraint(f"length(timezone) <= {NAME_MAX}", name="timezone_length"),
        STRICT,
    )

    day: Mapped[date] = mapped_column(IsoDate, primary_key=True)
    timezone: Mapped[str] = mapped_column(Text)
    episodes: Mapped[int] = mapped_column(Integer)
    measured: Mapped[int] = mapped_column(Integer)
    walking_s: Mapped[float | None] = _real()
    distance_m: Mapped[float | None] = _real()
    computed_at: Mapped[datetime] = mapped_column(UTCDateTime)

    speed_mps: Mapped[float | None] = _real()
    cadence_spm: Mapped[float | None] = _real()
    step_length_m: Mapped[float | None] = _real()
    stride_length_m: Mapped[float | None] = _real()
    step_width_m: Mapped[float | None] = _real()
    stride_time_s: Mapped[float | None] = _real()
    stride_time_cv_pct: Mapped[float | None] = _real()
    double_support_pct: Mapped[float | None] = _real()
    step_asymmetry_pct: Mapped[float | None] = _real()
    quality: Mapped[float | None] = _real()

    def medians(self) -> dict[str, float | None]:
        """The daily medians of `MAIN_PARAMETERS`."""
        return {key: getattr(self, key) for key in MAIN_PARAMETERS}


class NightlyReportRow(Base):
    """The stored nightly risk report of a local day, as JSON text."""

    __tablename__ = "nightly_reports"
    __table_args__ = (
        CheckConstraint(
            f"length(report_json) <= {REPORT_MAX} AND json_valid(report_json)",
            name="report_json_valid",
        ),
        CheckConstraint(f"length(timezone) <= {NAME_MAX}", name="timezone_length"),
        STRICT,
    )

    day: Mapped[date] = mapped_column(IsoDate, primary_key=True)
    timezone: Mapped[str] = mapped_column(Text)
    report_json: Mapped[str] = mapped_column(Text)
    computed_at: Mapped[datetime] = mapped_column(UTCDateTime)
