"""Cached test scenes: motion-capture trials rendered to video files with their ground truth.

Rendering a scene takes seconds, so each one is rendered once and kept under
the repository's ignored ``.cache/scenes/`` folder, keyed by every argument
and `RENDER_VERSION` (bump it when the renderer or the walk placement
changes). The folder is written to a temporary name and renamed at the end,
so concurrent test processes never see half a scene.

Usage in a test::

    from tests.utils.scenes import mocap_scene, normative_scene
    paths, truth = mocap_scene("motion_capture_walk", setup="side", seconds=6)
    paths.videos, paths.calibration       # mp4 files and the TOML
    truth["points"]["l_knee"]             # (n_frames, 3), NaN where nobody is in view

`mocap_scene` skips the test (pytest.skip) when ``../shared/data`` is absent;
`normative_scene` needs no data.
"""

from __future__ import annotations

import os
import shutil
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from gaitwatch.daemon.scene_files import (
    ScenePaths,
    mocap_scene_files,
    read_ground_truth,
    write_scene,
)

REPO_ROOT = Path(__file__).resolve().parents[2]
SHARED_DATA = REPO_ROOT.parent / "shared" / "data"
MOCAP_DIR = SHARED_DATA / "mocap"
CACHE_DIR = REPO_ROOT / ".cache" / "scenes"
RENDER_VERSION = 7  # 7: a trial's stated height is its standing height

#: Trials of straight walking that suit accuracy tests (the BVH ones are
#: stylised or curved walks; they load, but a side view sees little gait).
WALKING_TRIALS = (
    "motion_capture_walk.trc",
    "subject01_walk1.trc",
    "gaitkit_example_healthy.json",
    "gaitkit_example_parkinson.json",
    "gaitkit_example_stroke.json",
)


#: Force-plate files of the trials that have them (heel strikes / toe offs for the truth).
FORCE_PLATES = {
    "subject01_walk1": "subject01_walk1_grf.mot",
    "motion_capture_walk": "grf_walk.mot",
}


def trial_path(trial_name: str) -> Path:
    """The mocap file of a trial name (with or without its suffix); skips when data is absent."""
    if not MOCAP_DIR.is_dir():
        pytest.skip(
            f"needs the motion-capture data in {MOCAP_DIR} (../shared/data beside the repo)"
        )
    direct = MOCAP_DIR / trial_name
    if direct.is_file():
        return direct
    hits = sorted(p for p in MOCAP_DIR.glob(f"{trial_name}.*") if p.suffix != ".md")
    hits = [p for p in hits if p.suffix in (".trc", ".bvh", ".json")]
    if not hits:
        names = sorted(p.name for p in MOCAP_DIR.iterdir() if p.suffix in (".trc", ".bvh", ".json"))
        raise FileNotFoundError(f"no mocap trial {trial_name!r} in {MOCAP_DIR}; have {names}")
    return hits[0]


def _cached(key: str, build: Callable[[Path], object]) -> tuple[ScenePaths, dict[str, Any]]:
    final = CACHE_DIR / key
    gt = final / "ground_truth.json"
    if not gt.is_file():
        CACHE_DIR.mkdir(parents=True, exist_ok=True)
        tmp = CACHE_DIR / f".{key}.{os.getpid()}.{uuid.uuid4().hex[:8]}"
        try:
            build(tmp)
            try:
                tmp.rename(final)
            except OSError:  # another process finished first: keep theirs
                if not gt.is_file():
                    raise
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    truth = read_ground_truth(gt)
    videos = [final / name for name in truth["videos"]]
    paths = ScenePaths(
        directory=final,
        videos=videos,
        calibration=final / truth["calibration"],
        ground_truth=gt,
    )
    return paths, truth


def mocap_scene(
    trial_name: str,
    setup: str = "side",
    fps: float = 20.0,
    seconds: float | None = None,
    seed: int = 0,
    *,
    body: str = "default",
    calibration_error: bool = False,
) -> tuple[ScenePaths, dict[str, Any]]:
    """A mocap trial rendered 640x480 through the 'side' or 'two' camera set-up (cached).

    See `gaitwatch.daemon.scene_files.mocap_scene_files` for what is done to
    the trial. The ground truth is `read_ground_truth`'s dict: ``points``
    (name -> (n_frames, 3), NaN in the lead-in), ``fps``, ``lead_in_frames``,
    ``height_m``, ``treadmill``, ``source``, and ``events`` (force-plate heel
    strikes and toe offs, seconds from the video's first frame) for trials in
    `FORCE_PLATES` that were not lengthened.
    """
    path = trial_path(trial_name)
    sec = "full" if seconds is None else f"{seconds:g}s"
    key = (
        f"{path.stem}-{setup}-{fps:g}fps-{sec}-seed{seed}-{body}"
        f"{'-calerr' if calibration_error else ''}-v{RENDER_VERSION}"
    )
    return _cached(
        key,
        lambda out: mocap_scene_files(
            path,
            out,
            setup=setup,
            fps=fps,
            seconds=seconds,
            seed=seed,
            body=body,
            calibration_error=calibration_error,
            force_plates=(MOCAP_DIR / FORCE_PLATES[path.stem])
            if path.stem in FORCE_PLATES
            else None,
        ),
    )


def normative_scene(
    setup: str = "side",
    fps: float = 20.0,
    seconds: float = 6.0,
    seed: int = 0,
    *,
    speed_mps: float = 1.2,
    height_m: float = 1.72,
) -> tuple[ScenePaths, dict[str, Any]]:
    """The built-in normative walk across the set-up, rendered and cached; needs no data.

    The person walks +x along a path centred on the view (entering and leaving it); the truth
    has the true ``events`` (seconds from the video's first frame) and
    ``params`` besides the points.
    """
    from gaitwatch.synth.normative_walk import simulate_walk
    from gaitwatch.synth.scene import render_scene
    from gaitwatch.synth.scene_setups import side_view, two_views

    key = (
        f"normative-{setup}-{fps:g}fps-{seconds:g}s-seed{seed}-{speed_mps:g}mps-{height_m:g}m"
        f"-v{RENDER_VERSION}"
    )

    def build(out: Path) -> None:
        rng = np.random.default_rng(seed)
        start = (-0.5 * speed_mps * seconds, 0.0)  # path centred on the view
        walk = simulate_walk(
            seconds, fps, height_m=height_m, speed_mps=speed_mps, start_xy=start, rng=rng
        )
        cams = (
            [side_view(person_height_m=height_m)]
            if setup == "side"
            else two_views(person_height_m=height_m)
        )
        scene = render_scene(walk.points, cams, rng=rng, lead_in_frames=round(fps))
        write_scene(
            scene,
            out,
            fps=fps,
            events=walk.events,
            params=walk.params,
            extra={"height_m": height_m, "source": "normative_walk", "setup": setup, "seed": seed},
        )

    if setup not in ("side", "two"):
        raise ValueError(f"setup must be 'side' or 'two', got {setup!r}")
    return _cached(key, build)
