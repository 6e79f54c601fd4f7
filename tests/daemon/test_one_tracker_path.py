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


def test_analyze_segments_each_frame_once_with_the_masks_of_two_passes(
    normative_side_scene,
) -> None:
    """`SegmentOnce`: the levelling pass's masks replayed, then the same segmentation read on,
    give the masks of a second, fresh segmentation; the videos are segmented once."""
    from gaitwatch.daemon.offline import SegmentOnce

    paths, _ = normative_side_scene
    cams = load_calibration_file(paths.calibration)

    def fresh():  # type: ignore[no-untyped-def]
        return segmented_frames(paths.videos, cams, [SilhouetteExtractor()], {})

    opened = []

    def segment():  # type: ignore[no-untyped-def]
        opened.append(1)
        return fresh()

    once = SegmentOnce(segment)
    first = []
    for masks in once():  # a levelling pass that stops early, as after floor_level_frames
        first.append(masks)
        if len(first) == 40:
            break
    second = list(once())
    want = list(fresh())
    assert len(opened) == 1
    assert len(second) == len(want) > 40
    seen = [bool(f[0].any()) for f in want]
    assert not seen[0] and any(seen)  # an empty room (held as its size alone), then a walker
    for got, exp in zip(first + second, want[:40] + want, strict=True):
        assert got[0].dtype == bool and np.array_equal(got[0], exp[0])
