"""``/metrics`` of the real daemon on a rendered walk: real capture, a real worker process
tracking the episode, the real writer and SQLite; the counters move from zero as the walk
is read, measured and stored."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import httpx
import pytest
from daemon_scene import write_walk_video
from prometheus_client.parser import text_string_to_metric_families

from gaitwatch.daemon.app import Daemon
from gaitwatch.daemon.config import load_config

pytestmark = pytest.mark.slow

SECONDS, FPS = 5.0, 20.0


def _scrape(url: str, token: str) -> dict[tuple[str, tuple[tuple[str, str], ...]], float]:
    r = httpx.get(f"{url}/metrics", headers={"Authorization": f"Bearer {token}"}, timeout=10)
    assert r.status_code == 200
    return {
        (s.name, tuple(sorted(s.labels.items()))): s.value
        for family in text_string_to_metric_families(r.text)
        for s in family.samples
    }


def test_daemon_counters_move_as_a_walk_is_processed(tmp_path: Path) -> None:
    video, calib, _ = write_walk_video(tmp_path, seconds=SECONDS, fps=FPS, name="walk", seed=1)
    state = tmp_path / "state"
    config = tmp_path / "config.toml"
    # pace = true: the file plays in real time, so the first scrape surely precedes the walk
    config.write_text(f"""
[person]
height_m = 1.72

[[cameras]]
name = "hallway"
source = "{video}"
calibration = "{calib}"
pace = true

[storage]
database = "{state / "gaitwatch.db"}"

[api]
port = 0
token_file = "{state / "api-token"}"

[workers.tracker]
M = 9
init_refine_iterations = 2
""")
    daemon = Daemon(load_config(config))
    daemon.start()
    try:
        token = (state / "api-token").read_text().strip()
        url = daemon.api.url
        assert httpx.get(f"{url}/metrics").status_code == 401
        before = _scrape(url, token)
        assert daemon.wait_idle(240), daemon.health()
        after = _scrape(url, token)
    finally:
        daemon.stop()
    # every episode stored is counted under its status, as the database has it (a 9-particle
    # track on a busy machine may come out measured or unmeasurable: either is processed)
    con = sqlite3.connect(f"file:{state / 'gaitwatch.db'}?mode=ro", uri=True)
    try:
        stored = dict(con.execute("SELECT status, count(*) FROM episodes GROUP BY status"))
    finally:
        con.close()
    counted = {
        dict(labels)["status"]: value
        for (name, labels), value in after.items()
        if name == "gaitwatch_episodes_total" and value > 0
    }
    assert sum(v for (n, _), v in before.items() if n == "gaitwatch_episodes_total") == 0.0
    assert stored and counted == {k: float(v) for k, v in stored.items()}
    cam = (("camera", "hallway"),)
    assert before[("gaitwatch_camera_frames_total", cam)] < SECONDS * FPS
    assert after[("gaitwatch_camera_frames_total", cam)] == SECONDS * FPS
    assert after[("gaitwatch_camera_frames_corrupt_total", cam)] == 0.0
    ended = (("camera", "hallway"), ("state", "ended"))
    assert before[("gaitwatch_camera_state", ended)] == 0.0
    assert after[("gaitwatch_camera_state", ended)] == 1.0
    assert before[("gaitwatch_processing_seconds_total", ())] == 0.0
    assert after[("gaitwatch_processing_seconds_total", ())] > 0.0
    # the episodes the workers processed cover part of the 5 s walk
    assert 0.0 < after[("gaitwatch_processed_media_seconds_total", ())] <= SECONDS
    rtf = after[("gaitwatch_processing_realtime_factor", ())]
    assert rtf == pytest.approx(
        after[("gaitwatch_processing_seconds_total", ())]
        / after[("gaitwatch_processed_media_seconds_total", ())]
    )
    assert after[("gaitwatch_worker_restarts_total", ())] == 0.0
    assert after[("gaitwatch_database_write_failures_total", ())] == 0.0
    assert after[("gaitwatch_queue_depth", ())] == 0.0
    scrapes = (("code", "200"), ("route", "/metrics"))
    assert after[("gaitwatch_api_requests_total", scrapes)] == 1.0  # the first scrape
