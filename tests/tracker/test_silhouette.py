"""SilhouetteExtractor on synthetic frames and on the real walking videos of ../shared/data."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest

from gaitwatch.tracker.silhouette import SegmentationParams, SilhouetteExtractor

REPO_ROOT = Path(__file__).resolve().parents[2]
DATA = REPO_ROOT.parent / "shared" / "data"

H, W = 360, 640


def _room(rng: np.random.Generator) -> np.ndarray:
    """A textured, static 'room': smooth gradient plus fixed texture."""
    y, x = np.mgrid[0:H, 0:W]
    base = np.stack([60 + 0.1 * x, 80 + 0.15 * y, 100 + 0.05 * (x + y)], axis=2)
    base += rng.normal(0, 6, size=(H, W, 3))
    return np.clip(base, 0, 255).astype(np.uint8)


def _noisy(img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Sensor noise (sigma 2 grey levels), drawn from a small bank so long runs stay quick."""
    bank = _NOISE.get(id(rng))
    if bank is None:
        bank = _NOISE[id(rng)] = [rng.normal(0, 2.0, (H, W, 3)) for _ in range(6)]
    return np.clip(img + bank[int(rng.integers(len(bank)))], 0, 255).astype(np.uint8)


_NOISE: dict[int, list[np.ndarray]] = {}


def _person(frame: np.ndarray, x: int, y_top: int = 60, w: int = 50, h: int = 220) -> None:
    """Paint a person-like blob (torso + head) with its own colour."""
    frame[y_top + 40 : y_top + h, x : x + w] = (30, 40, 200)
    cx = x + w // 2
    cv2.circle(frame, (cx, y_top + 20), 18, (40, 60, 180), -1)


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum()) / float((a | b).sum())


def test_empty_room_gives_empty_mask() -> None:
    rng = np.random.default_rng(0)
    room = _room(rng)
    ext = SilhouetteExtractor()
    for _ in range(60):
        mask = ext.apply(_noisy(room, rng))
    assert mask.shape == (H, W) and mask.dtype == np.bool_
    assert not mask.any()
    assert ext.last is None


def test_walking_person_found_at_full_resolution() -> None:
    rng = np.random.default_rng(1)
    room = _room(rng)
    ext = SilhouetteExtractor()
    for _ in range(40):  # empty room first: the background is learnt
        ext.apply(_noisy(room, rng))
    for x in range(40, 500, 8):
        frame = _noisy(room, rng)
        _person(frame, x)
        canvas = np.zeros((H, W, 3), np.uint8)
        _person(canvas, x)  # the same shape painted on a blank canvas
        truth = canvas.any(axis=2)
        mask = ext.apply(frame)
    assert _iou(mask, truth) > 0.85
    info = ext.last
    assert info is not None
    x0, y0, bw, bh = info.bbox
    assert abs(x0 - x) <= 4 and abs(y0 - 62) <= 4 and abs(bh - 218) <= 6
    assert abs(info.foot[0] - (x + 25)) <= 3 and abs(info.foot[1] - 279) <= 3
    assert info.area == int(mask.sum())


def test_person_standing_still_is_not_absorbed() -> None:
    rng = np.random.default_rng(2)
    room = _room(rng)
    ext = SilhouetteExtractor(SegmentationParams(learning_rate=0.02))
    for _ in range(40):
        ext.apply(_noisy(room, rng))
    for x in range(100, 300, 10):  # walk in ...
        frame = _noisy(room, rng)
        _person(frame, x)
        ext.apply(frame)
    areas = []
    for _ in range(250):  # ... and stand still for 5 time constants of the adaptation
        frame = _noisy(room, rng)
        _person(frame, 300)
        areas.append(ext.apply(frame).sum())
    assert areas[-1] > 0.9 * areas[0] > 0


def test_stationary_false_blob_is_learnt_away_eventually() -> None:
    rng = np.random.default_rng(3)
    room = _room(rng)
    params = SegmentationParams(learning_rate=0.05, freeze_max_frames=50)
    ext = SilhouetteExtractor(params)
    for _ in range(40):
        ext.apply(_noisy(room, rng))
    moved = room.copy()
    _person(moved, 300)  # e.g. a coat hung on the door: never moves
    for _ in range(200):
        mask = ext.apply(_noisy(moved, rng))
    assert not mask.any()


def _shadowed_person(seed: int) -> Iterator[tuple[SilhouetteExtractor, np.ndarray, np.ndarray]]:
    """Each segmentation mode (MOG2, background image) after 40 frames of an empty room, its
    room and a frame of a person with a cast shadow on the floor beside them (the floor's
    colours at 70 % brightness)."""
    rng = np.random.default_rng(seed)
    room = _room(rng)
    for ext in (SilhouetteExtractor(), SilhouetteExtractor(background=room)):
        for _ in range(40):
            ext.apply(_noisy(room, rng))
        frame = _noisy(room, rng)
        frame[250:300, 330:480] = (frame[250:300, 330:480] * 0.7).astype(np.uint8)
        _person(frame, 280)
        yield ext, room, frame


def test_shadow_is_dropped() -> None:
    for ext, _, frame in _shadowed_person(4):
        mask = ext.apply(frame)
        assert mask[150, 305]  # on the person
        assert mask[260:300, 360:480].mean() < 0.05  # the shadow is not


def test_a_grey_head_over_a_grey_wall_is_kept_and_the_floor_shadow_is_not() -> None:
    """A head of the wall's hue, darker (grey hair over a grey wall) passes both shadow tests;
    above a body it is the person's (`SegmentationParams.shadow_cap`), while a cast shadow
    beside the feet, with no body below it, is still dropped."""
    for ext, room, frame in _shadowed_person(6):
        head = np.zeros((H, W), np.uint8)
        cv2.circle(head, (305, 80), 18, 1, -1)
        grey = head.astype(bool)
        frame[grey] = (room[grey] * 0.7).astype(np.uint8)  # the wall's colour, darker
        mask = ext.apply(frame)
        assert mask[grey].mean() > 0.8  # the head is the person's
        assert mask[260:300, 360:480].mean() < 0.05  # the floor shadow is not


def test_small_blob_is_not_a_person() -> None:
    rng = np.random.default_rng(5)
    room = _room(rng)
    ext = SilhouetteExtractor(background=room)
    frame = _noisy(room, rng)
    frame[100:110, 100:110] = 255  # a cat, or a reflection: 0.04 % of the frame
    mask = ext.apply(frame)
    assert not mask.any() and ext.last is None


def test_wide_flat_blob_is_not_a_person() -> None:
    rng = np.random.default_rng(6)
    room = _room(rng)
    ext = SilhouetteExtractor(background=room)
    frame = _noisy(room, rng)
    frame[300:330, 50:550] = (0, 255, 0)  # a sofa-sized change, 0.06 tall per wide
    assert not ext.apply(frame).any()


def test_background_image_of_wrong_size_is_refused() -> None:
    rng = np.random.default_rng(7)
    ext = SilhouetteExtractor(background=np.zeros((100, 100, 3), np.uint8))
    with pytest.raises(ValueError, match="background image is 100x100"):
        ext.apply(_room(rng))


def test_bad_params_are_refused() -> None:
    with pytest.raises(ValueError, match="min_area_frac"):
        SegmentationParams(min_area_frac=0.7)
    with pytest.raises(ValueError, match="work_width"):
        SegmentationParams(work_width=4)


def _video_frames(path: Path, last: int, every: int = 1) -> list[np.ndarray]:
    """Frames 0, every, 2 * every ... up to `last` (the others are only grabbed: quicker)."""
    cap = cv2.VideoCapture(str(path))
    frames = []
    for i in range(last + 1):
        ok = cap.grab()
        if not ok:
            break
        if i % every == 0:
            frames.append(cap.retrieve()[1])
    cap.release()
    return frames


def _require(path: Path) -> None:
    if not path.exists():
        pytest.skip(
            f"{path} is absent (real test data lives in ../shared/data beside the checkout)"
        )


@pytest.mark.shared_data
def test_sarwesh_side_view_walker_is_found() -> None:
    path = DATA / "video-sideview-walk-sarwesh" / "sarwesh.mp4"
    _require(path)
    frames = _video_frames(path, 60)
    ext = SilhouetteExtractor()
    for f in frames:
        mask = ext.apply(f)
    assert mask.shape == (1080, 1920)
    info = ext.last
    assert info is not None
    x, y, w, h = info.bbox
    # MediaPipe (data README) puts the left hip at (1030, 706) and left ankle at (926, 1023)
    for px, py in ((1030, 706), (926, 1023)):
        assert x <= px <= x + w and y <= py <= y + h
    assert 600 <= h <= 800  # the person is about 730 px tall
    assert 0.02 < info.area_frac < 0.1


@pytest.mark.shared_data
def test_sports2d_walker_is_found() -> None:
    path = DATA / "video-sports2d-demo" / "demo.mp4"
    _require(path)
    frames = _video_frames(path, 120, every=2)  # 15 fps is plenty for the background model
    ext = SilhouetteExtractor()
    found_before_entry = 0
    for i, f in enumerate(frames):
        ext.apply(f)
        found_before_entry += 2 * i < 25 and ext.last is not None
    assert found_before_entry == 0  # the walker enters around frame 30
    info = ext.last
    assert info is not None
    x, y, w, h = info.bbox
    for px, py in ((821, 726), (773, 902)):  # MediaPipe left hip and ankle in frame 120
        assert x <= px <= x + w and y <= py <= y + h
    assert h < 600


def test_person_walking_in_during_warm_up_is_not_absorbed() -> None:
    """A person who enters while the model still learns fast keeps a whole silhouette.

    The room is empty for 5 frames, then a slow walker (2 px per frame, so
    most of the body overlaps the previous frame's) crosses for 25 frames,
    all within the 30-frame warm-up.
    """
    rng = np.random.default_rng(3)
    room = _room(rng)
    ext = SilhouetteExtractor()
    for _ in range(5):
        ext.apply(_noisy(room, rng))
    for k in range(25):
        frame = room.copy()
        _person(frame, 200 + 2 * k)
        mask = ext.apply(_noisy(frame, rng))
    truth = np.zeros((H, W), bool)
    painted = room.copy()
    _person(painted, 200 + 2 * 24)
    truth[(painted != room).any(axis=2)] = True
    assert _iou(mask, truth) > 0.85


def test_background_from_the_clip_when_the_person_is_there_from_frame_0() -> None:
    """No empty-room frame: the clip's median makes the background, and masks match truth."""
    from gaitwatch.tracker.silhouette import estimate_background

    rng = np.random.default_rng(11)
    room = _room(rng)
    xs = list(range(60, 540, 8))  # in view from the first frame, crossing the room
    frames, truths = [], []
    for x in xs:
        frame = room.copy()
        _person(frame, x)
        frames.append(_noisy(frame, rng))
        truths.append((frame != room).any(axis=2))
    bg = estimate_background(frames[:: max(1, len(frames) // 30)])
    assert np.abs(bg.astype(int) - room.astype(int)).max(axis=2).mean() < 3.0
    ext = SilhouetteExtractor(background=bg)
    ious = [_iou(ext.apply(f), t) for f, t in zip(frames, truths, strict=True)]
    assert min(ious) > 0.8, min(ious)
    # the first frame too, which MOG2 learnt as background
    mog = SilhouetteExtractor()
    assert _iou(mog.apply(frames[0]), truths[0]) < 0.1


def test_walker_is_followed_not_the_largest_blob() -> None:
    """A large blob jumping on the spot and a smaller one walking: the walker is chosen."""
    rng = np.random.default_rng(12)
    room = _room(rng)
    ext = SilhouetteExtractor(background=room)
    for k in range(40):
        frame = room.copy()
        _person(frame, 520, y_top=40 + (k % 2) * 10, w=70, h=260)  # jumper, larger
        _person(frame, 60 + 6 * k, w=40, h=200)  # walker
        mask = ext.apply(_noisy(frame, rng))
    assert ext.last is not None and ext.last.quality == "ok"
    x0, _, w, _ = ext.last.bbox
    assert abs(x0 - (60 + 6 * 39)) <= 4 and w < 60
    assert not mask[:, 500:].any()


def test_quality_flags_a_cut_body() -> None:
    rng = np.random.default_rng(13)
    room = _room(rng)
    ext = SilhouetteExtractor(background=room)
    frame = room.copy()
    _person(frame, 0)  # its left side at the image edge
    ext.apply(_noisy(frame, rng))
    assert ext.quality == "cut" and ext.last is not None and ext.last.edge
    ext2 = SilhouetteExtractor(background=room)
    ext2.apply(_noisy(room, rng))
    assert ext2.quality == "none" and ext2.last is None


def test_a_walker_whole_again_after_splitting_is_still_the_walker() -> None:
    """Sports2D 156-160: the walker's legs vanish for a frame, come back as a piece of their
    own for three (the torso's piece is followed), then the body is whole again; the whole
    continues the walker, though it overlaps the legs' piece more (before, she was 'not
    seen' for 8 frames and her walk ended there)."""
    from gaitwatch.tracker.silhouette import WalkerSelector

    sel = WalkerSelector(travel=0.25, window=10)
    x = 200
    for _ in range(12):  # walking left, 4 px a frame, 80 px tall
        x -= 4
        assert sel.choose([(x, 90, x + 40, 170)], [2400.0]) == 0
    x -= 4
    assert sel.choose([(x + 8, 90, x + 34, 126)], [800.0]) == 0  # the torso alone
    for _ in range(3):  # torso and legs apart: the torso continues the walker
        x -= 4
        pick = sel.choose([(x + 8, 90, x + 34, 126), (x, 122, x + 42, 170)], [800.0, 1500.0])
        assert pick == 0
    for _ in range(5):  # whole again
        x -= 4
        assert sel.choose([(x, 90, x + 40, 170)], [2300.0]) == 0
