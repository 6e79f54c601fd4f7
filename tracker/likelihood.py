"""The paper's likelihood, w = Nc / (Ns + Nm), averaged over cameras (Saboune & Charpillet).

A `FrameObservation` holds, per camera, the silhouette at a working
resolution chosen so that the person is about ``target_px`` pixels tall
(cropping and scaling make the cost independent of the camera's resolution)
and the camera scaled to match. `FrameObservation.weights` renders a batch
of configurations and returns their weights.

    Nc  common pixels of the silhouette and the model's projection
    Ns  silhouette pixels outside the model
    Nm  model pixels outside the silhouette
    w_i = Nc / (Ns + Nm)          (camera i; Ns + Nm = 0 counts as 1)
    w   = (1 / c) sum_i w_i       (c cameras)

*Screen coarse, score fine* (``screen_px``): a large batch is weighed first
against the same silhouettes at a coarser resolution, and only its
``screen_keep`` heaviest again at the working one; the others weigh 0, so the
selection, the weights and the estimate are the working resolution's alone.

Recommended use::

    obs = FrameObservation.from_masks(masks, cameras)
    W = obs.weights(model, Q)      # (N,)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.body_model import BodyModel
from gaitwatch.tracker.camera import Camera
from gaitwatch.tracker.render import PackedSilhouette, PackedViews, weigh_counts

#: A batch's segments as `BodyModel.capsule_points` gives them: P (N, K, 3), ia, ib, rA, rB.
Segments = tuple[
    NDArray[np.float64],
    NDArray[np.intp],
    NDArray[np.intp],
    NDArray[np.float64],
    NDArray[np.float64],
]


def paper_weight(
    nc: NDArray[np.int64], ns: NDArray[np.int64], nm: NDArray[np.int64]
) -> NDArray[np.float64]:
    """w = Nc / (Ns + Nm); a perfect match (Ns + Nm = 0) divides by 1."""
    return nc / np.maximum(ns + nm, 1).astype(np.float64)


def overlap_score(w: NDArray[np.float64] | float) -> NDArray[np.float64] | float:
    """The weight as a 0..1 overlap, Nc / (Nc + Ns + Nm) = w / (1 + w), for reports."""
    return np.asarray(w) / (1.0 + np.asarray(w))


def mask_box(mask: NDArray[np.bool_]) -> tuple[int, int, int, int] | None:
    """(x0, y0, x1, y1) inclusive box of a mask's pixels, None when empty."""
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(mask.any(axis=0))
    return int(cols[0]), int(rows[0]), int(cols[-1]), int(rows[-1])


#: Only a batch of more than this many times ``screen_keep`` particles is screened: weighing
#: at half the height costs about three quarters of the working resolution's time a particle
#: (docs/tracker-decisions.md, speed round 4), so a smaller batch would save nothing (the
#: refinement's 972 against the IPF layer's 6561 and the initial grid's 15552).
SCREEN_MIN_FACTOR = 4


@dataclass
class CameraObservation:
    """One camera's silhouette at working resolution, with the camera scaled to it."""

    camera: Camera
    scale: float
    silhouette: PackedSilhouette
    mask: NDArray[np.bool_]


@dataclass
class FrameObservation:
    """The silhouettes of one frame from every camera."""

    views: list[CameraObservation]
    # the same silhouettes at a coarser resolution, which screens large batches (`weights`)
    coarse: FrameObservation | None = None
    screen_keep: int = 0  # particles of a screened batch weighed again at this resolution
    # the views as the fused kernel takes them, packed on first use (views must not change after)
    _packed: PackedViews | None = field(default=None, init=False, repr=False, compare=False)
    # the cameras that see the person and their views (`_seeing`), found on first use
    _seen: tuple[list[int], FrameObservation | None] | None = field(
        default=None, init=False, repr=False, compare=False
    )

    @property
    def packed(self) -> PackedViews:
        """The views' cameras and silhouettes in the arrays `render.weigh_counts` takes."""
        if self._packed is None:
            self._packed = PackedViews.of([(v.camera, v.silhouette) for v in self.views])
        return self._packed

    @classmethod
    def from_masks(
        cls,
        masks: list[NDArray[np.bool_]],
        cameras: list[Camera],
        target_px: float = 96.0,
        margin: float = 0.5,
        *,
        screen_px: float | None = None,
        screen_keep: int = 0,
    ) -> FrameObservation:
        """Scale each full-resolution mask so the person is about ``target_px`` tall.

        Masks must have the size of their camera; a mask with no pixel is kept
        (its camera then only penalises model pixels: Nc = 0). With ``screen_px``
        (below ``target_px``) the masks are also scaled so the person is about that
        tall, and batches of more than `SCREEN_MIN_FACTOR` x ``screen_keep``
        particles are screened there (`weights`); where no camera comes out smaller
        than at ``target_px`` (a person already small) nothing is screened.
        """
        if len(masks) != len(cameras):
            raise ValueError(f"{len(masks)} masks for {len(cameras)} cameras")
        obs = cls._scaled(masks, cameras, target_px, margin)
        if screen_px is None:
            return obs
        if not 0 < screen_px < target_px:
            raise ValueError(
                f"screen_px={screen_px}: expected a height in pixels above 0 and below "
                f"target_px={target_px}, or None to weigh every particle at target_px"
            )
        if screen_keep < 1:
            raise ValueError(f"screen_keep={screen_keep}: keep at least one particle to weigh")
        coarse = cls._scaled(masks, cameras, screen_px, margin)
        if all(c.scale >= v.scale for c, v in zip(coarse.views, obs.views, strict=True)):
            return obs
        obs.coarse = coarse
        obs.screen_keep = int(screen_keep)
        return obs

    @classmethod
    def _scaled(
        cls,
        masks: list[NDArray[np.bool_]],
        cameras: list[Camera],
        target_px: float,
        margin: float,
    ) -> FrameObservation:
        """The views with each mask scaled so the person is about ``target_px`` tall."""
        views = []
        for mask, cam in zip(masks, cameras, strict=True):
            mask = np.asarray(mask, dtype=bool)
            if mask.shape != (cam.size[1], cam.size[0]):
                raise ValueError(
                    f"camera {cam.name!r}: mask is {mask.shape[1]}x{mask.shape[0]}, "
                    f"calibration says {cam.size[0]}x{cam.size[1]}"
                )
            box = mask_box(mask)
            height = (box[3] - box[1] + 1) if box else cam.size[1] / 3
            scale = float(min(1.0, target_px / max(height, 1.0)))
            wcam = cam.scaled(scale)
            if scale < 1.0:
                small = cv2.resize(
                    mask.astype(np.uint8) * 255, wcam.size, interpolation=cv2.INTER_AREA
                )
                wmask = small >= 128
            else:
                wmask = mask
            views.append(CameraObservation(wcam, scale, PackedSilhouette(wmask, margin), wmask))
        return cls(views)

    def unscreened(self) -> FrameObservation:
        """These views without the coarse screen: every particle weighed at this resolution."""
        if self.coarse is None:
            return self
        obs = FrameObservation(self.views)
        obs._packed = self.packed
        return obs

    def counts(
        self, model: BodyModel, Q: NDArray[np.float64]
    ) -> list[tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]]:
        """(Nc, Ns, Nm) per camera for configurations (N, 31), in one compiled call."""
        return self._counts(model.capsule_points(Q))

    def _counts(
        self, segments: Segments
    ) -> list[tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]]:
        """`counts` of segments as `BodyModel.capsule_points` gives them."""
        packed = self.packed
        nc, nm = weigh_counts(packed, *segments)
        return [(nc[v], packed.areas[v] - nc[v], nm[v]) for v in range(len(self.views))]

    def _weights(self, segments: Segments) -> NDArray[np.float64]:
        # A camera whose silhouette is empty has Nc = 0 for every configuration, so its
        # weight is 0 whatever is drawn there, and it is not drawn: an empty silhouette
        # observes its whole image, the costliest view of all (the bench's two-camera walk
        # tracked in 7.7 s instead of 14.9, `gaitwatch bench --setup two`). Its zero still
        # counts in the mean, bit for bit as if it had been weighed (adding 0.0 is exact).
        index, seeing = self._seeing()
        per_cam = [np.zeros(segments[0].shape[0])] * len(self.views)
        if index:
            for v, c in zip(index, seeing._counts(segments), strict=True):
                per_cam[v] = paper_weight(*c)
        return np.mean(per_cam, axis=0)

    def _seeing(self) -> tuple[list[int], FrameObservation]:
        """The indices of the views whose silhouette holds a pixel, and those views (this
        observation itself when every one does)."""
        if self._seen is None:
            index = [v for v, view in enumerate(self.views) if view.silhouette.area]
            some = len(index) < len(self.views)
            self._seen = (index, FrameObservation([self.views[v] for v in index]) if some else None)
        index, sub = self._seen
        return index, self if sub is None else sub

    def weights(self, model: BodyModel, Q: NDArray[np.float64]) -> NDArray[np.float64]:
        """The paper's weight of each configuration (N, 31) -> (N,), mean over cameras.

        A screened batch (`from_masks`' ``screen_px``, more than `SCREEN_MIN_FACTOR`
        x ``screen_keep`` particles) is weighed at the coarse resolution first; its
        ``screen_keep`` heaviest there get their weight at this resolution, bit for
        bit what they would get unscreened, and the others 0.
        """
        segments = model.capsule_points(Q)
        N = segments[0].shape[0]
        keep = self.screen_keep
        if self.coarse is None or N <= SCREEN_MIN_FACTOR * keep:
            return self._weights(segments)
        rough = self.coarse._weights(segments)
        best = np.sort(np.argpartition(-rough, keep - 1)[:keep])
        P, ia, ib, rA, rB = segments
        W = np.zeros(N)
        W[best] = self._weights((P[best], ia, ib, rA, rB))
        return W

    def overlap(self, model: BodyModel, Q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Mean over cameras of Nc / (Nc + Ns + Nm), in 0..1, for configurations (N, 31)."""
        per_cam = []
        for nc, ns, nm in self.counts(model, Q):
            per_cam.append(nc / np.maximum(nc + ns + nm, 1))
        return np.mean(per_cam, axis=0)
