"""A camera's pose above the floor, and its focal length, from a person of known height walking.

No board: the walker is the calibration object (Lv, Zhao & Nevatia, "Camera
calibration from video of a walking human", IEEE PAMI 28(9), 2006;
Krahnstoever & Mendonca, "Bayesian autocalibration for surveillance", ICCV
2005). Each frame's silhouette gives a head-top pixel (its top) and a foot
pixel (its bottom). The lines through them are images of vertical lines, so
they meet at the vertical vanishing point V; with the principal point at the
image centre and square pixels, V fixes the pitch and roll once the focal
length f is known (world up in camera coordinates is ``K^-1 V``). The camera's
height then follows from the person's height, and f from how their image
shrinks with depth, which is why a walk parallel to the image plane cannot
tell f (f and the depth scale together) and one straight at the camera
cannot tell V (every line is the same line).

Model of one frame (world: metres, z up, floor z = 0):

- the person stands on floor point B; the head top is at ``B + k_top H e_z``
  (`HEAD_TOP_FRACTION`: the walking head top is a little under standing
  height);
- the silhouette's lowest pixel is the floor point nearest the camera of the
  two feet: ``B - delta n``, n the horizontal unit ray from the camera to B.
  That point lies in the vertical plane through the camera and B, so it is on
  the image of B's vertical line and V is untouched by it; ``delta`` grows as
  the walk turns toward the camera (the leading toe, the trailing heel),
  `near_edge_m`.

B is the foot pixel's floor point moved back by delta, so the unknowns are
f, pitch, roll and the camera height alone; least squares on the head-top
reprojection (a robust loss: a raised arm, a segmentation slip) refines a
start found by trying focal lengths over a grid.

What the points are read from, since a square-on side view tells the tilt
only by how the head-foot lines converge (a pixel of lean at the image's
side is most of a degree): the head's column is the centre of the
silhouette's top rows (`HEAD_BAND`), its top read along the fitted camera's
own verticals (`VERTICAL_PASSES`); the body's centroid is moved to the image
of its axis (`body_centres`: the near side looks larger); and head and foot
points are averaged over one step (`step_frames`, `smooth_over`), so the
swinging limbs' lean averages out.

The uncertainty is the spread of a block bootstrap over frames, the stated
height's share, and the walker model's own (`_model`: how far the camera
moves when the near edge, the head-top height or the lines' lean across the
image are off by what they were measured to vary on rendered walks), which
every frame shares and no resampling shows.

World frame of the result (spec section 2): z up, floor z = 0, x along the
direction of travel, the origin on the walked line at the point nearest the
camera.

Recommended use::

    from gaitwatch.tracker.walker_calibration import calibrate_walker
    res = calibrate_walker(masks, (640, 480), height_m=1.72)
    if res.refusal is None:
        res.camera, res.height_m, res.sigma["height_m"]
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace

import cv2
import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.camera import Camera

Array = NDArray[np.float64]

#: Median walking head-top height over standing height: 1.700 m for a 1.72 m
#: walker (`scripts/eval_walker_calibration.py --model`, normative walk).
HEAD_TOP_FRACTION = 0.988
#: The lowest image point's distance nearer the camera than the body's vertical
#: axis, over the height: seen side-on (walk across the view) and along the
#: walk (`scripts/eval_walker_calibration.py --model`: 0.096 m side-on, 0.199 m
#: at 60 degrees, for 1.72 m).
NEAR_EDGE_ACROSS = 0.056
NEAR_EDGE_ALONG = 0.125

#: Top share of the silhouette's rows whose pixels' mean is the head's centre across: the head
#: and hair alone, which neither arms nor legs reach. Its column is steadier than the hull's top
#: corner (hair and head turn with the view): off the true head vertical by 0.3-1.2 px (sd)
#: against 1.1-2.3 px for the top corner on eight rendered side views
#: (`scripts/eval_walker_calibration.py`, tuning seeds; docs/tracker-decisions.md).
HEAD_BAND = 0.08
#: Passes that read the head top again along the fitted camera's own verticals.
VERTICAL_PASSES = 2
#: The walker model's own uncertainty, which enters the calibration's sigma (`_model`): the
#: lowest point's near edge read 0.108-0.147 H against the model's 0.094-0.110 H on twelve
#: oblique rendered walks; the head top 0.984-0.990 H; and the head-foot lines lean, across
#: the image, up to 1 px per 100 px from the centre off the true verticals on rendered side
#: views (the body's near side looks the larger). `scripts/eval_walker_calibration.py`,
#: tuning seeds; docs/tracker-decisions.md.
#: How much nearer the camera than the body's axis its silhouette's centroid lies
#: (`body_centres`): on 24 rendered walks (tuning seeds 0, 10, 20, focal given) 0 left the
#: camera 4.2 cm low on average (rms 4.9 cm); 0.01 m read rms 3.0, 0.015 m 2.8, 0.02 m 3.3 cm.
CENTROID_NEAR_M = 0.015
MODEL_EDGE_REL = 0.3
MODEL_TOP_REL = 0.003
MODEL_RAMP_PX = 1.0
#: The trunk's forward lean (`_Problem.residuals`, radians) when the focal length is
#: estimated: along an oblique walk a lean and the focal length move the head alike, so one
#: walk cannot tell both. Upright (0), the cameras tilted 18-25 degrees read the focal length
#: +4.6 % long on average (rms 4.9 %, 6 walks of the tuning seeds 0, 10, 20), 0.015: +2.7 %
#: (rms 3.2 %); held out (seeds 40, 50, 60) rms 4.8 -> 3.2 %, no walk accepted more than 3 %
#: off (`scripts/ab_walker_calibration.py`; docs/tracker-decisions.md). With
#: the focal length given the lean is fitted (`WalkerCalibration.lean_rad`): -0.010..0.058 on
#: 24 walks of the tuning seeds, median 0.013, sd 0.015; median 0.025 on the 9 oblique walks
#: under cameras tilted 10 degrees or more (`scripts/eval_walker_calibration.py --seeds 0 10 20
#: --give-focal`, its lean column). `MODEL_LEAN_RAD` is its spread, one walker to the next,
#: which enters the estimated focal length's sigma.
WALK_LEAN_RAD = 0.015
MODEL_LEAN_RAD = 0.015

#: Hip height over standing height, the pivot of a stooped walker's trunk (Winter 2009,
#: fig. 4.1: the greater trochanter at 0.53 H).
HIP_FRACTION = 0.53

MIN_FRAMES = 12  # whole silhouettes needed; fewer is too few gait phases to average
MIN_PERSON_PX = 40  # a silhouette shorter than this (rows) is too far to measure
MIN_TRAVEL = 0.6  # image travel across the vertical, in person heights, below: too short
MAX_FOCAL_REL_SIGMA = 0.03  # focal uncertainty above this: the walk cannot tell the focal length
HFOV_GRID_DEG = (25.0, 120.0)  # focal lengths tried for the start, as horizontal fields of view
#: An estimated field of view outside this is no camera's: the fit ran off (a walk seen
#: end-on read 0.4 degrees, focal +19000 %, with a bootstrap spread of 0.1 %)
HFOV_SANE_DEG = (10.0, 160.0)


@dataclass(frozen=True)
class Outlines:
    """What is kept of each whole silhouette: its convex hull and centroid, and the cut counts.

    Attributes
    ----------
    hulls : list of (K, 2) ndarrays
        Convex hull corners, pixel coordinates (x right, y down).
    centroids : (N, 2) ndarray
        Pixel centroid of each silhouette.
    frames : (N,) int ndarray
        Position of each in the masks given.
    cut_top, cut_bottom, cut_side, seen : int
        Frames with a person cut by the top, bottom or a side border; all frames with one.
    walks : (N,) int ndarray or None
        Which walk each silhouette belongs to, for outlines pooled over several
        walks (`pool_outlines`); None: one walk.
    heads : (N, 2) ndarray or None
        Pixel centre of each silhouette's top `HEAD_BAND` of rows (the head);
        None: not read (the hull's top corner stands in).
    """

    hulls: list[Array]
    centroids: Array
    frames: NDArray[np.int64]
    cut_top: int = 0
    cut_bottom: int = 0
    cut_side: int = 0
    seen: int = 0
    walks: NDArray[np.int64] | None = None
    heads: Array | None = None


def pool_outlines(walks: Sequence[Outlines]) -> Outlines:
    """The outlines of several walks of the same camera as one set, each silhouette labelled
    with its walk (each walk gets its own direction of travel in the fit: a walk back leans
    and leads the other way)."""
    if not walks:
        raise ValueError("no walks to pool")
    labels = [np.full(len(o.hulls), k, np.int64) for k, o in enumerate(walks)]
    heads = None
    if all(o.heads is not None for o in walks):
        heads = np.concatenate([np.asarray(o.heads).reshape(-1, 2) for o in walks])
    return Outlines(
        [h for o in walks for h in o.hulls],
        np.concatenate([o.centroids.reshape(-1, 2) for o in walks]),
        np.concatenate([o.frames for o in walks]),
        sum(o.cut_top for o in walks), sum(o.cut_bottom for o in walks),
        sum(o.cut_side for o in walks), sum(o.seen for o in walks),
        np.concatenate(labels), heads,
    )  # fmt: skip


@dataclass(frozen=True)
class WalkerCalibration:
    """What `calibrate_walker` found.

    Attributes
    ----------
    camera : Camera or None
        The camera in the floor frame; None when refused.
    refusal : str or None
        Why the walk cannot calibrate, with what to do instead.
    height_m, pitch_deg, roll_deg, focal_px : float
        Camera height above the floor, tilt below the horizontal, roll (the
        image rows against the horizontal, `pose_angles`), focal length.
    sigma : dict[str, float]
        One standard deviation of each of those four, same keys.
    focal_given : bool
        The focal length was given, not estimated.
    frames_used : int
        Silhouettes that entered the fit.
    residual_px : float
        Median head-top reprojection error.
    walk_angle_deg : float
        Angle between the direction of travel and the image plane (0: across
        the view, 90: straight at or away from the camera).
    lean_rad : float
        The trunk's forward lean about the hips: fitted with the focal length
        given, `WALK_LEAN_RAD` when it is estimated.
    feet_cut : bool
        Refused because the image's bottom cuts the walker
        (`gaitwatch.tracker.walker_cut` can calibrate such a walk).
    method : str
        How the camera height was found: "head-foot lines", or "body model" (the feet cut:
        `gaitwatch.tracker.walker_cut`).
    focal_source : str
        "given", "estimated", or "assumed" (a typical phone's field of view, the feet cut).
    detail : str
        How the body model found the height (the feet cut), in words; "" otherwise.
    sigma_shared : dict[str, float]
        The part of ``sigma`` (same keys) that every walk seen by this camera shares, so that
        combining walks does not shrink it (`gaitwatch.tracker.walker_cut.combine_walks`):
        the body model's edge, the stated height, an assumed focal length, the lean; empty
        for the head-foot lines (their walks are pooled, not combined).
    """

    camera: Camera | None
    refusal: str | None
    height_m: float = float("nan")
    pitch_deg: float = float("nan")
    roll_deg: float = float("nan")
    focal_px: float = float("nan")
    sigma: dict[str, float] = field(default_factory=dict)
    focal_given: bool = False
    frames_used: int = 0
    residual_px: float = float("nan")
    walk_angle_deg: float = float("nan")
    lean_rad: float = float("nan")
    feet_cut: bool = False
    method: str = "head-foot lines"
    focal_source: str = ""
    detail: str = ""
    sigma_shared: dict[str, float] = field(default_factory=dict)


# ---------------------------------------------------------------- silhouette ends


def silhouette_outlines(
    masks: Iterable[NDArray[np.bool_] | None],
    size: tuple[int, int] | None = None,
    keep_cut_bottom: bool = False,
) -> Outlines:
    """The convex hull and centroid of the largest blob of each mask.

    A frame is dropped when it has no blob of `MIN_PERSON_PX` rows or when the
    blob touches the image border (the person is cut); the counts of cut
    frames say which border. Masks are read one at a time (a generator keeps
    one frame in memory); a mask whose shape is not ``size`` (width, height)
    is a ValueError. The hull keeps every extreme point, so the head top and
    the feet can be read along any image direction later (`ends_along`); the
    head's centre across is kept too (`HEAD_BAND`). ``keep_cut_bottom`` keeps the frames cut
    by the bottom border alone too (counted in ``cut_bottom`` all the same): their head and
    axis still tell the camera's verticals (`gaitwatch.tracker.walker_cut`).
    """
    hulls, cents, idx, heads = [], [], [], []
    cut_top = cut_bottom = cut_side = seen = 0
    for i, mask in enumerate(masks):
        if mask is None:
            continue
        m = np.asarray(mask).astype(np.uint8)
        if size is not None and m.shape != (size[1], size[0]):
            raise ValueError(
                f"a mask is {m.shape[1]}x{m.shape[0]}, the image {size[0]}x{size[1]}: give "
                "masks at the image's size"
            )
        n, labels, stats, cents_cc = cv2.connectedComponentsWithStats(m, connectivity=8)
        if n < 2:
            continue
        k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        x0, y0, w, h = (int(stats[k, j]) for j in range(4))
        if h < MIN_PERSON_PX:
            continue
        seen += 1
        H, W = m.shape
        if y0 <= 0:
            cut_top += 1
            continue
        side = x0 <= 0 or x0 + w >= W
        if y0 + h >= H:
            cut_bottom += 1
            if side or not keep_cut_bottom:
                continue
        elif side:
            cut_side += 1
            continue
        sub = (labels[y0 : y0 + h, x0 : x0 + w] == k).astype(np.uint8)
        # pixel corners, not centres: the silhouette's edge is half a pixel beyond them
        ys, xs = np.nonzero(sub)
        pts = np.concatenate([np.stack([xs + dx, ys + dy], 1) for dx in (-0.5, 0.5)
                              for dy in (-0.5, 0.5)]).astype(np.float32)  # fmt: skip
        hull = cv2.convexHull(pts).reshape(-1, 2).astype(np.float64)
        hulls.append(hull + [x0, y0])
        cents.append(cents_cc[k])
        idx.append(i)
        band = max(1, round(HEAD_BAND * h))
        hy, hx = np.nonzero(sub[:band])
        heads.append((x0 + float(hx.mean()), y0 + float(hy.mean())))
    return Outlines(
        hulls, np.asarray(cents, np.float64).reshape(-1, 2), np.asarray(idx, np.int64),
        cut_top, cut_bottom, cut_side, seen, None, np.asarray(heads, np.float64).reshape(-1, 2),
    )  # fmt: skip


def ends_along(
    outlines: Outlines,
    up: Array,
    tol_px: float = 1.0,
    vertical: Array | None = None,
    centroids: Array | None = None,
) -> tuple[Array, Array]:
    """Head-top and foot points (N, 2) of each silhouette, ``up`` (N, 2) the unit direction
    its foot is read along (image up, (0, -1), in `calibrate_walker`) and ``vertical`` (N, 2)
    the one its head top is read along (default ``up``; the fitted camera's image of the
    vertical through the head in `calibrate_outlines`), ``centroids`` (N, 2) the body's
    centres to use instead of `Outlines.centroids` (`body_centres`).

    The head top is the hull's extreme along ``vertical``, on the line along it
    through the head's centre (`Outlines.heads`; without them, the hull's
    corners within ``tol_px`` of the extreme, averaged). The foot point is
    where the axis from the head top through the centroid (the swinging arms
    and legs average out there; the lowest foot is up to half a step ahead of
    or behind the body) meets the line across ``up`` through the lowest
    extreme. (Reading the foot along the fitted verticals too was tried: on
    twelve rendered views the height error grew, 3.0 -> 6.6 cm rms; see
    docs/tracker-decisions.md.)
    """
    heads = np.empty((len(outlines.hulls), 2))
    feet = np.empty_like(heads)
    vert = up if vertical is None else vertical
    cents = outlines.centroids if centroids is None else centroids
    for i, (hull, c, e, v) in enumerate(zip(outlines.hulls, cents, up, vert,
                                            strict=True)):  # fmt: skip
        pv = hull @ v
        if outlines.heads is not None:
            centre = outlines.heads[i]
            top = centre + (float(pv.max()) - float(centre @ v)) * v
        else:
            top = hull[pv >= pv.max() - tol_px].mean(axis=0)
        proj = hull @ e
        low = float(proj.min())
        axis = c - top
        along = float(axis @ e)  # negative: the centroid is below the top
        t = (low - float(top @ e)) / along if abs(along) > 1e-9 else 1.0
        heads[i] = top
        feet[i] = top + t * axis
    return heads, feet


def body_centres(outlines: Outlines, f: float, c: Array, height_m: float) -> Array:
    """The silhouettes' centroids (N, 2) moved to the image of the body's axis.

    The body's near side is nearer the camera, so it is drawn larger and hides
    the far side: the centroid is the image of a point `CENTROID_NEAR_M` nearer
    than the axis, pushed away from the image centre by that share of the
    depth (seen at the image's side, the head-foot lines would lean outward
    and the tilt come out short). The depth is read off the silhouette's
    height, f times the height over it.
    """
    rows = np.array([np.ptp(h[:, 1]) for h in outlines.hulls])
    depth = f * height_m / np.maximum(rows, 1.0)
    k = CENTROID_NEAR_M / depth
    return outlines.centroids - (outlines.centroids - c) * k[:, None]


def image_verticals(f: float, c: Array, R: Array, points: Array) -> Array:
    """Unit image directions (N, 2) of world up at ``points`` (N, 2) for a camera of focal f,
    principal point c and world -> camera rotation R: toward the vertical vanishing point
    (away from it where that point lies below), each pointing up the image."""
    V = np.array([[f, 0.0, c[0]], [0.0, f, c[1]], [0.0, 0.0, 1.0]]) @ R @ np.array([0.0, 0.0, 1.0])
    d = V[:2][None, :] - points * V[2]
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    return d * np.where(d[:, 1:2] > 0, -1.0, 1.0)


def step_frames(outlines: Outlines, across: Array) -> int:
    """Frames per step (1: not found): the first clear peak of the autocorrelation of the
    feet's spread across the image (legs apart, then together, once a step), per walk.

    The peak must lie between 4 frames and a third of the walk and reach a fifth of
    the spread's variance; a walk seen end-on or too short gives 1 (no smoothing).
    """
    if not outlines.hulls:
        return 1
    labels = np.zeros(len(outlines.hulls), np.int64) if outlines.walks is None else outlines.walks
    spread = np.empty(len(outlines.hulls))
    for i, hull in enumerate(outlines.hulls):
        y = hull[:, 1]
        low = hull[y >= y.max() - 0.08 * (y.max() - y.min())]  # the feet's rows
        spread[i] = np.ptp(low @ across)
    num = np.zeros(1)
    den = np.zeros(1)
    for k in np.unique(labels):
        fr = outlines.frames[labels == k]
        grid = np.arange(fr.min(), fr.max() + 1)
        sig = np.interp(grid, fr, spread[labels == k])
        if sig.size > 30:  # the slow change of size with depth is not the gait
            sig = sig - np.convolve(sig, np.ones(15) / 15, mode="same")
        else:
            sig = sig - sig.mean()
        n = sig.size
        if num.size < n // 3:
            num = np.pad(num, (0, n // 3 - num.size))
            den = np.pad(den, (0, n // 3 - den.size))
        for lag in range(min(n // 3, num.size)):
            num[lag] += float(np.dot(sig[: n - lag], sig[lag:]))
            den[lag] += n - lag
    ac = num / np.maximum(den, 1)
    for lag in range(4, ac.size - 1):
        if ac[lag] >= ac[lag - 1] and ac[lag] >= ac[lag + 1] and ac[lag] > 0.2 * ac[0]:
            return lag
    return 1


def smooth_over(frames: NDArray[np.int64], walks: NDArray[np.int64] | None, points: Array,
                period: int) -> Array:  # fmt: skip
    """Each point (N, 2) averaged with those of its walk over one ``period`` of frames centred
    on it (an even period takes its two end frames at half weight): over a whole step the lean
    of the swinging arms and legs averages out of the head-foot lines."""
    if period <= 1:
        return points
    labels = np.zeros(len(frames), np.int64) if walks is None else walks
    half = period / 2.0
    out = np.empty_like(points)
    for i in range(len(frames)):
        lag = np.abs(frames - frames[i])
        wts = np.where(lag < half, 1.0, np.where(lag == half, 0.5, 0.0))
        wts = wts * (labels == labels[i])
        out[i] = wts @ points / wts.sum()
    return out


# ---------------------------------------------------------------- geometry


_R0 = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # level, looking along +y


def rotation(pitch: float, roll: float) -> Array:
    """World -> camera rotation of a camera looking along +y, pitched down, then rolled (rad)."""
    c, s = np.cos(pitch), np.sin(pitch)
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    c, s = np.cos(roll), np.sin(roll)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return Rz @ Rx @ _R0


def pose_angles(camera: Camera) -> tuple[float, float]:
    """Tilt below the horizontal and roll, in degrees (as `calibrate check` prints them)."""
    R = camera.R
    return (
        float(np.degrees(np.arcsin(np.clip(-R[2, 2], -1.0, 1.0)))),
        float(np.degrees(np.arcsin(np.clip(R[0, 2], -1.0, 1.0)))),
    )


def near_edge_m(height_m: float, cos_along: Array) -> Array:
    """How much nearer the camera the lowest image point lies than the body axis (metres).

    ``cos_along`` is the cosine of the angle between the direction of travel
    and the horizontal ray to the person (0: seen side-on).
    """
    c = np.clip(np.abs(cos_along), 0.0, 1.0)
    s = np.sqrt(1.0 - c * c)
    return height_m * np.hypot(NEAR_EDGE_ACROSS * s, NEAR_EDGE_ALONG * c)


def vertical_vanishing_point(head: Array, foot: Array) -> Array:
    """Homogeneous (3,) point nearest all head-foot lines (SVD; may lie at infinity)."""
    ones = np.ones((head.shape[0], 1))
    L = np.cross(np.hstack([foot, ones]), np.hstack([head, ones]))
    L /= np.linalg.norm(L[:, :2], axis=1, keepdims=True)
    return np.linalg.svd(L)[2][-1]


def vanishing_pose(V: Array, c: Array, f: float) -> tuple[float, float]:
    """Pitch and roll (radians, as `rotation` takes them) of a camera of focal f and principal
    point c whose image of world up meets at the homogeneous point V."""
    up = np.array([V[0] - c[0] * V[2], V[1] - c[1] * V[2], f * V[2]])
    up /= np.linalg.norm(up)
    if up[1] > 0:  # world up points to the top of the image (camera -y)
        up = -up
    pitch = float(np.arcsin(np.clip(-up[2], -1, 1)))
    roll = float(np.arcsin(np.clip(up[0] / max(np.cos(pitch), 1e-6), -1, 1)))
    return pitch, roll


def _floor_points(f: float, c: Array, R: Array, h: float, uv: Array, dist: Array | None) -> Array:
    """Floor points (N, 3) under pixels for a camera at (0, 0, h)."""
    if dist is not None and np.any(dist):
        K = np.array([[f, 0, c[0]], [0, f, c[1]], [0, 0, 1.0]])
        xy = cv2.undistortPoints(uv.reshape(-1, 1, 2), K, dist).reshape(-1, 2)
    else:
        xy = (uv - c) / f
    d = np.hstack([xy, np.ones((xy.shape[0], 1))]) @ R  # R' on rows: camera -> world
    with np.errstate(divide="ignore", invalid="ignore"):
        s = -h / d[:, 2]
    s = np.where(s > 0, s, np.nan)
    return np.array([0.0, 0.0, h]) + s[:, None] * d


def _project(f: float, c: Array, R: Array, h: float, X: Array, dist: Array | None) -> Array:
    Xc = (X - np.array([0.0, 0.0, h])) @ R.T
    with np.errstate(divide="ignore", invalid="ignore"):
        xy = Xc[:, :2] / Xc[:, 2:3]
    xy = np.where(Xc[:, 2:3] > 1e-6, xy, np.nan)
    if dist is not None and np.any(dist):
        k = np.zeros(5)
        k[: min(5, dist.size)] = dist[:5]
        r2 = np.sum(xy * xy, axis=1)
        radial = 1 + k[0] * r2 + k[1] * r2 * r2 + k[4] * r2**3
        x, y = xy[:, 0], xy[:, 1]
        xd = x * radial + 2 * k[2] * x * y + k[3] * (r2 + 2 * x * x)
        yd = y * radial + k[2] * (r2 + 2 * y * y) + 2 * k[3] * x * y
        xy = np.stack([xd, yd], axis=1)
    return f * xy + c


@dataclass
class _Problem:
    head: Array
    foot: Array
    c: Array
    height_top: float
    height_m: float
    dist: Array | None
    travel: Array | None = None  # unit (N, 2) direction of travel of each frame's walk
    edge_scale: float = 1.0  # the near edge's share of `near_edge_m` (its uncertainty: `_model`)

    def bases(self, f: float, R: Array, h: float) -> Array:
        """Floor points B (N, 3) under the body axis: the foot's floor point moved back by delta."""
        F = _floor_points(f, self.c, R, h, self.foot, self.dist)
        n = F[:, :2] / np.linalg.norm(F[:, :2], axis=1, keepdims=True)
        cos_along = np.zeros(len(F)) if self.travel is None else np.sum(n * self.travel, axis=1)
        B = F.copy()
        B[:, :2] += self.edge_scale * near_edge_m(self.height_m, cos_along)[:, None] * n
        return B

    def residuals(self, x: Array) -> Array:
        """Head-top reprojection errors (2N,) for x = (log f, pitch, roll, h, lean).

        The trunk leans ``lean`` (radians) forward about the hips (`HIP_FRACTION`),
        along the direction of travel, so the head top comes forward and, for a
        stooped walker who states their standing height, down: walkers lean, and a
        lean seen off the image centre is not a roll. (An upright head top pushed
        forward instead read a walker stooped 20 degrees +11 to +21 cm high, four
        rendered views, focal given; this reads -1.7 to +5.7 cm and upright walkers
        the same to the millimetre.)
        """
        f, pitch, roll, h, lean = float(np.exp(x[0])), x[1], x[2], x[3], x[4]
        R = rotation(pitch, roll)
        B = self.bases(f, R, h)
        if self.travel is not None:
            hip = HIP_FRACTION * self.height_m
            arm = self.height_top - hip
            T = B + np.array([0.0, 0.0, hip + arm * np.cos(lean)])
            T[:, :2] += arm * np.sin(lean) * self.travel
        else:
            T = B + np.array([0.0, 0.0, self.height_top])
        r = (_project(f, self.c, R, h, T, self.dist) - self.head).ravel()
        return np.where(np.isfinite(r), r, 1e3)


def _start(prob: _Problem, f: float) -> tuple[float, float, float] | None:
    """Pitch, roll (from the vanishing point) and camera height (from the heights) for f."""
    pitch, roll = vanishing_pose(vertical_vanishing_point(prob.head, prob.foot), prob.c, f)
    R = rotation(pitch, roll)
    # heights scale with the camera height: measure at h = 1, then scale
    B = _floor_points(f, prob.c, R, 1.0, prob.foot, prob.dist)
    C = np.array([0.0, 0.0, 1.0])
    xy = (prob.head - prob.c) / f
    d = np.hstack([xy, np.ones((xy.shape[0], 1))]) @ R
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    w = C - B
    denom = 1.0 - d[:, 2] ** 2
    with np.errstate(invalid="ignore", divide="ignore"):
        g = (w[:, 2] - d[:, 2] * np.sum(d * w, axis=1)) / denom
    g = g[np.isfinite(g) & (g > 0)]
    if g.size < 3:
        return None
    return pitch, roll, prob.height_top / float(np.median(g))


# the lean: 11 degrees back to 34 forward (a walker stooped over a stick)
_LO = np.array([np.log(10.0), -np.pi / 2.5, -np.pi / 4, 0.05, -0.2])
_HI = np.array([np.log(1e5), np.pi / 2.5, np.pi / 4, 20.0, 0.6])


def _fit(prob: _Problem, x0: Array, free: NDArray[np.bool_], f_scale: float) -> tuple[Array, float]:
    """Robust least squares over the ``free`` entries of x = (log f, pitch, roll, h, lean)."""
    x0 = np.clip(x0, _LO + 1e-9, _HI - 1e-9)

    def fun(y: Array) -> Array:
        x = x0.copy()
        x[free] = y
        return prob.residuals(x)

    # imported here: scipy.optimize is 37 MB of the daemon's resident memory, and a daemon
    # whose cameras are calibrated never fits (`scripts/memory_soak.py`)
    from scipy.optimize import least_squares

    sol = least_squares(
        fun, x0[free], bounds=(_LO[free], _HI[free]), loss="soft_l1", f_scale=f_scale,
        x_scale="jac",
    )  # fmt: skip
    out = x0.copy()
    out[free] = sol.x
    return out, float(sol.cost)


def _walk_axis(B: Array) -> Array:
    """Unit (2,) main axis of one walk's floor points (M, 2), pointing from first to last."""
    B = B[np.all(np.isfinite(B), axis=1)]
    if B.shape[0] < 2:
        return np.array([1.0, 0.0])
    axis = np.linalg.svd(B - B.mean(axis=0), full_matrices=False)[2][0]
    return -axis if np.dot(B[-1] - B[0], axis) < 0 else axis


def _travel(prob: _Problem, x: Array, walks: NDArray[np.int64] | None) -> Array:
    """Unit direction of travel (N, 2) in the fit's frame: per walk, the main axis of its
    floor points, first to last."""
    B = prob.bases(float(np.exp(x[0])), rotation(x[1], x[2]), x[3])[:, :2]
    labels = np.zeros(len(B), np.int64) if walks is None else walks
    out = np.empty_like(B)
    for k in np.unique(labels):
        out[labels == k] = _walk_axis(B[labels == k])
    return out


def _free(focal: float | None, lean: bool) -> NDArray[np.bool_]:
    """Which of (log f, pitch, roll, h, lean) are fitted. The lean is fitted only with a known
    focal length: seen side-on it is what tells a lean from a roll, while along an oblique
    walk it moves the head in depth, which is what tells the focal length."""
    return np.array([focal is None, True, True, True, lean])


def _solve(
    prob: _Problem,
    focal: float | None,
    width: int,
    f_scale: float,
    walks: NDArray[np.int64] | None = None,
) -> Array:
    """Grid start over focal lengths, then least squares, then again with the walk's direction
    (the near edge and the lean need it)."""
    if focal is None:
        lo, hi = (np.radians(a) / 2 for a in HFOV_GRID_DEG)
        grid = 0.5 * width / np.tan(np.linspace(hi, lo, 24))
    else:
        grid = np.array([focal])
    prob.travel = None
    starts = []
    for f in grid:
        s = _start(prob, float(f))
        if s is None:
            continue
        # the lean: set when the focal length is estimated; fitted from upright when given
        x = np.array([np.log(f), *s, WALK_LEAN_RAD if focal is None else 0.0])
        starts.append((float(np.median(np.abs(prob.residuals(x)))), x))
    if not starts:
        raise ValueError("no focal length gives the walker a height: are the masks a person?")
    starts.sort(key=lambda t: t[0])
    fits = [_fit(prob, x0, _free(focal, False), f_scale) for _, x0 in starts[:3]]
    x = min(fits, key=lambda t: t[1])[0]
    for _ in range(2):
        prob.travel = _travel(prob, x, walks)
        x, _ = _fit(prob, x, _free(focal, focal is not None), f_scale)
    return x


def _bootstrap(
    prob: _Problem,
    x: Array,
    focal: float | None,
    f_scale: float,
    rng: np.random.Generator,
    n: int,
    window: int = 1,
) -> Array:
    """Solutions (n, 5) over moving-block resamples of the frames (gait phases are correlated,
    and smoothed points over ``window`` frames more so)."""
    N = prob.head.shape[0]
    block = max(3, N // 8, window)
    out = []
    for _ in range(n):
        starts = rng.integers(0, max(1, N - block + 1), size=int(np.ceil(N / block)))
        idx = np.concatenate([np.arange(s, s + block) for s in starts])[:N]
        sub = _Problem(
            prob.head[idx],
            prob.foot[idx],
            prob.c,
            prob.height_top,
            prob.height_m,
            prob.dist,
            None if prob.travel is None else prob.travel[idx],
        )
        xb, _ = _fit(sub, x, _free(focal, focal is not None), f_scale)
        out.append(xb)
    return np.array(out)


def _model(prob: _Problem, x: Array, focal: float | None, f_scale: float) -> Array:
    """How far (k, 5) the solution moves when each constant of the walker model is off by its
    own uncertainty (`MODEL_EDGE_REL`, `MODEL_TOP_REL`, `MODEL_RAMP_PX`; `MODEL_LEAN_RAD` when
    the lean is set, not fitted), either way: what no resampling of the frames can show, since
    every frame shares it."""
    ramp = MODEL_RAMP_PX * (prob.head[:, 0] - prob.c[0]) / 100.0
    free = _free(focal, focal is not None)
    out = []
    for sign in (-1.0, 1.0):
        for sub in (
            replace(prob, edge_scale=1.0 + sign * MODEL_EDGE_REL),
            replace(prob, height_top=prob.height_top * (1.0 + sign * MODEL_TOP_REL)),
            replace(prob, head=prob.head + np.stack([sign * ramp, 0.0 * ramp], axis=1)),
        ):
            xs, _ = _fit(sub, x, free, f_scale)
            out.append(xs - x)
        if not free[4]:  # the lean set, not fitted: this walker's may differ by its spread
            x1 = x.copy()
            x1[4] += sign * MODEL_LEAN_RAD
            xs, _ = _fit(prob, x1, free, f_scale)
            xs[4] = x[4]
            out.append(xs - x)
    return np.array(out)


def _floor_frame(
    f: float,
    c: Array,
    R: Array,
    h: float,
    bases: Array,
    size: tuple[int, int],
    dist: Array | None,
    name: str,
    table: str,
    walks: NDArray[np.int64] | None = None,
) -> tuple[Camera, float]:
    """The camera in the spec's frame (x along travel, origin on the walked line nearest the
    camera), and the angle of travel against the image plane (degrees). Pooled walks: x
    along the main axis of them all, pointing the way the first walk went."""
    ok = np.all(np.isfinite(bases), axis=1)
    B = bases[ok, :2]
    mean = B.mean(axis=0)
    axis = np.linalg.svd(B - mean, full_matrices=False)[2][0]
    first = B if walks is None else B[walks[ok] == walks[ok][0]]
    if np.dot(first[-1] - first[0], axis) < 0:
        axis = -axis
    # origin: foot of the perpendicular from the camera (0, 0) onto the line mean + s axis
    origin = mean - np.dot(mean, axis) * axis
    yaxis = np.array([-axis[1], axis[0]])
    Rw = np.array([[axis[0], axis[1], 0.0], [yaxis[0], yaxis[1], 0.0], [0.0, 0.0, 1.0]])
    # fit frame -> spec frame: X' = Rw (X - origin); so R' = R Rw^T, centre C' = Rw (C - origin)
    R2 = R @ Rw.T
    C2 = Rw @ (np.array([0.0, 0.0, h]) - np.append(origin, 0.0))
    K = np.array([[f, 0.0, c[0]], [0.0, f, c[1]], [0.0, 0.0, 1.0]])
    rvec = cv2.Rodrigues(R2)[0].ravel()
    dvec = np.zeros(4) if dist is None else np.asarray(dist, np.float64)
    cam = Camera(name, size, K, dvec, rvec, -R2 @ C2, table)
    optical = R[2, :2] / max(np.linalg.norm(R[2, :2]), 1e-9)  # the view's floor direction
    angle = float(np.degrees(np.arcsin(np.clip(abs(np.dot(axis, optical)), 0.0, 1.0))))
    return cam, angle


def _refuse(reason: str, frames: int = 0) -> WalkerCalibration:
    return WalkerCalibration(camera=None, refusal=reason, frames_used=frames)


def calibrate_walker(
    masks: Iterable[NDArray[np.bool_] | None],
    size: tuple[int, int],
    height_m: float,
    *,
    focal_px: float | None = None,
    hfov_deg: float | None = None,
    dist: Sequence[float] | None = None,
    height_sigma_m: float = 0.01,
    bootstrap: int = 24,
    rng: np.random.Generator | None = None,
    name: str = "cam",
    table: str = "cam_1",
) -> WalkerCalibration:
    """Calibrate one fixed camera from silhouettes of a person of known height walking by.

    Parameters
    ----------
    masks : iterable of (H, W) bool ndarrays (None: no segmentation that frame)
        The walker's silhouettes, in time order; read once, one at a time.
    size : (width, height)
        Image size in pixels; the principal point is its centre.
    height_m : float
        The walker's standing height (0.5-2.5 m).
    focal_px, hfov_deg : float, optional
        The focal length in pixels, or the horizontal field of view, when
        known; otherwise it is estimated (the walk must not be parallel to
        the image plane).
    dist : sequence of float, optional
        Known OpenCV distortion (k1, k2, p1, p2[, k3]); none by default.
    height_sigma_m : float
        One standard deviation of the stated height (enters the camera
        height's uncertainty).
    bootstrap : int
        Block-bootstrap resamples for the uncertainty.
    rng : numpy Generator, optional
        For the bootstrap (default: seeded, so the result is deterministic).

    Returns
    -------
    WalkerCalibration
        ``refusal`` is None and ``camera`` set when the walk calibrates.

    Raises
    ------
    ValueError
        For a height outside 0.5-2.5 m, both or non-positive focal/hfov, a
        mask of another size.
    """
    focal_px = focal_length(size, height_m, focal_px, hfov_deg)
    ends = silhouette_outlines(masks, (int(size[0]), int(size[1])))
    return calibrate_outlines(
        ends, size, height_m, focal_px=focal_px, dist=dist, height_sigma_m=height_sigma_m,
        bootstrap=bootstrap, rng=rng, name=name, table=table,
    )  # fmt: skip


def focal_length(
    size: tuple[int, int], height_m: float, focal_px: float | None, hfov_deg: float | None
) -> float | None:
    """The focal length in pixels from ``focal_px`` or ``hfov_deg`` (None: neither, estimate
    it); ValueError for a height outside 0.5-2.5 m or a bad or doubled focal/hfov."""
    if not 0.5 <= height_m <= 2.5:
        raise ValueError(f"height must be within 0.5-2.5 m, got {height_m}")
    if focal_px is not None and hfov_deg is not None:
        raise ValueError("give the focal length or the field of view, not both")
    if hfov_deg is not None:
        if not 1.0 < hfov_deg < 179.0:
            raise ValueError(
                f"horizontal field of view must be within 1-179 degrees, got {hfov_deg}"
            )
        focal_px = 0.5 * int(size[0]) / np.tan(np.radians(hfov_deg) / 2)
    if focal_px is not None and focal_px <= 0:
        raise ValueError(f"focal length must be positive, got {focal_px}")
    return None if focal_px is None else float(focal_px)


def calibrate_outlines(
    ends: Outlines,
    size: tuple[int, int],
    height_m: float,
    *,
    focal_px: float | None = None,
    dist: Sequence[float] | None = None,
    height_sigma_m: float = 0.01,
    bootstrap: int = 24,
    rng: np.random.Generator | None = None,
    name: str = "cam",
    table: str = "cam_1",
) -> WalkerCalibration:
    """`calibrate_walker` on silhouette outlines already read (`silhouette_outlines`), or on
    several walks' pooled (`pool_outlines`): the daemon refines a camera over the walks it sees.

    Same parameters and result as `calibrate_walker` (the focal length in pixels only).
    """
    focal_px = focal_length(size, height_m, focal_px, None)
    w, h = int(size[0]), int(size[1])
    rng = rng or np.random.default_rng(0)
    n = len(ends.hulls)
    # most frames cut: the few whole ones are likelier a segmentation slip than the person
    if n < MIN_FRAMES or n < ends.seen / 2:
        if ends.seen >= MIN_FRAMES and ends.cut_bottom >= max(ends.cut_top, ends.cut_side):
            refusal = _refuse(
                f"the feet are cut by the bottom of the image in {ends.cut_bottom} of "
                f"{ends.seen} frames (the silhouette reaches the image's bottom edge: the "
                f"feet out of view, or a shadow or the floor taken for the person): aim the "
                f"camera so the whole person, feet and floor beneath included, is in view, "
                f"or give --background with an image of the empty scene",
                n,
            )
            return replace(refusal, feet_cut=True)
        if ends.seen >= MIN_FRAMES and ends.cut_top >= ends.cut_side:
            return _refuse(
                f"the head is cut by the top of the image in {ends.cut_top} of {ends.seen} "
                f"frames: aim the camera higher or walk farther from it",
                n,
            )
        if ends.seen >= MIN_FRAMES:
            return _refuse(
                f"the walker is cut by the side of the image in {ends.cut_side} of "
                f"{ends.seen} frames: walk through the middle of the view",
                n,
            )
        return _refuse(
            f"only {n} frames show the whole walker ({MIN_FRAMES} needed): record a longer "
            f"walk, the whole person in view, across the middle of the image",
            n,
        )
    head, foot = ends_along(ends, np.tile([0.0, -1.0], (n, 1)))
    rows = foot[:, 1] - head[:, 1]
    # travel across the verticals: the head-foot lines' spread, in person heights
    along = np.median(foot - head, axis=0)
    along /= np.linalg.norm(along)
    across = np.array([-along[1], along[0]])
    spread = float(np.ptp(foot @ across) / np.median(rows))
    if spread < MIN_TRAVEL:
        change = float(np.percentile(rows, 90) / np.percentile(rows, 10))
        if change > 1.25:
            return _refuse(
                "the walker comes straight at or goes straight away from the camera, so "
                "every frame shows the same vertical line: walk across the view, at an angle "
                "of 60 degrees or less to the image",
                n,
            )
        return _refuse(
            f"the walk is too short: the walker crosses {spread:.2f} of their own height "
            f"in the image ({MIN_TRAVEL} needed): walk the whole way across the view",
            n,
        )
    c = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    dvec = None if dist is None else np.asarray(dist, np.float64)
    step = step_frames(ends, across)

    def problem(head: Array, foot: Array) -> _Problem:
        head = smooth_over(ends.frames, ends.walks, head, step)
        foot = smooth_over(ends.frames, ends.walks, foot, step)
        return _Problem(head, foot, c, HEAD_TOP_FRACTION * height_m, height_m, dvec)

    prob = problem(head, foot)
    f_scale = max(0.5, 0.004 * float(np.median(rows)))  # px; a few mm of the person
    x = _solve(prob, focal_px, w, f_scale, ends.walks)
    for _ in range(VERTICAL_PASSES):
        # a tilted camera's verticals lean by up to 15 degrees at the image's sides: the
        # head's top read straight up the image is then off its axis
        up_v = image_verticals(float(np.exp(x[0])), c, rotation(x[1], x[2]), head)
        cents = body_centres(ends, float(np.exp(x[0])), c, height_m)
        head, foot = ends_along(ends, np.tile([0.0, -1.0], (n, 1)), vertical=up_v,
                                centroids=cents)  # fmt: skip
        prob = problem(head, foot)
        x = _solve(prob, focal_px, w, f_scale, ends.walks)
    f, pitch, roll, cam_h = float(np.exp(x[0])), float(x[1]), float(x[2]), float(x[3])
    R = rotation(pitch, roll)
    r = prob.residuals(x).reshape(-1, 2)
    resid = np.hypot(r[:, 0], r[:, 1])
    bases = prob.bases(f, R, cam_h)
    cam, walk_angle = _floor_frame(f, c, R, cam_h, bases, (w, h), dvec, name, table, ends.walks)
    boot = _bootstrap(prob, x, focal_px, f_scale, rng, bootstrap, step) if bootstrap > 1 else None
    tilt, rolld = pose_angles(cam)

    def sd(values: Array) -> float:
        return float(np.std(values, ddof=1)) if values.size > 1 else float("nan")

    if boot is not None:
        tilts = np.degrees(boot[:, 1])  # the fit's pitch is the tilt (`pose_angles`)
        rolls = np.degrees(np.arcsin(np.clip(np.sin(boot[:, 2]) * np.cos(boot[:, 1]), -1, 1)))
        # the model's share: each constant off either way, the mean square of the two moves
        xm = x + _model(prob, x, focal_px, f_scale)
        tm = np.degrees(xm[:, 1]) - tilt
        rm = np.degrees(np.arcsin(np.clip(np.sin(xm[:, 2]) * np.cos(xm[:, 1]), -1, 1))) - rolld

        def model_sd(d: Array) -> float:
            return float(np.sqrt(np.sum(d * d) / 2.0))

        sigma = {
            "height_m": float(np.sqrt(sd(boot[:, 3]) ** 2 + (cam_h * height_sigma_m / height_m)
                                      ** 2 + model_sd(xm[:, 3] - cam_h) ** 2)),
            "pitch_deg": float(np.hypot(sd(tilts), model_sd(tm))),
            "roll_deg": float(np.hypot(sd(rolls), model_sd(rm))),
            "focal_px": 0.0 if focal_px is not None
            else float(np.hypot(sd(np.exp(boot[:, 0])), model_sd(np.exp(xm[:, 0]) - f))),
        }  # fmt: skip
    else:
        sigma = {"height_m": cam_h * height_sigma_m / height_m, "pitch_deg": float("nan"),
                 "roll_deg": float("nan"), "focal_px": float("nan")}  # fmt: skip
    result = WalkerCalibration(
        camera=cam,
        refusal=None,
        height_m=float(cam.center[2]),
        pitch_deg=tilt,
        roll_deg=rolld,
        focal_px=f,
        sigma=sigma,
        focal_given=focal_px is not None,
        focal_source="given" if focal_px is not None else "estimated",
        frames_used=n,
        residual_px=float(np.median(resid)),
        walk_angle_deg=walk_angle,
        lean_rad=float(x[4]),
    )
    rel = 100 * sigma["focal_px"] / f
    hfov = float(np.degrees(2 * np.arctan(0.5 * w / f)))
    if focal_px is None and not HFOV_SANE_DEG[0] <= hfov <= HFOV_SANE_DEG[1]:
        # the fit ran to its bound: every resample runs there too, so the spread says nothing
        rel = float("inf")
    if focal_px is None and not rel <= 100 * MAX_FOCAL_REL_SIGMA:
        how = f"+-{rel:.0f} %" if np.isfinite(rel) else f"it ran off to a {hfov:.1f}-degree view"
        return WalkerCalibration(
            camera=None,
            refusal=(
                f"the focal length cannot be told from this walk ({how}, the walk "
                f"{walk_angle:.0f} degrees from the image plane, the camera tilted "
                f"{tilt:.0f} degrees): give --focal PX or --hfov DEG (the camera's data "
                f"sheet); only a camera tilted well down, seeing a walk at 20-60 degrees to "
                f"the image, tells it"
            ),
            height_m=result.height_m, pitch_deg=tilt, roll_deg=rolld, focal_px=f, sigma=sigma,
            frames_used=n, residual_px=result.residual_px, walk_angle_deg=walk_angle,
        )  # fmt: skip
    return result
