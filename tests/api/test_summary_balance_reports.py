"""``/api/v1/summary``, ``/api/v1/balance`` and ``/api/v1/reports/nightly``."""

from __future__ import annotations

import json
from datetime import date, datetime, timedelta

import httpx
import pytest
from api_helpers import DAYS, NOW, TODAY, Seeded

from gaitwatch.storage import repository
from gaitwatch.storage.models import MAIN_PARAMETERS


def test_summary_gives_daily_medians_and_the_trend(client: httpx.Client) -> None:
    body = client.get("/api/v1/summary", params={"days": 14}).json()
    today = TODAY
    assert body["to"] == today.isoformat()
    assert body["from"] == (today - timedelta(days=13)).isoformat()
    assert body["timezone"] == "Europe/Berlin"
    assert [d["date"] for d in body["days"]] == [
        (today - timedelta(days=13 - i)).isoformat() for i in range(14)
    ]
    last = body["days"][-1]
    assert last["episodes"] == 3 and last["measured"] == 2  # plus today's failed one
    assert list(last["medians"]) == list(MAIN_PARAMETERS)
    assert last["medians"]["speed_mps"] == pytest.approx(1.2 - 0.02 * (DAYS - 1))
    trend = body["trends"]["speed_mps"]
    assert trend["slope_per_week"] == pytest.approx(-0.14, abs=1e-6)
    assert trend["days"] == 14
    assert body["trends"]["stride_time_cv_pct"]["slope_per_week"] == pytest.approx(0.0)
    assert datetime.fromisoformat(body["as_of"]) == NOW
    assert body["as_of"].endswith("+01:00")


def test_summary_default_and_bad_days(client: httpx.Client) -> None:
    assert len(client.get("/api/v1/summary").json()["days"]) == 7
    for bad in ("0", "367", "week", "-1"):
        response = client.get("/api/v1/summary", params={"days": bad})
        assert response.status_code == 422, bad
        assert "query parameter 'days'" in response.json()["detail"]


def test_balance_has_components_thresholds_and_baseline(client: httpx.Client) -> None:
    body = client.get("/api/v1/balance").json()
    assert {"score", "level", "components", "thresholds", "baseline", "as_of"} <= set(body)
    assert body["enough_data"] is True and isinstance(body["score"], float)
    assert body["level"] in {"good", "moderate", "poor"}
    keys = {c["key"] for c in body["components"]}
    assert {"speed_mps", "stride_time_cv_pct"} <= keys
    speed = next(c for c in body["components"] if c["key"] == "speed_mps")
    assert speed["value"] == pytest.approx(1.2 - 0.02 * (DAYS - 4), abs=0.05)  # last 7 days
    assert body["recent"]["episodes"] == 14
    assert body["baseline_window"]["episodes"] == 2 * (DAYS - 7)
    assert body["baseline"]["speed_mps"] > speed["value"]
    assert datetime.fromisoformat(body["recent"]["to"]).utcoffset() is not None


def test_nightly_report_by_date_latest_and_errors(client: httpx.Client, seeded: Seeded) -> None:
    day: date = seeded.report_day
    response = client.get("/api/v1/reports/nightly", params={"date": day.isoformat()})
    assert response.status_code == 200
    body = response.json()
    with seeded.database.session() as session:
        stored = repository.get_nightly_report(session=session, day=day)
    assert stored is not None and body == json.loads(stored.report_json)
    assert body["date"] == day.isoformat() and body["episodes"]["measured"] == 2
    assert {f["code"] for f in body["flags"]} >= {"speed_trend_down"}
    assert all(set(f) == {"code", "severity", "message"} for f in body["flags"])
    assert client.get("/api/v1/reports/nightly").json() == body  # the latest

    missing = client.get("/api/v1/reports/nightly", params={"date": "2001-01-01"})
    assert missing.status_code == 404 and "2001-01-01" in missing.json()["detail"]
    for bad in ("2026-13-01", "yesterday", "2026-02-30"):
        response = client.get("/api/v1/reports/nightly", params={"date": bad})
        assert response.status_code == 422, bad
        assert "query parameter 'date'" in response.json()["detail"]


@pytest.mark.parametrize("route", ["/api/v1/reports/nightly", "/api/v1/reports/nightly/html"])
def test_a_day_is_only_yyyy_mm_dd(client: httpx.Client, route: str) -> None:
    # pydantic alone reads '0' as 1970-01-01 and 20261210 as a Unix time
    for bad in ("0", "20261210", "1.5", "2026-1-5", "yesterday"):
        response = client.get(route, params={"date": bad})
        assert response.status_code == 422, (route, bad)
        assert response.headers["content-type"] == "application/json"
        assert "YYYY-MM-DD" in response.json()["detail"], (route, bad)
