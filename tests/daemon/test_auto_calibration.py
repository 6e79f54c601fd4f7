"""The real daemon with a camera that has no calibration file: it calibrates it from the walks.

Real video files of rendered walks (`gaitwatch.synth`), a real worker process,
real SQLite and HTTP: the first walks calibrate the camera (stored beside the
database, shown in /health), the episodes before that are stored unmeasurable
with the reason, the later ones measured; a restart reuses the stored file; a
walk that cannot calibrate leaves the camera uncalibrated with the reason.
"""

from __future__ import annotations

import sqlite3
import time
import tomllib
from pathlib import Path

import httpx
import numpy as np
import pytest

from gaitwatch.daemon.app import Daemon
from gaitwatch.daemon.auto_calibration import StandIn, state_file
from gaitwatch.daemon.config import ConfigError, load_config, parse_config
from gaitwatch.daemon.episodes import Episode
from gaitwatch.daemon.scene_files import write_video
from gaitwatch.synth.normative_walk import simulate_walk
from gaitwatch.synth.scene import render_scene
from gaitwatch.synth.scene_setups import look_at
from gaitwatch.tracker.camera import Camera, parse_calibration
from gaitwatch.tracker.packed_mask import pack_mask
from gaitwatch.tracker.walker_calibration import pose_angles

SIZE = (320, 240)
FOCAL = 300.0
FPS = 20.0
CAM_H = 1.6
TILT_DEG = 12.0


def oblique_camera() -> Camera:
    """A camera 3.6 m from the walkway, 1.6 m up, tilted 12 degrees down, 30 degrees round
    from square-on: a walk that tells the camera's tilt (a square-on one tells it poorly)."""
    yaw = np.radians(30.0)
    pos = np.array([3.6 * np.sin(yaw), -3.6 * np.cos(yaw), CAM_H])
    ahead = -pos[:2] / np.linalg.norm(pos[:2])
    target = pos + np.array([ahead[0], ahead[1], -np.tan(np.radians(TILT_DEG))])
    return look_at(pos, target, size=SIZE, focal_px=FOCAL, dist=(0.0, 0.0, 0.0, 0.0),
                   name="hallway")  # fmt: skip


def write_walks(path: Path, cam: Camera, headings: list[float], seed: int,
                fps: float = FPS) -> None:  # fmt: skip
    """One video: 1.5 s of empty room, then per heading (degrees) a 4.5 s walk across the
    walkway's centre and 1 s of empty room, in one unchanging room."""
    rng = np.random.default_rng(seed)
    frames, background = [], None
    lead = round(1.5 * fps), round(1.0 * fps)
    for k, heading in enumerate(headings):
        h = np.radians(heading)
        walk = simulate_walk(
            4.5, fps, speed_mps=1.2, heading_rad=h, rng=rng,
            start_xy=(-2.7 * np.cos(h), -2.7 * np.sin(h)),
        )  # fmt: skip
        scene = render_scene(walk.points, [cam], rng=rng, background=background,
                             lead_in_frames=lead[0] if k == 0 else lead[1])  # fmt: skip
        background = scene.backgrounds
        frames.append(scene.frames[0])
    tail = render_scene({n: p[:1] * np.nan for n, p in walk.points.items()}, [cam], rng=rng,
                        background=background, lead_in_frames=lead[1])  # fmt: skip
    frames.append(tail.frames[0])
    write_video(path, np.concatenate(frames), fps)


@pytest.fixture(scope="module")
def walks(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("walks")
    cam = oblique_camera()
    write_walks(d / "three.mp4", cam, [0.0, 180.0, 0.0], seed=1)
    write_walks(d / "one.mp4", cam, [180.0], seed=2)
    return d


def _config(tmp: Path, video: Path, *, person: str = "[person]\nheight_m = 1.72\n",
            camera: str = f"focal_px = {FOCAL}", extra: str = "") -> Path:  # fmt: skip
    state = tmp / "state"
    p = tmp / "config.toml"
    p.write_text(f"""
{person}
[[cameras]]
name = "hallway"
source = "{video}"
pace = false
{camera}

[storage]
database = "{state / "gaitwatch.db"}"

[api]
port = 0
token_file = "{state / "api-token"}"

[walker_calibration]
min_episodes = 2

{extra}
""")
    return p


def _episodes(db: Path) -> list[tuple]:
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    try:
        sql = "SELECT id, status, reason, speed_mps FROM episodes ORDER BY start_utc"
        return con.execute(sql).fetchall()
    finally:
        con.close()


def _run(config: Path) -> dict:
    daemon = Daemon(load_config(config))
    daemon.start()
    try:
        assert daemon.wait_idle(400), daemon.health()
        health = httpx.get(f"{daemon.api.url}/health").json()
    finally:
        daemon.stop()
    return health


@pytest.mark.slow
def test_first_walks_calibrate_the_camera_later_ones_are_measured_and_a_restart_reuses_it(
    walks: Path, tmp_path: Path
) -> None:
    cam = oblique_camera()
    health = _run(_config(tmp_path, walks / "three.mp4"))
    rows = _episodes(tmp_path / "state" / "gaitwatch.db")
    assert len(rows) == 3, rows
    # the first walk alone does not calibrate (2 needed): stored unmeasurable, with the reason
    assert rows[0][1] == "unmeasurable"
    assert rows[0][2] == "camera not yet calibrated (calibrating from walkers: 1 of 2 episodes)"
    # the second completes the calibration and is measured with it, the third refines it
    assert [r[1] for r in rows[1:]] == ["measured", "measured"], rows
    assert rows[0][3] is None  # no made-up number
    assert all(0.8 < r[3] < 1.6 for r in rows[1:]), rows  # the walker goes at 1.2 m/s
    stored = state_file(tmp_path / "state" / "gaitwatch.db", "hallway")
    doc = tomllib.loads(stored.read_text())
    (got,) = parse_calibration(doc)
    meta = doc["metadata"]
    assert meta["episodes_used"] == 3 and meta["walker_height_m"] == 1.72
    assert abs(got.center[2] - CAM_H) < 0.06, got.center
    assert abs(pose_angles(got)[0] - TILT_DEG) < 1.5
    assert abs(pose_angles(got)[1] - pose_angles(cam)[1]) < 1.0
    assert got.size == SIZE and got.K[0, 0] == pytest.approx(FOCAL)
    # numbers only beside the database: the calibration, no image, no temporary file left
    assert {p.name for p in stored.parent.iterdir()} <= {
        "gaitwatch.db", "gaitwatch.db-wal", "gaitwatch.db-shm", "api-token", stored.name,
    }  # fmt: skip
    c = health["cameras"][0]["calibration"]
    assert c["source"] == "walker" and c["state"] == "calibrated" and c["episodes_used"] == 3
    assert c["camera_height_m"] == pytest.approx(got.center[2], abs=1e-3)
    assert c["tilt_deg"] == pytest.approx(pose_angles(got)[0], abs=1e-2)
    assert 0.0 < c["sigma"]["height_m"] < 0.12 and 0.0 < c["sigma"]["tilt_deg"] < 2.5
    assert c["file"] == str(stored) and c["reason"] is None
    assert health["status"] == "ok", health["problems"]

    # a restart reads the stored file: the first walk is measured at once, the file unchanged
    before = stored.read_text()
    health = _run(_config(tmp_path, walks / "one.mp4"))
    rows = _episodes(tmp_path / "state" / "gaitwatch.db")
    assert len(rows) == 4 and rows[-1][1] == "measured", rows
    c = health["cameras"][0]["calibration"]
    assert c["source"] == "walker" and c["episodes_used"] == 3
    assert c["sigma"]["height_m"] == pytest.approx(meta["camera_height_sigma_m"])
    assert stored.read_text() == before

    # the operator's calibration file replaces the walker's
    board = tmp_path / "board.toml"
    board.write_text(stored.read_text().split("[metadata]")[0])
    cfg = load_config(_config(tmp_path, walks / "one.mp4", camera=f'calibration = "{board}"'))
    c = Daemon(cfg).calibration.health(0)
    assert c["source"] == "board" and c["file"] == str(board) and c["episodes_used"] is None
    assert c["camera_height_m"] == pytest.approx(got.center[2], abs=1e-3)


@pytest.mark.slow
def test_a_walk_that_cannot_calibrate_leaves_the_camera_uncalibrated_with_the_reason(
    walks: Path, tmp_path: Path
) -> None:
    # no focal length given, and these walks cannot tell it: the camera stays uncalibrated
    health = _run(_config(tmp_path, walks / "one.mp4", camera=""))
    (row,) = _episodes(tmp_path / "state" / "gaitwatch.db")
    assert row[1] == "unmeasurable"
    assert row[2].startswith(
        "camera not yet calibrated (calibrating from walkers: 0 of 2 episodes); this walk: "
    )
    assert "focal length cannot be told" in row[2] and "hfov" in row[2]
    c = health["cameras"][0]["calibration"]
    assert c["source"] is None and c["state"] == "calibrating" and c["episodes_used"] == 0
    assert "focal length cannot be told" in c["reason"]
    assert health["status"] == "degraded"
    assert any("not yet calibrated" in p for p in health["problems"])
    assert not state_file(tmp_path / "state" / "gaitwatch.db", "hallway").exists()


def test_no_height_configured_is_refused_naming_the_key(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as err:
        load_config(_config(tmp_path, tmp_path / "one.mp4", person=""))
    (msg,) = err.value.messages
    assert msg.startswith("person.height_m: missing; cameras[0] (hallway) has no calibration")
    assert "height_m = 1.72" in msg


def test_stand_in_reads_a_silhouette_its_own_image_height_tall() -> None:
    from gaitwatch.daemon.episodes import apparent_height_m
    from gaitwatch.tracker.silhouette import SilhouetteInfo

    cam = StandIn("c", SIZE, np.eye(3), np.zeros(4), np.zeros(3), np.zeros(3), "walker",
                  metres_per_px=0.01)  # fmt: skip
    info = SilhouetteInfo(bbox=(100, 40, 40, 150), foot=(120.0, 190.0), centroid=(120.0, 110.0),
                          area=3000, frame_size=SIZE, quality="ok")  # fmt: skip
    assert apparent_height_m(cam, info) == pytest.approx(1.5, abs=1e-3)
    a, b = cam.floor_point(np.array([[100.0, 190.0], [150.0, 190.0]]))
    assert np.linalg.norm(b - a) == pytest.approx(0.5)


def _doc(**camera: object) -> dict:
    return {"person": {"height_m": 1.7}, "cameras": [{"name": "a", "source": "a.mp4", **camera}]}


@pytest.mark.parametrize(
    ("camera", "extra", "says"),
    [
        ({"calibration_table": "cam_1"}, {}, "cameras[0]: calibration_table = 'cam_1' names a"),
        ({"calibration": "c.toml", "hfov_deg": 60.0}, {}, "remove hfov_deg"),
        ({"focal_px": 500.0, "hfov_deg": 60.0}, {}, "give focal_px or hfov_deg, not both"),
        ({}, {"walker_calibration": {"min_episodes": 5, "max_episodes": 3}},
         "walker_calibration: max_episodes (3) must be at least min_episodes (5)"),
    ],
)  # fmt: skip
def test_walker_calibration_keys_are_checked(camera: dict, extra: dict, says: str) -> None:
    with pytest.raises(ConfigError) as err:
        parse_config({**_doc(**camera), **extra})
    assert any(says in m for m in err.value.messages), err.value.messages


def test_several_cameras_each_need_a_calibration_file() -> None:
    doc = _doc(calibration="c.toml")
    doc["cameras"].append({"name": "b", "source": "b.mp4"})
    with pytest.raises(ConfigError) as err:
        parse_config(doc)
    (msg,) = err.value.messages
    assert msg.startswith("cameras[1].calibration: missing (required with several cameras)")
    cfg = parse_config(_doc(hfov_deg=60.0))  # a lone camera: fine, with its field of view
    assert cfg.cameras[0].calibration is None and cfg.walker_calibration.min_episodes == 2


# -- a camera that cuts the walker's feet (a phone on a shelf) --------------------------------

CUT_SIZE = (320, 180)  # 16:9, as a phone films
CUT_FOCAL = 250.0
CUT_FPS = 15.0
CUT_H = 1.2


def shelf_camera(distance_m: float = 3.1, cam_h: float = CUT_H, tilt_deg: float = 0.0) -> Camera:
    """A level phone 1.2 m up, 3.1 m from the walkway, square-on: the walker's feet just
    below the image's bottom edge (4 % of them), the head in view."""
    pos = np.array([0.0, -distance_m, cam_h])
    target = pos + np.array([0.0, 1.0, -np.tan(np.radians(tilt_deg))])
    return look_at(pos, target, size=CUT_SIZE, focal_px=CUT_FOCAL, dist=(0.0, 0.0, 0.0, 0.0),
                   name="shelf")  # fmt: skip


@pytest.fixture(scope="module")
def cut_walks(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("cut_walks")
    write_walks(d / "two.mp4", shelf_camera(), [0.0, 180.0], seed=3, fps=CUT_FPS)
    write_walks(d / "one.mp4", shelf_camera(), [180.0], seed=5, fps=CUT_FPS)
    return d


@pytest.fixture
def quick_cut(monkeypatch: pytest.MonkeyPatch) -> None:
    """The body model fits 16 frames at each camera height, not 30: the suite stays fast."""
    from gaitwatch.daemon import auto_calibration

    monkeypatch.setattr(auto_calibration, "CUT_TRACK_FRAMES", 16)


@pytest.mark.slow
def test_walks_with_the_feet_cut_calibrate_the_camera_by_the_body_model(
    cut_walks: Path, tmp_path: Path, quick_cut: None
) -> None:
    # the shelf's walks cut the feet: the head-foot lines refuse each, the body model's fit
    # (in a process of its own) calibrates it; one walk is enough here, the second refines it
    cfg = _config(tmp_path, cut_walks / "two.mp4", camera=f"focal_px = {CUT_FOCAL}",
                  extra="").read_text().replace("min_episodes = 2", "min_episodes = 1")  # fmt: skip
    (tmp_path / "config.toml").write_text(cfg)
    health = _run(tmp_path / "config.toml")
    rows = _episodes(tmp_path / "state" / "gaitwatch.db")
    assert [r[1] for r in rows] == ["measured", "measured"], rows
    assert all(0.7 < r[3] < 1.7 for r in rows), rows  # the walker goes at 1.2 m/s
    stored = state_file(tmp_path / "state" / "gaitwatch.db", "hallway")
    doc = tomllib.loads(stored.read_text())
    (got,) = parse_calibration(doc)
    meta = doc["metadata"]
    assert meta["episodes_used"] == 2 and meta["method"] == "body model"
    assert meta["focal_source"] == "given" and got.K[0, 0] == pytest.approx(CUT_FOCAL)
    # the camera within 6 cm and 1.5 degrees, the error within 2 sigma
    assert abs(got.center[2] - CUT_H) < 0.06, got.center
    assert abs(got.center[2] - CUT_H) < 2 * meta["camera_height_sigma_m"] + 0.01
    tilt, roll = pose_angles(got)
    assert abs(tilt) < 1.5 and abs(roll) < 1.5
    assert 2.6 < abs(got.center[1]) < 3.6  # about 3.1 m from the walked line
    # numbers only beside the database: the calibration, no image, no temporary file left
    assert {p.name for p in stored.parent.iterdir()} <= {
        "gaitwatch.db", "gaitwatch.db-wal", "gaitwatch.db-shm", "api-token", stored.name,
    }  # fmt: skip
    c = health["cameras"][0]["calibration"]
    assert c["source"] == "walker" and c["state"] == "calibrated" and c["episodes_used"] == 2
    assert c["method"] == "body model" and c["focal_source"] == "given"
    assert c["camera_height_m"] == pytest.approx(got.center[2], abs=1e-3)
    assert 0.0 < c["sigma"]["height_m"] < 0.12 and c["reason"] is None
    assert health["status"] == "ok", health["problems"]

    # a restart reads the stored file: the next walk is measured at once with it, and one walk
    # (fewer than the file was made from) leaves the file as it was
    before = stored.read_text()
    (tmp_path / "config.toml").write_text(cfg.replace(str(cut_walks / "two.mp4"),
                                                      str(cut_walks / "one.mp4")))  # fmt: skip
    health = _run(tmp_path / "config.toml")
    rows = _episodes(tmp_path / "state" / "gaitwatch.db")
    assert len(rows) == 3 and rows[-1][1] == "measured" and 0.7 < rows[-1][3] < 1.7, rows
    c = health["cameras"][0]["calibration"]
    assert c["source"] == "walker" and c["state"] == "calibrated" and c["episodes_used"] == 2
    assert c["method"] == "body model" and c["focal_source"] == "given"
    assert c["sigma"]["height_m"] == pytest.approx(meta["camera_height_sigma_m"])
    assert stored.read_text() == before
    assert health["status"] == "ok", health["problems"]

    # the operator's calibration file replaces the walker's
    board = tmp_path / "board.toml"
    board.write_text(stored.read_text().split("[metadata]")[0])
    cfg = load_config(_config(tmp_path, cut_walks / "two.mp4", camera=f'calibration = "{board}"'))
    c = Daemon(cfg).calibration.health(0)
    assert c["source"] == "board" and c["file"] == str(board) and c["method"] is None


def short_cut_episode() -> Episode:
    """A walk of 1.2 s through the middle of the shelf's view (0.5 m, the feet cut): long
    enough to read, too short across the view to calibrate; the renderer's own masks."""
    rng = np.random.default_rng(4)
    cam = shelf_camera()
    walk = simulate_walk(1.2, CUT_FPS, speed_mps=0.45, rng=rng, start_xy=(-0.25, 0.0))
    scene = render_scene(walk.points, [cam], rng=rng, lead_in_frames=0)
    masks = [[pack_mask(m)] for m in scene.masks[0]]
    times = np.arange(len(masks)) / CUT_FPS
    return Episode(["hallway"], [CUT_SIZE], times, masks, "stopped", id=7)


@pytest.mark.slow
def test_a_walk_with_the_feet_cut_that_cannot_calibrate_is_refused_with_the_reason(
    tmp_path: Path,
) -> None:
    # the feet cut, and the walker crosses too little of the view: the body model's path (in
    # its own process) refuses it; the camera stays uncalibrated, the walk is stored
    # unmeasurable with the reason, which /health shows; nothing is written
    ep = short_cut_episode()
    auto = Daemon(load_config(_config(tmp_path, tmp_path / "none.mp4",
                                      camera=f"focal_px = {CUT_FOCAL}"))).calibration  # fmt: skip
    results: list = []
    auto.start(put=results.append, submit=results.append, set_cameras=results.append)
    try:
        assert auto.take(ep)  # the calibration takes it: the camera is not calibrated
        deadline = time.monotonic() + 120
        while auto.busy() and time.monotonic() < deadline:
            time.sleep(0.1)  # the calibration process is started and asked: wait for it
        assert not auto.busy()
    finally:
        auto.stop()
    (res,) = results
    assert res.episode_id == 7 and res.status == "unmeasurable"
    assert res.reason.startswith(
        "camera not yet calibrated (calibrating from walkers: 0 of 2 episodes); this walk: "
        "feet cut (body model): the walk is too short, or straight at the camera"
    ), res.reason
    c = auto.health(0)
    assert c["source"] is None and c["state"] == "calibrating" and c["episodes_used"] == 0
    assert c["reason"].startswith("episode 7: feet cut (body model): the walk is too short")
    assert "walk the whole way across the view" in c["reason"] and c["method"] is None
    (problem,) = auto.problems()
    assert "not yet calibrated" in problem and "too short" in problem
    assert not state_file(tmp_path / "state" / "gaitwatch.db", "hallway").exists()


def test_where_both_kinds_of_walk_calibrate_the_tighter_camera_height_is_used(
    tmp_path: Path,
) -> None:
    from dataclasses import replace

    from tests.tracker.test_walker_combine import walk

    auto = Daemon(load_config(_config(tmp_path, tmp_path / "none.mp4",
                                      camera=f"focal_px = {CUT_FOCAL}"))).calibration  # fmt: skip
    (tmp_path / "state").mkdir()  # the daemon's start-up makes it (the database's folder)
    cameras: list = []
    auto.start(put=cameras.append, submit=cameras.append, set_cameras=cameras.append)
    try:
        s = auto.states[0]
        lines = replace(walk(1.22, 1.0, 0.0, 0.015, 0.0), method="head-foot lines",
                        feet_cut=False)  # fmt: skip
        auto._adopt(s, lines, 2)
        stored = state_file(tmp_path / "state" / "gaitwatch.db", "hallway")
        before = stored.read_text()
        assert auto.health(0)["method"] == "head-foot lines" and len(cameras) == 1
        # a body-model camera looser than the head-foot lines' is not used
        auto._adopt(s, walk(1.30, 2.0, 0.0, 0.04, 0.025), 2)
        assert auto.health(0)["camera_height_m"] == pytest.approx(1.22)
        assert stored.read_text() == before and len(cameras) == 1
        # a tighter one is
        auto._adopt(s, walk(1.20, 2.0, 0.0, 0.01, 0.005), 3)
        c = auto.health(0)
        assert c["method"] == "body model" and c["camera_height_m"] == pytest.approx(1.20)
        assert c["episodes_used"] == 3 and len(cameras) == 2
        assert tomllib.loads(stored.read_text())["metadata"]["method"] == "body model"
    finally:
        auto.stop()
