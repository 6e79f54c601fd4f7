"""Standard camera set-ups for test scenes: a side view of a walkway and two views 90 degrees apart.

The walkway runs along world +x through ``(center_x, walkway_y)`` on the floor
(z = 0, z up, metres), which is where `gaitwatch.synth.normative_walk`
walks by default. Cameras are `gaitwatch.tracker.camera.Camera` objects with
OpenCV conventions and a little lens distortion, as a cheap webcam has.

Recommended use::

    from gaitwatch.synth.scene_setups import side_view, two_views, perturb
    cams = two_views()                          # the truth the scene is rendered with
    calib = [perturb(c, rng) for c in cams]     # what the tracker is told
"""

from __future__ import annotations

from collections.abc import Mapping

import cv2
import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.camera import Camera

Array = NDArray[np.float64]

# mild barrel distortion (k1, k2, p1, p2) of a typical wide webcam lens
WEBCAM_DISTORTION = (-0.06, 0.012, 0.0, 0.0)


def look_at(
    position: tuple[float, float, float] | Array,
    target: tuple[float, float, float] | Array,
    *,
    size: tuple[int, int] = (640, 480),
    focal_px: float = 600.0,
    dist: tuple[float, ...] = WEBCAM_DISTORTION,
    name: str = "cam",
    table: str = "cam_1",
) -> Camera:
    """A level camera (no roll) at `position` whose optical axis passes through `target`.

    Parameters
    ----------
    position, target : (3,) world metres
    size : (width, height) pixels; the principal point is the image centre.
    focal_px : focal length in pixels (square pixels).
    dist : OpenCV distortion coefficients.

    Returns
    -------
    Camera
    """
    c = np.asarray(position, np.float64)
    z = np.asarray(target, np.float64) - c
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("look_at: a camera looking straight up or down needs a roll; tilt it")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])  # rows: camera axes in world coordinates
    rvec = cv2.Rodrigues(R)[0].ravel()
    tvec = -R @ c
    w, h = size
    K = np.array([[focal_px, 0.0, (w - 1) / 2], [0.0, focal_px, (h - 1) / 2], [0.0, 0.0, 1.0]])
    return Camera(name, (int(w), int(h)), K, np.asarray(dist, np.float64), rvec, tvec, table)


def side_view(
    size: tuple[int, int] = (640, 480),
    *,
    distance_m: float = 3.6,
    camera_height_m: float = 1.1,
    tilt_deg: float = 5.0,
    person_height_m: float = 1.72,
    person_fraction: float = 0.68,
    center_x: float = 0.0,
    walkway_y: float = 0.0,
    dist: tuple[float, ...] = WEBCAM_DISTORTION,
    name: str = "side",
    table: str = "cam_1",
) -> Camera:
    """A camera `distance_m` to the right of the walkway (at -y), looking across it (+y).

    The focal length makes a person of `person_height_m` on the walkway line
    `person_fraction` of the image height; about 3.8 m of walkway are then in
    view at 640x480, whatever the distance. A walker going +x moves to the
    right in the image and shows the right side of the body (their left is +y).
    """
    c = np.array([center_x, walkway_y - distance_m, camera_height_m])
    target = c + np.array([0.0, 1.0, -np.tan(np.radians(tilt_deg))])
    focal = person_fraction * size[1] * distance_m / person_height_m
    return look_at(c, target, size=size, focal_px=focal, dist=dist, name=name, table=table)


def two_views(
    size: tuple[int, int] = (640, 480),
    *,
    distance_m: float = 3.8,
    separation_deg: float = 90.0,
    camera_height_m: float = 1.2,
    person_height_m: float = 1.72,
    person_fraction: float = 0.62,
    center_x: float = 0.0,
    walkway_y: float = 0.0,
    dist: tuple[float, ...] = WEBCAM_DISTORTION,
) -> list[Camera]:
    """Two cameras `separation_deg` apart, both aimed at the walkway's centre from its -y side.

    They stand `distance_m` from the walkway centre, at azimuths
    +-separation/2 from the side direction: "front" sees the walker coming
    towards it obliquely, "back" sees them walking away.
    """
    cams = []
    centre = np.array([center_x, walkway_y, 0.0])
    focal = person_fraction * size[1] * distance_m / person_height_m
    for i, (label, sign) in enumerate((("front", 1.0), ("back", -1.0)), start=1):
        az = np.radians(sign * separation_deg / 2)
        c = centre + np.array([distance_m * np.sin(az), -distance_m * np.cos(az), camera_height_m])
        target = centre + np.array([0.0, 0.0, 0.85])
        cams.append(
            look_at(c, target, size=size, focal_px=focal, dist=dist, name=label, table=f"cam_{i}")
        )
    return cams


def perturb(
    camera: Camera,
    rng: np.random.Generator,
    deg: float = 0.5,
    mm: float = 10.0,
    focal_pct: float = 0.0,
) -> Camera:
    """The camera as a slightly wrong calibration would describe it.

    Rotates it by exactly `deg` about a random axis, moves its optical centre
    by exactly `mm` millimetres in a random direction and scales the focal
    length by a random factor within +-`focal_pct` percent.
    """
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    dR = cv2.Rodrigues(axis * np.radians(deg))[0]
    R = dR @ camera.R
    shift = rng.normal(size=3)
    shift *= mm / 1000.0 / np.linalg.norm(shift)
    centre = camera.center + shift
    K = camera.K.copy()
    K[0, 0] *= 1 + rng.uniform(-focal_pct, focal_pct) / 100.0
    K[1, 1] = K[0, 0] * camera.K[1, 1] / camera.K[0, 0]
    return Camera(
        camera.name,
        camera.size,
        K,
        camera.dist.copy(),
        cv2.Rodrigues(R)[0].ravel(),
        -R @ centre,
        camera.table,
    )


# ---------------------------------------------------------------- walks put on the walkway


def fill_gaps(p: NDArray[np.floating]) -> Array:
    """A (T, 3) trajectory with NaN rows filled by linear interpolation in time (ends held).

    An all-NaN trajectory stays NaN.
    """
    p = np.asarray(p, np.float64).copy()
    ok = np.all(np.isfinite(p), axis=1)
    if ok.all() or not ok.any():
        return p
    idx = np.arange(p.shape[0])
    for c in range(3):
        p[:, c] = np.interp(idx, idx[ok], p[ok, c])
    return p


def resample_points(
    points: Mapping[str, NDArray[np.floating]], fps_in: float, fps_out: float
) -> dict[str, Array]:
    """Trajectories (T, 3) at fps_in to frames i / fps_out, linear in time, gaps filled first.

    The output covers the input's span: floor((T - 1) fps_out / fps_in) + 1 frames.
    """
    T = next(iter(points.values())).shape[0]
    t_in = np.arange(T) / fps_in
    n = int(np.floor((T - 1) * fps_out / fps_in + 1e-9)) + 1
    t_out = np.arange(n) / fps_out
    out = {}
    for name, p in points.items():
        q = fill_gaps(p)
        out[name] = np.stack([np.interp(t_out, t_in, q[:, c]) for c in range(3)], axis=1)
    return out


def belt_velocity(points: Mapping[str, NDArray[np.floating]], fps: float) -> Array:
    """Horizontal belt velocity (2,) of a treadmill walk: minus the stance feet's velocity.

    A foot is in stance where its ankle is within 2 cm of its lowest height;
    the median velocity of such frames over both feet is the belt moving them.
    """
    vel = []
    for s in ("l", "r"):
        a = fill_gaps(points[f"{s}_ankle"])
        if not np.all(np.isfinite(a)):
            continue
        v = np.gradient(a[:, :2], axis=0) * fps
        low = a[:, 2] < np.min(a[:, 2]) + 0.02
        vel.append(v[low])
    if not vel:
        raise ValueError("belt_velocity needs l_ankle or r_ankle trajectories")
    return -np.median(np.concatenate(vel), axis=0)


#: The points a stoop leans forward with the trunk.
UPPER_BODY = (
    "neck",
    "head",
    "l_shoulder",
    "r_shoulder",
    "l_elbow",
    "r_elbow",
    "l_wrist",
    "r_wrist",
)


def stoop(points: Mapping[str, NDArray[np.floating]], degrees: float) -> dict[str, Array]:
    """The walk with the trunk leant ``degrees`` forward about the hips, as a stooped walker's.

    Each frame's upper-body points turn about the axis through the sacrum
    that is horizontal and across the direction of travel (the sacrum's
    path over the walk), so the head comes forward and down.
    """
    out = {k: np.array(v, np.float64) for k, v in points.items()}
    sacrum = out["sacrum"]
    d = np.nanmedian(np.diff(sacrum[:, :2], axis=0), axis=0)
    if not np.all(np.isfinite(d)) or np.hypot(*d) < 1e-6:
        d = np.array([1.0, 0.0])
    fwd = np.array([d[0], d[1], 0.0]) / np.hypot(*d)
    up = np.array([0.0, 0.0, 1.0])
    a = np.radians(degrees)
    for name in UPPER_BODY:
        rel = out[name] - sacrum
        along, height = rel @ fwd, rel @ up
        rest = rel - along[:, None] * fwd - height[:, None] * up
        new_along = along * np.cos(a) + height * np.sin(a)
        new_height = -along * np.sin(a) + height * np.cos(a)
        out[name] = sacrum + rest + new_along[:, None] * fwd + new_height[:, None] * up
    return out


def estimate_height(points: Mapping[str, NDArray[np.floating]]) -> float:
    """Body height (m) from leg length: thigh + shank = 0.491 H (Winter 2009, fig. 4.1)."""
    legs = []
    for s in ("l", "r"):
        h, k, a = (np.asarray(points[f"{s}_{j}"], np.float64) for j in ("hip", "knee", "ankle"))
        thigh = np.nanmedian(np.linalg.norm(h - k, axis=1))
        shank = np.nanmedian(np.linalg.norm(k - a, axis=1))
        if np.isfinite(thigh + shank):
            legs.append(thigh + shank)
    if not legs:
        raise ValueError("estimate_height needs hip, knee and ankle trajectories of one leg")
    return float(np.clip(np.mean(legs) / 0.491, 1.0, 2.2))


def _known(p: NDArray[np.floating] | None) -> bool:
    return p is not None and bool(np.all(np.isfinite(p)))


def complete_points(
    points: Mapping[str, NDArray[np.floating]], height_m: float | None = None
) -> dict[str, Array]:
    """All 19 points of `JOINTS` from a trial that lacks some (heels, head, arms ...).

    The legs (hips, knees, ankles) and the sacrum must be known. Missing
    points are built from the known ones with Winter's (2009) segment
    fractions of the height: heels behind the ankles along the foot, toes
    ahead of the heels; the neck above the sacrum (or between the
    shoulders); the head above the neck; shoulders beside the neck; arms
    hanging and swinging in antiphase with the opposite leg. Points already
    known are returned unchanged (gaps filled in time).
    """
    from gaitwatch.tracker.joints import JOINTS

    P: dict[str, Array] = {n: fill_gaps(points[n]) for n in points if n in JOINTS}
    for need in ("sacrum", "l_hip", "r_hip", "l_knee", "r_knee", "l_ankle", "r_ankle"):
        if not _known(P.get(need)):
            raise ValueError(f"complete_points: {need!r} is missing; legs and sacrum are needed")
    H = estimate_height(P) if height_m is None else float(height_m)
    up = np.array([0.0, 0.0, 1.0])
    lat = P["l_hip"] - P["r_hip"]
    lat[:, 2] = 0.0
    lat /= np.linalg.norm(lat, axis=1, keepdims=True)
    fwd = np.cross(lat, up)
    for s in ("l", "r"):
        ankle = P[f"{s}_ankle"]
        toe = P.get(f"{s}_toe")
        if toe is not None and _known(toe):
            f = toe - ankle
            f[:, 2] = 0.0
            f /= np.maximum(np.linalg.norm(f, axis=1, keepdims=True), 1e-9)
        else:
            f = fwd
        if not _known(P.get(f"{s}_heel")):
            P[f"{s}_heel"] = ankle - 0.2 * 0.152 * H * f - 0.039 * H * up
        if not _known(toe):
            P[f"{s}_toe"] = P[f"{s}_heel"] + 0.152 * H * f
    if not _known(P.get("neck")):
        if _known(P.get("l_shoulder")) and _known(P.get("r_shoulder")):
            P["neck"] = 0.5 * (P["l_shoulder"] + P["r_shoulder"]) + 0.015 * H * up
        else:
            d = up + 0.07 * fwd
            P["neck"] = P["sacrum"] + 0.30 * H * d / np.linalg.norm(d, axis=1, keepdims=True)
    trunk = P["neck"] - P["sacrum"]
    trunk /= np.linalg.norm(trunk, axis=1, keepdims=True)
    if not _known(P.get("head")):
        d = trunk + 0.14 * fwd
        P["head"] = P["neck"] + 0.10 * H * d / np.linalg.norm(d, axis=1, keepdims=True)
    for s, sign in (("l", 1.0), ("r", -1.0)):
        if not _known(P.get(f"{s}_shoulder")):
            P[f"{s}_shoulder"] = P["neck"] + sign * 0.105 * H * lat - 0.015 * H * up
        other = "r" if s == "l" else "l"
        leg = P[f"{other}_ankle"] - P[f"{other}_hip"]
        swing = np.arctan2(np.sum(leg * fwd, axis=1), -leg[:, 2])  # opposite leg's angle
        flex = 0.6 * swing
        abd = np.radians(6.0)
        if not _known(P.get(f"{s}_elbow")):
            d = (np.sin(flex)[:, None] * fwd - np.cos(flex)[:, None] * up) * np.cos(abd)
            d += sign * np.sin(abd) * lat
            P[f"{s}_elbow"] = P[f"{s}_shoulder"] + 0.186 * H * d
        if not _known(P.get(f"{s}_wrist")):
            upper = P[f"{s}_elbow"] - P[f"{s}_shoulder"]
            upper /= np.linalg.norm(upper, axis=1, keepdims=True)
            d = upper + 0.45 * fwd
            P[f"{s}_wrist"] = P[f"{s}_elbow"] + 0.146 * H * d / np.linalg.norm(
                d, axis=1, keepdims=True
            )
    return {n: P[n] for n in JOINTS}


def walkway_walk(
    points: Mapping[str, NDArray[np.floating]],
    fps: float,
    *,
    treadmill: bool,
    fps_out: float = 20.0,
    seconds: float | None = None,
    center_x: float = 0.0,
    walkway_y: float = 0.0,
    height_m: float | None = None,
) -> dict[str, Array]:
    """A recorded walk put on the walkway of these set-ups, ready for `render_scene`.

    Resamples to `fps_out`, completes the missing points (`complete_points`),
    turns the walk so it goes along +x, adds the belt's displacement to a
    treadmill walk so the person walks across, repeats gait cycles
    (`normative_walk.repeat_cycle`) until it lasts `seconds`, then moves it so
    the sacrum path is centred on (center_x, walkway_y) and the lowest foot
    point touches the floor z = 0.

    Returns
    -------
    dict name -> (T, 3) ndarray, T = round(seconds * fps_out) when seconds is given.
    """
    from gaitwatch.synth.normative_walk import find_cycle, repeat_cycle

    P = complete_points(resample_points(points, fps, fps_out), height_m)
    T = P["sacrum"].shape[0]
    if treadmill:
        v = belt_velocity(P, fps_out)
        d = v
    else:
        d = P["sacrum"][-1, :2] - P["sacrum"][0, :2]
    if np.linalg.norm(d) < 1e-6:
        d = np.array([1.0, 0.0])
    ang = -np.arctan2(d[1], d[0])
    c, s = np.cos(ang), np.sin(ang)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    P = {n: p @ rz.T for n, p in P.items()}
    if treadmill:
        shift = np.linalg.norm(v) * np.arange(T) / fps_out
        for p in P.values():
            p[:, 0] += shift
    if seconds is not None:
        want = max(1, round(seconds * fps_out))
        if want > T:
            i, j = find_cycle(P, fps_out)
            n = int(np.ceil((want - T) / (j - i))) + 1
            P = repeat_cycle(P, fps_out, n, cycle=(i, j))
        P = {k: p[:want] for k, p in P.items()}
    sx = P["sacrum"][:, 0]
    off = np.array(
        [
            center_x - 0.5 * (sx.min() + sx.max()),
            walkway_y - float(np.mean(P["sacrum"][:, 1])),
            -float(np.percentile(np.minimum(P["l_heel"][:, 2], P["r_heel"][:, 2]), 1)),
        ]
    )
    low = min(float(np.min(p[:, 2])) for p in P.values()) + off[2]
    off[2] -= min(low, 0.0)  # nothing below the floor
    return {n: p + off for n, p in P.items()}
