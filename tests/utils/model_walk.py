"""A walk of the tracker's own body model: DOF configurations on the normative curves.

For tests that track silhouettes rendered from the model itself (no model
mismatch): the hips, knees and ankles follow
`gaitwatch.synth.normative_walk.angle_curve`, the right leg half a cycle
behind, the arms swing in antiphase, the lowest foot point is on the floor.
"""

from __future__ import annotations

import numpy as np

from gaitwatch.synth.normative_walk import angle_curve
from gaitwatch.tracker.body_model import DOF_INDEX, BodyModel


def model_walk(
    model: BodyModel,
    n: int,
    x0: float,
    t0: float = 0.0,
    fps: float = 20.0,
    speed_mps: float = 0.9,
    cadence_spm: float = 90.0,
) -> np.ndarray:
    """(n, 31) configurations of a walk along +x from ``x0``, sampled at ``fps`` from ``t0``."""
    t = t0 + np.arange(n) / fps
    phase = (t * cadence_spm / 120.0) % 1.0
    Q = np.repeat(model.neutral(0.0, 0.0, 0.0)[None, :], n, axis=0)
    Q[:, 0] = x0 + speed_mps * (t - t0)
    for side, offset in (("l", 0.0), ("r", 0.5)):
        p = (phase + offset) % 1.0
        for joint in ("hip", "knee", "ankle"):
            Q[:, DOF_INDEX[f"{side}_{joint}_flexion"]] = angle_curve(joint, p)
        Q[:, DOF_INDEX[f"{side}_shoulder_flexion"]] = -15.0 * np.cos(2 * np.pi * p)
    return model.ground(model.clamp(Q))
