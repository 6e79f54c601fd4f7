"""The built-in normal walk: planted feet, the floor, and the truth it claims."""

from __future__ import annotations

import numpy as np
import pytest

from gaitwatch.synth.normative_walk import (
    angle_curve,
    find_cycle,
    normative_walk,
    repeat_cycle,
    simulate_walk,
)
from gaitwatch.tracker.joints import JOINTS

CASES = [
    {},
    {"speed_mps": 0.6, "height_m": 1.6},
    {"speed_mps": 1.5, "heading_rad": 1.0, "cadence_spm": 118.0},
]


def _stance_slide(walk) -> float:
    """Largest horizontal drift of a heel or toe while it is on the floor during a stance."""
    t = np.arange(walk.points["sacrum"].shape[0]) / walk.fps
    worst = 0.0
    for s in "lr":
        for hs in walk.events[f"{s}_heel_strike"]:
            later = walk.events[f"{s}_toe_off"][walk.events[f"{s}_toe_off"] > hs]
            if later.size == 0:
                continue
            m = (t >= hs) & (t <= later[0])
            for part in ("heel", "toe"):
                p = walk.points[f"{s}_{part}"][m]
                grounded = p[:, 2] < 0.005
                if grounded.sum() > 1:
                    xy = p[grounded, :2]
                    worst = max(worst, float(np.linalg.norm(xy - xy[0], axis=1).max()))
    return worst


@pytest.mark.parametrize("kw", CASES)
def test_stance_feet_do_not_slide_and_nothing_goes_below_the_floor(kw):
    walk = simulate_walk(6.0, 50.0, rng=np.random.default_rng(3), **kw)
    assert set(walk.points) == set(JOINTS)
    assert all(p.shape == (300, 3) and np.all(np.isfinite(p)) for p in walk.points.values())
    assert _stance_slide(walk) < 0.01
    assert min(float(p[:, 2].min()) for p in walk.points.values()) >= -1e-9
    # each foot really touches the floor in stance and leaves it in swing
    for s in "lr":
        low = np.minimum(walk.points[f"{s}_heel"][:, 2], walk.points[f"{s}_toe"][:, 2])
        assert low.min() < 1e-6
        assert low.max() > 0.03


@pytest.mark.parametrize("kw", CASES)
def test_claimed_parameters_are_what_the_trajectories_show(kw):
    walk = simulate_walk(8.0, 60.0, rng=np.random.default_rng(7), **kw)
    p, pts = walk.params, walk.points
    t = np.arange(pts["sacrum"].shape[0]) / walk.fps
    heading = np.array([np.cos(walk.heading_rad), np.sin(walk.heading_rad)])

    # speed of the sacrum along the heading
    along = pts["sacrum"][:, :2] @ heading
    assert np.polyfit(t, along, 1)[0] == pytest.approx(p["speed_mps"], rel=0.01)

    # heel strikes measured from the heels: the frame where a heel lands (z reaches 0)
    strikes = []
    for s in "lr":
        z = pts[f"{s}_heel"][:, 2]
        landed = np.flatnonzero((z[1:] < 1e-6) & (z[:-1] >= 1e-6)) + 1
        strikes += [(t[k], s, float(pts[f"{s}_heel"][k, :2] @ heading)) for k in landed]
        # each measured landing is within a frame of a claimed heel strike
        claimed = walk.events[f"{s}_heel_strike"]
        for k in landed:
            assert np.min(np.abs(claimed - t[k])) <= 1.01 / walk.fps
        # and each foot leaves the floor within a frame of a claimed toe off
        low = np.minimum(z, pts[f"{s}_toe"][:, 2])
        left = np.flatnonzero((low[1:] > 1e-4) & (low[:-1] <= 1e-4)) + 1
        assert left.size >= 3
        for k in left:
            assert np.min(np.abs(walk.events[f"{s}_toe_off"] - t[k])) <= 1.5 / walk.fps
    strikes.sort()
    times = np.array([x[0] for x in strikes])
    pos = np.array([x[2] for x in strikes])
    assert all(a[1] != b[1] for a, b in zip(strikes, strikes[1:], strict=False))  # alternate
    assert 60.0 / np.mean(np.diff(times)) == pytest.approx(p["cadence_spm"], rel=0.02)
    assert np.mean(np.diff(pos)) == pytest.approx(p["step_length_m"], abs=0.01)
    assert p["step_length_m"] * p["cadence_spm"] / 60 == pytest.approx(p["speed_mps"], rel=1e-9)

    # step width: heel lines across the heading
    side = np.array([-heading[1], heading[0]])
    wl = np.median(pts["l_heel"][:, :2] @ side)
    wr = np.median(pts["r_heel"][:, :2] @ side)
    assert wl - wr == pytest.approx(p["step_width_m"], abs=0.03)


def test_default_walk_looks_like_normal_walking():
    walk = simulate_walk(6.0, 50.0)
    pts = walk.points
    z = pts["sacrum"][:, 2]
    assert 0.02 < z.max() - z.min() < 0.07  # vertical oscillation of the pelvis
    assert 0.80 < z.mean() < 0.93  # hips about 0.53 H
    for s in "lr":
        a = pts[f"{s}_hip"] - pts[f"{s}_knee"]
        b = pts[f"{s}_ankle"] - pts[f"{s}_knee"]
        cos = np.sum(a * b, 1) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)
        flex = 180 - np.degrees(np.arccos(np.clip(cos, -1, 1)))
        assert flex.min() >= 0.0 and 50 < flex.max() < 80
    # arms swing in antiphase with the legs: left wrist forward when the right foot is
    fwd_lw = pts["l_wrist"][:, 0] - pts["sacrum"][:, 0]
    fwd_rf = pts["r_ankle"][:, 0] - pts["sacrum"][:, 0]
    fwd_lf = pts["l_ankle"][:, 0] - pts["sacrum"][:, 0]
    assert np.corrcoef(fwd_lw, fwd_rf)[0, 1] > 0.5
    assert np.corrcoef(fwd_lw, fwd_lf)[0, 1] < -0.5
    # the right heel strikes at t = 0 without an rng
    assert walk.events["r_heel_strike"][0] == 0.0


def test_normative_curves_have_published_landmarks():
    ph = np.array([0.0, 0.5, 0.72, 0.15, 0.62])
    hip, knee, ankle = (angle_curve(n, ph) for n in ("hip", "knee", "ankle"))
    assert hip[0] == pytest.approx(30, abs=2) and hip[1] < -5
    assert knee[2] == pytest.approx(61, abs=3) and knee[3] == pytest.approx(19, abs=3)
    assert ankle[4] < -12
    with pytest.raises(ValueError, match="unknown angle curve"):
        angle_curve("elbow", ph)


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="height_m"):
        normative_walk(2.0, 20.0, height_m=3.0)
    with pytest.raises(ValueError, match="speed_mps"):
        normative_walk(2.0, 20.0, speed_mps=0.0)


def test_repeat_cycle_lengthens_a_walk_without_seams():
    walk = simulate_walk(2.5, 60.0)
    i, j = find_cycle(walk.points, 60.0)
    assert (j - i) / 60.0 == pytest.approx(walk.params["stride_time_s"], abs=1.5 / 60)
    longer = repeat_cycle(walk.points, 60.0, 3)
    n = walk.points["sacrum"].shape[0] + 2 * (j - i)
    assert all(p.shape == (n, 3) for p in longer.values())
    # no jump anywhere: frame-to-frame motion stays below a walking foot's
    steps = max(np.linalg.norm(np.diff(p, axis=0), axis=1).max() for p in longer.values())
    assert steps < 0.1
    # it advances: the sacrum covers the original distance plus two strides
    gain = longer["sacrum"][-1, 0] - walk.points["sacrum"][-1, 0]
    assert gain == pytest.approx(2 * walk.params["stride_length_m"], abs=0.03)
    with pytest.raises(ValueError, match="n_cycles"):
        repeat_cycle(walk.points, 60.0, 0)
