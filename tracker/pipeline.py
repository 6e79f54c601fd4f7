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

Recommended use::

    tracker = SequenceTracker(cameras, height_m=1.72, rng=np.random.default_rng(0))
    for masks in frames:
        est = tracker.step(masks)   # FrameEstimate | None
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.body_model import BodyModel
from gaitwatch.tracker.camera import Camera
from gaitwatch.tracker.ipf import IntervalParticleFilter, IPFConfig, initial_grid
from gaitwatch.tracker.joints import JOINTS
from gaitwatch.tracker.likelihood import FrameObservation, mask_box


@dataclass(frozen=True)
class TrackerConfig:
    """Everything the tracker can be tuned by; the IPF defaults are the paper's."""

    ipf: IPFConfig = field(default_factory=IPFConfig)
    target_px: float = 96.0  # person height in pixels at the working resolution
    min_person_px: int = 150  # silhouette area (full resolution) below which nobody is seen
    init_refine_iterations: int = 10  # IPF iterations on the first frame after the grid search
    init_noise_scale: float = 3.0  # wider noise on R during those iterations
    depth_gain: float = 0.1  # pull of an unseen depth toward the silhouette's floor point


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
    origin: NDArray[np.float64] | None = None,
    depth_gain: float = 0.0,
    near_foot_offset: float = 0.0,
) -> NDArray[np.float64]:
    """Floor displacement (dx, dy) of a point ``at`` (3,) from its silhouettes' sideways motion.

    Each camera sees only motion across its image: a column shift du at depth
    Z is a move of du Z / fx along the camera's horizontal axis e. Every camera
    gives one equation e . s = du Z / fx; least squares combines them (two
    cameras 90 degrees apart fix both components, one camera only the lateral
    one). Along a floor direction no camera sees sideways (the depth of a
    single view), the point is instead pulled by ``depth_gain`` of the way
    toward ``origin``, the floor point under the silhouette: that keeps a
    single view's depth from drifting, without trusting one frame's noisy foot.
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
        return np.zeros(2)
    A, b = np.array(rows), np.array(rhs)
    s, _, rank, _ = np.linalg.lstsq(A, b, rcond=None)  # minimum-norm: no motion along unseen axes
    if rank < 2 and origin is not None and depth_gain > 0:
        n = np.array([-A[0, 1], A[0, 0]])  # the floor direction no camera sees sideways
        # orient n away from the first seeing camera
        cam = cameras[[u is not None for u in current].index(True)]
        if np.dot(at[:2] - cam.center[:2], n) < 0:
            n = -n
        target = float(np.dot(origin - at[:2], n)) + near_foot_offset
        s = s + depth_gain * target * n
    return s


def body_origin(
    masks: list[NDArray[np.bool_]], cameras: list[Camera]
) -> NDArray[np.float64] | None:
    """Floor point (x, y) under the person, the mean over cameras that see one; None if none."""
    pts = []
    for mask, cam in zip(masks, cameras, strict=True):
        box = mask_box(mask)
        if box is None:
            continue
        cols = np.flatnonzero(mask.any(axis=0))
        counts = mask[:, cols].sum(axis=0)
        u = float(np.average(cols, weights=counts))
        p = cam.floor_point(np.array([u, float(box[3])]))
        if np.all(np.isfinite(p)):
            pts.append(p[:2])
    if not pts:
        return None
    return np.mean(pts, axis=0)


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
        self.lost = True
        self.likelihood_evaluations = 0

    def _weigh(self, obs: FrameObservation, Q: NDArray[np.float64]) -> NDArray[np.float64]:
        self.likelihood_evaluations += Q.shape[0]
        return obs.weights(self.model, Q)

    def _initialise(self, obs: FrameObservation, origin: NDArray[np.float64]) -> None:
        Q0 = initial_grid(self.model, origin)
        self.ipf.initialise(Q0, self._weigh(obs, Q0))
        n = self.config.init_refine_iterations
        for k in range(n):
            # the noise narrows from init_noise_scale to 1 over the refinement
            scale = self.config.init_noise_scale ** (1.0 - k / max(n - 1, 1))
            Q = self.ipf.predict(noise_scale=scale)
            self.ipf.update(Q, self._weigh(obs, Q))

    def step(self, masks: list[NDArray[np.bool_]]) -> FrameEstimate | None:
        """One frame: the estimate, or None when no camera sees a person."""
        if len(masks) != len(self.cameras):
            raise ValueError(f"{len(masks)} masks for {len(self.cameras)} cameras")
        masks = [np.asarray(m, dtype=bool) for m in masks]
        if max(int(m.sum()) for m in masks) < self.config.min_person_px:
            self.lost = True
            return None
        origin = body_origin(masks, self.cameras)
        if origin is None:
            self.lost = True
            return None
        obs = FrameObservation.from_masks(masks, self.cameras, self.config.target_px)
        columns = silhouette_columns(masks)
        initialised = self.lost
        if self.lost:
            self._initialise(obs, origin)
            self.lost = False
        else:
            shift = np.zeros(self.ipf.offsets.shape[1])
            if self._columns is not None:
                root = self.ipf.estimate[:3]
                shift[:2] = lateral_shift(
                    self.cameras, self._columns, columns, root, origin, self.config.depth_gain
                )
            Q = self.ipf.predict(shift)
            self.ipf.update(Q, self._weigh(obs, Q))
        self._columns = columns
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
    """Track a whole sequence; ``progress(i)`` is called after each frame."""
    tracker = SequenceTracker(cameras, height_m, config, rng)
    out: list[FrameEstimate | None] = []
    for i, masks in enumerate(mask_frames):
        out.append(tracker.step(masks))
        if progress is not None:
            progress(i)
    return out
