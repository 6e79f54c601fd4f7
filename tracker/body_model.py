"""The articulated body model: 19 points, 17 fleshed rigid segments, 31 degrees of freedom.

The model is a kinematic tree rooted at the sacrum with four chains (two legs
from the sacrum, two arms from the neck), as in Saboune & Charpillet (2005),
figure 1. A configuration ``q`` is a (31,) vector; a batch is ``(N, 31)``.
Positions are metres in the world frame (z up, floor z = 0), angles degrees.

Local frames. The pelvis frame has x forward, y to the person's left, z up;
``heading`` turns it about the world z axis (0 = walking along +x). Every
child frame is its parent's rotated by its joint's angles; a leg hanging
straight down points along -z. Signs: flexion brings a thigh or an arm
forward, knee and elbow flexion are >= 0 (no hyperextension), ankle flexion
> 0 is dorsiflexion (toes up), abduction moves a limb away from the midline.

The ranges are those of walking (the paper: "these constraints can easily
be modified depending on the nature of the actions to be tracked"): the
out-of-plane angles that one side view cannot see (hip abduction and
rotation, pelvis obliquity, trunk side bend) stay within what normal and
pathological gait shows (Perry & Burnfield 2010, Gait Analysis, ch. 4-7),
so they cannot drift into poses no walker takes.

Degrees of freedom (index, name, range, chain)::

     0 root_x              m      (-inf, inf)   root
     1 root_y              m      (-inf, inf)   root
     2 root_z              m      [0.40H, 0.62H] root (sacrum height)
     3 heading             deg    (-inf, inf)   root (wrapped to [-180, 180))
     4 pelvis_tilt         deg    [-10, 20]     root (forward lean of the whole body)
     5 pelvis_obliquity    deg    [-6, 6]       root
     6 trunk_flexion       deg    [-10, 40]     trunk
     7 trunk_lateral       deg    [-8, 8]       trunk
     8 trunk_rotation      deg    [-12, 12]     trunk
     9 neck_flexion        deg    [-20, 40]     trunk
    10 neck_rotation       deg    [-45, 45]     trunk
    11 l_hip_flexion       deg    [-30, 60]     left leg (paper: -30..60 for walking)
    12 l_hip_abduction     deg    [-6, 10]      left leg
    13 l_hip_rotation      deg    [-10, 10]     left leg
    14 l_knee_flexion      deg    [0, 110]      left leg
    15 l_ankle_flexion     deg    [-35, 25]     left leg
    16 l_ankle_inversion   deg    [-8, 8]       left leg
    17..22                        same for the right leg
    23 l_shoulder_flexion  deg    [-60, 90]     left arm
    24 l_shoulder_abduction deg   [-5, 60]      left arm
    25 l_shoulder_rotation deg    [-30, 30]     left arm
    26 l_elbow_flexion     deg    [0, 130]      left arm
    27..30                        same for the right arm

Segment lengths scale with the person's height H by the anthropometric
fractions of Winter (2009), *Biomechanics and Motor Control of Human
Movement*, 4th ed., fig. 4.1 (thigh 0.245 H, shank 0.246 H, ankle height
0.039 H, foot 0.152 H, upper arm 0.186 H, forearm 0.146 H, biacromial width
0.259 H, shoulder height 0.818 H). The distance between the hip joint
centres (0.098 H, about 17 cm at 1.72 m) follows Harrington et al. (2007),
J. Biomech. 40:595, for an adult pelvis.

The 17 fleshed segments are truncated cones (capsules with two radii): trunk,
head, two clavicles, two upper arms, two forearms, two pelvis halves, two
thighs, two shanks, two feet. The trunk is drawn as two parallel cones so
that it looks deeper than wide from the side and wider from the front.

Recommended use::

    from gaitwatch.tracker.body_model import BodyModel
    model = BodyModel(height_m=1.72)
    P = model.points(q)             # (N, 19, 3)
    A, B, rA, rB = model.capsules(q)  # (N, C, 3), (N, C, 3), (C,), (C,)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.joints import JOINT_INDEX, JOINTS
from gaitwatch.tracker.kinematics import (
    POINT_INDEX,
    forward_kinematics,
    ground_points,
    lengths_vector,
)

DOF_NAMES: tuple[str, ...] = (
    "root_x",
    "root_y",
    "root_z",
    "heading",
    "pelvis_tilt",
    "pelvis_obliquity",
    "trunk_flexion",
    "trunk_lateral",
    "trunk_rotation",
    "neck_flexion",
    "neck_rotation",
    "l_hip_flexion",
    "l_hip_abduction",
    "l_hip_rotation",
    "l_knee_flexion",
    "l_ankle_flexion",
    "l_ankle_inversion",
    "r_hip_flexion",
    "r_hip_abduction",
    "r_hip_rotation",
    "r_knee_flexion",
    "r_ankle_flexion",
    "r_ankle_inversion",
    "l_shoulder_flexion",
    "l_shoulder_abduction",
    "l_shoulder_rotation",
    "l_elbow_flexion",
    "r_shoulder_flexion",
    "r_shoulder_abduction",
    "r_shoulder_rotation",
    "r_elbow_flexion",
)
N_DOF = len(DOF_NAMES)
DOF_INDEX: dict[str, int] = {n: i for i, n in enumerate(DOF_NAMES)}

# Which chain each DOF moves: documentation, and the IPF uses it to know
# which segments a DOF can change.
DOF_CHAIN: tuple[str, ...] = (
    ("root",) * 6
    + ("trunk",) * 5
    + ("left_leg",) * 6
    + ("right_leg",) * 6
    + ("left_arm",) * 4
    + ("right_arm",) * 4
)

_INF = np.inf
# Angle ranges in degrees; root_z is set per height in BodyModel.
_RANGES_DEG: dict[str, tuple[float, float]] = {
    "root_x": (-_INF, _INF),
    "root_y": (-_INF, _INF),
    "root_z": (0.0, 0.0),
    "heading": (-_INF, _INF),
    "pelvis_tilt": (-10, 20),
    "pelvis_obliquity": (-6, 6),
    "trunk_flexion": (-10, 40),
    "trunk_lateral": (-8, 8),
    "trunk_rotation": (-12, 12),
    "neck_flexion": (-20, 40),
    "neck_rotation": (-45, 45),
}
for _side in ("l", "r"):
    _RANGES_DEG.update(
        {
            f"{_side}_hip_flexion": (-30, 60),
            f"{_side}_hip_abduction": (-6, 10),
            f"{_side}_hip_rotation": (-10, 10),
            f"{_side}_knee_flexion": (0, 110),
            f"{_side}_ankle_flexion": (-35, 25),
            f"{_side}_ankle_inversion": (-8, 8),
            f"{_side}_shoulder_flexion": (-60, 90),
            f"{_side}_shoulder_abduction": (-5, 60),
            f"{_side}_shoulder_rotation": (-30, 30),
            f"{_side}_elbow_flexion": (0, 130),
        }
    )


def _rot(axis: int, deg: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotation matrices (N, 3, 3) about a coordinate axis by angles (N,) in degrees."""
    a = np.radians(deg)
    c, s = np.cos(a), np.sin(a)
    R = np.zeros(a.shape + (3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R[..., axis, axis] = 1.0
    R[..., i, i] = c
    R[..., j, j] = c
    R[..., i, j] = -s
    R[..., j, i] = s
    return R


def _mm(A: NDArray[np.float64], B: NDArray[np.float64]) -> NDArray[np.float64]:
    """Batched 3x3 product A @ B."""
    return np.einsum("nij,njk->nik", A, B)


def _mv(A: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Batched rotation of a vector: (N, 3, 3) @ (3,) or (N, 3) -> (N, 3)."""
    if v.ndim == 1:
        return A @ v
    return np.einsum("nij,nj->ni", A, v)


@dataclass(frozen=True)
class BodyShape:
    """Segment lengths and flesh radii, in metres, for one person.

    Built by `BodyShape.from_height` from Winter's anthropometric fractions;
    radii are typical adult girths (radius = circumference / 2 pi) scaled with
    height, so that the fleshed model projects to a realistic silhouette.
    """

    height: float
    thigh: float
    shank: float
    ankle_height: float
    heel_back: float
    toe_forward: float
    hip_half_width: float
    trunk: float
    trunk_half_depth_offset: float
    neck_to_head: float
    shoulder_half_width: float
    shoulder_drop: float
    upper_arm: float
    forearm: float
    hand: float
    # flesh radii (start, end) per segment kind
    r_trunk: tuple[float, float]
    r_head: tuple[float, float]
    r_clavicle: tuple[float, float]
    r_upper_arm: tuple[float, float]
    r_forearm: tuple[float, float]
    r_pelvis: tuple[float, float]
    r_thigh: tuple[float, float]
    r_shank: tuple[float, float]
    r_foot: tuple[float, float]

    @property
    def foot_heel_radius(self) -> float:
        """Radius of the foot's flesh at the heel."""
        return self.r_foot[0]

    @property
    def foot_toe_radius(self) -> float:
        """Radius of the foot's flesh at the toe."""
        return self.r_foot[1]

    @classmethod
    def from_height(
        cls, height_m: float, limb_girth: float = 1.0, torso_girth: float = 1.0
    ) -> BodyShape:
        """Lengths from Winter (2009) fractions of standing height.

        ``limb_girth`` and ``torso_girth`` scale the flesh radii of the limbs
        and of the trunk, pelvis and head, for a slimmer or heavier person.
        """
        H = float(height_m)
        k = H / 1.72  # flesh radii measured on a 1.72 m adult, scaled isometrically
        kl, kt = k * limb_girth, k * torso_girth
        return cls(
            height=H,
            thigh=0.245 * H,
            shank=0.246 * H,
            ankle_height=0.039 * H,
            heel_back=0.035 * H,
            toe_forward=0.117 * H,  # heel-to-toe = foot length 0.152 H
            hip_half_width=0.049 * H,
            trunk=0.305 * H,  # mid-hip (0.530 H) to C7 (0.835 H)
            trunk_half_depth_offset=0.030 * H,
            neck_to_head=0.100 * H,  # C7 to head centre (0.935 H)
            shoulder_half_width=0.1295 * H,
            shoulder_drop=0.017 * H,
            upper_arm=0.186 * H,
            forearm=0.146 * H,
            hand=0.108 * H,
            r_trunk=(0.105 * kt, 0.110 * kt),
            r_head=(0.050 * kt, 0.105 * kt),
            r_clavicle=(0.060 * kt, 0.055 * kt),
            r_upper_arm=(0.045 * kl, 0.037 * kl),
            r_forearm=(0.035 * kl, 0.028 * kl),
            r_pelvis=(0.100 * kt, 0.100 * kt),
            r_thigh=(0.082 * kl, 0.055 * kl),
            r_shank=(0.052 * kl, 0.035 * kl),
            r_foot=(0.035 * kl, 0.028 * kl),
        )


# Capsule list: (name, start point key, end point key, radius attribute).
# Keys are joint names or extra flesh points computed in BodyModel.capsules.
_CAPSULES: tuple[tuple[str, str, str, str], ...] = (
    ("trunk_l", "trunk_l_bottom", "trunk_l_top", "r_trunk"),
    ("trunk_r", "trunk_r_bottom", "trunk_r_top", "r_trunk"),
    ("head", "neck", "head", "r_head"),
    ("l_clavicle", "neck", "l_shoulder", "r_clavicle"),
    ("r_clavicle", "neck", "r_shoulder", "r_clavicle"),
    ("l_upper_arm", "l_shoulder", "l_elbow", "r_upper_arm"),
    ("r_upper_arm", "r_shoulder", "r_elbow", "r_upper_arm"),
    ("l_forearm", "l_elbow", "l_hand", "r_forearm"),
    ("r_forearm", "r_elbow", "r_hand", "r_forearm"),
    ("l_pelvis", "sacrum", "l_hip", "r_pelvis"),
    ("r_pelvis", "sacrum", "r_hip", "r_pelvis"),
    ("l_thigh", "l_hip", "l_knee", "r_thigh"),
    ("r_thigh", "r_hip", "r_knee", "r_thigh"),
    ("l_shank", "l_knee", "l_ankle", "r_shank"),
    ("r_shank", "r_knee", "r_ankle", "r_shank"),
    ("l_foot", "l_heel_flesh", "l_toe_flesh", "r_foot"),
    ("r_foot", "r_heel_flesh", "r_toe_flesh", "r_foot"),
)
CAPSULE_NAMES: tuple[str, ...] = tuple(c[0] for c in _CAPSULES)
# The points that touch the floor when grounded (`BodyModel.ground`).
_FEET = np.array([POINT_INDEX[k] for k in ("l_heel", "r_heel", "l_toe", "r_toe")], dtype=np.intp)
# The capsules that only the leg DOFs move (used to group renders in the IPF).
LEG_CAPSULES: dict[str, tuple[int, ...]] = {
    side: tuple(
        i
        for i, c in enumerate(_CAPSULES)
        if c[0][:2] == f"{side}_" and c[0][2:] in ("thigh", "shank", "foot")
    )
    for side in ("l", "r")
}


@dataclass
class BodyModel:
    """Forward kinematics and flesh of the 31-DOF model for a person of a given height."""

    height_m: float
    limb_girth: float = 1.0
    torso_girth: float = 1.0
    shape: BodyShape = field(init=False)
    lower: NDArray[np.float64] = field(init=False)
    upper: NDArray[np.float64] = field(init=False)
    _lengths: NDArray[np.float64] = field(init=False, repr=False)
    _cap_a: NDArray[np.intp] = field(init=False, repr=False)
    _cap_b: NDArray[np.intp] = field(init=False, repr=False)
    _r_a: NDArray[np.float64] = field(init=False, repr=False)
    _r_b: NDArray[np.float64] = field(init=False, repr=False)
    # the last configurations `ground` returned and their points (see `capsules`)
    _grounded: tuple[NDArray[np.float64], NDArray[np.float64]] | None = field(
        init=False, repr=False, compare=False, default=None
    )

    def __post_init__(self) -> None:
        if not 0.5 <= self.height_m <= 2.5:
            raise ValueError(f"height_m={self.height_m}: expected a person's height in 0.5-2.5 m")
        self.shape = BodyShape.from_height(self.height_m, self.limb_girth, self.torso_girth)
        lo = np.array([_RANGES_DEG[n][0] for n in DOF_NAMES], dtype=np.float64)
        hi = np.array([_RANGES_DEG[n][1] for n in DOF_NAMES], dtype=np.float64)
        lo[2], hi[2] = 0.40 * self.height_m, 0.62 * self.height_m
        self.lower, self.upper = lo, hi
        self._lengths = lengths_vector(self.shape)
        self._cap_a = np.array([POINT_INDEX[c[1]] for c in _CAPSULES])
        self._cap_b = np.array([POINT_INDEX[c[2]] for c in _CAPSULES])
        self._r_a = np.array([getattr(self.shape, c[3])[0] for c in _CAPSULES])
        self._r_b = np.array([getattr(self.shape, c[3])[1] for c in _CAPSULES])

    # ------------------------------------------------------------------ state
    def neutral(
        self, x: float = 0.0, y: float = 0.0, heading_deg: float = 0.0
    ) -> NDArray[np.float64]:
        """Standing upright at (x, y) facing ``heading_deg``: a (31,) configuration."""
        q = np.zeros(N_DOF)
        q[0], q[1], q[3] = x, y, heading_deg
        s = self.shape
        q[2] = s.thigh + s.shank + s.ankle_height
        q[DOF_INDEX["l_shoulder_abduction"]] = q[DOF_INDEX["r_shoulder_abduction"]] = 5.0
        q[DOF_INDEX["l_elbow_flexion"]] = q[DOF_INDEX["r_elbow_flexion"]] = 10.0
        return q

    def clamp(self, Q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Configurations (N, 31) clamped to the joint ranges; heading wrapped to [-180, 180)."""
        Q = np.clip(Q, self.lower, self.upper)
        Q[..., 3] = (Q[..., 3] + 180.0) % 360.0 - 180.0
        return Q

    def ground(self, Q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Configurations (N, 31) with root_z set so the lowest heel or toe touches the floor.

        Walking has no flight phase: one foot is always on the floor. Setting
        the sacrum height from that contact removes a DOF from the search and
        fixes the depth ambiguity of a single view (a model cannot float
        nearer the camera). Results are clamped to the root_z range.
        """
        Q = np.array(np.atleast_2d(Q), dtype=np.float64, copy=True, order="C")
        # root_z = clip(root_z - lowest foot point's z) and the points raised by the
        # change (root_z only translates the body), in one compiled pass with the
        # kinematics. `capsules` reuses the points when it is next asked for exactly
        # these Q (the IPF grounds its particles and then weighs them: one kinematics
        # pass, not two)
        P = ground_points(Q, self._lengths, _FEET, float(self.lower[2]), float(self.upper[2]))
        self._grounded = (Q.copy(), P)
        return Q

    def extended_points(self, Q: NDArray[np.float64]) -> NDArray[np.float64]:
        """All points (N, 29, 3) in `EXTENDED_POINTS` order, by the compiled kinematics."""
        Q = np.ascontiguousarray(np.atleast_2d(Q), dtype=np.float64)
        return forward_kinematics(Q, self._lengths)

    # --------------------------------------------------------------- kinematics
    def reference_frames(self, Q: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
        """All 19 points plus the extra flesh points, each (N, 3), in plain numpy.

        The readable statement of the kinematics; `extended_points` computes
        the same with numba and is what the tracker uses.
        """
        Q = np.atleast_2d(np.asarray(Q, dtype=np.float64))
        s = self.shape
        d = {n: Q[:, i] for i, n in enumerate(DOF_NAMES)}
        pts: dict[str, NDArray[np.float64]] = {}
        root = Q[:, 0:3]
        # pelvis: heading about z, obliquity about x (forward), tilt about y (left).
        R_p = _mm(
            _mm(_rot(2, d["heading"]), _rot(0, d["pelvis_obliquity"])), _rot(1, d["pelvis_tilt"])
        )
        pts["sacrum"] = root
        # trunk: positive flexion leans forward (Ry(+) tips z toward x).
        R_t = _mm(
            _mm(_mm(R_p, _rot(1, d["trunk_flexion"])), _rot(0, d["trunk_lateral"])),
            _rot(2, d["trunk_rotation"]),
        )
        up = np.array([0.0, 0.0, 1.0])
        pts["neck"] = root + _mv(R_t, up * s.trunk)
        R_h = _mm(_mm(R_t, _rot(1, d["neck_flexion"])), _rot(2, d["neck_rotation"]))
        pts["head"] = pts["neck"] + _mv(R_h, up * s.neck_to_head)
        off = np.array([0.0, s.trunk_half_depth_offset, 0.0])
        for side, sign in (("l", 1.0), ("r", -1.0)):
            pts[f"trunk_{side}_bottom"] = root + _mv(
                R_p, sign * off + np.array([0, 0, 0.04 * s.height])
            )
            pts[f"trunk_{side}_top"] = pts["neck"] + _mv(
                R_t, sign * off - np.array([0, 0, 0.06 * s.height])
            )
        down = np.array([0.0, 0.0, -1.0])
        for side, sign in (("l", 1.0), ("r", -1.0)):
            # arms: shoulder frame from the trunk; Ry(-flexion) swings the arm forward,
            # Rx(+-abduction) swings it out to that side.
            sh = pts["neck"] + _mv(
                R_t, np.array([0.0, sign * s.shoulder_half_width, -s.shoulder_drop])
            )
            R_ua = _mm(
                _mm(
                    _mm(R_t, _rot(1, -d[f"{side}_shoulder_flexion"])),
                    _rot(0, sign * d[f"{side}_shoulder_abduction"]),
                ),
                _rot(2, d[f"{side}_shoulder_rotation"]),
            )
            el = sh + _mv(R_ua, down * s.upper_arm)
            R_fa = _mm(R_ua, _rot(1, -d[f"{side}_elbow_flexion"]))
            wr = el + _mv(R_fa, down * s.forearm)
            pts[f"{side}_shoulder"], pts[f"{side}_elbow"], pts[f"{side}_wrist"] = sh, el, wr
            pts[f"{side}_hand"] = wr + _mv(R_fa, down * (0.5 * s.hand))
            # legs: Ry(-flexion) brings the thigh forward; Ry(+knee) folds the shank back.
            hip = root + _mv(R_p, np.array([0.0, sign * s.hip_half_width, 0.0]))
            R_th = _mm(
                _mm(
                    _mm(R_p, _rot(1, -d[f"{side}_hip_flexion"])),
                    _rot(0, sign * d[f"{side}_hip_abduction"]),
                ),
                _rot(2, sign * d[f"{side}_hip_rotation"]),
            )
            knee = hip + _mv(R_th, down * s.thigh)
            R_sh = _mm(R_th, _rot(1, d[f"{side}_knee_flexion"]))
            ankle = knee + _mv(R_sh, down * s.shank)
            R_ft = _mm(
                _mm(R_sh, _rot(1, -d[f"{side}_ankle_flexion"])),
                _rot(0, -sign * d[f"{side}_ankle_inversion"]),
            )
            heel = ankle + _mv(R_ft, np.array([-s.heel_back, 0.0, -s.ankle_height]))
            toe = ankle + _mv(R_ft, np.array([s.toe_forward, 0.0, -s.ankle_height]))
            pts[f"{side}_hip"], pts[f"{side}_knee"], pts[f"{side}_ankle"] = hip, knee, ankle
            pts[f"{side}_heel"], pts[f"{side}_toe"] = heel, toe
            rh, rt = s.r_foot
            pts[f"{side}_heel_flesh"] = ankle + _mv(
                R_ft, np.array([-s.heel_back + rh, 0.0, -s.ankle_height + rh])
            )
            pts[f"{side}_toe_flesh"] = ankle + _mv(
                R_ft, np.array([s.toe_forward - rt, 0.0, -s.ankle_height + rt])
            )
        # the sacrum is the mid-point of the hip joint centres by construction
        return pts

    def points(self, Q: NDArray[np.float64]) -> NDArray[np.float64]:
        """The 19 model points of configurations (N, 31) -> (N, 19, 3), in `JOINTS` order."""
        return self.extended_points(Q)[:, : len(JOINTS)]

    def capsules(
        self, Q: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Fleshed segments of configurations (N, 31).

        Returns
        -------
        A, B : (N, C, 3) ndarray
            Start and end centres of the C truncated cones.
        rA, rB : (C,) ndarray
            Their radii in metres at A and at B.
        """
        P, ia, ib, rA, rB = self.capsule_points(Q)
        return P[:, ia], P[:, ib], rA, rB

    def capsule_points(
        self, Q: NDArray[np.float64]
    ) -> tuple[
        NDArray[np.float64],
        NDArray[np.intp],
        NDArray[np.intp],
        NDArray[np.float64],
        NDArray[np.float64],
    ]:
        """The same segments as points and indices: P (N, 29, 3), ia, ib (C,), rA, rB (C,).

        Segment c runs from ``P[:, ia[c]]`` to ``P[:, ib[c]]``. The renderer
        projects the 29 points once and gathers the ends itself
        (`render.project_capsule_points`), instead of copying 34 ends per
        particle here.
        """
        memo = self._grounded
        if memo is not None and memo[0].shape == np.shape(Q) and np.array_equal(memo[0], Q):
            P = memo[1]
        else:
            P = self.extended_points(Q)
        return P, self._cap_a, self._cap_b, self._r_a, self._r_b

    def dof_table(self) -> list[dict[str, object]]:
        """Each DOF with its index, name, range and chain, for documentation and the CLI."""
        return [
            {
                "index": i,
                "name": n,
                "min": float(self.lower[i]),
                "max": float(self.upper[i]),
                "unit": "m" if i < 3 else "deg",
                "chain": DOF_CHAIN[i],
            }
            for i, n in enumerate(DOF_NAMES)
        ]


def joint_index(name: str) -> int:
    """Index of a model point in `JOINTS`; a clear error for an unknown name."""
    try:
        return JOINT_INDEX[name]
    except KeyError:
        raise ValueError(
            f"{name!r} is not a model point; expected one of {', '.join(JOINTS)}"
        ) from None
