"""Walking-episode detection: start, stop, leave, split, hysteresis, memory bound."""

from __future__ import annotations

import numpy as np
import pytest

from gaitwatch.daemon.config import EpisodeConfig
from gaitwatch.daemon.episodes import EpisodeDetector, floor_position
from gaitwatch.synth.scene_setups import side_view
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


def _run(
    xs: list[float | None], config: EpisodeConfig, seed: int = 0, mask: np.ndarray = EMPTY
) -> list:
    rng = np.random.default_rng(seed)
    det = EpisodeDetector([CAM], config)
    out = []
    for i, x in enumerate(xs):
        info = None if x is None else _info(x, rng)
        out += det.update(100.0 + i / FPS, [mask if info else EMPTY], [info])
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
    # it starts on the first frame with the whole silhouette in view (the tracker
    # initialises there) and holds the walk out of view until the person is gone
    u = [CAM.project(np.array([x, 0.0, 0.0]))[0] for x in xs[20:80]]
    inside = [i + 20 for i, ui in enumerate(u) if ui - 15 > 1 and ui + 15 < 319]
    seen = [i + 20 for i, ui in enumerate(u) if ui - 15 < 319]
    assert ep.start == pytest.approx(100.0 + inside[0] / FPS, abs=0.06)
    assert inside[-1] < seen[-1]
    assert ep.end == pytest.approx(100.0 + seen[-1] / FPS, abs=0.06)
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


@pytest.mark.shared_data
def test_real_video_walker_is_one_episode() -> None:
    """sports2d: a woman crosses the park over frames ~30-190, then sun flare and a jumper."""
    import tomllib
    from pathlib import Path

    import cv2

    from gaitwatch.tracker.camera import parse_calibration
    from gaitwatch.tracker.silhouette import SilhouetteExtractor

    data = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "video-sports2d-demo"
    if not (data / "demo.mp4").exists():
        pytest.skip(f"{data} is absent (real test data lives in ../shared/data)")
    cam = parse_calibration(tomllib.loads((data / "Calib_demo.toml").read_text()))[0]
    cap = cv2.VideoCapture(str(data / "demo.mp4"))
    ext = SilhouetteExtractor()
    cfg = EpisodeConfig()
    det = EpisodeDetector([cam], cfg)
    eps, i = [], 0
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        mask = ext.apply(frame)
        eps += det.update(i / 30.0, [mask], [ext.last])
        i += 1
    eps += det.flush("ended")
    # one episode in all: no fragment for the jumper, the flip or the flare
    walks = [e for e in eps if e.duration_s >= cfg.min_duration_s]
    assert len(walks) == len(eps) == 1, [(e.start * 30, e.end * 30) for e in eps]
    start, end = walks[0].start * 30, walks[0].end * 30
    # she walks out of the left edge over frames ~186-207 (her silhouette there is cut at
    # x = 0 and shrinks to a leg's width); the runner enters from the right at 203
    assert 10 <= start <= 60 and 140 <= end <= 210, (start, end)


def test_one_flash_is_ignored_but_another_blob_ends_the_episode() -> None:
    cfg = EpisodeConfig()
    walk = [None] * 10 + _walk(-1.8, 1.0, 3.5)
    flash = list(walk)
    flash[40] = 1.5  # one frame where the largest blob is elsewhere (a flash, a door)
    eps = _run(flash, cfg, mask=np.ones((240, 320), bool))
    assert len(eps) == 1 and eps[0].duration_s > 2.5
    # the flash frame reaches the tracker as an empty silhouette, its neighbours intact
    k = int(np.argmin(np.abs(eps[0].times - (100.0 + 40 / FPS))))
    assert not eps[0].unpack(k)[0].any()
    assert eps[0].unpack(k - 1)[0].all() and eps[0].unpack(k + 1)[0].all()
    other = list(walk)
    for i in range(40, len(other)):
        other[i] = 1.5  # someone else stands by the far wall from frame 40 on
    eps = _run(other, cfg)
    assert eps[0].end_reason == "left"
    assert eps[0].end == pytest.approx(100.0 + 39 / FPS)


def test_frames_missing_for_a_second_end_the_walk_and_do_not_join_two() -> None:
    # a camera reconnected mid-walk: 2 s without any frame, and the walker is in view on
    # both sides of the gap (walking on at 1.2 m/s meanwhile)
    rng = np.random.default_rng(3)
    det = EpisodeDetector([CAM], EpisodeConfig())
    before = [100.0 + i / FPS for i in range(int(2.0 * FPS))]
    after = [before[-1] + 2.0 + i / FPS for i in range(1, int(2.0 * FPS))]
    eps = []
    for t in before + after:
        info = _info(-1.8 + 1.2 * (t - 100.0), rng)
        eps += det.update(t, [EMPTY], [info])
    eps += det.flush("ended")
    assert eps, "no episode at all"
    first = eps[0]
    assert first.end <= before[-1] and first.end_reason == "left"
    # no episode holds frames from both sides of the gap
    assert all(e.end <= before[-1] or e.start >= after[0] for e in eps)
