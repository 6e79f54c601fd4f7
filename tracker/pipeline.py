"""Tracking a person through a sequence of silhouettes: the IPF driven frame by frame.

`SequenceTracker.step(masks)` takes one boolean silhouette per camera (full
camera resolution, calibration order) and returns the frame's estimate, or
None when no person is seen. On the first frame with a person, and again
after the person was lost, the tracker initialises by the paper's
exhaustive grid search around the *body origin*: the point of the floor
under the silhouette (its centroid column at its lowest row, cast on the
floor plane z = 0 through the calibration; the mean over cameras). From
then on each frame is one IPF iteration. The origin's displacement between
frames recentres the root before prediction; it is a measurement, not a
motion model, so any gait (or none) can be followed.

The stages of a tracked frame are `stages.STAGES`, run in
`TrackerConfig.stages` order. Callers use the door, `gaitwatch.tracker.Tracker`,
which adds the sequence passes (floor levelling, hindsight) around this.
"""

from __future__ import annotations

import copy
import time
from collections import deque
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.body_model import BodyModel
from gaitwatch.tracker.build import BuildEstimate
from gaitwatch.tracker.camera import Camera
from gaitwatch.tracker.config import FrameEstimate, TrackerConfig
from gaitwatch.tracker.geometry import (
    apparent_height_depth,
    body_origin,
    cut_at_side,
    floor_direction,
    silhouette_columns,
    touches_border,
    whole_views,
)
from gaitwatch.tracker.ipf import IntervalParticleFilter, initial_grid
from gaitwatch.tracker.joints import JOINTS
from gaitwatch.tracker.likelihood import FrameObservation, mask_box
from gaitwatch.tracker.stages import STAGES, FrameState

__all__ = ["FrameEstimate", "SequenceTracker", "TrackerConfig"]


class SequenceTracker:
    """Frame-by-frame IPF tracking of one person seen by calibrated cameras.

    The per-frame part of `gaitwatch.tracker.Tracker`, which adds the
    sequence passes (floor levelling, hindsight): call the `Tracker`, not
    this, unless you hold one frame at a time and want no pass.
    """

    def __init__(
        self,
        cameras: list[Camera],
        height_m: float,
        config: TrackerConfig | None = None,
        rng: np.random.Generator | None = None,
    ) -> None:
        if not cameras:
            raise ValueError("need at least one camera")
        self.cameras = list(cameras)
        self.model = BodyModel(height_m)
        self.config = config or TrackerConfig()
        self.rng = rng if rng is not None else np.random.default_rng()
        self.ipf = IntervalParticleFilter(self.model, self.config.ipf, self.rng)
        self.previous_columns: list[float | None] | None = None
        self._waited = 0  # frames a cut silhouette has delayed the initial search
        self.path: deque[NDArray[np.float64]] = deque(maxlen=max(self.config.travel_window, 2))
        #: per camera, the depths its cues gave over the last frames (`stages.depth_cue`)
        self.depth_seen: dict[int, deque[float]] = {}
        #: per camera, the cues' depths over the last `stages.DEPTH_TREND_FRAMES` frames
        self.depth_trend: dict[int, deque[float]] = {}
        self.lost = True
        self._last_root: NDArray[np.float64] | None = None  # of the last tracked frame
        self._frames_lost = 0  # frames since then
        self.likelihood_evaluations = 0
        #: seconds spent in each stage (and "initialise", "observe"), for the benchmark
        self.stage_seconds: dict[str, float] = {}
        self._build = BuildEstimate(
            height_m, self.config.builds, self.config.girth_frames, self.config.girth_start
        )
        self._stages = [(name, STAGES[name]) for name in self.config.stages]

    def weigh(self, obs: FrameObservation, Q: NDArray[np.float64]) -> NDArray[np.float64]:
        """The paper's weight of configurations Q (N, 31), counted."""
        self.likelihood_evaluations += Q.shape[0]
        return obs.weights(self.model, Q)

    def weigh_frame(
        self, masks: list[NDArray[np.bool_]], Q: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The paper's weight and the overlap of configurations (N, 31) on a frame's silhouettes."""
        obs = FrameObservation.from_masks(masks, self.cameras, self.config.target_px)
        return self.weigh(obs, Q), obs.overlap(self.model, Q)

    def observe(self, masks: list[NDArray[np.bool_]]) -> FrameObservation:
        """A frame's silhouettes at the working resolution (and the screening one, if set)."""
        cfg = self.config
        return FrameObservation.from_masks(
            masks, self.cameras, cfg.target_px, screen_px=cfg.screen_px, screen_keep=cfg.screen_keep
        )

    def observe_build(self, obs: FrameObservation) -> None:
        """Let the build estimate see this frame; switch to its model once it has chosen."""
        if not self._build.pending:
            return
        renders = self._build.renders
        chosen = self._build.observe(obs, self.ipf.estimate)
        self.likelihood_evaluations += self._build.renders - renders
        if chosen is not None:
            self.model = chosen
            self.ipf.model = chosen

    def backward_copy(self) -> SequenceTracker:
        """A copy that goes on tracking from this frame into the past (`hindsight`).

        Its heading pull is off: backwards the person walks away from their
        heading, which has settled by then. A tracker that has just lost the
        person resumes from its last tracked frame.
        """
        back = copy.deepcopy(self)
        back.config = replace(back.config, heading_pull=0.0)
        back.path.clear()
        back.depth_seen.clear()
        back.depth_trend.clear()
        back.lost = False
        return back

    def _start_origin(
        self, masks: list[NDArray[np.bool_]], origin: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Where the initial search starts. Several cameras: the floor point under the person.

        One camera sees the floor point's depth poorly (the silhouette's lowest row
        is its only clue, and a real clip's silhouette can lose its feet): a person
        lost within the last `reinit_memory_frames` frames is searched for at their
        last depth, and otherwise at the depth the apparent height gives when the
        floor point is more than `init_depth_disagree_m` from it.
        """
        if len(self.cameras) != 1:
            return origin
        cam, mask = self.cameras[0], masks[0]
        direction = floor_direction(cam)
        if direction is None:
            return origin
        # moved along the floor line from under the camera through the origin, the
        # person stays in the image column the silhouette shows
        centre = cam.center[:2]
        ray = origin - centre
        reach = float(np.hypot(ray[0], ray[1]))
        if reach < 1e-6:
            return origin
        if self._last_root is not None and self._frames_lost <= self.config.reinit_memory_frames:
            last = float(np.hypot(*(self._last_root[:2] - centre)))
            return centre + ray * (last / reach)
        at = np.array([origin[0], origin[1], 0.5 * self.model.height_m])
        height = self.config.apparent_height * self.model.height_m
        d = apparent_height_depth(cam, mask, at, height, self.model.shape.hip_half_width)
        if d is not None and abs(d) > self.config.init_depth_disagree_m:
            scale = 1.0 + d * direction[1] / float(cam.depth(at))  # depth ratio, as there
            return centre + ray * scale
        return origin

    def _initialise(self, obs: FrameObservation, origin: NDArray[np.float64]) -> None:
        # the exhaustive search weighs every particle at the working resolution: its grid
        # spans every heading, and a screen would keep 2 % of it (tracker-decisions.md)
        obs = obs.unscreened()
        Q0 = initial_grid(self.model, origin)
        self.ipf.initialise(Q0, self.weigh(obs, Q0))
        n = self.config.init_refine_iterations
        for k in range(n):
            # the noise narrows from init_noise_scale to 1 over the refinement
            scale = self.config.init_noise_scale ** (1.0 - k / max(n - 1, 1))
            Q = self.ipf.predict(noise_scale=scale)
            self.ipf.update(Q, self.weigh(obs, Q))

    def _may_initialise(self, masks: list[NDArray[np.bool_]]) -> bool:
        """Whether to run the initial grid search on this frame.

        Not while every camera sees the person cut by the image border (walking
        in): the grid would fit a partial silhouette. After ``init_wait_frames``
        such frames it goes ahead anyway (a view that always cuts the feet must
        still be tracked).
        """
        for mask, cam in zip(masks, self.cameras, strict=True):
            box = mask_box(mask)
            if box is not None and not touches_border(box, cam.size):
                return True
        self._waited += 1
        return self._waited > self.config.init_wait_frames

    def _timed(self, name: str, t0: float) -> float:
        t1 = time.perf_counter()
        self.stage_seconds[name] = self.stage_seconds.get(name, 0.0) + t1 - t0
        return t1

    def step(self, masks: list[NDArray[np.bool_]]) -> FrameEstimate | None:
        """One frame: the estimate, or None when no camera sees a person."""
        if len(masks) != len(self.cameras):
            raise ValueError(f"{len(masks)} masks for {len(self.cameras)} cameras")
        t = time.perf_counter()
        self._frames_lost += 1  # set back to 0 once this frame is tracked
        masks = [np.asarray(m, dtype=bool) for m in masks]
        if max(int(m.sum()) for m in masks) < self.config.min_person_px:
            self.lost = True
            return None
        columns = silhouette_columns(masks)
        origin = body_origin(masks, self.cameras, columns)
        if origin is None:
            self.lost = True
            return None
        if self.lost and not self._may_initialise(masks):
            return None
        obs = self.observe(masks)
        frame = FrameState(masks, obs, columns, origin, np.zeros(self.ipf.offsets.shape[1]))
        t = self._timed("observe", t)
        initialised = self.lost
        if self.lost:
            self._waited = 0
            self.path.clear()
            self.depth_seen.clear()
            self.depth_trend.clear()
            self._initialise(obs, self._start_origin(masks, origin))
            self.lost = False
            t = self._timed("initialise", t)
            stages = [(n, s) for n, s in self._stages if n == "build"]
        else:
            stages = self._stages
        for name, stage in stages:
            if self.config.enabled(name):
                stage(self, frame)
                t = self._timed(name, t)
        self.previous_columns = columns
        self.path.append(self.ipf.estimate[:2].copy())
        self._last_root = self.ipf.estimate[:3].copy()
        self._frames_lost = 0
        q = self.ipf.estimate.copy()
        P = self.model.points(q)[0]
        overlap = float(obs.overlap(self.model, q[None, :])[0])
        cut = cut_at_side(masks, self.cameras)
        views = whole_views(masks, self.cameras, self.config.min_person_px)
        self._timed("observe", t)
        return FrameEstimate(
            points={name: P[i] for i, name in enumerate(JOINTS)},
            dof=q,
            weight=self.ipf.best_weight,
            overlap=overlap,
            initialised=initialised,
            cut_at_side=cut,
            views=views,
        )
