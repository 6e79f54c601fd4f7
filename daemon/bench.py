"""`gaitwatch bench`: speed and accuracy of the tracker on a walking scene rendered from mocap.

The scene is a real motion-capture trial (``../shared/data/mocap`` beside
the checkout) rendered through a side view (or two views) with noise, a
shadow and a small calibration error, then run through the whole
`analyze` path (decode, segment, track, measure). Speed is the tracking
time alone; accuracy is the lower-body joint error against the mocap's
joint centres and the walking-speed error against the same gait code run
on the mocap itself. Without the mocap folder the built-in normative walk
is used, and the output says so. It measures; it never asserts a time.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import replace
from pathlib import Path
from typing import Any

import numba
import numpy as np

from gaitwatch.daemon.offline import analyze_videos, load_calibration_file, result_trajectories
from gaitwatch.synth.accuracy import lower_body_error, mean_error
from gaitwatch.tracker.joints import JOINTS
from gaitwatch.tracker.pipeline import TrackerConfig

DEFAULT_TRIAL = "motion_capture_walk.trc"  # overground, 1.3 m/s, real joint centres


def shared_mocap_dir() -> Path | None:
    """``../shared/data/mocap`` beside the checkout, if it is there."""
    here = Path(__file__).resolve()
    for parent in here.parents:
        cand = parent.parent / "shared" / "data" / "mocap"
        if (parent / "pyproject.toml").exists() and cand.is_dir():
            return cand
    env = os.environ.get("GAITWATCH_SHARED_DATA")
    if env and (Path(env) / "mocap").is_dir():
        return Path(env) / "mocap"
    return None


def make_scene(
    workdir: Path, *, trial: str | None, setup: str, seconds: float | None, seed: int
) -> tuple[Any, str]:
    """Render the bench scene into workdir; returns its paths and a description of its source."""
    from gaitwatch.daemon.scene_files import demo_scene, mocap_scene_files

    mocap = shared_mocap_dir()
    if mocap is not None:
        name = trial or DEFAULT_TRIAL
        paths = mocap_scene_files(
            mocap / name, workdir, setup=setup, seconds=seconds, seed=seed, calibration_error=True
        )
        return paths, name
    if setup != "side":
        raise RuntimeError("the two-camera bench needs ../shared/data/mocap beside the checkout")
    return demo_scene(workdir, seed=seed), "normative_walk (../shared/data/mocap not found)"


def run_bench(
    *,
    trial: str | None = None,
    setup: str = "side",
    M: int = 81,
    interval_deg: float = 10.0,
    target_px: float = 96.0,
    threads: int | None = None,
    seconds: float | None = None,
    seed: int = 0,
    tracker_config: TrackerConfig | None = None,
) -> dict[str, Any]:
    """One benchmark run; returns the JSON object of the spec's section 7 (and more)."""
    from gaitwatch.daemon.scene_files import read_ground_truth
    from gaitwatch.tracker.gait import analyze_gait

    if threads is not None:
        numba.set_num_threads(threads)
    base = tracker_config or TrackerConfig()
    cfg = replace(base, target_px=target_px, ipf=replace(base.ipf, M=M, interval_deg=interval_deg))
    with tempfile.TemporaryDirectory(prefix="gaitwatch-bench-") as tmp:
        paths, source = make_scene(Path(tmp), trial=trial, setup=setup, seconds=seconds, seed=seed)
        truth = read_ground_truth(paths.ground_truth)
        cams = load_calibration_file(paths.calibration)
        height = float(truth.get("height_m") or 1.72)
        timings: dict[str, float] = {}
        result = analyze_videos(
            paths.videos,
            cams,
            height,
            tracker_config=cfg,
            rng=np.random.default_rng(seed),
            timings=timings,
        )
    fps_video = float(result["fps"])
    est, idx = result_trajectories(result)
    gt = {n: truth["points"][n][idx] for n in JOINTS}
    err = lower_body_error(est, gt, allow_swap=len(cams) == 1)
    err_true = lower_body_error(est, gt, allow_swap=False)
    speed_err = None
    if result["episodes"]:
        ep = max(result["episodes"], key=lambda e: e["end_frame"] - e["start_frame"])
        first, last = ep["start_frame"], ep["end_frame"]
        gt_ep = {n: truth["points"][n][first : last + 1] for n in JOINTS}
        true_speed = analyze_gait(gt_ep, fps_video).parameters.get("speed_mps")
        got = ep["gait"].get("speed_mps")
        if true_speed and got is not None:
            speed_err = 100.0 * abs(got - true_speed) / true_speed
    n = len(result["frames"])
    track_s = timings["track_s"]
    return {
        "particles": cfg.ipf.N,
        "M": cfg.ipf.M,
        "I": cfg.ipf.I,
        "interval_deg": cfg.ipf.interval_deg,
        "cameras": len(cams),
        "working_px": target_px,
        "frames": n,
        "fps": round(n / track_s, 3) if track_s > 0 else None,
        "likelihoods_per_s": round(timings["likelihoods"] / track_s) if track_s > 0 else None,
        # the IPF layer's particles plus the refinement pass and the leg search
        "likelihoods_per_frame": round(timings["likelihoods"] / n) if n else None,
        "cores": numba.get_num_threads(),
        "cpu_count": os.cpu_count(),
        "segment_fps": round(n / timings["segment_s"], 2) if timings["segment_s"] > 0 else None,
        "mpjpe_lower_m": _round(mean_error(err)),
        "mpjpe_lower_true_labels_m": _round(mean_error(err_true)),
        "speed_err_pct": _round(speed_err, 2),
        "scene": source,
        "setup": setup,
    }


def _round(v: float | None, nd: int = 4) -> float | None:
    return None if v is None else round(float(v), nd)


SWEEP = (
    # particles: M with the paper's I = 81
    {"M": 9},
    {"M": 81},
    {"M": 729},
    {"setup": "two"},
    {"target_px": 160.0},
    {"threads": 1},
    {"threads": 2},
)
