#!/usr/bin/env python3
"""Harness runs against a base, cell by cell: the mean change and how far single cells move.

Not part of the package; a measurement for issue 20. Reads `scripts/evaluate.py
--jsonl` files and prints, for each RUNS file against BASE (the same trials,
variants, set-ups and seeds): the cells in common, both means of the lower-body
error (swap-tolerant), the mean change, the worst cell, how many cells moved by
more than ``--cell-mm`` either way, the mean absolute change and the
standard error of the mean change. Run a control
beside a change (a perturbation that should change nothing, e.g. a working
resolution 1 % off) to see how far cells move by chance::

    .venv/bin/python scripts/eval_spread.py docs/eval/issue20-px96-side-seeds6-8.jsonl \\
        docs/eval/issue20-px97-side-seeds6-8.jsonl docs/eval/issue20-px64-side-seeds6-8.jsonl
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path
from typing import Any

Key = tuple[str, str, str, int]


def load(path: Path) -> dict[Key, dict[str, Any]]:
    runs: dict[Key, dict[str, Any]] = {}
    for line in path.read_text().splitlines():
        if line.startswith("{"):
            r = json.loads(line)
            runs[(r["trial"], r["variant"], r["setup"], int(r["seed"]))] = r
    if not runs:
        raise SystemExit(f"{path}: no runs in it; give a file written by evaluate.py --jsonl")
    return runs


def spread(
    base: dict[Key, dict[str, Any]], runs: dict[Key, dict[str, Any]], cell_mm: float
) -> dict[str, Any]:
    keys = [k for k in base if k in runs]
    if not keys:
        raise SystemExit("no cell in common with the base: compare runs of the same harness cells")
    b = {k: 1000.0 * base[k]["error_swap_m"] for k in keys}
    d = {k: 1000.0 * runs[k]["error_swap_m"] - b[k] for k in keys}
    worst = max(keys, key=lambda k: d[k])
    return {
        "cells": len(keys),
        "base_mean_m": round(sum(b.values()) / len(keys) / 1000.0, 4),
        "mean_m": round(
            sum(1000.0 * runs[k]["error_swap_m"] for k in keys) / len(keys) / 1000.0, 4
        ),
        "mean_change_mm": round(sum(d.values()) / len(keys), 2),
        "worst_mm": round(d[worst], 1),
        "worst_cell": " ".join(str(x) for x in worst),
        f"worse_than_{cell_mm:g}_mm": sum(v > cell_mm for v in d.values()),
        f"better_than_{cell_mm:g}_mm": sum(v < -cell_mm for v in d.values()),
        "mean_abs_change_mm": round(sum(abs(v) for v in d.values()) / len(keys), 1),
        # how well the cells' mean change is known: their standard deviation over root n
        "sd_change_mm": round(statistics.stdev(d.values()), 1) if len(keys) > 1 else None,
        "se_mean_change_mm": (
            round(statistics.stdev(d.values()) / len(keys) ** 0.5, 1) if len(keys) > 1 else None
        ),
        "identical_cells": sum(abs(v) < 1e-9 for v in d.values()),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("base", type=Path, help="the runs to compare against (evaluate.py --jsonl)")
    ap.add_argument("runs", type=Path, nargs="+", help="runs of the same cells")
    ap.add_argument("--cell-mm", type=float, default=10.0, help="a cell's change worth counting")
    args = ap.parse_args()
    base = load(args.base)
    for path in args.runs:
        print(json.dumps({"runs": str(path), **spread(base, load(path), args.cell_mm)}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
