"""`gaitwatch analyze` on a real video nobody here rendered: sarwesh's side-view walk, with a
rough hand-written calibration and the stated height, against the manual annotation in
tests/data/sarwesh_annotation.toml (skipped without ../shared/data)."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest

from gaitwatch.daemon.cli import main

pytestmark = [pytest.mark.slow, pytest.mark.shared_data]

ANNOTATION = Path(__file__).resolve().parents[1] / "data" / "sarwesh_annotation.toml"
# Camera 1.1 m up, level, 4 m from the walking line, f = 1500 px: what a user would guess.
ROUGH_CALIBRATION = """
[cam_1]
name = "side"
size = [1920, 1080]
matrix = [[1500.0, 0.0, 960.0], [0.0, 1500.0, 540.0], [0.0, 0.0, 1.0]]
distortions = [0.0, 0.0, 0.0, 0.0]
rotation = [1.5708, 0.0, 0.0]
translation = [0.0, 1.1, 4.0]
"""


def test_sarwesh_walk_is_tracked_and_its_cadence_measured(shared_data, tmp_path, capsys) -> None:
    truth = tomllib.loads(ANNOTATION.read_text())
    calib = tmp_path / "calib.toml"
    calib.write_text(ROUGH_CALIBRATION)
    out = tmp_path / "sarwesh.json"
    video = shared_data / truth["video"]
    assert main(["analyze", str(video), "--calib", str(calib), "--height", "1.70",
                 "--json", str(out)]) == 0  # fmt: skip
    result = json.loads(out.read_text())
    # the person is in view on every frame: found on at least 90 % of them
    assert len(result["frames"]) >= 0.9 * truth["frames"]
    (bout,) = result["episodes"]
    assert bout["status"] == "measured", bout["reason"]
    gait = bout["gait"]
    assert gait["steps"] >= truth["steps"]
    assert abs(gait["cadence_spm"] - truth["cadence_spm"]) < 5.0
    assert "measured" in capsys.readouterr().err
