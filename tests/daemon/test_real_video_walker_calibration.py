"""`gaitwatch analyze` on sarwesh's side-view walk with no calibration at all: the silhouette
reaches the image's bottom on every frame, so the camera's height comes from the body model
(`gaitwatch.tracker.walker_cut`), and the gait must still be the manual annotation's
(tests/data/sarwesh_annotation.toml; skipped without ../shared/data)."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest

from gaitwatch.daemon.cli import main

pytestmark = [pytest.mark.slow, pytest.mark.shared_data]

ANNOTATION = Path(__file__).resolve().parents[1] / "data" / "sarwesh_annotation.toml"


def test_sarwesh_without_a_calibration_is_calibrated_by_the_body_model(
    shared_data, tmp_path, capsys
) -> None:
    truth = tomllib.loads(ANNOTATION.read_text())
    out = tmp_path / "sarwesh.json"
    video = shared_data / truth["video"]
    assert main(["analyze", str(video), "--height", "1.70", "--json", str(out)]) == 0
    err = capsys.readouterr().err
    assert "calibrated from the walker" in err and "body model" in err
    assert "assumed" in err  # no --focal / --hfov: the phone's field of view, said so
    calib = tomllib.loads((tmp_path / "sarwesh.calib.toml").read_text())
    meta = calib["metadata"]
    assert meta["method"] == "body model" and meta["focal_source"] == "assumed"
    # plausible: a phone held at chest height, about level, 3-4 m from the walker (the
    # person's 730-760 rows of 1080 at a 65-degree view put them 3.3-3.6 m away, and the head
    # top 220 rows above the centre then puts a level camera at 1.15-1.2 m)
    assert 1.0 < meta["camera_height_m"] < 1.4
    assert abs(meta["tilt_deg"]) < 4.0 and abs(meta["roll_deg"]) < 2.0
    assert meta["camera_height_sigma_m"] < 0.12
    result = json.loads(out.read_text())
    (bout,) = result["episodes"]
    assert bout["status"] == "measured", bout["reason"]
    gait = bout["gait"]
    assert gait["steps"] >= truth["steps"]
    assert abs(gait["cadence_spm"] - truth["cadence_spm"]) < 5.0
