"""From 3D joint trajectories to the gait parameters of one episode.

The pipeline of `analyze_gait`, in order:

1. **legs re-labelled by continuity** (`legs.fix_leg_swaps`), on the raw
   points, so a tracker's short left/right swap cannot make phantom steps;
2. **gaps** up to `MAX_GAP_S` interpolated, longer ones left NaN;
3. **treadmill** recognised (pelvis still, feet sweeping) unless told;
4. **straight bouts** (`bouts.find_bouts`): turning and standing frames are
   not measured; one camera's depth wobble or jump along its viewing ray is
   not turning (`floor_path`);
4b. in each bout the **leg labels rebuilt from the feet's crossings**
   (`legs.crossing_swaps`): a side-view tracker swaps legs at will, but
   where its two feet are is what it sees; then a zero-phase Gaussian
   low-pass (`SMOOTH_SIGMA_S`, about 5 Hz) on every point;
5. **events** per bout by Zeni's coordinate method refined by heel velocity
   (`events.detect_events`); where a bout's heel strikes do not alternate
   feet, they are found again without the tracker's labels and labelled
   alternately (`alternation`); cadence from the feet's crossings when they
   give one (`cadence.crossing_cadence`), else from the steps, else from the
   heel-strike intervals whatever their feet;
6. **steps, strides and the episode parameters** (`parameters`), with two
   consistency checks against the pelvis, which a tracker follows best: a
   stride whose footprints disagree with the pelvis' advance is dropped, and
   when step length x cadence does not give the speed, the step parameters
   are withheld rather than guessed;
7. **reasons** (`reasons`): every null parameter says why, and a verdict
   says whether the episode is measurable.

The heel stands in for heel strikes and the toe for toe-offs; where a
source has no heel or toe (BVH skeletons), the ankle stands in.

Recommended use::

    from gaitwatch.tracker.gait import analyze_gait
    result = analyze_gait(points, fps=20.0, weights=frame_weights)
    result.parameters["cadence_spm"]; result.to_dict()   # JSON-ready
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.gait import reasons
from gaitwatch.tracker.gait.bouts import Bout, find_bouts, is_treadmill
from gaitwatch.tracker.gait.cadence import crossing_cadence
from gaitwatch.tracker.gait.end_on import END_ON_DEG, end_on_rows
from gaitwatch.tracker.gait.events import HEEL_STRIKE, MIN_STEP_S, Event, detect_events
from gaitwatch.tracker.gait.floor_path import floor_velocity
from gaitwatch.tracker.gait.legs import apply_swap, crossing_swaps, fix_leg_swaps
from gaitwatch.tracker.gait.parameters import (
    MAX_STEP_S,
    PARAMETER_KEYS,
    PLANT_WINDOW_S,
    build_rows,
    episode_parameters,
)
from gaitwatch.tracker.gait.signal import fill_gaps, smooth

logger = logging.getLogger(__name__)

Array = NDArray[np.float64]

MAX_GAP_S = 0.25
SMOOTH_SIGMA_S = 0.026
#: Strides that make the stride term of `quality` equal 1.
QUALITY_FULL_STRIDES = 4
#: A stride whose footprint length differs this much from the pelvis' advance is
#: a tracking error (walking on: the pelvis and each foot advance one stride
#: length per cycle) and is left out.
MAX_STRIDE_MISMATCH = 0.25
#: When mean step length x cadence misses the speed by more than this, the steps
#: found are not the person's (phantom or missed steps of a poor track): the
#: step and stride parameters are withheld (null). Real walks, festinating
#: Parkinson gait included, stay within 6 %; `quality` loses twice the mismatch.
MAX_STEP_MISMATCH = 0.15
WITHHELD_ON_MISMATCH: tuple[str, ...] = (
    "cadence_spm", "step_length_m", "step_length_l_m", "step_length_r_m", "stride_length_m",
    "step_width_m", "stride_time_s", "stride_time_cv_pct", "stance_pct", "swing_pct",
    "double_support_pct", "step_asymmetry_pct",
)  # fmt: skip

_USED = ("sacrum", "l_hip", "r_hip", "l_knee", "r_knee", "l_ankle", "r_ankle",
         "l_heel", "r_heel", "l_toe", "r_toe")  # fmt: skip


@dataclass
class GaitAnalysis:
    """Result of `analyze_gait`.

    Attributes
    ----------
    parameters : dict
        Exactly the keys of spec section 5 (`PARAMETER_KEYS`); None where not measurable.
    steps, strides : list of dict
        One row each (times in s, foot, lengths and widths in m, phases in %).
    events : list of dict
        Heel strikes and toe-offs: ``t``, ``frame``, ``foot``, ``type``, ``bout``.
    bouts : list of dict
        The straight walking bouts measured.
    treadmill : bool
    swapped_frames : int
        Frames whose leg labels were exchanged by continuity.
    notes : list of str
        What could not be measured and why, in words.
    null_reasons : dict
        Parameter key -> reason code (`reasons`) for every parameter that is None.
    verdict : dict
        ``measurable`` (bool), ``reason`` (code or None) and ``detail`` (words).
    relabelled_bouts : int
        Bouts whose heel strikes did not alternate and were labelled anew.
    depth_jump_frames : int
        Frames where one camera's depth moved faster than anyone walks.
    """

    parameters: dict[str, float | int | None]
    steps: list[dict[str, Any]] = field(default_factory=list)
    strides: list[dict[str, Any]] = field(default_factory=list)
    events: list[dict[str, Any]] = field(default_factory=list)
    bouts: list[dict[str, Any]] = field(default_factory=list)
    treadmill: bool = False
    swapped_frames: int = 0
    notes: list[str] = field(default_factory=list)
    null_reasons: dict[str, str] = field(default_factory=dict)
    verdict: dict[str, Any] = field(default_factory=dict)
    relabelled_bouts: int = 0
    depth_jump_frames: int = 0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict of everything."""
        return {
            "parameters": dict(self.parameters),
            "steps": [dict(s) for s in self.steps],
            "strides": [dict(s) for s in self.strides],
            "events": [dict(e) for e in self.events],
            "bouts": [dict(b) for b in self.bouts],
            "treadmill": self.treadmill,
            "swapped_frames": self.swapped_frames,
            "notes": list(self.notes),
            "null_reasons": dict(self.null_reasons),
            "verdict": dict(self.verdict),
            "relabelled_bouts": self.relabelled_bouts,
            "depth_jump_frames": self.depth_jump_frames,
        }


def _prepare(points: Mapping[str, Array], T: int) -> dict[str, Array]:
    out: dict[str, Array] = {}
    for name in _USED:
        v = points.get(name)
        if v is None:
            out[name] = np.full((T, 3), np.nan)
            continue
        a = np.asarray(v, dtype=float)
        if a.shape != (T, 3):
            raise ValueError(f"points[{name!r}] has shape {a.shape}; every point must be (T, 3)")
        out[name] = a.copy()
    mid = 0.5 * (out["l_hip"] + out["r_hip"])
    bad = ~np.isfinite(out["sacrum"]).all(axis=1)
    out["sacrum"][bad] = mid[bad]
    for side in ("l", "r"):  # the ankle stands in for a missing heel or toe
        for part in ("heel", "toe"):
            miss = ~np.isfinite(out[f"{side}_{part}"]).all(axis=1)
            out[f"{side}_{part}"][miss] = out[f"{side}_ankle"][miss]
    return out


def analyze_gait(
    points: Mapping[str, Array],
    fps: float,
    *,
    weights: Array | None = None,
    belt_speed_mps: float | None = None,
    treadmill: bool | None = None,
    refine_events: bool = True,
    relabel_crossings: bool = True,
    camera_centers: Array | None = None,
    views: Array | None = None,
) -> GaitAnalysis:
    """Gait events, steps, strides and the section-5 parameters of one episode.

    Parameters
    ----------
    points : mapping name -> (T, 3) ndarray
        World trajectories (m, z up) keyed by `gaitwatch.tracker.joints`
        names; NaN rows where not tracked. Needs ``sacrum`` (or both hips) and
        the ankles; heels and toes are used when present.
    fps : float
        Frame rate (Hz).
    weights : (T,) ndarray, optional
        Per-frame tracker likelihoods in 0..1, for `quality`.
    belt_speed_mps : float, optional
        Treadmill belt speed; without it a treadmill trial has no speed,
        lengths or distance.
    treadmill : bool, optional
        Force the treadmill decision (default: detected from the pelvis).
    refine_events : bool
        Refine Zeni's heel strikes by heel velocity (`events`).
    relabel_crossings : bool
        Rebuild the leg labels from the feet's crossings in each bout
        (`legs.crossing_swaps`); off, only the continuity re-labelling runs.
    camera_centers : (k, 3) ndarray, optional
        World centres of the cameras that tracked the points: with one
        camera, its viewing rays are the depth's weak direction
        (`floor_path`); without, that direction is read from the path.
    views : (T,) ndarray, optional
        How many cameras saw the person in each frame. Where several saw enough of
        a bout, the lengths and speeds of the steps and strides that one camera alone
        saw are left out (`one_camera_rows`).

    Returns
    -------
    GaitAnalysis

    Raises
    ------
    ValueError
        ``fps`` not positive, or arrays of different shapes.
    """
    if not np.isfinite(fps) or fps <= 0:
        raise ValueError(f"fps must be a positive number of frames per second, got {fps!r}")
    if not points:
        raise ValueError("points is empty: give (T, 3) trajectories keyed by joint names")
    T = int(np.asarray(next(iter(points.values()))).shape[0])
    notes: list[str] = []
    raw = _prepare(points, T)
    fixed, swapped = fix_leg_swaps(raw)
    max_gap = int(round(MAX_GAP_S * fps))
    F = {k: fill_gaps(v, max_gap) for k, v in fixed.items()}
    sigma = SMOOTH_SIGMA_S * fps
    sac = smooth(F["sacrum"], sigma)
    if treadmill is None:
        treadmill = is_treadmill(sac, [F["l_heel"], F["r_heel"]], fps)
    foot_axis = np.concatenate(
        [(F[f"{s}_toe"] - F[f"{s}_heel"])[:, :2] for s in ("l", "r")], axis=0
    )
    bouts: list[Bout]
    bouts, turning = find_bouts(
        sac, fps, treadmill=treadmill, foot_axis=foot_axis, camera_centers=camera_centers
    )
    _, v_floor, jumps = floor_velocity(sac, fps, camera_centers)
    # Rebuild the leg labels from the feet's crossings in every straight bout.
    crossings = 0
    if relabel_crossings:
        for b in bouts:
            sl = slice(b.start, b.stop)
            sw, nc = crossing_swaps(F["l_ankle"][sl], F["r_ankle"][sl], b.forward, fps)
            crossings += nc
            frames = np.zeros(T, dtype=bool)
            frames[sl] = sw
            apply_swap(F, frames)
            swapped = swapped ^ frames
    P = {k: smooth(v, sigma) for k, v in F.items()}
    P["sacrum"] = sac
    heel = {"left": P["l_heel"], "right": P["r_heel"]}
    toe = {"left": P["l_toe"], "right": P["r_toe"]}
    relabelled: list[int] = []
    events: list[Event] = detect_events(
        heel, toe, sac, bouts, fps, refine=refine_events, relabelled=relabelled
    )
    if relabelled:
        notes.append(
            f"heel strikes of {len(relabelled)} bout(s) did not alternate feet: found again "
            "without the tracker's leg labels and labelled alternately"
        )
    legs = {
        foot: {j: P[f"{foot[0]}_{j}"] for j in ("hip", "knee", "ankle")} for foot in heel
    }  # fmt: skip
    steps, strides = build_rows(
        events, bouts, heel, sac, legs, fps, treadmill=treadmill, belt_speed_mps=belt_speed_mps,
        relabelled=relabelled,
    )  # fmt: skip
    valid = np.flatnonzero(np.isfinite(sac).all(axis=1))
    duration = float((valid[-1] - valid[0] + 1) / fps) if valid.size else None
    if treadmill:
        distance = (
            None if belt_speed_mps is None
            else belt_speed_mps * sum(b.stop - b.start for b in bouts) / fps
        )  # fmt: skip
        if belt_speed_mps is None:
            notes.append(
                "treadmill: the pelvis does not advance, so speed, step and stride length and "
                "distance are not measurable; pass belt_speed_mps"
            )
    else:
        # the trusted floor velocity: a depth jump is not distance walked
        speed = np.linalg.norm(v_floor, axis=1)
        distance = float(np.nansum(speed) / fps) if valid.size else None
    if jumps.any():
        notes.append(
            f"{int(jumps.sum())} frame(s) where the depth moved along the camera's ray faster "
            "than walking: a tracker depth jump, neither a turn nor distance"
        )
    if turning.any():
        notes.append(f"{turning.sum() / fps:.1f} s of turning left out of the measurements")
    # Strides whose footprints disagree with the pelvis' advance are tracking errors.
    if not treadmill:
        kept = [s for s in strides if _stride_consistent(s)]
        if len(kept) < len(strides):
            notes.append(
                f"{len(strides) - len(kept)} stride(s) left out: footprint length and pelvis "
                f"advance differ by more than {100 * MAX_STRIDE_MISMATCH:.0f} %"
            )
            strides = kept
    # A bout's first or last step far shorter than its others is a step cut by the view's
    # edge or the tracking's end, not one the person took: its length is left out.
    partial = _partial_end_steps(steps)
    if partial:
        notes.append(
            f"{len(partial)} step(s) at a bout's end shorter than half the bout's median "
            "step: cut by the view or the tracking, their lengths left out"
        )
        _drop_step_lengths(steps, partial)
    lone = [] if views is None else one_camera_rows(strides, views, fps)
    if lone and len(strides) - len(lone) >= MIN_TRIANGULATED_STRIDES:
        lone_steps = one_camera_rows(steps, views, fps)
        notes.append(
            f"{len(lone)} stride(s) and {len(lone_steps)} step(s) that one camera alone saw: "
            "their lengths and speeds left out, as the others' are triangulated"
        )
        _drop_stride_lengths(strides, lone)
        _drop_step_lengths(steps, lone_steps)
    quality = _quality(fixed, weights, swapped, valid, len(strides), len(steps))
    # one camera: a stride walked toward or away from it is as long as its lagging depth says
    centers = np.empty((0, 3)) if camera_centers is None else np.reshape(camera_centers, (-1, 3))
    end_on: list[int] = []
    end_on_steps: list[int] = []
    if centers.shape[0] == 1:  # a rig of one camera
        end_on = end_on_rows(strides, sac, centers[0], fps)
        end_on_steps = end_on_rows(steps, sac, centers[0], fps)
    end_on_keys: tuple[str, ...] = ()
    if end_on or end_on_steps:
        measured = episode_parameters(
            steps, strides, duration_s=duration, distance_m=distance, quality=quality
        )
        notes.append(
            f"{len(end_on)} stride(s) and {len(end_on_steps)} step(s) walked within "
            f"{END_ON_DEG:.0f} degrees of the camera's line of sight: one camera's depth lags "
            "a walk toward or away from it, so their lengths and speeds are left out"
        )
        _drop_stride_lengths(strides, end_on)
        _drop_step_lengths(steps, end_on_steps)
        if strides and len(end_on) == len(strides):
            distance = None  # the path walked is the lagging depth's too
    params = episode_parameters(
        steps, strides, duration_s=duration, distance_m=distance, quality=quality
    )
    if end_on or end_on_steps:
        end_on_keys = tuple(k for k in params if params[k] is None and measured[k] is not None)
    if params["cadence_spm"] is not None and not relabelled:
        # the crossings time the step period better than two end events do; not where the
        # tracker's legs could not be told apart (Sports2D: they read 48.6 steps/min for a
        # walk whose heel strikes came 18 frames apart at 30 fps)
        cadence, _ = crossing_cadence(
            P["l_ankle"], P["r_ankle"], bouts, fps, seen=_several_saw(views, bouts, fps)
        )
        if cadence is not None:
            params["cadence_spm"] = round(cadence, 4)  # as `episode_parameters` rounds
    if params["cadence_spm"] is None:
        # labels or strides missing, but the heel strikes still time the steps
        cadence = interval_cadence(events, fps)
        if cadence is not None:
            params["cadence_spm"] = round(cadence, 4)
            notes.append("cadence from the heel-strike intervals (any feet)")
    mismatch = _step_mismatch(params)
    withheld: tuple[str, ...] = ()
    if mismatch is not None:
        params["quality"] = round(float(params["quality"] or 0.0) * max(0.0, 1.0 - 2 * mismatch), 3)
        if mismatch > MAX_STEP_MISMATCH:
            notes.append(
                f"steps do not add up to the pelvis speed (step length x cadence is "
                f"{100 * mismatch:.0f} % off): the step and stride parameters are withheld"
            )
            withheld = tuple(k for k in WITHHELD_ON_MISMATCH if params[k] is not None)
            for k in WITHHELD_ON_MISMATCH:
                params[k] = None
    if params["steps"] == 0:
        notes.append("no complete step found in a straight walking bout")
    poor = _poor_tracking(weights, valid)
    if poor:
        notes.append(
            f"the tracker's median likelihood is below {reasons.POOR_TRACKING_WEIGHT}: "
            "its points are not trusted, no gait parameter is given"
        )
        for k in PARAMETER_KEYS:
            if k not in ("duration_s", "quality"):
                params[k] = None
    facts = reasons.EpisodeFacts(
        poor_tracking=poor,
        walking_frames=int(sum(b.stop - b.start for b in bouts)),
        turning_frames=int(turning.sum()),
        bouts=len(bouts),
        heel_strikes=sum(1 for e in events if e.kind == HEEL_STRIKE),
        steps=len(steps),
        strides=len(strides),
        left_steps=sum(1 for s in steps if s["foot"] == "left"),
        right_steps=sum(1 for s in steps if s["foot"] == "right"),
        left_strides=sum(1 for s in strides if s["foot"] == "left"),
        right_strides=sum(1 for s in strides if s["foot"] == "right"),
        treadmill_without_belt=bool(treadmill) and belt_speed_mps is None,
        withheld=withheld,
        end_on=end_on_keys,
    )
    assert tuple(params) == PARAMETER_KEYS
    return GaitAnalysis(
        parameters=params,
        steps=steps,
        strides=strides,
        events=[e.to_dict() for e in events],
        bouts=[b.to_dict(fps) for b in bouts],
        treadmill=bool(treadmill),
        swapped_frames=int(swapped.sum()),
        notes=notes,
        null_reasons=reasons.null_reasons(params, facts),
        verdict=reasons.verdict(params, facts),
        relabelled_bouts=len(relabelled),
        depth_jump_frames=int(jumps.sum()),
    )


def _drop_stride_lengths(strides: list[dict[str, Any]], rows: list[int]) -> None:
    """Leave out the length and speed of these stride rows (their timings stay)."""
    for i in rows:
        strides[i] = {**strides[i], "length_m": None, "speed_mps": None}


def _drop_step_lengths(steps: list[dict[str, Any]], rows: list[int]) -> None:
    """Leave out the length and width of these step rows (their timings stay)."""
    for i in rows:
        steps[i] = {**steps[i], "length_m": None, "width_m": None}


#: Seconds of a bout several cameras must see whole before only they time its crossings.
MIN_SEVERAL_S = 1.5


def _several_saw(views: Array | None, bouts: list[Bout], fps: float) -> NDArray[np.bool_] | None:
    """Frames several cameras saw whole, where they cover at least `MIN_SEVERAL_S` of every
    bout; else None (time the crossings everywhere). The feet's order along the walk is the
    depth of a camera the walk heads toward: a corner camera alone timed the first
    crossing of Parkinson's walk 2.3 frames early (round 11 of the decision log)."""
    if views is None:
        return None
    v = np.asarray(views, dtype=float)
    several = v >= 2
    if not bouts or any(several[b.start : b.stop].sum() < MIN_SEVERAL_S * fps for b in bouts):
        return None
    return several


#: Strides that several cameras saw whole, needed before one camera's are left out.
MIN_TRIANGULATED_STRIDES = 2


def one_camera_rows(rows: list[dict[str, Any]], views: Array, fps: float) -> list[int]:
    """Indices of the step or stride rows during which, in some frame (up to the landing
    footprint's), fewer than two cameras saw the person whole, in a bout that several
    cameras saw at other times.

    One camera's depth is its weak direction: in a two-camera rig, a walker seen by one
    corner camera alone, some 25 degrees off its ray, had stride speeds of 1.03-1.13 m/s
    where the two cameras together read 1.20-1.28 and the walk was 1.25 m/s (harness,
    Rajagopal's trial, two views, seed 8; docs/tracker-decisions.md, round 11).
    """
    v = np.asarray(views, dtype=float)
    if v.size == 0 or np.nanmax(v) < 2:
        return []
    out = []
    for i, r in enumerate(rows):
        a = max(0, int(np.floor(r["start_s"] * fps)))
        # the landing footprint is read over the frames just after the last heel strike
        b = min(v.size - 1, int(np.ceil((r["end_s"] + PLANT_WINDOW_S[1]) * fps)))
        if b < a or np.nanmin(v[a : b + 1]) < 2:
            out.append(i)
    return out


def interval_cadence(events: list[Event], fps: float) -> float | None:
    """Steps per minute from consecutive heel strikes of a bout, whatever their feet.

    Intervals outside a step's range (`MIN_STEP_S`-`MAX_STEP_S`) are left out
    (a missed heel strike, a bout's seam); None with fewer than two steps.
    """
    iv: list[float] = []
    by_bout: dict[int, list[float]] = {}
    for e in events:
        if e.kind == HEEL_STRIKE:
            by_bout.setdefault(e.bout, []).append(e.frame)
    for frames in by_bout.values():
        d = np.diff(np.sort(np.asarray(frames))) / fps
        iv.extend(float(x) for x in d if MIN_STEP_S <= x <= MAX_STEP_S)
    if len(iv) < 2:
        return None
    return 60.0 / float(np.mean(iv))


def _poor_tracking(weights: Array | None, valid: NDArray[np.intp]) -> bool:
    """Median weight of the tracked frames below `reasons.POOR_TRACKING_WEIGHT`."""
    if weights is None or valid.size == 0:
        return False
    w = np.asarray(weights, dtype=float)[valid]
    w = w[np.isfinite(w)]
    return bool(w.size) and float(np.median(w)) < reasons.POOR_TRACKING_WEIGHT


def _partial_end_steps(steps: list[Any]) -> list[int]:
    """Indices of each bout's first and last step when its length is below half the bout's
    median step length (a bout of three steps or more)."""
    out: list[int] = []
    by_bout: dict[Any, list[int]] = {}
    for i, st in enumerate(steps):
        by_bout.setdefault(_get(st, "bout"), []).append(i)
    for idx in by_bout.values():
        lengths = [_get(steps[i], "length_m") for i in idx]
        known = [v for v in lengths if v is not None]
        if len(known) < 3:
            continue
        half = 0.5 * float(np.median(known))
        for i in {idx[0], idx[-1]}:
            length = _get(steps[i], "length_m")
            if length is not None and length < half:
                out.append(i)
    return sorted(out)


def _get(row: Any, key: str) -> Any:
    return row.get(key) if isinstance(row, Mapping) else getattr(row, key, None)


def _stride_consistent(stride: Mapping[str, Any]) -> bool:
    """Footprint stride length within `MAX_STRIDE_MISMATCH` of the pelvis' advance."""
    length, speed, dt = stride["length_m"], stride["speed_mps"], stride["time_s"]
    if length is None or speed is None or speed * dt <= 0.05:
        return True
    return abs(length / (speed * dt) - 1.0) <= MAX_STRIDE_MISMATCH


def _step_mismatch(p: Mapping[str, float | int | None]) -> float | None:
    """``|step length x cadence / 60 / speed - 1|``: 0 when the steps carry the pelvis."""
    sl, cad, v = p["step_length_m"], p["cadence_spm"], p["speed_mps"]
    if sl is None or cad is None or v is None or v <= 0.05:
        return None
    return abs(float(sl) * float(cad) / 60.0 / float(v) - 1.0)


def _quality(
    P: Mapping[str, Array],
    weights: Array | None,
    swapped: NDArray[np.bool_],
    valid: NDArray[np.intp],
    n_strides: int,
    n_steps: int,
) -> float:
    """0..1 trust in the track: tracked x likelihood x strides seen x (1 - swapped / 2).

    - tracked: fraction of the episode's frames with every lower-body point;
    - likelihood: median of the per-frame weights over the tracked frames
      (clipped to 0..1), 1 if none given;
    - strides seen: ``min(1, (strides + steps / 4) / QUALITY_FULL_STRIDES)``;
    - swapped: fraction of frames whose leg labels had to be exchanged (half
      weight: a side view cannot tell the legs apart, the geometry still holds).
    """
    if valid.size == 0:
        return 0.0
    span = slice(int(valid[0]), int(valid[-1]) + 1)
    lower = ("l_hip", "r_hip", "l_knee", "r_knee", "l_ankle", "r_ankle")
    ok = np.all([np.isfinite(P[k][span]).all(axis=1) for k in lower], axis=0)
    tracked = float(ok.mean())
    lik = 1.0
    if weights is not None:
        w = np.asarray(weights, dtype=float)[span][ok]  # frames with a person only
        w = w[np.isfinite(w)]
        lik = float(np.clip(np.median(w), 0.0, 1.0)) if w.size else 0.0
    seen = min(1.0, (n_strides + 0.25 * n_steps) / QUALITY_FULL_STRIDES)
    sw = float(swapped[span].mean())
    return round(tracked * lik * seen * (1.0 - 0.5 * sw), 3)
