"""The uvicorn server (loopback only unless allowed, free port, clean stop), the token file,
and readers on the API while the daemon's writer writes."""

from __future__ import annotations

import logging
import threading
from datetime import UTC, datetime, timedelta
from pathlib import Path

import httpx
import numpy as np
import pytest
from api_helpers import make_episode

from gaitwatch.api.app import create_app
from gaitwatch.api.server import ApiServer
from gaitwatch.api.token import load_or_create_token
from gaitwatch.storage import repository
from gaitwatch.storage.db import open_database

HEALTH = {"status": "ok", "version": "t", "cameras": [], "queue_depth": 0, "workers": 1}


def test_token_file_is_created_private_and_reused(tmp_path: Path) -> None:
    path = tmp_path / "api-token"
    token = load_or_create_token(path)
    assert path.stat().st_mode & 0o777 == 0o600
    assert len(token) == 43 and token.isascii()
    assert load_or_create_token(path) == token
    assert load_or_create_token(tmp_path / "other") != token
    path.chmod(0o644)
    assert load_or_create_token(path) == token
    assert path.stat().st_mode & 0o777 == 0o600


def test_unusable_token_files_are_clear_errors(tmp_path: Path) -> None:
    empty = tmp_path / "empty"
    empty.write_text("\n")
    with pytest.raises(ValueError, match="holds no usable token"):
        load_or_create_token(empty)
    with pytest.raises(FileNotFoundError, match="folder .* does not exist"):
        load_or_create_token(tmp_path / "absent" / "api-token")


@pytest.mark.parametrize("host", ["0.0.0.0", "192.168.1.10", "::", "gaitwatch.example"])
def test_non_loopback_hosts_are_refused_unless_allowed(
    tmp_path: Path, host: str, caplog: pytest.LogCaptureFixture
) -> None:
    database = open_database(tmp_path / "g.db")
    app = create_app(database=database, token="t" * 20, health=lambda: HEALTH)
    with pytest.raises(ValueError, match="not a loopback address.*allow_remote"):
        ApiServer(app, host, 0)
    with caplog.at_level(logging.WARNING, logger="gaitwatch.api.server"):
        ApiServer(app, host, 0, allow_remote=True)
    assert any("not loopback" in r.getMessage() for r in caplog.records)
    database.close()


def test_server_picks_a_free_port_and_stops(tmp_path: Path) -> None:
    database = open_database(tmp_path / "g.db")
    app = create_app(database=database, token="t" * 20, health=lambda: HEALTH)
    server = ApiServer(app, "127.0.0.1", 0)
    server.start()
    try:
        assert server.port > 0 and server.url == f"http://127.0.0.1:{server.port}"
        assert httpx.get(f"{server.url}/health").json()["version"] == "t"
        taken = ApiServer(app, "127.0.0.1", server.port)
        with pytest.raises(OSError, match="cannot listen on 127.0.0.1"):
            taken.start()
    finally:
        server.stop()
    with pytest.raises(httpx.ConnectError):
        httpx.get(f"{server.url}/health")
    with pytest.raises(ValueError, match="at least 16 characters"):
        create_app(database=database, token="short", health=lambda: HEALTH)
    database.close()


def test_api_readers_while_a_writer_records_episodes(tmp_path: Path) -> None:
    path = tmp_path / "g.db"
    writer_db = open_database(path)
    reader_db = open_database(path)  # the API's own handle, as in the daemon
    token = "r" * 32
    app = create_app(database=reader_db, token=token, health=lambda: HEALTH, tz=UTC)
    rng = np.random.default_rng(30)
    start = datetime(2026, 12, 1, 9, 0, tzinfo=UTC)
    n = 40
    done = threading.Event()
    failures: list[str] = []

    def write() -> None:
        try:
            for i in range(n):
                with writer_db.session(write=True) as session:
                    episode = make_episode(rng, start + timedelta(minutes=i), n_steps=6 + i % 4)
                    repository.record_episode(session=session, episode=episode)
        finally:
            done.set()

    def read(url: str) -> None:
        headers = {"Authorization": f"Bearer {token}"}
        with httpx.Client(base_url=url, headers=headers, timeout=30) as client:
            while True:
                finished = done.is_set()
                page = client.get("/api/v1/episodes", params={"limit": 3})
                if page.status_code != 200:
                    failures.append(f"list {page.status_code} {page.text}")
                    return
                for item in page.json()["items"]:
                    detail = client.get(f"/api/v1/episodes/{item['id']}").json()
                    if len(detail["steps"]) != detail["gait"]["steps"]:
                        failures.append(f"episode {item['id']} is incomplete")
                if finished:
                    return

    with ApiServer(app, "127.0.0.1", 0) as server:
        readers = [threading.Thread(target=read, args=(server.url,)) for _ in range(3)]
        for t in readers:
            t.start()
        writer = threading.Thread(target=write)
        writer.start()
        writer.join(timeout=120)
        for t in readers:
            t.join(timeout=120)
        with httpx.Client(base_url=server.url, headers={"Authorization": f"Bearer {token}"}) as c:
            total = len(c.get("/api/v1/episodes", params={"limit": 500}).json()["items"])
    assert failures == []
    assert total == n
    writer_db.close()
    reader_db.close()


def test_token_path_that_is_a_link_or_a_folder_is_refused_untouched(tmp_path: Path) -> None:
    target = tmp_path / "elsewhere"
    target.write_text("a" * 43 + "\n")
    target.chmod(0o644)
    link = tmp_path / "api-token"
    link.symlink_to(target)
    with pytest.raises(ValueError, match="symbolic link"):
        load_or_create_token(link)
    assert target.stat().st_mode & 0o777 == 0o644
    folder = tmp_path / "tokens"
    folder.mkdir(mode=0o755)
    with pytest.raises(ValueError, match="not a regular file"):
        load_or_create_token(folder)
    assert folder.stat().st_mode & 0o777 == 0o755
