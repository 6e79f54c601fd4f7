"""`gaitwatch calibrate walker` end to end: a rendered walk on video -> calibration TOML."""

from __future__ import annotations

import tomllib
from pathlib import Path

import cv2
import numpy as np
import pytest

from gaitwatch.daemon.calibrate.walker import calibrate_from_video
from gaitwatch.daemon.cli import main
from gaitwatch.daemon.scene_files import write_video
from gaitwatch.synth.normative_walk import simulate_walk
from gaitwatch.synth.scene import render_scene
from gaitwatch.synth.scene_setups import look_at
from gaitwatch.tracker.camera import parse_calibration
from gaitwatch.tracker.walker_calibration import pose_angles

SIZE = (320, 240)
FOCAL = 300.0
CAM_H = 1.2


@pytest.fixture(scope="module")
def walk_video(tmp_path_factory: pytest.TempPathFactory):
    """A side-view walk, in view from the first frame (no empty room to learn from)."""
    rng = np.random.default_rng(3)
    pos = np.array([0.0, -3.4, CAM_H])
    cam = look_at(pos, pos + [0.0, 1.0, -np.tan(np.radians(6.0))], size=SIZE, focal_px=FOCAL,
                  dist=(0.0, 0.0, 0.0, 0.0))  # fmt: skip
    walk = simulate_walk(3.0, 15.0, speed_mps=1.2, start_xy=(-1.8, 0.0), rng=rng)
    scene = render_scene(walk.points, [cam], rng=rng, lead_in_frames=0)
    d = tmp_path_factory.mktemp("walker")
    path = d / "walk.mp4"
    write_video(path, scene.frames[0], 15.0)
    bg = d / "empty.png"
    cv2.imwrite(str(bg), scene.backgrounds[0])
    return path, bg, cam


def test_command_writes_the_calibration_and_says_it_in_words(walk_video, tmp_path: Path,
                                                               capsys) -> None:  # fmt: skip
    path, _, cam = walk_video
    out = tmp_path / "calib.toml"
    rc = main(["calibrate", "walker", str(path), "--height", "1.72", "--focal", str(FOCAL),
               "--out", str(out)])  # fmt: skip
    said = capsys.readouterr().out
    assert rc == 0, said
    doc = tomllib.loads(out.read_text())
    (got,) = parse_calibration(doc)
    assert got.size == SIZE and got.K[0, 0] == pytest.approx(FOCAL)
    assert abs(got.center[2] - CAM_H) < 0.06
    assert abs(pose_angles(got)[0] - pose_angles(cam)[0]) < 2.0
    meta = doc["metadata"]
    assert meta["calibrated_by"] == "gaitwatch calibrate walker" and meta["focal_given"]
    assert meta["camera_height_m"] == pytest.approx(got.center[2], abs=1e-3)
    assert 0 < meta["camera_height_sigma_m"] < 0.2
    assert f"camera {got.center[2]:.2f} m above the floor" in said and "(given)" in said
    assert "degrees down" in said


def test_a_background_image_can_be_given(walk_video, tmp_path: Path) -> None:
    path, bg, _ = walk_video
    out = tmp_path / "calib.toml"
    rc = main(["calibrate", "walker", str(path), "--height", "1.72", "--hfov",
               str(np.degrees(2 * np.arctan(SIZE[0] / 2 / FOCAL))), "--background", str(bg),
               "--out", str(out)])  # fmt: skip
    assert rc == 0
    (got,) = parse_calibration(tomllib.loads(out.read_text()))
    assert got.K[0, 0] == pytest.approx(FOCAL, rel=1e-6)
    assert abs(got.center[2] - CAM_H) < 0.06


def test_refusal_is_exit_3_with_advice_and_writes_nothing(walk_video, tmp_path: Path,
                                                          capsys) -> None:  # fmt: skip
    path, _, _ = walk_video
    out = tmp_path / "calib.toml"
    rc = main(["calibrate", "walker", str(path), "--height", "1.72", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 3 and "refused" in err and "--focal PX or --hfov DEG" in err
    assert not out.exists()


def test_bad_input_is_exit_1(tmp_path: Path, capsys) -> None:
    out = tmp_path / "c.toml"
    assert main(["calibrate", "walker", str(tmp_path / "none.mp4"), "--height", "1.7",
                 "--out", str(out)]) == 1  # fmt: skip
    assert "no such video" in capsys.readouterr().err
    assert main(["calibrate", "walker", str(tmp_path / "none.mp4"), "--height", "17",
                 "--out", str(out)]) == 1  # fmt: skip
    assert "0.5-2.5" in capsys.readouterr().err
    assert not out.exists()


def test_calibrate_from_video_returns_the_camera_and_report(walk_video) -> None:
    path, _, _ = walk_video
    cams, report = calibrate_from_video(path, 1.72, focal_px=FOCAL)
    assert len(cams) == 1 and cams[0].size == SIZE
    assert report.frames_read == 45 and "median" in report.background
    assert report.text.startswith("camera ")


def test_wide_frames_are_segmented_by_a_model_that_learnt_the_empty_scene_first() -> None:
    """640-px frames: the learning segmentation, shown the background and the clip's samples
    with the walker painted over, reads this side view's camera +1.8 cm and 0.3 degrees off
    (the image mode at 640 px that calibrate walker used before: +8.9 cm and 1.6 degrees);
    a narrower clip keeps the image mode."""
    from gaitwatch.daemon.calibrate.walker import (
        calibration_extractor,
        empty_views,
        frame_samples,
    )
    from gaitwatch.tracker.silhouette import estimate_background
    from gaitwatch.tracker.walker_calibration import calibrate_walker

    rng = np.random.default_rng(2)
    size, focal, cam_h, tilt = (640, 480), 600.0, 1.5, 12.0
    pos = np.array([0.0, -3.2, cam_h])
    cam = look_at(pos, pos + [0.0, 1.0, -np.tan(np.radians(tilt))], size=size, focal_px=focal,
                  dist=(0.0, 0.0, 0.0, 0.0))  # fmt: skip
    walk = simulate_walk(5.0, 20.0, speed_mps=1.2, start_xy=(-3.0, 0.0), rng=rng)
    scene = render_scene(walk.points, [cam], rng=rng, lead_in_frames=20)
    frames = scene.frames[0]
    picked = frame_samples(frames)
    bg = estimate_background(picked)
    painted = empty_views(picked, bg)
    assert len(painted) == len(picked) == 31
    ext = calibration_extractor(bg, picked)
    assert ext.params.work_width == 320 and ext.frames == 32  # the background, then 31 views
    masks = [ext.apply(f) for f in frames][20:]
    res = calibrate_walker(masks, size, 1.72, focal_px=focal)
    assert res.camera is not None, res.refusal
    assert abs(res.height_m - cam_h) < 0.03
    assert abs(res.pitch_deg - pose_angles(cam)[0]) < 1.0
    narrow = calibration_extractor(bg[::2, ::2].copy())
    assert narrow.params.work_width == 320 and narrow.frames == 0  # image mode, as before


@pytest.fixture(scope="module")
def barrel_video(tmp_path_factory: pytest.TempPathFactory):
    """A side-view walk through a barrel lens (k1 -0.3: the image's corners 11 % nearer the
    centre), tilted 8 degrees down."""
    rng = np.random.default_rng(4)
    pos = np.array([0.0, -3.4, CAM_H])
    cam = look_at(pos, pos + [0.0, 1.0, -np.tan(np.radians(8.0))], size=SIZE, focal_px=FOCAL,
                  dist=(-0.3, 0.0, 0.0, 0.0))  # fmt: skip
    walk = simulate_walk(3.0, 15.0, speed_mps=1.2, start_xy=(-1.8, 0.0), rng=rng)
    scene = render_scene(walk.points, [cam], rng=rng, lead_in_frames=0)
    path = tmp_path_factory.mktemp("barrel") / "walk.mp4"
    write_video(path, scene.frames[0], 15.0)
    return path, cam


def test_a_known_distortion_is_used_and_written(barrel_video, tmp_path: Path, capsys) -> None:
    """--distortions: the lens's k1 from `calibrate intrinsics` goes into the fit and the file.
    Without it this walk reads the camera 8.7 cm low and 1.9 degrees short; with it 0.3 cm
    and 0.1 degrees (seed 4)."""
    path, cam = barrel_video
    errors = []
    for extra in ([], ["--dist", "-0.3"]):
        out = tmp_path / f"calib{len(extra)}.toml"
        rc = main(["calibrate", "walker", str(path), "--height", "1.72", "--focal", str(FOCAL),
                   *extra, "--out", str(out)])  # fmt: skip
        assert rc == 0, capsys.readouterr()
        (got,) = parse_calibration(tomllib.loads(out.read_text()))
        assert list(got.dist[:4]) == ([-0.3, 0.0, 0.0, 0.0] if extra else [0.0] * 4)
        errors.append((abs(got.center[2] - CAM_H), abs(pose_angles(got)[0] - pose_angles(cam)[0])))
    (h0, t0), (h1, t1) = errors
    assert h1 < 0.03 and t1 < 1.0, errors
    assert h1 < h0 / 2 and t1 < t0 / 2, errors


@pytest.mark.parametrize(
    ("text", "said"),
    [(["-0.3", "x"], "k2 'x' is not a number"), (["1,2,3", "4", "5", "6"], "1 to 5"),
     (["-1.5"], "k1 = -1.5"), (["nan"], "k1 = nan"), (["0.1,,0"], "1 to 5")],
)  # fmt: skip
def test_a_bad_distortion_is_exit_1_naming_it(walk_video, tmp_path: Path, capsys,
                                              text: list[str], said: str) -> None:  # fmt: skip
    path, _, _ = walk_video
    out = tmp_path / "c.toml"
    rc = main(["calibrate", "walker", str(path), "--height", "1.72", "--focal", str(FOCAL),
               "--distortions", *text, "--out", str(out)])  # fmt: skip
    assert rc == 1
    assert said in capsys.readouterr().err
    assert not out.exists()


def test_parse_distortions_pads_to_four() -> None:
    from gaitwatch.daemon.calibrate.walker import parse_distortions

    assert parse_distortions("-0.12") == (-0.12, 0.0, 0.0, 0.0)
    assert parse_distortions("-0.12, 0.03,0.001,-0.002,0.01") == (-0.12, 0.03, 0.001, -0.002, 0.01)
    assert parse_distortions(["-0.12", "0.03"]) == (-0.12, 0.03, 0.0, 0.0)
