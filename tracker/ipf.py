"""Interval Particle Filtering (Saboune & Charpillet, 2005).

One iteration per frame, three steps, no dynamic model:

1. *Selection*: sort the N weighted particles of the previous frame and keep
   the M heaviest *distinct* ones.
2. *Prediction*: split each configuration into L, the 'interesting' DOFs,
   and R, the rest. Replace L by a deterministic grid of I neighbours
   (``grid_points`` values per DOF, spaced ``interval_deg / (grid_points - 1)``
   apart and centred on the particle: -5, 0, +5 degrees for the paper's 10
   degree interval, so I = 3^4 = 81 for hips and knees of both legs), and add
   white noise to R. Clamp to the joint ranges. N = M * I (6561 for the paper).
3. *Measure*: weigh every particle against the frame's silhouettes. The
   estimate is the heaviest particle.

The white noise on R is drawn for each particle (``noise_per="particle"``,
the default, as the paper's prediction reads), or once per selected particle
and shared by its I neighbours (``noise_per="group"``), which keeps a group
identical but for the leg angles. The heaviest particle's own grid keeps its
R unchanged, so the estimate cannot drift by noise alone.

Initialisation is an exhaustive search over a grid of plausible
configurations (`initial_grid`), as in the paper.

The filter never calls the likelihood itself: the caller predicts, weighs,
and updates, so it stays pure and testable::

    ipf = IntervalParticleFilter(model, IPFConfig(), rng)
    ipf.initialise(Q0, W0)
    Q = ipf.predict()              # (M * I, 31)
    ipf.update(Q, weights(Q))      # sets the estimate
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numba as nb
import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.body_model import DOF_CHAIN, DOF_INDEX, DOF_NAMES, N_DOF, BodyModel
from gaitwatch.tracker.kinematics import clip

# Standard deviation of the white noise on the R DOFs, per frame at 20 fps
# (metres for root_x/y/z, degrees for angles). Root motion is also recentred by
# the silhouette's own displacement (see `IntervalParticleFilter.predict`).
DEFAULT_NOISE: dict[str, float] = {
    "root_x": 0.015,
    "root_y": 0.015,
    "root_z": 0.008,
    "heading": 1.0,
    "pelvis_tilt": 0.7,
    "pelvis_obliquity": 0.7,
    "trunk_flexion": 1.0,
    "trunk_lateral": 0.7,
    "trunk_rotation": 1.0,
    "neck_flexion": 1.0,
    "neck_rotation": 1.0,
    "l_hip_abduction": 1.0,
    "r_hip_abduction": 1.0,
    "l_hip_rotation": 1.0,
    "r_hip_rotation": 1.0,
    "l_ankle_flexion": 4.0,
    "r_ankle_flexion": 4.0,
    "l_ankle_inversion": 0.5,
    "r_ankle_inversion": 0.5,
    "l_shoulder_flexion": 4.0,
    "r_shoulder_flexion": 4.0,
    "l_shoulder_abduction": 1.0,
    "r_shoulder_abduction": 1.0,
    "l_shoulder_rotation": 1.0,
    "r_shoulder_rotation": 1.0,
    "l_elbow_flexion": 4.0,
    "r_elbow_flexion": 4.0,
    # the interesting DOFs get no noise by default: the grid covers them
    "l_hip_flexion": 0.0,
    "r_hip_flexion": 0.0,
    "l_knee_flexion": 0.0,
    "r_knee_flexion": 0.0,
}

# A weak pull toward a neutral walking posture, (mean, kappa per frame), for
# the out-of-plane DOFs that one side view cannot observe: without it they
# random-walk across their ranges and carry the knees and ankles out of the
# walking plane. Their stationary spread is sigma / sqrt(2 kappa); with
# several cameras the silhouettes outweigh the pull. The hips' mean is 2
# degrees of adduction: the stance hip is adducted through most of stance
# (Perry & Burnfield 2010, ch. 7), so the feet land near the line of
# progression (docs/tracker-decisions.md).
DEFAULT_PRIOR: dict[str, tuple[float, float]] = {
    "pelvis_obliquity": (0.0, 0.2),
    "trunk_lateral": (0.0, 0.2),
    "trunk_rotation": (0.0, 0.2),
    "l_hip_abduction": (-2.0, 0.2),
    "r_hip_abduction": (-2.0, 0.2),
    "l_hip_rotation": (0.0, 0.2),
    "r_hip_rotation": (0.0, 0.2),
    "l_ankle_inversion": (0.0, 0.2),
    "r_ankle_inversion": (0.0, 0.2),
    "l_shoulder_abduction": (6.0, 0.1),
    "r_shoulder_abduction": (6.0, 0.1),
    "l_shoulder_rotation": (0.0, 0.2),
    "r_shoulder_rotation": (0.0, 0.2),
}

PAPER_INTERESTING: tuple[str, ...] = (
    "l_hip_flexion",
    "l_knee_flexion",
    "r_hip_flexion",
    "r_knee_flexion",
)


@dataclass(frozen=True)
class IPFConfig:
    """Parameters of the filter; the defaults are the paper's (M = 81, I = 81, 10 degrees)."""

    M: int = 81
    interval_deg: float = 10.0
    # per-DOF multiplier of the interval width (the paper uses one width for all)
    interval_scale: dict[str, float] = field(default_factory=dict)
    grid_points: int = 3
    interesting: tuple[str, ...] = PAPER_INTERESTING
    noise: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_NOISE))
    noise_per: str = "particle"
    prior: dict[str, tuple[float, float]] = field(default_factory=lambda: dict(DEFAULT_PRIOR))
    grounded: bool = True  # root height from the lowest foot (walking has no flight phase)

    def __post_init__(self) -> None:
        if self.M < 1:
            raise ValueError(f"M={self.M}: need at least one selected particle")
        if self.grid_points < 1:
            raise ValueError(f"grid_points={self.grid_points}: need at least one value per DOF")
        if self.interval_deg < 0:
            raise ValueError(f"interval_deg={self.interval_deg}: must be >= 0")
        for name in (*self.interesting, *self.noise, *self.prior, *self.interval_scale):
            if name not in DOF_INDEX:
                raise ValueError(f"{name!r} is not a DOF; expected one of {', '.join(DOF_NAMES)}")
        if self.noise_per not in ("group", "particle"):
            raise ValueError(f"noise_per={self.noise_per!r}: expected 'group' or 'particle'")

    @property
    def I(self) -> int:  # noqa: E743 - the paper's name
        """Neighbours per selected particle: grid_points ** len(interesting)."""
        return self.grid_points ** len(self.interesting)

    @property
    def N(self) -> int:
        """Particles per frame, M * I."""
        return self.M * self.I


def neighbour_offsets(cfg: IPFConfig) -> NDArray[np.float64]:
    """The (I, 31) grid of offsets applied to a selected particle's L DOFs.

    Values per DOF are evenly spaced over [-interval/2, +interval/2]
    (a single value means 0).

    >>> neighbour_offsets(IPFConfig()).shape
    (81, 31)
    """
    if cfg.grid_points == 1:
        unit = np.zeros(1)
    else:
        unit = np.linspace(-0.5, 0.5, cfg.grid_points)
    idx = [DOF_INDEX[n] for n in cfg.interesting]
    widths = [cfg.interval_deg * cfg.interval_scale.get(n, 1.0) for n in cfg.interesting]
    grid = np.array(list(itertools.product(*[unit * w for w in widths])), dtype=np.float64)
    offsets = np.zeros((grid.shape[0], N_DOF))
    offsets[:, idx] = grid
    return offsets


def select_distinct(
    Q: NDArray[np.float64], W: NDArray[np.float64], M: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The M heaviest distinct configurations of (N, 31), heaviest first.

    Two particles are the same configuration when every DOF agrees to 1e-9.
    Equal weights keep the particles' order. With fewer than M distinct
    particles, the heaviest are repeated (the noise on R makes the copies
    differ after prediction).

    Only the heaviest few times M candidates are sorted and compared (a
    partial selection, widened when they hold too many duplicates): sorting
    all 8800 particles of a frame twice cost a seventh of the frame.
    """
    N = W.shape[0]
    k = min(N, 4 * M)
    while True:
        if k < N:
            # every particle at least as heavy as the k-th heaviest: ties at the
            # threshold stay in, so the result is that of a full stable sort
            kth = np.partition(W, N - k)[N - k]
            cand = np.flatnonzero(W >= kth)
        else:
            cand = np.arange(N)
        cand = cand[np.argsort(-W[cand], kind="stable")]
        Qs = Q[cand]
        # one key per row: the bytes of the rounded configuration (exact, and much
        # faster than np.unique over rows)
        keys = np.ascontiguousarray(np.round(Qs, 9) + 0.0).view(
            np.dtype((np.void, Qs.shape[1] * 8))
        )
        _, first = np.unique(keys.ravel(), return_index=True)
        if first.size >= M or cand.size == N:
            break
        k = min(N, 4 * k)
    keep = np.sort(first)[:M]
    if keep.size < M:
        keep = np.resize(keep, M)
    return Qs[keep], W[cand][keep]


class IntervalParticleFilter:
    """The IPF's particle set and its selection / prediction / update steps."""

    def __init__(
        self,
        model: BodyModel,
        config: IPFConfig | None = None,
        rng: np.random.Generator | None = None,
    ) -> None:
        self.model = model
        self.config = config or IPFConfig()
        self.rng = rng if rng is not None else np.random.default_rng()
        self.offsets = neighbour_offsets(self.config)
        self.sigma = np.array([self.config.noise.get(n, 0.0) for n in DOF_NAMES])
        prior = self.config.prior
        self.prior_mean = np.array([prior.get(n, (0.0, 0.0))[0] for n in DOF_NAMES])
        self.prior_kappa = np.array([prior.get(n, (0.0, 0.0))[1] for n in DOF_NAMES])
        self.particles: NDArray[np.float64] | None = None
        self.weights: NDArray[np.float64] | None = None

    @property
    def estimate(self) -> NDArray[np.float64]:
        """The heaviest particle (31,) of the last update."""
        if self.particles is None or self.weights is None:
            raise RuntimeError("the filter has no particles yet: call initialise() first")
        return self.particles[int(np.argmax(self.weights))]

    @property
    def best_weight(self) -> float:
        """Weight of the estimate."""
        if self.weights is None:
            raise RuntimeError("the filter has no particles yet: call initialise() first")
        return float(np.max(self.weights))

    def initialise(self, Q: NDArray[np.float64], W: NDArray[np.float64]) -> None:
        """Start from weighed particles, e.g. the exhaustive grid of the first frame."""
        Q = np.atleast_2d(np.asarray(Q, dtype=np.float64))
        W = np.asarray(W, dtype=np.float64)
        if Q.shape != (W.shape[0], N_DOF):
            raise ValueError(f"particles {Q.shape} and weights {W.shape} do not match (N, {N_DOF})")
        self.particles, self.weights = Q, W

    def predict(
        self,
        shift: NDArray[np.float64] | None = None,
        noise_scale: float = 1.0,
        *,
        M: int | None = None,
        interval_factor: float = 1.0,
        prior: bool = True,
        damp_axis: NDArray[np.float64] | None = None,
        damp: float = 1.0,
    ) -> NDArray[np.float64]:
        """Selection and prediction: the (M * I, 31) particles to weigh next.

        ``shift`` (31,) is added to every selected particle before its grid is
        built: the pipeline passes the displacement of the body origin seen in
        the silhouettes, so the root follows the person without a dynamic model.
        ``M`` (default: the configuration's) and ``interval_factor`` (scales the
        grid) serve a refinement pass on the same frame: fewer particles, a
        finer grid (see `SequenceTracker`); ``prior=False`` skips the posture
        pull, which belongs to the frame-to-frame step only. ``damp_axis``, a
        unit floor direction (2,), scales the root's noise along it by ``damp``:
        the pipeline damps the depth that no camera sees sideways, which the
        silhouette can hardly tell and a depth cue sets instead.
        """
        if self.particles is None or self.weights is None:
            raise RuntimeError("the filter has no particles yet: call initialise() first")
        cfg = self.config
        S, _ = select_distinct(self.particles, self.weights, cfg.M if M is None else M)
        if shift is not None:
            S = S + shift
        if prior:
            # R <- R + kappa (mean - R): the weak posture prior (zero kappa elsewhere)
            S = S + self.prior_kappa * (self.prior_mean - S)
        sigma = self.sigma * noise_scale
        offsets = self.offsets * interval_factor
        if cfg.noise_per == "group":
            # R += white noise, shared by the group; the heaviest particle's group
            # keeps its R unchanged, so the estimate cannot drift by noise alone
            # on a frame that did not change
            noise = self.rng.standard_normal(S.shape) * sigma
            noise[0] = 0.0
            S = S + _damped(noise, damp_axis, damp)
            Q = (S[:, None, :] + offsets[None, :, :]).reshape(-1, N_DOF)
        else:
            noise = self.rng.standard_normal((S.shape[0] * offsets.shape[0], N_DOF))
            noise *= sigma
            noise[: offsets.shape[0]] = 0.0  # the heaviest particle's grid keeps its R
            # Q = clamp(S + offset + noise), in one compiled pass (`spread`)
            Q = spread(S, offsets, _damped(noise, damp_axis, damp), self.model)
            return self.model.ground(Q) if cfg.grounded else Q
        Q = self.model.clamp(Q)
        return self.model.ground(Q) if cfg.grounded else Q

    def update(
        self, Q: NDArray[np.float64], W: NDArray[np.float64], *, merge: bool = False
    ) -> NDArray[np.float64]:
        """Measure step: keep the weighed particles; returns the estimate.

        ``merge=True`` adds them to the particles already held (a refinement
        pass on the same frame), so the next selection chooses among both.
        """
        if merge and self.particles is not None and self.weights is not None:
            Q = np.concatenate([self.particles, np.atleast_2d(Q)])
            W = np.concatenate([self.weights, np.asarray(W, dtype=np.float64)])
        self.initialise(Q, W)
        return self.estimate


@nb.njit(cache=True)
def _spread(S, offsets, noise, lower, upper):  # type: ignore[no-untyped-def]
    G, D = S.shape
    K = offsets.shape[0]  # the paper's I
    Q = np.empty((G * K, D))
    for g in range(G):
        for i in range(K):
            n = g * K + i
            for d in range(D):
                Q[n, d] = clip(S[g, d] + offsets[i, d] + noise[n, d], lower[d], upper[d])
            Q[n, 3] = (Q[n, 3] + 180.0) % 360.0 - 180.0
    return Q


def spread(
    S: NDArray[np.float64],
    offsets: NDArray[np.float64],
    noise: NDArray[np.float64],
    model: BodyModel,
) -> NDArray[np.float64]:
    """The grid of every selected particle with its noise, clamped: (G * I, 31).

    Q[g I + i] = clamp(S[g] + offsets[i] + noise[g I + i]) for S (G, 31), offsets
    (I, 31) and noise (G I, 31): `BodyModel.clamp` of the numpy broadcast, bit for bit,
    without its three temporary (G I, 31) arrays (predict's numpy cost a fifth of the
    IPF layer's likelihoods).
    """
    return _spread(  # type: ignore[no-any-return]
        np.ascontiguousarray(S, dtype=np.float64),
        np.ascontiguousarray(offsets, dtype=np.float64),
        np.ascontiguousarray(noise, dtype=np.float64),
        model.lower,
        model.upper,
    )


def leg_search(
    model: BodyModel,
    q: NDArray[np.float64],
    hip_deg: tuple[float, ...] = (-25.0, -10.0, 5.0, 20.0, 35.0, 50.0),
    knee_deg: tuple[float, ...] = (0.0, 20.0, 40.0, 60.0),
) -> NDArray[np.float64]:
    """Configurations that are ``q`` but for one leg, set to each hip x knee pair of a grid.

    A per-leg version of the exhaustive initial search: the IPF's grid moves a
    leg by half an interval per frame, so a leg that locked onto the other
    leg's silhouette (both model legs on one image leg, a side view's classic
    failure) could never jump back. Returns (2 * len(hip) * len(knee), 31),
    clamped and grounded.
    """
    pairs = np.array(list(itertools.product(hip_deg, knee_deg)), dtype=np.float64)
    return _each_leg_set(model, q, ("hip_flexion", "knee_flexion"), pairs)


def _each_leg_set(
    model: BodyModel, q: NDArray[np.float64], dofs: tuple[str, ...], values: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``q`` with the left leg's ``dofs`` set to each row of ``values`` (K, len(dofs)),
    then the right leg's: (2 K, 31), clamped and grounded."""
    out = []
    for side in ("l", "r"):
        Q = np.repeat(np.asarray(q, dtype=np.float64)[None, :], values.shape[0], axis=0)
        for j, dof in enumerate(dofs):
            Q[:, DOF_INDEX[f"{side}_{dof}"]] = values[:, j]
        out.append(Q)
    return model.ground(model.clamp(np.concatenate(out)))


# The two legs' DOFs, in the same order (hip flexion ... ankle inversion).
_LEFT_LEG = [i for i, chain in enumerate(DOF_CHAIN) if chain == "left_leg"]
_RIGHT_LEG = [i for i, chain in enumerate(DOF_CHAIN) if chain == "right_leg"]


def legs_exchanged(model: BodyModel, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """``q`` (31,) or (N, 31) with the left and right legs' angles exchanged: (N, 31), grounded.

    Seen from the side, a walker with the left leg forward and one with the
    right leg forward cast nearly the same silhouette; only the near foot's
    slightly lower floor line and larger size tell them apart. Both legs must
    change at once to go from one to the other, which neither the IPF's grid
    nor the one-leg `leg_search` can do, so a model a half-cycle out of phase
    would stay so.
    """
    q = np.atleast_2d(np.asarray(q, dtype=np.float64))
    Q = q.copy()
    Q[:, _LEFT_LEG], Q[:, _RIGHT_LEG] = q[:, _RIGHT_LEG], q[:, _LEFT_LEG]
    return model.ground(model.clamp(Q))


def ankle_search(
    model: BodyModel,
    q: NDArray[np.float64],
    ankle_deg: tuple[float, ...] = (-30.0, -20.0, -10.0, 0.0, 10.0, 20.0),
) -> NDArray[np.float64]:
    """Configurations that are ``q`` but for one ankle's flexion, set to each value of a grid.

    The ankle is not an 'interesting' DOF: only white noise moves it, a few
    degrees a frame, while it plantarflexes some 20 degrees in the 0.1 s
    before toe-off and flattens the foot as fast after heel strike. A model
    foot that lags there lifts its toe early. Returns (2 * len(ankle_deg), 31),
    clamped and grounded.
    """
    values = np.asarray(ankle_deg, dtype=np.float64)[:, None]
    return _each_leg_set(model, q, ("ankle_flexion",), values)


def _damped(
    noise: NDArray[np.float64], axis: NDArray[np.float64] | None, factor: float
) -> NDArray[np.float64]:
    """``noise`` (N, 31) with its root x/y component along the unit floor ``axis`` scaled."""
    if axis is None or factor == 1.0:
        return noise
    e = np.asarray(axis, dtype=np.float64)
    along = noise[:, :2] @ e
    noise[:, :2] -= (1.0 - factor) * along[:, None] * e
    return noise


def initial_grid(
    model: BodyModel,
    origin_xy: NDArray[np.float64],
    *,
    headings_deg: NDArray[np.float64] | None = None,
    hip_deg: tuple[float, ...] = (-20.0, 0.0, 20.0, 35.0),
    knee_deg: tuple[float, ...] = (0.0, 25.0, 50.0),
    xy_offsets_m: tuple[float, ...] = (-0.12, 0.0, 0.12),
) -> NDArray[np.float64]:
    """The exhaustive grid of plausible walking configurations around a body origin.

    Every combination of heading, both hips' and knees' flexion and a small
    offset of the origin on the floor; the rest of the body neutral, the
    sacrum at its walking height. Returns (K, 31).
    """
    if headings_deg is None:
        headings_deg = np.arange(-180.0, 180.0, 30.0)
    base = model.neutral(float(origin_xy[0]), float(origin_xy[1]))
    base[2] = 0.52 * model.height_m
    iH, iKl, iHr, iKr = (
        DOF_INDEX[n] for n in ("l_hip_flexion", "l_knee_flexion", "r_hip_flexion", "r_knee_flexion")
    )
    combos = np.array(
        list(
            itertools.product(
                headings_deg, hip_deg, knee_deg, hip_deg, knee_deg, xy_offsets_m, xy_offsets_m
            )
        )
    )
    Q = np.repeat(base[None, :], combos.shape[0], axis=0)
    Q[:, 3] = combos[:, 0]
    Q[:, iH], Q[:, iKl], Q[:, iHr], Q[:, iKr] = (
        combos[:, 1],
        combos[:, 2],
        combos[:, 3],
        combos[:, 4],
    )
    Q[:, 0] += combos[:, 5]
    Q[:, 1] += combos[:, 6]
    return model.ground(model.clamp(Q))
