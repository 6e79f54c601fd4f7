"""``/metrics``: the Prometheus text format (parsed by prometheus_client's own parser),
behind the token, its counters moving as a real database writer stores episodes and as
the real uvicorn server answers requests."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from prometheus_client.parser import text_string_to_metric_families

from gaitwatch.api.app import create_app
from gaitwatch.api.server import ApiServer
from gaitwatch.daemon.workers import EpisodeResult
from gaitwatch.daemon.writer import ResultWriter
from gaitwatch.storage.db import open_database

TOKEN = "metrics-test-token-0123456789"


def samples(text: str) -> dict[tuple[str, tuple[tuple[str, str], ...]], float]:
    """Every sample of a scrape, keyed by name and sorted labels."""
    out = {}
    for family in text_string_to_metric_families(text):
        for s in family.samples:
            out[(s.name, tuple(sorted(s.labels.items())))] = s.value
    return out


@pytest.fixture
def box(tmp_path: Path) -> Iterator[tuple[httpx.Client, ResultWriter, dict[str, Any]]]:
    database = open_database(tmp_path / "gaitwatch.db")
    writer = ResultWriter(database)
    writer.start()
    camera = {"name": "hallway", "state": "running", "fps": 20.0, "frames": 0, "dropped": 0,
              "corrupt": 0, "reconnects": 0}  # fmt: skip
    pool = {"count": 2, "alive": 2, "busy": 0, "replaced": 0, "processing_s": 0.0,
            "processed_media_s": 0.0}  # fmt: skip

    def health() -> dict[str, Any]:
        return {
            "status": "ok", "version": "0.1.0", "cameras": [camera], "queue_depth": 0,
            "workers": pool["alive"], "worker_pool": pool, "storage": writer.status(),
        }  # fmt: skip

    server = ApiServer(create_app(database=database, token=TOKEN, health=health), "127.0.0.1", 0)
    server.start()
    client = httpx.Client(
        base_url=server.url, headers={"Authorization": f"Bearer {TOKEN}"}, timeout=10
    )
    try:
        yield client, writer, {"camera": camera, "pool": pool}
    finally:
        client.close()
        server.stop()
        writer.stop()
        database.close()


def _result(i: int, status: str, reason: str | None = None) -> EpisodeResult:
    start = 1_797_000_000.0 + 60.0 * i
    gait = {"speed_mps": 1.1, "steps": 6, "duration_s": 5.0} if status == "measured" else {}
    return EpisodeResult(i, "hallway", start, start + 5.0, status, reason, 0.8 if gait else None,
                         gait)  # fmt: skip


def test_metrics_need_the_token_and_parse(box: tuple[httpx.Client, ResultWriter, Any]) -> None:
    client, _, _ = box
    anonymous = httpx.get(client.base_url.join("/metrics"))
    assert anonymous.status_code == 401 and "gaitwatch_" not in anonymous.text
    response = client.get("/metrics")
    assert response.status_code == 200
    assert response.headers["content-type"].startswith("text/plain")
    s = samples(response.text)
    for status in ("measured", "too_short", "skipped", "failed", "interrupted"):
        assert s[("gaitwatch_episodes_total", (("status", status),))] == 0.0
    assert s[("gaitwatch_camera_state", (("camera", "hallway"), ("state", "running")))] == 1.0
    assert s[("gaitwatch_camera_state", (("camera", "hallway"), ("state", "error")))] == 0.0
    assert s[("gaitwatch_workers", (("state", "alive"),))] == 2.0
    assert s[("gaitwatch_database_write_failures_total", ())] == 0.0
    assert ("gaitwatch_processing_realtime_factor", ()) not in s  # nothing processed yet
    # the 401 above was counted under its route template
    assert s[("gaitwatch_api_requests_total", (("code", "401"), ("route", "/metrics")))] == 1.0


def test_counters_move_as_episodes_are_stored_and_requests_answered(
    box: tuple[httpx.Client, ResultWriter, dict[str, Any]],
) -> None:
    client, writer, state = box
    before = samples(client.get("/metrics").text)
    writer.put(_result(1, "measured"))
    writer.put(_result(2, "measured"))
    writer.put(_result(3, "too_short", "walk of 0.8 s, shorter than min_duration_s = 2"))
    state["camera"].update(frames=300, dropped=4, corrupt=1)
    state["pool"].update(replaced=1, processing_s=4.0, processed_media_s=10.0)
    for _ in range(3):
        assert client.get("/api/v1/episodes", params={"limit": 1}).status_code == 200
    assert client.get("/api/v1/episodes/999").status_code == 404
    deadline = time.monotonic() + 30  # generous: the test machine may be busy
    while time.monotonic() < deadline:
        after = samples(client.get("/metrics").text)
        if after[("gaitwatch_episodes_total", (("status", "too_short"),))] == 1.0:
            break
        time.sleep(0.05)
    measured = ("gaitwatch_episodes_total", (("status", "measured"),))
    assert before[measured] == 0.0 and after[measured] == 2.0
    assert after[("gaitwatch_episodes_total", (("status", "too_short"),))] == 1.0
    assert after[("gaitwatch_camera_frames_total", (("camera", "hallway"),))] == 300.0
    assert after[("gaitwatch_camera_frames_dropped_total", (("camera", "hallway"),))] == 4.0
    assert after[("gaitwatch_camera_frames_corrupt_total", (("camera", "hallway"),))] == 1.0
    assert after[("gaitwatch_worker_restarts_total", ())] == 1.0
    assert after[("gaitwatch_processing_realtime_factor", ())] == pytest.approx(0.4)
    route = (("code", "200"), ("route", "/api/v1/episodes"))
    assert after[("gaitwatch_api_requests_total", route)] == 3.0
    # an episode id is not a series of its own: the template is the label
    missing = (("code", "404"), ("route", "/api/v1/episodes/{episode_id}"))
    assert after[("gaitwatch_api_requests_total", missing)] == 1.0
    # the dashboard's page counts too, and an unknown path under one label
    assert client.get("/").status_code == 200 and client.get("/no/such/path").status_code == 404
    last = samples(client.get("/metrics").text)
    assert last[("gaitwatch_api_requests_total", (("code", "200"), ("route", "/")))] == 1.0
    assert last[("gaitwatch_api_requests_total", (("code", "404"), ("route", "unmatched")))] == 1.0


def test_a_failing_status_callback_still_serves_the_request_counts(tmp_path: Path) -> None:
    database = open_database(tmp_path / "gaitwatch.db")

    def broken() -> dict[str, Any]:
        raise RuntimeError("capture thread gone")

    server = ApiServer(create_app(database=database, token=TOKEN, health=broken), "127.0.0.1", 0)
    server.start()
    try:
        r = httpx.get(f"{server.url}/metrics", headers={"Authorization": f"Bearer {TOKEN}"})
    finally:
        server.stop()
        database.close()
    assert r.status_code == 200
    s = samples(r.text)
    assert s[("gaitwatch_health_ok", ())] == 0.0
    assert [v for (name, _), v in s.items() if name == "gaitwatch_build_info"] == [1.0]
