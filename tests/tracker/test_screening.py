"""Screen coarse, score fine (`TrackerConfig.screen_px`) through the whole tracker."""

from __future__ import annotations

import numpy as np
import pytest

from gaitwatch.synth.scene_setups import side_view
from gaitwatch.tracker import Tracker, TrackerConfig
from gaitwatch.tracker.body_model import BodyModel
from gaitwatch.tracker.render import project_capsules, render_mask
from tests.utils.model_walk import model_walk

HEIGHT = 1.72
FPS = 20.0


def _track(config: TrackerConfig, masks: list[np.ndarray]) -> list[np.ndarray]:
    cam = side_view()
    result = Tracker(config).track(lambda: ([m] for m in masks), [cam], HEIGHT, FPS, seed=3)
    return [e.dof for e in result.estimates if e is not None]


@pytest.fixture(scope="module")
def walk_masks() -> list[np.ndarray]:
    model = BodyModel(HEIGHT)
    cam = side_view()
    Q = model_walk(model, 8, -0.4, 0.0, FPS)
    A, B, rA, rB = model.capsules(Q)
    a, b, ra, rb = project_capsules(cam, A, B, rA, rB)
    return [render_mask(a, b, ra, rb, cam.size, n=i) for i in range(Q.shape[0])]


def test_a_keep_of_every_particle_tracks_as_no_screen(walk_masks: list[np.ndarray]) -> None:
    """screen_keep >= every batch: the estimates are those of no screen bit for bit; a real
    screen changes them (it is switched on) but still follows the walker."""
    today = _track(TrackerConfig(retrack_frames=0), walk_masks)
    whole = _track(TrackerConfig(retrack_frames=0, screen_px=48.0, screen_keep=10**6), walk_masks)
    assert len(today) == len(whole) == len(walk_masks)
    for a, b in zip(today, whole, strict=True):
        np.testing.assert_array_equal(a, b)
    screened = _track(TrackerConfig(retrack_frames=0, screen_px=32.0, screen_keep=324), walk_masks)
    roots = np.array([q[:2] for q in screened]) - np.array([q[:2] for q in today])
    assert np.abs(roots).max() < 0.15


def test_a_screened_layer_weighs_only_its_keep(walk_masks: list[np.ndarray]) -> None:
    """After a tracked frame the IPF layer's particles are held with their weights: screened,
    all but screen_keep of its 6561 weigh 0; the first frame's exhaustive search is not
    screened (every particle of its grid and its layers has a weight)."""
    from gaitwatch.tracker.pipeline import SequenceTracker

    cam = side_view()
    for config, unweighed in ((TrackerConfig(screen_px=32.0), 6561 - 324), (TrackerConfig(), 0)):
        tracker = SequenceTracker([cam], HEIGHT, config, np.random.default_rng(0))
        assert tracker.step([walk_masks[0]]) is not None  # the exhaustive search
        assert tracker.ipf.weights is not None
        first = int(np.count_nonzero(tracker.ipf.weights == 0.0))
        assert tracker.step([walk_masks[1]]) is not None
        layer = tracker.ipf.weights[: config.ipf.N]
        assert int(np.count_nonzero(layer == 0.0)) == unweighed
        assert first < 100  # a model pose off the silhouette altogether weighs 0 too


def test_no_screen_ships_and_the_paper_weighs_at_one_resolution() -> None:
    from gaitwatch.daemon.bench import bench_config, paper_config

    assert TrackerConfig().screen_px is None and TrackerConfig().screen_keep == 324
    assert paper_config().screen_px is None
    assert bench_config(paper=True, fields={"screen_px": 32}).screen_px == 32


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"screen_px": 96.0}, r"screen_px=96.0.*below target_px=96.0"),
        ({"screen_px": 0.0}, "screen_px=0.0"),
        ({"screen_keep": 0}, "screen_keep=0"),
        ({"screen_keep": 3.5}, "screen_keep=3.5"),
        ({"screen_px": 32.0, "target_px": 24.0}, r"screen_px=32.0.*below target_px=24.0"),
    ],
)
def test_bad_screening_fields_are_refused(fields: dict[str, float], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        TrackerConfig(**fields)  # type: ignore[arg-type]
