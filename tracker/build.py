"""The person's build: how thick the limbs and torso are, from the silhouettes' area.

Segment lengths follow from the given height (`body_model.BodyShape`), but
girth does not, and a thin model inside a heavy person's silhouette leaves
pixels unexplained that it then chases with its pose: side-on, it turns to
show its wider front. A heavy walker (limbs x1.2, torso x1.3 of the average
flesh) tracked with the average build had a lower-body error of 0.091 m,
0.064 m with its own; over six mocap trials x six seeds the estimated build
took the side-view error from 0.083 to 0.081 m and two views from 0.050 to
0.049 m.

The likelihood itself is a poor judge of girth: fatter limbs also cover a
misplaced leg, so the best weight asked for limbs x1.2-1.3 on every walker.
Area is a better one: the model's projected area at a frame's estimate
hardly depends on the exact pose, and it grows with the girth. The areas of
a few frames are summed for each candidate build; the build whose area is
nearest the silhouettes' is kept for the rest of the sequence.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.body_model import BodyModel
from gaitwatch.tracker.likelihood import FrameObservation

# Girth factors b: the limbs' flesh radii are scaled by b, the torso's by
# 1 + 1.5 (b - 1) (a heavier person carries more of the extra on the trunk).
BUILDS: tuple[float, ...] = (0.85, 0.9, 0.95, 1.0, 1.05, 1.1, 1.15, 1.2, 1.25, 1.3, 1.35)


def torso_girth(build: float) -> float:
    """The torso's girth factor for a build factor (the limbs take the build itself)."""
    return 1.0 + 1.5 * (build - 1.0)


class BuildEstimate:
    """Chooses a build from the silhouettes' area over a few tracked frames.

    ``observe`` is called once per tracked frame with the frame's estimate;
    the first ``start`` calls are skipped (the model's heading may still be
    settling), the next ``frames`` gather the areas, and the last of them
    returns the chosen model. Fewer than two builds: nothing to choose.
    """

    def __init__(
        self, height_m: float, builds: Sequence[float], frames: int = 5, start: int = 0
    ) -> None:
        if frames < 1:
            raise ValueError(f"frames={frames}: need at least one frame to measure the build")
        self.builds = tuple(float(b) for b in builds)
        self.models = [
            BodyModel(height_m, limb_girth=b, torso_girth=torso_girth(b)) for b in self.builds
        ]
        self.model_area = np.zeros(len(self.models))
        self.silhouette_area = 0.0
        self.seen = -int(start)
        self.renders = 0  # configurations rendered so far (one per build per gathered frame)
        self.needed = frames if len(self.models) > 1 else 0

    @property
    def pending(self) -> bool:
        """Whether frames are still to be observed."""
        return self.seen < self.needed

    def area_ratios(self) -> NDArray[np.float64]:
        """Model area / silhouette area of each build over the gathered frames."""
        return self.model_area / max(self.silhouette_area, 1.0)

    def observe(self, obs: FrameObservation, q: NDArray[np.float64]) -> BodyModel | None:
        """Add one frame's areas at estimate ``q`` (31,); the chosen model on the last frame."""
        if not self.pending:
            return None
        self.seen += 1
        if self.seen <= 0:
            return None
        for i, model in enumerate(self.models):
            for nc, ns, nm in obs.counts(model, q[None, :]):
                self.model_area[i] += float(nc[0] + nm[0])
                if i == 0:
                    self.silhouette_area += float(nc[0] + ns[0])
        self.renders += len(self.models)
        if self.pending:
            return None
        ratio = np.maximum(self.area_ratios(), 1e-6)
        return self.models[int(np.argmin(np.abs(np.log(ratio))))]
