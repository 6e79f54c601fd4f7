"""The tracker's configuration and its per-frame output.

`TrackerConfig` holds the paper's IPF parameters (`ipf.IPFConfig`), the
switches and settings of each addition to it, and the order in which the
per-frame stages run (`stages.STAGES`). The reason for each value is given
in a sentence; its measurement history, with the command that reproduces
it, is in ``docs/tracker-decisions.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.build import BUILDS
from gaitwatch.tracker.ipf import IPFConfig

#: The per-frame stages in the order they run after the frame's observation is
#: made: the root is recentred (prediction input), the paper's IPF iteration
#: runs, then the searches merge their candidates into the particle set, the
#: finer refinement last. `stages.STAGES` maps each name to its function.
DEFAULT_STAGES: tuple[str, ...] = (
    "recentre",
    "depth_cue",
    "heading",
    "ipf",
    "leg_search",
    "legs_swap",
    "ankle_search",
    "refine",
    "build",
)


def _shipped_ipf() -> IPFConfig:
    # A 20-degree interval (the paper's 10 cannot follow a knee swinging
    # 10-16 degrees a frame at 20 fps), the knees' a quarter wider again.
    return IPFConfig(
        interval_deg=20.0, interval_scale={"l_knee_flexion": 1.25, "r_knee_flexion": 1.25}
    )


@dataclass(frozen=True)
class TrackerConfig:
    """Everything the tracker can be tuned by; `TrackerConfig()` is what ships."""

    ipf: IPFConfig = field(default_factory=_shipped_ipf)
    stages: tuple[str, ...] = DEFAULT_STAGES
    target_px: float = 96.0  # person height in pixels at the working resolution
    # Screen coarse, score fine: a batch of more than 4 x screen_keep particles (the IPF
    # layer; not the first frame's exhaustive search) is weighed with the person screen_px
    # tall first, and only its screen_keep heaviest again at target_px; the rest weigh 0.
    # None (ships) weighs every particle at target_px. 32 px would cost the tracking 0.80 of
    # its CPU, but sarwesh's cadence then read 119.6 against 106.9 (tracker-decisions.md).
    screen_px: float | None = None
    screen_keep: int = 324
    min_person_px: int = 150  # silhouette area (full resolution) below which nobody is seen
    init_refine_iterations: int = 10  # IPF iterations on the first frame after the grid search
    init_noise_scale: float = 3.0  # wider noise on R during those iterations
    init_wait_frames: int = 3  # frames the initial search waits for a whole silhouette
    # One view: a person lost this many frames ago or fewer is searched for at their
    # last depth; otherwise a floor point this far from the apparent height's depth
    # gives way to it (a silhouette that lost its feet puts the floor point metres off).
    reinit_memory_frames: int = 30
    init_depth_disagree_m: float = 0.5
    # depth_cue: one view hardly shows depth; pull the root this fraction of the
    # way per frame toward the depth the silhouette's cues give.
    depth_gain: float = 0.3
    # ... and all the way where one of several cameras sees the person alone: the others
    # fix the depth again when they see, and a pulled cue lags a walker going along its ray.
    depth_gain_several: float = 1.0
    depth_cues: tuple[str, ...] = ("height",)  # floor, height
    depth_cue_frames: int = 5  # one camera: the cue's median over this many frames
    depth_step_max_m: float = 0.05  # one camera: the most the cue moves the root a frame ...
    depth_cue_agree_m: float = 0.3  # ... unless its last depth_cue_frames cues agree this well
    # A frame whose height cue and floor point differ by more than this (a calibration's
    # error is decimetres) has lost or gained an end: it moves the root only as far as both
    # agree (`stages.cues_disagree`; None: the cues as they are).
    depth_cues_disagree_m: float | None = 0.5
    # Silhouette height / body height while walking (the lowest row being the near foot).
    apparent_height: float = 1.0
    # The height cue scaled by how tall the estimate's pose stands (a stooped walker).
    depth_pose_height: bool = True
    # depth_cue: a sideways move that one camera sees alone also carried along the heading
    # into depth: "several" where it is one of several cameras (the far ends of a room the
    # others do not cover), "always" for a lone camera too; "off" ships, as neither helped
    # on the harness's two views nor held on Sports2D (docs/tracker-decisions.md)
    depth_along_heading: str = "off"
    # ipf: with one camera, the root's noise along its optical axis is scaled by
    # this, since the depth cues set it instead.
    depth_noise_scale: float = 0.33
    # heading: pulled this fraction per frame toward the direction of travel over
    # travel_window frames (a first frame with the legs together leaves the
    # heading ambiguous); set to it at once when further off than heading_snap_deg.
    heading_pull: float = 0.3
    heading_snap_deg: float = 45.0
    walk_backward: bool = False  # may the pull turn the model to walk backward
    travel_window: int = 10
    travel_min_m: float = 0.3
    # leg_search, legs_swap, ankle_search: candidates merged each frame (a leg
    # stuck on the wrong image leg, a model half a cycle out of phase, a
    # push-off the ankle's white noise lags).
    leg_search: bool = True
    # where several cameras see the person, a searched leg must weigh this fraction more
    # than the filter's own to be taken: a camera's cut or end-on view leaves a leg's pose
    # nearly free, and the search folded one back 0.6 m (two views, 30 runs: cadence and
    # speed both within the targets on 28, was 26; docs/tracker-decisions.md, round 11)
    leg_search_margin_several: float = 0.02
    legs_swap: bool = True
    ankle_search: bool = True
    # refine: a finer pass over the refine_M heaviest particles (0 turns it off).
    refine_M: int = 12
    refine_interval_factor: float = 1.0 / 3.0
    refine_noise_scale: float = 0.3
    # build: the girth factors to choose from by the silhouettes' area, over
    # girth_frames tracked frames from the girth_start-th on; (1.0,) keeps the average.
    builds: tuple[float, ...] = BUILDS
    girth_frames: int = 5
    girth_start: int = 15
    # Sequence passes. floor_level: a lone camera's rows shifted to the floor the
    # walk shows, from at most floor_level_frames frames. retrack_frames: the
    # opening frames of each stretch tracked again backwards (0 turns it off).
    floor_level: bool = True
    floor_level_frames: int = 400
    retrack_frames: int = 30

    def __post_init__(self) -> None:
        frames = self.retrack_frames
        if isinstance(frames, bool) or not isinstance(frames, int) or frames < 0:
            raise ValueError(f"retrack_frames={frames!r}: expected a whole number of frames >= 0")
        from gaitwatch.tracker.stages import STAGES  # the stages import this module

        unknown = [s for s in self.stages if s not in STAGES]
        if unknown:
            raise ValueError(
                f"stages: unknown stage(s) {', '.join(unknown)}; known: {', '.join(STAGES)}"
            )
        if self.depth_along_heading not in ("off", "several", "always"):
            raise ValueError(
                f"depth_along_heading={self.depth_along_heading!r}: "
                "expected 'off', 'several' or 'always'"
            )
        if self.screen_px is not None and not 0 < self.screen_px < self.target_px:
            raise ValueError(
                f"screen_px={self.screen_px!r}: expected a height in pixels above 0 and below "
                f"target_px={self.target_px}, or None to weigh every particle at target_px"
            )
        keep = self.screen_keep
        if isinstance(keep, bool) or not isinstance(keep, int) or keep < 1:
            raise ValueError(f"screen_keep={keep!r}: expected a whole number of particles >= 1")
        if "ipf" not in self.stages:
            raise ValueError("stages: the paper's 'ipf' iteration must be among them")

    def enabled(self, stage: str) -> bool:
        """Whether a per-frame stage runs: listed in ``stages`` and not switched off."""
        if stage not in self.stages:
            return False
        switch = {
            "leg_search": self.leg_search,
            "legs_swap": self.legs_swap,
            "ankle_search": self.ankle_search,
            "refine": self.refine_M > 0,
            "depth_cue": self.depth_gain > 0,
            "heading": self.heading_pull > 0,
        }
        return switch.get(stage, True)


@dataclass(frozen=True)
class FrameEstimate:
    """The best particle of one frame.

    ``weight`` is the paper's w averaged over cameras; ``overlap`` the same
    fit as Nc / (Nc + Ns + Nm) in 0..1, easier to read and to threshold.
    """

    points: dict[str, NDArray[np.float64]]
    dof: NDArray[np.float64]
    weight: float
    overlap: float
    initialised: bool = False
    # the silhouette reaches the image's left or right edge in every camera that sees the
    # person (`geometry.cut_at_side`): the pose is tracked, its steps are not read
    cut_at_side: bool = False
    # cameras whose silhouette holds the person: with one of several, the depth is that
    # camera's weak direction, so the gait measures lengths where more see (`gait.analysis`)
    views: int = 1
