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
    # the views as the fused kernel takes them, packed on first use (views must not change after)
    _packed: PackedViews | None = field(default=None, init=False, repr=False, compare=False)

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
    ) -> FrameObservation:
        """Scale each full-resolution mask so the person is about ``target_px`` tall.

        Masks must have the size of their camera; a mask with no pixel is kept
        (its camera then only penalises model pixels: Nc = 0).
        """
        if len(masks) != len(cameras):
            raise ValueError(f"{len(masks)} masks for {len(cameras)} cameras")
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

    def counts(
        self, model: BodyModel, Q: NDArray[np.float64]
    ) -> list[tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]]:
        """(Nc, Ns, Nm) per camera for configurations (N, 31), in one compiled call."""
        packed = self.packed
        nc, nm = weigh_counts(packed, *model.capsule_points(Q))
        return [(nc[v], packed.areas[v] - nc[v], nm[v]) for v in range(len(self.views))]

    def weights(self, model: BodyModel, Q: NDArray[np.float64]) -> NDArray[np.float64]:
        """The paper's weight of each configuration (N, 31) -> (N,), mean over cameras."""
        per_cam = [paper_weight(*c) for c in self.counts(model, Q)]
        return np.mean(per_cam, axis=0)

    def overlap(self, model: BodyModel, Q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Mean over cameras of Nc / (Nc + Ns + Nm), in 0..1, for configurations (N, 31)."""
        per_cam = []
        for nc, ns, nm in self.counts(model, Q):
            per_cam.append(nc / np.maximum(nc + ns + nm, 1))
        return np.mean(per_cam, axis=0)
