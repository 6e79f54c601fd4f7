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

Recommended use::

    from gaitwatch.tracker.silhouette import SilhouetteExtractor
    ext = SilhouetteExtractor()
    mask = ext.apply(frame)        # (H, W) bool
    info = ext.last                # SilhouetteInfo | None
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = ["SegmentationParams", "SilhouetteExtractor", "SilhouetteInfo"]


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
    """

    work_width: int = 320
    history: int = 500
    var_threshold: float = 24.0
    warmup_frames: int = 30
    learning_rate: float = 0.002
    diff_threshold: float = 40.0
    shadow_ratio: tuple[float, float] = (0.45, 0.92)
    min_area_frac: float = 0.004
    max_area_frac: float = 0.6
    aspect_range: tuple[float, float] = (0.8, 6.0)
    open_px: int = 3
    close_px: int = 7
    merge_margin: float = 0.15
    freeze_margin: float = 0.25
    freeze_max_frames: int = 3000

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
    """

    area: int
    bbox: tuple[int, int, int, int]
    centroid: tuple[float, float]
    foot: tuple[float, float]
    frame_size: tuple[int, int]

    @property
    def area_frac(self) -> float:
        """Area as a fraction of the frame."""
        return self.area / float(self.frame_size[0] * self.frame_size[1])


def _kernel(size: int) -> NDArray[np.uint8] | None:
    if size <= 1:
        return None
    return np.asarray(cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size)), np.uint8)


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
            self._bg = self._to_work(bg).astype(np.float32)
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
            return np.where(raw == 255, np.uint8(255), np.uint8(0))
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
        shadow = (ratio >= lo) & (ratio <= hi) & (chroma.max(axis=2) < 0.04)
        return np.where(fg & ~shadow, np.uint8(255), np.uint8(0))

    def _clean(self, fg: NDArray[np.uint8]) -> NDArray[np.uint8]:
        if self._open is not None:
            fg = np.asarray(cv2.morphologyEx(fg, cv2.MORPH_OPEN, self._open), np.uint8)
        if self._close is not None:
            fg = np.asarray(cv2.morphologyEx(fg, cv2.MORPH_CLOSE, self._close), np.uint8)
        return fg

    def _select(
        self, fg: NDArray[np.uint8]
    ) -> tuple[NDArray[np.uint8], tuple[int, int, int, int]] | None:
        """The largest person-sized blob (plus the fragments touching its box), or None."""
        p = self.params
        wh = fg.shape[0] * fg.shape[1]
        n, labels, stats, _ = cv2.connectedComponentsWithStats(fg, connectivity=8)
        if n <= 1:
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
        if not ok.any():
            return None
        best = int(np.argmax(np.where(ok, areas, -1))) + 1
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
        ys, xs = np.nonzero(mask)
        box = (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1)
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
            if self._freeze_box is not None and _overlap(box, self._freeze_box) > 0.8:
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
        self.last = _describe(full)
        if self.last is None:
            return np.zeros((H, W), np.bool_)
        return full


def _overlap(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> float:
    """Intersection over union of two (x0, y0, x1, y1) boxes."""
    ix = max(0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def _describe(mask: NDArray[np.bool_]) -> SilhouetteInfo | None:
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
    )
