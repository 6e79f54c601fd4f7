"""The compiled core of `silhouette.estimate_background`: two per-pixel medians over uint8 samples.

`estimate_background` took its medians with numpy over a float32 copy of
every sample (50 x 480 x 640 x 3 floats, 184 MB) and a full sort. This does
the same arithmetic on the uint8 samples, one image row at a time: the row's
samples are sorted by a sorting network (Batcher's odd-even merge sort: a
fixed list of compare-exchanges, so each one is a vector min and max across
the row's pixels), row-parallel in numba.

1. ``first``: each channel's median of all samples. With an even count it is
   the mean of the two middle values, a half-integer, so it is held doubled
   as an integer (numpy's float32 holds the same half-integers exactly).
2. a sample is *far* where its colour distance to ``first`` exceeds the
   threshold. The squared distance is a sum of quarter-integers below 2^18,
   exact in float32 as in float64, and the float64 root rounded to float32 is
   the float32 root (float64 has more than twice float32's bits, so the two
   roundings agree): the comparison numpy made. A pixel's far samples are the
   bits of a word (64 samples a word).
3. the far bits are dilated by the structuring element as ``cv2.dilate`` did
   one sample at a time (pixels outside the image count as not far): the OR
   of the words under the element.
4. ``second``: each channel's median of the samples left, rounded half to
   even as ``np.rint`` did; where every sample was far, ``first`` rounded.
   Far samples are given the value 256, so they sort after every kept one.

The result is the same bytes as the numpy version (tests/tracker/test_background.py
compares them on random and walking clips, colour and grey).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numba as nb
import numpy as np
from numpy.typing import NDArray

WORD = 64  # samples a far-bits word holds
FAR = 256  # a far sample's value in the second sort: after every uint8


@lru_cache(maxsize=8)
def sorting_network(n: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Batcher's odd-even merge sort for ``n`` items: compare-exchange pairs (low, high).

    Built for the next power of two; a pair reaching past ``n`` is dropped (the
    missing items count as +inf, which such a pair would leave in place).
    """
    p2 = 1
    while p2 < n:
        p2 *= 2
    pairs: list[tuple[int, int]] = []
    p = 1
    while p < p2:
        k = p
        while k >= 1:
            for j in range(k % p, p2 - k, 2 * k):
                for i in range(min(k, p2 - j - k)):
                    if (i + j) // (p * 2) == (i + j + k) // (p * 2) and i + j + k < n:
                        pairs.append((i + j, i + j + k))
            k //= 2
        p *= 2
    lo = np.array([a for a, _ in pairs], np.int64)
    hi = np.array([b for _, b in pairs], np.int64)
    return lo, hi


@nb.njit(cache=True, inline="always")
def _sort_lanes(buf: NDArray[np.uint16], lo: NDArray[np.int64], hi: NDArray[np.int64]) -> None:
    """Sort every column of ``buf`` (samples, lanes) in place through the network."""
    lanes = buf.shape[1]
    for p in range(lo.size):
        a_row, b_row = buf[lo[p]], buf[hi[p]]
        for q in range(lanes):
            a, b = a_row[q], b_row[q]
            a_row[q] = min(a, b)
            b_row[q] = max(a, b)


@nb.njit(cache=True, inline="always")
def _rint_half(twice: int) -> int:
    """``np.rint(twice / 2)`` for an integer ``twice`` >= 0: halves go to the even neighbour."""
    m = twice >> 1
    if twice & 1 and m & 1:
        m += 1
    return m


@nb.njit(cache=True, parallel=True)
def _first_and_far(
    samples: NDArray[np.uint8], thr: np.float32, lo: NDArray[np.int64], hi: NDArray[np.int64]
) -> tuple[NDArray[np.int32], NDArray[np.uint64]]:
    """Doubled per-channel median of all samples (H, W, C) and the far bits (H, W, words)."""
    n, h, w, c = samples.shape
    words = (n + WORD - 1) // WORD
    first2 = np.empty((h, w, c), np.int32)
    far = np.zeros((h, w, words), np.uint64)
    for y in nb.prange(h):
        buf = np.empty((n, w * c), np.uint16)
        for k in range(n):
            row = samples[k, y].ravel()
            for q in range(w * c):
                buf[k, q] = row[q]
        _sort_lanes(buf, lo, hi)
        for x in range(w):
            for ch in range(c):
                q = x * c + ch
                if n % 2:
                    first2[y, x, ch] = 2 * np.int32(buf[n // 2, q])
                else:
                    first2[y, x, ch] = np.int32(buf[n // 2 - 1, q]) + np.int32(buf[n // 2, q])
        for k in range(n):
            bit = np.uint64(1) << np.uint64(k % WORD)
            for x in range(w):
                s4 = 0
                for ch in range(c):
                    d = 2 * np.int32(samples[k, y, x, ch]) - first2[y, x, ch]
                    s4 += d * d
                # s4 / 4 is the squared distance, exact; its float32 root as numpy took it
                if np.float32(math.sqrt(s4 / 4.0)) > thr:
                    far[y, x, k // WORD] |= bit
    return first2, far


@nb.njit(cache=True, parallel=True)
def _dilate_bits(
    far: NDArray[np.uint64], dy: NDArray[np.int64], dx: NDArray[np.int64]
) -> NDArray[np.uint64]:
    """OR of each pixel's far words over the element's offsets; outside the image adds nothing."""
    h, w, words = far.shape
    out = np.zeros_like(far)
    for y in nb.prange(h):
        for t in range(dy.size):
            yy = y + dy[t]
            if yy < 0 or yy >= h:
                continue
            for x in range(max(0, -dx[t]), min(w, w - dx[t])):
                for q in range(words):
                    out[y, x, q] |= far[yy, x + dx[t], q]
    return out


@nb.njit(cache=True, parallel=True)
def _second(
    samples: NDArray[np.uint8],
    first2: NDArray[np.int32],
    far: NDArray[np.uint64],
    lo: NDArray[np.int64],
    hi: NDArray[np.int64],
) -> NDArray[np.uint8]:
    """Per-channel median of the samples not far, rounded; ``first`` where none is left."""
    n, h, w, c = samples.shape
    out = np.empty((h, w, c), np.uint8)
    for y in nb.prange(h):
        buf = np.empty((n, w * c), np.uint16)
        kept = np.full(w, n, np.int64)
        for k in range(n):
            word, bit = k // WORD, np.uint64(k % WORD)
            for x in range(w):
                is_far = (far[y, x, word] >> bit) & np.uint64(1)
                kept[x] -= is_far
                for ch in range(c):
                    buf[k, x * c + ch] = FAR if is_far else samples[k, y, x, ch]
        _sort_lanes(buf, lo, hi)
        for x in range(w):
            m = kept[x]
            for ch in range(c):
                if m == 0:
                    out[y, x, ch] = _rint_half(first2[y, x, ch])
                else:
                    q = x * c + ch
                    pair = np.int32(buf[(m - 1) // 2, q]) + np.int32(buf[m // 2, q])
                    out[y, x, ch] = _rint_half(pair)
    return out


def median_background(
    samples: NDArray[np.uint8], threshold: float, kernel: NDArray[np.uint8] | None
) -> NDArray[np.uint8]:
    """The two-median background of ``samples`` (N, H, W, C) uint8; (H, W, C) uint8.

    ``kernel`` is the dilation's structuring element (None: no dilation),
    anchored at its centre as ``cv2.dilate``'s default anchor is.
    """
    if samples.dtype != np.uint8 or samples.ndim != 4:
        raise ValueError(f"samples must be (N, H, W, C) uint8, got {samples.shape} {samples.dtype}")
    samples = np.ascontiguousarray(samples)
    lo, hi = sorting_network(samples.shape[0])
    first2, far = _first_and_far(samples, np.float32(threshold), lo, hi)
    if kernel is not None:
        ky, kx = np.nonzero(kernel)
        dy = (ky - kernel.shape[0] // 2).astype(np.int64)
        dx = (kx - kernel.shape[1] // 2).astype(np.int64)
        far = _dilate_bits(far, dy, dx)
    return _second(samples, first2, far, lo, hi)
