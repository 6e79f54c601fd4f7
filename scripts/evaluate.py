"""The tracker's evaluation harness: trials x variants x set-ups x seeds -> one table.

Every scene is rendered once (cached under ``.cache/scenes``), then tracked by
`gaitwatch analyze`'s own path (`daemon.offline.analyze_videos`, the shipped
`TrackerConfig()` unless ``--config`` overrides it) with the height a person
would state: the drawn figure's standing height rounded to the centimetre,
plus a per-seed error drawn uniformly within ``--height-error-cm``.

Per run it reports coverage (frames tracked of those with the person in
view), the lower-body error swap-tolerant and with the true labels, each
joint's error, the root's depth bias and spread along the first camera's
viewing direction, the gait parameters' errors against the same computation
on the scene's own 3D points, and the likelihoods per frame.

Examples::

    .venv/bin/python scripts/evaluate.py --trials normative --setups side --seeds 0 1
    .venv/bin/python scripts/evaluate.py --trials all --variants heavy stooped thin far \\
        --seeds 6 7 --markdown docs/tracker-evaluation.md
    .venv/bin/python scripts/evaluate.py --from-jsonl after.jsonl --against before.jsonl
    .venv/bin/python scripts/evaluate.py --setups two --seeds 6 --keep-tracking /tmp/kept
    .venv/bin/python scripts/evaluate.py --rescore-gait /tmp/kept/*.pkl --jsonl after.jsonl

``--keep-tracking`` keeps each run's tracking (points and weights, never an image);
``--rescore-gait`` measures the kept runs' gait again with the gait code as it is now, so
that a gait change is compared on the same tracking in seconds.

Variants (each one what the tracker cannot assume): ``plain`` (the trial's
body, a 0.5 degree / 10 mm calibration error), ``exact`` (the same with the
true calibration), ``heavy`` and ``thin`` bodies, ``stooped`` (trunk 20
degrees forward), ``far`` (side view from 7 m, walk lengthened to 10 s). The
mocap trials need ``../shared/data``; ``normative`` (the built-in walk) does not.

Set-ups: ``side`` (one camera square on to the walk), ``two`` (two cameras in
the room's corners, 90 degrees apart), ``corner`` (the first of those alone: one
camera that sees the walk at 45 degrees, coming toward it, then across).
Seeds 0-5 were those tuned on in earlier rounds; report on others.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pickle
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from gaitwatch.daemon.offline import analyze_videos, bout_json, load_calibration_file  # noqa: E402
from gaitwatch.daemon.scene_files import mocap_scene_files  # noqa: E402
from gaitwatch.synth.accuracy import lower_body_error  # noqa: E402
from gaitwatch.tracker import TrackerConfig, TrackResult  # noqa: E402
from gaitwatch.tracker.camera import Camera  # noqa: E402
from gaitwatch.tracker.gait import analyze_gait  # noqa: E402
from gaitwatch.tracker.joints import LOWER_BODY, mirror_name  # noqa: E402
from tests.utils.scenes import (  # noqa: E402
    FORCE_PLATES,
    MOCAP_DIR,
    RENDER_VERSION,
    WALKING_TRIALS,
    _cached,
    normative_scene,
)


def _same_tree() -> None:
    """Refuse to run this tree's harness on another tree's tracker: the environment's
    gaitwatch is an editable install of one checkout, and a script run from a copy (a
    `git archive`) with that environment's python imports the checkout's modules, not
    the copy's (round 10: a helper's "archive" runs tracked with the live checkout)."""
    import gaitwatch.tracker as tracker

    used = Path(tracker.__file__).resolve().parents[1]
    if used != REPO:
        raise SystemExit(
            f"scripts/evaluate.py of {REPO} would track with the gaitwatch of {used}: run it "
            f"with an environment that installs {REPO} (e.g. `make` there, then its "
            ".venv/bin/python), or run the copy of this script that lives in that tree"
        )


VARIANTS: dict[str, dict[str, Any]] = {
    "plain": {"calibration_error": True},
    "exact": {},
    "heavy": {"calibration_error": True, "body": "heavy"},
    "thin": {"calibration_error": True, "body": "thin"},
    "stooped": {"calibration_error": True, "stoop_deg": 20.0},
    "far": {"calibration_error": True, "distance_m": 7.0, "seconds": 10.0},
    # the true calibration on bodies unlike the model's: the baseline of a calibration that
    # comes from elsewhere (`scripts/eval_walker_calibration.py --analyze`)
    "heavy-exact": {"body": "heavy"},
    "thin-exact": {"body": "thin"},
    "stooped-exact": {"stoop_deg": 20.0},
    # the far walk's images with the true calibration: the same render (the calibration's
    # error is drawn after it), so far minus far-exact is what that error costs at 7 m
    "far-exact": {"distance_m": 7.0, "seconds": 10.0},
    # a level phone on a shelf 1.1 m up whose image cuts a tenth of the walker (their feet
    # and ankles): sarwesh's set-up
    "cut": {"calibration_error": True, "feet_cut": 0.1},
    "cut-exact": {"feet_cut": 0.1},
}
#: Scene options only a side view has (a variant with one is skipped for other set-ups).
SIDE_ONLY = {"distance_m", "feet_cut"}
GAIT_KEYS = ("cadence_spm", "speed_mps", "step_length_m", "stride_length_m", "double_support_pct")


@dataclass(frozen=True)
class Run:
    trial: str
    variant: str
    setup: str
    seed: int


#: The set-ups and the rendered scene each one reads (``corner``: the two views' first camera).
SETUPS: dict[str, str] = {"side": "side", "two": "two", "corner": "two"}


def scene(run: Run) -> tuple[Any, dict[str, Any]]:
    """The rendered scene of a run (cached) and its ground truth."""
    run = dataclasses.replace(run, setup=SETUPS[run.setup])
    if run.trial == "normative":
        if run.variant != "plain":
            raise SystemExit("the built-in walk has only the 'plain' variant")
        return normative_scene(run.setup, seed=run.seed)
    opts = dict(VARIANTS[run.variant])
    if SIDE_ONLY & opts.keys() and run.setup != "side":
        raise SystemExit(f"variant {run.variant!r} is a side view only")
    path = MOCAP_DIR / run.trial
    if not path.is_file():
        raise SystemExit(f"no trial {path} (needs ../shared/data beside the repository)")
    seconds = opts.pop("seconds", 6.0)
    key = (
        f"eval-{path.stem}-{run.variant}-{run.setup}-{seconds:g}s-seed{run.seed}-v{RENDER_VERSION}"
    )
    plates = MOCAP_DIR / FORCE_PLATES[path.stem] if path.stem in FORCE_PLATES else None
    return _cached(
        key,
        lambda out: mocap_scene_files(
            path,
            out,
            setup=run.setup,
            seconds=seconds,
            seed=run.seed,
            force_plates=plates,
            **opts,
        ),  # fmt: skip
    )


def stated_height(drawn_m: float, seed: int, error_cm: float) -> float:
    """What the person would say: their height to the centimetre, off by up to ``error_cm``."""
    rng = np.random.default_rng([seed, 1789])
    return round(drawn_m + rng.uniform(-error_cm, error_cm) / 100.0, 2)


def evaluate(
    run: Run,
    config: TrackerConfig,
    height_error_cm: float,
    *,
    cameras: list[Camera] | None = None,
    to_scene: Callable[[np.ndarray], np.ndarray] | None = None,
    keep_dir: Path | None = None,
) -> dict[str, Any]:
    """One run's numbers. ``cameras``: track with these instead of the scene's calibration
    file (a walker calibration, say); ``to_scene`` maps their world's points (N, 3) into the
    scene's world for scoring (the file's cameras still decide what is in view);
    ``keep_dir``: pickle the tracker's result with the row there (`rescore_gait`)."""
    paths, truth = scene(run)
    cams = load_calibration_file(paths.calibration)
    videos = list(paths.videos)
    if run.setup == "corner":
        cams, videos = cams[:1], videos[:1]
    height = stated_height(float(truth["height_m"]), run.seed, height_error_cm)
    timings: dict[str, float] = {}
    kept: list[TrackResult] = []
    t0 = time.perf_counter()
    result = analyze_videos(
        videos, cameras or cams, height, tracker_config=config,
        rng=np.random.default_rng(run.seed), timings=timings, keep=kept.append,
    )  # fmt: skip
    took = time.perf_counter() - t0
    true_pts: Mapping[str, np.ndarray] = truth["points"]
    n = next(iter(true_pts.values())).shape[0]
    est = {k: np.full((n, 3), np.nan) for k in true_pts}
    for f in result["frames"]:
        if f["index"] < n:
            for k, v in f["points"].items():
                est[k][f["index"]] = v
    if to_scene is not None:
        est = {k: to_scene(v) for k, v in est.items()}
    # in view: the sacrum within every camera's image, 5 % from its edges (two views are
    # scored where both see the person; a frame seen by one is a one-view frame)
    in_view = np.isfinite(true_pts["sacrum"][:, 0])
    seen_by = np.zeros(n, int)
    for cam in cams:
        uv = cam.project(np.nan_to_num(true_pts["sacrum"], nan=1e6))
        w, h = cam.size
        inside = (uv[:, 0] > 0.05 * w) & (uv[:, 0] < 0.95 * w) & (uv[:, 1] > 0) & (uv[:, 1] < h)
        in_view &= inside
        seen_by += inside
    tracked = np.isfinite(est["sacrum"][:, 0]) & in_view
    overlap = np.full(n, np.nan)  # the JSON's "weight": Nc / (Nc + Ns + Nm)
    for f in result["frames"]:
        if f["index"] < n:
            overlap[f["index"]] = f["weight"]
    side = len(cams) == 1  # one view: scored swap-tolerant
    err_true = lower_body_error(est, true_pts)
    err_swap = lower_body_error(est, true_pts, allow_swap=True)
    # per joint, in the labelling each frame scores better with (side) or the true one
    swapped = side & (err_swap < err_true - 1e-12)
    joints = {}
    for name in LOWER_BODY:
        own = np.linalg.norm(est[name] - true_pts[name], axis=1)
        other = np.linalg.norm(est[mirror_name(name)] - true_pts[name], axis=1)
        e = np.where(swapped, other, own)
        joints[name] = float(np.nanmean(e[tracked])) if tracked.any() else None
    axis = cams[0].R[2][:2] / np.linalg.norm(cams[0].R[2][:2])
    depth = (est["sacrum"][:, :2] - true_pts["sacrum"][:, :2]) @ axis
    depth = depth[tracked]
    episodes = result["episodes"]
    gait_err = gait_errors(episodes, true_pts, float(truth["fps"]))
    n_tracked = max(int(tracked.sum()), 1)
    row = {
        "trial": run.trial, "variant": run.variant, "setup": run.setup, "seed": run.seed,
        "height_stated_m": height, "height_drawn_m": float(truth["height_m"]),
        "coverage": float(tracked.sum() / max(int(in_view.sum()), 1)),
        "frames_scored": int(tracked.sum()),
        "frames_seen_by_some": int((seen_by > 0).sum()),
        "error_swap_m": _mean(err_swap[tracked]), "error_true_m": _mean(err_true[tracked]),
        "joints_m": joints,
        "depth_bias_m": _mean(depth),
        "depth_spread_m": float(np.std(depth)) if depth.size else None,
        "gait_error": gait_err, "bouts": len(episodes),
        "likelihoods_per_frame": timings.get("likelihoods", 0.0) / n_tracked,
        "overlap_mean": _mean(overlap[tracked]),
        "seconds": round(took, 1),
    }  # fmt: skip
    if keep_dir is not None:
        keep_dir.mkdir(parents=True, exist_ok=True)
        with (keep_dir / f"{run_name(run)}.pkl").open("wb") as fh:
            pickle.dump({"row": row, "track": kept[0]}, fh)
    return row


def run_name(run: Run) -> str:
    """A run's file name stem: trial, variant, set-up and seed."""
    return f"{run.trial}__{run.variant}__{run.setup}__{run.seed}"


def gait_errors(
    episodes: list[dict[str, Any]], true_pts: Mapping[str, np.ndarray], fps: float
) -> dict[str, float | None]:
    """The longest measured bout's gait minus the same computation on the truth's frames."""
    out: dict[str, float | None] = dict.fromkeys(GAIT_KEYS)
    if episodes:
        ep = max(episodes, key=lambda e: e["end_frame"] - e["start_frame"])
        sl = slice(ep["start_frame"], ep["end_frame"] + 1)
        ref = analyze_gait({k: v[sl] for k, v in true_pts.items()}, fps)
        for key in GAIT_KEYS:
            got, want = ep["gait"].get(key), ref.parameters.get(key)
            out[key] = None if got is None or want is None else float(got - want)
    return out


def rescore_gait(kept: Path) -> dict[str, Any]:
    """A run kept by ``--keep-tracking``, its gait measured again by the current gait code on
    the same tracking (every other number as stored): gait changes A/B in seconds."""
    with kept.open("rb") as fh:
        stored = pickle.load(fh)  # noqa: S301 - the harness's own files
    row, track = stored["row"], stored["track"]
    _, truth = scene(Run(row["trial"], row["variant"], row["setup"], row["seed"]))
    episodes = [bout_json(b) for b in track.bouts()]
    gait_err = gait_errors(episodes, truth["points"], float(truth["fps"]))
    return {**row, "gait_error": gait_err, "bouts": len(episodes)}


def _mean(x: np.ndarray) -> float | None:
    x = x[np.isfinite(x)]
    return float(x.mean()) if x.size else None


def _fmt(x: float | None, digits: int = 3) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def table(rows: list[dict[str, Any]]) -> str:
    """One markdown line per trial x variant x set-up, means over its seeds."""
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["trial"], r["variant"], r["setup"]), []).append(r)
    head = (
        "| trial | variant | setup | seeds | coverage | error (m) | true-label (m) | "
        "depth bias / spread (m) | cadence err | speed err | step len err | DS err | lik/frame |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for (trial, variant, setup), rs in sorted(groups.items()):

        def m(key: str, sub: str | None = None, rs: list[dict[str, Any]] = rs) -> float | None:
            vals = [(r[key][sub] if sub else r[key]) for r in rs]
            vals = [v for v in vals if v is not None]
            return float(np.mean(vals)) if vals else None

        err = "error_true_m" if setup == "two" else "error_swap_m"
        lines.append(
            f"| {trial} | {variant} | {setup} | {','.join(str(r['seed']) for r in rs)} | "
            f"{_fmt(m('coverage'), 2)} | {_fmt(m(err))} | {_fmt(m('error_true_m'))} | "
            f"{_fmt(m('depth_bias_m'))} / {_fmt(m('depth_spread_m'))} | "
            f"{_fmt(m('gait_error', 'cadence_spm'), 1)} | "
            f"{_fmt(m('gait_error', 'speed_mps'), 3)} | "
            f"{_fmt(m('gait_error', 'step_length_m'), 3)} | "
            f"{_fmt(m('gait_error', 'double_support_pct'), 1)} | "
            f"{_fmt(m('likelihoods_per_frame'), 0)} |"
        )
    return head + "\n".join(lines) + "\n"


def compare(before: list[dict[str, Any]], after: list[dict[str, Any]]) -> str:
    """One markdown line per run found in both: the error, depth bias, cadence and speed
    errors before -> after (the decision log's before/after)."""

    def key(r: dict[str, Any]) -> tuple[str, str, str, int]:
        return (r["trial"], r["variant"], r["setup"], r["seed"])

    old = {key(r): r for r in before}
    lines = [
        "| trial | variant | setup | seed | error (m) | depth bias (m) | cadence err | speed err |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in after:
        b = old.get(key(r))
        if b is None:
            continue
        err = "error_true_m" if r["setup"] == "two" else "error_swap_m"
        cells = [
            (b[err], r[err], 3),
            (b["depth_bias_m"], r["depth_bias_m"], 3),
            (b["gait_error"]["cadence_spm"], r["gait_error"]["cadence_spm"], 1),
            (b["gait_error"]["speed_mps"], r["gait_error"]["speed_mps"], 3),
        ]
        pairs = " | ".join(f"{_fmt(x, d)} -> {_fmt(y, d)}" for x, y, d in cells)
        lines.append(f"| {r['trial']} | {r['variant']} | {r['setup']} | {r['seed']} | {pairs} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "--trials",
        nargs="+",
        default=["normative"],
        help="trial file names in ../shared/data/mocap, 'normative', or 'all'",
    )
    ap.add_argument("--variants", nargs="+", default=["plain"], choices=sorted(VARIANTS))
    ap.add_argument("--setups", nargs="+", default=["side", "two"], choices=list(SETUPS))
    ap.add_argument("--seeds", nargs="+", type=int, default=[6, 7])
    ap.add_argument("--height-error-cm", type=float, default=2.0)
    ap.add_argument(
        "--config",
        type=json.loads,
        default={},
        help="TrackerConfig fields as JSON, e.g. '{\"retrack_frames\": 0}'; the IPF's "
        'as a dict, e.g. \'{"ipf": {"M": 40}}\'',
    )
    ap.add_argument("--jsonl", type=Path, help="append every run's numbers to this file")
    ap.add_argument("--markdown", type=Path, help="write the table to this file")
    ap.add_argument(
        "--from-jsonl",
        type=Path,
        nargs="+",
        help="tabulate runs stored by --jsonl instead of running any",
    )
    ap.add_argument(
        "--against",
        type=Path,
        nargs="+",
        help="with --from-jsonl: compare run by run with these stored runs (before -> after)",
    )
    ap.add_argument(
        "--keep-tracking",
        type=Path,
        metavar="DIR",
        help="pickle each run's tracking (numbers, no image) with its row into DIR",
    )
    ap.add_argument(
        "--rescore-gait",
        type=Path,
        nargs="+",
        metavar="PKL",
        help="runs kept by --keep-tracking: measure their gait again with the current code",
    )
    args = ap.parse_args(argv)  # fmt: skip
    if args.rescore_gait:
        rows = [rescore_gait(p) for p in sorted(args.rescore_gait)]
        for row in rows:
            if args.jsonl:
                with args.jsonl.open("a") as fh:
                    fh.write(json.dumps(row) + "\n")
        print(table(rows))
        return 0
    if args.from_jsonl:
        stored = [json.loads(line) for f in args.from_jsonl for line in f.read_text().splitlines()]
        if args.against:
            base = [json.loads(line) for f in args.against for line in f.read_text().splitlines()]
            print(compare(base, stored))
        else:
            print(table(stored))
        return 0
    _same_tree()
    trials = [t for t in args.trials if t != "all"]
    if "all" in args.trials:
        trials += list(WALKING_TRIALS) + ["normative"]
    fields = dict(args.config)
    if isinstance(fields.get("ipf"), dict):  # the IPF's own fields, e.g. '{"ipf": {"M": 40}}'
        fields["ipf"] = dataclasses.replace(TrackerConfig().ipf, **fields["ipf"])
    config = TrackerConfig(**fields)
    rows = []
    for trial in trials:
        for variant in args.variants:
            if trial == "normative" and variant != "plain":
                continue
            for setup in args.setups:
                if SIDE_ONLY & VARIANTS[variant].keys() and setup != "side":
                    continue
                for seed in args.seeds:
                    row = evaluate(
                        Run(trial, variant, setup, seed), config, args.height_error_cm,
                        keep_dir=args.keep_tracking,
                    )  # fmt: skip
                    rows.append(row)
                    print(json.dumps(row), flush=True)
                    if args.jsonl:
                        with args.jsonl.open("a") as fh:
                            fh.write(json.dumps(row) + "\n")
    text = table(rows)
    print(text)
    if args.markdown:
        args.markdown.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
