"""`gaitwatch calibrate` end to end on synthetic videos: board, intrinsics, floor, check, errors."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
from charuco_scene import (
    FLOOR_BOARD,
    FLOOR_CAMERAS,
    K_TRUE,
    PERSON_HEIGHT,
    WAVE_BOARD,
    floor_frames,
    look_at,
    walking_frames,
    waving_frames,
    write_video,
)

from gaitwatch.daemon.calibrate import calibfile
from gaitwatch.daemon.cli import main
from gaitwatch.tracker.camera import parse_calibration


@pytest.fixture(scope="module")
def videos(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("videos")
    out = {
        "wave": d / "wave.avi",
        "floor0": d / "floor0.avi",
        "floor1": d / "floor1.avi",
        "walk": d / "walk.avi",
        "empty": d / "empty.avi",
    }
    write_video(str(out["wave"]), waving_frames())
    write_video(str(out["floor0"]), floor_frames(0))
    write_video(str(out["floor1"]), floor_frames(1))
    write_video(str(out["walk"]), walking_frames(), fps=10)
    rng = np.random.default_rng(4)
    write_video(str(out["empty"]), [rng.integers(0, 255, (720, 960), np.uint8) for _ in range(4)])
    return out


def test_board_command_writes_a_pdf(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["calibrate", "board", "--out", str(tmp_path / "b.pdf"), "--dpi", "100"]) == 0
    out = capsys.readouterr().out
    assert "page 297 x 210 mm = A4" in out and "--board 7x5:40:30:DICT_5X5_100" in out
    assert (tmp_path / "b.pdf").read_bytes().startswith(b"%PDF")
    big = ["--board", "7x5:80:60", "--dpi", "30"]
    assert main(["calibrate", "board", "--out", str(tmp_path / "big.pdf"), *big]) == 0
    assert "larger than A4" in capsys.readouterr().out
    assert main(["calibrate", "board", "--out", str(tmp_path / "t.pdf"), *big, "--tile"]) == 0
    assert "8 A4 sheets to trim and tape together" in capsys.readouterr().out


def _floor_line_rows(out: str) -> float:
    """The signed rows of `calibrate check`'s floor line (> 0: feet below the floor line)."""
    words = out.split("the feet meet the floor ")[1].split()
    return float(words[0]) * (1.0 if words[2] == "below" else -1.0)


def test_two_cameras_intrinsics_floor_and_check(
    videos: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    calib = tmp_path / "calib.toml"
    wave = ["--board", WAVE_BOARD.text]
    floor = ["--board", FLOOR_BOARD.text]
    assert (
        main(
            [
                "calibrate",
                "intrinsics",
                str(videos["wave"]),
                *wave,
                "--out",
                str(calib),
                "--name",
                "hallway",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "hallway [cam_1]" in out and "reprojection" in out
    assert "placeholders" in calib.read_text()
    # the same lens on the second camera (the scene uses one camera model)
    assert (
        main(
            [
                "calibrate",
                "intrinsics",
                str(videos["wave"]),
                *wave,
                "--out",
                str(calib),
                "--name",
                "door",
            ]
        )
        == 0
    )
    assert "door [cam_2]" in capsys.readouterr().out
    for table, video in (("cam_1", "floor0"), ("cam_2", "floor1")):
        assert (
            main(
                [
                    "calibrate",
                    "floor",
                    str(videos[video]),
                    *floor,
                    "--calib",
                    str(calib),
                    "--table",
                    table,
                ]
            )
            == 0
        )
    assert "wrote rotation and translation of [cam_2]" in capsys.readouterr().out

    cams = parse_calibration(tomllib.loads(calib.read_text()))
    assert [(c.table, c.name) for c in cams] == [("cam_1", "hallway"), ("cam_2", "door")]
    assert "placeholders" not in calib.read_text()
    for cam, (centre, target) in zip(cams, FLOOR_CAMERAS, strict=True):
        assert np.abs(cam.K[[0, 1], [0, 1]] / K_TRUE[[0, 1], [0, 1]] - 1).max() < 0.01
        assert np.abs(cam.K[:2, 2] - K_TRUE[:2, 2]).max() < 2.0
        assert np.linalg.norm(cam.center - centre) < 0.02
        R_true, _ = look_at(centre, target)
        cos = (np.trace(cam.R.T @ R_true) - 1) / 2
        assert np.degrees(np.arccos(min(1.0, cos))) < 1.0
    # both cameras share the world: a floor point projects where each camera sees it
    p = np.array([0.3, 0.2, 0.0])
    assert np.all(np.isfinite(cams[0].project(p))) and np.all(np.isfinite(cams[1].project(p)))

    # re-running intrinsics of a placed camera keeps its floor pose and says so
    assert (
        main(
            [
                "calibrate",
                "intrinsics",
                str(videos["wave"]),
                *wave,
                "--out",
                str(calib),
                "--table",
                "cam_1",
            ]
        )
        == 0
    )
    assert "re-run `gaitwatch calibrate floor`" in capsys.readouterr().out
    again = parse_calibration(tomllib.loads(calib.read_text()))
    assert np.allclose(again[0].tvec, cams[0].tvec) and again[0].name == "hallway"

    assert main(["calibrate", "check", "--calib", str(calib)]) == 0
    out = capsys.readouterr().out
    assert "hallway [cam_1]" in out and "door [cam_2]" in out and "height above floor" in out

    assert (
        main(
            [
                "calibrate",
                "check",
                "--calib",
                str(calib),
                "--table",
                "cam_1",
                str(videos["walk"]),
                "--expect-height",
                str(PERSON_HEIGHT),
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    measured = float(out.split("walker's height")[1].split()[0])
    assert measured == pytest.approx(PERSON_HEIGHT, abs=0.03)
    assert "matches the expected" in out
    # the floor line: a good floor pose meets the walker's feet within half a degree
    rows = _floor_line_rows(out)
    assert abs(np.degrees(np.arctan2(rows, cams[0].K[1, 1]))) < 0.5
    assert "re-run `gaitwatch calibrate floor` with the board" not in out
    # a floor pose whose image sits 12 rows too high (0.9 degrees of tilt) is told
    tilted = tmp_path / "tilted.toml"
    calibfile.save(tilted, [cams[0].shifted_rows(-12.0)])
    main(
        [
            "calibrate",
            "check",
            "--calib",
            str(tilted),
            str(videos["walk"]),
            "--expect-height",
            str(PERSON_HEIGHT),
        ]
    )
    out = capsys.readouterr().out
    assert _floor_line_rows(out) - rows == pytest.approx(12.0, abs=1.5)
    assert "this camera alone is levelled by the tracker" in out

    # a floor calibrated with the wrong square size gives a wrong height: caught
    assert (
        main(
            [
                "calibrate",
                "floor",
                str(videos["floor0"]),
                "--board",
                "7x5:80:60",
                "--calib",
                str(calib),
                "--table",
                "cam_1",
            ]
        )
        == 0
    )
    capsys.readouterr()
    assert (
        main(
            [
                "calibrate",
                "check",
                "--calib",
                str(calib),
                "--table",
                "cam_1",
                str(videos["walk"]),
                "--expect-height",
                str(PERSON_HEIGHT),
            ]
        )
        == 3
    )
    assert "calibration is probably wrong" in capsys.readouterr().out


def test_bad_inputs_give_clear_errors(
    videos: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    calib = tmp_path / "calib.toml"
    wave = ["--board", WAVE_BOARD.text]

    assert (
        main(["calibrate", "intrinsics", str(tmp_path / "nope.mp4"), *wave, "--out", str(calib)])
        == 1
    )
    assert "nope.mp4: no such video file" in capsys.readouterr().err

    junk = tmp_path / "junk.mp4"
    junk.write_text("not a video")
    assert main(["calibrate", "intrinsics", str(junk), *wave, "--out", str(calib)]) == 1
    assert "cannot open" in capsys.readouterr().err

    assert main(["calibrate", "intrinsics", str(videos["empty"]), *wave, "--out", str(calib)]) == 3
    assert "was not found in any of 4 frames" in capsys.readouterr().err

    assert main(["calibrate", "intrinsics", str(videos["floor0"]), *wave, "--out", str(calib)]) == 3
    err = capsys.readouterr().err
    assert "refused" in err
    assert not calib.exists()

    bad = tmp_path / "bad.toml"
    bad.write_text("[cam_1\nname = 'x'\n")
    assert main(["calibrate", "check", "--calib", str(bad)]) == 1
    assert "bad.toml: not valid TOML" in capsys.readouterr().err

    bad.write_text("[cam_1]\nsize = [960, 720]\nrotation = [0, 0, 0]\ntranslation = [0, 0, 0]\n")
    assert main(["calibrate", "floor", str(videos["floor0"]), "--calib", str(bad)]) == 1
    assert "[cam_1] matrix: missing" in capsys.readouterr().err

    assert main(["calibrate", "check", "--calib", str(tmp_path / "none.toml")]) == 1
    assert "no such calibration file" in capsys.readouterr().err

    assert main(["calibrate", "board", "--out", str(tmp_path / "b.png"), "--board", "7x5:40"]) == 1
    assert "ACROSSxDOWN:SQUARE_MM:MARKER_MM" in capsys.readouterr().err


def test_floor_refuses_without_board_and_check_without_floor_pose(
    videos: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    calib = tmp_path / "calib.toml"
    calib.write_text(
        "[cam_1]\nsize = [960, 720]\n"
        "matrix = [[800.0, 0.0, 478.3], [0.0, 800.0, 362.7], [0.0, 0.0, 1.0]]\n"
        "rotation = [0.0, 0.0, 0.0]\ntranslation = [0.0, 0.0, 0.0]\n"
    )
    assert (
        main(
            [
                "calibrate",
                "floor",
                str(videos["empty"]),
                "--board",
                FLOOR_BOARD.text,
                "--calib",
                str(calib),
            ]
        )
        == 3
    )
    assert "not found in any frame" in capsys.readouterr().err
    assert (
        main(
            ["calibrate", "floor", str(videos["floor0"]), "--calib", str(calib), "--table", "cam_9"]
        )
        == 1
    )
    assert "no table [cam_9] (it has cam_1)" in capsys.readouterr().err
    assert main(["calibrate", "check", "--calib", str(calib)]) == 3
    assert "no floor calibration yet" in capsys.readouterr().out
    assert main(["calibrate", "check", "--calib", str(calib), str(videos["walk"])]) == 3
    assert "has no floor pose" in capsys.readouterr().err
