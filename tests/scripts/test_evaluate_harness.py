"""The evaluation harness's kept tracking: a run scored again gives the gait it gave.

`scripts/evaluate.py --keep-tracking` keeps each run's tracker result and
``--rescore-gait`` measures its gait again with the current gait code, the
A/B of gait changes on the same tracking. If the re-score drifted from the
path `analyze` takes (the episodes built from the same bouts), the A/B would
compare two different things.
"""

from __future__ import annotations

import importlib.util
import pickle
import sys
from pathlib import Path
from types import ModuleType

import numpy as np

from gaitwatch.tracker import TrackerConfig

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "evaluate.py"


def _harness() -> ModuleType:
    spec = importlib.util.spec_from_file_location("evaluate_harness", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses resolve their module by name
    spec.loader.exec_module(module)
    return module


def test_a_kept_run_scored_again_gives_the_same_gait(tmp_path: Path) -> None:
    harness = _harness()
    run = harness.Run("normative", "plain", "side", 6)
    row = harness.evaluate(run, TrackerConfig(), 2.0, keep_dir=tmp_path)
    kept = tmp_path / f"{harness.run_name(run)}.pkl"
    again = harness.rescore_gait(kept)
    assert row["bouts"] >= 1 and again["bouts"] == row["bouts"]
    assert row["gait_error"]["cadence_spm"] is not None
    assert again["gait_error"] == row["gait_error"]
    assert abs(row["gait_error"]["cadence_spm"]) < 2.0  # the built-in walk's side view
    # numbers only: no array in the kept file has an image's shape
    with kept.open("rb") as fh:
        track = pickle.load(fh)["track"]
    width, height = track.cameras[0].size
    shapes = [np.shape(v) for e in track.estimates if e is not None for v in vars(e).values()]
    assert not any(len(s) >= 2 and {width, height} <= set(s) for s in shapes)
