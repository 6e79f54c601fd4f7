"""Accuracy of tracked points against ground truth: the numbers the acceptance reports.

MPJPE (mean per-joint position error) over the lower body (hips, knees,
ankles), per frame and over frames. A single side view cannot always tell
the left leg from the right, so `lower_body_error` can also score each frame
with the legs swapped and keep the better labelling.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.joints import LOWER_BODY, mirror_name


def lower_body_error(
    estimate: Mapping[str, NDArray[np.float64]],
    truth: Mapping[str, NDArray[np.float64]],
    *,
    allow_swap: bool = False,
) -> NDArray[np.float64]:
    """Per-frame mean lower-body joint error (T,) in metres; NaN where either side is missing.

    Parameters
    ----------
    estimate, truth : mapping name -> (T, 3)
        Trajectories on the same frames.
    allow_swap : bool
        Score each frame also with l_/r_ exchanged in the estimate and keep the
        smaller error (the side-view convention of the acceptance).
    """
    est = np.stack([np.asarray(estimate[n], np.float64) for n in LOWER_BODY], axis=1)
    gt = np.stack([np.asarray(truth[n], np.float64) for n in LOWER_BODY], axis=1)
    err = np.linalg.norm(est - gt, axis=2).mean(axis=1)
    if allow_swap:
        sw = np.stack(
            [np.asarray(estimate[mirror_name(n)], np.float64) for n in LOWER_BODY], axis=1
        )
        err = np.fmin(err, np.linalg.norm(sw - gt, axis=2).mean(axis=1))
        err[~np.isfinite(est).all(axis=(1, 2)) | ~np.isfinite(gt).all(axis=(1, 2))] = np.nan
    return err


def mean_error(errors: NDArray[np.float64]) -> float | None:
    """Mean over the frames where an error exists; None when none does."""
    e = np.asarray(errors, np.float64)
    e = e[np.isfinite(e)]
    return float(e.mean()) if e.size else None
