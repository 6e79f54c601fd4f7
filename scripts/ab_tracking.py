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
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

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
    args = ap.parse_args()
    if args.compare:
        return compare(*args.compare)
    if args.tree is not None:
        argv = sys.argv[1:]
        i = argv.index("--tree")
        run_in_tree(args.tree, argv[:i] + argv[i + 2 :])
    if args.repeat < 1:
        raise SystemExit(f"--repeat {args.repeat}: give a number of passes >= 1")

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
