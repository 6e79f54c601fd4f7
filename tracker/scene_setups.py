"""Standard camera set-ups for test scenes: a side view of a walkway and two views 90 degrees apart.

The walkway runs along world +x through ``(center_x, walkway_y)`` on the floor
(z = 0, z up, metres), which is where `gaitwatch.tracker.normative_walk`
walks by default. Cameras are `gaitwatch.tracker.camera.Camera` objects with
OpenCV conventions and a little lens distortion, as a cheap webcam has.

Recommended use::

    from gaitwatch.tracker.scene_setups import side_view, two_views, perturb
    cams = two_views()                          # the truth the scene is rendered with
    calib = [perturb(c, rng) for c in cams]     # what the tracker is told
"""

from __future__ import annotations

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
    right in the image and shows the left side of the body.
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
