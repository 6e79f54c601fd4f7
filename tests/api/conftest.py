"""A real uvicorn server on a free loopback port over a real SQLite file, driven by httpx."""

from __future__ import annotations

from collections.abc import Iterator
from datetime import datetime, time, timedelta
from typing import Any

import httpx
import numpy as np
import pytest
from api_helpers import DAYS, NOW, TODAY, TZ, Seeded, make_episode

from gaitwatch.api.app import create_app
from gaitwatch.api.server import ApiServer
from gaitwatch.api.token import load_or_create_token
from gaitwatch.storage import repository
from gaitwatch.storage.db import open_database
from gaitwatch.storage.reports import compute_nightly_report


@pytest.fixture(scope="session")
def seeded(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Seeded]:
    folder = tmp_path_factory.mktemp("api")
    path = folder / "gaitwatch.db"
    database = open_database(path)
    token = load_or_create_token(folder / "api-token")
    state = Seeded(database=database, path=path, token=token)
    rng = np.random.default_rng(20)
    today = TODAY
    with database.session(write=True) as session:
        # Two walks a day over three weeks, the speed falling 0.02 m/s a day.
        for d in range(DAYS - 1, -1, -1):
            day = today - timedelta(days=d)
            for hour in (8, 10):
                start = datetime.combine(day, time(hour, 30), tzinfo=TZ)
                episode = make_episode(rng, start, speed_mps=1.2 - 0.02 * (DAYS - 1 - d))
                state.ids.append(repository.record_episode(session=session, episode=episode))
        failed = make_episode(rng, datetime.combine(today, time(9, 45), tzinfo=TZ), status="failed")
        state.failed_id = repository.record_episode(session=session, episode=failed)
        state.report_day = today - timedelta(days=1)
        compute_nightly_report(session=session, day=state.report_day, tz=TZ)
    state.health = {
        "status": "ok",
        "version": "0.1.0",
        "cameras": [{"name": "hallway", "state": "running", "fps": 20.0}],
        "queue_depth": 1,
        "workers": 2,
    }
    yield state
    database.close()


@pytest.fixture(scope="session")
def server(seeded: Seeded) -> Iterator[ApiServer]:
    def health() -> dict[str, Any]:
        if seeded.health_fails:
            raise RuntimeError("capture process is gone")
        return seeded.health

    app = create_app(
        database=seeded.database, token=seeded.token, health=health, tz=TZ, clock=lambda: NOW
    )
    api = ApiServer(app, "127.0.0.1", 0)
    api.start()
    yield api
    api.stop()


@pytest.fixture(scope="session")
def client(server: ApiServer, seeded: Seeded) -> Iterator[httpx.Client]:
    with httpx.Client(
        base_url=server.url, headers={"Authorization": f"Bearer {seeded.token}"}, timeout=10
    ) as c:
        yield c


@pytest.fixture(scope="session")
def anonymous(server: ApiServer) -> Iterator[httpx.Client]:
    with httpx.Client(base_url=server.url, timeout=10) as c:
        yield c
