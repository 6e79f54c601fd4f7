"""Write rendered test scenes to disk: one mp4 per camera, the calibration TOML and the truth JSON.

Test-scene tooling only, and the one place in the project that writes pixels:
those of synthetic scenes from `gaitwatch.synth.scene`, never of a camera.
The demo and the tests feed these files to `gaitwatch analyze` and to the
daemon exactly as they would real videos.

Ground-truth JSON (version 1)::

    {"version": 1, "fps": 20.0, "lead_in_frames": 20, "cameras": ["side"],
     "videos": ["side.mp4"], "calibration": "calib.toml", "joints": [...19 names],
     "frames": [{"index": 20, "t": 1.0, "points": {"sacrum": [x, y, z], ...}}, ...],
     "events": {"l_heel_strike": [1.57, ...], ...},   # seconds from the video's first frame
     "params": {"speed_mps": 1.2, ...}}               # the true gait parameters, when known

Frames with nobody in view are omitted, as in the `analyze` output.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from gaitwatch.synth.scene import Scene
from gaitwatch.tracker.camera import Camera, format_calibration
from gaitwatch.tracker.joints import JOINTS

logger = logging.getLogger(__name__)


class SceneWriteError(RuntimeError):
    """OpenCV could not write or read back a scene video."""


@dataclass(frozen=True)
class ScenePaths:
    """Where a written scene lies: videos in calibration order, calibration, ground truth."""

    directory: Path
    videos: list[Path]
    calibration: Path
    ground_truth: Path


def _safe_name(name: str, used: set[str]) -> str:
    stem = "".join(c if c.isalnum() or c in "-_" else "_" for c in name) or "cam"
    out, k = stem, 2
    while out in used:
        out, k = f"{stem}_{k}", k + 1
    used.add(out)
    return out


def write_video(path: Path, frames: np.ndarray, fps: float) -> None:
    """Write (T, H, W, 3) uint8 BGR frames as an mp4 (mp4v) and check OpenCV reads it back.

    Raises
    ------
    SceneWriteError
        When the writer does not open or the file does not decode with the
        same frame count and size.
    """
    T, h, w = frames.shape[:3]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"mp4v"), float(fps), (w, h))
    if not writer.isOpened():
        raise SceneWriteError(
            f"cv2.VideoWriter could not open {path} for mp4v; is the folder writable and"
            " does this OpenCV build have an mp4 encoder?"
        )
    try:
        for f in frames:
            writer.write(np.ascontiguousarray(f))
    finally:
        writer.release()
    cap = cv2.VideoCapture(str(path))
    try:
        count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        ok, first = cap.read()
    finally:
        cap.release()
    if not ok or first.shape != (h, w, 3) or count != T:
        raise SceneWriteError(
            f"{path} does not read back: {count} frames of "
            f"{None if first is None else first.shape} for {T} of {(h, w, 3)} written"
        )


def write_scene(
    scene: Scene,
    out_dir: str | Path,
    *,
    fps: float,
    events: Mapping[str, Any] | None = None,
    params: Mapping[str, float] | None = None,
    calibration: list[Camera] | None = None,
    extra: Mapping[str, Any] | None = None,
) -> ScenePaths:
    """Write a scene's videos, calibration and ground truth under `out_dir`.

    Parameters
    ----------
    scene : Scene
    out_dir : path
        Created if missing; files of the same names are replaced.
    fps : float
        Frame rate of the videos.
    events : mapping name -> seconds, optional
        Gait events in seconds from the first frame of the walk (as
        `simulate_walk` gives them); written shifted by the lead-in.
    params : mapping, optional
        The true gait parameters.
    calibration : list of Camera, optional
        The cameras to write to the TOML (a perturbed calibration, say);
        default the true ones of the scene.
    extra : mapping, optional
        More JSON-able keys for the ground truth (the trial's name, a seed).

    Returns
    -------
    ScenePaths
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cams = scene.cameras if calibration is None else calibration
    if len(cams) != len(scene.frames):
        raise ValueError(f"{len(cams)} calibration cameras for {len(scene.frames)} videos")
    used: set[str] = set()
    videos = []
    for cam, frames in zip(scene.cameras, scene.frames, strict=True):
        path = out / f"{_safe_name(cam.name, used)}.mp4"
        write_video(path, frames, fps)
        videos.append(path)
    calib = out / "calib.toml"
    calib.write_text(format_calibration(list(cams)), encoding="utf-8")

    shift = scene.lead_in_frames / fps
    frames_json = []
    for i in range(scene.n_frames):
        pts = {n: scene.points[n][i] for n in JOINTS}
        if not all(np.all(np.isfinite(p)) for p in pts.values()):
            continue
        frames_json.append(
            {
                "index": i,
                "t": i / fps,
                "points": {n: [round(float(v), 6) for v in p] for n, p in pts.items()},
            }
        )
    truth: dict[str, Any] = {
        "version": 1,
        "fps": float(fps),
        "lead_in_frames": scene.lead_in_frames,
        "cameras": [c.name for c in scene.cameras],
        "videos": [v.name for v in videos],
        "calibration": calib.name,
        "joints": list(JOINTS),
        "frames": frames_json,
        "events": {k: [float(t) + shift for t in v] for k, v in (events or {}).items()},
        "params": {k: float(v) for k, v in (params or {}).items()},
    }
    truth.update(extra or {})
    gt = out / "ground_truth.json"
    gt.write_text(json.dumps(truth), encoding="utf-8")
    logger.info("wrote scene of %d frames, %d camera(s) to %s", scene.n_frames, len(videos), out)
    return ScenePaths(directory=out, videos=videos, calibration=calib, ground_truth=gt)


def read_ground_truth(path: str | Path) -> dict[str, Any]:
    """A ground-truth JSON with its points as arrays: ``points[name]`` (n_frames, 3), NaN gaps.

    n_frames is one past the last frame index in the file; the other keys are
    as written (events in seconds from the video's first frame).
    """
    doc = json.loads(Path(path).read_text(encoding="utf-8"))
    n = 1 + max((f["index"] for f in doc["frames"]), default=-1)
    pts = {name: np.full((n, 3), np.nan) for name in doc["joints"]}
    for f in doc["frames"]:
        for name, p in f["points"].items():
            pts[name][f["index"]] = p
    doc["points"] = pts
    doc["events"] = {k: np.asarray(v, np.float64) for k, v in doc["events"].items()}
    return doc


def demo_scene(
    out_dir: str | Path, *, seconds: float = 7.0, fps: float = 20.0, seed: int = 0
) -> ScenePaths:
    """The built-in demo scene: a person walks into an empty room, across a side view, and out.

    A normative walk of 1.72 m at 1.1 m/s from outside the view on the left to
    outside on the right, after 1.5 s of empty room, about four strides in
    view, rendered 640x480 at `fps` with noise and a shadow.
    """
    from gaitwatch.synth.normative_walk import simulate_walk
    from gaitwatch.synth.scene import render_scene
    from gaitwatch.synth.scene_setups import side_view

    rng = np.random.default_rng(seed)
    walk = simulate_walk(seconds, fps, height_m=1.72, speed_mps=1.1, start_xy=(-3.6, 0.0), rng=rng)
    cam = side_view(distance_m=4.0, person_fraction=0.6)
    lead = round(1.5 * fps)
    scene = render_scene(walk.points, [cam], rng=rng, lead_in_frames=lead)
    return write_scene(
        scene,
        out_dir,
        fps=fps,
        events=walk.events,
        params=walk.params,
        extra={"height_m": 1.72, "source": "normative_walk", "seed": seed},
    )


SETUPS = ("side", "two")
#: A trial's standing height is its walking head top's this percentile (`mocap_scene_files`).
STANDING_PERCENTILE = 98.0


def figure_tops(points: Mapping[str, NDArray[np.floating]], shape: Any) -> NDArray[np.float64]:
    """The drawn figure's top per frame: the head point plus the hair the renderer draws (1.1
    of ``shape``'s head radii above it) over the lowest foot point, where the shoe's sole is
    drawn (heel or toe marker, whichever is lower: a heel marker sits centimetres up the
    shoe)."""
    feet = np.fmin.reduce([points[f"{s}_{p}"][:, 2] for s in "lr" for p in ("heel", "toe")])
    return np.asarray(points["head"][:, 2] - feet + 1.1 * shape.head[2], np.float64)


def mocap_scene_files(
    trial_path: str | Path,
    out_dir: str | Path,
    *,
    setup: str = "side",
    fps: float = 20.0,
    seconds: float | None = None,
    seed: int = 0,
    body: str = "default",
    calibration_error: bool = False,
    lead_in_s: float = 1.0,
    size: tuple[int, int] = (640, 480),
    force_plates: str | Path | None = None,
    stoop_deg: float = 0.0,
    distance_m: float | None = None,
    feet_cut: float = 0.0,
) -> ScenePaths:
    """Render a motion-capture trial as a test scene and write it under `out_dir`.

    The trial (`gaitwatch.synth.mocap.load_trial`) is resampled to `fps`,
    put on the walkway (`scene_setups.walkway_walk`: a treadmill walk gets its
    belt displacement, `seconds` lengthens it by repeating gait cycles),
    rendered 640x480 through the 'side' (`side_view`) or 'two' (`two_views`)
    set-up after `lead_in_s` of empty room, and written by `write_scene`.

    Parameters
    ----------
    body : {'default', 'heavy', 'thin'}
        The rendered body shape (`BodyShape`, `BodyShape.heavy`, `BodyShape.thin`),
        scaled to the trial's height.
    stoop_deg : float
        The trunk, arms and head leant forward by this many degrees about the
        hips (`scene_setups.stoop`): a stooped walker, unlike the model's upright trunk.
    distance_m : float, optional
        The side view's distance from the walkway (default `side_view`'s 3.6 m);
        its focal length is kept, so a farther walker is smaller in the image.
    feet_cut : float
        With the side view: a level camera 1.1 m up (a phone on a shelf) whose image
        leaves this share of the walker's height below its bottom edge on the walkway, the
        head in view (0: the default camera, the whole walker in view).
    calibration_error : bool
        Write a calibration off by 0.5 deg and 10 mm per camera
        (`scene_setups.perturb`) instead of the true one.
    force_plates : path, optional
        The trial's ground-reaction-force ``.mot``: its heel strikes and toe
        offs (`mocap.read_force_plate_events`) go into the ground truth, when
        the walk was not lengthened (repeated cycles have no plate).
    """
    from gaitwatch.synth.mocap import load_trial, read_force_plate_events
    from gaitwatch.synth.scene import BodyShape, Room, render_scene
    from gaitwatch.synth.scene_setups import (
        estimate_height,
        perturb,
        side_view,
        stoop,
        two_views,
        walkway_walk,
    )

    if setup not in SETUPS:
        raise ValueError(f"setup must be one of {SETUPS}, got {setup!r}")
    if body not in ("default", "heavy", "thin"):
        raise ValueError(f"body must be 'default', 'heavy' or 'thin', got {body!r}")
    trial = load_trial(trial_path)
    height = estimate_height(trial.points)
    points = walkway_walk(
        trial.points,
        trial.fps,
        treadmill=trial.treadmill,
        fps_out=fps,
        seconds=seconds,
        height_m=height,
    )
    upright = points  # a stooped person states their standing height
    if stoop_deg:
        points = stoop(points, stoop_deg)
    rng = np.random.default_rng(seed)
    if not 0.0 <= feet_cut < 0.5:
        raise ValueError(f"feet_cut must be a share of the walker in [0, 0.5), got {feet_cut}")
    if feet_cut and setup != "side":
        raise ValueError("feet_cut is a side view's")
    if feet_cut:
        # level: the feet's row is cy + f h_c / D, and a share c of the walker's f H / D rows
        # below the bottom edge (cy = H_img / 2) sets f / D = (H_img / 2) / (h_c - c H)
        cam_h = 1.1
        fraction = 0.5 / (cam_h - feet_cut * height) * height
        cams = [side_view(size, person_height_m=height, camera_height_m=cam_h, tilt_deg=0.0,
                          person_fraction=fraction)]  # fmt: skip
    elif setup == "side" and distance_m is not None:
        # the default camera's focal length, moved back: the walker is smaller in the image
        fraction = 0.68 * 3.6 / distance_m
        cams = [side_view(size, person_height_m=height, distance_m=distance_m,
                          person_fraction=fraction)]  # fmt: skip
    elif setup == "side":
        cams = [side_view(size, person_height_m=height)]
    else:
        cams = two_views(size, person_height_m=height)
    shapes = {"heavy": BodyShape.heavy, "thin": BodyShape.thin}
    shape = shapes[body](height) if body in shapes else BodyShape().scaled(height)
    # The height a person would state is their standing height: the drawn
    # figure's top (`figure_tops`) where the walk stands tallest, at
    # mid-stance with the legs nearly straight: its 98th percentile over the
    # walk. The walk's median sits 1-2.5 % lower (the head dips in double
    # support), a person shorter than they say; subject01's walk reads 1.782 m
    # this way against 1.790 m standing in its static trial, its median 1.746
    # (`scripts/standing_height.py`). Trials without head markers get a head
    # built above their shoulder markers, which can stand well above the
    # leg-length estimate; telling the tracker that estimate would be telling
    # it a wrong height.
    stated = float(np.nanpercentile(figure_tops(upright, shape), STANDING_PERCENTILE))
    # a far camera needs a room that reaches back to it
    room = Room(y=(min(-5.0, -(distance_m or 0.0) - 0.5), 2.4))
    scene = render_scene(
        points, cams, rng=rng, body=shape, background=room, lead_in_frames=round(lead_in_s * fps)
    )
    told = [perturb(c, rng) for c in cams] if calibration_error else None
    events: dict[str, list[float]] = {}
    duration = points["sacrum"].shape[0] / fps
    lengthened = duration > (trial.n_frames - 1) / trial.fps + 1.0 / fps
    if force_plates is not None and not lengthened:
        # resampling keeps the trial's clock: frame i of the walk is at i / fps
        for side, ev in read_force_plate_events(force_plates).items():
            for kind, times in ev.items():
                events[f"{side[0]}_{kind}"] = [t for t in times if 0.0 <= t < duration]
    return write_scene(
        scene,
        out_dir,
        fps=fps,
        events=events,
        calibration=told,
        extra={
            "source": Path(trial_path).name,
            "treadmill": bool(trial.treadmill),
            "height_m": round(stated, 4),
            "leg_length_height_m": round(height, 4),
            "setup": setup,
            "seed": seed,
            "body": body,
            "calibration_error": calibration_error,
            "stoop_deg": stoop_deg,
            "distance_m": distance_m,
            "feet_cut": feet_cut,
        },
    )
