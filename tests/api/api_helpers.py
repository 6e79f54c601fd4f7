"""Shared by the API tests: the seeded database's description and the episode factory."""

from __future__ import annotations

import importlib.util
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any
from zoneinfo import ZoneInfo

from gaitwatch.storage.db import Database

TZ = ZoneInfo("Europe/Berlin")
DAYS = 21
#: The API's clock in the tests: noon of a fixed day, so that windows never straddle midnight.
NOW = datetime(2026, 12, 10, 12, 0, tzinfo=TZ)
TODAY = NOW.date()


def _load_factory() -> Any:
    path = Path(__file__).resolve().parents[1] / "storage" / "episode_factory.py"
    spec = importlib.util.spec_from_file_location("gaitwatch_test_episode_factory", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


episode_factory = _load_factory()
make_episode: Callable[..., Any] = episode_factory.make_episode


@dataclass
class Seeded:
    """What the API test database holds."""

    database: Database
    path: Path
    token: str
    ids: list[int] = field(default_factory=list)
    failed_id: int = 0
    report_day: Any = None
    health: dict[str, Any] = field(default_factory=dict)
    health_fails: bool = False
