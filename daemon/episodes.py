"""Walking-episode detection from silhouettes and their floor point.

Each synchronised frame set gives, per camera, a person mask and its foot
pixel; the foot pixel goes through the calibration (``Camera.floor_point``)
to a position on the floor (the mean over the cameras that see the person).
An episode:

- **starts** when, within ``start_window_s``, the floor point has moved at
  least ``min_distance_m`` at a mean speed of at least ``min_speed_mps``,
  steadily (`steady_travel`: over at least `MIN_WALK_S`, each half of the
  window advancing the same way) and on frames that look like someone
  walking (`walker_like`: an upright, whole silhouette whose apparent height
  at its floor point is a person's), so jumping, flipping, standing up or
  gesturing on the spot open nothing; the frames of that window (plus
  ``pre_roll_s``) are its first frames. Frames that are seen but not
  walker-like (legs lost against a wall, a body half out of the image)
  neither end nor move the walk: a segmentation loss of a few frames inside
  a walk does not split it;
- **ends** when the person has been slower than ``stop_speed_mps`` for
  ``stop_after_s`` (stopped; the standing frames are cut off) or unseen for
  ``lost_after_s`` (left); the two speed thresholds give the hysteresis;
- is **cut** when the silhouette jumps in the image farther than a person
  moves (`JUMP_WIDTHS` of its own width, plus `JUMP_WIDTHS_PER_S` per second
  since the last consistent frame): a single such frame (sun flare, a door
  opening) is ignored, as if nobody were seen; `JUMP_RUN` of them in a row
  mean the largest blob is now someone or something else, and the episode
  ends at the last consistent frame;
- **ends** too when no frame at all came for `FRAME_GAP_S` (or ``lost_after_s``)
  seconds: a camera that stalled or was reconnected does not join two walks;
- is **split** when it reaches ``max_duration_s`` or its silhouettes reach
  ``max_memory_mb``, and goes on as a new episode;
- is **trimmed**, when it ends, to start on the first frame on which the
  silhouette is whole (cut by no side edge of its image): the tracker
  initialises on its first frame, and a body half through a door is a poor
  start (measured: it could ruin a whole episode's track). The frames of the
  person walking out of view are kept: their steps count.

Silhouettes are held bit-packed (1 bit per pixel) in memory only, and only
for the frames of an episode and a short pre-roll ring; nothing is written.
"""

from __future__ import annotations

import logging
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from gaitwatch.daemon.config import EpisodeConfig
from gaitwatch.tracker.camera import Camera
from gaitwatch.tracker.packed_mask import pack_mask, unpack_mask
from gaitwatch.tracker.silhouette import SilhouetteInfo

logger = logging.getLogger(__name__)

JUMP_WIDTHS = 1.0  # a centroid jump, in blob widths, beyond which a frame is inconsistent
JUMP_WIDTHS_PER_S = 2.0  # ... plus this many widths per second since the last good frame
JUMP_RUN = 3  # inconsistent frames in a row that mean another blob
MIN_WALK_S = 1.0  # a walk's start is seen over at least this long
UPRIGHT_ASPECT = 1.3  # silhouette height / width of someone walking (side view: 1.5-3.5)
PERSON_HEIGHT_M = (0.9, 2.6)  # apparent height at the floor point that a person can have
MIN_WALKER_FRAC = 0.6  # of the frames over a walk's start, at least this many walker-like
STEADY_FRAC = 0.25  # each half of the start window advances this share of its half of it
FRAME_GAP_S = 1.0  # frames missing this long (or lost_after_s, if longer) end a walk


@dataclass
class Observation:
    """One synchronised frame set after segmentation."""

    t: float  # seconds (epoch)
    masks: list[NDArray[np.uint8]] = field(repr=False)  # bit-packed mask per camera
    floor: NDArray[np.float64] | None  # (3,) floor point, None unless walker-like
    whole: bool = False  # seen, and no silhouette cut by a side edge of its image
    seen: bool = False  # someone is seen (walker-like or not)

    @property
    def nbytes(self) -> int:
        return sum(m.nbytes for m in self.masks)


@dataclass
class Episode:
    """The silhouettes of one walk, ready for a tracker worker.

    ``masks`` is ``(T, C, n)`` uint8: frame, camera, `packed_mask.pack_mask` of the
    camera's ``(H, W)`` bool mask (unpack with `unpack`).
    """

    cameras: list[str]
    sizes: list[tuple[int, int]]  # (width, height) per camera
    times: NDArray[np.float64]  # (T,) seconds
    masks: list[list[NDArray[np.uint8]]] = field(repr=False)
    end_reason: str  # "stopped", "left", "split", "ended" (source finished), "shutdown"
    distance_m: float = 0.0
    id: int = 0  # assigned by the detector, unique within a run

    @property
    def start(self) -> float:
        return float(self.times[0])

    @property
    def end(self) -> float:
        return float(self.times[-1])

    @property
    def duration_s(self) -> float:
        return self.end - self.start

    @property
    def frames(self) -> int:
        return int(self.times.size)

    @property
    def fps(self) -> float:
        if self.times.size < 2:
            return 0.0
        return float(1.0 / np.median(np.diff(self.times)))

    @property
    def nbytes(self) -> int:
        return sum(m.nbytes for frame in self.masks for m in frame)

    def unpack(self, i: int) -> list[NDArray[np.bool_]]:
        """The full-resolution bool masks of frame i, one per camera."""
        frame = zip(self.masks[i], self.sizes, strict=True)
        return [unpack_mask(packed, h, w) for packed, (w, h) in frame]


def _whole(infos: list[SilhouetteInfo | None]) -> bool:
    """No silhouette seen touches the left or right edge of its image."""
    for info in infos:
        if info is None:
            continue
        x, _, w, _ = info.bbox
        if x <= 0 or x + w >= info.frame_size[0]:
            return False
    return True


def apparent_height_m(cam: Camera, info: SilhouetteInfo) -> float | None:
    """Height (m) of a vertical segment standing on the foot point and reaching the blob's top.

    None when the foot pixel does not meet the floor (above the horizon).
    """
    sx, sy = cam.size[0] / info.frame_size[0], cam.size[1] / info.frame_size[1]
    foot = cam.floor_point(np.array([info.foot[0] * sx, info.foot[1] * sy]))
    if not np.all(np.isfinite(foot)):
        return None
    top_row = info.bbox[1] * sy
    # the image row of a point z metres above the foot falls monotonically with z: bisect
    lo, hi = 0.0, 10.0
    if cam.project(foot + np.array([0.0, 0.0, hi]))[1] > top_row:
        return None  # taller than 10 m: the foot point is not on the floor
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        if cam.project(foot + np.array([0.0, 0.0, mid]))[1] > top_row:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def walker_like(cam: Camera, info: SilhouetteInfo | None) -> bool:
    """Whether a silhouette looks like someone walking on the floor (not lying, jumping
    off a box, flipping or cut by the image): quality ok, upright, of a person's height."""
    if info is None or info.quality not in ("ok", "cut"):
        # cut is kept: a cast shadow reaching the image's bottom, a body entering from the side
        # (the episode starts on a whole silhouette)
        return False
    _, _, w, h = info.bbox
    if h < UPRIGHT_ASPECT * w:
        return False
    height = apparent_height_m(cam, info)
    return height is not None and PERSON_HEIGHT_M[0] <= height <= PERSON_HEIGHT_M[1]


def steady_travel(times: NDArray[np.float64], xy: NDArray[np.float64]) -> tuple[float, float]:
    """Distance (m) and speed (m/s) of a steady travel over the floor, (0, 0) when unsteady.

    The floor points are split into thirds by time; the medians of the thirds
    (robust to a foot point that jumps with a lost leg or the depth noise of a
    far camera) must advance the same way, each step by `STEADY_FRAC` of its
    share of the whole. The distance is that of the first to the last third,
    scaled to the whole span.
    """
    n = times.size
    if n < 6:
        return 0.0, 0.0
    parts = np.array_split(np.arange(n), 3)
    t = np.array([np.median(times[p]) for p in parts])
    m = np.array([np.median(xy[p], axis=0) for p in parts])
    net = m[2] - m[0]
    dist = float(np.linalg.norm(net))
    if dist <= 0.0 or t[2] <= t[0]:
        return 0.0, 0.0
    u = net / dist
    for k in (0, 1):
        if float(np.dot(m[k + 1] - m[k], u)) < STEADY_FRAC * 0.5 * dist:
            return 0.0, 0.0
    speed = dist / float(t[2] - t[0])
    return speed * float(times[-1] - times[0]), speed


def floor_position(
    cameras: list[Camera], infos: list[SilhouetteInfo | None]
) -> NDArray[np.float64] | None:
    """Mean floor point (3,) of the foot pixels of the cameras that see the person."""
    pts = []
    for cam, info in zip(cameras, infos, strict=True):
        if info is None:
            continue
        # the foot pixel was measured on the frame; rescale if the calibration has another size
        sx = cam.size[0] / info.frame_size[0]
        sy = cam.size[1] / info.frame_size[1]
        p = cam.floor_point(np.array([info.foot[0] * sx, info.foot[1] * sy]))
        if np.all(np.isfinite(p)):
            pts.append(p)
    if not pts:
        return None
    return np.asarray(np.mean(pts, axis=0), dtype=np.float64)


class EpisodeDetector:
    """The start/stop state machine over observations of one camera set.

    Call `update` per frame set; it returns the episodes that finished on
    that frame (usually none). `flush` ends the current one (file ended,
    shutdown).
    """

    def __init__(
        self,
        cameras: list[Camera],
        config: EpisodeConfig,
        *,
        frame_sizes: list[tuple[int, int]] | None = None,
        names: list[str] | None = None,
    ) -> None:
        self.cameras = cameras
        self.names = names or [c.name for c in cameras]
        self.config = config
        self.sizes = frame_sizes or [c.size for c in cameras]
        self.active: list[Observation] | None = None
        self._pre: deque[Observation] = deque()
        self._last_seen: float | None = None
        self._ref: tuple[float, float, float] | None = None  # t, centroid x, y (camera 0)
        self._outliers = 0
        self._switch_cut = 0.0
        self._next_id = 1
        self.episodes_started = 0

    # -- the per-frame step ------------------------------------------------------------------

    def update(
        self, t: float, masks: list[NDArray[np.bool_]], infos: list[SilhouetteInfo | None]
    ) -> list[Episode]:
        cfg = self.config
        # only a walker-like silhouette places the walker on the floor; the others are
        # seen (the walk goes on) but neither start nor stop it
        like = [walker_like(c, i) for c, i in zip(self.cameras, infos, strict=True)]
        floor = floor_position(
            self.cameras, [i if ok else None for i, ok in zip(infos, like, strict=True)]
        )
        seen = any(i is not None for i in infos)
        done: list[Episode] = []
        if self.active and t - self.active[-1].t >= max(cfg.lost_after_s, FRAME_GAP_S):
            # no frame at all for that long (a camera that stalled or reconnected): the walk
            # ended with its last frame, and what comes now does not continue it
            done += self._finish("left", cut_after=self._last_seen)
        verdict = self._identity(t, infos)
        if verdict == "outlier":
            # one inconsistent frame: nobody seen, and no silhouette for the tracker
            masks = [np.zeros_like(m) for m in masks]
            floor, seen = None, False
        elif verdict == "switched" and self.active is not None:
            done += self._finish("left", cut_after=self._switch_cut)
            self._last_seen = None
        obs = Observation(
            t, [pack_mask(m) for m in masks], floor, whole=seen and _whole(infos), seen=seen
        )
        if seen:
            self._last_seen = t
        if self.active is None:
            self._pre.append(obs)
            horizon = cfg.start_window_s + cfg.pre_roll_s
            while self._pre and self._pre[0].t < t - horizon:
                self._pre.popleft()
            start = self._walking_start(t)
            if start is not None:
                keep_from = start - cfg.pre_roll_s
                self.active = [o for o in self._pre if o.t >= keep_from]
                self._pre.clear()
                self.episodes_started += 1
                logger.info("episode started (%d frames of run-up)", len(self.active))
            return done
        budget = cfg.max_memory_mb * 1024 * 1024
        if self.active and sum(o.nbytes for o in self.active) + obs.nbytes > budget:
            done += self._finish("split", cut_after=None, keep_going=True)
        self.active.append(obs)
        if self._last_seen is None or t - self._last_seen >= cfg.lost_after_s:
            done += self._finish("left", cut_after=self._last_seen)
        elif self._stopped(t):
            done += self._finish("stopped", cut_after=t - cfg.stop_after_s)
        elif self.active[-1].t - self.active[0].t >= cfg.max_duration_s:
            done += self._finish("split", cut_after=None, keep_going=True)
        return done

    def flush(self, reason: str) -> list[Episode]:
        """End the current episode now (the source ended or the daemon stops)."""
        self._pre.clear()
        if self.active is None:
            return []
        return self._finish(reason, cut_after=None)

    @property
    def in_episode(self) -> bool:
        return self.active is not None

    @property
    def held_bytes(self) -> int:
        return sum(o.nbytes for o in (self.active or [])) + sum(o.nbytes for o in self._pre)

    # -- rules -------------------------------------------------------------------------------

    def _track(
        self, obs: list[Observation] | deque[Observation], since: float
    ) -> list[Observation]:
        return [o for o in obs if o.t >= since and o.floor is not None]

    def _walking_start(self, t: float) -> float | None:
        """Start time of a walk seen in the last start window, or None."""
        cfg = self.config
        pts = self._track(self._pre, t - cfg.start_window_s)
        if len(pts) < 6 or pts[-1].t - pts[0].t < min(MIN_WALK_S, cfg.start_window_s) - 1e-9:
            return None
        # mostly walker-like frames over that time, not a few among jumps and flips
        frames = [o for o in self._pre if pts[0].t <= o.t <= pts[-1].t]
        if len(pts) < MIN_WALKER_FRAC * len(frames):
            return None
        times = np.array([o.t for o in pts])
        xy = np.array([o.floor[:2] for o in pts if o.floor is not None])
        dist, speed = steady_travel(times, xy)
        if dist >= cfg.min_distance_m and speed >= cfg.min_speed_mps:
            return pts[0].t
        return None

    def _identity(self, t: float, infos: list[SilhouetteInfo | None]) -> str:
        """'ok', 'outlier' (ignore this frame) or 'switched' (another blob), by camera 0."""
        info = infos[0] if infos else None
        if info is None:
            return "ok"
        cx, cy = info.centroid
        ref = self._ref
        if ref is None or t - ref[0] >= self.config.lost_after_s:
            self._ref, self._outliers = (t, cx, cy), 0
            return "ok"
        scale = max(info.bbox[2], 0.3 * info.bbox[3], 1.0)
        jump = float(np.hypot(cx - ref[1], cy - ref[2])) / scale
        if jump <= JUMP_WIDTHS + JUMP_WIDTHS_PER_S * (t - ref[0]):
            self._ref, self._outliers = (t, cx, cy), 0
            return "ok"
        self._outliers += 1
        if self._outliers < JUMP_RUN:
            return "outlier"
        self._switch_cut = ref[0]
        self._ref, self._outliers = (t, cx, cy), 0
        return "switched"

    def _stopped(self, t: float) -> bool:
        cfg = self.config
        assert self.active is not None
        if t - self.active[0].t < cfg.stop_after_s:
            return False
        pts = self._track(self.active, t - cfg.stop_after_s)
        if len(pts) < 2:
            return False
        dt = pts[-1].t - pts[0].t
        if dt < 0.8 * cfg.stop_after_s:
            return False
        assert pts[0].floor is not None and pts[-1].floor is not None
        dist = float(np.linalg.norm((pts[-1].floor - pts[0].floor)[:2]))
        return dist / dt < cfg.stop_speed_mps

    def _finish(
        self, reason: str, cut_after: float | None, keep_going: bool = False
    ) -> list[Episode]:
        assert self.active is not None
        frames = self.active
        if cut_after is not None:
            frames = [o for o in frames if o.t <= cut_after] or frames[:1]
        self.active = [] if keep_going else None
        # the tracker initialises on the first frame with a person: give it a whole one
        # (a body half through the door is a poor start); the walk out of view is kept,
        # since the tracker follows a body leaving the image and its last steps count
        whole = [i for i, o in enumerate(frames) if o.whole]
        if whole:
            frames = frames[whole[0] :]
        # ... and not on a flip or a lost leg: from the first to the last walker-like frame
        placed = [i for i, o in enumerate(frames) if o.floor is not None]
        if placed:
            frames = frames[placed[0] : placed[-1] + 1]
        tracked = [o.floor for o in frames if o.floor is not None]
        dist = 0.0
        if len(tracked) >= 2:
            steps = np.diff(np.array(tracked)[:, :2], axis=0)
            dist = float(np.linalg.norm(steps, axis=1).sum())
        ep = Episode(
            cameras=list(self.names),
            sizes=list(self.sizes),
            times=np.array([o.t for o in frames]),
            masks=[o.masks for o in frames],
            end_reason=reason,
            distance_m=dist,
            id=self._next_id,
        )
        self._next_id += 1
        logger.info(
            "episode %d ended (%s): %d frames, %.1f s", ep.id, reason, ep.frames, ep.duration_s
        )
        return [ep]
