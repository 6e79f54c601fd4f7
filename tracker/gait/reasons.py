"""Why a gait parameter is null, and whether an episode is measurable at all.

Every ``None`` of the section-5 parameters gets one reason code (spec
section 5), the first that applies, from the episode's whole to the key:

========================  =====================================================
``poor_tracking``         the tracker's median likelihood is below
                          `POOR_TRACKING_WEIGHT`: its points are not the person
``not_walking``           no frame where the pelvis travels (standing, sitting)
``turning``               walking, but only while turning
``too_short``             a straight bout, but fewer than two heel strikes in it
``no_alternating_steps``  heel strikes, but no heel strike followed by one of the
                          other foot
``too_few_strides``       steps, but not enough strides (one for stride values,
                          `MIN_STRIDES_CV` for the variability)
``no_scale``              on a treadmill without a belt speed: no lengths, speed
                          or distance
``steps_inconsistent``    step length x cadence misses the pelvis speed: withheld
``no_toe_off``            strides, but no toe-off found inside them
``no_left_and_right``     a side's value, or the asymmetry, without a step or
                          stride of that side
``seen_end_on``           one camera saw the walk toward or away from it, whose
                          depth lags such a walk: no lengths or speed (`end_on`)
``lost_feet``             the feet were not tracked where the value is read
========================  =====================================================

The verdict is *measurable* when the episode has a cadence (two steps, or
heel-strike intervals of walking); otherwise its reason is the episode-wide
code that explains the missing cadence.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from gaitwatch.tracker.gait.parameters import MIN_STRIDES_CV

#: A track whose median per-frame weight is below this is not trusted at all
#: (issue 16: a lost model "tracks" at 0.00; real clips that track well read 0.5-0.8).
POOR_TRACKING_WEIGHT = 0.2

DETAILS: dict[str, str] = {
    "poor_tracking": "the tracker's likelihood is too low for its points to be the person",
    "not_walking": "the pelvis does not travel: no walking",
    "turning": "the person walks only while turning",
    "too_short": "fewer than two heel strikes in a straight walking bout",
    "no_alternating_steps": "no heel strike followed by one of the other foot",
    "too_few_strides": "not enough strides (two heel strikes of one foot with one between)",
    "no_scale": "on a treadmill without a belt speed there is no length, speed or distance",
    "steps_inconsistent": "step length x cadence does not give the pelvis speed",
    "no_toe_off": "no toe-off found inside the strides",
    "no_left_and_right": "no step or stride of that side",
    "seen_end_on": "one camera saw the walk toward or away from it: its lengths and speed "
    "follow the camera's lagging depth (place a camera to see walks from the side)",
    "lost_feet": "the feet were not tracked where the value is read",
}

_STRIDE_KEYS = (
    "speed_mps", "stride_length_m", "stride_time_s", "stance_pct", "swing_pct",
    "double_support_pct", "knee_rom_l_deg", "knee_rom_r_deg", "hip_rom_l_deg", "hip_rom_r_deg",
)  # fmt: skip
_SCALE_KEYS = ("speed_mps", "step_length_m", "step_length_l_m", "step_length_r_m",
               "stride_length_m", "distance_m")  # fmt: skip


@dataclass(frozen=True)
class EpisodeFacts:
    """What the reasons are read from (counts of one episode's analysis)."""

    poor_tracking: bool
    walking_frames: int
    turning_frames: int
    bouts: int
    heel_strikes: int
    steps: int
    strides: int
    left_steps: int
    right_steps: int
    left_strides: int
    right_strides: int
    treadmill_without_belt: bool
    withheld: tuple[str, ...] = ()
    end_on: tuple[str, ...] = ()  # keys left null because one camera saw the walk end-on


def episode_reason(f: EpisodeFacts) -> str | None:
    """The episode-wide reason for a missing step count, or None when steps exist."""
    if f.poor_tracking:
        return "poor_tracking"
    if f.steps > 0:
        return None
    if f.bouts == 0:
        return "turning" if f.turning_frames > 0 else "not_walking"
    if f.heel_strikes < 2:
        return "too_short"
    return "no_alternating_steps"


def null_reasons(params: Mapping[str, object], f: EpisodeFacts) -> dict[str, str]:
    """One reason code per parameter that is None."""
    whole = episode_reason(f)
    out: dict[str, str] = {}
    for key, value in params.items():
        if value is not None:
            continue
        if whole is not None:
            out[key] = whole
        elif key in f.withheld:
            out[key] = "steps_inconsistent"
        elif key in f.end_on:
            out[key] = "seen_end_on"
        elif f.treadmill_without_belt and key in _SCALE_KEYS:
            out[key] = "no_scale"
        elif key == "stride_time_cv_pct":
            out[key] = "too_few_strides" if f.strides < MIN_STRIDES_CV else "lost_feet"
        elif key in _STRIDE_KEYS and f.strides == 0:
            out[key] = "too_few_strides"
        elif key in ("stance_pct", "swing_pct", "double_support_pct"):
            out[key] = "no_toe_off"
        elif key.endswith(("_l_m", "_l_deg")) or key.endswith(("_r_m", "_r_deg")):
            out[key] = "no_left_and_right"
        elif key == "step_asymmetry_pct":
            out[key] = "no_left_and_right" if min(f.left_steps, f.right_steps) == 0 else "lost_feet"
        else:
            out[key] = "lost_feet"
    return out


def verdict(params: Mapping[str, object], f: EpisodeFacts) -> dict[str, object]:
    """``{"measurable": bool, "reason": code | None, "detail": str}`` of an episode."""
    whole = episode_reason(f)
    if whole is None and params.get("cadence_spm") is not None:
        return {"measurable": True, "reason": None, "detail": "gait measured"}
    code = whole or ("steps_inconsistent" if "cadence_spm" in f.withheld else "too_short")
    return {"measurable": False, "reason": code, "detail": DETAILS[code]}
