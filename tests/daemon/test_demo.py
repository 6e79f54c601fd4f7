"""`gaitwatch demo`: the README's first command runs the whole path and prints the gait."""

from __future__ import annotations

import re

import pytest

from gaitwatch.daemon.cli import main


@pytest.mark.slow
def test_demo_measures_the_walk_and_prints_the_api(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demo", "--seconds", "5", "--quick"]) == 0
    out = capsys.readouterr().out
    assert "1 episode(s) found" in out
    m = re.search(r"walking speed\s+([0-9.]+)\s+([0-9.]+)\s+1\.10", out)
    assert m is not None, out
    assert 0.8 < float(m.group(1)) < 1.4  # the scene walks at 1.1 m/s
    assert abs(float(m.group(2)) - 1.10) < 0.03  # its own points say so too
    # the measured cadence is the scene points' within 3 steps/min
    c = re.search(r"cadence\s+([0-9.]+)\s+([0-9.]+)\s+([0-9.]+)", out)
    assert c is not None and abs(float(c.group(1)) - float(c.group(2))) < 3.0
    assert "balance summary:" in out and "level" in out
    assert re.search(r"API: http://127\.0\.0\.1:\d+", out)
    assert "token file: " in out
    # the temporary folder is removed after a run without --keep / --serve
    root = re.search(r"walking scene in (\S+) \.\.\.", out)
    assert root is not None
    from pathlib import Path

    assert not Path(root.group(1)).exists()
