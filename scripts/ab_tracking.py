#!/usr/bin/env python3
"""A/B of the tracker between two source trees: timings and the estimates, bit for bit.

Not part of the package; a measurement for issue 20. It renders the bench
scene (`gaitwatch.daemon.bench.make_scene`, a 10 s walk, 640x480, one or two
cameras), segments it into memory, levels a lone camera and tracks it
``--repeat`` times with the shipped defaults (or ``--paper``), after one
untimed pass that loads the compiled kernels. It prints one JSON line: the
tree it ran, each pass's wall and CPU seconds, tracked frames and likelihoods.
``--dofs OUT.npz`` keeps the estimates' DOFs (numbers only, never a mask), and
``--compare A.npz B.npz`` says whether two runs tracked the same DOFs.

``--tree DIR`` runs the package of another checkout instead of this one, e.g.
the commit before a change, so both are measured in the same session::

    git archive BASE | tar -x -C /tmp/base
    for i in 1 2 3; do
      NUMBA_NUM_THREADS=1 .venv/bin/python scripts/ab_tracking.py --tree /tmp/base --dofs /tmp/a.npz
      NUMBA_NUM_THREADS=1 .venv/bin/python scripts/ab_tracking.py --dofs /tmp/b.npz
    done
    .venv/bin/python scripts/ab_tracking.py --compare /tmp/a.npz /tmp/b.npz

On a shared machine compare the CPU seconds with ``NUMBA_NUM_THREADS=1`` (the
work itself) and the wall seconds of alternating runs; print ``uptime``.

``--bench`` runs `gaitwatch bench`'s whole episode (`daemon.bench.run_bench`:
decode, the clip's background, segment, track, gait) ``--repeat`` times in one
process instead, and prints each run's seconds (the first run loads the
compiled kernels; the others are warm, as the daemon's workers are after
their warm-up) with the bench's split of them; with ``--tree`` it runs
another checkout's bench, so two trees alternate::

    for i in 1 2 3; do
      .venv/bin/python scripts/ab_tracking.py --bench --tree /tmp/base --repeat 3
      .venv/bin/python scripts/ab_tracking.py --bench --repeat 3
    done

``--episode`` times the same path without the bench's extras: the bench scene
rendered once, one untimed `analyze_videos` (loads the kernels), then
``--repeat`` timed ones, each one's wall and CPU seconds, and a digest of its
analyze JSON, so two trees' results can be compared byte for byte.

``--components OLD`` times the compiled pieces of this tree against those of
the checkout OLD in one process, alternating call by call (the least noisy
A/B a shared machine allows): the likelihood kernel, the kinematics, the
grounding and the IPF's prediction, on the particles the next IPF layer of
the bench walk would weigh, checking that both give the same arrays.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

PACKAGES = ("tracker", "synth", "daemon", "storage", "api")


def run_in_tree(tree: Path, argv: list[str]) -> None:
    """Re-run this script with ``gaitwatch`` imported from ``tree`` (a checkout or an archive)."""
    missing = [p for p in PACKAGES if not (tree / p).is_dir()]
    if missing:
        raise SystemExit(f"--tree {tree}: no {', '.join(missing)} folder there; give a checkout")
    shim = Path(tempfile.mkdtemp(prefix="gaitwatch-ab-")) / "gaitwatch"
    shim.mkdir()
    for p in PACKAGES:
        (shim / p).symlink_to(tree.resolve() / p)
    env = dict(os.environ, PYTHONPATH=str(shim.parent))
    here = Path(__file__).resolve()
    shared = here.parent.parent.parent / "shared" / "data"
    if shared.is_dir():  # the other tree may not sit beside ../shared
        env.setdefault("GAITWATCH_SHARED_DATA", str(shared))
    os.execve(sys.executable, [sys.executable, str(here), *argv], env)


def compare(a: str, b: str) -> int:
    import numpy as np

    x, y = np.load(a), np.load(b)
    same = x["dofs"].shape == y["dofs"].shape and np.array_equal(
        x["dofs"], y["dofs"], equal_nan=True
    )
    diff = float(np.nanmax(np.abs(x["dofs"] - y["dofs"]))) if not same else 0.0
    out = {"identical": bool(same), "max_abs_dof_diff": diff}
    out["likelihoods"] = [int(x["likelihoods"]), int(y["likelihoods"])]
    print(json.dumps(out))
    return 0 if same else 1


def load_module(name: str, path: Path) -> Any:
    """A module of another checkout, imported under its own name beside this tree's."""
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise SystemExit(f"cannot import {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def components(old: Path, setup: str, rounds: int) -> int:
    """CPU microseconds a particle of each compiled piece, OLD's against this tree's."""
    import statistics

    import numpy as np

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from profile_kernel import particles

    from gaitwatch.tracker import ipf, kinematics, render
    from gaitwatch.tracker.body_model import BodyModel
    from gaitwatch.tracker.config import TrackerConfig

    src = old / "tracker"
    if not src.is_dir():
        raise SystemExit(f"--components {old}: no tracker folder there; give a checkout")
    o_render = load_module("old_render", src / "render.py")
    o_kin = load_module("old_kinematics", src / "kinematics.py")
    o_body = load_module("old_body_model", src / "body_model.py")
    o_body.forward_kinematics = o_kin.forward_kinematics  # its grounding with its kinematics
    o_ipf = load_module("old_ipf", src / "ipf.py")

    obs, model, Q = particles(setup, 30)
    P, ia, ib, rA, rB = model.capsule_points(Q)
    pv = obs.packed
    kargs = (np.ascontiguousarray(P), ia, ib, rA, rB, pv.cams, pv.rois, pv.sils, render.NEAR_M)
    L = np.ascontiguousarray(model._lengths)
    Qc = np.ascontiguousarray(Q)
    o_model, n_model = o_body.BodyModel(model.height_m), BodyModel(model.height_m)
    W = np.random.default_rng(1).random(Q.shape[0])
    axis = np.array([0.6, 0.8])

    def predictor(module: Any, m: Any) -> Any:
        f = module.IntervalParticleFilter(m, TrackerConfig().ipf)
        f.initialise(Q.copy(), W.copy())

        def run() -> Any:
            f.rng = np.random.default_rng(5)  # the same draws each call, as in a frame
            return f.predict(np.zeros(Q.shape[1]), damp_axis=axis, damp=0.33)

        return run

    pieces = {
        "kernel": (lambda: o_render._weigh_serial(*kargs), lambda: render._weigh_serial(*kargs)),
        "kinematics": (lambda: o_kin._fk_serial(Qc, L), lambda: kinematics._fk_serial(Qc, L)),
        "ground": (lambda: o_model.ground(Q), lambda: n_model.ground(Q)),
        "predict": (predictor(o_ipf, o_model), predictor(ipf, n_model)),
    }
    n = Q.shape[0]
    out: dict[str, Any] = {"old": str(old), "particles": n, "rounds": rounds}
    for name, (a, b) in pieces.items():
        ra, rb = a(), b()
        pairs = zip(ra, rb, strict=True) if isinstance(ra, tuple) else [(ra, rb)]
        same = all(np.array_equal(x, y) for x, y in pairs)
        ta, tb = [], []
        for _ in range(rounds):
            for fn, times in ((a, ta), (b, tb)):
                t0 = time.process_time()
                fn()
                times.append(time.process_time() - t0)
        old_us, new_us = (1e6 * statistics.median(t) / n for t in (ta, tb))
        out[name] = {
            "same": bool(same),
            "old_us": round(old_us, 3),
            "new_us": round(new_us, 3),
            "ratio": round(new_us / old_us, 3),
        }
    out["loadavg"] = [round(x, 2) for x in os.getloadavg()]
    print(json.dumps(out))
    return 0 if all(v["same"] for k, v in out.items() if isinstance(v, dict)) else 1


def bench(args: argparse.Namespace) -> int:
    """The bench's whole episode ``--repeat`` times: each run's seconds, cold and warm."""
    import statistics

    import gaitwatch.tracker as package
    from gaitwatch.daemon.bench import run_bench

    c0 = time.process_time()
    out = run_bench(
        setup=args.setup, paper=args.paper, seconds=args.seconds, seed=args.seed,
        repeat=args.repeat,
    )  # fmt: skip
    runs = out["runs_total_s"]
    warm = runs[1:] or runs
    print(
        json.dumps(
            {
                "tree": str(Path(package.__file__).resolve().parent.parent),
                "mode": "bench",
                "config": out["config"],
                "setup": args.setup,
                "runs_total_s": runs,
                "runs_fps": out["runs_fps"],
                "runs_cpu_s": out.get("runs_cpu_s"),
                "cold_total_s": runs[0],
                "warm_total_s": round(statistics.median(warm), 3),
                "warm_rtf": round(statistics.median(warm) / out["walk_s"], 4),
                "seconds": out["seconds"],
                "mpjpe_lower_m": out["mpjpe_lower_m"],
                "likelihoods_per_frame": out["likelihoods_per_frame"],
                "cpu_s_all": round(time.process_time() - c0, 2),
                "loadavg": out["loadavg_1min"],
            }
        )
    )
    return 0


def episode(args: argparse.Namespace) -> int:
    """`analyze_videos` on the bench scene, warm, ``--repeat`` times: seconds and result digest."""
    import hashlib
    import logging
    import statistics

    import numpy as np

    import gaitwatch.tracker as package
    from gaitwatch.daemon.bench import bench_config, make_scene
    from gaitwatch.daemon.offline import analyze_videos, load_calibration_file
    from gaitwatch.daemon.scene_files import read_ground_truth

    logging.disable(logging.WARNING)  # the analysis's warnings are the same every run
    cfg = bench_config(paper=args.paper)
    walls, cpus, digests = [], [], set()
    with tempfile.TemporaryDirectory(prefix="gaitwatch-ab-") as tmp:
        paths, _ = make_scene(
            Path(tmp), trial=None, setup=args.setup, seconds=args.seconds, seed=args.seed
        )
        cams = load_calibration_file(paths.calibration)
        height = float(read_ground_truth(paths.ground_truth).get("height_m") or 1.72)
        for k in range(args.repeat + 1):
            t0, c0 = time.perf_counter(), time.process_time()
            result = analyze_videos(
                paths.videos, cams, height, tracker_config=cfg, rng=np.random.default_rng(args.seed)
            )
            if k == 0:
                continue  # loads the compiled kernels, as a worker's warm-up does
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
            digests.add(hashlib.sha256(json.dumps(result, sort_keys=True).encode()).hexdigest())
    walk_s = result["frames_read"] / result["fps"]
    print(
        json.dumps(
            {
                "tree": str(Path(package.__file__).resolve().parent.parent),
                "mode": "episode",
                "config": "paper" if args.paper else "shipped",
                "setup": args.setup,
                "wall_s": [round(w, 3) for w in walls],
                "cpu_s": [round(c, 3) for c in cpus],
                "rtf_median": round(statistics.median(walls) / walk_s, 4),
                "cpu_median": round(statistics.median(cpus), 3),
                "result_sha256": sorted(digests),
                "loadavg": [round(x, 2) for x in os.getloadavg()],
            }
        )
    )
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--setup", choices=("side", "two"), default="side")
    ap.add_argument("--paper", action="store_true", help="the paper's configuration")
    ap.add_argument("--seconds", type=float, default=10.0, help="length of the walk (bench: 10)")
    ap.add_argument("--repeat", type=int, default=3, help="timed tracking passes")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tree", type=Path, help="run the gaitwatch package of this checkout")
    ap.add_argument("--dofs", help="write the estimates' DOFs (numbers only) to this .npz")
    ap.add_argument("--compare", nargs=2, metavar="NPZ", help="compare two --dofs files")
    ap.add_argument("--components", type=Path, metavar="OLD", help="time pieces against OLD's")
    ap.add_argument("--rounds", type=int, default=15, help="--components: alternations")
    ap.add_argument("--bench", action="store_true", help="time the bench's whole episode")
    ap.add_argument("--episode", action="store_true", help="time analyze_videos, warm")
    args = ap.parse_args()
    if args.compare:
        return compare(*args.compare)
    if args.components is not None:
        return components(args.components, args.setup, args.rounds)
    if args.tree is not None:
        argv = sys.argv[1:]
        i = argv.index("--tree")
        run_in_tree(args.tree, argv[:i] + argv[i + 2 :])
    if args.repeat < 1:
        raise SystemExit(f"--repeat {args.repeat}: give a number of passes >= 1")
    if args.bench:
        return bench(args)
    if args.episode:
        return episode(args)

    import numpy as np

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from profile_tracker import paper_config, segment_scene

    import gaitwatch.tracker as package
    from gaitwatch.tracker.floor_level import level_cameras
    from gaitwatch.tracker.hindsight import track_frames
    from gaitwatch.tracker.pipeline import SequenceTracker, TrackerConfig

    cfg = paper_config() if args.paper else TrackerConfig()
    frames, cams, height = segment_scene(args.setup, args.seconds, args.seed)
    cams = level_cameras(cams, frames, height, cfg).cameras

    def track() -> tuple[list, SequenceTracker]:
        tracker = SequenceTracker(cams, height, cfg, np.random.default_rng(args.seed))
        return list(track_frames(tracker, frames)), tracker

    track()  # loads (or compiles) the kernels outside the measurement
    walls, cpus = [], []
    for _ in range(args.repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        est, tracker = track()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    n = sum(e is not None for e in est)
    if args.dofs:
        dofs = np.array([e.dof if e is not None else np.full(31, np.nan) for e in est])
        np.savez(args.dofs, dofs=dofs, likelihoods=tracker.likelihood_evaluations)
    import numba

    print(
        json.dumps(
            {
                "tree": str(Path(package.__file__).resolve().parent.parent),
                "config": "paper" if args.paper else "shipped",
                "setup": args.setup,
                "threads": numba.get_num_threads(),
                "frames_tracked": n,
                "likelihoods": tracker.likelihood_evaluations,
                "wall_s": [round(w, 3) for w in walls],
                "cpu_s": [round(c, 3) for c in cpus],
                "fps_median": round(n / sorted(walls)[len(walls) // 2], 2),
                "loadavg": [round(x, 2) for x in os.getloadavg()],
            }
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
