"""Steps alternate: leg labels of a bout's gait events made consistent with that.

In walking, heel strikes alternate feet: L, R, L, R. A side-view tracker
often cannot tell its legs apart, so the labels of the heel strikes it finds
come out as R, L, L, L (issue 16, sarwesh), and a step (a heel strike
followed by one of the *other* foot) is then found once instead of three
times. Two heel strikes of the same foot cannot follow each other within one
step time, so the labels are rebuilt from the timing alone:

- the step period ``s`` is the median interval between consecutive heel
  strikes of the bout (any feet), of those within 1.5 times the shortest;
- an interval of ``k = max(1, round(dt / s))`` step periods advances the
  step count by ``k`` (a missed heel strike leaves an interval of two steps,
  and then the same foot lands twice in a row, rightly);
- even step counts are one foot, odd ones the other; which of the two is
  *left* is the majority vote of the tracker's labels (a side view cannot
  tell more; times and lengths do not depend on it);
- a toe-off belongs to the foot whose heel strike comes next (in a gait
  cycle, HS L, TO R, HS R, TO L), after the last heel strike to the other foot.

`violates_alternation` tells when a bout's labels need this (a same-foot
pair closer than `SAME_FOOT_MIN_STEPS` step periods).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

#: Two heel strikes of one foot less than this many step periods apart contradict walking.
SAME_FOOT_MIN_STEPS = 1.5

_OTHER = {"left": "right", "right": "left"}


def step_period(frames: Sequence[float]) -> float | None:
    """Step period (frames) of consecutive heel strikes, or None with fewer than two.

    The median of the intervals within 1.5 times the shortest: an interval
    of two steps (a missed heel strike) is not a step.
    """
    f = np.sort(np.asarray(frames, dtype=float))
    if f.size < 2:
        return None
    d = np.diff(f)
    return float(np.median(d[d <= 1.5 * d.min()]))


def violates_alternation(frames: Sequence[float], feet: Sequence[str]) -> bool:
    """True when two consecutive heel strikes of the same foot lie within one step time.

    Parameters
    ----------
    frames : sequence of float
        Heel-strike frames of one bout, in time order.
    feet : sequence of "left" | "right"
    """
    s = step_period(frames)
    if s is None or s <= 0:
        return False
    return any(
        fa == fb and (b - a) < SAME_FOOT_MIN_STEPS * s
        for a, b, fa, fb in zip(frames[:-1], frames[1:], feet[:-1], feet[1:], strict=True)
    )


def alternating_feet(frames: Sequence[float], feet: Sequence[str]) -> list[str]:
    """Feet of a bout's heel strikes rebuilt so that consecutive steps alternate.

    Parameters
    ----------
    frames : sequence of float
        Heel-strike frames in time order.
    feet : sequence of "left" | "right"
        The tracker's labels (only their majority is used).

    Returns
    -------
    list of str
        One foot per heel strike.

    Examples
    --------
    >>> alternating_feet([20.5, 54.0, 83.5, 117.6], ["right", "left", "left", "left"])
    ['right', 'left', 'right', 'left']
    """
    n = len(frames)
    if n == 0:
        return []
    s = step_period(frames)
    k = np.zeros(n, dtype=int)
    for i in range(1, n):
        dt = float(frames[i] - frames[i - 1])
        k[i] = k[i - 1] + (max(1, int(round(dt / s))) if s and s > 0 else 1)
    even = k % 2 == 0
    said_left = np.array([f == "left" for f in feet])
    agree = int(np.sum(said_left == even))  # votes for "even steps are left"
    even_left = agree > n - agree or (agree == n - agree and bool(said_left[0] == even[0]))
    return ["left" if (e == even_left) else "right" for e in even]


def toe_off_feet(toe_offs: Sequence[float], hs_frames: Sequence[float], hs_feet: Sequence[str]):
    """Feet of toe-offs: that of the next heel strike; after the last one, the other foot."""
    out: list[str] = []
    hs = np.asarray(hs_frames, dtype=float)
    for t in toe_offs:
        nxt = np.flatnonzero(hs > t)
        if nxt.size:
            out.append(hs_feet[int(nxt[0])])
        elif len(hs_feet):
            out.append(_OTHER[hs_feet[-1]])
        else:
            out.append("left")
    return out
