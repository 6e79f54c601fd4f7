"""`gaitwatch bench`: the spec's JSON line (section 7) and its per-stage split, from real runs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gaitwatch.daemon.cli import main

SPEC_KEYS = ("particles", "frames", "fps", "likelihoods_per_s", "cores", "mpjpe_lower_m")


def _bench(capsys: pytest.CaptureFixture[str], *args: str) -> dict:  # type: ignore[type-arg]
    assert main(["bench", *args]) == 0
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


@pytest.mark.slow
def test_bench_measures_the_shipped_defaults_and_the_paper(
    capsys: pytest.CaptureFixture[str],
) -> None:
    # M = 3 keeps it quick; what is checked is what the numbers say about each other
    shipped = _bench(capsys, "--M", "3", "--seconds", "3")
    paper = _bench(capsys, "--paper", "--M", "3", "--seconds", "3")
    for out in (shipped, paper):
        for key in (*SPEC_KEYS, "speed_err_pct", "episode_rtf", "seconds"):
            assert key in out, key
        assert out["particles"] == 3 * 81 and out["M"] == 3 and out["I"] == 81
        # a 3 s walk after the scene's empty room, at 20 fps: 1 s before a mocap trial
        # (../shared/data present), 1.5 s before the built-in walk (absent, as in CI)
        empty_s = 1.5 if out["scene"].startswith("normative_walk") else 1.0
        assert out["frames_read"] == round(20 * (3.0 + empty_s))
        assert out["walk_s"] == pytest.approx(3.0 + empty_s)
        assert out["frames"] > 20 and out["cores"] >= 1
        assert out["likelihoods_per_s"] == pytest.approx(
            out["fps"] * out["likelihoods_per_frame"], rel=0.05
        )
        sec = out["seconds"]
        # the episode's processing holds decoding/segmenting, tracking and gait
        assert sec["total"] >= 0.99 * (sec["segmentation"] + sec["tracking"] + sec["gait"])
        parts = sec["segmentation"] + sec["tracking"] + sec["gait"] + sec["other"]
        assert parts == pytest.approx(sec["total"], abs=2e-3) and sec["other"] >= -1e-3
        # "other" is split into named parts that sum to it; the scene's first frame is the
        # empty room, so the clip's background is estimated (and then not used)
        other = sec["other_parts"]
        assert sum(other.values()) == pytest.approx(sec["other"], abs=2e-3)
        assert other["background_decode"] > 0 and other["background_estimate"] > 0
        # the clocked parts; "result", "background_rest" and "rest" are differences of two
        # clocks (the gait is timed again on its own), which a busy machine can make a few
        # milliseconds negative (-2.3 ms in a CI run)
        clocked = ("open", "background_decode", "background_estimate", "background_probe")
        assert min(other[k] for k in clocked) >= 0 and other["rest"] < 0.5 * sec["other"] + 0.05
        # the kernels were loaded before the timed run, as a daemon worker loads them
        assert out["warm_up_s"] > 0
        assert len(out["runs_cpu_s"]) == 1 and out["runs_cpu_s"][0] > 0
        assert out["episode_rtf"] == pytest.approx(sec["total"] / out["walk_s"], rel=1e-3)
        assert out["episode_fps"] == pytest.approx(out["frames_read"] / sec["total"], rel=1e-3)
        # the tracker's stages (hindsight among them) account for its time
        assert 0.8 * sec["tracking"] <= sum(sec["stages"].values()) <= 1.01 * sec["tracking"]
        assert sec["stages"]["ipf"] > 0 and sec["gait"] > 0
        assert np.isfinite(out["mpjpe_lower_m"]) and 0.0 < out["mpjpe_lower_m"] < 0.4
    assert shipped["config"] == "shipped" and shipped["interval_deg"] == 20.0
    assert paper["config"] == "paper" and paper["interval_deg"] == 10.0
    # the paper weighs one IPF layer a frame; the shipped defaults add searches, the
    # refinement and the hindsight pass, and the bench counts every likelihood
    assert shipped["likelihoods_per_frame"] > paper["likelihoods_per_frame"] >= 3 * 81
    assert shipped["seconds"]["hindsight"] > 0 and shipped["seconds"]["stages"]["refine"] > 0
    assert paper["seconds"]["hindsight"] == 0
    additions = {"refine", "leg_search", "legs_swap", "ankle_search"}
    assert not additions & set(paper["seconds"]["stages"])


def test_bench_config_changes_the_fields_it_is_given_and_names_an_unknown_one() -> None:
    from gaitwatch.daemon.bench import bench_config, paper_config
    from gaitwatch.tracker import TrackerConfig

    shipped = TrackerConfig()
    cfg = bench_config(fields={"refine_M": 0, "target_px": 64.0, "ipf": {"M": 40}})
    assert cfg.refine_M == 0 and cfg.target_px == 64.0 and cfg.ipf.M == 40
    # the IPF's other fields stay the shipped ones (20 degrees, the knees' wider grid)
    assert cfg.ipf.interval_deg == shipped.ipf.interval_deg == 20.0
    assert cfg.ipf.interval_scale == shipped.ipf.interval_scale
    assert cfg.retrack_frames == shipped.retrack_frames and cfg.stages == shipped.stages
    # on the paper's configuration, and the named options still win over the fields
    paper = bench_config(paper=True, target_px=80.0, fields={"target_px": 64.0})
    assert paper.target_px == 80.0 and paper.stages == paper_config().stages
    # the paper's start: the exhaustive grid alone, not the shipped annealed iterations
    assert paper_config().init_refine_iterations == 0 < shipped.init_refine_iterations
    assert bench_config(fields={}) == shipped
    with pytest.raises(ValueError, match="no tracker field refine_m; the tracker fields are"):
        bench_config(fields={"refine_m": 0})
    with pytest.raises(ValueError, match="no ipf field m;"):
        bench_config(fields={"ipf": {"m": 40}})
    with pytest.raises(ValueError, match="give the IPF's fields as an object"):
        bench_config(fields={"ipf": 40})


@pytest.mark.parametrize(
    ("given", "says"),
    [
        ("{refine_M: 0}", "is not JSON"),
        ("[0]", "give a JSON object of TrackerConfig fields"),
        ('{"refine_m": 0}', "--config: config: no tracker field refine_m"),
    ],
)
def test_bench_refuses_a_config_it_cannot_use_before_rendering_a_scene(
    capsys: pytest.CaptureFixture[str], given: str, says: str
) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["bench", "--config", given])
    assert says in f"{exc.value.code}{capsys.readouterr().err}"
