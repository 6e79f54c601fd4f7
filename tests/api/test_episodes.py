"""``/api/v1/episodes`` and ``/api/v1/episodes/{id}``: pages, filters, times, 422 and 404."""

from __future__ import annotations

import base64
from datetime import UTC, datetime, timedelta
from pathlib import Path

import httpx
import pytest
from api_helpers import TZ, Seeded

from gaitwatch.api.app import create_app
from gaitwatch.api.server import ApiServer
from gaitwatch.storage import repository
from gaitwatch.storage.db import open_database
from gaitwatch.storage.models import GAIT_KEYS
from gaitwatch.storage.schemas import EpisodeCreate


def test_cursor_pages_cover_every_episode_once_newest_first(
    client: httpx.Client, seeded: Seeded
) -> None:
    seen, cursor, pages = [], None, 0
    while True:
        params: dict[str, str | int] = {"limit": 7}
        if cursor:
            params["cursor"] = cursor
        body = client.get("/api/v1/episodes", params=params).json()
        pages += 1
        seen += body["items"]
        cursor = body["next_cursor"]
        if cursor is None:
            break
        assert len(body["items"]) == 7
    everything = [*seeded.ids, seeded.failed_id]
    assert sorted(item["id"] for item in seen) == sorted(everything)
    assert pages == -(-len(everything) // 7)
    starts = [datetime.fromisoformat(item["start"]) for item in seen]
    assert starts == sorted(starts, reverse=True)
    first = seen[0]
    assert set(first) == {"id", "camera", "start", "end", "status", "reason", "quality", "gait"}
    assert list(first["gait"]) == list(GAIT_KEYS)
    for item in seen:
        start = datetime.fromisoformat(item["start"])
        assert start.utcoffset() == start.astimezone(TZ).utcoffset()  # local offset given
        assert item["start"][-6] in "+-" and item["end"][-6] in "+-"
    failed = next(item for item in seen if item["id"] == seeded.failed_id)
    assert failed["status"] == "failed" and failed["reason"] == "synthetic failed"
    assert failed["gait"]["speed_mps"] is None


def test_since_and_until_filter_by_start(client: httpx.Client, seeded: Seeded) -> None:
    all_items = client.get("/api/v1/episodes", params={"limit": 500}).json()["items"]
    starts = sorted(datetime.fromisoformat(i["start"]) for i in all_items)
    since, until = starts[10], starts[20]
    body = client.get(
        "/api/v1/episodes",
        params={"since": since.isoformat(), "until": until.isoformat(), "limit": 500},
    ).json()
    got = sorted(datetime.fromisoformat(i["start"]) for i in body["items"])
    assert got == starts[10:20]
    # The same instants written in UTC ("Z") select the same episodes.
    utc = client.get(
        "/api/v1/episodes",
        params={
            "since": since.astimezone(UTC).isoformat().replace("+00:00", "Z"),
            "until": until.astimezone(UTC).isoformat(),
            "limit": 500,
        },
    ).json()
    assert len(utc["items"]) == 10


def test_years_before_1000_compare_as_times(client: httpx.Client) -> None:
    # stored times are zero-padded: year 999 sorts before 2026, so every episode is after it
    old = client.get(
        "/api/v1/episodes", params={"since": "0999-06-01T00:00:00Z", "limit": 500}
    ).json()
    every = client.get("/api/v1/episodes", params={"limit": 500}).json()
    assert len(old["items"]) == len(every["items"]) > 0
    none = client.get("/api/v1/episodes", params={"until": "0999-06-01T00:00:00Z"}).json()
    assert none["items"] == []


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"limit": 0}, "query parameter 'limit'"),
        ({"limit": 501}, "less than or equal to 500"),
        ({"limit": "ten"}, "valid integer"),
        ({"since": "2026-12-01T08:00:00"}, "timezone info"),
        ({"since": "yesterday"}, "query parameter 'since'"),
        ({"until": "2026-12-01 08:00:00 01:00"}, "query parameter 'until'"),
        ({"since": "2026-12-02T00:00:00Z", "until": "2026-12-01T00:00:00Z"}, "is before since"),
        ({"cursor": "not-a-cursor"}, "cursor is not valid"),
        ({"cursor": "MjAyNnxhYmM"}, "cursor is not valid"),
        # odd input that gave 500s or wrong answers (issue 19)
        ({"since": "0001-01-01T00:00:00+05:00"}, "outside the years 1-9999 in UTC"),
        ({"until": "9999-12-31T23:59:59-05:00"}, "outside the years 1-9999 in UTC"),
        ({"until": "0.5"}, "not an ISO 8601 date-time"),
        ({"sinse": "2026-12-01T08:00:00Z"}, "unknown query parameter(s) 'sinse'"),
        ({"since": "1700000000"}, "not an ISO 8601 date-time"),
        (
            {
                "cursor": base64.urlsafe_b64encode(
                    b"2026-12-01T08:30:00.000000Z|99999999999999999999999"
                ).decode()
            },
            "cursor is not valid",
        ),
    ],
)
def test_bad_list_parameters_get_422_with_a_message(
    client: httpx.Client, params: dict, message: str
) -> None:
    response = client.get("/api/v1/episodes", params=params)
    assert response.status_code == 422
    detail = response.json()["detail"]
    assert isinstance(detail, str) and message in detail


def test_episode_detail_has_steps_and_strides(client: httpx.Client, seeded: Seeded) -> None:
    episode_id = seeded.ids[0]
    body = client.get(f"/api/v1/episodes/{episode_id}").json()
    assert body["id"] == episode_id and body["status"] == "measured"
    assert len(body["steps"]) == body["gait"]["steps"] == 8
    assert len(body["strides"]) == body["gait"]["strides"] == 6
    assert [s["seq"] for s in body["steps"]] == list(range(8))
    assert body["steps"][0]["side"] == "L" and body["steps"][0]["length_m"] > 0.5
    assert body["strides"][0]["time_s"] == pytest.approx(2 * body["steps"][0]["time_s"])
    assert body["strides"][0]["bout"] == 0 and 50 < body["strides"][0]["knee_rom_deg"] < 60


def test_unknown_and_bad_episode_ids(client: httpx.Client) -> None:
    missing = client.get("/api/v1/episodes/999999")
    assert missing.status_code == 404
    assert "no episode 999999" in missing.json()["detail"]
    for bad in ("abc", "0", "-3", str(2**70)):
        response = client.get(f"/api/v1/episodes/{bad}")
        assert response.status_code == 422, bad
        assert "path parameter 'episode_id'" in response.json()["detail"]


def test_status_filter_selects_episodes_of_the_statuses_asked(
    client: httpx.Client, seeded: Seeded
) -> None:
    failed = client.get("/api/v1/episodes", params={"status": "failed"}).json()
    assert [i["id"] for i in failed["items"]] == [seeded.failed_id]
    both = client.get(
        "/api/v1/episodes", params=[("status", "failed"), ("status", "measured"), ("limit", 500)]
    ).json()
    assert sorted(i["id"] for i in both["items"]) == sorted([*seeded.ids, seeded.failed_id])
    none = client.get("/api/v1/episodes", params={"status": "unmeasurable"}).json()
    assert none == {"items": [], "next_cursor": None}
    bad = client.get("/api/v1/episodes", params={"status": "lost"})
    assert bad.status_code == 422 and "unmeasurable" in bad.text  # the accepted ones named


def test_an_unmeasurable_walk_is_served_with_its_reason(tmp_path: Path) -> None:
    database = open_database(tmp_path / "g.db")
    start = datetime(2026, 12, 1, 9, 30, tzinfo=UTC)
    with database.session(write=True) as session:
        row = repository.record_episode(
            session=session,
            episode=EpisodeCreate(
                camera="hallway", start=start, end=start + timedelta(seconds=7),
                status="unmeasurable", reason="person lost: tracked in 12 of 140 frames",
                gait={"duration_s": 7.0, "quality": 0.2},
            ),
        )  # fmt: skip
    api = ApiServer(
        create_app(database=database, token="t" * 32, health=dict, tz=TZ), "127.0.0.1", 0
    )
    api.start()
    try:
        headers = {"Authorization": "Bearer " + "t" * 32}
        item = httpx.get(f"{api.url}/api/v1/episodes/{row}", headers=headers).json()
        listed = httpx.get(
            f"{api.url}/api/v1/episodes", params={"status": "unmeasurable"}, headers=headers
        ).json()["items"]
    finally:
        api.stop()
        database.close()
    assert item["status"] == "unmeasurable"
    assert item["reason"] == "person lost: tracked in 12 of 140 frames"
    assert item["gait"]["duration_s"] == 7.0 and item["quality"] == 0.2
    assert item["gait"]["cadence_spm"] is None
    assert [i["id"] for i in listed] == [row]
