"""Whether the cameras see the person at one place: videos given out of the calibration's order.

`analyze` pairs its videos with the calibration's camera tables by order.
Given the other way round, each silhouette is read through the other
camera's pose and the tracker fits nonsense, with no error to say why. Each
camera's floor point under its silhouette (`geometry.floor_points`) tells:
on three two-view mocap scenes, in the right order the two cameras' points
lay a median 0.18-0.27 m apart (the silhouette's lowest row is the foot
nearest that camera), exchanged 1.36-1.43 m. Cameras placed as mirror images
of each other about the walkway put an exchanged person at mirror-image
points, 2|x| apart: a walk through the views shows it, a person who stays
where the mirror meets the walkway does not, and the check then says nothing.

Recommended use::

    check = ViewAgreement(cameras)
    for masks in frames:
        check.observe(masks)
    apart = check.median_apart_m()   # None: too few frames with everyone seen whole
    if apart is not None and apart > VIEWS_APART_M: ...
"""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.camera import Camera
from gaitwatch.tracker.geometry import floor_points, touches_border
from gaitwatch.tracker.likelihood import mask_box

# Between the 0.27 m of cameras in order and the 1.36 m of two exchanged.
VIEWS_APART_M = 0.75
MIN_FRAMES = 10  # fewer frames with the person whole in every view tell nothing
MAX_FRAMES = 200  # enough for a median; later frames are not looked at


class ViewAgreement:
    """The distance between the cameras' floor points under the person, frame by frame."""

    def __init__(self, cameras: list[Camera], min_person_px: int = 150) -> None:
        self.cameras = list(cameras)
        self.min_person_px = min_person_px
        self.apart: list[float] = []

    def observe(self, masks: list[NDArray[np.bool_]] | None) -> None:
        """Take one frame (None: unreadable); only frames where every camera sees a whole person."""
        if masks is None or len(self.cameras) < 2 or len(self.apart) >= MAX_FRAMES:
            return
        for mask, cam in zip(masks, self.cameras, strict=True):
            box = mask_box(mask)
            if box is None or touches_border(box, cam.size) or mask.sum() < self.min_person_px:
                return
        points = floor_points(masks, self.cameras)
        if any(p is None for p in points):
            return
        self.apart.append(
            max(float(np.linalg.norm(a - b)) for a, b in itertools.combinations(points, 2))  # type: ignore[operator]
        )

    def median_apart_m(self) -> float | None:
        """Median over the frames seen of the largest distance between two cameras' points."""
        if len(self.apart) < MIN_FRAMES:
            return None
        return float(np.median(self.apart))
