"""Response models of the REST API (INTERFACES.md section 6); handlers live in `routes/`.

Every time is an aware datetime, serialised ISO 8601 with its offset, in the person's
time zone. No model has a field that could carry an image.
"""

from __future__ import annotations

from datetime import date, datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, create_model

from gaitwatch.storage.models import GAIT_KEYS, INTEGER_GAIT_KEYS, MAIN_PARAMETERS
from gaitwatch.storage.schemas import EpisodeStatus, Flag, NightlyReport

__all__ = [
    "Balance",
    "CameraHealth",
    "DaySummary",
    "EpisodeDetail",
    "EpisodeOut",
    "EpisodePage",
    "ErrorOut",
    "Flag",
    "Gait",
    "Health",
    "NightlyReport",
    "StepOut",
    "StrideOut",
    "Summary",
    "Trend",
]


class ErrorOut(BaseModel):
    """Every error: ``detail`` says what is wrong and how to fix it."""

    detail: str
    errors: list[dict[str, Any]] | None = None


#: The section-5 ``gait`` object; null where a parameter could not be measured.
Gait = create_model(  # type: ignore[call-overload]
    "Gait",
    __config__=ConfigDict(extra="forbid"),
    **{
        key: ((int | None) if key in INTEGER_GAIT_KEYS else (float | None), None)
        for key in GAIT_KEYS
    },
)
#: Daily medians of the main parameters.
Medians = create_model(  # type: ignore[call-overload]
    "Medians",
    __config__=ConfigDict(extra="forbid"),
    **dict.fromkeys(MAIN_PARAMETERS, (float | None, None)),
)


class EpisodeOut(BaseModel):
    """One walking episode; ``reason`` says why one was not measured."""

    id: int
    camera: str
    start: datetime
    end: datetime
    status: EpisodeStatus
    reason: str | None
    quality: float | None
    gait: Gait  # type: ignore[valid-type]


class StepOut(BaseModel):
    """A step; times in seconds from the episode start."""

    seq: int
    side: Literal["L", "R"] | None
    bout: int | None
    heel_strike_s: float | None
    toe_off_s: float | None
    time_s: float | None
    length_m: float | None
    width_m: float | None


class StrideOut(BaseModel):
    """A stride; times in seconds from the episode start."""

    seq: int
    side: Literal["L", "R"] | None
    bout: int | None
    start_s: float | None
    end_s: float | None
    time_s: float | None
    length_m: float | None
    speed_mps: float | None
    stance_pct: float | None
    swing_pct: float | None
    double_support_pct: float | None
    knee_rom_deg: float | None
    hip_rom_deg: float | None


class EpisodeDetail(EpisodeOut):
    """An episode with its per-step and per-stride rows (empty once retention pruned them)."""

    steps: list[StepOut]
    strides: list[StrideOut]


class EpisodePage(BaseModel):
    """A page of episodes, newest first; pass ``next_cursor`` as ``cursor`` for the next."""

    items: list[EpisodeOut]
    next_cursor: str | None


class CalibrationSigma(BaseModel):
    """One standard deviation of a walker calibration's numbers."""

    height_m: float | None = None
    tilt_deg: float | None = None
    roll_deg: float | None = None
    focal_px: float | None = None


class CameraCalibration(BaseModel):
    """Where a camera's calibration comes from (`gaitwatch.daemon.auto_calibration`)."""

    model_config = ConfigDict(extra="ignore")

    source: Literal["board", "walker"] | None = Field(
        default=None,
        description="board: the file the config names; walker: made from the walks seen; "
        "null: not calibrated yet",
    )
    state: Literal["calibrated", "calibrating"]
    file: str | None = None
    episodes_used: int | None = Field(default=None, description="walks the walker's came from")
    episodes_needed: int | None = Field(default=None, description="walks before it is used")
    camera_height_m: float | None = None
    tilt_deg: float | None = Field(default=None, description="below the horizontal")
    roll_deg: float | None = None
    sigma: CalibrationSigma | None = None
    method: Literal["head-foot lines", "body model"] | None = Field(
        default=None,
        description="a walker's: head-foot lines (the feet in view), or body model (the feet "
        "cut by the image: the height from the tracker's fit)",
    )
    focal_source: Literal["given", "estimated", "assumed"] | None = Field(
        default=None, description="a walker's focal length: given, estimated, or assumed"
    )
    reason: str | None = Field(default=None, description="why the last walk did not calibrate")


class CameraHealth(BaseModel):
    """One camera: its state and what it lost (counts only)."""

    model_config = ConfigDict(extra="ignore")

    name: str
    state: Literal["running", "reconnecting", "ended", "error"]
    fps: float | None = None
    frames: int = Field(default=0, description="frames delivered")
    dropped: int = Field(default=0, description="frames dropped because the pipeline lagged")
    corrupt: int = Field(default=0, description="frames undecodable or of the wrong size")
    truncated: int = Field(
        default=0, description="frames a file announced that could not be read at its end"
    )
    reconnects: int = 0
    error: str | None = Field(default=None, description="the last problem, in words")
    calibration: CameraCalibration | None = None


class Health(BaseModel):
    """Liveness of the daemon; deliberately holds no gait data (extra keys are dropped)."""

    model_config = ConfigDict(extra="ignore")

    status: Literal["ok", "degraded"]
    version: str
    cameras: list[CameraHealth]
    queue_depth: int
    workers: int
    problems: list[str] = Field(
        default_factory=list, description="why the status is degraded, one sentence each"
    )
    frames_processed: int = Field(default=0, description="frame sets segmented")
    frames_unpaired: int = Field(
        default=0, description="frames dropped for want of the other cameras' at the same time"
    )


class DaySummary(BaseModel):
    """One local day: counts, walking time and distance, medians of the main parameters."""

    date: date
    episodes: int
    measured: int
    walking_s: float | None
    distance_m: float | None
    medians: Medians  # type: ignore[valid-type]


class Trend(BaseModel):
    """Least-squares slope of the daily medians, per week, and its standard error."""

    slope_per_week: float
    stderr_per_week: float
    days: int


class Summary(BaseModel):
    """Daily medians over ``days`` local days (today included) and their trends."""

    model_config = ConfigDict(populate_by_name=True)

    from_: date = Field(alias="from")
    to: date
    timezone: str
    days: list[DaySummary]
    trends: dict[str, Trend | None]
    as_of: datetime


class Window(BaseModel):
    model_config = ConfigDict(populate_by_name=True)

    from_: datetime = Field(alias="from")
    to: datetime
    episodes: int


class Balance(BaseModel):
    """The balance indicator (``gaitwatch.tracker.gait.balance``) over the recent window,
    against the person's baseline of the weeks before it."""

    model_config = ConfigDict(extra="allow")

    score: float | None
    level: str
    components: list[dict[str, Any]]
    thresholds: dict[str, Any]
    baseline: dict[str, Any]
    enough_data: bool
    explanation: str
    as_of: datetime
    recent: Window
    baseline_window: Window
