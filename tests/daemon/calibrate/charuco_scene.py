"""Synthetic camera images of a ChArUco board at known poses (test helper).

The board plane is rendered exactly through a pinhole camera with OpenCV
distortion: every output pixel is undistorted (`cv2.undistortPoints`) to a
ray, the ray is intersected with the board plane by the inverse plane
homography, and the board image is sampled there (`cv2.remap`). Rendering at
twice the resolution and averaging down (`INTER_AREA`) antialiases edges;
then blur and noise. Frames exist only in memory (and in tmp_path videos).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np
from numpy.typing import NDArray

from gaitwatch.daemon.calibrate.board import BoardSpec, render_board

SUPERSAMPLE = 2
TILT = (15.0, 40.0)
DEPTH = (0.28, 0.42)  # metres: the A4 board held close, filling much of the image

# The camera every synthetic test looks through: 960x720, small barrel distortion.
K_TRUE = np.array([[800.0, 0.0, 478.3], [0.0, 800.0, 362.7], [0.0, 0.0, 1.0]])
DIST_TRUE = np.array([-0.12, 0.05, 0.001, -0.0005])
SIZE = (960, 720)
WAVE_BOARD = BoardSpec((9, 6), 0.030, 0.022)  # A4, held in the hand
FLOOR_BOARD = BoardSpec((7, 5), 0.100, 0.075)  # 70 x 50 cm poster on the floor


@dataclass
class SceneCamera:
    """A known camera and its cached undistorted pixel grid (hi-res)."""

    K: NDArray[np.float64]
    dist: NDArray[np.float64]
    size: tuple[int, int]

    def __post_init__(self) -> None:
        s = SUPERSAMPLE
        w, h = self.size[0] * s, self.size[1] * s
        K_hi = self.K.copy()
        K_hi[:2, :2] *= s
        K_hi[0, 2] = (self.K[0, 2] + 0.5) * s - 0.5
        K_hi[1, 2] = (self.K[1, 2] + 0.5) * s - 0.5
        u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        pts = np.stack([u.ravel(), v.ravel()], axis=1).reshape(-1, 1, 2)
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-12)
        norm = cv2.undistortPoints(pts, K_hi, self.dist, criteria=crit).reshape(h, w, 2)
        self.rays = np.concatenate([norm, np.ones((h, w, 1))], axis=2)  # (h, w, 3)


def textured_background(size: tuple[int, int], rng: np.random.Generator) -> NDArray[np.float32]:
    """A smooth grey clutter so the board is not on a flat field (hi-res)."""
    w, h = size[0] * SUPERSAMPLE, size[1] * SUPERSAMPLE
    coarse = rng.uniform(60, 160, size=(h // 40 + 2, w // 40 + 2)).astype(np.float32)
    return cv2.resize(coarse, (w, h), interpolation=cv2.INTER_CUBIC)


def board_image(spec: BoardSpec, px_per_square: int = 80) -> tuple[NDArray[np.uint8], float, int]:
    """The board on white paper: image, pixels per metre, margin in pixels."""
    img = render_board(spec, px_per_square)
    margin = px_per_square // 2
    img = cv2.copyMakeBorder(img, margin, margin, margin, margin, cv2.BORDER_CONSTANT, value=255)
    return img, px_per_square / spec.square_m, margin


def render(
    cam: SceneCamera,
    board: tuple[NDArray[np.uint8], float, int],
    rvec: NDArray[np.float64],
    tvec: NDArray[np.float64],
    rng: np.random.Generator,
    *,
    background: NDArray[np.float32] | None = None,
    noise: float = 2.0,
    blur: float = 0.6,
    paper: float = 235.0,
) -> NDArray[np.uint8]:
    """Grey image of the board at pose (rvec, tvec) = board -> camera."""
    img, ppm, margin = board
    R = cv2.Rodrigues(np.asarray(rvec, np.float64))[0]
    H = np.column_stack([R[:, 0], R[:, 1], np.asarray(tvec, np.float64)])  # board (X,Y,1) -> ray
    b = cam.rays @ np.linalg.inv(H).T  # (h, w, 3) board homogeneous
    with np.errstate(divide="ignore", invalid="ignore"):
        X = b[..., 0] / b[..., 2]
        Y = b[..., 1] / b[..., 2]
    behind = ~(b[..., 2] > 0)
    mapx = (X * ppm - 0.5 + margin).astype(np.float32)
    mapy = (Y * ppm - 0.5 + margin).astype(np.float32)
    mapx[behind] = -1e6
    mapy[behind] = -1e6
    src = img.astype(np.float32) * (paper / 255.0)
    ones = np.ones_like(src)
    tex = cv2.remap(
        src, mapx, mapy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0
    )
    cover = cv2.remap(
        ones, mapx, mapy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0
    )
    if background is None:
        background = np.full(tex.shape, 110.0, np.float32)
    hi = tex + (1.0 - cover) * background
    out = cv2.resize(hi, cam.size, interpolation=cv2.INTER_AREA)
    if blur > 0:
        out = cv2.GaussianBlur(out, (0, 0), blur)
    out = out + rng.normal(0.0, noise, out.shape).astype(np.float32)
    return np.clip(np.round(out), 0, 255).astype(np.uint8)


def rot(ax: float, ay: float, az: float) -> NDArray[np.float64]:
    """Rotation Rz(az) Ry(ay) Rx(ax), degrees."""
    a, b, c = np.radians([ax, ay, az])
    Rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    Ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    Rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def waving_poses(
    spec: BoardSpec, cam: SceneCamera, n: int, rng: np.random.Generator
) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """Board poses a person waving it would give: spread over the image, tilted, near and far."""
    w, h = cam.size
    centre_b = np.array([spec.size_m[0] / 2, spec.size_m[1] / 2, 0.0])
    grid = [(x, y) for y in (0.3, 0.5, 0.7) for x in (0.3, 0.5, 0.7)]
    poses = []
    for i in range(n):
        gx, gy = grid[i % len(grid)] if i < len(grid) else rng.uniform(0.3, 0.7, 2)
        gx, gy = gx + rng.uniform(-0.05, 0.05), gy + rng.uniform(-0.05, 0.05)
        z = rng.uniform(*DEPTH)
        sx, sy = rng.choice([-1, 1], 2)
        R = rot(
            sx * rng.uniform(TILT[0], TILT[1]),
            sy * rng.uniform(TILT[0], TILT[1]),
            rng.uniform(-25, 25),
        )
        ray = np.linalg.solve(cam.K, np.array([gx * w, gy * h, 1.0]))
        t = z * ray - R @ centre_b
        poses.append((cv2.Rodrigues(R)[0].ravel(), t))
    return poses


def look_at(
    centre: NDArray[np.float64], target: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """World -> camera (R, t) of a level camera (no roll) at ``centre`` looking at ``target``."""
    z = np.asarray(target, np.float64) - centre
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ centre


def floor_board_pose(
    spec: BoardSpec, R_w: NDArray[np.float64], t_w: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Board -> camera pose of a board lying at the world origin (floor module's convention).

    ``X_world = A (X_board - b)`` with ``A = diag(1, -1, -1)``, ``b = (0, height, 0)``,
    written out here independently of the code under test.
    """
    A = np.diag([1.0, -1.0, -1.0])
    b = np.array([0.0, spec.size_m[1], 0.0])
    R_b = R_w @ A
    t_b = t_w - R_b @ b
    return cv2.Rodrigues(R_b)[0].ravel(), t_b


def person_points(x: float, y: float, height: float) -> tuple[NDArray[np.float64], ...]:
    """Surface samples of a standing person: a body cylinder and a head sphere."""
    head_r = 0.11
    body_r = 0.15
    a = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    ring = np.stack([x + body_r * np.cos(a), y + body_r * np.sin(a)], axis=1)
    top = height - 2 * head_r + 0.02
    body = np.concatenate(
        [np.column_stack([ring, np.zeros(48)]), np.column_stack([ring, np.full(48, top)])]
    )
    u, v = np.meshgrid(np.linspace(0, np.pi, 16), a)
    head = np.stack(
        [
            x + head_r * np.sin(u) * np.cos(v),
            y + head_r * np.sin(u) * np.sin(v),
            height - head_r + head_r * np.cos(u),
        ],
        axis=-1,
    ).reshape(-1, 3)
    return body, head


def person_mask(
    K: NDArray[np.float64],
    dist: NDArray[np.float64],
    rvec: NDArray[np.float64],
    tvec: NDArray[np.float64],
    size: tuple[int, int],
    x: float,
    y: float,
    height: float,
) -> NDArray[np.uint8]:
    """Silhouette (0/255) of `person_points` seen by a camera: union of two convex hulls."""
    mask = np.zeros((size[1], size[0]), np.uint8)
    for pts in person_points(x, y, height):
        uv, _ = cv2.projectPoints(pts, rvec, tvec, K, dist)
        hull = cv2.convexHull(np.round(uv.reshape(-1, 2) * 16).astype(np.int32))
        cv2.fillConvexPoly(mask, hull, 255, lineType=cv2.LINE_8, shift=4)
    return mask


@lru_cache(maxsize=1)
def scene_camera() -> SceneCamera:
    """The shared test camera (its pixel grid takes a second or two to build)."""
    return SceneCamera(K_TRUE, DIST_TRUE, SIZE)


@lru_cache(maxsize=2)
def waving_frames(n: int = 15, seed: int = 11) -> tuple[NDArray[np.uint8], ...]:
    """``n`` views of `WAVE_BOARD` waved in front of `scene_camera` (noise, blur)."""
    rng = np.random.default_rng(seed)
    cam = scene_camera()
    board = board_image(WAVE_BOARD)
    bg = textured_background(cam.size, rng)
    return tuple(
        render(cam, board, r, t, rng, background=bg)
        for r, t in waving_poses(WAVE_BOARD, cam, n, rng)
    )


# Two cameras watching the floor board; the first also watches the walkway (y ~ 1.2 m).
FLOOR_CAMERAS = (
    (np.array([0.35, -2.0, 1.9]), np.array([0.35, 0.8, 0.6])),
    (np.array([2.2, -1.0, 2.1]), np.array([0.35, 0.25, 0.0])),
)


@lru_cache(maxsize=2)
def floor_frames(which: int, n: int = 6, seed: int = 5) -> tuple[NDArray[np.uint8], ...]:
    """``n`` noisy frames of `FLOOR_BOARD` on the floor seen by ``FLOOR_CAMERAS[which]``."""
    rng = np.random.default_rng(seed + which)
    cam = scene_camera()
    R_w, t_w = look_at(*FLOOR_CAMERAS[which])
    rvec, tvec = floor_board_pose(FLOOR_BOARD, R_w, t_w)
    board = board_image(FLOOR_BOARD)
    bg = textured_background(cam.size, rng)
    return tuple(render(cam, board, rvec, tvec, rng, background=bg) for _ in range(n))


PERSON_HEIGHT = 1.70


@lru_cache(maxsize=1)
def walking_frames(
    which: int = 0, empty: int = 12, walking: int = 30, seed: int = 9
) -> tuple[NDArray[np.uint8], ...]:
    """A person of `PERSON_HEIGHT` walking across the view of ``FLOOR_CAMERAS[which]``.

    The room is empty for the first ``empty`` frames (the background model
    learns it), then the person crosses along y = 1.2 m. The person's pixels
    differ from the background by a fixed amount, so any background
    subtractor finds them.
    """
    rng = np.random.default_rng(seed)
    R_w, t_w = look_at(*FLOOR_CAMERAS[which])
    rvec = cv2.Rodrigues(R_w)[0].ravel()
    hi = textured_background(SIZE, rng)
    bg = cv2.resize(hi, SIZE, interpolation=cv2.INTER_AREA)
    frames = []
    xs = np.concatenate([np.full(empty, np.nan), np.linspace(-0.8, 1.4, walking)])
    for x in xs:
        img = bg.copy()
        if np.isfinite(x):
            m = person_mask(K_TRUE, DIST_TRUE, rvec, t_w, SIZE, float(x), 1.2, PERSON_HEIGHT)
            img = np.where(m > 0, np.mod(bg + 100.0, 256.0), bg)
        img = img + rng.normal(0, 2.0, img.shape)
        frames.append(np.clip(np.round(img), 0, 255).astype(np.uint8))
    return tuple(frames)


def write_video(
    path: str, frames: list[NDArray[np.uint8]] | tuple[NDArray[np.uint8], ...], fps: float = 5.0
) -> None:
    """Lossless (FFV1) grey video, so the test measures calibration, not compression."""
    h, w = frames[0].shape[:2]
    out = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"FFV1"), fps, (w, h), False)
    assert out.isOpened(), "OpenCV cannot write FFV1 videos here"
    for f in frames:
        out.write(f)
    out.release()
