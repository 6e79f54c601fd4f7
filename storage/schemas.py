"""What other parts hand to storage (`EpisodeCreate`) and what it hands back
(`NightlyReport`), as pydantic models validated at the boundary.

`EpisodeCreate` is what the daemon's worker pool passes to
`gaitwatch.storage.repository.record_episode`::

    EpisodeCreate(
        camera="hallway",
        start=datetime(2026, 12, 1, 9, 30, tzinfo=UTC),   # aware datetimes only
        end=datetime(2026, 12, 1, 9, 30, 12, tzinfo=UTC),
        status="measured",          # measured | unmeasurable | too_short | skipped | failed
                                    # | interrupted | processing (storage.models)
        reason=None,                # required for every status but "measured"
        quality=0.83,               # 0..1, or None; may also come as gait["quality"]
        gait={"speed_mps": 1.1, "cadence_spm": 104.0, ...},    # INTERFACES.md section 5 keys
        steps=[{"side": "L", "heel_strike_s": 0.52, "length_m": 0.61, ...}, ...],
        strides=[{"side": "L", "start_s": 0.52, "end_s": 1.64, "time_s": 1.12, ...}, ...],
    )

Step keys: ``seq, side ("L"/"R"), bout, heel_strike_s, toe_off_s, time_s, length_m,
width_m``; stride keys: ``seq, side, bout, start_s, end_s, time_s, length_m, speed_mps,
stance_pct, swing_pct, double_support_pct, knee_rom_deg, hip_rom_deg`` (times in seconds
from the episode start; ``seq`` defaults to the position in the list; ``bout`` is the
straight walking bout the row belongs to). Any key may be missing or None. Unknown keys
are errors that name the accepted ones, so a renamed key cannot silently vanish. NaN means
"not measured" and is stored as null; infinities are errors.
"""

from __future__ import annotations

import math
import numbers
from datetime import date
from typing import Any, Literal

from pydantic import AwareDatetime, BaseModel, ConfigDict, Field, field_validator, model_validator

from gaitwatch.storage.models import (
    EPISODE_STATUSES,
    GAIT_KEYS,
    INTEGER_GAIT_KEYS,
    INTEGER_ROW_FIELDS,
    NAME_MAX,
    REASON_MAX,
    STEP_FIELDS,
    STRIDE_FIELDS,
)

EpisodeStatus = Literal[
    "measured", "unmeasurable", "too_short", "skipped", "failed", "interrupted", "processing"
]
assert set(EPISODE_STATUSES) == set(EpisodeStatus.__args__)  # type: ignore[attr-defined]


def _number(key: str, value: Any, *, integer: bool) -> float | int | None:
    """A plain int/float from a Python or numpy number; NaN -> None."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{key} must be a number or null, got {value!r}")
    as_float = float(value)
    if math.isnan(as_float):
        return None
    if math.isinf(as_float):
        raise ValueError(f"{key} is infinite; a parameter that cannot be measured is null")
    if integer:
        if not as_float.is_integer():
            raise ValueError(f"{key} is a count and must be a whole number, got {value!r}")
        return int(as_float)
    return as_float


def _rows(kind: str, rows: list[dict[str, Any]], fields: tuple[str, ...]) -> list[dict[str, Any]]:
    clean: list[dict[str, Any]] = []
    for position, row in enumerate(rows):
        if not isinstance(row, dict):
            raise ValueError(f"{kind}[{position}] must be a dict, got {type(row).__name__}")
        unknown = sorted(set(row) - set(fields))
        if unknown:
            raise ValueError(
                f"{kind}[{position}] has unknown keys {unknown}; accepted keys are {list(fields)}"
            )
        out: dict[str, Any] = {}
        for key in fields:
            value = row.get(key)
            if key == "side":
                if value not in (None, "L", "R"):
                    raise ValueError(f"{kind}[{position}].side must be 'L', 'R' or null")
                out[key] = value
            elif key == "seq":
                out[key] = position if value is None else _number("seq", value, integer=True)
            elif key in INTEGER_ROW_FIELDS:
                out[key] = _number(f"{kind}[{position}].{key}", value, integer=True)
            else:
                out[key] = _number(f"{kind}[{position}].{key}", value, integer=False)
        clean.append(out)
    return clean


class EpisodeCreate(BaseModel):
    """One episode as the worker pool reports it; see the module docstring for the keys."""

    model_config = ConfigDict(extra="forbid")

    camera: str = Field(min_length=1, max_length=NAME_MAX)
    start: AwareDatetime
    end: AwareDatetime
    status: EpisodeStatus
    reason: str | None = Field(default=None, max_length=REASON_MAX)
    quality: float | None = Field(default=None, ge=0.0, le=1.0)
    gait: dict[str, Any] = Field(default_factory=dict)
    steps: list[dict[str, Any]] = Field(default_factory=list)
    strides: list[dict[str, Any]] = Field(default_factory=list)

    @field_validator("gait", mode="before")
    @classmethod
    def _gait(cls, value: Any) -> dict[str, float | int | None]:
        if not isinstance(value, dict):
            raise ValueError("gait must be a dict of INTERFACES.md section 5 keys")
        unknown = sorted(set(value) - set(GAIT_KEYS))
        if unknown:
            raise ValueError(
                f"gait has unknown keys {unknown}; accepted keys (INTERFACES.md section 5) "
                f"are {list(GAIT_KEYS)}"
            )
        return {
            key: _number(key, value.get(key), integer=key in INTEGER_GAIT_KEYS) for key in GAIT_KEYS
        }

    @field_validator("steps", mode="before")
    @classmethod
    def _steps(cls, value: Any) -> list[dict[str, Any]]:
        return _rows("steps", list(value or []), STEP_FIELDS)

    @field_validator("strides", mode="before")
    @classmethod
    def _strides(cls, value: Any) -> list[dict[str, Any]]:
        return _rows("strides", list(value or []), STRIDE_FIELDS)

    @model_validator(mode="after")
    def _consistent(self) -> EpisodeCreate:
        if self.end < self.start:
            raise ValueError(f"episode ends ({self.end}) before it starts ({self.start})")
        if self.status != "measured" and not self.reason:
            raise ValueError(f"an episode with status {self.status!r} needs a reason")
        in_gait = self.gait.get("quality")
        if in_gait is not None and self.quality is not None and abs(in_gait - self.quality) > 1e-9:
            raise ValueError(
                f"quality={self.quality} disagrees with gait['quality']={in_gait}; pass one"
            )
        quality = self.quality if self.quality is not None else in_gait
        if quality is not None and not 0.0 <= quality <= 1.0:
            raise ValueError(f"quality must be within 0..1, got {quality}")
        self.quality = quality
        self.gait["quality"] = quality
        return self


class Flag(BaseModel):
    """A plain-language finding of a nightly report."""

    code: str
    severity: Literal["info", "warning", "alert"]
    message: str


class NightlyReport(BaseModel):
    """The nightly risk report of one local day (stored as JSON, served by the API).

    ``medians`` are the day's medians of the main parameters; ``baseline`` holds the
    medians of the person's measured episodes over the previous weeks; ``changes`` the
    difference of the two; ``trends`` slopes per week over the last weeks; ``balance`` the
    balance indicator's ``to_dict()`` (None when it could not be computed); ``flags`` the
    findings in plain language. Recomputing a day from the same episodes gives the same
    report (no computation time inside).
    """

    version: int = 1
    date: date
    timezone: str
    episodes: dict[str, float | int | None]
    medians: dict[str, float | None]
    baseline: dict[str, Any]
    changes: dict[str, dict[str, float | None]]
    trends: dict[str, Any]
    balance: dict[str, Any] | None
    flags: list[Flag]
