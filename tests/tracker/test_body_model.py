"""The 31-DOF body model: neutral pose, Winter segment lengths, rigidity, signs, ranges, ground."""

from __future__ import annotations

import re

import numpy as np
import pytest

from gaitwatch.tracker import body_model
from gaitwatch.tracker.body_model import (
    CAPSULE_NAMES,
    DOF_CHAIN,
    DOF_INDEX,
    DOF_NAMES,
    N_DOF,
    BodyModel,
    joint_index,
)
from gaitwatch.tracker.joints import JOINT_INDEX, JOINTS, PARENT

J = JOINT_INDEX
D = DOF_INDEX


def _random_configs(model: BodyModel, rng: np.random.Generator, n: int) -> np.ndarray:
    """Configurations drawn uniformly within the joint ranges (root on a 6 m square)."""
    lo = model.lower.copy()
    hi = model.upper.copy()
    lo[[0, 1]], hi[[0, 1]] = -3.0, 3.0
    lo[3], hi[3] = -180.0, 180.0
    return rng.uniform(lo, hi, size=(n, N_DOF))


def _dist(P: np.ndarray, a: str, b: str) -> np.ndarray:
    return np.linalg.norm(P[..., J[a], :] - P[..., J[b], :], axis=-1)


@pytest.mark.parametrize("height", [1.50, 1.72, 1.95])
def test_neutral_standing_pose(height: float) -> None:
    model = BodyModel(height)
    P = model.points(model.neutral(0.7, -0.4, 0.0))[0]
    assert P.shape == (19, 3)
    np.testing.assert_allclose(P[J["sacrum"]], [0.7, -0.4, 0.53 * height], atol=1e-12)
    np.testing.assert_allclose(P[[J["l_heel"], J["r_heel"]], 2], 0.0, atol=1e-12)
    assert np.all(P[:, 2] >= -1e-12)  # nothing below the floor
    np.testing.assert_allclose(P[J["head"], 2], 0.935 * height, atol=0.01 * height)
    np.testing.assert_allclose(P[J["neck"], 2], 0.835 * height, atol=1e-9)
    np.testing.assert_allclose(P[[J["l_shoulder"], J["r_shoulder"]], 2], 0.818 * height, atol=1e-9)
    # legs hang straight down under the hips; left is +y when facing +x
    for side, sign in (("l", 1.0), ("r", -1.0)):
        hip, knee, ankle = P[J[f"{side}_hip"]], P[J[f"{side}_knee"]], P[J[f"{side}_ankle"]]
        np.testing.assert_allclose(knee[:2], hip[:2], atol=1e-12)
        np.testing.assert_allclose(ankle[:2], hip[:2], atol=1e-12)
        assert sign * (hip[1] - P[J["sacrum"], 1]) > 0
        # toes ahead of the heel
        assert P[J[f"{side}_toe"], 0] > P[J[f"{side}_heel"], 0]


@pytest.mark.parametrize("height", [0.9, 1.60, 1.72, 2.1])
def test_segment_lengths_are_winter_fractions(height: float) -> None:
    model = BodyModel(height)
    P = model.points(model.neutral())[0]
    H = height
    expected = {
        ("l_hip", "l_knee"): 0.245 * H,
        ("r_hip", "r_knee"): 0.245 * H,
        ("l_knee", "l_ankle"): 0.246 * H,
        ("r_knee", "r_ankle"): 0.246 * H,
        ("l_shoulder", "l_elbow"): 0.186 * H,
        ("r_shoulder", "r_elbow"): 0.186 * H,
        ("l_elbow", "l_wrist"): 0.146 * H,
        ("r_elbow", "r_wrist"): 0.146 * H,
        ("l_shoulder", "r_shoulder"): 0.259 * H,  # biacromial width
        ("l_hip", "r_hip"): 0.098 * H,  # Harrington et al. 2007
        ("sacrum", "neck"): 0.305 * H,
    }
    for (a, b), length in expected.items():
        np.testing.assert_allclose(_dist(P, a, b), length, rtol=1e-12, err_msg=f"{a}-{b}")
    for side in ("l", "r"):
        # foot length heel to toe along the floor, and ankle height
        np.testing.assert_allclose(P[J[f"{side}_toe"], 0] - P[J[f"{side}_heel"], 0], 0.152 * H)
        np.testing.assert_allclose(P[J[f"{side}_ankle"], 2], 0.039 * H)
    # the sacrum is the mid-point of the hip joint centres
    np.testing.assert_allclose(P[J["sacrum"]], 0.5 * (P[J["l_hip"]] + P[J["r_hip"]]), atol=1e-12)


def test_segments_are_rigid_across_random_configurations() -> None:
    rng = np.random.default_rng(21)
    model = BodyModel(1.68)
    P0 = model.points(model.neutral())[0]
    Q = _random_configs(model, rng, 400)
    P = model.points(Q)
    assert P.shape == (400, 19, 3)
    pairs = [(i, p) for i, p in enumerate(PARENT) if p >= 0]
    pairs += [(J["l_heel"], J["l_toe"]), (J["r_heel"], J["r_toe"]), (J["l_hip"], J["r_hip"])]
    pairs += [(J["l_shoulder"], J["r_shoulder"]), (J["l_shoulder"], J["neck"])]
    for i, p in pairs:
        d = np.linalg.norm(P[:, i] - P[:, p], axis=1)
        d0 = np.linalg.norm(P0[i] - P0[p])
        np.testing.assert_allclose(d, d0, rtol=1e-10, err_msg=f"{JOINTS[i]}-{JOINTS[p]}")
    # the sacrum stays the hips' mid-point and at the root position
    np.testing.assert_allclose(P[:, J["sacrum"]], Q[:, :3], atol=1e-12)
    np.testing.assert_allclose(P[:, J["sacrum"]], 0.5 * (P[:, J["l_hip"]] + P[:, J["r_hip"]]))


def test_batch_equals_one_by_one() -> None:
    rng = np.random.default_rng(22)
    model = BodyModel(1.72)
    Q = _random_configs(model, rng, 7)
    P = model.points(Q)
    for q, p in zip(Q, P, strict=True):
        np.testing.assert_allclose(model.points(q)[0], p, atol=1e-12)


def test_capsules_follow_the_points() -> None:
    rng = np.random.default_rng(23)
    model = BodyModel(1.72)
    Q = _random_configs(model, rng, 5)
    A, B, rA, rB = model.capsules(Q)
    C = len(CAPSULE_NAMES)
    assert C == 17
    assert A.shape == B.shape == (5, C, 3) and rA.shape == rB.shape == (C,)
    assert np.all(rA > 0) and np.all(rB > 0)
    P = model.points(Q)
    for name, a, b in (
        ("l_thigh", "l_hip", "l_knee"),
        ("r_shank", "r_knee", "r_ankle"),
        ("r_upper_arm", "r_shoulder", "r_elbow"),
    ):
        c = CAPSULE_NAMES.index(name)
        np.testing.assert_allclose(A[:, c], P[:, J[a]])
        np.testing.assert_allclose(B[:, c], P[:, J[b]])
    # radii scale isometrically with height
    A2, _, rA2, _ = BodyModel(1.72 * 1.1).capsules(model.neutral())
    np.testing.assert_allclose(rA2, 1.1 * rA)


def _documented_table() -> dict[int, tuple[str, str, str]]:
    """Rows "index name unit range chain" of the module docstring's DOF table."""
    rows = {}
    for line in (body_model.__doc__ or "").splitlines():
        m = re.match(r"^\s+(\d+) (\w+)\s+(m|deg)\s+([\[(][^\])]*[\])])\s+(.*)$", line)
        if m:
            rows[int(m[1])] = (m[2], m[4], m[5])
    return rows


def _parse_range(text: str, height: float) -> tuple[float, float]:
    lo, hi = (s.strip() for s in text.strip("[]()").split(","))

    def val(s: str) -> float:
        if s.endswith("H"):
            return float(s[:-1]) * height
        return float(s)

    return val(lo), val(hi)


def test_dof_table_has_31_documented_entries() -> None:
    model = BodyModel(1.80)
    table = model.dof_table()
    assert N_DOF == 31 and len(DOF_NAMES) == 31 and len(table) == 31 and len(DOF_CHAIN) == 31
    assert [row["index"] for row in table] == list(range(31))
    assert [row["name"] for row in table] == list(DOF_NAMES)
    assert {row["chain"] for row in table} == {
        "root",
        "trunk",
        "left_leg",
        "right_leg",
        "left_arm",
        "right_arm",
    }
    doc = _documented_table()
    # the docstring lists 0..16 and 23..26 explicitly, the right side "same" as the left
    assert set(doc) == set(range(17)) | set(range(23, 27))
    for i, row in enumerate(table):
        src = i
        if 17 <= i <= 22:
            src = i - 6
        elif 27 <= i <= 30:
            src = i - 4
        name, rng_text, chain = doc[src]
        if src == i:
            assert name == row["name"], (i, name)
        else:
            assert row["name"] == "r_" + name[2:], (i, name)
        lo, hi = _parse_range(rng_text, 1.80)
        assert (row["min"], row["max"]) == pytest.approx((lo, hi)), row["name"]
        assert row["unit"] == ("m" if i < 3 else "deg")
        side_chain = chain.split("(")[0].strip().replace(" ", "_")
        if src != i:
            side_chain = side_chain.replace("left", "right")
        assert row["chain"] == side_chain, (row["name"], chain)


def test_ranges_named_by_the_issue() -> None:
    model = BodyModel(1.72)
    lo, hi = model.lower, model.upper
    for side in ("l", "r"):
        assert (lo[D[f"{side}_hip_flexion"]], hi[D[f"{side}_hip_flexion"]]) == (-30, 60)
        assert lo[D[f"{side}_knee_flexion"]] == 0  # knees cannot hyperextend
        assert lo[D[f"{side}_elbow_flexion"]] == 0
    assert lo[2] == pytest.approx(0.40 * 1.72) and hi[2] == pytest.approx(0.62 * 1.72)
    # the neutral pose is inside every range
    q = model.neutral()
    assert np.all(q >= lo) and np.all(q <= hi)


def _moved(model: BodyModel, **dofs: float) -> np.ndarray:
    q = model.neutral()
    for name, value in dofs.items():
        q[D[name]] = value
    return model.points(q)[0]


def test_hip_flexion_moves_knee_forward() -> None:
    model = BodyModel(1.72)
    for side in ("l", "r"):
        P = _moved(model, **{f"{side}_hip_flexion": 30.0})
        d = P[J[f"{side}_knee"]] - P[J[f"{side}_hip"]]
        t = model.shape.thigh
        np.testing.assert_allclose(d, [t * np.sin(np.radians(30)), 0, -t * np.cos(np.radians(30))])
        # hip extension takes it backward
        P = _moved(model, **{f"{side}_hip_flexion": -20.0})
        assert P[J[f"{side}_knee"], 0] < P[J[f"{side}_hip"], 0] - 0.05


def test_knee_flexion_moves_ankle_backward() -> None:
    model = BodyModel(1.72)
    for side in ("l", "r"):
        P = _moved(model, **{f"{side}_knee_flexion": 40.0})
        d = P[J[f"{side}_ankle"]] - P[J[f"{side}_knee"]]
        s = model.shape.shank
        np.testing.assert_allclose(d, [-s * np.sin(np.radians(40)), 0, -s * np.cos(np.radians(40))])
        # the thigh does not move
        P0 = _moved(model)
        np.testing.assert_allclose(P[J[f"{side}_knee"]], P0[J[f"{side}_knee"]])


def test_heading_90_makes_forward_plus_y() -> None:
    model = BodyModel(1.72)
    q = model.neutral(1.0, 2.0, heading_deg=90.0)
    q[D["l_hip_flexion"]] = 30.0
    P = model.points(q)[0]
    d = P[J["l_knee"]] - P[J["l_hip"]]
    t = model.shape.thigh
    np.testing.assert_allclose(d, [0.0, t * 0.5, -t * np.cos(np.radians(30))], atol=1e-12)
    # the person's left is now -x, toes point +y
    assert P[J["l_hip"], 0] < 1.0 < P[J["r_hip"], 0]
    assert P[J["r_toe"], 1] > P[J["r_heel"], 1]


def test_other_signs_documented_in_the_module() -> None:
    model = BodyModel(1.72)
    P0 = _moved(model)
    # ankle flexion > 0 is dorsiflexion: toes up
    assert _moved(model, l_ankle_flexion=20.0)[J["l_toe"], 2] > P0[J["l_toe"], 2] + 0.03
    # abduction moves a limb away from the midline, on both sides
    assert _moved(model, l_hip_abduction=20.0)[J["l_knee"], 1] > P0[J["l_knee"], 1] + 0.1
    assert _moved(model, r_hip_abduction=20.0)[J["r_knee"], 1] < P0[J["r_knee"], 1] - 0.1
    assert _moved(model, l_shoulder_abduction=40.0)[J["l_wrist"], 1] > P0[J["l_wrist"], 1] + 0.1
    assert _moved(model, r_shoulder_abduction=40.0)[J["r_wrist"], 1] < P0[J["r_wrist"], 1] - 0.1
    # shoulder flexion brings the arm forward; elbow flexion brings the hand forward
    assert _moved(model, r_shoulder_flexion=30.0)[J["r_wrist"], 0] > P0[J["r_wrist"], 0] + 0.1
    assert _moved(model, r_elbow_flexion=60.0)[J["r_wrist"], 0] > P0[J["r_wrist"], 0] + 0.1
    # trunk flexion and pelvis tilt lean the body forward
    assert _moved(model, trunk_flexion=20.0)[J["head"], 0] > 0.2
    assert _moved(model, pelvis_tilt=20.0)[J["head"], 0] > 0.2


def test_clamp_enforces_ranges_and_wraps_heading() -> None:
    rng = np.random.default_rng(24)
    model = BodyModel(1.72)
    Q = rng.normal(0.0, 200.0, size=(500, N_DOF))
    Q[:, 2] = rng.uniform(-1.0, 3.0, 500)
    Q_in = Q.copy()
    C = model.clamp(Q)
    np.testing.assert_array_equal(Q, Q_in)  # the input is left alone
    assert np.all(C >= model.lower) and np.all(C <= model.upper)
    assert np.all(C[:, 3] >= -180.0) and np.all(C[:, 3] < 180.0)
    # wrapping keeps the direction
    np.testing.assert_allclose(np.cos(np.radians(C[:, 3])), np.cos(np.radians(Q[:, 3])), atol=1e-9)
    np.testing.assert_allclose(np.sin(np.radians(C[:, 3])), np.sin(np.radians(Q[:, 3])), atol=1e-9)
    # root x and y are never clamped; in-range values are untouched
    np.testing.assert_array_equal(C[:, :2], Q[:, :2])
    inside = (Q >= model.lower) & (Q <= model.upper)
    inside[:, 3] = False
    np.testing.assert_array_equal(C[inside], Q[inside])
    q = model.neutral()
    q[D["l_knee_flexion"]] = -12.0
    q[D["r_hip_flexion"]] = 75.0
    q[3] = 190.0
    c = model.clamp(q[None, :])[0]
    assert c[D["l_knee_flexion"]] == 0.0 and c[D["r_hip_flexion"]] == 60.0
    assert c[3] == pytest.approx(-170.0)
    assert model.clamp(np.array([[0.0, 0.0, 0.9, 180.0] + [0.0] * 27]))[0, 3] == -180.0


def test_ground_puts_the_lowest_foot_point_on_the_floor() -> None:
    rng = np.random.default_rng(25)
    model = BodyModel(1.72)
    Q = _random_configs(model, rng, 300)
    # keep the legs in a walking range so the grounded height stays inside its range
    for name in ("l_hip_flexion", "r_hip_flexion"):
        Q[:, D[name]] = rng.uniform(-20, 35, 300)
    for name in ("l_knee_flexion", "r_knee_flexion"):
        Q[:, D[name]] = rng.uniform(0, 60, 300)
    for name in ("pelvis_tilt", "pelvis_obliquity", "l_hip_abduction", "r_hip_abduction"):
        Q[:, D[name]] = rng.uniform(-5, 5, 300)
    Q[:, 2] = rng.uniform(0.3, 1.5, 300)
    G = model.ground(Q)
    assert G.shape == Q.shape
    np.testing.assert_array_equal(G[:, 3:], Q[:, 3:])
    np.testing.assert_array_equal(G[:, :2], Q[:, :2])
    P = model.points(G)
    feet = [J[n] for n in ("l_heel", "r_heel", "l_toe", "r_toe")]
    low = P[:, feet, 2].min(axis=1)
    within = (G[:, 2] > model.lower[2]) & (G[:, 2] < model.upper[2])
    assert within.mean() > 0.9
    np.testing.assert_allclose(low[within], 0.0, atol=1e-9)
    # grounding the neutral pose gives the neutral sacrum height back
    q = model.neutral()
    q[2] = 2.0
    np.testing.assert_allclose(model.ground(q[None, :])[0, 2], 0.53 * 1.72)
    # a deep crouch would need the sacrum below its range: clipped to the range
    q = model.neutral()
    q[[D["l_hip_flexion"], D["r_hip_flexion"]]] = 60.0
    q[[D["l_knee_flexion"], D["r_knee_flexion"]]] = 110.0
    assert model.ground(q[None, :])[0, 2] == pytest.approx(model.lower[2])


@pytest.mark.parametrize("height", [0.49, 2.51, 0.0, -1.72, float("nan")])
def test_height_outside_range_raises(height: float) -> None:
    with pytest.raises(ValueError, match="height"):
        BodyModel(height)


@pytest.mark.parametrize("height", [0.5, 2.5])
def test_height_at_the_bounds_is_accepted(height: float) -> None:
    assert BodyModel(height).shape.thigh == pytest.approx(0.245 * height)


def test_joint_index_names_the_point() -> None:
    assert joint_index("r_knee") == JOINTS.index("r_knee")
    with pytest.raises(ValueError, match="'r_kneee' is not a model point"):
        joint_index("r_kneee")


def test_compiled_kinematics_equal_the_numpy_reference() -> None:
    from gaitwatch.tracker.kinematics import EXTENDED_POINTS

    rng = np.random.default_rng(26)
    model = BodyModel(1.63)
    Q = _random_configs(model, rng, 200)
    Q[:5] = rng.normal(0.0, 300.0, (5, N_DOF))  # out of range too: kinematics do not clamp
    ref = model.reference_frames(Q)
    P = model.extended_points(Q)
    assert P.shape == (200, len(EXTENDED_POINTS), 3)
    for i, name in enumerate(EXTENDED_POINTS):
        np.testing.assert_allclose(P[:, i], ref[name], atol=1e-12, err_msg=name)


def test_grounded_flesh_stays_above_the_floor() -> None:
    rng = np.random.default_rng(27)
    model = BodyModel(1.72)
    Q = np.repeat(model.neutral()[None, :], 50, axis=0)
    Q[1:, D["l_hip_flexion"]] = rng.uniform(-20, 35, 49)
    Q[1:, D["r_hip_flexion"]] = rng.uniform(-20, 35, 49)
    Q[1:, D["l_knee_flexion"]] = rng.uniform(0, 60, 49)
    Q[1:, D["r_knee_flexion"]] = rng.uniform(0, 60, 49)
    Q = model.ground(Q)
    A, B, rA, rB = model.capsules(Q)
    lowest = np.minimum(A[..., 2] - rA, B[..., 2] - rB).min(axis=1)  # (N,) lowest flesh
    # a sole may press 5 mm into the floor, not a shoe's height
    assert np.all(lowest > -0.005), lowest.min()


def test_capsules_of_grounded_configurations_reuse_their_kinematics_exactly() -> None:
    """`ground` keeps its (raised) points for `capsules`: the same numbers as a fresh pass."""
    rng = np.random.default_rng(91)
    model = BodyModel(1.72)
    Q = np.repeat(model.neutral()[None, :], 50, axis=0)
    Q[:, 11:23] += rng.uniform(-20.0, 20.0, (50, 12))
    Q[:, 2] = rng.uniform(0.5, 1.2, 50)  # some float, some sink, some hit the root_z range
    G = model.ground(model.clamp(Q))
    A, B, rA, rB = model.capsules(G)  # from the kept points
    fresh = model.extended_points(G)
    np.testing.assert_allclose(A, fresh[:, model._cap_a], atol=1e-12)
    np.testing.assert_allclose(B, fresh[:, model._cap_b], atol=1e-12)
    # a different array of the same shape is not mistaken for the grounded one
    G2 = G.copy()
    G2[:, 0] += 1.0
    A2, _, _, _ = model.capsules(G2)
    np.testing.assert_allclose(A2, A + [1.0, 0.0, 0.0], atol=1e-12)
