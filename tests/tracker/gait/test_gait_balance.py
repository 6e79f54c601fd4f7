"""The personal balance indicator: thresholds, baseline, 'not enough data'."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gaitwatch.tracker.gait.balance import COMPONENTS, assess_balance


def _episode(rng: np.random.Generator, **over: float | None) -> dict[str, float | int | None]:
    ep: dict[str, float | int | None] = {
        "speed_mps": 1.15 + 0.03 * rng.standard_normal(),
        "stride_time_cv_pct": 2.2 + 0.2 * rng.standard_normal(),
        "double_support_pct": 24.0 + rng.standard_normal(),
        "step_width_m": 0.10 + 0.005 * rng.standard_normal(),
        "step_asymmetry_pct": 2.0 + 0.5 * abs(rng.standard_normal()),
        "quality": 0.9,
        "strides": 6,
    }
    ep.update(over)
    return ep


def test_healthy_walker_is_good_and_json_ready() -> None:
    rng = np.random.default_rng(1)
    base = [_episode(rng) for _ in range(20)]
    a = assess_balance([_episode(rng) for _ in range(3)], base)
    d = a.to_dict()
    json.dumps(d)
    assert d["level"] == "good" and d["enough_data"]
    assert d["score"] is not None and d["score"] > 90
    assert d["baseline"]["episodes"] == 20
    assert abs(d["baseline"]["speed_mps"] - 1.15) < 0.03
    names = {c["name"] for c in d["components"]}
    assert names == {c.name for c in COMPONENTS}
    for c in d["components"]:
        assert {"name", "value", "threshold", "baseline", "change_pct", "status", "weight",
                "source"} <= set(c)  # fmt: skip
        assert c["source"]
    assert d["thresholds"]["speed_mps"]["poor"] == 0.8


def test_slow_variable_gait_is_poor() -> None:
    rng = np.random.default_rng(2)
    slow = [_episode(rng, speed_mps=0.55, stride_time_cv_pct=6.5, double_support_pct=38.0)]
    d = assess_balance(slow, []).to_dict()
    assert d["level"] == "poor"
    assert d["score"] < 45
    speed = next(c for c in d["components"] if c["key"] == "speed_mps")
    assert speed["status"] == "poor" and speed["baseline"] is None
    assert "gait speed" in d["explanation"] and "baseline" in d["explanation"]


def test_decline_against_own_baseline_lowers_the_score() -> None:
    rng = np.random.default_rng(3)
    base = [_episode(rng, speed_mps=1.40 + 0.02 * rng.standard_normal()) for _ in range(15)]
    # Still above every absolute bound, but 0.3 m/s slower than usual.
    today = [_episode(rng, speed_mps=1.10)]
    with_base = assess_balance(today, base).to_dict()
    without = assess_balance(today, []).to_dict()
    assert with_base["score"] < without["score"] - 5
    speed = next(c for c in with_base["components"] if c["key"] == "speed_mps")
    assert speed["trend"] == "worse"
    assert speed["change_pct"] == pytest.approx(100 * (1.10 - 1.40) / 1.40, abs=2.0)


def test_not_enough_data() -> None:
    rng = np.random.default_rng(4)
    for recent in (
        [],
        [{"speed_mps": None, "cadence_spm": 100.0}],
        [_episode(rng, quality=0.1)],  # the track is not trusted
        [{"step_width_m": 0.1}],  # one small component only
    ):
        d = assess_balance(recent, [_episode(rng) for _ in range(10)]).to_dict()
        assert d["score"] is None
        assert d["level"] == "not enough data"
        assert not d["enough_data"]
        assert d["explanation"].startswith("Not enough data")


def test_short_baseline_is_not_used() -> None:
    rng = np.random.default_rng(5)
    d = assess_balance([_episode(rng)], [_episode(rng) for _ in range(3)]).to_dict()
    assert d["enough_data"]
    assert all(c["baseline"] is None for c in d["components"])
    assert d["baseline"]["episodes"] == 3
