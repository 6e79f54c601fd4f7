"""Per-step and per-stride rows, and the episode parameters of spec section 5.

Definitions (Perry & Burnfield, *Gait Analysis*, 2nd ed.; spec section 5):

- a **step** runs from a heel strike of one foot to the next heel strike of
  the other; it belongs to the foot that lands (a *left step* ends with a
  left heel strike). Step length is the heel-to-heel distance along the
  bout's walking direction between the two footprints, step width the
  distance across it (base of support), as an instrumented walkway measures
  them. A footprint is the heel's median position over `PLANT_WINDOW_S`
  after its heel strike, so lengths do not depend on the exact event time;
- a **stride** runs between two heel strikes of the same foot with one heel
  strike of the other foot between them. Stride length is that heel's
  displacement along the walking direction; stance = heel strike to toe-off
  of the same foot, swing = the rest; double support = initial (heel strike
  to the other foot's toe-off) plus terminal (the other foot's heel strike
  to this foot's toe-off), all as % of the stride time;
- **speed** is the sacrum's advance along the walking direction over each
  stride divided by its duration, averaged over strides;
- sagittal **knee angle** is 180 deg minus the angle between thigh and shank
  projected on the sagittal plane; **hip angle** is the thigh's angle from
  the downward vertical in that plane (thigh-to-vertical, not to the pelvis:
  the pelvis tilts only a few degrees in walking); range of motion = max -
  min over each stride, averaged.

A parameter is ``None`` when the episode lacks what it needs
(`MIN_STRIDES_CV` strides for the CV, a left and a right step for the
asymmetry, one stride for stride values, two steps for cadence), and on a
treadmill speed, lengths and distance are ``None`` unless the belt speed is
given (then ``length = belt speed * time``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.gait.bouts import Bout
from gaitwatch.tracker.gait.events import HEEL_STRIKE, TOE_OFF, Event
from gaitwatch.tracker.gait.signal import interp_at

Array = NDArray[np.float64]

#: The keys of spec section 5, in its order.
PARAMETER_KEYS: tuple[str, ...] = (
    "speed_mps",
    "cadence_spm",
    "step_length_m",
    "step_length_l_m",
    "step_length_r_m",
    "stride_length_m",
    "step_width_m",
    "stride_time_s",
    "stride_time_cv_pct",
    "stance_pct",
    "swing_pct",
    "double_support_pct",
    "knee_rom_l_deg",
    "knee_rom_r_deg",
    "hip_rom_l_deg",
    "hip_rom_r_deg",
    "step_asymmetry_pct",
    "steps",
    "strides",
    "duration_s",
    "distance_m",
    "quality",
)

MIN_STRIDES_CV = 4
MIN_STEPS_CADENCE = 2
MAX_STEP_S = 1.5
MAX_STRIDE_S = 2.5
#: A heel's footprint is its median position over this window after its heel strike
#: (the heel is on the ground by then in every gait; the median resists tracker noise).
PLANT_WINDOW_S = (0.04, 0.2)


def sagittal_angles(
    hip: Array, knee: Array, ankle: Array, forward: Array, lateral: Array
) -> tuple[Array, Array]:
    """Knee flexion and hip flexion (deg) in the sagittal plane spanned by ``forward`` and z.

    Parameters
    ----------
    hip, knee, ankle : (n, 3) ndarray
    forward, lateral : (3,) ndarray

    Returns
    -------
    knee_flexion, hip_flexion : (n,) ndarray
        0 deg for a straight leg; hip flexion is positive with the thigh forward.
    """

    def sag(v: Array) -> Array:
        return v - np.outer(v @ lateral, lateral)

    thigh_up = sag(hip - knee)
    shank = sag(ankle - knee)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos = np.sum(thigh_up * shank, axis=1) / (
            np.linalg.norm(thigh_up, axis=1) * np.linalg.norm(shank, axis=1)
        )
    knee_flex = 180.0 - np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    down = -thigh_up
    hip_flex = np.degrees(np.arctan2(down @ forward, -down[:, 2]))
    return knee_flex, hip_flex


def build_rows(
    events: Sequence[Event],
    bouts: Sequence[Bout],
    heel: dict[str, Array],
    sacrum: Array,
    legs: dict[str, dict[str, Array]],
    fps: float,
    *,
    treadmill: bool,
    belt_speed_mps: float | None,
    relabelled: Sequence[int] = (),
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Steps and strides of every bout.

    Parameters
    ----------
    events : sequence of Event, time-ordered
    bouts : the bouts the events refer to
    heel : "left"/"right" -> (T, 3) smoothed heel (or ankle) trajectory
    sacrum : (T, 3) smoothed sacrum
    legs : "left"/"right" -> {"hip", "knee", "ankle"} (T, 3) for the angles
    fps : float
    treadmill, belt_speed_mps : see `analyze_gait`
    relabelled : indices of the bouts whose heel strikes were labelled anew by their timing
        (`events.detect_events`): there the tracker's leg labels are not to be trusted, and a
        heel strike's footprint is that of the heel in front at that frame (the landing one)

    Returns
    -------
    steps, strides : list of dict
        Steps: ``foot`` (the foot landing), ``bout``, ``start_s``/``end_s`` (the
        two heel strikes), ``heel_strike_s``, ``toe_off_s`` (that foot's lift-off
        before it, or None), ``time_s``, ``length_m``, ``width_m``. Strides:
        ``foot``, ``bout``, ``start_s``, ``end_s``, ``time_s``, ``length_m``,
        ``speed_mps``, ``stance_pct``, ``swing_pct``, ``double_support_pct``,
        ``knee_rom_deg``, ``hip_rom_deg``.
    """
    steps: list[dict[str, Any]] = []
    strides: list[dict[str, Any]] = []
    other = {"left": "right", "right": "left"}
    lengths_ok = not treadmill or belt_speed_mps is not None
    lo_n, hi_n = (max(1, int(round(w * fps))) for w in PLANT_WINDOW_S)
    for b_i, b in enumerate(bouts):
        ev = [e for e in events if e.bout == b_i]
        hs = [e for e in ev if e.kind == HEEL_STRIKE]
        to = {
            f: np.array([e.frame for e in ev if e.kind == TOE_OFF and e.foot == f]) for f in other
        }
        f, lat = b.forward, b.lateral
        sl = slice(b.start, b.stop)

        prints = [
            _footprint(
                _landing_heel(heel, e.frame, f) if b_i in relabelled else heel[e.foot],
                e.frame, b.stop, lo_n, hi_n,
            )
            for e in hs
        ]  # fmt: skip
        angles = {
            foot: sagittal_angles(legs[foot]["hip"][sl], legs[foot]["knee"][sl],
                                  legs[foot]["ankle"][sl], f, lat)
            for foot in other
        }  # fmt: skip
        # Steps: consecutive heel strikes of alternating feet.
        for k, (a, c) in enumerate(zip(hs[:-1], hs[1:], strict=True)):
            dt = (c.frame - a.frame) / fps
            if a.foot == c.foot or dt > MAX_STEP_S:
                continue
            d = prints[k + 1] - prints[k]
            if treadmill:
                length = None if belt_speed_mps is None else belt_speed_mps * dt
            else:
                length = float(d @ f)
            swing_to = to[c.foot][(to[c.foot] > a.frame) & (to[c.foot] < c.frame)]
            steps.append({
                "foot": c.foot, "bout": b_i, "start_s": round(a.t, 4), "end_s": round(c.t, 4),
                "heel_strike_s": round(c.t, 4),
                "toe_off_s": round(float(swing_to[-1]) / fps, 4) if swing_to.size else None,
                "time_s": round(dt, 4), "length_m": _r(length), "width_m": _r(abs(float(d @ lat))),
            })  # fmt: skip
        # Strides: two heel strikes of one foot with one of the other foot between.
        for i, a in enumerate(hs):
            nxt = next((k for k in range(i + 1, len(hs)) if hs[k].foot == a.foot), None)
            if nxt is None:
                continue
            c = hs[nxt]
            between = [e for e in hs[i + 1 : nxt] if e.foot == other[a.foot]]
            dt = (c.frame - a.frame) / fps
            if len(between) != 1 or dt > MAX_STRIDE_S:
                continue
            mid = between[0]
            own_to = _first_between(to[a.foot], a.frame, c.frame)
            opp_to = _first_between(to[other[a.foot]], a.frame, mid.frame)
            stance = None if own_to is None else (own_to - a.frame) / fps
            ds = None
            if own_to is not None and opp_to is not None and mid.frame < own_to:
                ds = ((opp_to - a.frame) + (own_to - mid.frame)) / fps
            if lengths_ok:
                if treadmill:
                    length = belt_speed_mps * dt if belt_speed_mps is not None else None
                    speed = belt_speed_mps
                else:
                    sp = interp_at(sacrum, np.array([a.frame, c.frame]))
                    length = float((prints[nxt] - prints[i]) @ f)
                    speed = float((sp[1] - sp[0]) @ f) / dt
            else:
                length = speed = None
            i0, i1 = int(np.floor(a.frame)) - b.start, int(np.ceil(c.frame)) - b.start + 1
            kf, hf = angles[a.foot][0][i0:i1], angles[a.foot][1][i0:i1]
            strides.append({
                "foot": a.foot, "bout": b_i, "start_s": round(a.t, 4), "end_s": round(c.t, 4),
                "time_s": round(dt, 4), "length_m": _r(length), "speed_mps": _r(speed),
                "stance_pct": _r(None if stance is None else 100 * stance / dt, 2),
                "swing_pct": _r(None if stance is None else 100 * (1 - stance / dt), 2),
                "double_support_pct": _r(None if ds is None else 100 * ds / dt, 2),
                "knee_rom_deg": _r(_rom(kf), 2), "hip_rom_deg": _r(_rom(hf), 2),
            })  # fmt: skip
    return steps, strides


def _landing_heel(heel: dict[str, Array], frame: float, forward: Array) -> Array:
    """The heel trajectory that is further forward at ``frame``: at a heel strike, the
    landing foot's, whatever the tracker called it."""
    i = min(len(heel["left"]) - 1, max(0, int(round(frame))))
    ahead = float((heel["left"][i] - heel["right"][i]) @ forward)
    return heel["right"] if np.isfinite(ahead) and ahead < 0 else heel["left"]


def _footprint(track: Array, frame: float, stop: int, lo_n: int, hi_n: int) -> Array:
    """Median heel position over `PLANT_WINDOW_S` after a heel strike (before ``stop``)."""
    i = int(np.ceil(frame))
    w = track[min(i + lo_n, stop - 1) : min(i + hi_n, stop - 1) + 1]
    w = w[np.all(np.isfinite(w), axis=1)]
    return np.median(w, axis=0) if len(w) else interp_at(track, np.array([frame]))[0]


def _first_between(frames: Array, lo: float, hi: float) -> float | None:
    k = frames[(frames > lo) & (frames < hi)]
    return float(k[0]) if k.size else None


def _rom(x: Array) -> float | None:
    x = x[np.isfinite(x)]
    return float(x.max() - x.min()) if x.size >= 3 else None


def _r(x: float | None, nd: int = 4) -> float | None:
    return None if x is None or not np.isfinite(x) else round(float(x), nd)


def _mean(rows: Sequence[dict[str, Any]], key: str, **match: str) -> float | None:
    vals = [r[key] for r in rows if r[key] is not None and all(r[k] == v for k, v in match.items())]
    return float(np.mean(vals)) if vals else None


def episode_parameters(
    steps: Sequence[dict[str, Any]],
    strides: Sequence[dict[str, Any]],
    *,
    duration_s: float | None,
    distance_m: float | None,
    quality: float,
) -> dict[str, float | int | None]:
    """The section-5 parameters from the rows (None where not measurable)."""
    p: dict[str, float | int | None] = dict.fromkeys(PARAMETER_KEYS)
    step_times = [s["time_s"] for s in steps]
    stride_times = np.array([s["time_s"] for s in strides])
    if len(step_times) >= MIN_STEPS_CADENCE:
        p["cadence_spm"] = 60.0 / float(np.mean(step_times))
    elif stride_times.size:
        p["cadence_spm"] = 120.0 / float(stride_times.mean())
    p["speed_mps"] = _mean(strides, "speed_mps")
    p["step_length_m"] = _mean(steps, "length_m")
    p["step_length_l_m"] = _mean(steps, "length_m", foot="left")
    p["step_length_r_m"] = _mean(steps, "length_m", foot="right")
    p["stride_length_m"] = _mean(strides, "length_m")
    p["step_width_m"] = _mean(steps, "width_m")
    if stride_times.size:
        p["stride_time_s"] = float(stride_times.mean())
    if stride_times.size >= MIN_STRIDES_CV:
        p["stride_time_cv_pct"] = float(100.0 * stride_times.std(ddof=1) / stride_times.mean())
    for k in ("stance_pct", "swing_pct", "double_support_pct"):
        p[k] = _mean(strides, k)
    for side, foot in (("l", "left"), ("r", "right")):
        p[f"knee_rom_{side}_deg"] = _mean(strides, "knee_rom_deg", foot=foot)
        p[f"hip_rom_{side}_deg"] = _mean(strides, "hip_rom_deg", foot=foot)
    sl, sr = p["step_length_l_m"], p["step_length_r_m"]
    if sl is not None and sr is not None and (sl + sr) > 0:
        p["step_asymmetry_pct"] = 100.0 * abs(sl - sr) / (0.5 * (sl + sr))
    p["steps"] = len(steps)
    p["strides"] = len(strides)
    p["duration_s"] = duration_s
    p["distance_m"] = distance_m
    p["quality"] = quality
    return {k: (v if v is None or isinstance(v, int) else round(float(v), 4)) for k, v in p.items()}
