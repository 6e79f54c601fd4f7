"""Where the floor meets the silhouettes: a single camera's tilt error, measured and undone.

A calibration's tilt is its least certain angle (a checkerboard on the floor
seen at a grazing angle), and a side view is the most sensitive to it: half
a degree moves the whole image about 6 rows at 640x480, and the grounded
model, whose feet must stand on the floor, can only follow those rows by
moving some 10 cm in depth. The person's apparent height, which the tilt
hardly changes, tells the depth instead; at that depth the near foot should
meet the floor on the silhouette's lowest row. What is left is the tilt
error, in rows (`floor_row_offset`).

One frame's offset swings by a few rows with the gait phase (which foot is
lowest, heel or toe), so `camera_row_offset` takes the median over a whole
walk, and `level_cameras` shifts the camera's rows by it before tracking.
Over six mocap trials x six seeds seen side-on with a perturbed calibration
(0.5 degrees, 10 mm), lower-body error 0.081 -> 0.075 m (Parkinson walker
0.096 -> 0.073 m; the scenes' true calibration gives 0.069 m). It is for one
camera only: with two the views fix the depth between them, and shifting
each by its own offset made them worse (0.0495 -> 0.0521 m).

Recommended use::

    offset = camera_row_offset(masks, camera, height_m=1.72, near_foot_m=0.084)
    cameras = level_cameras(cameras, mask_frames, height_m=1.72).cameras
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.body_model import BodyModel
from gaitwatch.tracker.camera import Camera
from gaitwatch.tracker.config import TrackerConfig
from gaitwatch.tracker.geometry import apparent_height_depth, body_origin, floor_direction
from gaitwatch.tracker.likelihood import mask_box

# frames with a whole silhouette below which no offset is claimed: a few
# frames of one gait phase are off by up to 4 rows
MIN_LEVEL_FRAMES = 10


def near_foot_m(height_m: float) -> float:
    """How far nearer the camera than the root the near foot stands: a hip half-width
    (the feet are under the hips)."""
    return BodyModel(height_m).shape.hip_half_width


def rows_to_tilt_deg(camera: Camera, rows: float) -> float:
    """The tilt error, in degrees, that moves the image by ``rows``."""
    return float(np.degrees(np.arctan2(rows, camera.K[1, 1])))


def floor_row_offset(
    camera: Camera,
    mask: NDArray[np.bool_],
    at: NDArray[np.float64],
    height_m: float,
    near_foot_m: float = 0.0,
) -> float | None:
    """Rows from where the floor should meet the silhouette to its lowest row (> 0: lower).

    The person stands at the depth their apparent height gives
    (`apparent_height_depth`, which a camera's tilt hardly changes); their
    near foot, ``near_foot_m`` toward the camera, meets the floor there. If
    the calibration's tilt is off, the silhouette's lowest row is off by the
    same rows at every frame. ``at`` need only be roughly where the person
    is: its depth error is what the apparent height takes out. None when the
    silhouette is cut by the border.
    """
    d = apparent_height_depth(camera, mask, at, height_m, near_foot_m)
    box = mask_box(mask)
    direction = floor_direction(camera)
    if d is None or box is None or direction is None:
        return None
    foot = np.array([at[0], at[1], 0.0]) + (d - near_foot_m) * np.append(direction[0], 0.0)
    v = float(camera.project(foot[None, :])[0, 1])
    return float(box[3]) + 0.5 - v


def frame_row_offset(
    mask: NDArray[np.bool_],
    camera: Camera,
    height_m: float,
    near_foot_m: float,
    min_person_px: int = 150,
) -> float | None:
    """One frame's `floor_row_offset`, the person standing at the floor point under the
    silhouette (`pipeline.body_origin`); None with nobody (fewer than ``min_person_px``
    pixels) or a person cut by the border."""
    if int(np.count_nonzero(mask)) < min_person_px:
        return None
    origin = body_origin([mask], [camera])
    if origin is None:
        return None
    at = np.array([origin[0], origin[1], 0.0])
    return floor_row_offset(camera, mask, at, height_m, near_foot_m)


def camera_row_offset(
    masks: Iterable[NDArray[np.bool_]],
    camera: Camera,
    height_m: float,
    near_foot_m: float,
    *,
    min_person_px: int = 150,
    max_frames: int | None = None,
) -> tuple[float, int] | None:
    """The median `frame_row_offset` over a walk seen by one camera, and its frame count.

    Reads masks until ``max_frames`` of them have given an offset. None with
    fewer than `MIN_LEVEL_FRAMES` usable frames.
    """
    offsets: list[float] = []
    for mask in masks:
        off = frame_row_offset(mask, camera, height_m, near_foot_m, min_person_px)
        if off is not None:
            offsets.append(off)
            if max_frames is not None and len(offsets) >= max_frames:
                break
    if len(offsets) < MIN_LEVEL_FRAMES:
        return None
    return float(np.median(offsets)), len(offsets)


@dataclass(frozen=True)
class Levelling:
    """What `level_cameras` measured and did.

    ``offset_rows`` is the lone camera's measured offset (None: not measured:
    several cameras, the option off, or too few whole frames); ``applied``
    whether the cameras were shifted by it. An offset beyond `MAX_LEVEL_DEG`
    of tilt is not applied: no calibration that passed `calibrate check` is
    that far off, so feet hidden by furniture or a wrong height are likelier.
    """

    cameras: list[Camera]
    offset_rows: float | None = None
    tilt_deg: float | None = None
    applied: bool = False


#: Offsets worth more tilt than this are reported, not applied.
MAX_LEVEL_DEG = 2.0
#: A tilt error above this (half a degree is 6 rows at 640x480) is worth a new floor pose.
TILT_WARN_DEG = 0.5


def level_cameras(
    cameras: list[Camera],
    mask_frames: Iterable[list[NDArray[np.bool_]] | None],
    height_m: float,
    config: TrackerConfig | None = None,
) -> Levelling:
    """The cameras to track with: a lone camera shifted by its walk's `camera_row_offset`.

    Only a lone camera is levelled, and only with ``config.floor_level``;
    ``mask_frames`` holds one list of masks per frame (None for a frame that
    could not be segmented). The person's height is the tracker's apparent
    height, and the near foot is `near_foot_m` toward the camera.
    """
    config = config or TrackerConfig()
    if len(cameras) != 1 or not config.floor_level:
        return Levelling(list(cameras))
    found = camera_row_offset(
        (m[0] for m in mask_frames if m is not None),
        cameras[0],
        config.apparent_height * height_m,
        near_foot_m(height_m),
        min_person_px=config.min_person_px,
        max_frames=config.floor_level_frames,
    )
    if found is None:
        return Levelling(list(cameras))
    offset, _ = found
    tilt = rows_to_tilt_deg(cameras[0], offset)
    if abs(tilt) > MAX_LEVEL_DEG:
        return Levelling(list(cameras), offset, tilt, applied=False)
    return Levelling([cameras[0].shifted_rows(offset)], offset, tilt, applied=True)
