"""`gaitwatch gait FILE` as a real process: JSON on stdout, one-line errors, non-zero exits."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from walker import synthetic_walk

from gaitwatch.daemon.cli import main
from gaitwatch.tracker.gait import PARAMETER_KEYS

REPO_ROOT = Path(__file__).resolve().parents[3]
MOCAP = REPO_ROOT.parent / "shared" / "data" / "mocap"


def gaitwatch(*args: str) -> subprocess.CompletedProcess[str]:
    """The real console command, in its own process."""
    return subprocess.run(
        [sys.executable, "-m", "gaitwatch.daemon", "gait", *args],
        capture_output=True,
        text=True,
        timeout=120,
    )


def gaitwatch_here(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    """The same entry point in this process (each new process costs seconds of imports)."""
    rc = main(["gait", *args])
    out = capsys.readouterr()
    return rc, out.out, out.err


def _analyze_json(path: Path, fps: float = 25.0) -> dict:
    w = synthetic_walk(fps=fps, duration_s=6.0)
    T = len(w.points["sacrum"])
    lead = 10  # frames with nobody in the room are absent from the file
    frames = [
        {"index": lead + t, "t": (lead + t) / fps, "weight": 0.8,
         "points": {k: [round(float(c), 5) for c in v[t]] for k, v in w.points.items()}}
        for t in range(T)
    ]  # fmt: skip
    doc = {
        "version": 1, "fps": fps, "cameras": ["hallway"], "height_m": 1.72,
        "joints": sorted(w.points), "frames": frames,
        "episodes": [{"start_frame": lead, "end_frame": lead + T - 1, "gait": {}}],
    }  # fmt: skip
    path.write_text(json.dumps(doc))
    return doc


def test_analyze_json(tmp_path: Path) -> None:
    path = tmp_path / "walk.json"
    _analyze_json(path)
    r = gaitwatch(str(path), "--steps")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert list(out["gait"]) == list(PARAMETER_KEYS)
    assert out["gait"]["cadence_spm"] == pytest.approx(110.0, abs=0.5)
    assert out["gait"]["step_length_m"] == pytest.approx(0.65, abs=0.005)
    assert 0.0 < out["gait"]["quality"] <= 0.8  # the weights were 0.8
    assert len(out["steps"]) == out["gait"]["steps"]
    assert len(out["episodes"]) == 1
    assert out["episodes"][0]["gait"]["steps"] == out["gait"]["steps"]


def test_errors_are_one_line_and_non_zero(tmp_path: Path, capsys) -> None:
    r = gaitwatch(str(tmp_path / "absent.json"))  # one real process
    assert r.returncode == 1 and "no such file" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and r.stdout == ""
    bad = tmp_path / "notes.txt"
    bad.write_text("hello")
    rc, out, err = gaitwatch_here(capsys, str(bad))
    assert rc == 1 and "unknown format" in err and out == ""
    broken = tmp_path / "broken.json"
    broken.write_text('{"fps": 20, "frames": [')
    rc, out, err = gaitwatch_here(capsys, str(broken))
    assert rc == 1 and "not valid JSON" in err
    trc = tmp_path / "nopelvis.trc"
    trc.write_text(
        "PathFileType\t4\t(X/Y/Z)\tnopelvis.trc\n"
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\n100\t100\t2\t1\tmm\n"
        "Frame#\tTime\tR.Heel\t\t\n\t\tX1\tY1\tZ1\n\n1\t0\t1\t2\t3\n2\t0.01\t1\t2\t3\n"
    )
    rc, out, err = gaitwatch_here(capsys, str(trc))
    assert rc == 1
    assert "R.ASIS" in err and "nopelvis.trc" in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.shared_data
def test_opensim_trc(capsys) -> None:
    trc = MOCAP / "subject01_walk1.trc"
    if not trc.is_file():
        pytest.skip(f"shared mocap data not found at {trc}")
    rc, stdout, err = gaitwatch_here(capsys, str(trc), "--indent", "0")
    assert rc == 0, err
    out = json.loads(stdout)
    assert out["treadmill"] is True
    assert out["gait"]["speed_mps"] is None
    assert out["gait"]["cadence_spm"] == pytest.approx(97.0, abs=4.0)
    rc, stdout, err = gaitwatch_here(capsys, str(trc), "--belt-speed", "1.2")
    belt = json.loads(stdout)
    assert belt["gait"]["speed_mps"] == pytest.approx(1.2)
    assert np.isfinite(belt["gait"]["stride_length_m"])
