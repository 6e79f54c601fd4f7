"""Bearer token on every /api/ route (401 otherwise); /health open and free of gait data."""

from __future__ import annotations

import httpx
import pytest
from api_helpers import Seeded

from gaitwatch.storage.models import GAIT_KEYS

API_ROUTES = [
    "/api/v1/episodes",
    "/api/v1/episodes/1",
    "/api/v1/summary?days=7",
    "/api/v1/balance",
    "/api/v1/reports/nightly",
]


@pytest.mark.parametrize("route", API_ROUTES)
def test_api_routes_need_the_token(
    route: str, anonymous: httpx.Client, client: httpx.Client, seeded: Seeded
) -> None:
    missing = anonymous.get(route)
    assert missing.status_code == 401
    assert missing.headers["www-authenticate"] == "Bearer"
    assert "bearer token" in missing.json()["detail"]
    wrong = anonymous.get(route, headers={"Authorization": f"Bearer {seeded.token[:-1]}x"})
    assert wrong.status_code == 401
    basic = anonymous.get(route, headers={"Authorization": f"Basic {seeded.token}"})
    assert basic.status_code == 401
    assert client.get(route).status_code == 200


def test_health_is_open_and_reveals_no_gait_data(anonymous: httpx.Client, seeded: Seeded) -> None:
    seeded.health = {**seeded.health, "speed_mps": 1.2, "last_episode": {"speed_mps": 1.2}}
    response = anonymous.get("/health")
    assert response.status_code == 200
    body = response.json()
    assert body == {
        "status": "ok",
        "version": "0.1.0",
        "cameras": [
            {
                "name": "hallway", "state": "running", "fps": 20.0, "frames": 0, "dropped": 0,
                "corrupt": 0, "truncated": 0, "reconnects": 0, "error": None, "calibration": None,
            }
        ],
        "queue_depth": 1,
        "workers": 2,
        "problems": [],
        "frames_processed": 0,
        "frames_unpaired": 0,
    }  # fmt: skip
    assert not any(key in response.text for key in GAIT_KEYS)


def test_health_degraded_when_the_daemon_cannot_say(
    anonymous: httpx.Client, seeded: Seeded
) -> None:
    seeded.health_fails = True
    try:
        response = anonymous.get("/health")
    finally:
        seeded.health_fails = False
    assert response.status_code == 503
    assert response.json()["status"] == "degraded"


def test_openapi_lists_every_route_and_no_binary(
    anonymous: httpx.Client, client: httpx.Client
) -> None:
    assert anonymous.get("/openapi.json").status_code == 401  # the API's map: behind the token
    for page in ("/docs", "/redoc"):
        assert client.get(page).status_code == 404
    response = client.get("/openapi.json")
    assert response.status_code == 200
    spec = response.json()
    assert set(spec["paths"]) == {
        "/health",
        "/api/v1/episodes",
        "/api/v1/episodes/{episode_id}",
        "/api/v1/summary",
        "/api/v1/balance",
        "/api/v1/reports/nightly",
        "/api/v1/reports/nightly/html",
        "/api/v1/trends",
        "/metrics",
    }
    assert '"binary"' not in response.text and "image/" not in response.text
    assert spec["components"]["securitySchemes"]["HTTPBearer"]["scheme"] == "bearer"


def test_a_host_that_is_not_loopback_is_refused(
    client: httpx.Client, anonymous: httpx.Client
) -> None:
    # a page whose own name was rebound to 127.0.0.1 (DNS rebinding) sends that name
    for host in ("evil.example", "evil.example:8765", "192.168.1.20:8765"):
        refused = client.get("/api/v1/episodes", headers={"Host": host})
        assert refused.status_code == 400 and "is not this API's" in refused.json()["detail"]
        assert anonymous.get("/health", headers={"Host": host}).status_code == 400
    port = client.base_url.port
    for host in (f"127.0.0.1:{port}", f"localhost:{port}", "localhost", f"[::1]:{port}"):
        assert client.get("/api/v1/episodes", headers={"Host": host}).status_code == 200
