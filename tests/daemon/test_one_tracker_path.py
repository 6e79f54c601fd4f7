"""`analyze` and the daemon's workers go through one tracker door: same frames, same estimates,
same gait."""

from __future__ import annotations

import numpy as np
import pytest

from gaitwatch.daemon.episodes import Episode
from gaitwatch.daemon.offline import analyze_videos, load_calibration_file, segmented_frames
from gaitwatch.daemon.workers import WorkerContext, measure_episode
from gaitwatch.tracker.packed_mask import pack_mask
from gaitwatch.tracker.silhouette import SilhouetteExtractor

pytestmark = pytest.mark.slow

SEED, EPISODE_ID = 3, 7


def test_analyze_and_a_worker_measure_the_same_walk_alike(normative_side_scene) -> None:
    paths, truth = normative_side_scene
    cams = load_calibration_file(paths.calibration)
    fps = float(truth["fps"])
    result = analyze_videos(
        paths.videos, cams, truth["height_m"], rng=np.random.default_rng([SEED, EPISODE_ID])
    )
    frames = list(segmented_frames(paths.videos, cams, [SilhouetteExtractor()], {}))
    assert all(f is not None for f in frames)
    episode = Episode(
        cameras=[cams[0].name],
        sizes=[tuple(cams[0].size)],
        times=1000.0 + np.arange(len(frames)) / fps,
        masks=[[pack_mask(m) for m in f] for f in frames],  # type: ignore[union-attr]
        end_reason="left",
        id=EPISODE_ID,
    )
    ctx = WorkerContext(cameras=cams, height_m=truth["height_m"], seed=SEED)
    measured = measure_episode(episode, ctx)
    assert len(result["episodes"]) == 1, result["episodes"]
    offline = result["episodes"][0]["gait"]
    assert measured["frames_tracked"] == len(result["frames"])
    for key in ("cadence_spm", "speed_mps", "step_length_m", "double_support_pct", "steps"):
        assert offline[key] is not None, key
        assert measured["gait"][key] == pytest.approx(offline[key], rel=1e-9), key
