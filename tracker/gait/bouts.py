"""Straight walking bouts: where the person walks, in which direction, and where they turn.

Gait events and lengths are measured along a *local* walking direction, so
an episode is cut into straight bouts first:

- the sacrum's horizontal velocity is low-passed over about one stride
  (`HEADING_SIGMA_S`), which removes the side-to-side sway of each step,
  and its component along one camera's viewing ray is shrunk by the depth's
  uncertainty (`floor_path.floor_velocity`): a tracker's depth wobble or jump
  is not a turn, a real turn (the path leaving the across-view direction for
  longer than the noise explains) still is;
- a frame walks when that speed exceeds `MIN_WALK_SPEED_MPS`;
- it turns when the heading changes faster than `MAX_TURN_RATE_DEG_S`
  (a straight walk sways by well under 10 deg/s after the low-pass, a
  corridor U-turn or a figure of eight by 60-180 deg/s);
- a straight run whose heading drifts more than `MAX_HEADING_DRIFT_DEG` from
  its mean heading over its first `REF_HEADING_S` is cut again (slow curves);
- runs shorter than `MIN_BOUT_S` are dropped: they hold no full stride.

On a treadmill (the pelvis does not travel but the feet sweep back and
forth), the whole walking period is one bout and its direction is the
mean foot axis (heel -> toe), since the sacrum has no velocity to follow.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.gait.floor_path import HEADING_SIGMA_S, floor_velocity
from gaitwatch.tracker.gait.signal import nan_runs, smooth

Array = NDArray[np.float64]

MIN_WALK_SPEED_MPS = 0.15
MAX_TURN_RATE_DEG_S = 25.0
MAX_HEADING_DRIFT_DEG = 20.0
MIN_BOUT_S = 0.8
REF_HEADING_S = 1.0
#: Treadmill: mean pelvis speed below this while a foot sweeps more than `TREADMILL_SWEEP_M`.
TREADMILL_MAX_SPEED_MPS = 0.2
TREADMILL_SWEEP_M = 0.3


@dataclass
class Bout:
    """A straight stretch of walking: frames ``[start, stop)`` and its unit axes."""

    start: int
    stop: int
    forward: Array  # (3,) horizontal unit vector of walking
    lateral: Array  # (3,) horizontal unit vector to the walker's left (z x forward)

    def to_dict(self, fps: float) -> dict[str, object]:
        """JSON-ready description (times in s)."""
        return {
            "start_frame": self.start,
            "end_frame": self.stop - 1,
            "start_s": round(self.start / fps, 4),
            "end_s": round((self.stop - 1) / fps, 4),
            "direction": [round(float(v), 4) for v in self.forward[:2]],
        }


def _axes(f2: Array) -> tuple[Array, Array]:
    f = np.array([f2[0], f2[1], 0.0])
    f /= np.linalg.norm(f)
    return f, np.array([-f[1], f[0], 0.0])


def horizontal_velocity(sacrum: Array, fps: float) -> Array:
    """(T, 2) sacrum velocity in m/s, low-passed over about one stride."""
    v = np.gradient(sacrum[:, :2], axis=0) * fps
    return smooth(v, HEADING_SIGMA_S * fps)


def is_treadmill(sacrum: Array, feet: list[Array], fps: float) -> bool:
    """True when the pelvis stays put while the feet sweep (treadmill walking)."""
    v = horizontal_velocity(sacrum, fps)
    speed = np.linalg.norm(v, axis=1)
    if not np.isfinite(speed).any():
        return False
    sweep = 0.0
    for f in feet:
        rel = f[:, :2] - sacrum[:, :2]
        rel = rel[np.all(np.isfinite(rel), axis=1)]
        if len(rel) > 2:
            sweep = max(sweep, float(np.max(np.ptp(rel, axis=0))))
    return float(np.nanmean(speed)) < TREADMILL_MAX_SPEED_MPS and sweep > TREADMILL_SWEEP_M


def find_bouts(
    sacrum: Array,
    fps: float,
    *,
    treadmill: bool,
    foot_axis: Array | None = None,
    camera_centers: Array | None = None,
) -> tuple[list[Bout], NDArray[np.bool_]]:
    """Cut an episode into straight walking bouts.

    Parameters
    ----------
    sacrum : (T, 3) ndarray
        Gap-filled sacrum trajectory (NaN where lost).
    fps : float
    treadmill : bool
    foot_axis : (T, 2) ndarray, optional
        Heel -> toe horizontal vectors (treadmill direction).
    camera_centers : (k, 3) ndarray, optional
        Centres of the cameras (one camera: its viewing rays are the depth's
        weak direction; without them the weak direction is read from the path).

    Returns
    -------
    bouts : list of Bout
    turning : (T,) bool ndarray
        Frames of walking that were excluded as turning.
    """
    T = sacrum.shape[0]
    valid = np.all(np.isfinite(sacrum), axis=1)
    turning = np.zeros(T, dtype=bool)
    min_len = max(3, int(round(MIN_BOUT_S * fps)))
    if treadmill:
        if foot_axis is None or not np.isfinite(foot_axis).any():
            return [], turning
        f2 = np.nanmean(foot_axis / np.linalg.norm(foot_axis, axis=1, keepdims=True), axis=0)
        f, lat = _axes(f2)
        return [Bout(s, e, f, lat) for s, e in nan_runs(valid) if e - s >= min_len], turning
    v, travel, jumps = floor_velocity(sacrum, fps, camera_centers)
    speed = np.linalg.norm(travel, axis=1)
    walking = valid & np.isfinite(speed) & (speed > MIN_WALK_SPEED_MPS)
    heading = np.arctan2(v[:, 1], v[:, 0])
    bouts: list[Bout] = []
    for s, e in nan_runs(walking):
        h = np.unwrap(heading[s:e])
        rate = np.degrees(np.abs(np.gradient(h))) * fps if e - s > 1 else np.zeros(e - s)
        turn = rate > MAX_TURN_RATE_DEG_S
        turning[s:e] = turn
        for a, b in nan_runs(~turn):
            a, b = a + s, b + s
            # Split slow curves: a new piece whenever the heading drifts too far.
            start = a
            ref_n = max(1, int(round(REF_HEADING_S * fps)))
            while start < b:
                # Reference: the mean heading of the piece's first REF_HEADING_S (one
                # frame's heading is too noisy on a tracker's output).
                ref = float(np.angle(np.mean(np.exp(1j * heading[start : min(b, start + ref_n)]))))
                drift = np.degrees(np.abs(np.angle(np.exp(1j * (heading[start:b] - ref)))))
                over = np.flatnonzero(drift > MAX_HEADING_DRIFT_DEG)
                stop = start + int(over[0]) if over.size else b
                stop = max(stop, start + 1)
                if stop - start >= min_len:
                    d = sacrum[stop - 1, :2] - sacrum[start, :2]
                    if jumps[start:stop].any() or np.linalg.norm(d) < 1e-6:
                        # the ends' depth is not to be trusted: the mean trusted velocity
                        d = np.nanmean(v[start:stop], axis=0)
                    f, lat = _axes(d)
                    bouts.append(Bout(start, stop, f, lat))
                start = stop
    return bouts, turning
