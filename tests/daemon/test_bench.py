"""`gaitwatch bench`: the spec's JSON line (section 7) from a real, small run."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gaitwatch.daemon.cli import main

SPEC_KEYS = ("particles", "frames", "fps", "likelihoods_per_s", "cores", "mpjpe_lower_m")


@pytest.mark.slow
def test_bench_prints_the_spec_json_line(capsys: pytest.CaptureFixture[str]) -> None:
    # M = 3 keeps it quick; the keys and their consistency are what is checked, not speed
    assert main(["bench", "--M", "3"]) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    out = json.loads(line)
    for key in (*SPEC_KEYS, "speed_err_pct"):
        assert key in out, key
    assert out["particles"] == 3 * 81 and out["M"] == 3 and out["I"] == 81
    assert out["interval_deg"] == 10.0
    assert out["frames"] > 20 and out["cores"] >= 1
    assert out["fps"] > 0 and out["likelihoods_per_s"] > 0
    # each frame weighs the IPF layer plus the refinement pass and the leg search
    assert out["likelihoods_per_frame"] > out["particles"]
    assert out["likelihoods_per_s"] == pytest.approx(
        out["fps"] * out["likelihoods_per_frame"], rel=0.05
    )
    assert np.isfinite(out["mpjpe_lower_m"]) and 0.0 < out["mpjpe_lower_m"] < 0.4
