"""A synthetic normal walk with known ground truth: the project's built-in motion.

The demo and the core tests need a walking person whose joint positions, gait
events and gait parameters are known exactly, with no file to read. This
module simulates one from published normative data, in the vocabulary of
`gaitwatch.tracker.joints` (19 points, world metres, z up, floor z = 0).

How the walk is built
---------------------
1. Sagittal joint angles over the gait cycle (phase 0 = heel strike) come from
   the normative mean curves of Winter (2009) *Biomechanics and Motor Control
   of Human Movement*, 4th ed., ch. 4 and appendix, and Perry & Burnfield
   (2010) *Gait Analysis: Normal and Pathological Function*, 2nd ed., ch. 5-7
   (hip 30 deg flexion at initial contact, about 10 deg extension in terminal
   stance; knee 15-20 deg in loading response, about 60 deg in initial swing;
   ankle 5 deg plantarflexion after contact, 10 deg dorsiflexion in terminal
   stance, 15-20 deg plantarflexion at toe off). Landmark values read off
   those curves were fitted by six Fourier harmonics; the coefficients are in
   `HARMONICS` (fit error below 1.4 deg at every phase).
2. Segment lengths scale with body height by Winter's (2009, fig. 4.1)
   anthropometric fractions; hip joint centres sit apart by the regression
   of Harrington et al. (2007, J Biomech 40:595) on a typical pelvis width.
3. Cadence, when not given, follows the walk ratio (step length / cadence)
   of about 0.0064 m per step/min of healthy adults (Sekiya & Nagasaki 1998,
   Gait Posture 7:34), scaled with height.
4. Feet are placed first, the body follows: every stance foot is pinned to its
   footprint and rolls over it (heel rocker, foot flat, forefoot rocker), the
   pelvis height is the highest one the stance legs reach with their
   normative knee flexion, legs are solved by two-link inverse kinematics,
   and the swing foot follows the normative swing, corrected smoothly to leave
   and reach its footprints. So the stance foot never slides, no point goes
   below the floor, and the pelvis oscillates vertically as in real walking.
5. Pelvis sway, rotation and list, trunk lean and counter-rotation, and arm
   swing in antiphase with the legs are small sinusoids of the gait phase.

Recommended use::

    from gaitwatch.synth.normative_walk import simulate_walk
    walk = simulate_walk(6.0, 20.0, height_m=1.72)
    walk.points["l_ankle"]      # (120, 3) metres
    walk.events["r_heel_strike"]  # seconds
    walk.params["cadence_spm"]
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.joints import JOINTS

Array = NDArray[np.float64]

# Sagittal angles in degrees over the gait cycle: a0 + sum_n a_n cos(2 pi n p) + b_n sin(2 pi n p),
# p in [0, 1), p = 0 at heel strike. Hip: flexion +; knee: flexion +; ankle: dorsiflexion +.
# Fitted to landmark values of Winter (2009) / Perry & Burnfield (2010), see the module docstring.
HARMONICS: dict[str, tuple[float, tuple[float, ...], tuple[float, ...]]] = {
    "hip": (
        14.91,
        (18.94, -3.26, -0.16, -0.42, 0.07, -0.26),
        (-1.64, -2.48, 1.41, -0.29, 0.13, 0.04),
    ),
    "knee": (
        24.06,
        (-1.33, -14.13, -1.40, -0.81, -0.37, 0.00),
        (-20.27, 6.51, 3.33, 0.69, 0.23, 0.29),
    ),
    "ankle": (
        -0.43,
        (-1.05, 0.85, -2.33, 2.10, -0.37, 0.37),
        (6.08, -6.40, 1.24, -0.63, -0.66, 0.22),
    ),
}

SIDES = ("l", "r")


def angle_curve(name: str, phase: NDArray[np.floating]) -> Array:
    """Normative sagittal angle `name` ('hip', 'knee', 'ankle') in degrees at gait phases (...)."""
    if name not in HARMONICS:
        raise ValueError(f"unknown angle curve {name!r}; expected one of {sorted(HARMONICS)}")
    a0, a, b = HARMONICS[name]
    p = 2 * np.pi * np.asarray(phase, np.float64)
    out = np.full(p.shape, a0)
    for n, (an, bn) in enumerate(zip(a, b, strict=True), start=1):
        out += an * np.cos(n * p) + bn * np.sin(n * p)
    return out


@dataclass(frozen=True)
class Anthropometry:
    """Segment dimensions in metres, from body height (Winter 2009, fig. 4.1).

    Attributes are lengths of the thigh (hip - knee), shank (knee - ankle),
    foot (heel - toe tip), the ankle's height over the sole and its distance
    in front of the heel, the half distance between hip joint centres, the
    trunk (sacrum - neck), neck - head centre, half distance between the
    shoulder joint centres, the shoulders' drop below the neck point, upper
    arm and forearm.
    """

    height: float
    thigh: float
    shank: float
    foot: float
    ankle_height: float
    heel_back: float
    hip_half_width: float
    trunk: float
    head: float
    shoulder_half_width: float
    shoulder_drop: float
    upper_arm: float
    forearm: float

    @classmethod
    def from_height(cls, height_m: float) -> Anthropometry:
        h = float(height_m)
        # Harrington 2007: HJC 0.33 * pelvis width + 7.3 mm from the midline, pelvis width ~0.145 H
        hip_half = 0.33 * 0.145 * h + 0.0073
        return cls(
            height=h,
            thigh=0.245 * h,  # 0.530 H - 0.285 H
            shank=0.246 * h,  # 0.285 H - 0.039 H
            foot=0.152 * h,
            ankle_height=0.039 * h,
            heel_back=0.2 * 0.152 * h,
            hip_half_width=hip_half,
            trunk=0.30 * h,  # hip joint level 0.530 H to C7 about 0.83 H
            head=0.10 * h,  # C7 to the head centre (eye level 0.936 H)
            shoulder_half_width=0.105 * h,  # glenohumeral centres inside the 0.259 H breadth
            shoulder_drop=0.015 * h,
            upper_arm=0.186 * h,
            forearm=0.146 * h,
        )


@dataclass(frozen=True)
class Walk:
    """A simulated walk and its ground truth.

    Attributes
    ----------
    points : dict[str, (T, 3) ndarray]
        The 19 points of `JOINTS`, world metres, z up.
    fps : float
        Frame rate; frame i is at time i / fps.
    events : dict[str, (k,) ndarray]
        'l_heel_strike', 'l_toe_off', 'r_heel_strike', 'r_toe_off': times in
        seconds inside [0, duration).
    params : dict[str, float]
        The true gait parameters (spec section 5 keys): speed_mps,
        cadence_spm, step_length_m, stride_length_m, step_width_m,
        stride_time_s, stance_pct, swing_pct, double_support_pct.
    heading_rad : float
        Walking direction in the floor plane, from world x towards y.
    """

    points: dict[str, Array]
    fps: float
    events: dict[str, Array]
    params: dict[str, float]
    heading_rad: float


def default_cadence(speed_mps: float, height_m: float = 1.72) -> float:
    """Cadence (steps/min) at which a healthy adult of this height walks at this speed.

    speed = step * cadence / 60 and step = WR * cadence, with the walk ratio
    WR = 0.0064 * height / 1.72 m per step/min (Sekiya & Nagasaki 1998), so
    cadence = sqrt(60 speed / WR).
    """
    wr = 0.0064 * height_m / 1.72
    return float(np.sqrt(60.0 * speed_mps / wr))


def _smoothstep_keys(x: Array, keys: list[tuple[float, float]]) -> Array:
    """Piecewise smoothstep through (x, value) keys, flat at each key; x outside is clamped."""
    kx = np.array([k[0] for k in keys])
    kv = np.array([k[1] for k in keys])
    i = np.clip(np.searchsorted(kx, x, side="right") - 1, 0, len(kx) - 2)
    s = np.clip((x - kx[i]) / (kx[i + 1] - kx[i]), 0.0, 1.0)
    s = s * s * (3 - 2 * s)
    return kv[i] + (kv[i + 1] - kv[i]) * s


def _blend(t: Array, constrained: Array, free: Array, mask: NDArray[np.bool_]) -> Array:
    """`constrained` where mask, elsewhere `free` plus the correction interpolated in time.

    The correction (constrained - free) is linear in time across each gap, so
    the result is continuous where the constraint switches on and off.
    """
    out = np.empty_like(free)
    corr = constrained - free
    for c in range(free.shape[1]) if free.ndim == 2 else [None]:
        sl = (slice(None), c) if c is not None else slice(None)
        interp = np.interp(t, t[mask], corr[sl][mask])
        out[sl] = np.where(mask, constrained[sl], free[sl] + interp)
    return out


def _parabolic_erosion(z: Array, fps: float, accel: float) -> Array:
    """Largest curve below z(t) whose every point lies on a parabola accel * dt^2 under it.

    The lower envelope of the stance legs' reach jumps down where a heel
    strikes; z_s(t) = min_t' z(t') + accel (t - t')^2 stays reachable (z_s <= z)
    and lowers the pelvis in time, with vertical acceleration of at most 2 accel.
    """
    w = int(np.ceil(0.3 * fps))
    out = z.copy()
    for lag in range(1, w + 1):
        pen = accel * (lag / fps) ** 2
        out[lag:] = np.minimum(out[lag:], z[:-lag] + pen)
        out[:-lag] = np.minimum(out[:-lag], z[lag:] + pen)
    return out


def _two_link_knee(hip: Array, ankle: Array, l1: float, l2: float, forward: Array) -> Array:
    """Knee (n, 3) of a leg from hip and ankle (n, 3), bending so the knee points `forward`."""
    d = ankle - hip
    dist = np.linalg.norm(d, axis=1)
    u = d / dist[:, None]
    dist = np.clip(dist, abs(l1 - l2) + 1e-6, l1 + l2 - 1e-9)
    cos_a = (l1 * l1 + dist * dist - l2 * l2) / (2 * l1 * dist)
    sin_a = np.sqrt(np.clip(1 - cos_a * cos_a, 0.0, 1.0))
    n = forward[None, :] - np.sum(forward[None, :] * u, axis=1, keepdims=True) * u
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return hip + l1 * (cos_a[:, None] * u + sin_a[:, None] * n)


def simulate_walk(
    duration_s: float,
    fps: float,
    *,
    height_m: float = 1.72,
    speed_mps: float = 1.2,
    cadence_spm: float | None = None,
    start_xy: tuple[float, float] = (-2.5, 0.0),
    heading_rad: float = 0.0,
    step_width_m: float = 0.1,
    rng: np.random.Generator | None = None,
) -> Walk:
    """Simulate a straight normal walk; the points and their true events and parameters.

    Parameters
    ----------
    duration_s, fps : float
        Length and frame rate; T = round(duration_s * fps) frames at i / fps.
    height_m : float
        Body height; every segment scales with it.
    speed_mps : float
        Mean forward speed of the sacrum.
    cadence_spm : float, optional
        Steps per minute; default `default_cadence(speed_mps, height_m)`.
    start_xy : (2,) floats
        Sacrum position on the floor at t = 0.
    heading_rad : float
        Walking direction, counter-clockwise from world +x.
    step_width_m : float
        Lateral distance between the heel lines of the two feet.
    rng : numpy Generator, optional
        When given, draws the gait phase at t = 0; otherwise the right heel
        strikes at t = 0.

    Returns
    -------
    Walk
    """
    if duration_s <= 0 or fps <= 0:
        raise ValueError(f"duration_s and fps must be positive, got {duration_s}, {fps}")
    if not 0.5 <= height_m <= 2.5:
        raise ValueError(f"height_m must be within 0.5-2.5 m, got {height_m}")
    if not 0.1 <= speed_mps <= 2.5:
        raise ValueError(f"speed_mps must be within 0.1-2.5 m/s for walking, got {speed_mps}")
    body = Anthropometry.from_height(height_m)
    cadence = default_cadence(speed_mps, height_m) if cadence_spm is None else float(cadence_spm)
    if not 40 <= cadence <= 180:
        raise ValueError(f"cadence_spm must be within 40-180 steps/min, got {cadence}")
    stride_t = 120.0 / cadence
    step_len = speed_mps * stride_t / 2
    stance = float(np.clip(0.60 + 0.07 * (1.2 - speed_mps), 0.56, 0.70))
    phase0 = 0.0 if rng is None else float(rng.uniform(0.0, 1.0))
    # the right heel strikes at t = -phase0 * stride_t + k * stride_t
    t_hs0 = -phase0 * stride_t

    n_out = max(1, round(duration_s * fps))
    pad = int(np.ceil(1.5 * stride_t * fps)) + 2
    t = (np.arange(-pad, n_out + pad)) / fps
    n = t.size
    phase = {
        "r": np.mod((t - t_hs0) / stride_t, 1.0),
        "l": np.mod((t - t_hs0) / stride_t - 0.5, 1.0),
    }
    in_stance = {s: phase[s] < stance for s in SIDES}
    lateral = {"l": 1.0, "r": -1.0}
    # hip amplitude follows the step length (normative step about 0.41 H)
    amp = float(np.clip(step_len / (0.41 * height_m), 0.5, 1.3))

    # --- pelvis in the walking frame (x forward, y left) ---
    pr = phase["r"]
    x_p = speed_mps * t
    y_p = -0.02 * np.cos(2 * np.pi * (pr - 0.3)) * np.clip(step_width_m / 0.1, 0.5, 2.0)
    yaw = np.radians(4.0 * amp) * np.cos(2 * np.pi * pr)  # right hip forward at right heel strike
    obliquity = np.radians(3.0) * np.cos(2 * np.pi * (pr - 0.3))  # swing side drops
    hip_off: dict[str, Array] = {}
    for s in SIDES:
        w = lateral[s] * body.hip_half_width
        # obliquity > 0 (right mid-stance) drops the left, swinging side
        hip_off[s] = np.stack([-w * np.sin(yaw), w * np.cos(yaw), -w * np.sin(obliquity)], axis=1)

    # --- free (normative) leg kinematics relative to the hip ---
    fk_ankle: dict[str, Array] = {}
    fk_pitch: dict[str, Array] = {}
    knee_deg: dict[str, Array] = {}
    for s in SIDES:
        hip_a = angle_curve("hip", phase[s])
        hip_a = 10.0 + (hip_a - 10.0) * amp
        knee_a = angle_curve("knee", phase[s])
        thigh = np.radians(hip_a)
        shank = thigh - np.radians(knee_a)
        fk_ankle[s] = np.stack(
            [
                body.thigh * np.sin(thigh) + body.shank * np.sin(shank),
                np.zeros(n),
                -body.thigh * np.cos(thigh) - body.shank * np.cos(shank),
            ],
            axis=1,
        )
        fk_pitch[s] = shank + np.radians(angle_curve("ankle", phase[s]))
        knee_deg[s] = knee_a

    # --- stance feet: footprints and the roll over them ---
    toe_out = np.radians(6.0)
    heel_rel = np.array([-body.heel_back, -body.ankle_height])  # (forward, up) from the ankle
    toe_rel = np.array([body.foot - body.heel_back, -body.ankle_height])
    pitch_keys = [
        (0.0, np.radians(20.0)),
        (0.2 * stance, 0.0),
        (0.55 * stance, 0.0),
        (0.83 * stance, np.radians(-15.0)),
        (stance, np.radians(-50.0)),
    ]
    d_hs = 0.45 * step_len  # heel strikes this far ahead of the sacrum
    st_ankle: dict[str, Array] = {}
    st_pitch: dict[str, Array] = {}
    fdir: dict[str, Array] = {}
    for s in SIDES:
        g = toe_out * lateral[s]
        fdir[s] = np.array([np.cos(g), np.sin(g)])
        offset = 0.0 if s == "r" else 0.5
        k = np.floor((t - t_hs0) / stride_t - offset)
        t_strike = t_hs0 + (k + offset) * stride_t
        heel_fp = np.stack(
            [speed_mps * t_strike + d_hs, np.full(n, lateral[s] * step_width_m / 2)], axis=1
        )
        psi = _smoothstep_keys(phase[s], pitch_keys)
        c, sn = np.cos(psi), np.sin(psi)

        def rot(v: Array, c: Array = c, sn: Array = sn) -> Array:
            return np.stack([v[0] * c - v[1] * sn, v[0] * sn + v[1] * c], axis=1)

        on_heel = psi >= 0
        contact_f = np.where(on_heel, 0.0, body.foot)  # contact point along the foot from the heel
        rel = np.where(on_heel[:, None], rot(heel_rel), rot(toe_rel))  # contact - ankle
        contact_xy = heel_fp + contact_f[:, None] * fdir[s]
        ankle_xy = contact_xy - rel[:, :1] * fdir[s]
        ankle_z = -rel[:, 1]
        st_ankle[s] = np.column_stack([ankle_xy, ankle_z])
        st_pitch[s] = psi

    # --- pelvis height: the highest the stance legs reach with normative knee flexion ---
    z_cand = np.full((2, n), np.inf)
    for i, s in enumerate(SIDES):
        hip_xy = np.column_stack([x_p, y_p]) + hip_off[s][:, :2]
        kn = np.radians(knee_deg[s])
        reach = np.sqrt(body.thigh**2 + body.shank**2 + 2 * body.thigh * body.shank * np.cos(kn))
        dxy2 = np.sum((hip_xy - st_ankle[s][:, :2]) ** 2, axis=1)
        zc = st_ankle[s][:, 2] + np.sqrt(np.clip(reach**2 - dxy2, 1e-4, None)) - hip_off[s][:, 2]
        z_cand[i] = np.where(in_stance[s], zc, np.inf)
    z_p = _parabolic_erosion(z_cand.min(axis=0), fps, accel=1.5)
    sacrum = np.column_stack([x_p, y_p, z_p])

    pts: dict[str, Array] = {"sacrum": sacrum}
    forward3 = np.array([1.0, 0.0, 0.0])
    for s in SIDES:
        hip = sacrum + hip_off[s]
        free_ankle = hip + fk_ankle[s]
        ankle = _blend(t, st_ankle[s], free_ankle, in_stance[s])
        pitch = _blend(t, st_pitch[s], fk_pitch[s], in_stance[s])
        # swing ankle within reach of the leg
        d = ankle - hip
        dist = np.linalg.norm(d, axis=1)
        lmax = 0.995 * (body.thigh + body.shank)
        scale = np.where(dist > lmax, lmax / dist, 1.0)
        ankle = np.where(in_stance[s][:, None], ankle, hip + d * scale[:, None])
        c, sn = np.cos(pitch), np.sin(pitch)
        f3 = np.array([fdir[s][0], fdir[s][1], 0.0])
        up3 = np.array([0.0, 0.0, 1.0])

        def foot_point(
            v: Array, c: Array = c, sn: Array = sn, f3: Array = f3, up3: Array = up3
        ) -> Array:
            along = v[0] * c - v[1] * sn
            vert = v[0] * sn + v[1] * c
            return along[:, None] * f3 + vert[:, None] * up3

        heel = ankle + foot_point(heel_rel)
        toe = ankle + foot_point(toe_rel)
        lift = np.maximum(0.0, -np.minimum(heel[:, 2], toe[:, 2]))
        lift = np.where(in_stance[s], 0.0, lift)
        for p in (ankle, heel, toe):
            p[:, 2] += lift
        knee = _two_link_knee(hip, ankle, body.thigh, body.shank, forward3)
        pts[f"{s}_hip"] = hip
        pts[f"{s}_knee"] = knee
        pts[f"{s}_ankle"] = ankle
        pts[f"{s}_heel"] = heel
        pts[f"{s}_toe"] = toe

    # --- trunk, head and arms ---
    lean = np.radians(4.0)
    trunk_dir = np.array([np.sin(lean), 0.0, np.cos(lean)])
    neck = sacrum + body.trunk * trunk_dir + np.column_stack([np.zeros(n), -0.4 * y_p, np.zeros(n)])
    pts["neck"] = neck
    pts["head"] = neck + body.head * np.array(
        [np.sin(np.radians(8.0)), 0.0, np.cos(np.radians(8.0))]
    )
    thorax_yaw = -0.5 * yaw
    for s in SIDES:
        w = lateral[s] * body.shoulder_half_width
        sh = neck + np.column_stack(
            [-w * np.sin(thorax_yaw), w * np.cos(thorax_yaw), np.full(n, -body.shoulder_drop)]
        )
        other = "r" if s == "l" else "l"
        hip_other = angle_curve("hip", phase[other])
        flex = np.radians(-3.0 + 0.7 * amp * (hip_other - 10.0))  # antiphase with own leg
        elbow_flex = np.radians(20.0) + 0.5 * np.clip(flex, 0.0, None)
        abd = np.radians(6.0) * lateral[s]
        up_dir = np.stack(
            [np.sin(flex), np.full(n, np.sin(abd)), -np.cos(flex) * np.cos(abd)], axis=1
        )
        fa = flex + elbow_flex
        fo_dir = np.stack([np.sin(fa), np.full(n, np.sin(abd)), -np.cos(fa) * np.cos(abd)], axis=1)
        elbow = sh + body.upper_arm * up_dir / np.linalg.norm(up_dir, axis=1, keepdims=True)
        wrist = elbow + body.forearm * fo_dir / np.linalg.norm(fo_dir, axis=1, keepdims=True)
        pts[f"{s}_shoulder"] = sh
        pts[f"{s}_elbow"] = elbow
        pts[f"{s}_wrist"] = wrist

    # --- to the world frame, crop the padding ---
    ch, sh_ = np.cos(heading_rad), np.sin(heading_rad)
    rz = np.array([[ch, -sh_, 0.0], [sh_, ch, 0.0], [0.0, 0.0, 1.0]])
    origin = np.array([start_xy[0], start_xy[1], 0.0])
    out = {name: (pts[name] @ rz.T + origin)[pad : pad + n_out] for name in JOINTS}

    events: dict[str, Array] = {}
    t_end = n_out / fps
    for s in SIDES:
        offset = 0.0 if s == "r" else 0.5
        k = np.arange(np.floor(-t_hs0 / stride_t) - 2, np.ceil((t_end - t_hs0) / stride_t) + 2)
        hs = t_hs0 + (k + offset) * stride_t
        to = hs + stance * stride_t
        events[f"{s}_heel_strike"] = hs[(hs >= 0) & (hs < t_end)]
        events[f"{s}_toe_off"] = to[(to >= 0) & (to < t_end)]
    params = {
        "speed_mps": float(speed_mps),
        "cadence_spm": float(cadence),
        "step_length_m": float(step_len),
        "stride_length_m": float(2 * step_len),
        "step_width_m": float(step_width_m),
        "stride_time_s": float(stride_t),
        "stance_pct": 100.0 * stance,
        "swing_pct": 100.0 * (1 - stance),
        "double_support_pct": 100.0 * 2 * (stance - 0.5),
    }
    return Walk(points=out, fps=float(fps), events=events, params=params, heading_rad=heading_rad)


def normative_walk(
    duration_s: float,
    fps: float,
    *,
    height_m: float = 1.72,
    speed_mps: float = 1.2,
    cadence_spm: float | None = None,
    start_xy: tuple[float, float] = (-2.5, 0.0),
    heading_rad: float = 0.0,
    step_width_m: float = 0.1,
    rng: np.random.Generator | None = None,
) -> dict[str, Array]:
    """The points (name -> (T, 3)) of `simulate_walk` with the same arguments."""
    return simulate_walk(
        duration_s,
        fps,
        height_m=height_m,
        speed_mps=speed_mps,
        cadence_spm=cadence_spm,
        start_xy=start_xy,
        heading_rad=heading_rad,
        step_width_m=step_width_m,
        rng=rng,
    ).points


def find_cycle(
    points: Mapping[str, NDArray[np.floating]],
    fps: float,
    *,
    min_s: float = 0.7,
    max_s: float = 2.0,
) -> tuple[int, int]:
    """Frames (i, j) bounding the gait cycle whose end pose best matches its start.

    The pose is every point relative to the sacrum (points with NaN are left
    out), compared together with its velocity, so the seam (j -> i) of a
    repeated cycle is continuous in position and speed. One stride lies in
    [min_s, max_s] seconds; keep max_s below two strides.

    Returns
    -------
    (i, j) : ints, with j - i frames the cycle length.
    """
    if "sacrum" not in points:
        raise ValueError("points need a 'sacrum' trajectory to find a gait cycle")
    root = np.asarray(points["sacrum"], np.float64)
    T = root.shape[0]
    rel = [
        np.asarray(p, np.float64) - root
        for name, p in points.items()
        if name != "sacrum" and np.all(np.isfinite(p))
    ]
    if not rel or not np.all(np.isfinite(root)):
        raise ValueError("find_cycle needs a sacrum and at least one other point with no NaN")
    f = np.concatenate(rel, axis=1)  # (T, 3k)
    v = np.gradient(f, axis=0) * (0.1 * fps)  # velocity over 0.1 s, comparable to positions
    feat = np.concatenate([f, v], axis=1)
    lo, hi = max(2, int(np.ceil(min_s * fps))), int(np.floor(max_s * fps))
    if T <= lo:
        raise ValueError(
            f"a walk of {T} frames at {fps} fps is shorter than one stride ({min_s} s)"
        )
    best, best_ij = np.inf, (0, min(T - 1, lo))
    for lag in range(lo, min(hi, T - 1) + 1):
        cost = np.sum((feat[lag:] - feat[:-lag]) ** 2, axis=1)
        i = int(np.argmin(cost))
        if cost[i] < best:
            best, best_ij = float(cost[i]), (i, i + lag)
    return best_ij


def repeat_cycle(
    points: Mapping[str, NDArray[np.floating]],
    fps: float,
    n_cycles: int,
    *,
    cycle: tuple[int, int] | None = None,
) -> dict[str, Array]:
    """A longer walk: one gait cycle repeated `n_cycles` times in all, advancing each time.

    The frames before the cycle come first, then the cycle [i, j) n_cycles
    times, each copy shifted by the cycle's horizontal displacement D (sacrum
    at j minus at i, z set to 0), then the frames after it shifted by
    (n_cycles - 1) D. Feet planted in one copy land on the footprints one
    stride further in the next. Works for any point names.

    Parameters
    ----------
    points : mapping name -> (T, 3) ndarray
    fps : float
    n_cycles : int
        Occurrences of the cycle in the result (1 returns a copy).
    cycle : (i, j), optional
        The cycle's frames; default `find_cycle(points, fps)`.

    Returns
    -------
    dict name -> (T + (n_cycles - 1) (j - i), 3) ndarray
    """
    if n_cycles < 1:
        raise ValueError(f"n_cycles must be at least 1, got {n_cycles}")
    i, j = find_cycle(points, fps) if cycle is None else cycle
    root = np.asarray(points["sacrum"], np.float64)
    if not 0 <= i < j <= root.shape[0] - 1:
        raise ValueError(f"cycle {(i, j)} is not inside the walk's {root.shape[0]} frames")
    disp = root[j] - root[i]
    disp[2] = 0.0
    out: dict[str, Array] = {}
    for name, p in points.items():
        p = np.asarray(p, np.float64)
        parts = [p[:i]]
        parts += [p[i:j] + k * disp for k in range(n_cycles)]
        parts.append(p[j:] + (n_cycles - 1) * disp)
        out[name] = np.concatenate(parts, axis=0)
    return out
