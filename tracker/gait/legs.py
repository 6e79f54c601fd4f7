"""Re-labelling left and right legs, before any gait event is detected.

Two complementary methods: by continuity (`fix_leg_swaps`, short swaps
anywhere), and from the feet's crossings in a straight bout
(`crossing_swaps`, swaps a side-view tracker makes when the legs pass).

Continuity.
Seen from one side, a silhouette cannot always tell the left leg from the
right, so the tracker sometimes swaps them for a few frames. Gait events on
swapped labels would create phantom steps. We re-label per frame: the leg
points of frame t are assigned to the labels whose constant-velocity
prediction from the already corrected frames t-1, t-3 fits them best,

    cost_same = sum |L_t - L^_t|^2 + |R_t - R^_t|^2
    cost_swap = sum |R_t - L^_t|^2 + |L_t - R^_t|^2,     L^_t = L_{t-1} + (L_{t-1} - L_{t-3}) / 2

and the labels are exchanged only when ``cost_swap < SWAP_RATIO * cost_same``
(a clear win: when the legs cross, the tracker's own labels are kept). The
prediction separates the legs even where they cross, because there the
swing foot moves fast and the stance foot not at all. The hips are
re-labelled separately (a tracker that swaps the legs usually keeps the
pelvis). This is a small sequential loop over frames with numpy inside; it
is linear in T (a numba loop: about 1 ms for 1000 frames).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numba import njit
from numpy.typing import NDArray

from gaitwatch.tracker.gait.signal import local_maxima, smooth

Array = NDArray[np.float64]

#: Distal leg points re-labelled together.
DISTAL: tuple[str, ...] = ("knee", "ankle", "heel", "toe")
#: Swap only when the swapped labels fit this much better than the given ones.
SWAP_RATIO = 0.6


@njit(cache=True)
def _relabel(L: Array, R: Array, ratio: float) -> NDArray[np.bool_]:  # pragma: no cover - numba
    """Frames (T,) at which the labels of ``L``/``R`` (T, k, 3) must be exchanged.

    History ``H[0]`` is frame t-1 (corrected), ``H[2]`` frame t-3; a frame
    with no complete leg point empties the history (after a gap the
    tracker's labels are trusted again).
    """
    T, k, _ = L.shape
    swap = np.zeros(T, dtype=np.bool_)
    HL = np.full((3, k, 3), np.nan)
    HR = np.full((3, k, 3), np.nan)
    nh = 0
    for t in range(T):
        any_ok = False
        for j in range(k):
            if np.isfinite(L[t, j]).all() and np.isfinite(R[t, j]).all():
                any_ok = True
        if not any_ok:
            nh = 0
            continue
        if nh >= 1:
            same = 0.0
            cross = 0.0
            used = 0
            for j in range(k):
                if not (np.isfinite(L[t, j]).all() and np.isfinite(R[t, j]).all()):
                    continue
                pl = HL[0, j].copy()
                pr = HR[0, j].copy()
                if nh >= 3:
                    pl += 0.5 * (HL[0, j] - HL[2, j])
                    pr += 0.5 * (HR[0, j] - HR[2, j])
                if not (np.isfinite(pl).all() and np.isfinite(pr).all()):
                    continue
                used += 1
                same += np.sum((L[t, j] - pl) ** 2) + np.sum((R[t, j] - pr) ** 2)
                cross += np.sum((R[t, j] - pl) ** 2) + np.sum((L[t, j] - pr) ** 2)
            if used > 0:
                swap[t] = cross < ratio * same
        HL[2] = HL[1]
        HL[1] = HL[0]
        HR[2] = HR[1]
        HR[1] = HR[0]
        if swap[t]:
            HL[0] = R[t]
            HR[0] = L[t]
        else:
            HL[0] = L[t]
            HR[0] = R[t]
        nh = min(nh + 1, 3)
    return swap


def load_compiled() -> None:
    """Load `_relabel` from numba's cache, or compile it on a fresh install (seconds), so that
    the first walk measured is not charged with it; the workers' and the bench's warm-ups call
    this."""
    one_frame = np.zeros((1, len(DISTAL), 3))
    _relabel(one_frame, one_frame, SWAP_RATIO)


def fix_leg_swaps(points: Mapping[str, Array]) -> tuple[dict[str, Array], NDArray[np.bool_]]:
    """Exchange ``l_*``/``r_*`` leg points on frames where continuity says they are swapped.

    Parameters
    ----------
    points : mapping name -> (T, 3) ndarray
        Needs ``l_/r_`` ankle (or heel/toe); other names are passed through.

    Returns
    -------
    fixed : dict name -> (T, 3) ndarray
        A new dict; the input arrays are not modified.
    swapped : (T,) bool ndarray
        Frames whose distal leg labels were exchanged.
    """
    out = {k: np.array(v, dtype=float, copy=True) for k, v in points.items()}
    T = next(iter(out.values())).shape[0] if out else 0
    swapped = np.zeros(T, dtype=bool)
    for group in (DISTAL, ("hip",)):
        names = [g for g in group if f"l_{g}" in out and f"r_{g}" in out]
        if not names:
            continue
        L = np.stack([out[f"l_{g}"] for g in names], axis=1)
        R = np.stack([out[f"r_{g}"] for g in names], axis=1)
        s = _relabel(np.ascontiguousarray(L), np.ascontiguousarray(R), SWAP_RATIO)
        for g in names:
            lv, rv = out[f"l_{g}"], out[f"r_{g}"]
            lv[s], rv[s] = rv[s].copy(), lv[s].copy()
        if group is DISTAL:
            swapped = s
    return out, swapped


#: Shortest time between two crossings of the feet (one step; cadence <= 150 steps/min).
MIN_CROSSING_GAP_S = 0.35
#: A crossing: the feet's separation along the walk falls to a minimum that lies this
#: far (fraction of the separation's 90th percentile, and >= `MIN_CROSSING_RISE_M`)
#: below the separations on both sides.
CROSSING_RISE_FRACTION = 0.4
MIN_CROSSING_RISE_M = 0.08
#: Near a bout's end a minimum is a crossing with a rise on one side only if the
#: feet are this close there (fraction of the rise threshold).
EDGE_CROSSING_FRACTION = 0.3


def crossing_swaps(
    l_foot: Array, r_foot: Array, forward: Array, fps: float
) -> tuple[NDArray[np.bool_], int]:
    """Leg labels rebuilt from the feet's geometry alone, for one straight bout.

    In walking the swing foot passes the stance foot once per step, so the
    foot *in front* changes exactly at each crossing, the prominent minima of
    ``s = |(l - r) . f|``. Between two crossings the front foot is one
    physical foot, and the physical feet alternate from one inter-crossing
    interval to the next: foot A is in front in the even intervals, behind in
    the odd ones. This needs no label from the tracker, so a side-view
    tracker that swaps legs at a crossing, or anywhere, is undone. Which of A
    and B is *left* is the tracker's majority vote (a side view cannot tell
    more; lengths and times do not depend on it, only L/R attribution).

    Parameters
    ----------
    l_foot, r_foot : (n, 3) ndarray
        Ankle (or heel) of each label, gaps filled.
    forward : (3,) ndarray
        Walking direction of the bout.
    fps : float

    Returns
    -------
    swap : (n,) bool ndarray
        Frames whose distal labels must be exchanged.
    crossings : int
        Crossings found.
    """
    n = len(l_foot)
    d = smooth((l_foot - r_foot) @ forward, 0.03 * fps)
    swap = np.zeros(n, dtype=bool)
    fin = np.isfinite(d)
    if fin.sum() < 5:
        return swap, 0
    s = np.abs(d)
    rise = max(MIN_CROSSING_RISE_M, CROSSING_RISE_FRACTION * float(np.percentile(s[fin], 90)))
    dist = max(2, int(round(MIN_CROSSING_GAP_S * fps)))
    neg = np.where(fin, -s, np.nan)
    idx = local_maxima(neg, dist, 0.0)
    keep = []
    for i in idx:
        lo, hi = s[max(0, i - dist) : i], s[i + 1 : i + 1 + dist]
        lo, hi = lo[np.isfinite(lo)], hi[np.isfinite(hi)]
        ok_lo = lo.size > 0 and lo.max() - s[i] >= rise
        ok_hi = hi.size > 0 and hi.max() - s[i] >= rise
        # Full prominence on both sides, except where a bout's end cuts one side
        # off: there the feet must really be together (else a missed crossing is
        # safer than a guessed one).
        near_edge = i - dist < 0 or i + dist >= n
        if (ok_lo and ok_hi) or (
            near_edge and (ok_lo or ok_hi) and s[i] <= EDGE_CROSSING_FRACTION * rise
        ):
            keep.append(int(i))
    if not keep:
        return swap, 0
    # Each crossing lies half a frame before or after its closest frame, on the side
    # of the closer neighbour: so that frame joins the interval it belongs to.
    bounds = []
    for i in keep:
        before = s[i - 1] if i > 0 and np.isfinite(s[i - 1]) else np.inf
        after = s[i + 1] if i + 1 < n and np.isfinite(s[i + 1]) else np.inf
        bounds.append(i + (0.5 if after < before else -0.5))
    interval = np.searchsorted(np.asarray(bounds), np.arange(n))  # 0, 1, 2 ...
    l_front = d > 0
    # Frame by frame: is the tracker's *left* label on physical foot A?
    a_is_left = np.where(interval % 2 == 0, l_front, ~l_front)
    votes = a_is_left[fin]
    a_left = bool(votes.mean() >= 0.5) if votes.size else True
    swap = fin & (a_is_left != a_left)
    return swap, len(keep)


def apply_swap(
    points: dict[str, Array], frames: NDArray[np.bool_], parts: tuple[str, ...] = DISTAL
):
    """Exchange the ``l_``/``r_`` ``parts`` on ``frames``, in place."""
    for g in parts:
        if f"l_{g}" in points and f"r_{g}" in points:
            lv, rv = points[f"l_{g}"], points[f"r_{g}"]
            lv[frames], rv[frames] = rv[frames].copy(), lv[frames].copy()
