"""`gaitwatch bench`: the speed and accuracy benchmark (spec section 7)."""

from __future__ import annotations

import argparse
import json

HELP = "speed and accuracy of the tracker (shipped defaults, or --paper) on a rendered mocap walk"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--trial", help="mocap file name in ../shared/data/mocap (default: overground walk)"
    )
    p.add_argument("--setup", choices=("side", "two"), default="side", help="one or two cameras")
    p.add_argument(
        "--paper",
        action="store_true",
        help="the paper's configuration (M = 81, I = 81, 10 degrees, no additions, no hindsight) "
        "instead of the shipped defaults",
    )
    p.add_argument("--M", type=int, help="selected particles (default: the configuration's, 81)")
    p.add_argument(
        "--interval",
        type=float,
        help="interval width, degrees (default: the configuration's: shipped 20, paper 10)",
    )
    p.add_argument(
        "--working-px", type=float, help="person height at working resolution (default 96)"
    )
    p.add_argument("--threads", type=int, help="numba threads (default: all cores)")
    p.add_argument(
        "--seconds", type=float, default=10.0, help="length of the walk in seconds (default 10)"
    )
    p.add_argument(
        "--repeat", type=int, default=1, help="analyse the scene this many times; median times"
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--sweep",
        action="store_true",
        help="also the paper's configuration, two cameras, M = 27, 160 px and 1 or 2 threads",
    )


def run(args: argparse.Namespace) -> int:
    from gaitwatch.daemon.bench import SWEEP, run_bench

    if args.repeat < 1:
        raise SystemExit(f"--repeat {args.repeat}: give a number of runs >= 1")
    if args.seconds is not None and args.seconds <= 0:
        raise SystemExit(f"--seconds {args.seconds:g}: give the walk's length in seconds, > 0")
    base = {
        "trial": args.trial,
        "setup": args.setup,
        "paper": args.paper,
        "M": args.M,
        "interval_deg": args.interval,
        "target_px": args.working_px,
        "threads": args.threads,
        "seconds": args.seconds,
        "seed": args.seed,
        "repeat": args.repeat,
    }
    if args.sweep:
        for change in SWEEP:
            print(json.dumps({"sweep": change, **run_bench(**{**base, **change})}), flush=True)
    print(json.dumps(run_bench(**base)), flush=True)
    return 0
