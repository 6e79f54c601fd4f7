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

Recommended use (`hindsight.track_frames` drives `step` and re-tracks each
stretch's opening frames backwards; `track_sequence` does both for a list)::

    tracker = SequenceTracker(cameras, height_m=1.72, rng=np.random.default_rng(0))
    for masks in frames:
        est = tracker.step(masks)   # FrameEstimate | None
"""

from __future__ import annotations

import copy
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.body_model import BodyModel
from gaitwatch.tracker.build import BUILDS, BuildEstimate
from gaitwatch.tracker.camera import Camera
from gaitwatch.tracker.ipf import (
    IntervalParticleFilter,
    IPFConfig,
    ankle_search,
    initial_grid,
    leg_search,
    legs_exchanged,
)
from gaitwatch.tracker.joints import JOINTS
from gaitwatch.tracker.likelihood import FrameObservation, mask_box


@dataclass(frozen=True)
class TrackerConfig:
    """Everything the tracker can be tuned by; the IPF defaults are the paper's.

    The additions to the paper's one IPF layer per frame (refinement pass,
    leg search, damped depth noise, heading pull) each lowered the lower-body
    error on mocap scenes rendered side-on, three trials x three seeds:
    0.087 m without them, 0.067 m with all four (two views: 0.051 -> 0.045 m);
    with refine_M = 27 they added 2235 likelihoods to the 6561 of a frame
    (now 1020: refine_M = 12). The ankle search (12 more) leaves the joint
    error as it was and fixes the toe-off timing.
    """

    # The paper's grid (10 degrees, so +-5 per frame) cannot follow a knee that
    # swings 10-16 degrees per frame at 20 fps; 20 degrees can (lower-body error
    # on rendered walks 0.13 m -> 0.09 m, see the closing notes of issue 3).
    # The knees' grid is a quarter wider again (+-12.5 degrees): a knee flexes
    # 12-15 degrees a frame after toe-off and extends as fast before heel
    # strike, and at +-10 the model's knee lagged (3-4 degrees too flexed at
    # terminal swing, 6-8 short of peak swing), so heel strikes came late, toe-offs
    # early and double support read 3.4 points short. Over six trials x six
    # seeds: double support within 5 points 51 -> 61 of 72 runs (bias -3.4 ->
    # -1.2), joint error side 0.072 -> 0.072 m, two views 0.0495 -> 0.0489 m;
    # x1.5 coarsened the grid (side 0.075 m).
    ipf: IPFConfig = field(
        default_factory=lambda: IPFConfig(
            interval_deg=20.0, interval_scale={"l_knee_flexion": 1.25, "r_knee_flexion": 1.25}
        )
    )
    target_px: float = 96.0  # person height in pixels at the working resolution
    min_person_px: int = 150  # silhouette area (full resolution) below which nobody is seen
    init_refine_iterations: int = 10  # IPF iterations on the first frame after the grid search
    init_noise_scale: float = 3.0  # wider noise on R during those iterations
    depth_gain: float = 0.3  # pull of an unseen depth toward the silhouettes' depth cues
    depth_cues: tuple[str, ...] = ("height",)  # single-view depth cues to average: floor, height
    # Silhouette height / body height while walking, the silhouette's lowest
    # row being the near foot's (a hip half-width nearer the camera than the
    # root). 1.01 with the root's own depth for the foot had stood in for that
    # foot; with it, 1.0: side-view error 0.075 -> 0.072 m over six trials x six
    # seeds (the walks' own ratios are 0.986-1.010: grey hair lost on a pale
    # wall, knees bent, shoes; 1.5 % is 5 cm of depth at 3.6 m).
    apparent_height: float = 1.0
    # One camera: shift its rows by the median floor_row_offset of the walk
    # before tracking (`floor_level.level_cameras`, which callers that hold
    # the sequence run), undoing a calibration's tilt error that would
    # otherwise set the depth: side-view error 0.081 -> 0.075 m over six trials
    # x six seeds. From at most floor_level_frames frames with a whole person.
    floor_level: bool = True
    floor_level_frames: int = 400
    # A second, finer pass on each frame: the refine_M heaviest particles, each
    # with a grid refine_interval_factor as wide (0 turns it off). 12 is as
    # accurate as 27 (side 0.081 / two views 0.061 m against 0.089 / 0.061 m,
    # five trials x three seeds, each run with its share of seeds that fail)
    # for 1215 likelihoods less a frame; 6 was not (a side-view failure on two
    # of three trials).
    refine_M: int = 12
    refine_interval_factor: float = 1.0 / 3.0
    refine_noise_scale: float = 0.3
    # With one camera, the root's noise along its optical axis is scaled by this:
    # the silhouette hardly shows depth; the depth cues set it instead.
    depth_noise_scale: float = 0.33
    # Heading pulled by this fraction per frame toward the direction of travel
    # (the root's path over travel_window frames, once it spans travel_min_m):
    # a first frame with the legs together leaves the heading ambiguous by tens
    # of degrees, and walking goes along the body's axis.
    # 0.3: a side view's first frame can leave the heading 50-60 degrees off
    # (legs together, a heavy body's wide silhouette); at 0.1 a frame that took
    # 25 frames to undo (side-view error over six trials x six seeds 0.093 ->
    # 0.083 m, two views 0.051 -> 0.050 m).
    heading_pull: float = 0.3
    # Further off the travel than this, the heading is set to the travel's at
    # once (two-view stroke walker 0.077 -> 0.067 m; the rest within noise).
    heading_snap_deg: float = 45.0
    # Whether the pull may also take the backward way along the axis of travel.
    # Off: an initial search that faced a two-view stroke walker 116 degrees
    # off was pulled to walking backward (0.22 m error; forward only: 0.10 m,
    # every other run of five trials x three seeds unchanged). Walking backward
    # at the 0.6 m/s the pull needs (travel_min_m in travel_window frames) is rare.
    walk_backward: bool = False
    travel_window: int = 10
    travel_min_m: float = 0.3
    # Each frame, also weigh the estimate with either leg set to each pose of a
    # coarse grid (`ipf.leg_search`), so a leg stuck on the wrong image leg can jump.
    leg_search: bool = True
    # Likewise either ankle's flexion set to each value of a grid (`ipf.ankle_search`):
    # white noise alone lagged the push-off, so toe-offs came 21 ms early on
    # average on 20 tracked mocap scenes and double support read 5.0 points
    # short; with it, toe-offs are +0.5 ms and double support -2.9 points.
    ankle_search: bool = True
    # Each frame, also weigh the estimate with its legs exchanged
    # (`ipf.legs_exchanged`), so a model half a cycle out of phase can come
    # back in one step: side-view error 0.081 -> 0.080 m over six trials x six
    # seeds (Parkinson and stroke 0.098 -> 0.094 m), for one likelihood a frame.
    legs_swap: bool = True
    # Frames the initial search waits for a camera to see the person whole.
    init_wait_frames: int = 3
    # The person's build (`build.BuildEstimate`): girth factors to choose
    # from, by the silhouettes' area over girth_frames tracked frames from the
    # girth_start-th on (once the heading pull has turned the model to the
    # walk). (1.0,) keeps the average build.
    builds: tuple[float, ...] = BUILDS
    girth_frames: int = 5
    girth_start: int = 15
    # The first frames of each tracked stretch, tracked again backwards by the
    # settled tracker (`hindsight.track_frames`; 0 turns it off): side-view
    # error 0.0713 -> 0.0595 m over six trials x twelve seeds, two views
    # 0.0489 -> 0.0451 m (six seeds).
    retrack_frames: int = 30

    def __post_init__(self) -> None:
        frames = self.retrack_frames
        if isinstance(frames, bool) or not isinstance(frames, int) or frames < 0:
            raise ValueError(f"retrack_frames={frames!r}: expected a whole number of frames >= 0")


@dataclass(frozen=True)
class FrameEstimate:
    """The best particle of one frame.

    ``weight`` is the paper's w averaged over cameras; ``overlap`` the same
    fit as Nc / (Nc + Ns + Nm) in 0..1, easier to read and to threshold.
    """

    points: dict[str, NDArray[np.float64]]
    dof: NDArray[np.float64]
    weight: float
    overlap: float
    initialised: bool = False


def silhouette_columns(masks: list[NDArray[np.bool_]]) -> list[float | None]:
    """Area-weighted mean column of each camera's silhouette (None where empty)."""
    out: list[float | None] = []
    for mask in masks:
        cols = np.flatnonzero(mask.any(axis=0))
        if cols.size == 0:
            out.append(None)
            continue
        counts = mask[:, cols].sum(axis=0)
        out.append(float(np.average(cols, weights=counts)))
    return out


def lateral_shift(
    cameras: list[Camera],
    previous: list[float | None],
    current: list[float | None],
    at: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """Floor displacement (dx, dy) of a point ``at`` (3,) from its silhouettes' sideways motion.

    Each camera sees only motion across its image: a column shift du at depth
    Z is a move of du Z / fx along the camera's horizontal axis e. Every camera
    gives one equation e . s = du Z / fx; least squares combines them (two
    cameras 90 degrees apart fix both components, one camera only the lateral
    one: the minimum-norm solution does not move along unseen directions).

    Returns the displacement and the unit floor direction that no camera sees
    sideways (None when the cameras fix both components).
    """
    rows, rhs = [], []
    for cam, u0, u1 in zip(cameras, previous, current, strict=True):
        if u0 is None or u1 is None:
            continue
        e = cam.R[0]  # camera x axis in world coordinates
        e_floor = np.array([e[0], e[1]])
        norm = np.linalg.norm(e_floor)
        if norm < 1e-6:
            continue
        depth = float(cam.depth(at))
        if depth <= 0:
            continue
        rows.append(e_floor / norm)
        rhs.append((u1 - u0) * depth / cam.K[0, 0] / norm)
    if not rows:
        return np.zeros(2), None
    A, b = np.array(rows), np.array(rhs)
    s, _, rank, _ = np.linalg.lstsq(A, b, rcond=None)
    unseen = None if rank >= 2 else np.array([-A[0, 1], A[0, 0]])
    return s, unseen


def touches_border(box: tuple[int, int, int, int], size: tuple[int, int]) -> bool:
    """Whether a silhouette's (x0, y0, x1, y1) box reaches the image border: the person is cut."""
    x0, y0, x1, y1 = box
    w, h = size
    return x0 <= 1 or y0 <= 1 or x1 >= w - 2 or y1 >= h - 2


def floor_direction(camera: Camera) -> tuple[NDArray[np.float64], float] | None:
    """The camera's optical axis on the floor: unit (2,) direction away from the camera,
    and the axis' horizontal part (its length before normalising). None for a camera
    looking straight down, which has no floor direction."""
    axis = camera.R[2]  # optical axis in world coordinates
    along = float(np.hypot(axis[0], axis[1]))
    if along < 1e-3:
        return None
    return np.array([axis[0], axis[1]]) / along, along


def apparent_height_depth(
    camera: Camera,
    mask: NDArray[np.bool_],
    at: NDArray[np.float64],
    height_m: float,
    near_foot_m: float = 0.0,
) -> float | None:
    """How far to move ``at`` along the camera's floor direction so a person of ``height_m``
    standing there spans as many rows as the silhouette does (metres; > 0 is away).

    The apparent height h of a person at depth Z is about f H / Z, so the depth
    that matches the silhouette is Z h_model / h_silhouette. Unlike the floor
    point under the feet, this cue hardly depends on the camera's tilt, whose
    calibration error at a grazing view puts the floor point decimetres off.
    None when the silhouette touches the image border (the person is cut).
    """
    box = mask_box(mask)
    if box is None or touches_border(box, camera.size):
        return None
    _, y0, _, y1 = box
    direction = floor_direction(camera)
    if direction is None:
        return None
    away, along = direction
    floor = np.array([at[0], at[1], 0.0])
    near_foot = floor - near_foot_m * np.append(away, 0.0)
    uv = camera.project(np.array([near_foot, floor + [0.0, 0.0, height_m]]))
    h_model = float(uv[0, 1] - uv[1, 1])
    h_sil = float(y1 - y0 + 1)
    z = float(camera.depth(at))
    if h_model <= 0 or h_sil <= 0 or z <= 0:
        return None
    return (z * h_model / h_sil - z) / along


def travel_axis_offset(
    path: NDArray[np.float64], heading_deg: float, min_distance_m: float, *, backward: bool = True
) -> float | None:
    """Signed degrees from ``heading_deg`` to the direction of travel.

    ``path`` (K, 2) is the root's recent floor positions, oldest first; travel
    runs from the first to the last. With ``backward`` the nearer of the two
    ways along that axis is taken, so a person walking backward is not turned
    round; without it, the way of travel itself. None when the path is
    shorter than ``min_distance_m`` (standing, or too few frames to tell).
    """
    d = path[-1] - path[0]
    if np.hypot(d[0], d[1]) < min_distance_m:
        return None
    travel = float(np.degrees(np.arctan2(d[1], d[0])))
    off = (travel - heading_deg + 180.0) % 360.0 - 180.0
    if backward and abs(off) > 90.0:
        off = (off + 360.0) % 360.0 - 180.0
    return off


def body_origin(
    masks: list[NDArray[np.bool_]],
    cameras: list[Camera],
    columns: list[float | None] | None = None,
) -> NDArray[np.float64] | None:
    """Floor point (x, y) under the person, the mean over cameras that see one; None if none.

    ``columns`` are the masks' `silhouette_columns`, when the caller has them already.
    """
    pts = [p for p in floor_points(masks, cameras, columns) if p is not None]
    if not pts:
        return None
    return np.mean(pts, axis=0)


def floor_points(
    masks: list[NDArray[np.bool_]],
    cameras: list[Camera],
    columns: list[float | None] | None = None,
) -> list[NDArray[np.float64] | None]:
    """Per camera, the floor point (x, y) under its silhouette's lowest row, or None.

    The silhouette's centroid column at its lowest row, cast on the floor
    plane z = 0 through that camera's calibration.
    """
    if columns is None:
        columns = silhouette_columns(masks)
    out: list[NDArray[np.float64] | None] = []
    for mask, cam, u in zip(masks, cameras, columns, strict=True):
        box = mask_box(mask)
        p = None if box is None or u is None else cam.floor_point(np.array([u, float(box[3])]))
        out.append(p[:2] if p is not None and np.all(np.isfinite(p)) else None)
    return out


class SequenceTracker:
    """Frame-by-frame IPF tracking of one person seen by calibrated cameras."""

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
        self._columns: list[float | None] | None = None
        self._waited = 0  # frames a cut silhouette has delayed the initial search
        self._path: deque[NDArray[np.float64]] = deque(maxlen=max(self.config.travel_window, 2))
        self.lost = True
        self.likelihood_evaluations = 0
        self._build = BuildEstimate(
            height_m, self.config.builds, self.config.girth_frames, self.config.girth_start
        )

    def _weigh(self, obs: FrameObservation, Q: NDArray[np.float64]) -> NDArray[np.float64]:
        self.likelihood_evaluations += Q.shape[0]
        return obs.weights(self.model, Q)

    def weigh_frame(
        self, masks: list[NDArray[np.bool_]], Q: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The paper's weight and the overlap of configurations (N, 31) on a frame's silhouettes."""
        obs = FrameObservation.from_masks(masks, self.cameras, self.config.target_px)
        return self._weigh(obs, Q), obs.overlap(self.model, Q)

    def backward_copy(self) -> SequenceTracker:
        """A copy that goes on tracking from this frame into the past (`hindsight`).

        Its heading pull is off: backwards the person walks away from their
        heading, which has settled by then. A tracker that has just lost the
        person resumes from its last tracked frame.
        """
        back = copy.deepcopy(self)
        back.config = replace(back.config, heading_pull=0.0)
        back._path.clear()
        back.lost = False
        return back

    def _initialise(self, obs: FrameObservation, origin: NDArray[np.float64]) -> None:
        Q0 = initial_grid(self.model, origin)
        self.ipf.initialise(Q0, self._weigh(obs, Q0))
        n = self.config.init_refine_iterations
        for k in range(n):
            # the noise narrows from init_noise_scale to 1 over the refinement
            scale = self.config.init_noise_scale ** (1.0 - k / max(n - 1, 1))
            Q = self.ipf.predict(noise_scale=scale)
            self.ipf.update(Q, self._weigh(obs, Q))

    def _depth_step(
        self, masks: list[NDArray[np.bool_]], root: NDArray[np.float64], origin: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Floor move of the root toward the depth the silhouettes show, for one view.

        Two cues with independent errors are averaged: the floor point under
        the silhouette (exact with a good calibration, but a tilt error of
        half a degree moves it decimetres at a grazing view) and the depth at
        which the person's apparent height matches (insensitive to tilt, but
        off by the error of the given height). Each is a move along the
        camera's floor direction.
        """
        moves = []
        for cam, mask in zip(self.cameras, masks, strict=True):
            direction = floor_direction(cam)
            if direction is None or not mask.any():
                continue
            axis = direction[0]
            cues = []
            if "floor" in self.config.depth_cues:
                cues.append(float(np.dot(origin - root[:2], axis)))
            if "height" in self.config.depth_cues:
                height = self.config.apparent_height * self.model.height_m
                near = self.model.shape.hip_half_width  # the feet are under the hips
                d = apparent_height_depth(cam, mask, root, height, near)
                if d is not None:
                    cues.append(d)
            if cues:
                moves.append(np.mean(cues) * axis)
        return np.mean(moves, axis=0) if moves else np.zeros(2)

    def _heading_pull(self, heading: float) -> float:
        """Heading change (degrees) of this frame toward the axis of travel.

        Within ``heading_snap_deg`` of it, a fraction ``heading_pull`` of the
        way, once the path spans ``travel_window`` frames. Further off, the
        whole way, as soon as a shorter path shows the travel: a first frame
        that faced a two-view stroke walker 115 degrees off had cost 10 frames
        of 0.13 m error before the pull could act.
        """
        if self.config.heading_pull <= 0 or len(self._path) < 2:
            return 0.0
        path = np.array(self._path)
        full = len(self._path) == self._path.maxlen
        off = travel_axis_offset(
            path,
            heading,
            self.config.travel_min_m if full else 0.5 * self.config.travel_min_m,
            backward=self.config.walk_backward,
        )
        if off is None:
            return 0.0
        if abs(off) > self.config.heading_snap_deg:
            return off
        return self.config.heading_pull * off if full else 0.0

    def _may_initialise(self, masks: list[NDArray[np.bool_]]) -> bool:
        """Whether to run the initial grid search on this frame.

        Not while every camera sees the person cut by the image border (walking
        in): the grid would fit a partial silhouette, at full resolution since
        its height is small, which took 1.7 s instead of 0.5 s. After
        ``init_wait_frames`` such frames it goes ahead anyway (a view that
        always cuts the feet must still be tracked).
        """
        for mask, cam in zip(masks, self.cameras, strict=True):
            box = mask_box(mask)
            if box is not None and not touches_border(box, cam.size):
                return True
        self._waited += 1
        return self._waited > self.config.init_wait_frames

    def step(self, masks: list[NDArray[np.bool_]]) -> FrameEstimate | None:
        """One frame: the estimate, or None when no camera sees a person."""
        if len(masks) != len(self.cameras):
            raise ValueError(f"{len(masks)} masks for {len(self.cameras)} cameras")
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
        obs = FrameObservation.from_masks(masks, self.cameras, self.config.target_px)
        initialised = self.lost
        if self.lost:
            self._waited = 0
            self._path.clear()
            self._initialise(obs, origin)
            self.lost = False
        else:
            shift = np.zeros(self.ipf.offsets.shape[1])
            unseen = None
            if self._columns is not None:
                root = self.ipf.estimate[:3]
                lateral, unseen = lateral_shift(self.cameras, self._columns, columns, root)
                shift[:2] = lateral
                if unseen is not None and self.config.depth_gain > 0:
                    shift[:2] += self.config.depth_gain * self._depth_step(masks, root, origin)
            shift[3] = self._heading_pull(self.ipf.estimate[3])
            Q = self.ipf.predict(shift, damp_axis=unseen, damp=self.config.depth_noise_scale)
            self.ipf.update(Q, self._weigh(obs, Q))
            if self.config.leg_search:
                Q = leg_search(self.model, self.ipf.estimate)
                self.ipf.update(Q, self._weigh(obs, Q), merge=True)
            if self.config.legs_swap:
                Q = legs_exchanged(self.model, self.ipf.estimate)
                self.ipf.update(Q, self._weigh(obs, Q), merge=True)
            if self.config.ankle_search:
                Q = ankle_search(self.model, self.ipf.estimate)
                self.ipf.update(Q, self._weigh(obs, Q), merge=True)
            if self.config.refine_M > 0:
                Q = self.ipf.predict(
                    noise_scale=self.config.refine_noise_scale,
                    M=self.config.refine_M,
                    interval_factor=self.config.refine_interval_factor,
                    prior=False,
                )
                self.ipf.update(Q, self._weigh(obs, Q), merge=True)
        if self._build.pending:
            renders = self._build.renders
            chosen = self._build.observe(obs, self.ipf.estimate)
            self.likelihood_evaluations += self._build.renders - renders
            if chosen is not None:
                self.model = chosen
                self.ipf.model = chosen
        self._columns = columns
        self._path.append(self.ipf.estimate[:2].copy())
        q = self.ipf.estimate.copy()
        P = self.model.points(q)[0]
        overlap = float(obs.overlap(self.model, q[None, :])[0])
        return FrameEstimate(
            points={name: P[i] for i, name in enumerate(JOINTS)},
            dof=q,
            weight=self.ipf.best_weight,
            overlap=overlap,
            initialised=initialised,
        )


def track_sequence(
    mask_frames: Iterable[list[NDArray[np.bool_]]],
    cameras: list[Camera],
    height_m: float,
    config: TrackerConfig | None = None,
    rng: np.random.Generator | None = None,
    progress: Callable[[int], None] | None = None,
) -> list[FrameEstimate | None]:
    """Track a whole sequence; ``progress(i)`` is called after each frame's estimate.

    A lone camera is first levelled on the whole sequence
    (`floor_level.level_cameras`); each stretch's opening frames are tracked
    again backwards (`hindsight.track_frames`).
    """
    from gaitwatch.tracker.floor_level import level_cameras  # they build on this module
    from gaitwatch.tracker.hindsight import track_frames

    frames = list(mask_frames)
    cameras = level_cameras(cameras, frames, height_m, config).cameras
    tracker = SequenceTracker(cameras, height_m, config, rng)
    out: list[FrameEstimate | None] = []
    for i, est in enumerate(track_frames(tracker, frames)):
        out.append(est)
        if progress is not None:
            progress(i)
    return out
