"""`gaitwatch bench`: the speed and accuracy benchmark (spec section 7)."""

from __future__ import annotations

import argparse
import json

HELP = "speed and accuracy of the IPF tracker on a scene rendered from motion capture"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--trial", help="mocap file name in ../shared/data/mocap (default: overground walk)"
    )
    p.add_argument("--setup", choices=("side", "two"), default="side", help="one or two cameras")
    p.add_argument("--M", type=int, default=81, help="selected particles (paper: 81)")
    p.add_argument(
        "--interval", type=float, default=10.0, help="interval width, degrees (paper: 10)"
    )
    p.add_argument(
        "--working-px", type=float, default=96.0, help="person height at working resolution"
    )
    p.add_argument("--threads", type=int, help="numba threads (default: all cores)")
    p.add_argument("--seconds", type=float, help="lengthen the walk by repeating gait cycles")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--sweep",
        action="store_true",
        help="also vary particles (729/6561/59049), cameras, resolution and threads",
    )


def run(args: argparse.Namespace) -> int:
    from gaitwatch.daemon.bench import SWEEP, run_bench

    base = {
        "trial": args.trial,
        "setup": args.setup,
        "M": args.M,
        "interval_deg": args.interval,
        "target_px": args.working_px,
        "threads": args.threads,
        "seconds": args.seconds,
        "seed": args.seed,
    }
    if args.sweep:
        for change in SWEEP:
            print(json.dumps({"sweep": change, **run_bench(**{**base, **change})}), flush=True)
    print(json.dumps(run_bench(**base)), flush=True)
    return 0
