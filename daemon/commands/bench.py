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
    p.add_argument(
        "--config",
        type=_config_json,
        default=None,
        metavar="JSON",
        help="developer option: TrackerConfig fields to change, as scripts/evaluate.py --config "
        'takes them, e.g. \'{"refine_M": 0}\' or \'{"ipf": {"M": 40}}\'',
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


def _config_json(text: str) -> dict[str, object]:
    """--config's JSON object; anything else is refused with what to give."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not JSON ({exc.msg}); give an object, e.g. '{{\"refine_M\": 0}}'"
        ) from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(
            f"{text!r}: give a JSON object of TrackerConfig fields, e.g. '{{\"refine_M\": 0}}'"
        )
    return value


def run(args: argparse.Namespace) -> int:
    from gaitwatch.daemon.bench import SWEEP, bench_config, run_bench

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
        "config": args.config,
    }
    try:  # an unknown field is named before a scene is rendered
        bench_config(paper=args.paper, fields=args.config)
    except (TypeError, ValueError) as exc:
        raise SystemExit(f"--config: {exc}") from None
    if args.sweep:
        for change in SWEEP:
            print(json.dumps({"sweep": change, **run_bench(**{**base, **change})}), flush=True)
    print(json.dumps(run_bench(**base)), flush=True)
    return 0
