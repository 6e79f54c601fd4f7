"""The cached routes (``/summary``, ``/balance``, ``/trends``, ``/episodes``): answers follow
every write, and the requests that miss at once share one computation."""

from __future__ import annotations

import asyncio
import multiprocessing as mp
import threading
from collections.abc import Iterator
from datetime import datetime, time
from pathlib import Path

import httpx
import numpy as np
import pytest
from api_helpers import NOW, TODAY, TZ, make_episode
from fastapi import HTTPException

from gaitwatch.api.app import create_app
from gaitwatch.api.cache import ResponseCache
from gaitwatch.api.server import ApiServer
from gaitwatch.storage import repository
from gaitwatch.storage.db import open_database

TOKEN = "cache-test-token-0123456789"


def _record_walk(path: str, hour: int) -> None:
    """In another process, as the daemon's writer would: one measured walk of today."""
    database = open_database(Path(path))
    with database.session(write=True) as session:
        start = datetime.combine(TODAY, time(hour, 0), tzinfo=TZ)
        repository.record_episode(
            session=session, episode=make_episode(np.random.default_rng(hour), start)
        )
    database.close()


def _write_in_child(path: Path, hour: int) -> None:
    proc = mp.get_context("spawn").Process(target=_record_walk, args=(str(path), hour))
    proc.start()
    proc.join(60)
    assert proc.exitcode == 0


@pytest.fixture()
def api(tmp_path: Path) -> Iterator[tuple[httpx.Client, Path]]:
    path = tmp_path / "gaitwatch.db"
    _record_walk(str(path), 8)
    database = open_database(path)
    app = create_app(database=database, token=TOKEN, health=dict, tz=TZ, clock=lambda: NOW)
    with (
        ApiServer(app, "127.0.0.1", 0) as server,
        httpx.Client(
            base_url=server.url, headers={"Authorization": f"Bearer {TOKEN}"}, timeout=10
        ) as client,
    ):
        yield client, path
    database.close()


def test_cached_answers_change_when_another_process_writes(
    api: tuple[httpx.Client, Path],
) -> None:
    client, path = api
    routes = (
        "/api/v1/summary",
        "/api/v1/balance",
        "/api/v1/trends",
        "/api/v1/episodes",
        "/api/v1/episodes/1",
    )
    before = {r: client.get(r) for r in routes}
    assert all(res.status_code == 200 for res in before.values())
    # asked again with nothing written: the very same bytes
    assert all(client.get(r).content == before[r].content for r in routes)
    assert before["/api/v1/summary"].json()["days"][-1]["episodes"] == 1
    assert before["/api/v1/balance"].json()["recent"]["episodes"] == 1
    assert before["/api/v1/trends"].json()["episodes"] == 1
    assert [e["id"] for e in before["/api/v1/episodes"].json()["items"]] == [1]
    assert client.get("/api/v1/episodes/2").status_code == 404  # a miss is not kept either

    _write_in_child(path, 9)

    assert client.get(routes[0]).json()["days"][-1]["episodes"] == 2
    assert client.get(routes[1]).json()["recent"]["episodes"] == 2
    assert client.get(routes[2]).json()["episodes"] == 2
    assert [e["id"] for e in client.get(routes[3]).json()["items"]] == [2, 1]
    assert client.get(routes[4]).content == before[routes[4]].content
    assert client.get("/api/v1/episodes/2").json()["id"] == 2


def test_misses_at_once_share_one_computation(tmp_path: Path) -> None:
    path = tmp_path / "gaitwatch.db"
    _record_walk(str(path), 8)
    cache = ResponseCache(path)
    calls: list[int] = []
    release = threading.Event()

    def compute() -> bytes:
        calls.append(1)
        assert release.wait(30), "the test never released the computation"
        return f"answer {len(calls)}".encode()

    async def ask(n: int) -> list[bytes]:
        tasks = [asyncio.ensure_future(cache.answer("k", compute)) for _ in range(n)]
        await asyncio.sleep(0)  # each task runs to its first await: all are waiting now
        release.set()
        return await asyncio.gather(*tasks)

    assert asyncio.run(ask(10)) == [b"answer 1"] * 10
    assert calls == [1]
    # kept: the next request computes nothing
    assert asyncio.run(cache.answer("k", compute)) == b"answer 1" and len(calls) == 1
    # a write: the next answer is computed again from the new data
    _write_in_child(path, 9)
    assert asyncio.run(cache.answer("k", compute)) == b"answer 2"
    cache.close()


def test_a_failed_computation_reaches_every_waiter_and_is_not_kept(tmp_path: Path) -> None:
    path = tmp_path / "gaitwatch.db"
    _record_walk(str(path), 8)
    cache = ResponseCache(path)
    calls: list[int] = []
    release = threading.Event()

    def failing() -> bytes:
        calls.append(1)
        assert release.wait(30)
        raise HTTPException(503, detail="the balance indicator is not installed")

    async def ask(n: int) -> list[BaseException | bytes]:
        tasks = [asyncio.ensure_future(cache.answer("b", failing)) for _ in range(n)]
        await asyncio.sleep(0)
        release.set()
        return await asyncio.gather(*tasks, return_exceptions=True)

    out = asyncio.run(ask(5))
    assert len(calls) == 1
    assert all(isinstance(e, HTTPException) and e.status_code == 503 for e in out)
    assert asyncio.run(cache.answer("b", lambda: b"now it works")) == b"now it works"
    cache.close()
