"""The build estimate: a heavy person's silhouettes choose a heavier model, an average one not."""

from __future__ import annotations

import numpy as np
import pytest

from gaitwatch.synth.scene_setups import side_view, two_views
from gaitwatch.tracker.body_model import DOF_INDEX, BodyModel
from gaitwatch.tracker.build import BUILDS, BuildEstimate, torso_girth
from gaitwatch.tracker.likelihood import FrameObservation
from gaitwatch.tracker.render import project_capsules, render_mask

HEIGHT = 1.72


def _poses(model: BodyModel, n: int) -> np.ndarray:
    """(n, 31) grounded poses of a stride: the legs swing apart and together."""
    Q = np.repeat(model.neutral(0.0, 0.0, 0.0)[None, :], n, axis=0)
    swing = 25.0 * np.sin(np.linspace(0.0, np.pi, n))
    Q[:, 0] = np.linspace(-0.3, 0.3, n)
    Q[:, DOF_INDEX["l_hip_flexion"]] = swing
    Q[:, DOF_INDEX["r_hip_flexion"]] = -0.6 * swing
    Q[:, DOF_INDEX["r_knee_flexion"]] = 1.2 * swing
    return model.ground(model.clamp(Q))


def _observations(person: BodyModel, cams, Q: np.ndarray) -> list[FrameObservation]:  # type: ignore[no-untyped-def]
    out = []
    for q in Q:
        A, B, rA, rB = person.capsules(q[None, :])
        masks = []
        for cam in cams:
            a, b, ra, rb = project_capsules(cam, A, B, rA, rB)
            masks.append(render_mask(a, b, ra, rb, cam.size, n=0))
        out.append(FrameObservation.from_masks(masks, cams))
    return out


@pytest.mark.parametrize("build", [1.0, 1.2, 0.9])
@pytest.mark.parametrize("setup", ["side", "two"])
def test_the_silhouettes_area_gives_the_persons_build(build: float, setup: str) -> None:
    """Silhouettes rendered from a person of each build choose that build (the grid's step 0.05)."""
    person = BodyModel(HEIGHT, limb_girth=build, torso_girth=torso_girth(build))
    cams = [side_view()] if setup == "side" else list(two_views())
    Q = _poses(person, 7)
    estimate = BuildEstimate(HEIGHT, BUILDS, frames=5, start=2)
    chosen = [
        estimate.observe(obs, q) for obs, q in zip(_observations(person, cams, Q), Q, strict=True)
    ]
    # nothing before the fifth gathered frame (the seventh call), then the model
    assert chosen[:6] == [None] * 6
    model = chosen[6]
    assert model is not None and not estimate.pending
    assert model.limb_girth == pytest.approx(build, abs=0.051)
    assert model.torso_girth == pytest.approx(torso_girth(model.limb_girth))
    assert model.height_m == HEIGHT
    # the areas grow with the build, and the chosen one is the nearest to the silhouettes'
    ratios = estimate.area_ratios()
    assert np.all(np.diff(ratios) > 0)
    assert abs(np.log(ratios[estimate.models.index(model)])) == pytest.approx(
        np.abs(np.log(ratios)).min()
    )
    assert estimate.renders == 5 * len(BUILDS)  # one configuration per build per frame


def test_one_build_means_nothing_to_choose_and_bad_frames_raise() -> None:
    assert not BuildEstimate(HEIGHT, (1.0,)).pending
    with pytest.raises(ValueError, match="frames=0"):
        BuildEstimate(HEIGHT, BUILDS, frames=0)
