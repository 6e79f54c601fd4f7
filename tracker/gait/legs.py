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
is linear in T (a numba loop: about 1 ms for 1000 frames).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numba import njit
from numpy.typing import NDArray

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
