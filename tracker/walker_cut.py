"""A camera whose image cuts the walker's feet: its verticals from the walker, its height from
the body model.

With the feet below the image's bottom edge (or a shadow joining the silhouette to it) the
head-foot lines of `gaitwatch.tracker.walker_calibration` still run along the body's vertical
axis, so their vanishing point still gives the camera's pitch and roll once the focal length is
known; what is lost is the floor point, and with it the camera's height: a nearer person under a
higher camera puts the head on the same row. What tells them apart is the body's size, which
the body model knows from the stated height. So:

1. the lines from each head top down the body's axis (`walker_calibration.ends_along` on the
   frames cut by the bottom edge alone), averaged over a step, give pitch and roll
   (`vanishing_pose`) for the focal length given, or a typical phone's (`DEFAULT_HFOV_DEG`,
   said in the result); with the knees or thighs at the edge rather than the feet
   (`LEGS_SPREAD_MAX`) the pitch is read from lines that end between the legs there;
2. for a grid of camera heights (each the height at which a person whose image is
   `SPAN_RATIOS` times the visible rows would put the head where it is seen), the `Tracker`
   tracks the same few dozen frames, the walker started under the head row (`track_cut`),
   and the camera is where the fit's mean overlap stops gaining as the person's image grows
   (`EDGE_DELTA`: a smaller model's feet end above the bottom edge, a bigger one's surplus
   hides below it), no lower than where the fit stops crouching (`PELVIS_MIN`: with much of
   the legs hidden a model crouched under a too-low camera fits as well). A block bootstrap
   over the frames gives its spread; a flat curve, an edge at the grid's end, or more than
   `MAX_CUT_SHARE` of the walker below the edge is refused.

The height's sigma adds the pitch's (a degree of pitch moves the height the tracker settles at
by the walker's distance times a degree: the head row fixes h - D tan(pitch)).

Recommended use::

    res = calibrate_cut_walker(lambda: iter(masks), (1920, 1080), 1.70, fps=59.7)
    if res.refusal is None:
        res.camera, res.height_m, res.sigma["height_m"], res.detail
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, replace

import cv2
import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker import walker_calibration as wc
from gaitwatch.tracker.camera import Camera
from gaitwatch.tracker.config import FrameEstimate, TrackerConfig
from gaitwatch.tracker.likelihood import mask_box
from gaitwatch.tracker.pipeline import SequenceTracker
from gaitwatch.tracker.tracker import Tracker

Array = NDArray[np.float64]
MaskSource = Callable[[], Iterable[NDArray[np.bool_] | None]]

#: The horizontal field of view assumed when neither focal length nor field of view is given: a
#: phone's main camera filming 16:9 video (26 mm equivalent: 67 degrees; less with the
#: stabiliser's crop). Its spread, `ASSUMED_FOCAL_REL`, enters the pitch's sigma.
DEFAULT_HFOV_DEG = 65.0
ASSUMED_FOCAL_REL = 0.15
#: The person's full image height over the silhouette's visible rows, for the camera heights
#: tried: 0.85 (a shadow joins the feet to the edge) to 1.70 (the knees cut; a third of the
#: walker below the edge at 1.5, `MAX_CUT_SHARE`). The grid stops at the first fit that lifts
#: the sacrum (`PELVIS_MAX`), so a small cut tracks only the first heights.
SPAN_RATIOS = tuple(float(r) for r in np.round(np.arange(0.85, 1.701, 0.05), 3))
#: Frames the tracker fits at each height, taken at about `TRACK_FPS` from the walk's middle.
TRACK_FRAMES = 30
TRACK_FPS = 20.0
#: The head top's lead over the body's axis, over the height: the trunk's walking lean
#: (`walker_calibration.WALK_LEAN_RAD`) about the hips. Seen side-on it would read as a roll.
LEAN_LEAD = wc.WALK_LEAN_RAD * (wc.HEAD_TOP_FRACTION - wc.HIP_FRACTION)
#: A walk whose silhouettes meet the image's bottom with the knees or thighs rather than the
#: feet: their median extent along the last row over the visible rows (`leg_spread`) under
#: this (feet spread by a stride; thighs, which straddle the hips, by less). Its tilt is read
#: from lines that meet the bottom halfway between the legs' outer edges there
#: (`bottom_middles`): the head-centroid axis, extrapolated past a centroid near the head,
#: leans outward with the column (round 7: -2.4..-3.9 degrees with 30-36 % cut, -0.4..+0.2
#: so); with the feet there the middle leans by the stride (4:3 webcam, 8 % cut: -2.9
#: degrees). Tuning: 0.26-0.28 with 23-30 % of the walker below the edge, 0.31-0.39 with
#: 3-15 % (seeds 0-13 of `scripts/eval_walker_calibration.py`'s `CUT_CASES`, 4 and 5 of
#: level cuts).
LEGS_SPREAD_MAX = 0.29
#: The camera height is where the fit stops gaining as the person's image grows: the first
#: height within this of the smoothed mean overlap's best. Below it the model's feet end above
#: the image's bottom, where the silhouette goes on (a sharp loss); above it a bigger model's
#: surplus goes below the edge and the legs bend to fit (a plateau: the proportions tell
#: little at the tracker's 96 px). On the 8 bottom-cut walks of the tuning seeds 0 and 10
#: (`scripts/eval_walker_calibration.py --cut`'s cases, focal given) this read rms 3.0 cm, 6 of
#: 8 within 3 cm; the best overlap's own height (a parabola's vertex) rms 4.7 cm, worst +11.6
#: (docs/tracker-decisions.md).
EDGE_DELTA = 0.005
#: A fit whose median sacrum height is above this share of the stated height is not a walker's:
#: the standing model's mid-hip is at 0.530 H and walking lowers it. On sarwesh the fits from a
#: camera 1.30 m up on lift it to 0.549-0.586 H (toes pointed down below the edge, to reach
#: the head), those below it at 0.513-0.530 H; their overlap is higher (0.81 against 0.79).
PELVIS_MAX = 0.54
#: A fit whose median sacrum is below this share of the stated height is crouched: with much
#: of the legs below the edge, a camera too low is fitted as well by a model crouched to bring
#: its head down to the ray (round 7: rendered 30-36 % cuts plateau 0.92-0.93 from 9-13 cm
#: below the true height, sacrum 0.44-0.50 H there, 0.51-0.53 at the truth). The height is
#: taken no lower than where the fit first stands upright; its spread among walkers (the
#: legs' share of the height) is `UPRIGHT_MODEL_M` in the sigma.
PELVIS_MIN = 0.51
UPRIGHT_MODEL_M = 0.025
#: The edge's own error, which no resampling of the frames shows (the part of the person
#: below the edge is not seen): its tuning rms, in the height's sigma.
EDGE_MODEL_M = 0.025
#: Refused: the best mean overlap less than this above the first height's (flat), or the height's
#: spread over the bootstrap above `MAX_GRID_SIGMA_M`.
MIN_PROMINENCE = 0.01
MAX_GRID_SIGMA_M = 0.10
BOOTSTRAP = 200
#: Refused: more than this share of the walker below the edge at the height found (the ratio
#: of the person's image to the visible rows there). Rendered level cameras with 36 % cut read
#: their tilt up to 3 degrees off and the height 8-9 cm low on held-out seeds (round 7).
MAX_CUT_SHARE = 0.33
#: Said with every result: the cuts it was measured on (docs/tracker-decisions.md, walker
#: calibration round 7: rendered walks, focal given, held-out seeds): level phones 1.2 m up
#: with 5-30 % of the walker below the edge -1.1..+2.2 cm; `CUT_CASES`' webcams near the walker
#: and phones with 3-10 % -4.7..+3.5 cm, each within its sigma.
CUT_CAVEAT = (
    "rendered walks with up to 30 % of the walker below the image read within 2.2 cm seen "
    "level from 1.9-3.1 m, within 4.7 cm from webcams 1.4 m away; "
    f"more than {MAX_CUT_SHARE:.0%} cut is refused"
)


@dataclass(frozen=True)
class HeightCurve:
    """The body model's fit over the camera heights tried (`fit_height`).

    heights : (G,) camera heights; overlaps : (G, T) the tracker's overlap per frame (frames
    every height tracked); best : the vertex; sigma : its bootstrap spread (inf: its edge);
    depth : the walker's distance at the best grid height (metres, along the optical axis).
    """

    heights: Array
    overlaps: Array
    best: float
    sigma: float
    depth: float
    prominence: float
    bases: Array  # (T, 3) floor points under the sacrum at the grid height nearest ``best``
    pelvis: Array | None = None  # (G,) median sacrum height of the fit at each camera height
    used: int = 0  # the grid heights before the first whose fit lifts the sacrum (`PELVIS_MAX`)
    crouched: bool = False  # the fit crouched where the overlap stops gaining (`PELVIS_MIN`)


def _camera(f: float, c: Array, size: tuple[int, int], pitch: float, roll: float, h: float,
            dist: Array | None) -> Camera:  # fmt: skip
    """The camera at (0, 0, h) of the fit's frame (looking along +y)."""
    R = wc.rotation(pitch, roll)
    K = np.array([[f, 0.0, c[0]], [0.0, f, c[1]], [0.0, 0.0, 1.0]])
    dvec = np.zeros(4) if dist is None else np.asarray(dist, np.float64)
    return Camera("fit", size, K, dvec, cv2.Rodrigues(R)[0].ravel(),
                  -R @ np.array([0.0, 0.0, h]), "cam_1")  # fmt: skip


def bottom_middles(ends: wc.Outlines, rows: int) -> Array:
    """The column (N,) halfway between the silhouette's outermost points on the image's last
    row, NaN where the silhouette does not reach it (the hulls are of pixel corners)."""
    out = np.full(len(ends.hulls), np.nan)
    for i, hull in enumerate(ends.hulls):
        if hull[:, 1].max() >= rows - 1:
            x = hull[hull[:, 1] >= hull[:, 1].max() - 1.0, 0]
            out[i] = 0.5 * (x.min() + x.max())
    return out


def leg_spread(ends: wc.Outlines, rows: int) -> float:
    """The median, over the silhouettes that reach the image's last row, of their extent along
    it over their visible rows (inf: none reach it). Feet at the edge spread by a stride; the
    knees or thighs there, which straddle the hips, by less."""
    spread = [np.ptp(hull[hull[:, 1] >= hull[:, 1].max() - 1.0, 0]) / np.ptp(hull[:, 1])
              for hull in ends.hulls if hull[:, 1].max() >= rows - 1]  # fmt: skip
    return float(np.median(spread)) if spread else float("inf")


def axis_lines(ends: wc.Outlines, f: float, c: Array, height_m: float, step: int,
               R: Array | None = None, rows: int | None = None) -> tuple[Array, Array]:  # fmt: skip
    """Head-top and axis-bottom points (N, 2): `ends_along` with the head read along ``R``'s
    verticals (when given) and the body's centres, the head moved back by the trunk's lean
    (`LEAN_LEAD`, toward where the walker comes from), averaged over ``step`` frames. Where a
    silhouette reaches the last of the image's ``rows``, its axis meets that row halfway
    between the legs' outer edges there (`bottom_middles`, `LEGS_SPREAD_MAX`)."""
    n = len(ends.hulls)
    up = np.tile([0.0, -1.0], (n, 1))
    vert = None
    if R is not None and ends.heads is not None:
        vert = wc.image_verticals(f, c, R, np.asarray(ends.heads))
    cents = wc.body_centres(ends, f, c, height_m)
    head, foot = wc.ends_along(ends, up, vertical=vert, centroids=cents)
    if rows is not None:
        # the thighs swing about the hips, so at the edge they straddle the body's axis; the
        # head-centroid axis, extrapolated past a centroid nearer the head, leans outward
        middle = bottom_middles(ends, rows)
        foot[:, 0] = np.where(np.isfinite(middle), middle, foot[:, 0])
    labels = np.zeros(n, np.int64) if ends.walks is None else ends.walks
    for k in np.unique(labels):
        sel = labels == k
        x = ends.centroids[sel, 0]
        way = float(np.sign(x[-1] - x[0])) if x.size > 1 else 0.0
        head[sel, 0] -= way * LEAN_LEAD * (foot[sel, 1] - head[sel, 1])
    head = wc.smooth_over(ends.frames, ends.walks, head, step)
    foot = wc.smooth_over(ends.frames, ends.walks, foot, step)
    return head, foot


def fit_verticals(
    ends: wc.Outlines,
    f: float,
    c: Array,
    height_m: float,
    step: int,
    rng: np.random.Generator,
    focal_rel: float = 0.0,
    n_boot: int = BOOTSTRAP,
    rows: int | None = None,
) -> tuple[float, float, Array, Array, dict[str, float]]:
    """Pitch, roll (radians), the lines' head and foot points, and the sigmas (degrees) of the
    pitch and roll: a block bootstrap over the frames, the focal length's spread
    (``focal_rel``) and the lean's (`walker_calibration.MODEL_LEAN_RAD`). Given the image's
    ``rows`` (the legs at its edge, `LEGS_SPREAD_MAX`), the pitch is read from lines that meet
    the bottom edge between the legs (`axis_lines`), the roll still from the head-centroid
    axis: at the edge the trailing shin or thigh leans the legs' middle along the walk (round
    7: roll -3.0 degrees with 30 % cut, -0.9 on the axis)."""
    pitch, roll, head, foot, sigma = _verticals(ends, f, c, height_m, step, rng, focal_rel,
                                                n_boot)  # fmt: skip
    if rows is None:
        return pitch, roll, head, foot, sigma
    pitch, _, head, foot, tilted = _verticals(ends, f, c, height_m, step, rng, focal_rel,
                                              n_boot, rows)  # fmt: skip
    for key in ("pitch_deg", "pitch_model_deg"):
        sigma[key] = tilted[key]
    return pitch, roll, head, foot, sigma


def _verticals(
    ends: wc.Outlines,
    f: float,
    c: Array,
    height_m: float,
    step: int,
    rng: np.random.Generator,
    focal_rel: float,
    n_boot: int,
    rows: int | None = None,
) -> tuple[float, float, Array, Array, dict[str, float]]:
    """`fit_verticals` with one rule for the lines' bottom: ``rows`` as `axis_lines` takes it."""
    head, foot = axis_lines(ends, f, c, height_m, step, rows=rows)
    pitch, roll = wc.vanishing_pose(wc.vertical_vanishing_point(head, foot), c, f)
    for _ in range(wc.VERTICAL_PASSES):
        head, foot = axis_lines(ends, f, c, height_m, step, wc.rotation(pitch, roll), rows)
        pitch, roll = wc.vanishing_pose(wc.vertical_vanishing_point(head, foot), c, f)
    N = len(head)
    block = max(3, N // 8, step)
    boot = []
    for _ in range(n_boot):
        starts = rng.integers(0, max(1, N - block + 1), size=int(np.ceil(N / block)))
        idx = np.concatenate([np.arange(s, s + block) for s in starts])[:N]
        boot.append(wc.vanishing_pose(wc.vertical_vanishing_point(head[idx], foot[idx]), c, f))
    b = np.degrees(np.array(boot))
    model_p, model_r = [], []
    V = wc.vertical_vanishing_point(head, foot)
    for sign in (-1.0, 1.0):
        if focal_rel:
            p, r = wc.vanishing_pose(V, c, f * (1.0 + sign * focal_rel))
            model_p.append(np.degrees(p - pitch))
            model_r.append(np.degrees(r - roll))
        # a walker leaning by the lean's spread more or less than the one assumed
        lead = sign * wc.MODEL_LEAN_RAD * (wc.HEAD_TOP_FRACTION - wc.HIP_FRACTION)
        moved = head.copy()
        moved[:, 0] += lead * (foot[:, 1] - head[:, 1])
        p, r = wc.vanishing_pose(wc.vertical_vanishing_point(moved, foot), c, f)
        model_p.append(np.degrees(p - pitch))
        model_r.append(np.degrees(r - roll))

    def model_sd(d: list[float]) -> float:
        return float(np.sqrt(np.sum(np.square(d)) / 2.0))

    sigma = {
        "pitch_deg": float(np.hypot(np.std(b[:, 0], ddof=1), model_sd(model_p))),
        "roll_deg": float(np.hypot(np.std(b[:, 1], ddof=1), model_sd(model_r))),
        # the focal length's and the lean's shares: the same for every walk of one camera
        "pitch_model_deg": model_sd(model_p),
        "roll_model_deg": model_sd(model_r),
    }
    return pitch, roll, head, foot, sigma


def candidate_heights(head: Array, foot: Array, f: float, c: Array, R: Array, height_m: float,
                      ratios: Sequence[float] = SPAN_RATIOS) -> tuple[Array, Array]:  # fmt: skip
    """Camera heights (G,) and the walker's distances (G,) along the optical axis at which a
    person whose image spans ``ratios`` times the median visible rows puts the median head top
    where it is seen."""
    span = float(np.median(foot[:, 1] - head[:, 1]))
    u = np.median(head, axis=0)
    d = np.array([(u[0] - c[0]) / f, (u[1] - c[1]) / f, 1.0]) @ R  # camera -> world, z = 1
    depth = f * height_m / (np.asarray(ratios, float) * span)
    return wc.HEAD_TOP_FRACTION * height_m - depth * d[2], depth


def _smooth(y: Array) -> Array:
    """A running mean over three grid heights (the ends over two): the tracker's stochastic
    fit scatters the mean overlap by about 0.01 from one height to the next."""
    p = np.concatenate([y[:1], y, y[-1:]])
    return (p[:-2] + p[1:-1] + p[2:]) / 3.0


def _edge(h: Array, y: Array) -> tuple[float, int, int]:
    """Where the fit stops gaining (`EDGE_DELTA` under the smoothed curve's best), in the grid's
    order (the person's image growing), interpolated between the grid heights; with the index
    of the best and of the first height past the edge."""
    s = _smooth(y)
    k = int(np.argmax(s))
    j = int(np.flatnonzero(s[: k + 1] >= s[k] - EDGE_DELTA)[0])
    if j == 0:
        return float(h[0]), k, j
    t = (s[k] - EDGE_DELTA - s[j - 1]) / max(s[j] - s[j - 1], 1e-12)
    return float(h[j - 1] + np.clip(t, 0.0, 1.0) * (h[j] - h[j - 1])), k, j


def head_row_origin(camera: Camera, mask: NDArray[np.bool_], height_m: float) -> Array | None:
    """The floor point (2,) under a walker of ``height_m`` whose head top is seen on ``mask``'s
    top row (at the top rows' mean column), for a silhouette cut by the image's bottom edge;
    None for one that is not, or a head row that looks at or below the head's height."""
    box = mask_box(mask)
    if box is None or box[3] < camera.size[1] - 1:
        return None
    band = mask[box[1] : box[1] + max(1, round(wc.HEAD_BAND * (box[3] - box[1] + 1)))]
    u = float(np.nonzero(band)[1].mean())
    o, d = camera.pixel_ray(np.array([[u, box[1] - 0.5]]))
    d = d[0]
    rise = wc.HEAD_TOP_FRACTION * height_m - float(o[2])
    if abs(d[2]) < 1e-9 or rise / d[2] <= 0.0:
        return None
    return np.asarray(o[:2] + rise / d[2] * d[:2], np.float64)


class HeadRowStart(SequenceTracker):
    """A lone camera's tracker that starts a walker cut by the image's bottom edge under the
    head row (`head_row_origin`) for the camera it is given: the product's start, the floor
    point under the silhouette's lowest row, is the edge's, too far by what the edge hides."""

    def _start_origin(
        self, masks: list[NDArray[np.bool_]], origin: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        start = head_row_origin(self.cameras[0], masks[0], self.model.height_m)
        return super()._start_origin(masks, origin) if start is None else start


def track_cut(frames: Sequence[NDArray[np.bool_]], camera: Camera, height_m: float,
              fps: float, config: TrackerConfig) -> list[FrameEstimate | None]:  # fmt: skip
    """The `Tracker`'s passes over ``frames`` seen by ``camera`` alone (seed 0), a walker cut
    by the bottom edge started where the head row puts them (`HeadRowStart`)."""
    tracker = Tracker(config, sequence=HeadRowStart)
    res = tracker.track(lambda: ([m] for m in frames), [camera], height_m, fps, seed=0)
    return res.estimates


def _upright(h: Array, y: Array, pelvis: Array, floor: float) -> tuple[float, int, int]:
    """`_edge`, moved up the grid to where the fit's median sacrum (``pelvis``) first reaches
    ``floor`` (interpolated), when the fit is crouched there; the index past it is the edge's
    for the end-of-grid test (past the grid: ``len(h)``)."""
    best, k, j = _edge(h, y)
    up = np.flatnonzero(pelvis[j:] >= floor)
    if up.size == 0:
        return float(h[-1]), k, len(h)
    q = j + int(up[0])
    if q == j:
        return best, k, j
    t = (floor - pelvis[q - 1]) / max(pelvis[q] - pelvis[q - 1], 1e-12)
    return max(best, float(h[q - 1] + np.clip(t, 0.0, 1.0) * (h[q] - h[q - 1]))), k, q


def fit_height(
    frames: Sequence[NDArray[np.bool_]],
    heights: Array,
    depths: Array,
    f: float,
    c: Array,
    size: tuple[int, int],
    pitch: float,
    roll: float,
    height_m: float,
    fps: float,
    dist: Array | None,
    config: TrackerConfig,
    rng: np.random.Generator,
) -> HeightCurve:
    """The `Tracker`'s mean overlap over ``frames`` for each camera height (the walker started
    under the head row, `track_cut`), and its best: where the overlap stops gaining, no lower
    than where the fit stops crouching (`PELVIS_MIN`)."""
    rows, bases = [], []
    for h in heights:
        cam = _camera(f, c, size, pitch, roll, float(h), dist)
        estimates = track_cut(frames, cam, height_m, fps, config)
        rows.append([np.nan if e is None else e.overlap for e in estimates])
        bases.append([np.full(3, np.nan) if e is None else e.points["sacrum"]
                      for e in estimates])  # fmt: skip
        # a fit whose sacrum rides above a walker's is a model standing on its toes below the
        # edge to reach the head: not a camera a walker explains; the grid stops at the first
        z = np.array([b[2] for b in bases[-1]], np.float64)
        if np.any(np.isfinite(z)) and np.nanmedian(z) > PELVIS_MAX * height_m:
            break
    fits = np.array(rows, np.float64)
    ok = np.all(np.isfinite(fits), axis=0)
    fits = fits[:, ok]
    if fits.shape[1] < 5:
        return HeightCurve(heights, fits, float("nan"), float("inf"), float("nan"), 0.0,
                           np.empty((0, 3)))  # fmt: skip
    Z = np.array([[b[2] for b in row] for row in bases], float)[:, ok]
    pelvis = np.full(len(heights), np.nan)
    pelvis[: len(Z)] = np.median(Z, axis=1)
    lifted = np.flatnonzero(pelvis > PELVIS_MAX * height_m)
    used = int(lifted[0]) if lifted.size else len(heights)
    if used < 3:
        return HeightCurve(heights, fits, float("nan"), float("inf"), float("nan"), 0.0,
                           np.empty((0, 3)), pelvis, used)  # fmt: skip
    mean = fits[:used].mean(axis=1)
    floor_p = PELVIS_MIN * height_m
    best, k, j = _upright(heights[:used], mean, pelvis[:used], floor_p)
    last = used - 1
    # cut short by a lifted fit, the curve may end at its edge; else an edge in the last two
    # heights may go on rising past the grid
    end = last if used < len(heights) else last - 1
    # the gain over the smallest person tried, whose feet end above the edge
    prominence = float(_smooth(mean)[k] - mean[0])
    T = fits.shape[1]
    block = max(3, T // 6)
    draws = []
    # an edge at the first height (the curve may rise below it) or at the grid's end is not
    # found
    edges = 0
    for _ in range(BOOTSTRAP):
        starts = rng.integers(0, max(1, T - block + 1), size=int(np.ceil(T / block)))
        idx = np.concatenate([np.arange(s, s + block) for s in starts])[:T]
        hb, _, jb = _upright(heights[:used], fits[:used, idx].mean(axis=1),
                             np.median(Z[:used, idx], axis=1), floor_p)  # fmt: skip
        edges += int(jb == 0 or jb > end)
        draws.append(hb)
    # one resample in twenty with its edge at the grid's end: the edge is not found
    lost = j == 0 or j > end or edges > BOOTSTRAP / 20
    sigma = float("inf") if lost else float(np.std(draws, ddof=1))
    near = int(np.argmin(np.abs(heights[:used] - best)))
    B = np.array(bases[near], np.float64)[ok]
    # the walker's distance as the fit placed them (along the optical axis), not the grid's
    axis = wc.rotation(pitch, roll)[2]
    depth = float(np.nanmedian((B - np.array([0.0, 0.0, heights[near]])) @ axis))
    B[:, 2] = 0.0
    crouched = best > _edge(heights[:used], mean)[0] + 1e-9
    return HeightCurve(heights, fits, best, sigma, depth, prominence, B, pelvis, used, crouched)


def calibrate_cut_walker(
    masks: MaskSource,
    size: tuple[int, int],
    height_m: float,
    *,
    fps: float,
    focal_px: float | None = None,
    hfov_deg: float | None = None,
    dist: Sequence[float] | None = None,
    height_sigma_m: float = 0.01,
    config: TrackerConfig | None = None,
    rng: np.random.Generator | None = None,
    name: str = "cam",
    table: str = "cam_1",
    ratios: Sequence[float] = SPAN_RATIOS,
    track_frames: int = TRACK_FRAMES,
) -> wc.WalkerCalibration:
    """Calibrate a camera whose image cuts the walker's feet (see the module's doc).

    ``masks()`` replays the walk's silhouettes from the first frame each time it is called
    (read twice: the outlines, then the frames the tracker fits); ``fps`` is their frame rate.
    Without ``focal_px`` or ``hfov_deg`` the focal length is a typical phone's
    (`DEFAULT_HFOV_DEG`), said in ``focal_source`` and ``detail``. The result is a
    `walker_calibration.WalkerCalibration` (``method`` "body model"), refused with the reason
    when the body model's fit cannot tell the height. ``ratios`` (the person's image over
    the visible rows, one camera height each) and ``track_frames`` set the grid.
    """
    given = wc.focal_length(size, height_m, focal_px, hfov_deg)
    source = "given" if given is not None else "assumed"
    f = given if given is not None else wc.focal_length(size, height_m, None, DEFAULT_HFOV_DEG)
    assert f is not None
    w, h = int(size[0]), int(size[1])
    c = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    dvec = None if dist is None else np.asarray(dist, np.float64)
    rng = rng or np.random.default_rng(0)
    ends = wc.silhouette_outlines(masks(), (w, h), keep_cut_bottom=True)
    n = len(ends.hulls)

    def refuse(why: str) -> wc.WalkerCalibration:
        return wc.WalkerCalibration(camera=None, refusal=why, frames_used=n, feet_cut=True,
                                    method="body model", focal_source=source)  # fmt: skip

    if n < wc.MIN_FRAMES:
        return refuse(
            f"only {n} frames show the walker with the head in view and cut by the bottom "
            f"edge alone ({wc.MIN_FRAMES} needed): record a longer walk across the middle of "
            "the image, the whole person in view"
        )
    if dvec is not None and np.any(dvec):
        K = np.array([[f, 0.0, c[0]], [0.0, f, c[1]], [0.0, 0.0, 1.0]])
        ends = _undistorted(ends, K, dvec)
    head0, foot0 = wc.ends_along(ends, np.tile([0.0, -1.0], (n, 1)))
    rows = foot0[:, 1] - head0[:, 1]
    along = np.median(foot0 - head0, axis=0)
    along /= np.linalg.norm(along)
    across = np.array([-along[1], along[0]])
    if float(np.ptp(foot0 @ across) / np.median(rows)) < wc.MIN_TRAVEL:
        return refuse(
            "the walk is too short, or straight at the camera: the walker crosses less than "
            f"{wc.MIN_TRAVEL} of their own height across the image; walk the whole way across "
            "the view"
        )
    step = wc.step_frames(ends, across)
    focal_rel = ASSUMED_FOCAL_REL if given is None else 0.0
    # the knees or thighs at the edge rather than the feet: the rules of `LEGS_SPREAD_MAX`
    legs = leg_spread(ends, h) < LEGS_SPREAD_MAX
    pitch, roll, head, foot, sig = fit_verticals(ends, f, c, height_m, step, rng, focal_rel,
                                                  rows=h if legs else None)  # fmt: skip
    R = wc.rotation(pitch, roll)
    heights, depths = candidate_heights(head, foot, f, c, R, height_m, ratios)
    every = max(1, round(fps / TRACK_FPS))
    picked = ends.frames[::every]
    if picked.size > track_frames:
        first = (picked.size - track_frames) // 2
        picked = picked[first : first + track_frames]
    want = {int(i) for i in picked}
    frames = [np.asarray(m, bool) for i, m in enumerate(masks()) if i in want and m is not None]
    curve = fit_height(frames, heights, depths, f, c, (w, h), pitch, roll, height_m,
                       fps / every, dvec, config or TrackerConfig(), rng)  # fmt: skip
    tried = f"{heights.min():.2f}-{heights.max():.2f} m"
    lifted = ""
    if curve.used < len(heights):
        lifted = (f"; the fits from {heights[curve.used]:.2f} m on lift the sacrum above "
                  f"{PELVIS_MAX:.2f} of the height (no walker's: not used)")  # fmt: skip
    if curve.used < 3:
        return refuse(
            f"the feet are cut by the bottom of the image on {ends.cut_bottom} of {ends.seen} "
            f"frames, and the body model reaches the head only standing on its toes from every "
            f"camera height tried ({tried}{lifted}): aim the camera so the feet are in view, "
            "or give --calib"
        )
    if not np.isfinite(curve.sigma) or curve.sigma > MAX_GRID_SIGMA_M:
        where = "at the end of" if not np.isfinite(curve.sigma) else "loosely within"
        return refuse(
            f"the feet are cut by the bottom of the image on {ends.cut_bottom} of {ends.seen} "
            f"frames, and the body model's fit cannot tell the camera's height: its best "
            f"({curve.best:.2f} m) lies {where} the heights tried ({tried}{lifted}); aim the "
            "camera so the whole person, feet included, is in view, or calibrate it "
            "(gaitwatch calibrate board / floor) and give --calib"
        )
    if curve.prominence < MIN_PROMINENCE:
        best_overlap = float(curve.overlaps[: curve.used].mean(axis=1).max())
        return refuse(
            f"the feet are cut by the bottom of the image on {ends.cut_bottom} of {ends.seen} "
            f"frames, and the body model fits about as well from every camera height tried "
            f"({tried}: mean overlap {best_overlap:.3f} at best, "
            f"{curve.prominence:.3f} above the lowest): the camera's height cannot be told; aim "
            "the camera so the feet are in view, or give --calib"
        )
    cam_h = curve.best
    order = np.argsort(heights)
    ratio = float(np.interp(cam_h, heights[order], np.asarray(ratios, float)[order]))
    if 1.0 - 1.0 / ratio > MAX_CUT_SHARE:
        return refuse(
            f"the feet are cut by the bottom of the image on {ends.cut_bottom} of {ends.seen} "
            f"frames, and at the height the body model finds ({cam_h:.2f} m) "
            f"{1.0 - 1.0 / ratio:.0%} of the walker is below the edge (more than "
            f"{MAX_CUT_SHARE:.0%} cannot be calibrated within 3 cm): move the camera back or "
            "aim it lower so more of the legs is in view, or give --calib"
        )
    shares = (
        curve.sigma,  # the frames' scatter
        curve.depth * np.radians(sig["pitch_deg"]),  # the head row fixes h - D tan(pitch)
        cam_h * height_sigma_m / height_m,  # the stated height
        EDGE_MODEL_M,  # what lies below the edge
        UPRIGHT_MODEL_M if curve.crouched else 0.0,  # the walker's legs against the model's
    )
    sigma_h = float(np.sqrt(np.sum(np.square(shares))))
    # what another walk of the same camera and person would not average away: the pitch's
    # model share (focal length, lean), the stated height, the edge, the legs against the model
    shared_h = float(np.sqrt(np.sum(np.square(
        (curve.depth * np.radians(sig["pitch_model_deg"]), *shares[2:])))))  # fmt: skip
    cam, angle = wc._floor_frame(f, c, R, cam_h, curve.bases, (w, h), dvec, name, table)
    tilt, rolld = wc.pose_angles(cam)
    if source == "assumed":
        lens = f"focal {f:.0f} px assumed (a phone's {DEFAULT_HFOV_DEG:g}-degree view; give " \
               "--focal or --hfov if known)"  # fmt: skip
    else:
        lens = f"focal {f:.0f} px given"
    mean = curve.overlaps[: curve.used].mean(axis=1)
    said = ""
    if legs:
        said = "; the legs, not the feet, at the edge: the tilt read between them"
    if curve.crouched:
        said += "; the height where the fit stops crouching"
    detail = (
        f"the feet cut by the image's bottom on {ends.cut_bottom} of {ends.seen} frames: tilt "
        f"and roll from {n} head-axis lines, {lens}; the height from the body model, whose fit "
        f"over {curve.overlaps.shape[1]} frames stops gaining at {cam_h:.2f} m (mean overlap "
        f"{mean.max():.3f} at best; {mean[0]:.3f} / {mean[-1]:.3f} at {heights[0]:.2f} / "
        f"{heights[curve.used - 1]:.2f} m{lifted}{said}), the walker "
        f"{curve.depth:.1f} m away, {max(0.0, 1.0 - 1.0 / ratio):.0%} of them below the edge "
        f"({CUT_CAVEAT})"
    )
    return wc.WalkerCalibration(
        camera=cam,
        refusal=None,
        height_m=float(cam.center[2]),
        pitch_deg=tilt,
        roll_deg=rolld,
        focal_px=f,
        sigma={
            "height_m": sigma_h,
            "pitch_deg": sig["pitch_deg"],
            "roll_deg": sig["roll_deg"],
            "focal_px": f * focal_rel,
        },
        focal_given=given is not None,
        frames_used=n,
        residual_px=float("nan"),
        walk_angle_deg=angle,
        lean_rad=wc.WALK_LEAN_RAD,
        feet_cut=True,
        method="body model",
        focal_source=source,
        detail=detail,
        sigma_shared={
            "height_m": shared_h,
            "pitch_deg": sig["pitch_model_deg"],
            "roll_deg": sig["roll_model_deg"],
            "focal_px": f * focal_rel,
        },
    )


def _undistorted(ends: wc.Outlines, K: Array, dist: Array) -> wc.Outlines:
    """The outlines' points moved to where an undistorted lens would draw them."""

    def und(p: Array) -> Array:
        q = cv2.undistortPoints(np.asarray(p, np.float64).reshape(-1, 1, 2), K, dist, P=K)
        return q.reshape(-1, 2)

    heads = None if ends.heads is None else und(ends.heads)
    return replace(
        ends, hulls=[und(hh) for hh in ends.hulls], centroids=und(ends.centroids), heads=heads
    )


#: A walk's own (unshared) share of a sigma is taken as at least this fraction of it, so that
#: no walk's weight in `combine_walks` is unbounded.
MIN_OWN_SHARE = 0.1


def angles_rotation(tilt_deg: float, roll_deg: float) -> Array:
    """The world -> camera rotation (`walker_calibration.rotation`, looking along +y) of the
    camera whose `walker_calibration.pose_angles` are ``tilt_deg`` and ``roll_deg``."""
    p = np.radians(tilt_deg)
    r = np.arcsin(np.clip(np.sin(np.radians(roll_deg)) / max(np.cos(p), 1e-9), -1.0, 1.0))
    return wc.rotation(float(p), float(r))


def combine_walks(walks: Sequence[wc.WalkerCalibration]) -> wc.WalkerCalibration:
    """One camera from the body-model calibrations (`calibrate_cut_walker`) of several walks it
    saw, as the daemon refines a camera whose image cuts the feet.

    For each of the camera's height, tilt and roll, with q_i a walk's value, sigma_i its sigma
    and s_i its shared share (`WalkerCalibration.sigma_shared`: what every walk of the camera
    has in common, which no number of walks averages away)::

        r_i^2 = max(sigma_i^2 - s_i^2, (MIN_OWN_SHARE sigma_i)^2)     # the walk's own
        w_i = 1 / r_i^2,  q = sum w_i q_i / sum w_i
        sigma^2 = B / sum w_i + sum w_i s_i^2 / sum w_i,  B = max(1, chi^2 / (k - 1))

    B (Birge's ratio) widens the result when the walks disagree more than their own sigmas
    say. The camera is the tightest walk's (its floor frame: x along that walk), moved to the
    combined height, tilt and roll. ValueError for no walks, a refused one, or walks of
    different image sizes or focal lengths.
    """
    if not walks:
        raise ValueError("no walks to combine")
    if any(w.camera is None for w in walks):
        raise ValueError("combine only walks that calibrated (camera not None)")
    ref = min(walks, key=lambda w: w.sigma["height_m"])
    assert ref.camera is not None
    for w in walks:
        assert w.camera is not None
        if w.camera.size != ref.camera.size or abs(w.focal_px - ref.focal_px) > 1e-6:
            raise ValueError(
                f"walks of different cameras: {w.camera.size} at {w.focal_px:.1f} px against "
                f"{ref.camera.size} at {ref.focal_px:.1f} px"
            )
    k = len(walks)
    out: dict[str, float] = {}
    sig: dict[str, float] = {}
    shared: dict[str, float] = {}
    for key, attr in (("height_m", "height_m"), ("pitch_deg", "pitch_deg"),
                      ("roll_deg", "roll_deg")):  # fmt: skip
        q = np.array([getattr(w, attr) for w in walks], np.float64)
        tot = np.array([w.sigma[key] for w in walks], np.float64)
        s = np.minimum(np.array([w.sigma_shared.get(key, 0.0) for w in walks]), tot)
        own2 = np.maximum(tot**2 - s**2, (MIN_OWN_SHARE * tot) ** 2)
        wt = 1.0 / own2
        mean = float(np.sum(wt * q) / np.sum(wt))
        birge = max(1.0, float(np.sum(wt * (q - mean) ** 2)) / (k - 1)) if k > 1 else 1.0
        s2 = float(np.sum(wt * s**2) / np.sum(wt))
        out[key] = mean
        sig[key] = float(np.sqrt(birge / np.sum(wt) + s2))
        shared[key] = float(np.sqrt(s2))
    sig["focal_px"] = ref.sigma["focal_px"]
    shared["focal_px"] = ref.sigma_shared.get("focal_px", ref.sigma["focal_px"])
    # R_ref = rotation(tilt_ref, roll_ref) Rw^T: Rw^T (about the vertical) is the walk's frame
    Rw_T = angles_rotation(ref.pitch_deg, ref.roll_deg).T @ ref.camera.R
    R = angles_rotation(out["pitch_deg"], out["roll_deg"]) @ Rw_T
    C = np.array(ref.camera.center, np.float64)
    C[2] = out["height_m"]
    c = ref.camera
    cam = Camera(c.name, c.size, c.K, c.dist, cv2.Rodrigues(R)[0].ravel(), -R @ C, c.table)
    tilt, roll = wc.pose_angles(cam)
    each = " / ".join(f"{w.height_m:.2f}" for w in walks)
    detail = (
        f"{k} walks with the feet cut, combined by their own sigmas: camera heights {each} m, "
        f"tilts {' / '.join(f'{w.pitch_deg:.1f}' for w in walks)} degrees; the tightest walk: "
        f"{ref.detail}"
    ) if k > 1 else ref.detail  # fmt: skip
    return replace(
        ref,
        camera=cam,
        height_m=float(cam.center[2]),
        pitch_deg=tilt,
        roll_deg=roll,
        sigma=sig,
        sigma_shared=shared,
        frames_used=sum(w.frames_used for w in walks),
        detail=detail,
    )
