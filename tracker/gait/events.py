"""Heel strikes and toe-offs: Zeni's coordinate method, refined by foot velocity.

Zeni JA, Richards JG, Higginson JS. Two simple methods for determining gait
events during treadmill and overground walking using kinematic data. Gait
Posture 2008;27(4):710-714. Along the walking direction ``f`` and relative to
the sacrum,

    heel strike = local maximum of (heel - sacrum) . f    (foot furthest ahead)
    toe off     = local minimum of (toe  - sacrum) . f    (foot furthest behind)

which works on a treadmill and overground alike, and needs no floor height
(a tracker's feet are rarely exactly on the floor). The extrema are located
to a fraction of a frame by a parabola through three samples.

Refinement by foot velocity (`refine`): the heel is furthest ahead of the
sacrum while it still moves forward faster than the pelvis; contact follows
when it has nearly stopped. So the heel strike moves forward to the first
instant after the Zeni maximum at which the heel's speed along ``f``,
relative to its own stance speed (0 overground, minus the belt on a
treadmill), falls below `REFINE_FRACTION` of that swing's peak (bounded by
`REFINE_MAX_S`). Toe-offs keep Zeni's estimate: the same refinement made
them 35-50 ms early against the force plates, Zeni alone is within 10 ms.

Measured against force plates (``read_force_plate_events``, Fz > 20 N) on
the two OpenSim trials of ``../shared/data/mocap``: Zeni alone puts heel
strikes 15-21 ms early on average, refined -3 ms (worst -26 ms, an event
at the end of the record); toe-offs +8 ms (treadmill) and -4 ms
(overground). `REFINE_FRACTION` was chosen on those two trials (0.1 was
+13-21 ms late, 0.3 was 15-17 ms early), so it is tuned, not validated.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.gait.alternation import alternating_feet, toe_off_feet, violates_alternation
from gaitwatch.tracker.gait.bouts import Bout
from gaitwatch.tracker.gait.signal import derivative, local_maxima, parabolic_offset

Array = NDArray[np.float64]

#: Shortest time between two heel strikes of the same foot (cadence <= 150 steps/min).
MIN_STRIDE_S = 0.8
#: Shortest time between heel strikes of opposite feet. Walking stays under
#: 150 steps/min (0.4 s steps), and even a hemiparetic step-time asymmetry of
#: 1.6 : 1 keeps the short step above 0.3 s (Patterson KK et al. Evaluation of
#: gait symmetry after stroke. Neurorehabil Neural Repair 2010;24(9):783-790,
#: where ratios above 1.5 are rare). Two heel strikes closer than this are not
#: two steps: one is an artefact, such as a tracker settling at a bout's start.
MIN_STEP_S = 0.25
#: An extremum must stand out by this fraction of the signal's 5-95 % range (and >= 2 cm).
PROMINENCE_FRACTION = 0.25
REFINE_FRACTION = 0.2
REFINE_MAX_S = 0.12

HEEL_STRIKE = "heel_strike"
TOE_OFF = "toe_off"


@dataclass(frozen=True)
class Event:
    """One gait event: fractional frame ``frame`` (episode frames), time ``t`` = frame / fps."""

    t: float
    frame: float
    foot: str  # "left" | "right"
    kind: str  # HEEL_STRIKE | TOE_OFF
    bout: int

    def to_dict(self) -> dict[str, object]:
        """JSON-ready row."""
        return {
            "t": round(self.t, 4),
            "frame": round(self.frame, 2),
            "foot": self.foot,
            "type": self.kind,
            "bout": self.bout,
        }


def _extrema(
    sig: Array, fps: float, gap_s: float = 0.5 * MIN_STRIDE_S
) -> tuple[NDArray[np.intp], Array]:
    fin = sig[np.isfinite(sig)]
    if fin.size < 5:
        return np.zeros(0, dtype=np.intp), np.zeros(0)
    rng = float(np.percentile(fin, 95) - np.percentile(fin, 5))
    prom = max(0.02, PROMINENCE_FRACTION * rng)
    dist = max(2, int(round(gap_s * fps)))
    idx = local_maxima(sig, dist, prom)
    idx = idx[(idx > 0) & (idx < len(sig) - 1)]
    return idx, idx + parabolic_offset(sig, idx)


def _crossing(v: Array, start: float, direction: int, level: float, max_n: int) -> float | None:
    """First fractional index from ``start`` (step ``direction``) where ``v <= level``."""
    i = int(np.floor(start)) if direction > 0 else int(np.ceil(start))
    prev_i, prev = None, None
    for _ in range(max_n + 1):
        if i < 0 or i >= len(v) or not np.isfinite(v[i]):
            return None
        if v[i] <= level:
            if prev is None or prev_i is None:
                return float(i)
            frac = (prev - level) / (prev - v[i]) if prev != v[i] else 0.0
            return float(prev_i + direction * frac)
        prev_i, prev = i, float(v[i])
        i += direction
    return None


def foot_events(
    heel_rel: Array,
    toe_rel: Array,
    heel_v: Array,
    toe_v: Array,
    fps: float,
    *,
    refine: bool = True,
    gap_s: float = 0.5 * MIN_STRIDE_S,
) -> tuple[Array, Array]:
    """Heel-strike and toe-off fractional frames of one foot in one bout.

    Parameters
    ----------
    heel_rel, toe_rel : (n,) ndarray
        ``(heel - sacrum) . f`` and ``(toe - sacrum) . f`` in metres (smoothed).
    heel_v, toe_v : (n,) ndarray
        Lab-frame heel and toe velocity along ``f`` (m/s), for the refinement.
    fps : float
    refine : bool
    gap_s : float
        Shortest time between two extrema of the signal (s).

    Returns
    -------
    hs, to : (k,) ndarray
        Fractional frame indices within the bout, each sorted, alternating
        (two heel strikes without a toe-off between keep the larger maximum).
    """
    hs_i, hs = _extrema(heel_rel, fps, gap_s)
    to_i, to = _extrema(-toe_rel, fps, gap_s)
    hs, to = _alternate(hs, heel_rel[hs_i] if hs_i.size else np.zeros(0), to, -toe_rel[to_i])
    if refine and hs.size + to.size:
        max_n = max(1, int(round(REFINE_MAX_S * fps)))
        hs = np.array([_refine(heel_v, h, +1, max_n, fps) for h in hs])
    return hs, to


def _refine(v: Array, at: float, direction: int, max_n: int, fps: float) -> float:
    """Move an event to where the foot's speed (relative to its stance speed) gets small."""
    half = max(2, int(round(0.6 * MIN_STRIDE_S * fps)))
    w = v[max(0, int(at) - half) : int(at) + half + 1]
    w = w[np.isfinite(w)]
    if w.size < 5:
        return at
    stance = float(np.percentile(w, 10))  # the foot at rest (or carried by the belt)
    peak = float(np.max(w)) - stance
    if peak <= 0.2:  # m/s: no clear swing, nothing to refine against
        return at
    c = _crossing(v - stance, at, direction, REFINE_FRACTION * peak, max_n)
    return at if c is None else c


def _alternate(hs: Array, hv: Array, to: Array, tv: Array) -> tuple[Array, Array]:
    """Keep heel strikes and toe-offs alternating: of two in a row, the stronger extremum wins."""
    ev = [(float(t), 0, float(v)) for t, v in zip(hs, hv, strict=True)]
    ev += [(float(t), 1, float(v)) for t, v in zip(to, tv, strict=True)]
    ev.sort()
    out: list[tuple[float, int, float]] = []
    for e in ev:
        if out and out[-1][1] == e[1]:
            if e[2] > out[-1][2]:
                out[-1] = e
        else:
            out.append(e)
    return (
        np.array([e[0] for e in out if e[1] == 0]),
        np.array([e[0] for e in out if e[1] == 1]),
    )


def detect_events(
    heel: dict[str, Array],
    toe: dict[str, Array],
    sacrum: Array,
    bouts: list[Bout],
    fps: float,
    *,
    refine: bool = True,
    alternate: bool = True,
    relabelled: list[int] | None = None,
) -> list[Event]:
    """Gait events of both feet in every bout, in time order.

    Parameters
    ----------
    heel, toe : dict "left"/"right" -> (T, 3) ndarray
        Smoothed foot trajectories (the ankle may stand in for a missing heel or toe).
    sacrum : (T, 3) ndarray
    bouts : list of Bout
    fps : float
    refine : bool
    alternate : bool
        Where a bout's heel strikes do not alternate (`alternation`), find
        its events again without the tracker's labels (`envelope_events`)
        and label them alternately.
    relabelled : list, optional
        Receives the index of every bout whose labels were rebuilt.
    """
    events: list[Event] = []
    for b_i, b in enumerate(bouts):
        mine: list[Event] = []
        sl = slice(b.start, b.stop)
        f = b.forward
        for foot in ("left", "right"):
            hr = (heel[foot][sl] - sacrum[sl]) @ f
            tr = (toe[foot][sl] - sacrum[sl]) @ f
            hv = derivative(heel[foot][sl], fps) @ f
            tv = derivative(toe[foot][sl], fps) @ f
            hs, to = foot_events(hr, tr, hv, tv, fps, refine=refine)
            for kind, frames in ((HEEL_STRIKE, hs), (TOE_OFF, to)):
                for fr in frames:
                    g = b.start + float(fr)
                    mine.append(Event(g / fps, g, foot, kind, b_i))
        mine.sort(key=lambda e: e.frame)
        mine = drop_close_heel_strikes(mine, bouts, fps)
        hs_ev = [e for e in mine if e.kind == HEEL_STRIKE]
        if alternate and violates_alternation([e.frame for e in hs_ev], [e.foot for e in hs_ev]):
            # the label-free envelope's events, or the same events with their feet rebuilt
            # from the timing (Sports2D: heel strikes found 18 frames apart, labelled R, L, L,
            # L, R, gave 2 steps and a cadence of 48.6); only where that gives more steps
            other = envelope_events(heel, toe, sacrum, b, b_i, fps, refine=refine)
            timed = alternate_labels(mine)
            best = other if _steps(other, fps) > _steps(timed, fps) else timed
            if _steps(best, fps) > _steps(mine, fps):
                mine = best
                if relabelled is not None:
                    relabelled.append(b_i)
        events.extend(mine)
    events.sort(key=lambda e: e.frame)
    return events


def alternate_labels(events: list[Event]) -> list[Event]:
    """The same events of one bout with their feet rebuilt from the heel strikes' timing
    (`alternation.alternating_feet`; a toe-off belongs to the next heel strike's foot)."""
    hs = [e for e in events if e.kind == HEEL_STRIKE]
    to = [e for e in events if e.kind == TOE_OFF]
    hs_frames = [e.frame for e in hs]
    hs_feet = alternating_feet(hs_frames, [e.foot for e in hs])
    to_feet = toe_off_feet([e.frame for e in to], hs_frames, hs_feet)
    out = [replace(e, foot=f) for e, f in zip(hs, hs_feet, strict=True)]
    out += [replace(e, foot=f) for e, f in zip(to, to_feet, strict=True)]
    return sorted(out, key=lambda e: e.frame)


def _steps(events: list[Event], fps: float) -> int:
    """Consecutive heel strikes of opposite feet at most 1.5 s apart."""
    hs = [e for e in events if e.kind == HEEL_STRIKE]
    return sum(
        1
        for a, b in zip(hs, hs[1:], strict=False)
        if a.foot != b.foot and b.frame - a.frame <= 1.5 * fps
    )


#: Shortest time between two extrema of the label-free envelopes (one step at 150 steps/min
#: is 0.4 s; a step-time asymmetry of 1.5 : 1 keeps the short step above 0.3 s).
ENVELOPE_GAP_S = 0.3


def envelope_events(
    heel: dict[str, Array],
    toe: dict[str, Array],
    sacrum: Array,
    bout: Bout,
    b_i: int,
    fps: float,
    *,
    refine: bool = True,
) -> list[Event]:
    """A bout's events found without the tracker's leg labels, labelled alternately.

    Whichever foot is in front, the front-most heel is furthest ahead of the
    sacrum at each heel strike and the rear-most toe furthest behind at each
    toe-off, so Zeni's extrema of the envelopes ``max_k (heel_k - sacrum) . f``
    and ``min_k (toe_k - sacrum) . f`` time one heel strike and one toe-off
    per step whatever the labels; the feet are then assigned by
    `alternation.alternating_feet` (the tracker's majority decides which is left).
    """
    sl = slice(bout.start, bout.stop)
    f = bout.forward
    hr = {k: (heel[k][sl] - sacrum[sl]) @ f for k in ("left", "right")}
    tr = {k: (toe[k][sl] - sacrum[sl]) @ f for k in ("left", "right")}
    l_front = hr["left"] >= hr["right"]
    l_back = tr["left"] <= tr["right"]
    front = np.where(l_front, hr["left"], hr["right"])
    back = np.where(l_back, tr["left"], tr["right"])
    hv = np.where(
        l_front, derivative(heel["left"][sl], fps) @ f, derivative(heel["right"][sl], fps) @ f
    )
    tv = np.where(
        l_back, derivative(toe["left"][sl], fps) @ f, derivative(toe["right"][sl], fps) @ f
    )
    hs, to = foot_events(front, back, hv, tv, fps, refine=refine, gap_s=ENVELOPE_GAP_S)
    n = len(front)

    def said(mask: NDArray[np.bool_], at: float) -> str:
        return "left" if mask[min(n - 1, max(0, int(round(at))))] else "right"

    hs_feet = alternating_feet(list(hs), [said(l_front, h) for h in hs])
    to_feet = toe_off_feet(list(to), list(hs), hs_feet)
    out = [
        Event((bout.start + h) / fps, bout.start + h, foot, HEEL_STRIKE, b_i)
        for h, foot in zip(hs, hs_feet, strict=True)
    ] + [
        Event((bout.start + t) / fps, bout.start + t, foot, TOE_OFF, b_i)
        for t, foot in zip(to, to_feet, strict=True)
    ]
    out.sort(key=lambda e: e.frame)
    return out


def drop_close_heel_strikes(events: list[Event], bouts: list[Bout], fps: float) -> list[Event]:
    """Of two heel strikes of opposite feet less than `MIN_STEP_S` apart, keep one.

    The one dropped is the nearer to its bout's start or end: an extremum
    there has only part of its swing in the record (the local-maximum test
    is relaxed at the ends), and the first frames after a tracker's initial
    search are its least settled. ``events`` must be in time order.
    """
    gap = MIN_STEP_S * fps
    out = list(events)
    while True:
        hs = [e for e in out if e.kind == HEEL_STRIKE]
        close = [
            (a, b)
            for a, b in zip(hs, hs[1:], strict=False)
            if a.bout == b.bout and a.foot != b.foot and b.frame - a.frame < gap
        ]
        if not close:
            return out
        a, b = close[0]
        bout = bouts[a.bout]

        def edge(e: Event, bout: Bout = bout) -> float:
            return min(e.frame - bout.start, bout.stop - 1 - e.frame)

        out.remove(a if edge(a) <= edge(b) else b)
