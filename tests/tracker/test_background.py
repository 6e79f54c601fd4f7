"""The compiled background median gives the bytes the numpy float32 version gave.

`reference` is `silhouette.estimate_background` as it was before the
compiled version (016c58b): medians and sort over a float32 copy. The
compiled one must agree with it to the byte, on random frames (every
rounding case: even and odd counts, ties, halves, all samples far) and on a
walking person whose pixels are left out.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray

from gaitwatch.tracker.background import sorting_network
from gaitwatch.tracker.silhouette import _kernel, estimate_background


def reference(frames: list[NDArray[np.uint8]], threshold: float, grow_px: int) -> NDArray[np.uint8]:
    stack = np.stack([np.asarray(f) for f in frames], axis=-1).astype(np.float32)
    if stack.ndim == 3:
        stack = stack[:, :, None, :]
    first = np.median(stack, axis=-1)
    far = np.sqrt(((stack - first[..., None]) ** 2).sum(axis=2)) > threshold
    kernel = _kernel(2 * grow_px + 1)
    if kernel is not None:
        far = np.stack(
            [cv2.dilate(far[..., k].astype(np.uint8), kernel) > 0 for k in range(far.shape[-1])],
            axis=-1,
        )
    stack[np.broadcast_to(far[:, :, None, :], stack.shape)] = np.nan
    kept = (~far).sum(axis=-1)
    ordered = np.sort(stack, axis=-1)
    at = (*ordered.shape[:3], 1)
    lo = np.broadcast_to(np.clip((kept - 1) // 2, 0, None)[..., None, None], at)
    hi = np.broadcast_to(np.clip(kept // 2, 0, None)[..., None, None], at)
    second = 0.5 * (
        np.take_along_axis(ordered, lo, axis=-1)[..., 0]
        + np.take_along_axis(ordered, hi, axis=-1)[..., 0]
    )
    out = np.where((kept > 0)[..., None], second, first)
    out = np.clip(np.rint(out), 0, 255).astype(np.uint8)
    return out[..., 0] if np.asarray(frames[0]).ndim == 2 else out


def walking(n: int, rng: np.random.Generator, room: NDArray[np.int64] | None = None) -> list:
    """A noisy room with a bright block crossing it (and lingering over a third of the frames)."""
    room = rng.integers(60, 200, (41, 57, 3)).astype(int) if room is None else room
    frames = []
    for k in range(n):
        f = np.clip(room + rng.integers(-25, 26, room.shape), 0, 255).astype(np.uint8)
        x = 20 if k < n // 3 else (3 * k) % 45
        f[4:33, x : x + 9] = 250
        frames.append(f)
    return frames


@pytest.mark.parametrize("n", [3, 4, 9, 50, 51, 70])
@pytest.mark.parametrize("threshold,grow_px", [(30.0, 3), (12.5, 0), (45.0, 1)])
def test_same_bytes_as_numpy(n: int, threshold: float, grow_px: int) -> None:
    rng = np.random.default_rng(n)
    noise = [rng.integers(0, 256, (23, 31, 3), dtype=np.uint8) for _ in range(n)]
    walk = walking(n, rng)
    grey = [f[..., 1].copy() for f in walk]
    for frames in (noise, walk, grey):
        got = estimate_background(frames, threshold=threshold, grow_px=grow_px)
        want = reference(frames, threshold, grow_px)
        assert got.dtype == want.dtype and got.shape == want.shape
        assert np.array_equal(got, want), int((got != want).sum())


def test_walker_left_out() -> None:
    """The block that lingered a third of the time is not in the background."""
    rng = np.random.default_rng(3)
    room = rng.integers(60, 200, (41, 57, 3)).astype(int)
    bg = estimate_background(walking(30, rng, room)).astype(int)
    # within the noise (+-25) of the room; the walker is 250, 50 or more above it
    assert np.abs(bg - room)[4:33, 20:29].max() <= 25, "the lingering walker was kept"


def test_sorting_network_sorts() -> None:
    rng = np.random.default_rng(0)
    for n in (1, 2, 5, 31, 50, 64, 65):
        lo, hi = sorting_network(n)
        for _ in range(50):
            x = rng.integers(0, 4, n)
            for a, b in zip(lo, hi, strict=True):
                if x[a] > x[b]:
                    x[a], x[b] = x[b], x[a]
            assert (np.diff(x) >= 0).all(), n


def test_refuses_frames_not_uint8() -> None:
    frames = [np.zeros((4, 4, 3), np.float32)] * 3
    with pytest.raises(ValueError, match="uint8"):
        estimate_background(frames)
