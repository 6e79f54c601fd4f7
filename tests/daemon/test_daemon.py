"""The real daemon on real video files: real worker processes, real SQLite, real HTTP.

These are the end-to-end checks of the issue: episodes where the person walks
and none in an empty room, a file that ends shown as 'ended', a source that
errors, a worker killed mid-episode, SIGTERM mid-episode with nothing
half-written, and privacy (only the database and the token are written; the
database holds no blob).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import sqlite3
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timedelta
from pathlib import Path
from zoneinfo import ZoneInfo

import httpx
import pytest
from daemon_scene import write_walk_video, write_walk_videos

from gaitwatch.daemon.app import Daemon
from gaitwatch.daemon.config import load_config
from gaitwatch.storage.db import open_database
from gaitwatch.storage.repository import record_episode
from gaitwatch.storage.schemas import EpisodeCreate
from gaitwatch.synth.scene_setups import two_views

pytestmark = pytest.mark.slow

REPO_ROOT = Path(__file__).resolve().parents[2]
# small particle set: a short episode tracks in about a second once numba is compiled
FAST_TRACKER = ""  # the shipped tracker
DB_FILES = {"gaitwatch.db", "gaitwatch.db-wal", "gaitwatch.db-shm", "api-token"}


@pytest.fixture(scope="module")
def scenes(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("scenes")
    write_walk_video(d, seconds=5.0, name="walk", seed=1)
    write_walk_video(d, seconds=3.0, name="empty", walker=False, seed=2)
    return d


def _config(
    tmp: Path, scenes: Path, video: str = "walk.avi", *, extra: str = "", pace: bool = False
) -> Path:
    state = tmp / "state"
    text = f"""
[person]
height_m = 1.72

[[cameras]]
name = "hallway"
source = "{scenes / video}"
calibration = "{scenes / "walk-calib.toml"}"
pace = {"true" if pace else "false"}

[storage]
database = "{state / "gaitwatch.db"}"

[api]
port = 0
token_file = "{state / "api-token"}"

{extra}
"""
    p = tmp / "config.toml"
    p.write_text(text)
    return p


def _rows(db: Path, sql: str) -> list[tuple]:
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    try:
        return con.execute(sql).fetchall()
    finally:
        con.close()


def _files(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*") if p.is_file()}


def _assert_no_blob(db: Path) -> None:
    tables = [r[0] for r in _rows(db, "SELECT name FROM sqlite_master WHERE type='table'")]
    assert "episodes" in tables
    for t in tables:
        cols = _rows(db, f"PRAGMA table_info({t})")
        assert not any("BLOB" in (c[2] or "").upper() for c in cols), t
        for c in cols:
            (n,) = _rows(db, f'SELECT count(*) FROM "{t}" WHERE typeof("{c[1]}") = \'blob\'')[0]
            assert n == 0, f"{t}.{c[1]} holds a blob"


def test_walk_measured_stored_served_and_nothing_else_written(
    scenes: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    private_tmp = tmp_path / "tmp"
    private_tmp.mkdir()
    monkeypatch.setenv("TMPDIR", str(private_tmp))  # workers inherit it
    monkeypatch.setattr(tempfile, "tempdir", str(private_tmp))
    before = _files(scenes)
    daemon = Daemon(load_config(_config(tmp_path, scenes, extra=FAST_TRACKER)))
    daemon.start()
    try:
        assert daemon.wait_idle(240), daemon.health()
        url = daemon.api.url
        health = httpx.get(f"{url}/health").json()
        assert health["cameras"][0]["state"] == "ended"
        assert health["cameras"][0]["fps"] == pytest.approx(20.0)
        assert health["status"] == "ok" and health["workers"] == 1 and health["queue_depth"] == 0
        assert "speed_mps" not in str(health)
        assert httpx.get(f"{url}/api/v1/episodes").status_code == 401
        token = (tmp_path / "state" / "api-token").read_text().strip()
        page = httpx.get(
            f"{url}/api/v1/episodes", headers={"Authorization": f"Bearer {token}"}
        ).json()
    finally:
        daemon.stop()
    (item,) = page["items"]
    assert item["status"] == "measured" and item["camera"] == "hallway", item["reason"]
    gait = item["gait"]
    # the walker is normative_walk at 1.2 m/s; a 9-particle track is rough but not wild
    assert 0.8 < gait["speed_mps"] < 1.6
    assert gait["steps"] >= 2 and 0.0 < gait["quality"] <= 1.0
    db = tmp_path / "state" / "gaitwatch.db"
    assert _rows(db, "SELECT count(*) FROM steps")[0][0] >= 2
    # privacy: the daemon wrote the database and the token, nothing else, anywhere
    assert _files(tmp_path / "state") <= DB_FILES and "api-token" in _files(tmp_path / "state")
    assert _files(private_tmp) == set()
    assert _files(scenes) == before
    assert (os.stat(tmp_path / "state" / "api-token").st_mode & 0o777) == 0o600
    _assert_no_blob(db)


def test_empty_room_gives_no_episode_and_missed_reports_are_caught_up(
    scenes: Path, tmp_path: Path
) -> None:
    cfg = load_config(
        _config(tmp_path, scenes, "empty.avi", extra='[reports]\ntimezone = "Europe/Paris"\n')
    )
    # the database already holds a walk of two days ago, whose nightly reports never ran
    tz = ZoneInfo("Europe/Paris")
    two_days_ago = datetime.now(tz).replace(hour=10, minute=0) - timedelta(days=2)
    (tmp_path / "state").mkdir()
    db = open_database(tmp_path / "state" / "gaitwatch.db")
    with db.session(write=True) as session:
        record_episode(
            session=session,
            episode=EpisodeCreate(
                camera="hallway", start=two_days_ago, end=two_days_ago + timedelta(seconds=5),
                status="measured", gait={"speed_mps": 1.1, "steps": 6},
            ),
        )  # fmt: skip
    db.close()
    daemon = Daemon(cfg)
    daemon.start()
    try:
        assert daemon.wait_idle(120)
        h = daemon.health()
        assert h["cameras"][0]["state"] == "ended" and h["frames_processed"] == 60
        assert h["episodes_seen"] == 0
    finally:
        daemon.stop()
    dbf = tmp_path / "state" / "gaitwatch.db"
    assert _rows(dbf, "SELECT count(*) FROM episodes") == [(1,)]
    days = [r[0] for r in _rows(dbf, "SELECT day FROM nightly_reports ORDER BY day")]
    first = two_days_ago.date()
    assert days == [str(first), str(first + timedelta(days=1))]  # up to yesterday


def test_source_that_errors_is_reported_and_the_api_stays_up(scenes: Path, tmp_path: Path) -> None:
    daemon = Daemon(load_config(_config(tmp_path, scenes, "missing.avi")))
    daemon.start()
    try:
        deadline = time.monotonic() + 30
        while daemon.captures[0].state != "error" and time.monotonic() < deadline:
            time.sleep(0.05)
        health = httpx.get(f"{daemon.api.url}/health").json()
        assert health["status"] == "degraded"
        assert health["cameras"][0]["state"] == "error"
    finally:
        daemon.stop()


def test_worker_killed_mid_episode_is_recorded_failed_and_daemon_goes_on(
    scenes: Path, tmp_path: Path
) -> None:
    # the paper's 6561 particles: slow enough that the worker is surely busy when killed
    daemon = Daemon(load_config(_config(tmp_path, scenes)))
    daemon.start()
    try:
        deadline = time.monotonic() + 60
        while not daemon.pool.busy_pids() and time.monotonic() < deadline:
            time.sleep(0.02)
        (pid,) = daemon.pool.busy_pids()
        os.kill(pid, signal.SIGKILL)
        assert daemon.wait_idle(60)
        deadline = time.monotonic() + 60
        while daemon.health()["workers"] < 1 and time.monotonic() < deadline:
            time.sleep(0.05)
        h = daemon.health()
        assert h["workers"] == 1 and h["worker_pool"]["replaced"] == 1 and h["status"] == "ok"
    finally:
        daemon.stop()
    rows = _rows(tmp_path / "state" / "gaitwatch.db", "SELECT status, reason FROM episodes")
    assert rows == [("failed", "worker process died (exit code -9)")]


def test_sigterm_mid_episode_exits_0_with_nothing_half_written(
    scenes: Path, tmp_path: Path
) -> None:
    cfg = _config(
        tmp_path,
        scenes,
        pace=True,
        # SIGTERM comes right after the start: the part walked so far counts, and nothing
        # may finish (stop_timeout_s = 0), so the episode must be recorded interrupted
        extra="[episodes]\nmin_duration_s = 0.1\n[workers]\nstop_timeout_s = 0\n" + FAST_TRACKER,
    )
    sd_dir = Path(tempfile.mkdtemp(prefix="gw-sd-", dir="/tmp"))  # AF_UNIX paths are short
    sd = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sd.bind(str(sd_dir / "notify"))
    env = {**os.environ, "NOTIFY_SOCKET": str(sd_dir / "notify"), "WATCHDOG_USEC": "2000000"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "gaitwatch.daemon", "run", "--config", str(cfg)],
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
        env=env,
    )
    log: list[str] = []
    try:
        assert proc.stderr is not None
        for line in proc.stderr:
            log.append(line)
            if "episode started" in line:
                break
        else:
            pytest.fail("no episode started:\n" + "".join(log))
        proc.send_signal(signal.SIGTERM)
        rest, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    log.append(rest)
    assert proc.returncode == 0, "".join(log)
    sd.setblocking(False)
    notes = []
    while True:
        try:
            notes.append(sd.recv(4096).decode())
        except BlockingIOError:
            break
    sd.close()
    shutil.rmtree(sd_dir)
    assert notes[0].startswith("READY=1\nSTATUS=hallway")
    assert notes[-1] == "STOPPING=1"
    # closed cleanly: SQLite removed its WAL; only the database and the token remain
    assert _files(tmp_path / "state") == {"gaitwatch.db", "api-token"}
    db = tmp_path / "state" / "gaitwatch.db"
    assert _rows(db, "PRAGMA integrity_check") == [("ok",)]
    rows = _rows(db, "SELECT status, reason FROM episodes")
    assert rows == [("interrupted", "the daemon stopped before it was measured")]
    assert _rows(db, "SELECT count(*) FROM steps") == [(0,)]


def test_two_synchronised_cameras_are_paired_and_tracked_together(tmp_path: Path) -> None:
    cams = two_views((320, 240))
    videos, calib = write_walk_videos(tmp_path, cams, seconds=4.0, start_x=-2.8, seed=3)
    state = tmp_path / "state"
    camera_tables = "".join(
        f'[[cameras]]\nname = "{c.name}"\nsource = "{v}"\ncalibration = "{calib}"\n'
        f'calibration_table = "{c.table}"\npace = false\n\n'
        for c, v in zip(cams, videos, strict=True)
    )
    cfg = tmp_path / "config.toml"
    cfg.write_text(
        camera_tables + f'[storage]\ndatabase = "{state / "g.db"}"\n'
        f"[api]\nenabled = false\n" + FAST_TRACKER
    )
    daemon = Daemon(load_config(cfg))
    daemon.start()
    try:
        assert daemon.wait_idle(240), daemon.health()
        h = daemon.health()
    finally:
        daemon.stop()
    assert [c["state"] for c in h["cameras"]] == ["ended", "ended"]
    assert h["frames_processed"] == 80  # every frame of one camera paired with the other's
    rows = _rows(state / "g.db", "SELECT camera_id, status, quality FROM episodes")
    # the gait accuracy of two oblique views is the tracker's business (tests/tracker);
    # here: one episode from the pair, tracked and stored
    assert len(rows) == 1 and rows[0][1] == "measured" and rows[0][2] > 0, rows
    (name,) = _rows(state / "g.db", "SELECT name FROM cameras")[0]
    assert name == "front"  # an episode of several cameras is filed under the first


def _cpu_ticks(pid: int) -> int | None:
    """utime + stime of a live process, None once it is gone (or a zombie)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (FileNotFoundError, ProcessLookupError):
        return None
    if fields[0] in ("Z", "X"):
        return None
    return int(fields[11]) + int(fields[12])


def test_daemon_sigkilled_mid_episode_leaves_no_worker_and_its_walk_interrupted(
    scenes: Path, tmp_path: Path
) -> None:
    import re
    import threading

    # the paper's particle set: the worker is surely still tracking when the daemon dies
    cfg = _config(tmp_path, scenes)
    cfg.write_text(cfg.read_text().replace("[api]\n", "[api]\nenabled = false\n"))
    proc = subprocess.Popen(
        [sys.executable, "-m", "gaitwatch.daemon", "run", "--config", str(cfg)],
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )
    log: list[str] = []
    assert proc.stderr is not None
    reader = threading.Thread(target=lambda: log.extend(proc.stderr or []), daemon=True)
    reader.start()
    db = tmp_path / "state" / "gaitwatch.db"
    pids: list[int] = []
    try:
        deadline = time.monotonic() + 180
        busy = False
        while not busy and time.monotonic() < deadline and proc.poll() is None:
            text = "".join(log)
            pids = [int(p) for p in re.findall(r"worker \d+ started \(pid (\d+)\)", text)]
            queued = "gaitwatch started" in text and _rows(db, "SELECT status FROM episodes") == [
                ("processing",)
            ]
            if pids and queued and "tracker warmed up" in text:
                before = _cpu_ticks(pids[0]) or 0
                time.sleep(0.5)  # a busy worker spends CPU time; an idle one waits on its pipe
                # 5 of 50 ticks (at 100 Hz): a shared two-core box gives a busy worker ~15
                busy = (_cpu_ticks(pids[0]) or 0) - before >= 5
            else:
                time.sleep(0.1)
        assert busy, "no worker was measuring the walk:\n" + "".join(log)
        proc.kill()
        proc.wait(timeout=10)
        deadline = time.monotonic() + 5.0
        while any(_cpu_ticks(p) is not None for p in pids) and time.monotonic() < deadline:
            time.sleep(0.05)
        left = [p for p in pids if _cpu_ticks(p) is not None]
    finally:
        if proc.poll() is None:
            proc.kill()
        for p in pids:  # never leave a worker behind, whatever the test found
            with contextlib.suppress(ProcessLookupError):
                os.kill(p, signal.SIGKILL)
    assert left == [], f"worker(s) {left} outlived the daemon by 5 s"
    assert _rows(db, "PRAGMA integrity_check") == [("ok",)]
    assert _rows(db, "SELECT status, reason FROM episodes") == [
        ("processing", "queued for measurement")
    ]
    # the next start: the walk that was being measured is interrupted, not absent
    cfg.write_text(cfg.read_text().replace("walk.avi", "empty.avi"))
    daemon = Daemon(load_config(cfg))
    daemon.start()
    try:
        assert daemon.wait_idle(120), daemon.health()
    finally:
        daemon.stop()
    assert _rows(db, "SELECT status, reason FROM episodes") == [
        ("interrupted", "the daemon stopped before it was measured")
    ]


def test_truncated_video_is_told_in_health_and_every_walk_seen_is_stored(
    scenes: Path, tmp_path: Path
) -> None:
    data = (scenes / "walk.avi").read_bytes()
    (tmp_path / "cut.avi").write_bytes(data[: len(data) * 3 // 4])  # a copy that stopped short
    # an absolute path: `scenes / video` is that path, beside the scenes' calibration
    cfg = _config(tmp_path, scenes, str(tmp_path / "cut.avi"), extra=FAST_TRACKER)
    daemon = Daemon(load_config(cfg))
    daemon.start()
    try:
        assert daemon.wait_idle(240), daemon.health()
        health = httpx.get(f"{daemon.api.url}/health").json()
        seen = daemon.episodes_seen
    finally:
        daemon.stop()
    (camera,) = health["cameras"]
    assert camera["state"] == "ended" and camera["truncated"] > 0
    assert camera["frames"] + camera["truncated"] == 100  # 5 s at 20 fps announced
    assert health["status"] == "degraded"
    assert any("hallway" in p and "truncated" in p for p in health["problems"])
    rows = _rows(tmp_path / "state" / "gaitwatch.db", "SELECT status FROM episodes")
    assert len(rows) == seen and ("processing",) not in rows
