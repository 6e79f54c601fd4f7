"""Where the person stands, from the silhouettes and the calibration: shared by the
tracker's stages, the floor levelling and the view check.

All of it is geometry of one frame: floor points under a silhouette, the
sideways shift between frames, the depth at which the person's apparent
height matches, the optical axis on the floor and the axis of travel.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.camera import Camera
from gaitwatch.tracker.likelihood import mask_box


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


def cut_at_side(masks: list[NDArray[np.bool_]], cameras: list[Camera]) -> bool:
    """Whether every camera that sees the person sees the silhouette reach its image's left
    or right edge: the body is partly out of view sideways (walking in or out of it)."""
    seen = [
        reaches_side(box, cam.size)
        for mask, cam in zip(masks, cameras, strict=True)
        if (box := mask_box(mask)) is not None
    ]
    return bool(seen) and all(seen)


def reaches_side(box: tuple[int, int, int, int], size: tuple[int, int]) -> bool:
    """Whether a silhouette's (x0, y0, x1, y1) box reaches the image's left or right edge."""
    return box[0] <= 1 or box[2] >= size[0] - 2


def whole_views(masks: list[NDArray[np.bool_]], cameras: list[Camera], min_px: int) -> int:
    """How many cameras see the person whole: at least ``min_px`` pixels, not reaching the
    image's left or right edge (a foot out of one camera's image is that camera's blind spot:
    a corner camera's cut view let a model foot fold back 0.6 m; round 11 of the decision log)."""
    n = 0
    for mask, cam in zip(masks, cameras, strict=True):
        box = mask_box(mask)
        if box is None or int(mask.sum()) < min_px:
            continue
        n += not reaches_side(box, cam.size)
    return n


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
