"""The walker calibration A/B: an older version of the module against this tree's, same masks.

Both versions calibrate the same rendered and segmented walks
(`eval_walker_calibration.py`'s cases) in one process, so nothing else that
changes in a shared checkout between two runs (segmentation, rendering) enters
the comparison::

    git show REV:tracker/walker_calibration.py > /tmp/walker_calibration_old.py
    .venv/bin/python scripts/ab_walker_calibration.py /tmp/walker_calibration_old.py \\
        --seeds 40 50 [--body stooped]

Every case is calibrated with its focal length given, and the oblique cases
(4-7) with it estimated too; the summary is per group, old then new.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from eval_walker_calibration import BODIES, CASES, SEGMENTATIONS, render, segment  # noqa: E402

from gaitwatch.tracker import walker_calibration as new  # noqa: E402


def load(path: Path) -> ModuleType:
    spec = importlib.util.spec_from_file_location("walker_calibration_old", path)
    if spec is None or spec.loader is None:
        raise SystemExit(f"{path}: not a Python module")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("old", type=Path, help="the older tracker/walker_calibration.py")
    ap.add_argument("--seeds", type=int, nargs="+", default=[40, 50])
    ap.add_argument("--body", default="default", choices=BODIES)
    ap.add_argument(
        "--segmentation", choices=SEGMENTATIONS, default="product",
        help="product: as calibrate walker / analyze segment (default); lead-in: the old way",
    )  # fmt: skip
    args = ap.parse_args(argv)
    versions = (("old", load(args.old)), ("new", new))
    rows: dict[str, list[tuple]] = {"old": [], "new": []}
    for seed in args.seeds:
        for i, case in enumerate(CASES):
            scene, cam, _, height = render(case, 5.0, 20.0, seed + i, body=args.body)
            masks = segment(scene.frames[0], args.segmentation)[scene.lead_in_frames :]
            tilt, roll = new.pose_angles(cam)
            line = (
                f"case {i} seed {seed + i} ({case.cam_h} m, {case.tilt} deg, walk {case.walk_deg}):"
            )
            for name, mod in versions:
                for given in (True,) if case.focal_given else (True, False):
                    r = mod.calibrate_walker(
                        masks, case.size, round(height, 2) + case.height_err,
                        focal_px=case.focal if given else None,
                    )  # fmt: skip
                    tag = name if given else f"{name}/est"
                    if r.camera is None and not np.isfinite(r.height_m):
                        line += f" {tag} refused;"
                        continue
                    e = (100 * (r.height_m - cam.center[2]), r.pitch_deg - tilt,
                         r.roll_deg - roll, 100 * (r.focal_px / case.focal - 1),
                         100 * r.sigma.get("height_m", np.nan), r.camera is None)  # fmt: skip
                    rows[name].append((i, given, *e))
                    line += (f" {tag} {e[0]:+.1f}cm {e[1]:+.2f} {e[2]:+.2f} f{e[3]:+.1f}% "
                             f"sd{e[4]:.1f}{' REFUSED' if e[5] else ''};")  # fmt: skip
            print(line, flush=True)
    for name, _ in versions:
        given = [r for r in rows[name] if r[1]]
        a = np.array([r[2:7] for r in given], float)
        square = np.array([r[0] < 4 for r in given])
        ok = (np.abs(a[:, 0]) <= 3) & (np.abs(a[:, 1]) <= 1) & (np.abs(a[:, 2]) <= 1)
        for label, sel in (("square-on (cases 0-3)", square), ("oblique (cases 4-7)", ~square)):
            b = a[sel]
            z = np.abs(b[:, 0]) / b[:, 4]
            print(
                f"{name} focal given, {label}: {ok[sel].sum()}/{sel.sum()} within 3 cm / 1 deg; "
                f"rms height {np.sqrt(np.mean(b[:, 0] ** 2)):.1f} cm, worst "
                f"{np.max(np.abs(b[:, 0])):.1f} cm; rms tilt {np.sqrt(np.mean(b[:, 1] ** 2)):.2f}, "
                f"worst {np.max(np.abs(b[:, 1])):.2f} deg; "
                f"worst roll {np.max(np.abs(b[:, 2])):.2f}; "
                f"|err|/sigma height median {np.median(z):.2f}, max {np.max(z):.2f}"
            )
        est = [r for r in rows[name] if not r[1]]
        accepted = [r for r in est if not r[7]]
        print(
            f"{name} focal estimated (cases 4-7): {len(accepted)} of {len(est)} accepted"
            + "".join(f"; focal {r[5]:+.1f} % (sigma height {r[6]:.1f} cm)" for r in accepted)
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
