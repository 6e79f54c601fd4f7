"""An analytic walker with exactly known cadence, step length and width, for the gait tests.

Feet are placed first: foot k of the walk lands at path distance
``s_k = s0 + k * step_length`` (alternating feet, +-width/2 across the
path) at time ``t_k = t0 + k * step_time``, stays flat on the floor for the
stance, and swings to its next footprint along a minimum-jerk profile
(cubic Hermite, leaving at `TOE_OFF_SPEED` and landing at
`HEEL_STRIKE_SPEED`, as real feet do: they are not at rest when the force
plate switches) with a sinusoidal lift. The sacrum
moves at constant speed with small sway and bob. A path can include a
semicircular turn: points are mapped from path coordinates (distance along,
offset to the left, height) onto the curved path, so stance feet stay
pinned to the floor even in the turn. ``treadmill=True`` removes the
forward progression (the belt carries the stance foot back).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


#: Foot speeds (m/s) at lift-off and at landing, roughly those of real walking
#: (the force-plate comparison of the event detector implies about these).
TOE_OFF_SPEED = 1.0
HEEL_STRIKE_SPEED = 0.8


@dataclass
class Walk:
    points: dict[str, Array]
    fps: float
    heel_strikes: dict[str, Array]  # foot -> times (s)
    toe_offs: dict[str, Array]
    speed: float
    turn: tuple[float, float] | None  # (start_s, end_s) of the turn, if any


def _hermite(tau: Array, m0: float, m1: float) -> Array:
    """0 -> 1 over tau in [0, 1] with slopes m0 at lift-off and m1 at landing (cubic Hermite)."""
    return (tau**3 - 2 * tau**2 + tau) * m0 + (-2 * tau**3 + 3 * tau**2) + (tau**3 - tau**2) * m1


def synthetic_walk(
    *,
    cadence_spm: float = 110.0,
    step_length_m: float = 0.65,
    step_width_m: float = 0.12,
    stance_frac: float = 0.62,
    fps: float = 100.0,
    duration_s: float = 8.0,
    treadmill: bool = False,
    turn_at_m: float | None = None,
    turn_radius_m: float = 0.8,
    heading_deg: float = 30.0,
) -> Walk:
    """Simulate the walk; see the module docstring. ``turn_at_m``: path distance of a U-turn."""
    step_t = 60.0 / cadence_spm
    stride_t = 2 * step_t
    v = step_length_m / step_t
    T = int(round(duration_s * fps))
    t = np.arange(T) / fps
    s_sac = v * t  # sacrum distance along the path
    heel_ahead = 0.5 * v * stance_frac * stride_t  # heel ahead of the sacrum at heel strike
    n_steps = int(duration_s / step_t) + 4
    k = np.arange(-2, n_steps)
    t_hs = k * step_t
    s_hs = v * t_hs + heel_ahead
    feet = {"left": k % 2 == 0, "right": k % 2 == 1}
    pts: dict[str, Array] = {}
    hs: dict[str, Array] = {}
    to: dict[str, Array] = {}
    foot_len, ankle_fwd, ankle_up = 0.22, 0.05, 0.07
    for foot, sel in feet.items():
        th, sh = t_hs[sel], s_hs[sel]  # this foot's heel strikes, every stride
        side = 1.0 if foot == "left" else -1.0
        s_heel = np.empty(T)
        lift = np.zeros(T)
        for a in range(len(th) - 1):
            t_to = th[a] + stance_frac * stride_t
            m_st = (t >= th[a]) & (t < t_to)
            m_sw = (t >= t_to) & (t < th[a + 1])
            s_heel[m_st] = sh[a]
            tau = (t[m_sw] - t_to) / (th[a + 1] - t_to)
            dur = th[a + 1] - t_to
            dist = sh[a + 1] - sh[a]
            m0, m1 = TOE_OFF_SPEED * dur / dist, HEEL_STRIKE_SPEED * dur / dist
            s_heel[m_sw] = sh[a] + dist * _hermite(tau, m0, m1)
            lift[m_sw] = 0.06 * np.sin(np.pi * tau)
        inside = (th >= 0) & (th <= duration_s - 1 / fps)
        hs[foot] = th[inside]
        tos = th + stance_frac * stride_t
        to[foot] = tos[(tos >= 0) & (tos <= duration_s - 1 / fps)]
        u = np.full(T, side * step_width_m / 2)
        heel = np.stack([s_heel, u, 0.03 + lift], axis=1)
        toe = heel + np.array([foot_len, 0, -0.01])
        toe[:, 2] = np.maximum(toe[:, 2], 0.02 + 0.5 * lift)
        ankle = heel + np.array([ankle_fwd, 0, ankle_up])
        pts[f"{foot[0]}_heel"], pts[f"{foot[0]}_toe"], pts[f"{foot[0]}_ankle"] = heel, toe, ankle
    sway = 0.02 * np.sin(2 * np.pi * t / stride_t)
    bob = 0.02 * np.cos(4 * np.pi * t / stride_t)
    sac = np.stack([s_sac, sway, 0.95 + bob], axis=1)
    pts["sacrum"] = sac
    for side, sgn in (("l", 1.0), ("r", -1.0)):
        hip = sac + np.array([0, sgn * 0.09, 0])
        ank = pts[f"{side}_ankle"]
        knee = 0.5 * (hip + ank) + np.array([0.06, 0, 0])
        pts[f"{side}_hip"], pts[f"{side}_knee"] = hip, knee
    pts["neck"] = sac + np.array([0, 0, 0.5])
    pts["head"] = sac + np.array([0, 0, 0.7])
    if treadmill:
        for name in pts:
            pts[name] = pts[name] - np.stack([s_sac, np.zeros(T), np.zeros(T)], axis=1)
    turn = None
    if turn_at_m is not None:
        pts = {n: _bend(p, turn_at_m, turn_radius_m) for n, p in pts.items()}
        t0 = turn_at_m / v
        turn = (t0, t0 + np.pi * turn_radius_m / v)
    h = np.radians(heading_deg)
    R = np.array([[np.cos(h), -np.sin(h), 0], [np.sin(h), np.cos(h), 0], [0, 0, 1]])
    pts = {n: p @ R.T + np.array([1.0, -2.0, 0.0]) for n, p in pts.items()}
    return Walk(pts, fps, hs, to, 0.0 if treadmill else v, turn)


def _bend(p: Array, s_turn: float, r: float) -> Array:
    """Map path coordinates (s, u = left offset, z) onto a straight, a left U-turn, and back."""
    s, u, z = p[:, 0], p[:, 1], p[:, 2]
    out = np.empty_like(p)
    arc = np.pi * r
    a = s <= s_turn
    b = (s > s_turn) & (s <= s_turn + arc)
    c = s > s_turn + arc
    out[a] = np.stack([s[a], u[a], z[a]], axis=1)
    phi = (s[b] - s_turn) / r  # angle travelled round the centre (s_turn, r)
    # Centre of the turn is at (s_turn, r); the walker starts at angle -pi/2 from it.
    rad = r - u[b]
    out[b] = np.stack([s_turn + rad * np.sin(phi), r - rad * np.cos(phi), z[b]], axis=1)
    back = s[c] - s_turn - arc
    out[c] = np.stack([s_turn - back, 2 * r - u[c], z[c]], axis=1)
    return out


def swap_legs(points: dict[str, Array], frames: Array) -> dict[str, Array]:
    """The tracker's mistake: l_/r_ knee, ankle, heel and toe exchanged on ``frames``."""
    out = {k: v.copy() for k, v in points.items()}
    for part in ("knee", "ankle", "heel", "toe"):
        lv, rv = out[f"l_{part}"], out[f"r_{part}"]
        lv[frames], rv[frames] = points[f"r_{part}"][frames], points[f"l_{part}"][frames]
    return out
