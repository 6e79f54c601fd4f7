"""Test-scene tooling for the daemon tests: a walker rendered into a real video file.

The walker is `normative_walk`, drawn as shaded limbs (OpenCV lines and
discs) over a textured, static room seen by `side_view`; frames are written
with ``cv2.VideoWriter`` and the camera as a calibration TOML. Only test
tooling writes images; the daemon never does.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np

from gaitwatch.synth.normative_walk import normative_walk
from gaitwatch.synth.scene_setups import side_view
from gaitwatch.tracker.camera import Camera, format_calibration
from gaitwatch.tracker.joints import JOINT_INDEX, JOINTS, PARENT

# radius (m) of the limb ending at each point
_RADIUS = {
    "neck": 0.13,
    "head": 0.05,
    "l_shoulder": 0.06,
    "r_shoulder": 0.06,
    "l_elbow": 0.045,
    "r_elbow": 0.045,
    "l_wrist": 0.04,
    "r_wrist": 0.04,
    "l_hip": 0.12,
    "r_hip": 0.12,
    "l_knee": 0.07,
    "r_knee": 0.07,
    "l_ankle": 0.05,
    "r_ankle": 0.05,
    "l_heel": 0.04,
    "r_heel": 0.04,
    "l_toe": 0.035,
    "r_toe": 0.035,
}


def room(size: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    w, h = size
    y, x = np.mgrid[0:h, 0:w]
    img = np.stack([90 + 0.1 * x, 110 + 0.12 * y, 120 + 0.05 * (x - y)], axis=2)
    img[int(0.7 * h) :] -= 30  # the floor is darker than the wall
    img += rng.normal(0, 5, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


def draw_person(img: np.ndarray, cam: Camera, pts: dict[str, np.ndarray]) -> None:
    P = np.array([pts[n] for n in JOINTS])
    uv = cam.project(P)
    depth = cam.depth(P)
    f = cam.K[0, 0]
    for i, name in enumerate(JOINTS):
        par = PARENT[i]
        if par < 0 or not np.all(np.isfinite(uv[[i, par]])):
            continue
        r = max(1, int(round(f * _RADIUS[name] / depth[i])))
        a = tuple(int(v) for v in uv[par])
        b = tuple(int(v) for v in uv[i])
        colour = (40, 50, 190) if name.startswith(("l_hip", "r_hip", "neck")) else (60, 40, 150)
        cv2.line(img, a, b, colour, thickness=2 * r, lineType=cv2.LINE_AA)
    h = JOINT_INDEX["head"]
    if np.all(np.isfinite(uv[h])):
        r = int(round(f * 0.11 / depth[h]))
        cv2.circle(img, tuple(int(v) for v in uv[h]), r, (70, 80, 200), -1, cv2.LINE_AA)


def write_walk_videos(
    out_dir: Path,
    cameras: list[Camera],
    *,
    seconds: float = 5.0,
    fps: float = 20.0,
    start_x: float = -3.3,
    speed_mps: float = 1.2,
    walker: bool = True,
    seed: int = 0,
    name: str = "walk",
) -> tuple[list[Path], Path]:
    """One synchronised ``NAME-<camera>.avi`` per camera and ``NAME-calib.toml`` for all."""
    rng = np.random.default_rng(seed)
    n = int(round(seconds * fps))
    pts = normative_walk(seconds, fps, speed_mps=speed_mps, start_xy=(start_x, 0.0), rng=rng)
    videos = []
    for cam in cameras:
        bg = room(cam.size, rng)
        noise = [rng.normal(0, 2.0, bg.shape) for _ in range(4)]
        video = out_dir / f"{name}-{cam.name}.avi"
        writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), fps, cam.size)
        assert writer.isOpened(), "OpenCV cannot write MJPG video here"
        for i in range(n):
            img = bg.copy()
            if walker:
                draw_person(img, cam, {k: v[i] for k, v in pts.items()})
            writer.write(np.clip(img + noise[i % 4], 0, 255).astype(np.uint8))
        writer.release()
        videos.append(video)
    calib = out_dir / f"{name}-calib.toml"
    calib.write_text(format_calibration(cameras))
    return videos, calib


def write_walk_video(
    out_dir: Path,
    *,
    size: tuple[int, int] = (320, 240),
    name: str = "walk",
    **kw: Any,
) -> tuple[Path, Path, Camera]:
    """One side-view camera: ``NAME.avi`` and ``NAME-calib.toml``, and the camera."""
    cam = side_view(size, name="hallway")
    (video,), calib = write_walk_videos(out_dir, [cam], name=name, **kw)
    return video.rename(out_dir / f"{name}.avi"), calib, cam


def sleepy_episode(episode: object, ctx: object) -> dict:
    """A worker episode function for pool tests: sleeps ``ctx.tracker['sleep_s']`` seconds."""
    import time

    time.sleep(float(ctx.tracker.get("sleep_s", 0.0)))  # type: ignore[attr-defined]
    return {"gait": {"duration_s": 1.0, "speed_mps": 1.1}, "steps": [], "strides": []}
