"""The tracker's one door: an episode's silhouettes in, per-frame estimates, the passes' reports
and the gait out.

`analyze`, the daemon's workers and `bench` all call `Tracker.track`, so
the order of the sequence passes cannot drift between them:

1. *floor levelling* (`floor_level.level_cameras`): a lone camera's rows are
   shifted to the floor the walk shows (a segmenting pass over the frames);
2. *tracking*: `pipeline.SequenceTracker` runs the per-frame stages
   (`stages.STAGES`, the paper's IPF among them) on every frame;
3. *hindsight* (`hindsight.track_frames`): each stretch's opening frames are
   tracked again backwards once the tracker has settled;
4. *view check* (`view_check.ViewAgreement`): whether several cameras put
   the person at one place.

`TrackResult.bouts` then cuts the tracked frames into walking bouts and
measures each (`gait.analyze_gait`).

Recommended use::

    tracker = Tracker(TrackerConfig())
    result = tracker.track(lambda: iter(frames), cameras, height_m=1.70, fps=20.0, seed=0)
    for bout in result.bouts():
        print(bout.first, bout.last, bout.gait.parameters["cadence_spm"])

``frames`` is a callable that replays the frames from the first each time
it is called (one list of masks per frame, None for a frame that could not
be read): the levelling pass reads them once, the tracking once more.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.camera import Camera
from gaitwatch.tracker.config import FrameEstimate, TrackerConfig
from gaitwatch.tracker.floor_level import Levelling, level_cameras
from gaitwatch.tracker.hindsight import track_frames
from gaitwatch.tracker.joints import JOINTS
from gaitwatch.tracker.pipeline import SequenceTracker
from gaitwatch.tracker.view_check import ViewAgreement

Masks = list[NDArray[np.bool_]]
FrameSource = Callable[[], Iterable[Masks | None]]
#: progress(pass_name, frames_done): pass_name is "levelling" or "tracking"
Progress = Callable[[str, int], None]

#: Gaps in the tracking up to this long stay inside one bout.
BOUT_MAX_GAP_S = 0.5
#: Bouts shorter than this are not measured (a step and a half at 90 steps/min).
BOUT_MIN_S = 1.0
#: Faster than this between two tracked frames (plus the slack), the root leapt: not walking.
BOUT_MAX_SPEED_MPS = 3.0
BOUT_LEAP_SLACK_M = 0.15


@dataclass(frozen=True)
class Bout:
    """A run of tracked frames (``first``..``last``, inclusive) and its gait."""

    first: int
    last: int
    gait: Any  # gait.GaitAnalysis


@dataclass
class TrackResult:
    """What `Tracker.track` found: one estimate per frame read, and what the passes did."""

    estimates: list[FrameEstimate | None]
    cameras: list[Camera]  # the cameras tracked with (a lone one levelled)
    levelling: Levelling
    view_check: ViewAgreement
    fps: float
    likelihoods: int = 0  # likelihood evaluations over the whole sequence
    seconds: dict[str, float] = field(default_factory=dict)  # per stage and pass

    @property
    def frames(self) -> int:
        return len(self.estimates)

    @property
    def tracked(self) -> list[int]:
        """Indices of the frames with an estimate."""
        return [i for i, e in enumerate(self.estimates) if e is not None]

    def trajectories(
        self, first: int = 0, last: int | None = None
    ) -> tuple[dict[str, NDArray[np.float64]], NDArray[np.float64]]:
        """Points (T, 3) per joint of frames first..last, NaN where untracked, and the overlaps
        (0 where untracked), for the gait: a frame whose silhouette is cut by the image's side
        edge (`FrameEstimate.cut_at_side`) counts as untracked, since a body half out of view
        times no step (Sports2D: heel strikes at 186 and 199 as the walker left, 13 frames
        apart, where MediaPipe has one at 191)."""
        last = self.frames - 1 if last is None else last
        T = last - first + 1
        pts = {n: np.full((T, 3), np.nan) for n in JOINTS}
        w = np.zeros(T)
        for k, est in enumerate(self.estimates[first : last + 1]):
            if est is None or est.cut_at_side:
                continue
            for n in JOINTS:
                pts[n][k] = est.points[n]
            w[k] = est.overlap
        return pts, w

    def views(self, first: int = 0, last: int | None = None) -> NDArray[np.float64]:
        """Cameras that saw the person whole in frames first..last (`FrameEstimate.views`), 0 where
        `trajectories` has no point."""
        last = self.frames - 1 if last is None else last
        v = np.zeros(last - first + 1)
        for k, est in enumerate(self.estimates[first : last + 1]):
            if est is not None and not est.cut_at_side:
                v[k] = est.views
        return v

    def bouts(self) -> list[Bout]:
        """The walking bouts of the tracked frames, each measured (`measure_bouts`)."""
        points, weights = self.trajectories()
        return measure_bouts(
            points, weights, self.fps, camera_centers(self.cameras), views=self.views()
        )


def camera_centers(cameras: Sequence[Camera]) -> NDArray[np.float64]:
    """(k, 3) world centres of the cameras: the gait reads a lone camera's depth as the
    uncertain direction along its rays (`gait.floor_path`)."""
    return np.array([c.center for c in cameras], dtype=float).reshape(-1, 3)


def measure_bouts(
    points: dict[str, NDArray[np.float64]],
    weights: NDArray[np.float64],
    fps: float,
    centers: NDArray[np.float64] | None = None,
    views: NDArray[np.float64] | None = None,
) -> list[Bout]:
    """Runs of tracked frames (NaN where untracked) split by gaps over `BOUT_MAX_GAP_S` and by
    leaps of the root faster than `BOUT_MAX_SPEED_MPS`, of at least `BOUT_MIN_S`, each
    measured by `gait.analyze_gait` weighed by ``weights``.

    ``points`` (T, 3) per joint are sampled at the uniform rate ``fps``; ``centers`` are the
    cameras' (`camera_centers`), without which a lone camera's depth wobble may read as turns;
    ``views`` (T,) how many of them saw each frame (`TrackResult.views`).
    """
    from gaitwatch.tracker.gait import analyze_gait

    sacrum = points["sacrum"]
    tracked = np.flatnonzero(np.isfinite(sacrum[:, 0]))
    # the estimate leaping faster than anyone walks is another thing tracked, or a lost
    # person found again elsewhere: the bout ends there
    leap = np.hypot(*(np.diff(sacrum[tracked, :2], axis=0).T)) > (
        BOUT_MAX_SPEED_MPS * np.diff(tracked) / fps + BOUT_LEAP_SLACK_M
    )
    runs = []
    for piece in np.split(tracked, np.flatnonzero(leap) + 1):
        runs += find_runs(
            piece.tolist(), max_gap=int(BOUT_MAX_GAP_S * fps), min_length=int(BOUT_MIN_S * fps)
        )
    out = []
    for first, last in runs:
        pts = {name: P[first : last + 1] for name, P in points.items()}
        w = weights[first : last + 1]
        v = None if views is None else views[first : last + 1]
        gait = analyze_gait(pts, fps, weights=w, camera_centers=centers, views=v)
        out.append(Bout(first, last, gait))
    return out


def find_runs(indices: Sequence[int], max_gap: int, min_length: int) -> list[tuple[int, int]]:
    """Runs of frame indices (first, last) whose gaps are at most ``max_gap`` frames."""
    runs: list[tuple[int, int]] = []
    for i in indices:
        if runs and i - runs[-1][1] <= max_gap + 1:
            runs[-1] = (runs[-1][0], i)
        else:
            runs.append((i, i))
    return [r for r in runs if r[1] - r[0] + 1 >= min_length]


class Tracker:
    """IPF tracking of one person through an episode, with every stage and pass that ships."""

    def __init__(
        self,
        config: TrackerConfig | None = None,
        *,
        sequence: type[SequenceTracker] = SequenceTracker,
    ) -> None:
        # ``sequence``: the frame-by-frame tracker the passes drive; the walker calibration
        # gives one that starts a feet-cut walker under the head row (`walker_cut.HeadRowStart`)
        self.config = config or TrackerConfig()
        self.sequence = sequence

    def track(
        self,
        frames: FrameSource,
        cameras: list[Camera],
        height_m: float,
        fps: float,
        *,
        seed: int | Sequence[int] | None = None,
        rng: np.random.Generator | None = None,
        progress: Progress | None = None,
    ) -> TrackResult:
        """Track the episode that ``frames()`` replays; see the module's doc for the passes."""
        config = self.config
        # time spent producing the frames (decoding, segmenting), per pass
        seconds: dict[str, float] = {"frames.levelling": 0.0, "frames.tracking": 0.0}
        t0 = time.perf_counter()
        levelling = level_cameras(
            cameras, _counted(frames(), "levelling", progress, seconds), height_m, config
        )
        seconds["floor_level"] = time.perf_counter() - t0 - seconds["frames.levelling"]
        tracker = self.sequence(
            levelling.cameras,
            height_m,
            config,
            rng if rng is not None else np.random.default_rng(seed),
        )
        check = ViewAgreement(levelling.cameras, config.min_person_px)

        def observed() -> Iterator[Masks | None]:
            for masks in _counted(frames(), "tracking", progress, seconds):
                check.observe(masks)
                yield masks

        t0 = time.perf_counter()
        estimates = list(track_frames(tracker, observed()))
        seconds["tracking"] = time.perf_counter() - t0 - seconds["frames.tracking"]
        for name, s in tracker.stage_seconds.items():
            seconds[f"stage.{name}"] = s
        return TrackResult(
            estimates=estimates,
            cameras=levelling.cameras,
            levelling=levelling,
            view_check=check,
            fps=float(fps),
            likelihoods=tracker.likelihood_evaluations,
            seconds=seconds,
        )


def _counted(
    frames: Iterable[Masks | None],
    name: str,
    progress: Progress | None,
    seconds: dict[str, float],
) -> Iterator[Masks | None]:
    """The frames, with ``progress`` called after each and the time spent producing them
    (decoding, segmenting) added to ``seconds["frames.<name>"]``."""
    key = f"frames.{name}"
    source = iter(frames)
    done = 0
    while True:
        t0 = time.perf_counter()
        try:
            masks = next(source)
        except StopIteration:
            return
        finally:
            seconds[key] += time.perf_counter() - t0
        yield masks
        done += 1
        if progress is not None:
            progress(name, done)
