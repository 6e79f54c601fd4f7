"""Daemon pieces that need no running pipeline: nightly scheduling."""

from __future__ import annotations

from datetime import datetime
from pathlib import Path
from zoneinfo import ZoneInfo

from gaitwatch.daemon.app import Daemon
from gaitwatch.daemon.config import parse_config, runtime
from gaitwatch.synth.scene_setups import side_view
from gaitwatch.tracker.camera import format_calibration


def _daemon(tmp_path: Path) -> Daemon:
    (tmp_path / "c.toml").write_text(format_calibration([side_view((320, 240))]))
    doc = {
        "cameras": [{"name": "hallway", "source": "0", "calibration": "c.toml"}],
        "reports": {"nightly_at": "02:30", "timezone": "Europe/Paris"},
    }
    return Daemon(runtime(parse_config(doc, base_dir=tmp_path)))


def test_next_nightly_run_is_the_next_local_nightly_at(tmp_path: Path) -> None:
    d = _daemon(tmp_path)
    paris = ZoneInfo("Europe/Paris")
    before = datetime(2026, 12, 12, 1, 0, tzinfo=paris)
    after = datetime(2026, 12, 12, 2, 30, tzinfo=paris)
    assert d._next_nightly(before) == datetime(2026, 12, 12, 2, 30, tzinfo=paris)
    assert d._next_nightly(after) == datetime(2026, 12, 13, 2, 30, tzinfo=paris)


def test_health_before_start_is_degraded_not_an_error(tmp_path: Path) -> None:
    h = _daemon(tmp_path).health()
    assert h["status"] == "degraded" and h["cameras"] == [] and h["workers"] == 0
