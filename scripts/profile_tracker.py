#!/usr/bin/env python3
"""Where the tracker's time goes: per-stage seconds on the bench's rendered walk.

Not part of the package; a measurement for issue 20. It renders the bench
scene (`gaitwatch.daemon.bench.make_scene`: the mocap walk seen side-on or by
two cameras, 640x480, noise, shadow, a small calibration error) into a
temporary folder, decodes and segments every frame into memory, levels a lone
camera, and then tracks the masks with `hindsight.track_frames` several times
(``--repeat``), with the shipped defaults (`TrackerConfig()`) or the paper's
configuration (``--paper``: M = 81, 10-degree interval, no additions).

Per stage it reports the seconds per tracked frame: the initial search, the
IPF layer (selection and prediction, then the likelihoods), the leg search,
the legs exchanged, the ankle search, the refinement pass, the build's
renders, the frame's observation (scaling and packing the masks), the rest
of ``step`` and the hindsight pass. The stages are found by wrapping the
functions that generate each stage's configurations, so the likelihoods of a
stage are charged to it. ``--pyinstrument`` prints pyinstrument's call tree
of one tracking pass instead.

Usage::

    .venv/bin/python scripts/profile_tracker.py                 # shipped, side view
    .venv/bin/python scripts/profile_tracker.py --setup two
    .venv/bin/python scripts/profile_tracker.py --paper
    .venv/bin/python scripts/profile_tracker.py --pyinstrument
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np


def segment_scene(setup: str, seconds: float | None, seed: int) -> tuple[list, list, float]:
    """The bench scene's masks (in memory), its cameras and the person's height."""
    from gaitwatch.daemon.bench import make_scene
    from gaitwatch.daemon.offline import load_calibration_file, segmented_frames
    from gaitwatch.daemon.scene_files import read_ground_truth
    from gaitwatch.tracker.silhouette import SilhouetteExtractor

    with tempfile.TemporaryDirectory(prefix="gaitwatch-profile-") as tmp:
        paths, _ = make_scene(Path(tmp), trial=None, setup=setup, seconds=seconds, seed=seed)
        truth = read_ground_truth(paths.ground_truth)
        cams = load_calibration_file(paths.calibration)
        ext = [SilhouetteExtractor() for _ in cams]
        frames = list(segmented_frames(paths.videos, cams, ext, {}))
    return frames, cams, float(truth.get("height_m") or 1.72)


class StageClock:
    """Charges wall time to named stages by wrapping the functions each stage calls."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)
        self.stage: str | None = None
        self.hindsight = False

    def charge(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        """``fn`` wrapped so its time (and that of the likelihoods after it) goes to ``name``."""

        def wrapped(*args: Any, **kwargs: Any) -> Any:
            stage = self.stage_name(name, kwargs)
            self.stage = stage
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.seconds[stage] += time.perf_counter() - t0

        return wrapped

    def stage_name(self, name: str, kwargs: dict[str, Any]) -> str:
        if name == "predict":
            if kwargs.get("prior", True) is False:
                name = "refine"
            elif "noise_scale" in kwargs:
                name = "initial_search"
            else:
                name = "ipf_layer"
        return f"hindsight.{name}" if self.hindsight else name


def install(clock: StageClock) -> None:
    """Wrap the tracker's stage functions (this process only; the modules are not edited)."""
    from gaitwatch.tracker import hindsight, pipeline

    # the stage functions the frame step calls by module-global name (before tracker/stages.py)
    for fn in ("initial_grid", "leg_search", "legs_exchanged", "ankle_search"):
        if not hasattr(pipeline, fn):
            continue
        name = {"initial_grid": "initial_search", "legs_exchanged": "legs_swap"}.get(fn, fn)
        setattr(pipeline, fn, clock.charge(name, getattr(pipeline, fn)))
    ipf_predict = pipeline.IntervalParticleFilter.predict
    pipeline.IntervalParticleFilter.predict = clock.charge("predict", ipf_predict)  # type: ignore
    weigh_name = "_weigh" if hasattr(pipeline.SequenceTracker, "_weigh") else "weigh"
    weigh = getattr(pipeline.SequenceTracker, weigh_name)

    def timed_weigh(self: Any, obs: Any, Q: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return weigh(self, obs, Q)
        finally:
            stage = clock.stage or "other"
            clock.seconds[f"{stage}.likelihood"] += time.perf_counter() - t0
            clock.calls[f"{stage}.likelihood"] += int(Q.shape[0])

    setattr(pipeline.SequenceTracker, weigh_name, timed_weigh)
    obs_from = pipeline.FrameObservation.from_masks.__func__  # type: ignore[attr-defined]

    def timed_obs(cls: Any, *args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return obs_from(cls, *args, **kwargs)
        finally:
            clock.seconds["hindsight.observation" if clock.hindsight else "observation"] += (
                time.perf_counter() - t0
            )

    pipeline.FrameObservation.from_masks = classmethod(timed_obs)  # type: ignore[assignment]
    step = pipeline.SequenceTracker.step

    def timed_step(self: Any, masks: Any) -> Any:
        clock.stage = None
        t0 = time.perf_counter()
        try:
            return step(self, masks)
        finally:
            clock.seconds["hindsight.step" if clock.hindsight else "step"] += (
                time.perf_counter() - t0
            )

    pipeline.SequenceTracker.step = timed_step  # type: ignore[method-assign]
    retrack = hindsight.retrack_backwards

    def timed_retrack(*args: Any, **kwargs: Any) -> Any:
        clock.hindsight = True
        t0 = time.perf_counter()
        try:
            return retrack(*args, **kwargs)
        finally:
            clock.hindsight = False
            clock.seconds["hindsight"] += time.perf_counter() - t0

    hindsight.retrack_backwards = timed_retrack


def paper_config() -> Any:
    """The paper's configuration: one IPF layer a frame, M = 81, 10 degrees, no additions."""
    from gaitwatch.tracker.ipf import IPFConfig
    from gaitwatch.tracker.pipeline import TrackerConfig

    return TrackerConfig(
        ipf=IPFConfig(),
        refine_M=0,
        leg_search=False,
        ankle_search=False,
        legs_swap=False,
        retrack_frames=0,
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--setup", choices=("side", "two"), default="side")
    ap.add_argument("--paper", action="store_true", help="the paper's configuration")
    ap.add_argument("--seconds", type=float, default=None, help="lengthen the walk")
    ap.add_argument("--repeat", type=int, default=3, help="tracking passes (median reported)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--pyinstrument", action="store_true", help="print a call tree instead")
    args = ap.parse_args()

    from gaitwatch.tracker.floor_level import level_cameras
    from gaitwatch.tracker.hindsight import track_frames
    from gaitwatch.tracker.pipeline import SequenceTracker, TrackerConfig

    cfg = paper_config() if args.paper else TrackerConfig()
    frames, cams, height = segment_scene(args.setup, args.seconds, args.seed)
    cams = level_cameras(cams, frames, height, cfg).cameras

    def track() -> tuple[list, SequenceTracker]:
        tracker = SequenceTracker(cams, height, cfg, np.random.default_rng(args.seed))
        return list(track_frames(tracker, frames)), tracker

    track()  # compiles or loads the numba kernels outside the measurement
    if args.pyinstrument:
        from pyinstrument import Profiler

        prof = Profiler(interval=0.001)
        prof.start()
        track()
        prof.stop()
        print(prof.output_text(unicode=False, color=False, show_all=False))
        return 0
    clock = StageClock()
    install(clock)
    runs = []
    for _ in range(args.repeat):
        clock.reset()
        t0, c0 = time.perf_counter(), time.process_time()
        est, tracker = track()
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        n = sum(e is not None for e in est)
        seconds = dict(clock.seconds)
        for name, sec in getattr(tracker, "stage_seconds", {}).items():
            seconds[f"stage.{name}"] = sec  # the tracker's own split, where it keeps one
        runs.append((wall, n, seconds, dict(clock.calls), tracker.likelihood_evaluations, cpu))
    wall, n, seconds, calls, lik, _ = sorted(runs, key=lambda r: r[0])[len(runs) // 2]
    cpus = sorted(r[5] for r in runs)
    ms = {k: round(1000 * v / max(n, 1), 2) for k, v in sorted(seconds.items())}
    out = {
        "config": "paper" if args.paper else "shipped",
        "setup": args.setup,
        "frames_in": len(frames),
        "frames_tracked": n,
        "walls_s": [round(r[0], 3) for r in runs],
        "fps": round(n / wall, 2),
        # this process's CPU seconds (all its threads) per tracked frame: less noisy than the
        # wall clock on a shared machine; with NUMBA_NUM_THREADS=1, the work itself
        "cpu_ms_per_frame_median": round(1000 * cpus[len(cpus) // 2] / max(n, 1), 1),
        "loadavg": [round(x, 2) for x in __import__("os").getloadavg()],
        "likelihoods_per_frame": round(lik / max(n, 1)),
        "ms_per_tracked_frame": ms,
        "likelihoods_per_stage_per_frame": {
            k: round(v / max(n, 1)) for k, v in sorted(calls.items())
        },
    }
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
