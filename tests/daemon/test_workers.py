"""The worker pool with real spawned processes: full-queue policy, hung and dead workers."""

from __future__ import annotations

import os
import signal
import threading
import time

import numpy as np
import pytest
from daemon_scene import sleepy_episode

from gaitwatch.daemon.episodes import Episode
from gaitwatch.daemon.workers import (
    EpisodeResult,
    WorkerContext,
    WorkerPool,
    step_row,
    stride_row,
    uniform_time,
    uniform_views,
    warm_up_tracker,
)
from gaitwatch.synth.scene_setups import side_view

CAM = side_view((32, 24), name="hallway")


def _episode(i: int) -> Episode:
    return Episode(
        cameras=["hallway"], sizes=[(32, 24)], times=100.0 + np.arange(10) / 20.0,
        masks=[[np.packbits(np.zeros(32 * 24, bool))] for _ in range(10)], end_reason="left", id=i,
    )  # fmt: skip


class Results:
    def __init__(self) -> None:
        self.items: list[EpisodeResult] = []
        self.cond = threading.Condition()

    def __call__(self, r: EpisodeResult) -> None:
        with self.cond:
            self.items.append(r)
            self.cond.notify_all()

    def wait(self, n: int, timeout: float = 60.0) -> list[EpisodeResult]:
        with self.cond:
            assert self.cond.wait_for(lambda: len(self.items) >= n, timeout), self.items
            return list(self.items)


def _pool(results: Results, sleep_s: float, **kw: float) -> WorkerPool:
    ctx = WorkerContext(cameras=[CAM], height_m=1.7, tracker={"sleep_s": sleep_s})
    return WorkerPool(ctx, results, episode_fn=sleepy_episode, **kw)  # type: ignore[arg-type]


def test_full_queue_records_skipped_and_never_blocks() -> None:
    results = Results()
    pool = _pool(results, 0.0, count=1, queue_size=1)
    pool.start()  # the worker needs a moment to start: both episodes meet a full queue
    try:
        t = time.monotonic()
        assert pool.submit(_episode(1)) is True
        assert pool.submit(_episode(2)) is False
        assert time.monotonic() - t < 0.5  # submit returned at once
        out = {r.episode_id: r for r in results.wait(2)}
        assert out[2].status == "skipped" and "queue full" in (out[2].reason or "")
        assert out[1].status == "measured" and out[1].gait["speed_mps"] == 1.1
    finally:
        pool.stop(timeout=5)


def test_hung_worker_is_killed_replaced_and_its_episode_failed() -> None:
    results = Results()
    pool = _pool(results, 60.0, count=1, queue_size=2, episode_timeout_s=1.0)
    pool.start()
    try:
        pool.submit(_episode(7))
        (r,) = results.wait(1, timeout=30)
        assert r.status == "failed" and "hung" in (r.reason or "")
        deadline = time.monotonic() + 30
        while pool.status()["alive"] < 1 and time.monotonic() < deadline:
            time.sleep(0.05)
        st = pool.status()
        assert st["replaced"] == 1 and st["alive"] == 1 and st["failed"] == 1
    finally:
        pool.stop(timeout=0)


def test_killed_worker_fails_its_episode_and_the_pool_goes_on() -> None:
    results = Results()
    pool = _pool(results, 30.0, count=1, queue_size=2)
    pool.start()
    try:
        pool.submit(_episode(3))
        deadline = time.monotonic() + 30
        while not pool.busy_pids() and time.monotonic() < deadline:
            time.sleep(0.02)
        (pid,) = pool.busy_pids()
        os.kill(pid, signal.SIGKILL)
        (r,) = results.wait(1)
        assert r.status == "failed" and r.reason == "worker process died (exit code -9)"
        deadline = time.monotonic() + 30
        while pool.status()["alive"] < 1 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert pool.status()["alive"] == 1 and pid not in pool.worker_pids()
    finally:
        pool.stop(timeout=0)


def test_stop_interrupts_what_cannot_finish_in_time() -> None:
    results = Results()
    pool = _pool(results, 30.0, count=1, queue_size=4)
    pool.start()
    pool.submit(_episode(1))
    pool.submit(_episode(2))
    t = time.monotonic()
    pool.stop(timeout=0.5)
    assert time.monotonic() - t < 15
    out = sorted(results.wait(2), key=lambda r: r.episode_id)
    assert [r.status for r in out] == ["interrupted", "interrupted"]
    assert pool.submit(_episode(3)) is False
    assert results.wait(3)[-1].status == "interrupted"


def test_gait_rows_become_storage_rows() -> None:
    step = {"foot": "left", "bout": 0, "start_s": 0.5, "end_s": 1.02, "time_s": 0.52,
            "length_m": 0.6, "width_m": 0.1}  # fmt: skip
    assert step_row(step) == {
        "side": "L", "bout": 0, "heel_strike_s": 1.02, "toe_off_s": None, "time_s": 0.52,
        "length_m": 0.6, "width_m": 0.1,
    }  # fmt: skip
    stride = {"foot": "right", "bout": 0, "start_s": 0.5, "end_s": 1.6, "time_s": 1.1,
              "length_m": 1.3, "speed_mps": 1.2, "stance_pct": 61.0, "swing_pct": 39.0,
              "double_support_pct": 22.0, "knee_rom_deg": 55.0, "hip_rom_deg": 40.0}  # fmt: skip
    row = stride_row(stride)
    assert row["side"] == "R" and row["speed_mps"] == 1.2 and row["knee_rom_deg"] == 55.0
    assert "foot" not in row
    from gaitwatch.storage.models import STEP_FIELDS, STRIDE_FIELDS

    assert set(step_row(step)) == set(STEP_FIELDS) - {"seq"}
    assert set(row) == set(STRIDE_FIELDS) - {"seq"}


def test_irregular_frame_times_are_resampled_to_the_frame_rate() -> None:
    rng = np.random.default_rng(0)
    fps = 20.0
    t_full = np.arange(40) / fps
    keep = np.sort(rng.choice(40, 30, replace=False))  # a live camera dropped 10 frames
    keep[0], keep[-1] = 0, 39
    keep = np.unique(keep)
    x = 1.2 * t_full  # walking at 1.2 m/s
    pts = {"sacrum": np.stack([x[keep], np.zeros(keep.size), np.full(keep.size, 0.9)], 1)}
    out, w = uniform_time(pts, np.ones(keep.size), 100.0 + t_full[keep], fps)
    assert out["sacrum"].shape == (40, 3)
    ok = np.isfinite(out["sacrum"][:, 0])
    assert np.allclose(out["sacrum"][ok, 0], x[ok])
    # regular times pass through untouched
    same, _ = uniform_time({"sacrum": np.zeros((40, 3))}, np.ones(40), t_full, fps)
    assert same["sacrum"].shape == (40, 3)


def test_camera_counts_follow_the_grid_and_keep_the_fewer() -> None:
    # frames 0-9 at 20 fps with frame 5 dropped: the grid's instant 5 lies between 4 and 6
    t = np.r_[np.arange(5), np.arange(6, 10)] / 20.0
    views = np.array([2, 2, 2, 2, 1, 2, 2, 2, 2], dtype=float)
    out = uniform_views(views, 100.0 + t, 20.0)
    assert out.tolist() == [2, 2, 2, 2, 1, 1, 2, 2, 2, 2]
    regular = np.arange(9) / 20.0
    assert uniform_views(views, regular, 20.0).tolist() == views.tolist()


def test_a_long_gap_is_not_invented() -> None:
    t = np.r_[np.arange(10), np.arange(20, 30)] / 20.0
    pts = {"sacrum": np.stack([t, np.zeros(20), np.zeros(20)], 1)}
    out, w = uniform_time(pts, np.ones(20), t, 20.0)
    assert out["sacrum"].shape == (30, 3)
    assert np.isnan(out["sacrum"][12:18, 0]).all() and (w[12:18] == 0).all()
    assert np.isfinite(out["sacrum"][:10, 0]).all()


def test_tracker_config_starts_from_the_tracker_defaults() -> None:
    """[workers.tracker] overrides the product's tracker defaults, not the paper's bare IPF."""
    from gaitwatch.daemon.workers import tracker_config
    from gaitwatch.tracker import TrackerConfig

    default = TrackerConfig()
    assert tracker_config({}) == default
    tuned = tracker_config({"M": 27, "refine_M": 0, "leg_search": False})
    assert tuned.ipf.M == 27 and tuned.ipf.interval_deg == default.ipf.interval_deg
    assert tuned.refine_M == 0 and not tuned.leg_search
    with pytest.raises(ValueError, match="unknown key"):
        tracker_config({"particles": 100})
    assert tracker_config({"retrack_frames": 0}).retrack_frames == 0
    for bad in (-1, 2.5, "30"):
        with pytest.raises(ValueError, match="retrack_frames"):
            tracker_config({"retrack_frames": bad})


def test_warm_up_tracks_a_rendered_figure_where_the_camera_sees_the_floor() -> None:
    cam = side_view()
    w, h = cam.size
    spot = cam.floor_point(np.array([0.5 * w, 0.8 * h]))
    est = warm_up_tracker(WorkerContext(cameras=[cam], height_m=1.7))
    assert est is not None and not est.initialised  # the second frame was tracked, not searched
    assert np.hypot(*(est.points["sacrum"][:2] - spot[:2])) < 0.15
    assert est.overlap > 0.6
    # a camera 1.5 m up looking straight at the ceiling sees no floor: nothing is drawn
    up = type(cam)(cam.name, cam.size, cam.K, cam.dist, np.zeros(3), np.array([0.0, 0.0, -1.5]))
    assert warm_up_tracker(WorkerContext(cameras=[up], height_m=1.7)) is None


def test_warm_up_readies_the_gaits_kernel_too_in_a_fresh_process() -> None:
    """A fresh worker's first episode would otherwise compile the gait's leg relabelling (6.4 s
    on a fresh install, `gaitwatch bench`'s ``other_parts.result``), even where the warm-up
    draws nothing."""
    import subprocess
    import sys

    script = (
        "import numpy as np\n"
        "from gaitwatch.daemon.workers import WorkerContext, warm_up_tracker\n"
        "from gaitwatch.synth.scene_setups import side_view\n"
        "from gaitwatch.tracker.gait import legs\n"
        "cam = side_view()\n"
        "up = type(cam)(cam.name, cam.size, cam.K, cam.dist, np.zeros(3), np.array([0, 0, -1.5]))\n"
        "assert not legs._relabel.signatures\n"
        "warm_up_tracker(WorkerContext(cameras=[up], height_m=1.7))\n"
        "print(len(legs._relabel.signatures))\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    assert int(out.stdout.strip().splitlines()[-1]) >= 1
