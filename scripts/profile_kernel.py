#!/usr/bin/env python3
"""The likelihood kernel alone, A/B: the fused `render.weigh_counts` against the plain path.

Not part of the package; a measurement for issue 20. It renders the bench
scene (`gaitwatch.daemon.bench.make_scene`, 640x480, one or two cameras),
segments it in memory, tracks its first ``--frames`` tracked frames with the
shipped defaults and takes the particles the next IPF layer would weigh
(M x I of them, realistic poses). Then, alternating the two ``--repeat``
times and reporting medians of the CPU time per particle:

* ``plain``: `render.project_capsule_points` + `render.overlap_counts` per
  camera (what `FrameObservation.counts` called before the fused kernel);
* ``fused``: `render.weigh_counts`, every camera in one compiled call;
* ``fk``: `kinematics.forward_kinematics` of the same particles.

It checks that both paths give the same counts. ``--calls`` also times the
wall-clock cost of one call on small batches (1, 12, 81, 972 particles) on
one thread and on all threads: on a shared machine a parallel call waits for
every thread to be scheduled. CPU times come from ``time.process_time``
(this process's threads together), so run it with ``NUMBA_NUM_THREADS=1`` for
the work per particle; ``uptime`` is printed beside the numbers.

Usage::

    NUMBA_NUM_THREADS=1 .venv/bin/python scripts/profile_kernel.py [--setup two] [--calls]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from collections.abc import Callable

import numba
import numpy as np


def particles(setup: str, frames: int, seed: int = 0):  # type: ignore[no-untyped-def]
    """A frame observation and the (M * I, 31) particles the next IPF layer would weigh."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from profile_tracker import segment_scene

    from gaitwatch.tracker.floor_level import level_cameras
    from gaitwatch.tracker.likelihood import FrameObservation
    from gaitwatch.tracker.pipeline import SequenceTracker, TrackerConfig

    masks, cams, height = segment_scene(setup, None, seed)
    cfg = TrackerConfig()
    cams = level_cameras(cams, masks, height, cfg).cameras
    tracker = SequenceTracker(cams, height, cfg, np.random.default_rng(seed))
    tracked, index = 0, 0
    while tracked < frames and index < len(masks) - 1:
        tracked += tracker.step(masks[index]) is not None
        index += 1
    obs = FrameObservation.from_masks(masks[index], cams, cfg.target_px)
    return obs, tracker.model, tracker.ipf.predict()


def cpu_us(fn: Callable[[], object], n: int) -> float:
    """CPU microseconds per particle of one call."""
    t0 = time.process_time()
    fn()
    return 1e6 * (time.process_time() - t0) / n


def wall_us(fn: Callable[[], object], calls: int) -> float:
    """Median wall-clock microseconds of one call."""
    out = []
    for _ in range(calls):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return 1e6 * statistics.median(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--setup", choices=("side", "two"), default="side")
    ap.add_argument("--frames", type=int, default=30, help="tracked frames before the snapshot")
    ap.add_argument("--repeat", type=int, default=9, help="alternating A/B rounds")
    ap.add_argument("--calls", action="store_true", help="also time small batches per call")
    args = ap.parse_args()

    from gaitwatch.tracker.render import (
        overlap_counts,
        project_capsule_points,
        weigh_counts,
    )

    obs, model, Q = particles(args.setup, args.frames)
    caps = model.capsule_points(Q)
    P, ia, ib, rA, rB = caps

    def plain() -> list:
        out = []
        for v in obs.views:
            a, b, ra, rb = project_capsule_points(v.camera, P, ia, ib, rA, rB)
            out.append(overlap_counts(v.silhouette, a, b, ra, rb))
        return out

    def fused() -> tuple:
        return weigh_counts(obs.packed, *caps)

    def fk() -> object:
        return model.extended_points(Q)

    want, got = plain(), fused()
    same = all(
        np.array_equal(nc, got[0][v]) and np.array_equal(nm, got[1][v])
        for v, (nc, _, nm) in enumerate(want)
    )
    n = Q.shape[0]
    rounds: dict[str, list[float]] = {"plain": [], "fused": [], "fk": []}
    for _ in range(args.repeat):
        for name, fn in (("plain", plain), ("fused", fused), ("fk", fk)):
            rounds[name].append(cpu_us(fn, n))
    out: dict[str, object] = {
        "setup": args.setup,
        "particles": n,
        "threads": numba.get_num_threads(),
        "same_counts": same,
        "cpu_us_per_particle_median": {
            k: round(statistics.median(v), 3) for k, v in rounds.items()
        },
        "cpu_us_per_particle_all": {k: [round(x, 2) for x in v] for k, v in rounds.items()},
        "plain_over_fused": round(
            statistics.median(rounds["plain"]) / statistics.median(rounds["fused"]), 2
        ),
        "loadavg": os.getloadavg(),
    }
    if args.calls:
        from gaitwatch.tracker import kinematics, render

        calls = {}
        for k in (1, 12, 81, 972):
            Pk = np.ascontiguousarray(P[:k])
            row = {}
            for mode in ("serial", "parallel"):
                # both paths at this batch size, whatever the thresholds say
                saved = render.PARALLEL_MIN, kinematics.PARALLEL_MIN
                render.PARALLEL_MIN = kinematics.PARALLEL_MIN = 1 if mode == "parallel" else 1 << 60
                try:
                    row[f"weigh_{mode}_us"] = round(
                        wall_us(lambda Pk=Pk: weigh_counts(obs.packed, Pk, ia, ib, rA, rB), 200), 1
                    )
                    row[f"fk_{mode}_us"] = round(
                        wall_us(lambda k=k: model.extended_points(Q[:k]), 200), 1
                    )
                finally:
                    render.PARALLEL_MIN, kinematics.PARALLEL_MIN = saved
            calls[str(k)] = row
        out["wall_us_per_call_median"] = calls
        out["loadavg_after"] = os.getloadavg()
    print(json.dumps(out, indent=1))
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
