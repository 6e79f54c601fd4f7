"""The real daemon on a real clip: Sports2D's park, a woman walking across, a jumper, a flip.

Issue 16's "done when": the daemon stores exactly one walking episode for the
woman, with cadence and speed given and plausible, and none for the jumper or
the flip. The reference is MediaPipe's 2D landmarks of the same clip
(`scripts/mediapipe_reference.py ... --roi 0,480,1768,994`, then
`scripts/reference_cadence.py REF --frames 54-200`): heel strikes at frames
61, 80, 100, 117, 135, 154, 172, 191, a cadence of 96.9 steps/min. Measured
here: one episode, frames 37-207 of the clip (she leaves the image on
186-207), its longest bout after a 13-frame tracking gap in the sun flare
measured: cadence 98.3 steps/min, speed 1.20 m/s, step length 0.73 m, 4 steps
(`analyze` with the clip's own background: frames 45-185, 103.7 steps/min,
1.14 m/s, 5 steps).
"""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest

from gaitwatch.daemon.app import Daemon
from gaitwatch.daemon.config import load_config

pytestmark = [pytest.mark.slow, pytest.mark.shared_data]

REFERENCE_CADENCE_SPM = 96.9  # MediaPipe heel strikes, see the module docstring


def test_sports2d_gives_one_measured_walk_for_the_woman(shared_data: Path, tmp_path: Path) -> None:
    data = shared_data / "video-sports2d-demo"
    state = tmp_path / "state"
    config = tmp_path / "config.toml"
    config.write_text(
        f"""
[person]
height_m = 1.65

[[cameras]]
name = "park"
source = "{data / "demo.mp4"}"
calibration = "{data / "Calib_demo.toml"}"
pace = false

[storage]
database = "{state / "gaitwatch.db"}"

[api]
port = 0
token_file = "{state / "api-token"}"
"""
    )
    daemon = Daemon(load_config(config))
    daemon.start()
    try:
        assert daemon.wait_idle(600), daemon.health()
        health = daemon.health()
    finally:
        daemon.stop()
    assert health["cameras"][0]["state"] == "ended" and health["cameras"][0]["frames"] == 230
    con = sqlite3.connect(f"file:{state / 'gaitwatch.db'}?mode=ro", uri=True)
    try:
        rows = con.execute(
            "SELECT status, reason, cadence_spm, speed_mps, steps, duration_s FROM episodes"
        ).fetchall()
    finally:
        con.close()
    # one episode in all: none for the jumper on the box, the flip or the runner
    (row,) = rows
    status, reason, cadence, speed, steps, duration = row
    assert status == "measured", reason
    assert cadence == pytest.approx(REFERENCE_CADENCE_SPM, abs=8.0)
    assert 0.8 < speed < 1.6  # a woman strolling across a park
    assert steps >= 4 and duration >= 3.0
