"""The opening frames of each tracked stretch, tracked again backwards once the tracker has settled.

The frames right after an initial search are the tracker's worst. The grid
search fits one silhouette with the average build, a heading the legs leave
ambiguous and, seen side-on, a guess at which leg is forward (a side view's
silhouette is the same with the near or the far leg ahead). Over the next
frames the build is chosen (`build.BuildEstimate`), the heading pull finds
the walk's axis, the depth cues settle, and the model falls into phase as
the legs cross. None of this is a motion model: the paper's IPF has none,
so it can be run backwards in time as well as forwards.

`track_frames` therefore holds back the estimates of the first
``retrack_frames`` frames of each stretch (from an initial search to the
window's end, the person's loss or the end of the input). Then a copy of
the settled tracker tracks those frames again from the last one back to the
first, and its estimates replace the forward ones. The copy's heading pull is
off: backwards the person walks away from their heading, and the heading is
settled by then.

Where a frame's forward and backward estimates agree (every lower-body
joint within `AGREE_M`), the mean of the two poses is kept instead: with no
motion model each pass lags the fastest joints in its own direction of time
(a knee that swings 12-15 degrees a frame is caught late forwards and early
backwards). What the pass and the blend measured is in
``docs/tracker-decisions.md``.

The masks held meanwhile stay in memory (`HeldFrame`, bit-packed), like
every other image here.

`gaitwatch.tracker.Tracker` runs this pass; callers use the door.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.joints import JOINTS, LOWER_BODY
from gaitwatch.tracker.packed_mask import pack_mask, unpack_mask
from gaitwatch.tracker.pipeline import FrameEstimate, SequenceTracker

Masks = list[NDArray[np.bool_]]

# Forward and backward estimates of a frame this close on every lower-body
# joint track the same pose, each lagging its own way (see the module's doc).
AGREE_M = 0.10


@dataclass(frozen=True)
class HeldFrame:
    """A frame held back for the backward pass: its silhouettes bit-packed, its forward estimate.

    Packed, the window's masks take an eighth of the memory (a 640x480 view's
    30 frames: 1.2 MB instead of 9.2 MB).
    """

    packed: tuple[NDArray[np.uint8], ...] | None  # None: the frame could not be read
    shapes: tuple[tuple[int, int], ...]
    forward: FrameEstimate | None

    @classmethod
    def hold(cls, masks: Masks | None, forward: FrameEstimate | None) -> HeldFrame:
        if masks is None:
            return cls(None, (), forward)
        packed = tuple(pack_mask(m) for m in masks)
        return cls(packed, tuple(np.shape(m) for m in masks), forward)  # type: ignore[misc]

    def masks(self) -> Masks | None:
        if self.packed is None:
            return None
        held = zip(self.packed, self.shapes, strict=True)
        return [unpack_mask(bits, h, w) for bits, (h, w) in held]


def track_frames(
    tracker: SequenceTracker, frames: Iterable[Masks | None]
) -> Iterator[FrameEstimate | None]:
    """One estimate per frame of ``frames``, in order (None: no person, or no frame).

    A None in ``frames`` (a frame that could not be read) is skipped by the
    tracker and yields None. Estimates come out up to
    ``tracker.config.retrack_frames`` frames after their frame was given.
    """
    window = tracker.config.retrack_frames
    held: list[HeldFrame] = []
    for masks in frames:
        est = tracker.step(masks) if masks is not None else None
        if held and est is None and tracker.lost:
            # the stretch ended: its state is still that of its last tracked frame
            yield from retrack_backwards(tracker, held)
            held = []
        if window > 0 and (held or (est is not None and est.initialised)):
            held.append(HeldFrame.hold(masks, est))
            if len(held) > window:
                yield from retrack_backwards(tracker, held)
                held = []
            continue
        yield est
    if held:
        yield from retrack_backwards(tracker, held)


def retrack_backwards(
    tracker: SequenceTracker, held: list[HeldFrame]
) -> list[FrameEstimate | None]:
    """The held frames' estimates, those before the last tracked one tracked again backwards.

    ``tracker`` must stand at the last tracked frame of ``held``; it is not
    changed, but for its count of likelihood evaluations. Should the copy
    lose the person, the frames before keep their forward estimates.
    """
    out = [frame.forward for frame in held]
    last = max((i for i, est in enumerate(out) if est is not None), default=None)
    if last is None or last == 0:
        return out
    started = time.perf_counter()
    back = tracker.backward_copy()
    counted = back.likelihood_evaluations
    for i in range(last - 1, -1, -1):
        masks, forward = held[i].masks(), held[i].forward
        if masks is None:
            continue
        est = back.step(masks)
        if est is None:
            break
        if forward is not None and agree(forward, est):
            est = blend(back, masks, forward, est)
        out[i] = dataclasses.replace(est, initialised=forward is not None and forward.initialised)
    tracker.likelihood_evaluations += back.likelihood_evaluations - counted
    took = time.perf_counter() - started
    tracker.stage_seconds["hindsight"] = tracker.stage_seconds.get("hindsight", 0.0) + took
    return out


def agree(a: FrameEstimate, b: FrameEstimate, within_m: float = AGREE_M) -> bool:
    """Whether two estimates put every lower-body joint within ``within_m`` of each other."""
    return all(np.linalg.norm(a.points[n] - b.points[n]) < within_m for n in LOWER_BODY)


def blend(
    tracker: SequenceTracker, masks: Masks, forward: FrameEstimate, backward: FrameEstimate
) -> FrameEstimate:
    """The mean pose of a frame's forward and backward estimates, grounded and weighed anew."""
    q = forward.dof + 0.5 * (backward.dof - forward.dof)
    turn = (backward.dof[3] - forward.dof[3] + 180.0) % 360.0 - 180.0
    q[3] = forward.dof[3] + 0.5 * turn  # the heading's mean the short way round
    model = tracker.model
    Q = model.ground(model.clamp(q[None, :]))
    weight, overlap = tracker.weigh_frame(masks, Q)
    P = model.points(Q)[0]
    return FrameEstimate(
        points={name: P[i] for i, name in enumerate(JOINTS)},
        dof=Q[0],
        weight=float(weight[0]),
        overlap=float(overlap[0]),
        cut_at_side=forward.cut_at_side,
        views=forward.views,
    )
