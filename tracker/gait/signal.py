"""Small numpy signal tools for gait trajectories: gap filling, smoothing, extrema.

SciPy is not a dependency, so the few filters the gait code needs live here,
vectorised over the columns of ``(T,)`` or ``(T, d)`` arrays. NaN marks an
unknown sample everywhere.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def nan_runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """Half-open ``[start, stop)`` runs where ``mask`` is True, in order."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    d = np.diff(m.astype(np.int8))
    starts = np.flatnonzero(d == 1)
    stops = np.flatnonzero(d == -1)
    return list(zip(starts.tolist(), stops.tolist(), strict=True))


def fill_gaps(x: Array, max_gap: int) -> Array:
    """Linear interpolation over interior NaN gaps of at most ``max_gap`` samples.

    Parameters
    ----------
    x : (T,) or (T, d) ndarray
    max_gap : int
        Longer gaps, and gaps at either end, stay NaN (a long gap is a real
        loss of track, not something to invent).

    Returns
    -------
    ndarray, same shape as ``x``.
    """
    a = np.array(x, dtype=float, copy=True)
    flat = a.reshape(a.shape[0], -1)
    t = np.arange(flat.shape[0])
    for c in range(flat.shape[1]):
        col = flat[:, c]
        bad = ~np.isfinite(col)
        if not bad.any() or bad.all():
            continue
        good = ~bad
        filled = np.interp(t, t[good], col[good])
        first, last = int(np.argmax(good)), int(len(good) - 1 - np.argmax(good[::-1]))
        for s, e in nan_runs(bad):
            if e - s <= max_gap and s > first and e <= last:
                col[s:e] = filled[s:e]
    return a


def gaussian_kernel(sigma: float) -> Array:
    """Normalised Gaussian kernel of standard deviation ``sigma`` samples (3 sigma wide)."""
    if sigma <= 0.3:
        return np.ones(1)
    r = int(np.ceil(3.0 * sigma))
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    return k / k.sum()


def smooth(x: Array, sigma: float) -> Array:
    """NaN-aware zero-phase Gaussian low-pass along axis 0.

    The normalised convolution ``conv(x * m) / conv(m)`` (m = finite mask)
    keeps the ends unbiased; samples that were NaN stay NaN. A Gaussian of
    ``sigma`` samples halves the power at ``f = 0.1325 / sigma`` cycles per
    sample, e.g. 6 Hz for sigma = 22 ms.
    """
    k = gaussian_kernel(sigma)
    a = np.asarray(x, dtype=float)
    if k.size == 1:
        return a.copy()
    flat = a.reshape(a.shape[0], -1)
    m = np.isfinite(flat)
    z = np.where(m, flat, 0.0)
    out = np.empty_like(flat)
    r = (k.size - 1) // 2
    n = flat.shape[0]
    for c in range(flat.shape[1]):
        num = np.convolve(z[:, c], k)[r : r + n]
        den = np.convolve(m[:, c].astype(float), k)[r : r + n]
        with np.errstate(invalid="ignore", divide="ignore"):
            out[:, c] = num / den
    out[~m] = np.nan
    return out.reshape(a.shape)


def derivative(x: Array, fps: float) -> Array:
    """Central difference along axis 0 in units per second (NaN propagates)."""
    return np.gradient(np.asarray(x, dtype=float), axis=0) * fps


def local_maxima(x: Array, min_distance: int, min_prominence: float = 0.0) -> NDArray[np.intp]:
    """Indices of local maxima, at least ``min_distance`` samples apart (highest kept first).

    ``min_prominence``: the peak must rise that much above the lowest value
    within ``min_distance`` samples on *both* sides (a cheap stand-in for
    SciPy's prominence that rejects noise ripples).
    """
    x = np.asarray(x, dtype=float)
    n = len(x)
    if n < 3:
        return np.zeros(0, dtype=np.intp)
    left = np.r_[-np.inf, x[:-1]]
    right = np.r_[x[1:], -np.inf]
    cand = np.flatnonzero(np.isfinite(x) & (x >= left) & (x > right) & np.isfinite(left))
    cand = cand[(cand > 0) & (cand < n - 1)]
    if min_prominence > 0 and cand.size:
        keep = []
        for i in cand:
            lo = x[max(0, i - min_distance) : i]
            hi = x[i + 1 : i + 1 + min_distance]
            lo, hi = lo[np.isfinite(lo)], hi[np.isfinite(hi)]
            if not (lo.size and hi.size):
                continue
            ok_lo = x[i] - lo.min() >= min_prominence
            ok_hi = x[i] - hi.min() >= min_prominence
            # At an end of the signal the cut-off side cannot show its full
            # drop: there it is enough that the peak tops everything left.
            if not ok_lo and i - min_distance < 0:
                ok_lo = ok_hi and x[i] >= lo.max()
            if not ok_hi and i + min_distance >= n:
                ok_hi = ok_lo and x[i] >= hi.max()
            if ok_lo and ok_hi:
                keep.append(i)
        cand = np.asarray(keep, dtype=np.intp)
    if cand.size == 0:
        return cand
    order = cand[np.argsort(-x[cand], kind="stable")]
    taken = np.zeros(n, dtype=bool)
    kept = []
    for i in order:
        if not taken[i]:
            kept.append(i)
            taken[max(0, i - min_distance + 1) : i + min_distance] = True
    return np.sort(np.asarray(kept, dtype=np.intp))


def parabolic_offset(x: Array, i: NDArray[np.intp]) -> Array:
    """Sub-sample offset in [-0.5, 0.5] of the extremum at ``i`` by a parabola through 3 samples."""
    i = np.asarray(i, dtype=np.intp)
    a, b, c = x[i - 1], x[i], x[i + 1]
    den = a - 2.0 * b + c
    with np.errstate(invalid="ignore", divide="ignore"):
        off = np.where(np.abs(den) > 1e-12, 0.5 * (a - c) / den, 0.0)
    return np.clip(np.nan_to_num(off), -0.5, 0.5)


def interp_at(x: Array, t: Array) -> Array:
    """Values of ``x`` (T, ...) at fractional sample times ``t`` (n,), linearly interpolated."""
    x = np.asarray(x, dtype=float)
    t = np.clip(np.asarray(t, dtype=float), 0, x.shape[0] - 1)
    i0 = np.floor(t).astype(np.intp)
    i1 = np.minimum(i0 + 1, x.shape[0] - 1)
    w = (t - i0).reshape((-1,) + (1,) * (x.ndim - 1))
    return (1.0 - w) * x[i0] + w * x[i1]
