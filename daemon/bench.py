"""`gaitwatch bench`: speed and accuracy of the tracker on a walking scene rendered from mocap.

The scene is a real motion-capture trial (``../shared/data/mocap`` beside
the checkout) lengthened to a ``seconds``-long walk (10 s by default) and
rendered 640x480 through a side view (or two views) with noise, a shadow and
a small calibration error, then run through the whole `analyze` path
(decode, segment, `gaitwatch.tracker.Tracker`, gait) with the shipped
defaults, `TrackerConfig()`, or with the paper's configuration (``paper``).

It reports the particles a layer weighs and the likelihoods a tracked frame
really costs (the additions, the initial search, the build's renders and the
hindsight pass included), the seconds of each part (decoding and segmenting,
each tracker stage, hindsight, gait) and the episode's real-time factor:
all processing seconds over the walk's own seconds. Accuracy is the
lower-body joint error against the mocap's joint centres and the
walking-speed error against the same gait code run on the mocap itself.
Without the mocap folder the built-in normative walk is used, and the output
says so. It measures; it never asserts a time.

The compiled kernels are loaded first (`warm_up`, reported as ``warm_up_s``), as
a daemon worker loads them before its first episode, so the timed runs are
what an episode costs a running worker.

With ``repeat`` > 1 the same rendered scene is analysed that many times and
every time is the median of the runs (a shared machine's timings are noisy);
the runs' own numbers are listed beside, with the load average.
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numba
import numpy as np

from gaitwatch.daemon.offline import analyze_videos, load_calibration_file, result_trajectories
from gaitwatch.synth.accuracy import lower_body_error, mean_error
from gaitwatch.tracker.ipf import IPFConfig
from gaitwatch.tracker.joints import JOINTS
from gaitwatch.tracker.pipeline import TrackerConfig

DEFAULT_TRIAL = "motion_capture_walk.trc"  # overground, 1.3 m/s, real joint centres
DEFAULT_SECONDS = 10.0  # the walk the episode real-time factor is measured on

#: The per-frame stages that weigh particles besides the paper's IPF layer.
ADDITIONS = ("leg_search", "legs_swap", "ankle_search", "refine")


def paper_config() -> TrackerConfig:
    """The paper's configuration: one IPF layer a frame, M = 81, I = 3^4 = 81, 10 degrees.

    No addition that weighs particles (leg search, legs exchanged, ankle
    search, refinement), no hindsight pass, every particle weighed at the
    working resolution (no coarse screen, ``screen_px``), and the start the
    paper's: the exhaustive grid's heaviest particle, without the annealed IPF
    iterations that follow it in the shipped tracker (``init_refine_iterations``).
    The stages that only read the silhouettes' geometry (recentring, depth
    cue, heading) and the build's choice stay, so the model follows the walker.
    """
    base = TrackerConfig()
    return replace(
        base,
        ipf=IPFConfig(),
        stages=tuple(s for s in base.stages if s not in ADDITIONS),
        refine_M=0,
        leg_search=False,
        legs_swap=False,
        ankle_search=False,
        retrack_frames=0,
        screen_px=None,
        init_refine_iterations=0,
    )


def shared_mocap_dir() -> Path | None:
    """``../shared/data/mocap`` beside the checkout, if it is there."""
    here = Path(__file__).resolve()
    for parent in here.parents:
        cand = parent.parent / "shared" / "data" / "mocap"
        if (parent / "pyproject.toml").exists() and cand.is_dir():
            return cand
    env = os.environ.get("GAITWATCH_SHARED_DATA")
    if env and (Path(env) / "mocap").is_dir():
        return Path(env) / "mocap"
    return None


def make_scene(
    workdir: Path, *, trial: str | None, setup: str, seconds: float | None, seed: int
) -> tuple[Any, str]:
    """Render the bench scene into workdir; returns its paths and a description of its source."""
    from gaitwatch.daemon.scene_files import demo_scene, mocap_scene_files

    mocap = shared_mocap_dir()
    if mocap is not None:
        name = trial or DEFAULT_TRIAL
        paths = mocap_scene_files(
            mocap / name, workdir, setup=setup, seconds=seconds, seed=seed, calibration_error=True
        )
        return paths, name
    if setup != "side":
        raise RuntimeError("the two-camera bench needs ../shared/data/mocap beside the checkout")
    kwargs = {} if seconds is None else {"seconds": seconds}
    return demo_scene(workdir, seed=seed, **kwargs), "normative_walk (no ../shared/data/mocap)"


def bench_config(
    *,
    paper: bool = False,
    M: int | None = None,
    interval_deg: float | None = None,
    target_px: float | None = None,
    fields: dict[str, Any] | None = None,
) -> TrackerConfig:
    """The shipped defaults (or the paper's configuration), with any value given overridden.

    ``fields``: `TrackerConfig` fields to change, as `scripts/evaluate.py --config`
    takes them (``{"refine_M": 0}``; the IPF's own as a dict, ``{"ipf": {"M": 40}}``),
    applied before ``M``, ``interval_deg`` and ``target_px``, so a trade-off is timed
    by the same configuration the harness scores.
    """
    cfg = paper_config() if paper else TrackerConfig()
    if fields:
        cfg = _with_fields(cfg, fields)
    ipf = cfg.ipf
    if M is not None:
        ipf = replace(ipf, M=M)
    if interval_deg is not None:
        ipf = replace(ipf, interval_deg=interval_deg)
    cfg = replace(cfg, ipf=ipf)
    return cfg if target_px is None else replace(cfg, target_px=target_px)


def _with_fields(cfg: TrackerConfig, fields: dict[str, Any]) -> TrackerConfig:
    """``cfg`` with ``fields`` changed; an unknown name is refused with the names there are."""
    if not isinstance(fields, dict):
        raise ValueError(f"config {fields!r}: give a JSON object of TrackerConfig fields")
    changes = dict(fields)
    for name, known in (("tracker", _field_names(cfg)), ("ipf", _field_names(cfg.ipf))):
        given = changes if name == "tracker" else changes.get("ipf", {})
        if name == "ipf" and not isinstance(given, dict):
            raise ValueError(f'config "ipf": {given!r}: give the IPF\'s fields as an object')
        unknown = sorted(set(given) - known)
        if unknown:
            raise ValueError(
                f"config: no {name} field {', '.join(unknown)}; "
                f"the {name} fields are {', '.join(sorted(known))}"
            )
    if "ipf" in changes:
        changes["ipf"] = replace(cfg.ipf, **changes["ipf"])
    return replace(cfg, **changes)


def _field_names(obj: Any) -> set[str]:
    from dataclasses import fields as dataclass_fields

    return {f.name for f in dataclass_fields(obj)}


def run_bench(
    *,
    trial: str | None = None,
    setup: str = "side",
    paper: bool = False,
    M: int | None = None,
    interval_deg: float | None = None,
    target_px: float | None = None,
    threads: int | None = None,
    seconds: float | None = DEFAULT_SECONDS,
    seed: int = 0,
    repeat: int = 1,
    tracker_config: TrackerConfig | None = None,
    config: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """One benchmark; returns the JSON object of the spec's section 7 (and more).

    ``tracker_config`` replaces the shipped/paper choice and the overrides;
    ``config``: `TrackerConfig` fields changed on that choice (`bench_config`'s
    ``fields``), reported as ``config_fields``.
    """
    if repeat < 1:
        raise ValueError(f"repeat={repeat}: need at least one run")
    saved_threads = numba.get_num_threads()
    if threads is not None:
        numba.set_num_threads(threads)
    try:
        return _run(trial, setup, paper, threads, seconds, seed, repeat, tracker_config, M,
                    interval_deg, target_px, config)  # fmt: skip
    finally:
        numba.set_num_threads(saved_threads)


def _run(
    trial: str | None,
    setup: str,
    paper: bool,
    threads: int | None,
    seconds: float | None,
    seed: int,
    repeat: int,
    tracker_config: TrackerConfig | None,
    M: int | None,
    interval_deg: float | None,
    target_px: float | None,
    fields: dict[str, Any] | None,
) -> dict[str, Any]:
    from gaitwatch.daemon.scene_files import read_ground_truth

    cfg = tracker_config or bench_config(
        paper=paper, M=M, interval_deg=interval_deg, target_px=target_px, fields=fields
    )
    runs: list[dict[str, float]] = []
    with tempfile.TemporaryDirectory(prefix="gaitwatch-bench-") as tmp:
        paths, source = make_scene(Path(tmp), trial=trial, setup=setup, seconds=seconds, seed=seed)
        truth = read_ground_truth(paths.ground_truth)
        cams = load_calibration_file(paths.calibration)
        height = float(truth.get("height_m") or 1.72)
        warm_up_s = warm_up(cams, height, cfg)
        for _ in range(repeat):
            timings: dict[str, float] = {}
            load = os.getloadavg()[0]
            t0, c0 = time.perf_counter(), time.process_time()
            result = analyze_videos(
                paths.videos,
                cams,
                height,
                tracker_config=cfg,
                rng=np.random.default_rng(seed),
                timings=timings,
            )
            timings["total_s"] = time.perf_counter() - t0
            timings["cpu_s"] = time.process_time() - c0  # every thread's, the work itself
            timings["gait_s"] = _gait_seconds(result)
            timings["loadavg_1min"] = load
            runs.append(timings)
    fps_video = float(result["fps"])
    est, idx = result_trajectories(result)
    gt = {n: truth["points"][n][idx] for n in JOINTS}
    err = lower_body_error(est, gt, allow_swap=len(cams) == 1)
    err_true = lower_body_error(est, gt, allow_swap=False)
    n = len(result["frames"])
    read = int(result["frames_read"])
    walk_s = read / fps_video
    med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    track_s, likelihoods = med["track_s"], runs[0]["likelihoods"]
    stages = {k[len("stage.") :]: v for k, v in med.items() if k.startswith("stage.")}
    processing = med["total_s"]
    other = processing - med["segment_s"] - track_s - med["gait_s"]
    parts = [_other_parts(r) for r in runs]  # each run's, then the median of each part
    return {
        "config": "paper" if (paper and tracker_config is None) else "shipped",
        # the fields --config changed on that configuration (empty: none)
        "config_fields": dict(fields or {}) if tracker_config is None else {},
        "particles": cfg.ipf.N,
        "M": cfg.ipf.M,
        "I": cfg.ipf.I,
        "interval_deg": cfg.ipf.interval_deg,
        "cameras": len(cams),
        "working_px": cfg.target_px,
        "frames": n,
        "frames_read": read,
        "walk_s": round(walk_s, 3),
        "fps": round(n / track_s, 3) if track_s > 0 else None,
        "likelihoods_per_s": round(likelihoods / track_s) if track_s > 0 else None,
        # everything a tracked frame weighs: the IPF layer, the additions, the initial
        # search, the build's renders and the hindsight pass
        "likelihoods_per_frame": round(likelihoods / n) if n else None,
        "episode_fps": round(read / processing, 3) if processing > 0 else None,
        "episode_rtf": round(processing / walk_s, 4) if walk_s > 0 else None,
        "seconds": {
            "segmentation": _round(med["segment_s"], 4),
            "tracking": _round(track_s, 4),
            "stages": {k: _round(v, 4) for k, v in sorted(stages.items())},
            "hindsight": _round(stages.get("hindsight", 0.0), 4),
            "gait": _round(med["gait_s"], 4),
            # the rest of the analysis: the background learnt from the clip, the JSON
            "other": _round(other, 4),
            "other_parts": {k: _round(statistics.median(p[k] for p in parts), 4) for k in parts[0]},
            "total": _round(processing, 4),
        },
        "repeat": repeat,
        # loading the compiled kernels before the timed runs, as a daemon worker does
        "warm_up_s": _round(warm_up_s, 3),
        "runs_total_s": [_round(r["total_s"], 3) for r in runs],
        # CPU seconds of each run, all threads: on a shared machine less noisy than the wall
        "runs_cpu_s": [_round(r["cpu_s"], 3) for r in runs],
        "runs_fps": [round(n / r["track_s"], 2) if r["track_s"] > 0 else None for r in runs],
        "loadavg_1min": [_round(r["loadavg_1min"], 2) for r in runs],
        "cores": numba.get_num_threads(),
        "cpu_count": os.cpu_count(),
        "segment_fps": round(read / med["segment_s"], 2) if med["segment_s"] > 0 else None,
        "mpjpe_lower_m": _round(mean_error(err)),
        "mpjpe_lower_true_labels_m": _round(mean_error(err_true)),
        "speed_err_pct": _round(_speed_error(result, truth, fps_video), 2),
        "scene": source,
        "setup": setup,
    }


def warm_up(cameras: list[Any], height_m: float, cfg: TrackerConfig) -> float:
    """Load the compiled kernels the analysis runs; returns the seconds it took.

    A daemon worker does this before its first episode (`workers.warm_up_tracker`:
    two frames of a standing figure), so an episode's real-time factor holds no
    kernel loading; the bench measures that episode. Here: the clip background's
    medians on three tiny frames, the gait's leg relabelling, the tracker's two
    frames of a standing figure (initial search, IPF layer, additions). Nothing
    of it reaches the timed runs but the loaded kernels (each run has its own rng).
    """
    from gaitwatch.tracker.body_model import BodyModel
    from gaitwatch.tracker.gait.legs import load_compiled
    from gaitwatch.tracker.pipeline import SequenceTracker
    from gaitwatch.tracker.render import project_capsules, render_mask
    from gaitwatch.tracker.silhouette import estimate_background

    t0 = time.perf_counter()
    estimate_background([np.full((8, 8, 3), v, np.uint8) for v in (10, 20, 30)])
    load_compiled()
    cam0 = cameras[0]
    w, h = cam0.size
    spot = cam0.floor_point(np.array([0.5 * w, 0.8 * h]))
    if np.all(np.isfinite(spot)):
        model = BodyModel(height_m)
        q = model.ground(model.neutral(float(spot[0]), float(spot[1])))
        A, B, rA, rB = model.capsules(q)
        masks = [render_mask(*project_capsules(c, A, B, rA, rB), c.size) for c in cameras]
        tracker = SequenceTracker(cameras, height_m, cfg, rng=np.random.default_rng(0))
        tracker.step(masks)
        tracker.step(masks)
    return time.perf_counter() - t0


def _other_parts(run: dict[str, float]) -> dict[str, float]:
    """A run's ``other`` seconds split into named parts that sum to it.

    ``open``: probing the videos and cameras; ``background_*``: the clip's own
    background (decoding its samples, the medians, the first frame's probe;
    zero when no background was estimated); ``result``: the analyze JSON,
    less the gait that runs inside it (timed as ``gait``); ``rest``: what no
    clock covers (the tracker's set-up, the logs). With several runs the
    bench gives each part's median, which need not sum to the median ``other``.
    """
    other = run["total_s"] - run["segment_s"] - run["track_s"] - run["gait_s"]
    named = {
        "open": run.get("open_s", 0.0),
        "background_decode": run.get("background.decode_s", 0.0),
        "background_estimate": run.get("background.estimate_s", 0.0),
        "background_probe": run.get("background.probe_s", 0.0),
    }
    named["background_rest"] = run.get("background_s", 0.0) - sum(
        v for k, v in named.items() if k != "open"
    )
    named["result"] = run.get("result_s", 0.0) - run["gait_s"]
    named["rest"] = other - sum(named.values())
    return named


def _gait_seconds(result: dict[str, Any]) -> float:
    """Seconds the gait analysis of the result's bouts takes (timed again on its points)."""
    from gaitwatch.tracker.gait import analyze_gait

    pts, idx = result_trajectories(result)
    where = {i: k for k, i in enumerate(idx)}
    weights = [f["weight"] for f in result["frames"]]
    t0 = time.perf_counter()
    for ep in result["episodes"]:
        first, last = ep["start_frame"], ep["end_frame"]
        bout = {n: np.full((last - first + 1, 3), np.nan) for n in JOINTS}
        w = np.zeros(last - first + 1)
        for i in range(first, last + 1):
            if i in where:
                w[i - first] = weights[where[i]]
                for n in JOINTS:
                    bout[n][i - first] = pts[n][where[i]]
        analyze_gait(bout, result["fps"], weights=w)
    return time.perf_counter() - t0


def _speed_error(result: dict[str, Any], truth: dict[str, Any], fps: float) -> float | None:
    """Percent error of the longest bout's walking speed against the mocap's own."""
    from gaitwatch.tracker.gait import analyze_gait

    if not result["episodes"]:
        return None
    ep = max(result["episodes"], key=lambda e: e["end_frame"] - e["start_frame"])
    first, last = ep["start_frame"], ep["end_frame"]
    gt_ep = {n: truth["points"][n][first : last + 1] for n in JOINTS}
    true_speed = analyze_gait(gt_ep, fps).parameters.get("speed_mps")
    got = ep["gait"].get("speed_mps")
    if not true_speed or got is None:
        return None
    return 100.0 * abs(got - true_speed) / true_speed


def _round(v: float | None, nd: int = 4) -> float | None:
    return None if v is None else round(float(v), nd)


SWEEP = (
    {"paper": True},
    {"setup": "two"},
    {"M": 27},
    {"target_px": 160.0},
    {"threads": 1},
    {"threads": 2},
)
