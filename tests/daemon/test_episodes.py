"""Walking-episode detection: start, stop, leave, split, hysteresis, memory bound."""

from __future__ import annotations

import numpy as np
import pytest

from gaitwatch.daemon.config import EpisodeConfig
from gaitwatch.daemon.episodes import EpisodeDetector, floor_position
from gaitwatch.tracker.scene_setups import side_view
from gaitwatch.tracker.silhouette import SilhouetteInfo

FPS = 20.0
CAM = side_view((320, 240), name="hallway")
EMPTY = np.zeros((240, 320), bool)


def _info(x: float, rng: np.random.Generator) -> SilhouetteInfo:
    """The silhouette of a person whose feet are at (x, 0) on the floor (pixel noise added)."""
    u, v = CAM.project(np.array([x, 0.0, 0.0]))
    u += rng.normal(0, 1.0)
    return SilhouetteInfo(
        area=2000, bbox=(int(u) - 15, int(v) - 150, 30, 150), centroid=(u, v - 75),
        foot=(float(u), float(v)), frame_size=(320, 240),
    )  # fmt: skip


def _run(xs: list[float | None], config: EpisodeConfig, seed: int = 0) -> list:
    rng = np.random.default_rng(seed)
    det = EpisodeDetector([CAM], config)
    out = []
    for i, x in enumerate(xs):
        info = None if x is None else _info(x, rng)
        out += det.update(100.0 + i / FPS, [EMPTY], [info])
    out += det.flush("ended")
    return out


def _walk(x0: float, speed: float, seconds: float) -> list[float | None]:
    return [x0 + speed * i / FPS for i in range(int(seconds * FPS))]


def test_floor_position_inverts_the_projection() -> None:
    rng = np.random.default_rng(0)
    p = floor_position([CAM], [_info(0.7, rng)])
    assert p is not None and abs(p[0] - 0.7) < 0.02 and abs(p[1]) < 0.02
    assert floor_position([CAM], [None]) is None


def test_a_walk_across_the_room_is_one_episode() -> None:
    # 1 s empty, walk 3 s at 1.2 m/s, then out of view for 1 s
    xs = [None] * 20 + _walk(-1.8, 1.2, 3.0) + [None] * 20
    eps = _run(xs, EpisodeConfig())
    assert len(eps) == 1
    ep = eps[0]
    assert ep.end_reason == "left"
    # it starts pre_roll_s (0.5 s) before the person entered and keeps every walking frame
    assert ep.start == pytest.approx(101.0 - 0.5) and ep.end == pytest.approx(100.0 + 79 / FPS)
    assert ep.frames == round((ep.end - ep.start) * FPS) + 1
    assert ep.distance_m == pytest.approx(3.6, abs=0.5)
    assert len(ep.unpack(0)) == 1 and ep.unpack(0)[0].shape == (240, 320)


def test_nobody_or_someone_standing_gives_no_episode() -> None:
    assert _run([None] * 100, EpisodeConfig()) == []
    assert _run([0.3] * 200, EpisodeConfig()) == []
    # swaying on the spot (10 cm back and forth) is not walking either
    sway = [0.3 + 0.05 * np.sin(i / 3) for i in range(200)]
    assert _run(sway, EpisodeConfig()) == []


def test_slow_shuffle_below_the_start_speed_is_not_an_episode() -> None:
    cfg = EpisodeConfig(min_speed_mps=0.4, min_distance_m=0.8, start_window_s=1.5)
    assert _run(_walk(-1.5, 0.2, 8.0), cfg) == []
    assert len(_run(_walk(-1.5, 0.6, 4.0), cfg)) == 1


def test_stop_ends_the_episode_and_standing_frames_are_cut() -> None:
    cfg = EpisodeConfig(stop_after_s=1.0)
    xs = _walk(-1.5, 1.0, 3.0)
    xs += [xs[-1]] * 60  # stops and stands for 3 s
    eps = _run(xs, cfg)
    assert len(eps) == 1 and eps[0].end_reason == "stopped"
    # the episode ends about when the walking ended, not 1 s (stop_after_s) later
    assert eps[0].end == pytest.approx(100.0 + 3.0, abs=0.15)


def test_hysteresis_slowing_down_does_not_end_the_walk() -> None:
    cfg = EpisodeConfig(min_speed_mps=0.5, stop_speed_mps=0.1, stop_after_s=1.0)
    xs = _walk(-1.8, 1.0, 1.5)
    xs += [xs[-1] + 0.3 * i / FPS for i in range(1, 41)]  # 0.3 m/s: below start, above stop
    xs += [None] * 20
    eps = _run(xs, cfg)
    assert len(eps) == 1 and eps[0].end_reason == "left"
    assert eps[0].duration_s > 3.0


def test_long_walk_is_split() -> None:
    cfg = EpisodeConfig(max_duration_s=4.0, min_duration_s=1.0)
    eps = _run(_walk(-5.0, 1.0, 10.0), cfg)  # a 10 m corridor seen whole
    assert [e.end_reason for e in eps] == ["split", "split", "ended"]
    assert all(e.duration_s <= 4.0 + 1e-9 for e in eps)
    # consecutive parts, no frame lost or repeated
    assert sum(e.frames for e in eps) == len({t for e in eps for t in e.times})
    assert eps[1].start == pytest.approx(eps[0].end + 1 / FPS)


def test_memory_bound_splits_too() -> None:
    cfg = EpisodeConfig(max_memory_mb=1)  # 320x240 bits = 9.6 kB a frame: ~109 frames
    eps = _run(_walk(-5.0, 1.0, 10.0), cfg)
    assert len(eps) >= 2
    assert max(e.nbytes for e in eps) <= 1024 * 1024
