"""Cadence from the feet's crossings: the step period over a whole bout.

Cadence from heel strikes, 60 / mean step time, is the time between the
first and the last heel strike of an episode divided by the steps between
them. Heel strikes are extrema of a foot's position (Zeni et al. 2008,
`events`), found where that position stands still, so a tracker's foot that
arrives 30 ms late at one end of a three-step episode moves cadence by 3-5
steps/min. The feet *cross* (the swing foot passes the stance foot) once a
step too, at mid-swing, where their distance along the walking direction
changes fastest (about twice the walking speed): a zero crossing there is
timed to a few milliseconds by linear interpolation between frames, and
every crossing of the bout counts, not only two end events. The idea of
taking the gait period from a whole-bout periodic signal rather than from
single events is that of trunk accelerometry (Moe-Nilssen R, Helbostad JL.
Estimation of gait cycle characteristics by trunk accelerometry. J Biomech
2004;37(1):121-126).

Measured on the tracker's output for 30 mocap-rendered scenes (five trials,
one and two cameras, three seeds) against the mocap's own cadence: heel
strikes missed by more than 3 steps/min on 5 runs (worst 10.1), crossings
on 2 (worst 4.3, both the Parkinson trial side-on); on the mocap itself the
two agree within 2 steps/min (the treadmill trial) and 0.5 elsewhere. On
the two trials with force plates, crossings give 97.6 and 104.5 steps/min
where the plates' heel strikes give 97.7 and 104.9.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.gait.bouts import Bout
from gaitwatch.tracker.gait.events import MIN_STEP_S
from gaitwatch.tracker.gait.signal import nan_runs

Array = NDArray[np.float64]

#: Crossing intervals (steps) a bout set needs for a cadence.
MIN_CROSSING_STEPS = 2


def zero_crossings(d: Array, min_gap: float) -> Array:
    """Fractional indices where ``d`` changes sign, linearly interpolated.

    Crossings closer than ``min_gap`` samples to the previous one are noise
    around a single crossing and are dropped. NaN samples break the signal:
    no crossing is taken across them.
    """
    d = np.asarray(d, dtype=float)
    a, b = d[:-1], d[1:]
    ok = np.isfinite(a) & np.isfinite(b) & (np.sign(a) != np.sign(b)) & (a != b)
    idx = np.flatnonzero(ok)
    t = idx + a[idx] / (a[idx] - b[idx])
    kept: list[float] = []
    for x in t:
        if not kept or x - kept[-1] >= min_gap:
            kept.append(float(x))
    return np.asarray(kept)


#: An end interval further than this from the median interval is not a step.
MAX_END_DEVIATION = 0.25


def trim_end_intervals(t: Array) -> Array:
    """Crossing times without the first or last one where it makes an odd step.

    The first and last crossings of a bout are where a track starts or stops
    (its feet's distance begins or ends near zero) as often as where the feet
    pass: an end interval more than `MAX_END_DEVIATION` off the bout's
    median interval is dropped, repeatedly, while three intervals remain.
    Inner intervals are kept as they are: a limp alternates long and short
    steps, and the mean over the bout is its cadence.
    """
    t = np.asarray(t, dtype=float)
    while t.size >= 5:
        iv = np.diff(t)
        med = float(np.median(iv))
        first, last = abs(iv[0] / med - 1.0), abs(iv[-1] / med - 1.0)
        if max(first, last) <= MAX_END_DEVIATION:
            break
        t = t[1:] if first >= last else t[:-1]
    return t


def crossing_cadence(
    l_foot: Array,
    r_foot: Array,
    bouts: list[Bout],
    fps: float,
    seen: NDArray[np.bool_] | None = None,
) -> tuple[float | None, int]:
    """Steps per minute from the feet's crossings in the straight bouts, and the steps counted.

    Parameters
    ----------
    l_foot, r_foot : (T, 3) ndarray
        Ankle trajectories of the episode (smoothed, labels fixed).
    bouts : list of Bout
    fps : float
    seen : (T,) bool ndarray, optional
        Frames whose crossings may be timed (those several cameras saw): each run of
        them is counted on its own, so a stretch between runs adds no step.

    Returns
    -------
    cadence : float or None
        60 x (crossing intervals) / (their total duration in s); None with
        fewer than `MIN_CROSSING_STEPS` intervals.
    steps : int
        The crossing intervals counted.
    """
    steps, frames = 0, 0.0
    for b in bouts:
        pieces = [(b.start, b.stop)]
        if seen is not None:
            pieces = [(b.start + i, b.start + j) for i, j in nan_runs(seen[b.start : b.stop])]
        for start, stop in pieces:
            d = (np.asarray(l_foot)[start:stop] - np.asarray(r_foot)[start:stop]) @ b.forward
            t = trim_end_intervals(zero_crossings(d, MIN_STEP_S * fps))
            if t.size >= 2:
                steps += t.size - 1
                frames += float(t[-1] - t[0])
    if steps < MIN_CROSSING_STEPS or frames <= 0:
        return None, steps
    return 60.0 * steps / (frames / fps), steps
