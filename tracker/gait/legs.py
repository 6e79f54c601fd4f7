"""Re-labelling left and right legs by continuity, before any gait event is detected.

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
is linear in T.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: Distal leg points re-labelled together.
DISTAL: tuple[str, ...] = ("knee", "ankle", "heel", "toe")
#: Swap only when the swapped labels fit this much better than the given ones.
SWAP_RATIO = 0.6


def _relabel(L: Array, R: Array) -> NDArray[np.bool_]:
    """Frames (T,) at which the labels of ``L``/``R`` (T, k, 3) must be exchanged."""
    T = L.shape[0]
    swap = np.zeros(T, dtype=bool)
    hist_l: list[Array] = []
    hist_r: list[Array] = []
    for t in range(T):
        lt, rt = L[t], R[t]
        ok = np.isfinite(lt).all(axis=1) & np.isfinite(rt).all(axis=1)
        if not ok.any():
            hist_l, hist_r = [], []  # a gap: start afresh, trust the tracker
            continue
        if len(hist_l) >= 1:
            pl, pr = hist_l[-1], hist_r[-1]
            if len(hist_l) >= 3:
                pl = pl + 0.5 * (hist_l[-1] - hist_l[-3])
                pr = pr + 0.5 * (hist_r[-1] - hist_r[-3])
            m = ok & np.isfinite(pl).all(axis=1) & np.isfinite(pr).all(axis=1)
            if m.any():
                same = np.sum((lt[m] - pl[m]) ** 2) + np.sum((rt[m] - pr[m]) ** 2)
                cross = np.sum((rt[m] - pl[m]) ** 2) + np.sum((lt[m] - pr[m]) ** 2)
                swap[t] = cross < SWAP_RATIO * same
        if swap[t]:
            lt, rt = rt, lt
        hist_l = (hist_l + [lt])[-3:]
        hist_r = (hist_r + [rt])[-3:]
    return swap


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
        s = _relabel(L, R)
        for g in names:
            lv, rv = out[f"l_{g}"], out[f"r_{g}"]
            lv[s], rv[s] = rv[s].copy(), lv[s].copy()
        if group is DISTAL:
            swapped = s
    return out, swapped
