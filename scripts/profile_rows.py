#!/usr/bin/env python3
"""The share of a particle's raster rows that each capsule group takes, at the bench's view.

Not part of the package; a measurement for issue 20 (what a factored render,
the upper body drawn once for several leg poses, could save). It places the
model's standing figure where the bench camera sees the floor at 80 % of the
image height, projects its 17 capsules and prints each capsule's rows (its
projected vertical extent, which the kernel's span loop walks) and the legs'
share (`body_model.LEG_CAPSULES`: thighs, shanks, feet).

Usage::

    .venv/bin/python scripts/profile_rows.py [--height 1.72]
"""

from __future__ import annotations

import argparse
import json
import logging
import tempfile
from pathlib import Path

import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--height", type=float, default=1.72, help="the figure's height, m")
    args = ap.parse_args()

    from gaitwatch.daemon.bench import make_scene
    from gaitwatch.daemon.offline import load_calibration_file
    from gaitwatch.tracker.body_model import CAPSULE_NAMES, LEG_CAPSULES, BodyModel
    from gaitwatch.tracker.render import project_capsules

    logging.disable(logging.INFO)
    with tempfile.TemporaryDirectory(prefix="gaitwatch-rows-") as tmp:
        paths, _ = make_scene(Path(tmp), trial=None, setup="side", seconds=2.0, seed=0)
        cam = load_calibration_file(paths.calibration)[0]
    model = BodyModel(args.height)
    w, h = cam.size
    spot = cam.floor_point(np.array([0.5 * w, 0.8 * h]))
    q = model.ground(model.neutral(float(spot[0]), float(spot[1])))
    a, b, ra, rb = project_capsules(cam, *model.capsules(q))
    top = np.minimum(a[..., 1] - ra, b[..., 1] - rb).ravel()
    bottom = np.maximum(a[..., 1] + ra, b[..., 1] + rb).ravel()
    rows = np.ceil(bottom - top)
    legs = {i for caps in LEG_CAPSULES.values() for i in caps}
    leg_rows = float(sum(rows[i] for i in legs))
    print(
        json.dumps(
            {
                "rows": {name: int(r) for name, r in zip(CAPSULE_NAMES, rows, strict=True)},
                "total_rows": int(rows.sum()),
                "leg_rows": int(leg_rows),
                "leg_share": round(leg_rows / float(rows.sum()), 3),
            }
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
