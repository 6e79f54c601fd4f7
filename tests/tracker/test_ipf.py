"""Interval Particle Filtering: the neighbour grid, distinct selection, prediction, recovery."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from gaitwatch.synth.scene_setups import side_view
from gaitwatch.tracker.body_model import DOF_INDEX, DOF_NAMES, N_DOF, BodyModel
from gaitwatch.tracker.ipf import (
    DEFAULT_NOISE,
    PAPER_INTERESTING,
    IntervalParticleFilter,
    IPFConfig,
    ankle_search,
    initial_grid,
    leg_search,
    legs_exchanged,
    neighbour_offsets,
    select_distinct,
)
from gaitwatch.tracker.joints import JOINT_INDEX, LOWER_BODY
from gaitwatch.tracker.likelihood import FrameObservation
from gaitwatch.tracker.render import project_capsules, render_mask

D = DOF_INDEX
LEGS = [D[n] for n in ("l_hip_flexion", "l_knee_flexion", "r_hip_flexion", "r_knee_flexion")]
LB = [JOINT_INDEX[n] for n in LOWER_BODY]


def _config(**kwargs: object) -> IPFConfig:
    """An IPFConfig without the optional posture prior, where the filter has one.

    The exact tests below check the paper's selection / grid / noise steps alone.
    """
    if "prior" in {f.name for f in dataclasses.fields(IPFConfig)}:
        kwargs.setdefault("prior", {})
    kwargs.setdefault("noise_per", "group")
    return IPFConfig(**kwargs)  # type: ignore[arg-type]


def _walking_pose(model: BodyModel) -> np.ndarray:
    q = model.neutral(0.1, 0.0, 0.0)
    q[D["l_hip_flexion"]], q[D["l_knee_flexion"]] = 22.0, 10.0
    q[D["r_hip_flexion"]], q[D["r_knee_flexion"]] = -8.0, 30.0
    return model.ground(q[None, :])[0]


def _mid_range(model: BodyModel, rng: np.random.Generator, n: int) -> np.ndarray:
    """Configurations well inside every range (so neither clamping nor wrapping acts)."""
    lo, hi = model.lower.copy(), model.upper.copy()
    lo[[0, 1, 3]], hi[[0, 1, 3]] = -1.0, 1.0
    span = hi - lo
    return rng.uniform(lo + 0.3 * span, hi - 0.3 * span, size=(n, N_DOF))


def test_paper_config_is_the_default() -> None:
    cfg = IPFConfig()
    assert (cfg.M, cfg.I, cfg.N, cfg.interval_deg, cfg.grid_points) == (81, 81, 6561, 10.0, 3)
    assert cfg.interesting == PAPER_INTERESTING
    assert set(cfg.interesting) == {
        "l_hip_flexion",
        "l_knee_flexion",
        "r_hip_flexion",
        "r_knee_flexion",
    }
    # every DOF has a noise entry; the interesting ones get none (the grid covers them)
    assert set(DEFAULT_NOISE) == set(DOF_NAMES)
    assert all(DEFAULT_NOISE[n] == 0.0 for n in PAPER_INTERESTING)
    assert all(DEFAULT_NOISE[n] > 0.0 for n in DOF_NAMES if n not in PAPER_INTERESTING)


def test_neighbour_offsets_paper_grid() -> None:
    off = neighbour_offsets(IPFConfig())
    assert off.shape == (81, N_DOF)
    others = [i for i in range(N_DOF) if i not in LEGS]
    assert not off[:, others].any()
    rows = {tuple(r) for r in off[:, LEGS]}
    assert rows == set(itertools.product((-5.0, 0.0, 5.0), repeat=4))
    # the particle itself is one of its neighbours
    assert (off == 0).all(axis=1).sum() == 1


def test_neighbour_offsets_other_configs() -> None:
    cfg = IPFConfig(interval_deg=20.0, grid_points=5, interesting=("l_knee_flexion", "heading"))
    off = neighbour_offsets(cfg)
    assert cfg.I == 25 and off.shape == (25, N_DOF)
    idx = [D["l_knee_flexion"], D["heading"]]
    assert {tuple(r) for r in off[:, idx]} == set(
        itertools.product((-10.0, -5.0, 0.0, 5.0, 10.0), repeat=2)
    )
    one = neighbour_offsets(IPFConfig(grid_points=1))
    assert one.shape == (1, N_DOF) and not one.any()


@pytest.mark.parametrize(
    "kwargs",
    [
        {"M": 0},
        {"grid_points": 0},
        {"interval_deg": -1.0},
        {"interesting": ("l_hip_flex",)},
        {"noise": {"not_a_dof": 1.0}},
        {"noise_per": "frame"},
    ],
)
def test_config_validation(kwargs: dict) -> None:
    with pytest.raises(ValueError):
        IPFConfig(**kwargs)


def _expected_distinct(Q: np.ndarray, W: np.ndarray, M: int) -> list[int]:
    """Indices of the M heaviest distinct rows, by the obvious loop (ties: first index first)."""
    seen: list[np.ndarray] = []
    out = []
    for i in sorted(range(len(W)), key=lambda k: (-W[k], k)):
        if not any(np.all(np.abs(Q[i] - s) <= 1e-9) for s in seen):
            seen.append(Q[i])
            out.append(i)
        if len(out) == M:
            break
    return out


def test_select_distinct_heaviest_in_order_with_duplicates() -> None:
    rng = np.random.default_rng(51)
    base = rng.normal(0, 10, (30, N_DOF))
    pick = rng.integers(0, 30, 200)
    Q = base[pick].copy()
    Q[::7] += 1e-12  # numerically the same configuration
    W = rng.random(200)
    S, Ws = select_distinct(Q, W, 12)
    assert S.shape == (12, N_DOF) and Ws.shape == (12,)
    exp = _expected_distinct(Q, W, 12)
    np.testing.assert_allclose(S, Q[exp], atol=1e-9)
    np.testing.assert_array_equal(Ws, W[exp])
    assert np.all(np.diff(Ws) <= 0)
    assert len({tuple(np.round(r, 6)) for r in S}) == 12


def test_select_distinct_widens_past_duplicated_heaviest_and_keeps_tie_order() -> None:
    # the 400 heaviest are copies of 3 configurations (the partial selection must
    # widen), and weights come in ties (equal weights keep the particles' order)
    rng = np.random.default_rng(54)
    base = rng.normal(0, 10, (3, N_DOF))
    heavy = base[rng.integers(0, 3, 400)]
    light = rng.normal(0, 10, (600, N_DOF))
    Q = np.concatenate([light[:300], heavy, light[300:]])
    W = np.concatenate(
        [
            rng.integers(0, 5, 300) / 10,
            0.9 + rng.integers(0, 3, 400) / 100,
            rng.integers(0, 5, 300) / 10,
        ]
    )
    S, Ws = select_distinct(Q, W, 20)
    exp = _expected_distinct(Q, W, 20)
    np.testing.assert_array_equal(S, Q[exp])
    np.testing.assert_array_equal(Ws, W[exp])


def test_select_distinct_fewer_than_M_repeats_the_heaviest() -> None:
    rng = np.random.default_rng(52)
    base = rng.normal(0, 10, (3, N_DOF))
    Q = np.repeat(base, 5, axis=0)
    W = rng.random(15)
    S, Ws = select_distinct(Q, W, 8)
    assert S.shape == (8, N_DOF)
    exp = _expected_distinct(Q, W, 8)
    assert len(exp) == 3
    np.testing.assert_array_equal(S[:3], Q[exp])
    np.testing.assert_array_equal(Ws[:3], W[exp])
    # the rest repeat them, heaviest first
    for k in range(3, 8):
        np.testing.assert_array_equal(S[k], S[k % 3])


def test_select_distinct_negative_zero_is_zero() -> None:
    q = np.zeros((2, N_DOF))
    q[1, 5] = -0.0
    S, _ = select_distinct(q, np.array([1.0, 0.5]), 2)
    np.testing.assert_array_equal(S[0], S[1])  # only one distinct configuration
    a = np.ones((3, N_DOF))
    a[1] = 2.0
    S, W = select_distinct(a, np.array([0.1, 0.9, 0.5]), 2)
    np.testing.assert_array_equal(W, [0.9, 0.5])


def test_predict_grid_groups_and_ranges() -> None:
    rng = np.random.default_rng(53)
    model = BodyModel(1.72)
    cfg = _config(M=9)
    ipf = IntervalParticleFilter(model, cfg, np.random.default_rng(1))
    Q0 = _mid_range(model, rng, 40)
    W0 = rng.random(40)
    ipf.initialise(Q0, W0)
    S, _ = select_distinct(Q0, W0, 9)
    Q = ipf.predict()
    assert Q.shape == (9 * 81, N_DOF)
    assert np.all(Q >= model.lower - 1e-12) and np.all(Q <= model.upper + 1e-12)
    G = Q.reshape(9, 81, N_DOF)
    R = [i for i in range(N_DOF) if i not in LEGS and i != D["root_z"]]
    for g in range(9):
        # the white noise on R is shared by the group (root_z is set by the ground)
        np.testing.assert_array_equal(G[g][:, R], np.repeat(G[g][:1, R], 81, axis=0))
        # L is the deterministic grid around the selected particle
        np.testing.assert_allclose(G[g][:, LEGS] - S[g][LEGS], ipf.offsets[:, LEGS], atol=1e-9)
        # and R moved by noise, except in the heaviest particle's group (kept as it was)
        moved = np.abs(G[g][0, R] - S[g][R]) > 1e-6
        assert not np.any(moved) if g == 0 else np.any(moved)
    # every particle is grounded
    P = model.points(Q)
    feet = [JOINT_INDEX[n] for n in ("l_heel", "r_heel", "l_toe", "r_toe")]
    np.testing.assert_allclose(P[:, feet, 2].min(axis=1), 0.0, atol=1e-9)


def test_refinement_pass_finer_grid_fewer_particles_merged() -> None:
    """A refinement pass: the M' heaviest, a grid interval_factor as wide, merged on update."""
    rng = np.random.default_rng(54)
    model = BodyModel(1.72)
    cfg = _config(M=9, noise={})  # no noise: the grid alone
    ipf = IntervalParticleFilter(model, cfg, np.random.default_rng(2))
    Q0 = _mid_range(model, rng, 40)
    W0 = rng.random(40)
    ipf.initialise(Q0, W0)
    S, _ = select_distinct(Q0, W0, 3)
    Q = ipf.predict(M=3, interval_factor=1.0 / 3.0, prior=False)
    assert Q.shape == (3 * 81, N_DOF)
    G = Q.reshape(3, 81, N_DOF)
    for g in range(3):
        np.testing.assert_allclose(
            G[g][:, LEGS] - S[g][LEGS], ipf.offsets[:, LEGS] / 3.0, atol=1e-9
        )
    # merged: the refined particles join the frame's, and the heaviest of all is the estimate
    W = np.full(Q.shape[0], W0.max() / 2)
    W[5] = W0.max() * 2
    est = ipf.update(Q, W, merge=True)
    assert ipf.particles is not None and ipf.particles.shape[0] == 40 + 3 * 81
    np.testing.assert_array_equal(est, Q[5])
    # without merge, the new particles replace the old
    ipf.update(Q, W)
    assert ipf.particles.shape[0] == 3 * 81


@pytest.mark.parametrize("noise_per", ["group", "particle"])
def test_predict_damps_root_noise_along_an_axis(noise_per: str) -> None:
    """The root's noise along the damped floor axis shrinks; across it, it stays."""
    rng = np.random.default_rng(55)
    model = BodyModel(1.72)
    cfg = _config(M=9, noise_per=noise_per)
    ipf = IntervalParticleFilter(model, cfg, np.random.default_rng(3))
    Q0 = _mid_range(model, rng, 40)
    ipf.initialise(Q0, rng.random(40))
    S, _ = select_distinct(Q0, ipf.weights, 9)
    axis = np.array([0.6, 0.8])
    Q = ipf.predict(damp_axis=axis, damp=0.0).reshape(9, 81, N_DOF)
    moved = Q[:, :, :2] - S[:, None, :2]
    np.testing.assert_allclose(moved @ axis, 0.0, atol=1e-12)
    across = moved @ np.array([-0.8, 0.6])
    assert np.std(across[1:]) > 0.5 * DEFAULT_NOISE["root_x"]
    half = ipf.predict(damp_axis=axis, damp=0.5).reshape(9, 81, N_DOF)
    spread = np.std((half[1:, :, :2] - S[1:, None, :2]) @ axis)
    assert 0.3 * DEFAULT_NOISE["root_x"] < spread < 0.7 * DEFAULT_NOISE["root_x"]


def test_predict_noise_per_particle_and_ungrounded() -> None:
    rng = np.random.default_rng(54)
    model = BodyModel(1.72)
    ipf = IntervalParticleFilter(
        model, _config(M=4, noise_per="particle", grounded=False), np.random.default_rng(2)
    )
    Q0 = _mid_range(model, rng, 4)
    ipf.initialise(Q0, np.arange(4.0))
    G = ipf.predict().reshape(4, 81, N_DOF)
    R = [i for i in range(N_DOF) if i not in LEGS]
    # each particle has its own noise on R, root_z included, but the heaviest
    # particle's own grid, which keeps its R
    assert len({tuple(r) for r in G[0][:, R]}) == 1
    for g in range(1, 4):
        assert len({tuple(r) for r in G[g][:, R]}) == 81


def test_predict_noise_level_shift_and_scale() -> None:
    rng = np.random.default_rng(55)
    model = BodyModel(1.72)
    M = 3000
    Q0 = _mid_range(model, rng, M)
    Q0[:, 3] = 0.0  # no heading wrap
    W0 = rng.random(M)
    S, _ = select_distinct(Q0, W0, M)
    for scale in (1.0, 0.5):
        cfg = _config(M=M, grid_points=1, grounded=False)
        ipf = IntervalParticleFilter(model, cfg, np.random.default_rng(3))
        ipf.initialise(Q0, W0)
        Q = ipf.predict(noise_scale=scale)
        assert Q.shape == (M, N_DOF)
        sd = (Q - S).std(axis=0)
        expected = np.array([DEFAULT_NOISE[n] for n in DOF_NAMES]) * scale
        np.testing.assert_allclose(sd, expected, rtol=0.08, atol=1e-12)
    # a shift moves every selected particle before the grid is built (no noise here)
    cfg = _config(M=5, noise=dict.fromkeys(DOF_NAMES, 0.0), grounded=False)
    ipf = IntervalParticleFilter(model, cfg, np.random.default_rng(4))
    ipf.initialise(Q0[:5], W0[:5])
    shift = np.zeros(N_DOF)
    shift[:2] = [0.3, -0.2]
    S5, _ = select_distinct(Q0[:5], W0[:5], 5)
    Q = ipf.predict(shift).reshape(5, 81, N_DOF)
    np.testing.assert_allclose(Q, S5[:, None, :] + shift + ipf.offsets[None], atol=1e-12)


def test_predict_clamps_at_the_ranges() -> None:
    model = BodyModel(1.72)
    q = model.neutral()
    q[D["l_knee_flexion"]] = 2.0  # the -5 neighbour would hyperextend the knee
    q[D["r_hip_flexion"]] = 58.0
    ipf = IntervalParticleFilter(model, IPFConfig(M=1), np.random.default_rng(5))
    ipf.initialise(q[None, :], np.ones(1))
    Q = ipf.predict()
    assert Q[:, D["l_knee_flexion"]].min() == 0.0
    assert Q[:, D["r_hip_flexion"]].max() == 60.0


def test_filter_state_errors_and_estimate() -> None:
    model = BodyModel(1.72)
    ipf = IntervalParticleFilter(model, IPFConfig(M=2), np.random.default_rng(6))
    with pytest.raises(RuntimeError, match="initialise"):
        ipf.predict()
    with pytest.raises(RuntimeError, match="initialise"):
        _ = ipf.estimate
    with pytest.raises(ValueError, match="do not match"):
        ipf.initialise(np.zeros((3, N_DOF)), np.zeros(2))
    Q = np.arange(3 * N_DOF, dtype=float).reshape(3, N_DOF)
    est = ipf.update(Q, np.array([0.2, 0.9, 0.1]))
    np.testing.assert_array_equal(est, Q[1])
    assert ipf.best_weight == 0.9


def test_initial_grid_covers_headings_and_leg_poses() -> None:
    model = BodyModel(1.72)
    Q = initial_grid(model, np.array([1.5, -0.5]))
    assert Q.shape == (12 * 4 * 3 * 4 * 3 * 3 * 3, N_DOF)
    assert np.all(Q >= model.lower) and np.all(Q <= model.upper)
    assert set(np.round(Q[:, 3])) == set(np.arange(-180.0, 180.0, 30.0))
    assert set(Q[:, D["l_hip_flexion"]]) == {-20.0, 0.0, 20.0, 35.0}
    assert set(Q[:, D["r_knee_flexion"]]) == {0.0, 25.0, 50.0}
    np.testing.assert_allclose(sorted(set(np.round(Q[:, 0], 6))), [1.38, 1.5, 1.62])
    np.testing.assert_allclose(sorted(set(np.round(Q[:, 1], 6))), [-0.62, -0.5, -0.38])
    P = model.points(Q)
    feet = [JOINT_INDEX[n] for n in ("l_heel", "r_heel", "l_toe", "r_toe")]
    np.testing.assert_allclose(P[:, feet, 2].min(axis=1), 0.0, atol=1e-9)


def _observe(model: BodyModel, q: np.ndarray) -> FrameObservation:
    cam = side_view()
    A, B, rA, rB = model.capsules(q[None, :])
    mask = render_mask(*project_capsules(cam, A, B, rA, rB), cam.size)
    return FrameObservation.from_masks([mask], [cam])


def _lower_body_error(model: BodyModel, q: np.ndarray, truth: np.ndarray) -> float:
    P, T = model.points(q)[0], model.points(truth)[0]
    return float(np.linalg.norm(P[LB] - T[LB], axis=1).mean())


def test_ipf_recovers_a_pose_on_its_grid_exactly() -> None:
    """Without noise on R, a pose 5-10 degrees off on the grid is found exactly in 2 steps."""
    model = BodyModel(1.72)
    truth = _walking_pose(model)
    obs = _observe(model, truth)
    q0 = truth.copy()
    q0[LEGS] += [5.0, -5.0, -10.0, 10.0]
    q0 = model.ground(q0[None, :])[0]
    assert _lower_body_error(model, q0, truth) > 0.06
    cfg = _config(M=9, noise={})
    ipf = IntervalParticleFilter(model, cfg, np.random.default_rng(7))
    ipf.initialise(q0[None, :], obs.weights(model, q0[None, :]))
    for _ in range(3):
        Q = ipf.predict()
        ipf.update(Q, obs.weights(model, Q))
    np.testing.assert_allclose(ipf.estimate[LEGS], truth[LEGS], atol=1e-9)
    assert _lower_body_error(model, ipf.estimate, truth) < 1e-9


@pytest.mark.parametrize("seed", [0, 1])
def test_ipf_recovers_a_pose_a_few_degrees_off(seed: int) -> None:
    """Off the grid, with the default noise on R: the lower-body error drops below 2 cm.

    (Without the posture prior: it pulls hip abduction toward 2 degrees, away from
    this truth's 0, which a side view cannot see but the 3D error counts.)

    Measured (side view, person 96 px at working resolution, M = 27, 5 steps, 12 seeds):
    start 3.3 cm; final 0.9-1.2 cm at noise_scale 0.2; at the paper's noise
    (noise_scale 1) final 1.9-6.0 cm, best step 0.8-2.5 cm: with no noise-free copy of
    the selected particles, the noise on the 27 R DOFs makes the estimate wander on a
    static frame, so at full noise only the best step is held to ~2 cm and the last
    one is only checked not to diverge.
    """
    model = BodyModel(1.72)
    truth = _walking_pose(model)
    obs = _observe(model, truth)
    q0 = truth.copy()
    q0[LEGS] += [3.0, -4.0, -2.0, 4.0]
    q0 = model.ground(q0[None, :])[0]
    start = _lower_body_error(model, q0, truth)
    assert start > 0.03
    for scale, best_limit, final_limit in ((0.2, 0.015, 0.02), (1.0, 0.03, 0.08)):
        ipf = IntervalParticleFilter(model, _config(M=27), np.random.default_rng(seed))
        ipf.initialise(q0[None, :], obs.weights(model, q0[None, :]))
        errors = []
        for _ in range(5):
            Q = ipf.predict(noise_scale=scale)
            ipf.update(Q, obs.weights(model, Q))
            errors.append(_lower_body_error(model, ipf.estimate, truth))
        assert min(errors) < best_limit, (scale, errors)
        assert errors[-1] < final_limit, (scale, errors)
        # the estimate's weight beats the start's
        assert ipf.best_weight > obs.weights(model, q0[None, :])[0]


def test_posture_prior_pulls_unseen_dofs_toward_their_mean() -> None:
    if "prior" not in {f.name for f in dataclasses.fields(IPFConfig)}:
        pytest.skip("this IPFConfig has no posture prior")
    model = BodyModel(1.72)
    q = model.neutral()
    q[D["l_hip_abduction"]] = 8.0
    q[D["trunk_rotation"]] = -10.0
    cfg = IPFConfig(
        M=1,
        grid_points=1,
        noise=dict.fromkeys(DOF_NAMES, 0.0),
        prior={"l_hip_abduction": (2.0, 0.25), "trunk_rotation": (0.0, 0.5)},
        grounded=False,
    )
    ipf = IntervalParticleFilter(model, cfg, np.random.default_rng(8))
    ipf.initialise(q[None, :], np.ones(1))
    Q = ipf.predict()
    expected = q.copy()
    expected[D["l_hip_abduction"]] = 8.0 + 0.25 * (2.0 - 8.0)
    expected[D["trunk_rotation"]] = -10.0 + 0.5 * (0.0 + 10.0)
    np.testing.assert_allclose(Q[0], expected, atol=1e-12)


def test_leg_search_lets_a_stuck_leg_jump_back() -> None:
    """Both model legs on one image leg: the per-leg grid holds the true pose and wins."""
    model = BodyModel(1.72)
    truth = _walking_pose(model)
    truth[D["l_hip_flexion"]], truth[D["l_knee_flexion"]] = 20.0, 0.0
    truth[D["r_hip_flexion"]], truth[D["r_knee_flexion"]] = -10.0, 20.0
    truth = model.ground(truth)[0]
    stuck = truth.copy()
    stuck[D["l_hip_flexion"]], stuck[D["l_knee_flexion"]] = -10.0, 20.0  # on the right leg
    stuck = model.ground(stuck)[0]
    Q = leg_search(model, stuck)
    assert Q.shape == (2 * 6 * 4, N_DOF)
    # every candidate differs from `stuck` in one leg's hip and knee flexion only
    others = [i for i in range(N_DOF) if i not in LEGS and i != D["root_z"]]
    np.testing.assert_array_equal(Q[:, others], np.repeat(stuck[None, others], Q.shape[0], 0))
    obs = _observe(model, truth)
    W = obs.weights(model, Q)
    best = Q[int(np.argmax(W))]
    assert W.max() > obs.weights(model, stuck[None, :])[0]
    assert _lower_body_error(model, best, truth) < 0.05


def test_ankle_search_finds_a_push_off_plantarflexion_the_noise_cannot_reach() -> None:
    """A foot plantarflexed 25 degrees before toe-off, the model's flat: one ankle
    candidate holds the push-off angle within a grid step and fits better."""
    model = BodyModel(1.72)
    truth = _walking_pose(model)
    truth[D["r_ankle_flexion"]] = -25.0
    truth = model.ground(truth)[0]
    flat = truth.copy()
    flat[D["r_ankle_flexion"]] = 0.0
    flat = model.ground(flat)[0]
    Q = ankle_search(model, flat)
    assert Q.shape == (2 * 6, N_DOF)
    ankles = [D["l_ankle_flexion"], D["r_ankle_flexion"]]
    others = [i for i in range(N_DOF) if i not in ankles and i != D["root_z"]]
    np.testing.assert_array_equal(Q[:, others], np.repeat(flat[None, others], Q.shape[0], 0))
    obs = _observe(model, truth)
    W = obs.weights(model, Q)
    best = Q[int(np.argmax(W))]
    assert W.max() > obs.weights(model, flat[None, :])[0]
    assert abs(best[D["r_ankle_flexion"]] - -25.0) <= 5.0
    assert best[D["l_ankle_flexion"]] == flat[D["l_ankle_flexion"]]


def test_legs_exchanged_swaps_every_leg_angle_and_nothing_else() -> None:
    """The other leg's angles on each leg, grounded: exchanging twice is the identity."""
    model = BodyModel(1.72)
    q = _walking_pose(model)
    q[D["l_hip_flexion"]], q[D["l_knee_flexion"]], q[D["l_ankle_flexion"]] = 25.0, 5.0, 8.0
    q[D["r_hip_flexion"]], q[D["r_knee_flexion"]], q[D["r_ankle_flexion"]] = -12.0, 35.0, -15.0
    q[D["l_hip_abduction"]], q[D["r_hip_abduction"]] = 4.0, -2.0
    q = model.ground(q)[0]
    swapped = legs_exchanged(model, q)
    assert swapped.shape == (1, N_DOF)
    for dof in ("hip_flexion", "hip_abduction", "hip_rotation", "knee_flexion", "ankle_flexion"):
        assert swapped[0, D[f"l_{dof}"]] == q[D[f"r_{dof}"]]
        assert swapped[0, D[f"r_{dof}"]] == q[D[f"l_{dof}"]]
    legs = [i for i, n in enumerate(DOF_NAMES) if n[:2] in ("l_", "r_") and "shoulder" not in n]
    others = [i for i in range(N_DOF) if i not in legs and "elbow" not in DOF_NAMES[i] and i != 2]
    np.testing.assert_array_equal(swapped[0, others], q[others])
    # still on the floor, and back where it started when exchanged again
    P = model.points(swapped)[0]
    feet = [JOINT_INDEX[n] for n in ("l_heel", "r_heel", "l_toe", "r_toe")]
    assert P[feet, 2].min() == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(legs_exchanged(model, swapped[0])[0], q, atol=1e-9)
