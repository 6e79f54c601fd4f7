"""Steps and strides a lone camera saw end-on: walked toward it or away from it.

One camera places a person across its view to a pixel, but their distance
only through their apparent size, and the tracker's depth lags a walker who
comes toward the camera or goes away. A stride walked along the camera's line
of sight then reads short and slow. In the harness's corner-camera runs (seeds
6-9, 58 strides; `scripts/stride_angles.py --without-rule` on runs kept by
`scripts/evaluate.py --setups corner --keep-tracking`), strides walked less
than 40 degrees off the camera's ray read up to 35 % slow (26 of 28 by more
than 2 %), and those walked at 40 degrees or more within -7.6..+5.9 %. So with
one camera, a row whose walking direction, read from the tracked pelvis over
about a stride, is within `END_ON_DEG` of the ray to the walker has its
length and speed left out. The cadence, a timing, is kept.

The direction is read from the tracked path, whose depth lags too: strides
truly walked under 40 degrees off the ray read 26-50 degrees on the tracked
path (2 of 28 at 45 or more), hence the threshold of 45. The before/after is
in the decision log's round 12.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: A row walked within this angle of the lone camera's ray to the walker is end-on.
END_ON_DEG = 45.0
#: The walking direction is read over this span around a row's middle (about a stride).
DIRECTION_WINDOW_S = 1.1
#: Over the window the pelvis must travel this far for a direction to be read (m).
MIN_TRAVEL_M = 0.3


def walk_to_ray_deg(sacrum: Array, center: Array, mid: float, fps: float) -> float | None:
    """Angle between the floor direction walked around frame ``mid`` and the camera's ray to
    the walker there, 0 (straight at or away from it) to 90 (across); None where the pelvis
    is not tracked both ends of the window or hardly moves."""
    T = sacrum.shape[0]
    half = 0.5 * DIRECTION_WINDOW_S * fps
    a = int(np.clip(np.floor(mid - half), 0, T - 1))
    b = int(np.clip(np.ceil(mid + half), 0, T - 1))
    m = int(np.clip(round(mid), 0, T - 1))
    pa, pb, pm = sacrum[a, :2], sacrum[b, :2], sacrum[m, :2]
    if not (np.isfinite(pa).all() and np.isfinite(pb).all() and np.isfinite(pm).all()):
        return None
    walked = pb - pa
    ray = pm - np.asarray(center, dtype=float)[:2]
    if np.linalg.norm(walked) < MIN_TRAVEL_M or np.linalg.norm(ray) == 0:
        return None
    cos = abs(float(walked @ ray)) / float(np.linalg.norm(walked) * np.linalg.norm(ray))
    return float(np.degrees(np.arccos(min(1.0, cos))))


def end_on_rows(rows: list[dict[str, Any]], sacrum: Array, center: Array, fps: float) -> list[int]:
    """Indices of the step or stride rows walked within `END_ON_DEG` of the camera's ray."""
    out = []
    for i, r in enumerate(rows):
        mid = 0.5 * (r["start_s"] + r["end_s"]) * fps
        angle = walk_to_ray_deg(sacrum, center, mid, fps)
        if angle is not None and angle < END_ON_DEG:
            out.append(i)
    return out
