"""Calibration formats: the Qualisys .qca.txt of the balance video, TOML, size mismatch."""

from __future__ import annotations

import numpy as np
import pytest

from gaitwatch.daemon.calibrate.formats import (
    check_sizes,
    detect_format,
    read_calibration,
    read_calibration_text,
)
from gaitwatch.tracker.camera import CalibrationError, format_calibration, parse_calibration


def test_qca_of_the_balance_video_is_read(shared_data) -> None:
    cams = read_calibration(shared_data / "video-pose2sim-balance-4cam" / "Calib.qca.txt")
    assert [c.name for c in cams] == ["cam01", "cam02", "cam03", "cam04"]
    assert [c.table for c in cams] == ["cam_1", "cam_2", "cam_3", "cam_4"]
    for cam in cams:
        assert cam.size == (1088, 1920)  # fov_video right 1087, bottom 1919
        assert 1600 < cam.K[0, 0] < 1750  # focalLengthU / 64
        # a lab camera on a tripod or the wall: 1.5-2.2 m up, 2-5 m from the origin
        assert 1.5 < cam.center[2] < 2.2
        assert 2.0 < np.linalg.norm(cam.center[:2]) < 5.0
        # the floor origin (the force platform) is in front of it and inside its image
        assert cam.depth(np.zeros(3)) > 2.0
        u, v = cam.project(np.zeros(3))
        assert 0 <= u < cam.size[0] and 0 <= v < cam.size[1]
        # a point 1 m above the origin appears higher in the image (smaller row)
        assert cam.project(np.array([0.0, 0.0, 1.0]))[1] < v


def test_toml_round_trip_and_format_detection(shared_data) -> None:
    cams = read_calibration(shared_data / "video-sports2d-demo" / "Calib_demo.toml")
    assert len(cams) == 1 and cams[0].size == (1768, 994)
    again = read_calibration_text(format_calibration(cams))
    np.testing.assert_allclose(again[0].K, cams[0].K)
    assert detect_format("<?xml version='1.0'?><calibration/>") == "qualisys"
    assert detect_format("[cam_1]\nsize = [1, 2]") == "toml"


def test_garbage_is_refused_naming_the_formats() -> None:
    with pytest.raises(CalibrationError, match="neither valid TOML .* qualisys"):
        read_calibration_text("this is = = not a calibration")
    with pytest.raises(CalibrationError, match="no <cameras><camera>"):
        read_calibration_text("<?xml version='1.0'?><calibration></calibration>")


def test_size_mismatch_says_what_to_do() -> None:
    doc = {"c": {"size": [1088, 1920], "matrix": [[1000, 0, 544], [0, 1000, 960], [0, 0, 1]],
                 "rotation": [0, 0, 0], "translation": [0, 0, 3]}}  # fmt: skip
    cams = parse_calibration(doc)
    check_sizes(cams, [(1088, 1920)], ["a.mp4"])
    with pytest.raises(CalibrationError, match="1080x1920 .* cropped or padded"):
        check_sizes(cams, [(1080, 1920)], ["a.mp4"])
    with pytest.raises(CalibrationError, match="rotated"):
        check_sizes(cams, [(1920, 1088)], ["a.mp4"])
    with pytest.raises(CalibrationError, match="scaled by 0.5"):
        check_sizes(cams, [(544, 960)], ["a.mp4"])


def test_convert_command_writes_a_toml_that_reads_back(shared_data, tmp_path) -> None:
    from gaitwatch.daemon.calibrate.formats import convert_file

    src = shared_data / "video-pose2sim-balance-4cam" / "Calib.qca.txt"
    out = tmp_path / "balance.toml"
    lines = convert_file(src, out)
    assert "4 camera(s)" in lines[0]
    back, orig = read_calibration(out), read_calibration(src)
    for a, b in zip(back, orig, strict=True):
        np.testing.assert_allclose(a.center, b.center, atol=1e-9)
    # cam01's video is 1080 wide, its calibration 1088: refused, nothing written
    videos = [str(src.parent / f"cam0{i}.mp4") for i in range(1, 5)]
    with pytest.raises(CalibrationError, match="cam01.mp4 is 1080x1920"):
        convert_file(src, tmp_path / "no.toml", videos=videos)
    assert not (tmp_path / "no.toml").exists()
