"""Person silhouettes from colour frames by background subtraction.

One `SilhouetteExtractor` per camera turns each BGR frame into a boolean
mask of the person, at the frame's full resolution, which is what the
tracker's likelihood compares its rendered body model against.

Conventions
-----------
- Frames are ``(H, W, 3) uint8`` BGR arrays (what ``cv2.VideoCapture`` gives);
  greyscale ``(H, W)`` frames are accepted too.
- Work happens at a reduced *working width* (``params.work_width``) for speed;
  the mask is resized back to ``(H, W)``.
- Pixel coordinates in `SilhouetteInfo` are full-resolution pixels, x right,
  y down; the foot point is the bottom centre of the silhouette, the pixel
  to send through ``Camera.floor_point`` for the position on the floor.

Background model: OpenCV MOG2 with shadow detection (shadow pixels dropped),
or, when a background image is given, a per-pixel colour difference against
it with the same kind of shadow test. Either adapts slowly to light changes,
but never inside the (dilated) box of the person found in the previous
frames, so a person who stands still is not absorbed into the background.
The freeze lasts at most ``params.freeze_max_frames`` frames, so a false
detection (a moved chair) is eventually learnt away.

Real footage often has the person in view from the first frame, so there
is no empty-room frame: `estimate_background` makes one from frames of the
clip itself (the per-pixel median of frames sampled over the whole clip,
then the median again without the pixels found foreground), and the
extractor then runs in background-image mode. Several moving things
(another person, a jumper, a flare) are told apart by `WalkerSelector`,
which follows every person-sized blob over frames and picks the one that
travels steadily; `walker_mask` is its one-frame form for callers that
hold a previous box. Holes inside the person (clothes the colour of the
wall) are filled, and each frame's `quality` says whether the silhouette is
whole, fragmented, cut by the image edge, or too small to be a person.

Recommended use::

    from gaitwatch.tracker.silhouette import SilhouetteExtractor
    ext = SilhouetteExtractor()
    mask = ext.apply(frame)        # (H, W) bool
    info = ext.last                # SilhouetteInfo | None
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.background import median_background

__all__ = [
    "QUALITY_FLAGS",
    "SegmentationParams",
    "SilhouetteExtractor",
    "SilhouetteInfo",
    "WalkerSelector",
    "estimate_background",
    "quality_runs",
    "walker_mask",
]

# Per-frame silhouette quality, as `SilhouetteExtractor.quality` gives it.
QUALITY_FLAGS = ("ok", "none", "too_small", "fragmented", "cut")


@dataclass(frozen=True)
class SegmentationParams:
    """Tuning of `SilhouetteExtractor`; the defaults suit indoor cameras at 640-1920 px.

    Attributes
    ----------
    work_width : int
        Width in pixels at which segmentation runs (the frame is scaled down,
        keeping its aspect); frames narrower than this are used as they are.
    history : int
        MOG2 history length in frames.
    var_threshold : float
        MOG2 squared Mahalanobis distance for foreground.
    warmup_frames : int
        Frames during which the model learns fast (MOG2's own 1/n rate), so
        it settles in seconds after start-up.
    learning_rate : float
        Adaptation rate after warm-up (per frame; 0.002 at 20 fps is a time
        constant of about 25 s): slow, so a person walking through is not learnt.
    diff_threshold : float
        With a background image: colour distance (0-441, Euclidean in BGR)
        above which a pixel is foreground.
    shadow_ratio : tuple[float, float]
        With a background image: a pixel whose brightness is this fraction of
        the background's, with little colour change, is a shadow (dropped).
    min_area_frac : float
        Smallest person blob, as a fraction of the frame area.
    max_area_frac : float
        Largest person blob (a global light change gives a huge one).
    aspect_range : tuple[float, float]
        Allowed bbox height / width of a person blob (upright, walking).
    open_px, close_px : int
        Kernel sizes (working pixels) of the morphological opening (removes
        speckle) and closing (fills holes, joins limbs).
    merge_margin : float
        Fragments (at most half the person's area) whose box lies inside the
        person's box grown by this fraction of its size are merged into the
        person (a limb cut off by a chair leg).
    freeze_margin : float
        Learning is frozen in the person's box grown by this fraction.
    freeze_max_frames : int
        The longest a region stays frozen while the blob does not move.
    fill_hole_frac : float
        Holes inside the person smaller than this fraction of its area are
        filled (clothes the colour of what is behind them); larger ones (the
        gap between an arm and the body) are kept.
    shadow_chroma, shadow_texture, shadow_window : float, float, int
        With a background image, a shadow pixel also keeps the background's
        colour direction (chromaticity change below ``shadow_chroma``) and its
        texture (normalised cross-correlation above ``shadow_texture`` over
        ``shadow_window`` working pixels).
    blur_px : int
        Gaussian blur (working pixels, odd; 0 or 1: none) applied before the
        difference against a background image, against compression blocks
        and sensor noise.
    shadow_cap : float
        Shadow pixels within this fraction of the image's height above a run of
        foreground as long are kept as the person (a grey head over a grey wall);
        0 keeps none.
    walker_travel, walker_window : float, int
        A followed blob whose centre travelled at least ``walker_travel`` of
        its height over its last ``walker_window`` frames walks, and is
        preferred to a larger one that does not (`WalkerSelector`).
    """

    work_width: int = 320
    history: int = 500
    var_threshold: float = 24.0
    warmup_frames: int = 30
    learning_rate: float = 0.002
    diff_threshold: float = 25.0
    shadow_ratio: tuple[float, float] = (0.45, 0.92)
    min_area_frac: float = 0.004
    max_area_frac: float = 0.6
    aspect_range: tuple[float, float] = (0.8, 6.0)
    open_px: int = 3
    close_px: int = 7
    merge_margin: float = 0.15
    freeze_margin: float = 0.25
    freeze_max_frames: int = 3000
    fill_hole_frac: float = 0.08
    shadow_chroma: float = 0.06
    shadow_texture: float = 0.5
    shadow_window: int = 5
    blur_px: int = 3
    walker_travel: float = 0.25
    walker_window: int = 30
    shadow_cap: float = 0.1

    def __post_init__(self) -> None:
        if self.work_width < 32:
            raise ValueError(f"work_width must be >= 32 pixels, got {self.work_width}")
        if not 0.0 <= self.learning_rate <= 1.0:
            raise ValueError(f"learning_rate must be in [0, 1], got {self.learning_rate}")
        if not 0.0 < self.min_area_frac < self.max_area_frac <= 1.0:
            raise ValueError(
                "need 0 < min_area_frac < max_area_frac <= 1, got "
                f"{self.min_area_frac} and {self.max_area_frac}"
            )
        lo, hi = self.aspect_range
        if not 0.0 < lo < hi:
            raise ValueError(
                f"aspect_range must be (low, high) with 0 < low < high, got {self.aspect_range}"
            )


@dataclass(frozen=True)
class SilhouetteInfo:
    """Where the person blob of the last frame is, in full-resolution pixels.

    Attributes
    ----------
    area : int
        Number of mask pixels.
    bbox : tuple[int, int, int, int]
        ``(x, y, width, height)`` of the mask.
    centroid : tuple[float, float]
        Mean ``(x, y)`` of the mask pixels.
    foot : tuple[float, float]
        Bottom centre ``(x, y)``: mean x of the lowest rows of the mask, and
        the bbox's bottom edge; the point that touches the floor.
    frame_size : tuple[int, int]
        ``(width, height)`` of the frame.
    pieces : int
        Blobs the silhouette was joined from (1: whole; more: fragmented).
    edge : bool
        The silhouette touches a border of the image (the body is cut).
    quality : str
        One of `QUALITY_FLAGS`: "ok", "cut" (touches the border),
        "fragmented" (joined from pieces, or much smaller or shorter than
        the same blob usually is: legs lost against a wall of their colour).
    """

    area: int
    bbox: tuple[int, int, int, int]
    centroid: tuple[float, float]
    foot: tuple[float, float]
    frame_size: tuple[int, int]
    pieces: int = 1
    edge: bool = False
    quality: str = "ok"

    @property
    def area_frac(self) -> float:
        """Area as a fraction of the frame."""
        return self.area / float(self.frame_size[0] * self.frame_size[1])


def _kernel(size: int) -> NDArray[np.uint8] | None:
    if size <= 1:
        return None
    return np.asarray(cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size)), np.uint8)


def estimate_background(
    frames: Sequence[NDArray[np.uint8]], *, threshold: float = 30.0, grow_px: int = 3
) -> NDArray[np.uint8]:
    """An image of the static scene from frames of a clip in which people move.

    The first estimate is the per-pixel median of the frames; pixels of a
    frame farther than ``threshold`` from it (the person, grown by
    ``grow_px``) are then left out and the median is taken again over the
    rest, so a person who lingers over a third of the frames is not half
    kept. Where every frame was left out, the first median stays.

    Parameters
    ----------
    frames : sequence of (H, W, 3) uint8 ndarray
        At least 3 frames of one camera, e.g. 25-60 sampled evenly over the
        whole clip (frames close in time see the person at the same place).
    threshold : float
        Colour distance (Euclidean in BGR) from the first median beyond which
        a pixel is someone passing.
    grow_px : int
        Dilation of those pixels (the blurred edge of a moving body).

    Returns
    -------
    (H, W, 3) uint8 ndarray

    Raises
    ------
    ValueError
        Fewer than 3 frames, or frames of different sizes.

    Examples
    --------
    >>> import numpy as np
    >>> room = np.full((40, 60, 3), 100, np.uint8)
    >>> frames = [room.copy() for _ in range(9)]
    >>> for k, f in enumerate(frames):
    ...     f[10:30, 5 * k : 5 * k + 8] = 250  # someone walking across
    >>> bool((estimate_background(frames) == room).all())
    True
    """
    if len(frames) < 3:
        raise ValueError(f"need at least 3 frames to estimate a background, got {len(frames)}")
    shapes = {np.asarray(f).shape for f in frames}
    if len(shapes) != 1:
        raise ValueError(f"frames of one camera must share one size, got {sorted(shapes)}")
    dtypes = {np.asarray(f).dtype for f in frames}
    if dtypes != {np.dtype(np.uint8)}:
        raise ValueError(f"frames must be uint8 images as decoded, got {sorted(map(str, dtypes))}")
    # the arithmetic of the two medians is compiled over the uint8 samples (`background`):
    # the same bytes as numpy's float32 medians and sort, without their 184 MB float copy
    stack = np.stack([np.asarray(f) for f in frames], axis=0)
    if stack.ndim == 3:
        stack = stack[..., None]
    out = median_background(stack, threshold, _kernel(2 * grow_px + 1))
    return out[..., 0] if np.asarray(frames[0]).ndim == 2 else out


Box = tuple[int, int, int, int]  # x0, y0, x1, y1 (exclusive), pixels
MIN_TRAVEL_FRAMES = 9  # frames a blob is followed before its travel is judged


def _iou(a: Box, b: Box) -> float:
    """Intersection over union of two (x0, y0, x1, y1) boxes."""
    ix = max(0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def _same_blob(a: Box, b: Box) -> float:
    """How well box b continues box a: their IoU, or (no overlap) a closeness below 0.1."""
    iou = _iou(a, b)
    if iou > 0.0:
        return iou
    h = max(a[3] - a[1], 1)
    d = np.hypot(0.5 * (a[0] + a[2] - b[0] - b[2]), 0.5 * (a[1] + a[3] - b[1] - b[3]))
    return 0.1 * max(0.0, 1.0 - d / (0.5 * h)) if d < 0.5 * h else 0.0


@dataclass
class _Track:
    box: Box
    history: deque[tuple[float, float, float]]  # centre x, height, area per matched frame
    missing: int = 0

    def travel(self) -> float:
        """Steady horizontal travel per frame over the history, in body heights.

        A rate, so a blob followed for a few frames compares with an old one;
        from the medians of the history's thirds, which must advance the same
        way (arms and legs thrown out on the spot move the box, not its medians).
        """
        n = len(self.history)
        if n < MIN_TRAVEL_FRAMES:
            return 0.0
        x = np.array([e[0] for e in self.history])
        a, b, c = (float(np.median(p)) for p in np.array_split(x, 3))
        if (b - a) * (c - b) <= 0.0:
            return 0.0
        h = float(np.median([e[1] for e in self.history]))
        return abs(c - a) / max(h, 1.0) / (2.0 * n / 3.0)

    def usual(self, k: int) -> float:
        """Median of history entry k (1: height, 2: area)."""
        return float(np.median([e[k] for e in self.history]))


class WalkerSelector:
    """Follows person-sized blobs over frames and picks the one that walks.

    Each frame's candidate boxes are matched to the blobs followed so far
    (by overlap); a followed blob whose centre has travelled at least
    ``travel`` of its height over ``window`` matched frames (its rate over at
    least its last `MIN_TRAVEL_FRAMES`, at most ``window``) walks.
    The chosen blob is kept while it is seen (within ``max_gap`` frames); a
    walking one replaces a chosen one that does not walk (a jumper on the
    spot, a flare); with none chosen, the walking one or else the largest
    is taken. Pure bookkeeping on boxes, in any pixel units.

    Examples
    --------
    >>> sel = WalkerSelector(travel=0.25, window=10)
    >>> for k in range(16):  # a large still blob, and a smaller one walking right
    ...     pick = sel.choose([(0, 0, 40, 100), (50 + 4 * k, 0, 70 + 4 * k, 60)], [4000, 1200])
    >>> pick
    1
    """

    def __init__(self, travel: float = 0.25, window: int = 30, max_gap: int = 10) -> None:
        self.travel, self.window, self.max_gap = travel, window, max_gap
        self.tracks: list[_Track] = []
        self.chosen: _Track | None = None

    def choose(self, boxes: Sequence[Box], areas: Sequence[float]) -> int | None:
        """Index of the walker among this frame's candidate boxes, or None (not seen now)."""
        matched: dict[int, _Track] = {}
        pairs = sorted(
            ((_same_blob(t.box, b), ti, bi) for ti, t in enumerate(self.tracks)
             for bi, b in enumerate(boxes)),
            reverse=True,
        )  # fmt: skip
        if self.chosen is not None:
            # the walker is matched first: when a walker split into pieces (a torso and legs
            # apart for a few frames, Sports2D 157-159) is whole again, the whole continues
            # the walker, not the track of the piece it overlaps best
            mine = [p for p in pairs if self.tracks[p[1]] is self.chosen]
            pairs = mine + [p for p in pairs if self.tracks[p[1]] is not self.chosen]
        used: set[int] = set()
        for score, ti, bi in pairs:
            if score <= 0.0 or ti in used or bi in matched:
                continue
            used.add(ti)
            matched[bi] = self.tracks[ti]
        for bi, b in enumerate(boxes):
            track = matched.get(bi)
            if track is None:
                track = _Track(b, deque(maxlen=self.window))
                self.tracks.append(track)
                matched[bi] = track
            track.box, track.missing = b, 0
            track.history.append((0.5 * (b[0] + b[2]), float(b[3] - b[1]), float(areas[bi])))
        seen = {id(t) for t in matched.values()}
        for t in self.tracks:
            if id(t) not in seen:
                t.missing += 1
        self.tracks = [t for t in self.tracks if t.missing <= self.max_gap]
        if self.chosen is not None and self.chosen.missing > self.max_gap:
            self.chosen = None
        by_track = {id(t): bi for bi, t in matched.items()}
        rate = self.travel / max(self.window - 1, 1)  # walking: this many heights a frame
        walking = [t for t in matched.values() if t.travel() >= rate]
        best_walker = max(walking, key=lambda t: t.travel(), default=None)
        # a walker takes over from a chosen blob that does not walk (never from one that does:
        # a jumper's box can drift as fast, measured in the heights of its half-seen body)
        if self.chosen is None or (best_walker is not None and self.chosen.travel() < rate):
            if best_walker is not None:
                self.chosen = best_walker
            elif boxes:
                self.chosen = matched[int(np.argmax(areas))]
        if self.chosen is None or id(self.chosen) not in by_track:
            return None
        return by_track[id(self.chosen)]

    def usual_area(self) -> float | None:
        """Median area of the chosen blob over its recent frames."""
        return None if self.chosen is None else self.chosen.usual(2)

    def usual_height(self) -> float | None:
        """Median box height of the chosen blob over its recent frames."""
        return None if self.chosen is None else self.chosen.usual(1)


def walker_mask(
    mask: NDArray[np.bool_], previous_box: Box | None, *, min_area: int = 1
) -> NDArray[np.bool_]:
    """The one blob of ``mask`` that continues ``previous_box``, or the largest one.

    Parameters
    ----------
    mask : (H, W) bool ndarray
        Foreground that may hold several blobs (people, a pet, a flare).
    previous_box : (x0, y0, x1, y1) or None
        Where the walker was in the previous frame (pixels, exclusive ends).
    min_area : int
        Blobs smaller than this many pixels are ignored.

    Returns
    -------
    (H, W) bool ndarray
        Only that blob (all False when there is none, or none continues the box).

    Examples
    --------
    >>> import numpy as np
    >>> m = np.zeros((20, 30), bool); m[2:18, 2:8] = True; m[5:15, 20:28] = True
    >>> int(walker_mask(m, (19, 4, 27, 14)).sum()), int(walker_mask(m, None).sum())
    (80, 96)
    """
    m = np.asarray(mask, np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
    best, best_score = 0, 0.0
    for i in range(1, n):
        area = int(stats[i, cv2.CC_STAT_AREA])
        if area < min_area:
            continue
        x, y, w, h = (int(v) for v in stats[i, :4])
        score = (
            float(area) if previous_box is None else _same_blob(previous_box, (x, y, x + w, y + h))
        )
        if score > best_score:
            best, best_score = i, score
    if best == 0:
        return np.zeros(m.shape, np.bool_)
    return np.asarray(labels == best)


def quality_runs(flags: dict[int, str], flag: str) -> list[tuple[int, int]]:
    """Runs ``(first, last)`` of consecutive frame indices whose quality is ``flag``.

    >>> quality_runs({0: "ok", 1: "cut", 2: "cut", 3: "ok", 5: "cut"}, "cut")
    [(1, 2), (5, 5)]
    """
    runs: list[tuple[int, int]] = []
    for i in sorted(k for k, v in flags.items() if v == flag):
        if runs and i == runs[-1][1] + 1:
            runs[-1] = (runs[-1][0], i)
        else:
            runs.append((i, i))
    return runs


def fill_holes(mask: NDArray[np.uint8], max_area: float) -> NDArray[np.uint8]:
    """``mask`` (255 on) with its inner holes of at most ``max_area`` pixels filled."""
    contours, hierarchy = cv2.findContours(mask, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    if hierarchy is None:
        return mask
    holes = [
        c
        for c, h in zip(contours, hierarchy[0], strict=True)
        if h[3] >= 0 and cv2.contourArea(c) <= max_area
    ]
    if not holes:
        return mask
    out = mask.copy()
    cv2.drawContours(out, holes, -1, 255, thickness=cv2.FILLED)
    return out


class SilhouetteExtractor:
    """Background subtraction for one camera, frame by frame.

    Parameters
    ----------
    params : SegmentationParams, optional
        Tuning; defaults when None.
    background : (H, W, 3) uint8 ndarray, optional
        An image of the empty scene. When given, foreground is the colour
        difference against it (adapted slowly outside the person); otherwise
        MOG2 learns the background from the first frames.

    Examples
    --------
    >>> import numpy as np
    >>> bg = np.full((240, 320, 3), 90, np.uint8)
    >>> ext = SilhouetteExtractor(background=bg)
    >>> frame = bg.copy(); frame[60:200, 140:180] = 220
    >>> mask = ext.apply(frame)
    >>> mask.shape, bool(mask[130, 160]), bool(mask[10, 10])
    ((240, 320), True, False)
    """

    def __init__(
        self, params: SegmentationParams | None = None, background: NDArray[np.uint8] | None = None
    ) -> None:
        self.params = params or SegmentationParams()
        self.last: SilhouetteInfo | None = None
        self.frames = 0
        self._background_input = background
        self._bg: NDArray[np.float32] | None = None  # working-size background image (image mode)
        self._mog: cv2.BackgroundSubtractorMOG2 | None = None
        self._work_size: tuple[int, int] | None = None  # (w, h)
        self._frame_size: tuple[int, int] | None = None
        self._freeze_box: tuple[int, int, int, int] | None = None  # working pixels x0 y0 x1 y1
        self._freeze_age = 0
        # whether a frame after the first showed nobody: the first frame then
        # held only the room, and a person found later walked in
        self._seen_empty = False
        self._open = _kernel(self.params.open_px)
        self._close = _kernel(self.params.close_px)
        self._walker = WalkerSelector(self.params.walker_travel, self.params.walker_window)
        # what the last frame's silhouette is like: one of QUALITY_FLAGS
        self.quality = "none"
        self._pieces = 1

    # -- set-up -----------------------------------------------------------------------------

    def _setup(self, frame: NDArray[np.uint8]) -> None:
        h, w = frame.shape[:2]
        self._frame_size = (w, h)
        scale = min(1.0, self.params.work_width / float(w))
        self._work_size = (max(1, round(w * scale)), max(1, round(h * scale)))
        if self._background_input is not None:
            bg = np.asarray(self._background_input)
            if bg.shape[:2] != (h, w):
                raise ValueError(
                    f"background image is {bg.shape[1]}x{bg.shape[0]} but frames are {w}x{h}; "
                    "give a background taken by the same camera at the same resolution"
                )
            self._bg = self._blur(self._to_work(bg)).astype(np.float32)
        else:
            p = self.params
            self._mog = cv2.createBackgroundSubtractorMOG2(
                history=p.history, varThreshold=p.var_threshold, detectShadows=True
            )

    def _to_work(self, frame: NDArray[np.uint8]) -> NDArray[np.uint8]:
        img = frame if frame.ndim == 3 else cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
        assert self._work_size is not None
        if (img.shape[1], img.shape[0]) == self._work_size:
            return np.ascontiguousarray(img)
        return np.asarray(cv2.resize(img, self._work_size, interpolation=cv2.INTER_AREA), np.uint8)

    def _blur(self, small: NDArray[np.uint8]) -> NDArray[np.uint8]:
        k = self.params.blur_px
        if k <= 1:
            return small
        k += 1 - k % 2  # an odd kernel
        return np.asarray(cv2.GaussianBlur(small, (k, k), 0), np.uint8)

    # -- the per-frame step -----------------------------------------------------------------

    def apply(self, frame_bgr: NDArray[np.uint8]) -> NDArray[np.bool_]:
        """The person mask of one frame.

        Parameters
        ----------
        frame_bgr : (H, W, 3) or (H, W) uint8 ndarray

        Returns
        -------
        (H, W) bool ndarray
            True on the person; all False when no person-sized blob is seen
            (then ``self.last`` is None).
        """
        frame = np.asarray(frame_bgr)
        if frame.dtype != np.uint8 or frame.ndim not in (2, 3):
            raise ValueError(f"expected an (H, W, 3) uint8 frame, got {frame.dtype} {frame.shape}")
        if self._frame_size is None:
            self._setup(frame)
        assert self._frame_size is not None and self._work_size is not None
        if (frame.shape[1], frame.shape[0]) != self._frame_size:
            raise ValueError(
                f"frame size changed from {self._frame_size[0]}x{self._frame_size[1]} to "
                f"{frame.shape[1]}x{frame.shape[0]}; use one extractor per camera and resolution"
            )
        small = self._to_work(frame)
        if self._bg is not None:
            small = self._blur(small)  # against compression blocks (image mode only)
        fg = self._foreground(small)
        fg = self._clean(fg)
        person = self._select(fg)
        self._learn(small, person)
        self.frames += 1
        return self._full_mask(person)

    def _foreground(self, small: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """Raw foreground (255) of a working-size frame, shadows dropped; does not learn."""
        if self._mog is not None:
            raw = self._mog.apply(small, learningRate=0.0 if self.frames > 0 else 1.0)
            # MOG2 marks shadows 127 and foreground 255
            fg_mog = np.where(raw == 255, np.uint8(255), np.uint8(0))
            return fg_mog | self._shadow_cap(
                fg_mog, np.where(raw == 127, np.uint8(255), np.uint8(0))
            )
        assert self._bg is not None
        img = small.astype(np.float32)
        diff = np.sqrt(((img - self._bg) ** 2).sum(axis=2))
        fg = diff > self.params.diff_threshold
        # shadow: darker by a bounded ratio with the colour direction kept
        bright_bg = self._bg.sum(axis=2) + 1.0
        ratio = img.sum(axis=2) / bright_bg
        lo, hi = self.params.shadow_ratio
        chroma = np.abs(
            img / (img.sum(axis=2, keepdims=True) + 1.0) - self._bg / bright_bg[..., None]
        )
        # ... and the background's texture kept: a cast shadow darkens the grass blade by
        # blade, while grey clothes over a grey wall replace its texture with their own
        texture = _texture_match(img.sum(axis=2), bright_bg, self.params.shadow_window)
        shadow = (
            (ratio >= lo)
            & (ratio <= hi)
            & (chroma.max(axis=2) < self.params.shadow_chroma)
            & (texture > self.params.shadow_texture)
        )
        kept = np.where(fg & ~shadow, np.uint8(255), np.uint8(0))
        return kept | self._shadow_cap(kept, np.where(fg & shadow, np.uint8(255), np.uint8(0)))

    def _shadow_cap(self, fg: NDArray[np.uint8], shadow: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """The "shadow" pixels (255) that cap a body: solid pieces (they survive the opening)
        lying within ``shadow_cap`` of the image's height above a run of foreground as long.

        A grey head over a lighter grey wall is darker with the wall's hue, which the
        shadow tests take for a shadow: the harness's heavy walkers lost their heads on
        half the frames and were read up to 0.18 m too far (docs/tracker-decisions.md,
        round 10). A cast shadow lies on the floor round the feet, with no body below it.
        """
        k = round(self.params.shadow_cap * fg.shape[0])
        if k < 2 or not shadow.any():
            return np.zeros_like(fg)
        solid = shadow
        if self._open is not None:
            solid = np.asarray(cv2.morphologyEx(shadow, cv2.MORPH_OPEN, self._open), np.uint8)
        # whole pieces only: a head fits in the band; a grey shirt reaches above it, and
        # half a torso would make the silhouette's top jump from frame to frame
        n, labels = cv2.connectedComponents(solid, connectivity=8)
        if n <= 1:  # outlines only: the opening took them all
            return np.zeros_like(fg)
        # a body pixel has foreground on each of the k rows from it down; a cap pixel
        # has a body pixel within the k rows from it down
        column = np.ones((k, 1), np.uint8)
        outside = {"borderType": cv2.BORDER_CONSTANT, "borderValue": 0}
        body = cv2.erode(fg, column, anchor=(0, 0), **outside)
        reach = cv2.dilate(body, column, anchor=(0, 0), **outside)
        inside = np.bincount(labels[reach > 0], minlength=n)
        total = np.bincount(labels.ravel(), minlength=n)
        whole = inside >= 0.9 * total
        whole[0] = False
        return np.where(whole[labels], np.uint8(255), np.uint8(0))

    def _clean(self, fg: NDArray[np.uint8]) -> NDArray[np.uint8]:
        if self._open is not None:
            fg = np.asarray(cv2.morphologyEx(fg, cv2.MORPH_OPEN, self._open), np.uint8)
        if self._close is not None:
            fg = np.asarray(cv2.morphologyEx(fg, cv2.MORPH_CLOSE, self._close), np.uint8)
        return fg

    def _select(
        self, fg: NDArray[np.uint8]
    ) -> tuple[NDArray[np.uint8], tuple[int, int, int, int]] | None:
        """The walker's blob (plus the fragments within its box, holes filled), or None.

        Sets ``self.quality``: "none" (no foreground), "too_small" (nothing
        person-sized), else "cut" (touches the image border), "fragmented"
        (joined from pieces, or much smaller than it usually is) or "ok".
        """
        p = self.params
        wh = fg.shape[0] * fg.shape[1]
        n, labels, stats, _ = cv2.connectedComponentsWithStats(fg, connectivity=8)
        if n <= 1:
            self._walker.choose([], [])
            self.quality = "none"
            return None
        areas = stats[1:, cv2.CC_STAT_AREA]
        widths = stats[1:, cv2.CC_STAT_WIDTH].astype(np.float64)
        heights = stats[1:, cv2.CC_STAT_HEIGHT].astype(np.float64)
        aspect = heights / np.maximum(widths, 1.0)
        ok = (
            (areas >= p.min_area_frac * wh)
            & (areas <= p.max_area_frac * wh)
            & (aspect >= p.aspect_range[0])
            & (aspect <= p.aspect_range[1])
        )
        candidates = [int(i) + 1 for i in np.flatnonzero(ok)]
        boxes = [
            (int(stats[i, 0]), int(stats[i, 1]), int(stats[i, 0] + stats[i, 2]),
             int(stats[i, 1] + stats[i, 3]))
            for i in candidates
        ]  # fmt: skip
        pick = self._walker.choose(boxes, [float(stats[i, cv2.CC_STAT_AREA]) for i in candidates])
        if pick is None:
            self.quality = "too_small" if not candidates else "none"
            return None
        best = candidates[pick]
        x, y, w, h = (int(v) for v in stats[best, :4])
        mx, my = p.merge_margin * w, p.merge_margin * h
        gx0, gy0, gx1, gy1 = x - mx, y - my, x + w + mx, y + h + my
        keep = [best]
        min_frag = 0.1 * p.min_area_frac * wh
        max_frag = 0.5 * stats[best, cv2.CC_STAT_AREA]
        for i in range(1, n):
            area = stats[i, cv2.CC_STAT_AREA]
            if i == best or not min_frag <= area <= max_frag:
                continue
            # only a piece that lies within the person's grown box (a limb cut off by a
            # chair leg), never a large change that merely touches it (sun flare, a door)
            fx, fy, fw, fh = stats[i, :4]
            if fx >= gx0 and fx + fw <= gx1 and fy >= gy0 and fy + fh <= gy1:
                keep.append(i)
        mask = np.isin(labels, keep).astype(np.uint8) * 255
        mask = fill_holes(mask, p.fill_hole_frac * float(stats[best, cv2.CC_STAT_AREA]))
        ys, xs = np.nonzero(mask)
        box = (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1)
        extra = sum(int(stats[i, cv2.CC_STAT_AREA]) for i in keep[1:])
        usual = self._walker.usual_area() or 0.0
        if box[0] <= 0 or box[1] <= 0 or box[2] >= fg.shape[1] or box[3] >= fg.shape[0]:
            self.quality = "cut"
        elif (
            extra > 0.1 * stats[best, cv2.CC_STAT_AREA]
            or stats[best, cv2.CC_STAT_AREA] < 0.5 * usual
            or box[3] - box[1] < 0.8 * (self._walker.usual_height() or 0.0)
        ):
            self.quality = "fragmented"
        else:
            self.quality = "ok"
        self._pieces = len(keep)
        return mask, box

    def _learn(
        self,
        small: NDArray[np.uint8],
        person: tuple[NDArray[np.uint8], tuple[int, int, int, int]] | None,
    ) -> None:
        """Update the background everywhere except around the person."""
        p = self.params
        if person is not None:
            x0, y0, x1, y1 = person[1]
            mx, my = p.freeze_margin * (x1 - x0), p.freeze_margin * (y1 - y0)
            wh = self._work_size
            assert wh is not None
            box = (
                max(0, int(x0 - mx)),
                max(0, int(y0 - my)),
                min(wh[0], int(np.ceil(x1 + mx))),
                min(wh[1], int(np.ceil(y1 + my))),
            )
            if self._freeze_box is not None and _iou(box, self._freeze_box) > 0.8:
                self._freeze_age += 1  # not moving: the freeze may be a false detection
            else:
                self._freeze_age = 0
            self._freeze_box = box
        else:
            self._freeze_box = None
            self._freeze_age = 0
            self._seen_empty = self._seen_empty or self.frames > 0
        frozen = self._freeze_box is not None and self._freeze_age < p.freeze_max_frames
        warm = self.frames < p.warmup_frames
        if self._mog is not None:
            if self.frames == 0:
                return  # the first apply already initialised the model from this frame
            rate = 1.0 / (self.frames + 1) if warm else p.learning_rate
            feed = small
            # Frozen during warm-up too once the room was seen empty: a person
            # who walks in while the model still learns fast would otherwise be
            # half absorbed within a second. A person there from the first frame
            # is in the initial background, so the fast learning must wash
            # their ghost out instead.
            if frozen and (self._seen_empty or not warm):
                # show the model its own background inside the box, so it learns nothing there
                feed = small.copy()
                bx0, by0, bx1, by1 = self._freeze_box  # type: ignore[misc]
                bgimg = self._mog.getBackgroundImage()
                if bgimg is not None and bgimg.shape == small.shape:
                    feed[by0:by1, bx0:bx1] = bgimg[by0:by1, bx0:bx1]
            self._mog.apply(feed, learningRate=rate)
            return
        assert self._bg is not None
        rate = p.learning_rate
        if rate <= 0.0:
            return
        weight = np.full(small.shape[:2], rate, np.float32)
        if person is not None:
            weight[person[0] > 0] = 0.0
        if frozen:
            bx0, by0, bx1, by1 = self._freeze_box  # type: ignore[misc]
            weight[by0:by1, bx0:bx1] = 0.0
        self._bg += weight[..., None] * (small.astype(np.float32) - self._bg)

    def _full_mask(
        self, person: tuple[NDArray[np.uint8], tuple[int, int, int, int]] | None
    ) -> NDArray[np.bool_]:
        assert self._frame_size is not None
        W, H = self._frame_size
        if person is None:
            self.last = None
            return np.zeros((H, W), np.bool_)
        small_mask = person[0]
        if (W, H) != (small_mask.shape[1], small_mask.shape[0]):
            full = cv2.resize(small_mask, (W, H), interpolation=cv2.INTER_LINEAR) > 127
        else:
            full = small_mask > 0
        self.last = _describe(full, pieces=self._pieces, quality=self.quality)
        if self.last is None:
            return np.zeros((H, W), np.bool_)
        return full


def _texture_match(a: NDArray[np.float32], b: NDArray[np.float32], win: int) -> NDArray[np.float32]:
    """Local normalised cross-correlation (-1..1) of two grey images over win x win windows.

    Flat windows (no texture to compare) read 1, so a shadow on a plain floor
    is still recognised by its brightness and colour.
    """
    k = (win, win)
    ma, mb = cv2.blur(a, k), cv2.blur(b, k)
    va = np.maximum(cv2.blur(a * a, k) - ma * ma, 0.0)
    vb = np.maximum(cv2.blur(b * b, k) - mb * mb, 0.0)
    cov = cv2.blur(a * b, k) - ma * mb
    flat = vb < 4.0  # grey levels^2 (summed BGR): no texture in the background here
    ncc = cov / np.sqrt(va * vb + 1e-6)
    return np.where(flat, np.float32(1.0), ncc).astype(np.float32)


def _describe(
    mask: NDArray[np.bool_], pieces: int = 1, quality: str = "ok"
) -> SilhouetteInfo | None:
    """Area, box, centroid and foot point of a full-resolution mask (None when empty)."""
    ys, xs = np.nonzero(mask)
    if ys.size == 0:
        return None
    x0, x1, y0, y1 = int(xs.min()), int(xs.max()), int(ys.min()), int(ys.max())
    h = y1 - y0 + 1
    low = ys >= y1 - max(1, int(0.05 * h))  # the lowest 5 % of the silhouette: the feet
    return SilhouetteInfo(
        area=int(ys.size),
        bbox=(x0, y0, x1 - x0 + 1, h),
        centroid=(float(xs.mean()), float(ys.mean())),
        foot=(float(xs[low].mean()), float(y1)),
        frame_size=(mask.shape[1], mask.shape[0]),
        pieces=pieces,
        quality=quality,
        edge=x0 <= 0 or y0 <= 0 or x1 >= mask.shape[1] - 1 or y1 >= mask.shape[0] - 1,
    )
