"""Forward kinematics of the body model compiled with numba: one loop over particles.

The same equations as `BodyModel.reference_frames` (plain numpy, kept as
the reference the tests compare against), written per particle with 3x3
matrices: 0.61 us a particle on one thread, 4 ms for the 6561 particles of a
frame (`NUMBA_NUM_THREADS=1 scripts/profile_kernel.py`, "fk"), instead of the
tens of milliseconds of batched numpy products.

Point order of the output: `EXTENDED_POINTS`, the 19 `JOINTS` followed by
the extra flesh points (trunk cone ends, hands).
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.joints import JOINTS

EXTRA_POINTS: tuple[str, ...] = (
    "trunk_l_bottom",
    "trunk_l_top",
    "trunk_r_bottom",
    "trunk_r_top",
    "l_hand",
    "r_hand",
    "l_heel_flesh",
    "r_heel_flesh",
    "l_toe_flesh",
    "r_toe_flesh",
)
EXTENDED_POINTS: tuple[str, ...] = JOINTS + EXTRA_POINTS
POINT_INDEX: dict[str, int] = {n: i for i, n in enumerate(EXTENDED_POINTS)}

# Layout of the lengths vector passed to the kernel.
LENGTH_KEYS: tuple[str, ...] = (
    "height",
    "thigh",
    "shank",
    "ankle_height",
    "heel_back",
    "toe_forward",
    "hip_half_width",
    "trunk",
    "trunk_half_depth_offset",
    "neck_to_head",
    "shoulder_half_width",
    "shoulder_drop",
    "upper_arm",
    "forearm",
    "hand",
    "foot_heel_radius",
    "foot_toe_radius",
)


@nb.njit(cache=True, inline="always")
def _rot(axis, deg, out):  # type: ignore[no-untyped-def]
    a = deg * (np.pi / 180.0)
    c = np.cos(a)
    s = np.sin(a)
    out[:, :] = 0.0
    if axis == 0:
        out[0, 0] = 1.0
        out[1, 1] = c
        out[2, 2] = c
        out[1, 2] = -s
        out[2, 1] = s
    elif axis == 1:
        out[1, 1] = 1.0
        out[2, 2] = c
        out[0, 0] = c
        out[2, 0] = -s
        out[0, 2] = s
    else:
        out[2, 2] = 1.0
        out[0, 0] = c
        out[1, 1] = c
        out[0, 1] = -s
        out[1, 0] = s


@nb.njit(cache=True, inline="always")
def _chain(R, axis, deg, tmp, out):  # type: ignore[no-untyped-def]
    """out = R @ rot(axis, deg).

    Only the rotation's non-zero entries are multiplied: the full product's terms
    in a zero or a one are exact (x * 0 adds a zero, x * 1 is x), so this is the
    full 3x3 product's result with a third of its arithmetic (the kinematics were
    a sixth of the tracker's time).
    """
    a = deg * (np.pi / 180.0)
    c = np.cos(a)
    s = np.sin(a)
    for i in range(3):
        r0 = R[i, 0]
        r1 = R[i, 1]
        r2 = R[i, 2]
        if axis == 0:
            out[i, 0] = r0
            out[i, 1] = r1 * c + r2 * s
            out[i, 2] = r1 * -s + r2 * c
        elif axis == 1:
            out[i, 0] = r0 * c + r2 * -s
            out[i, 1] = r1
            out[i, 2] = r0 * s + r2 * c
        else:
            out[i, 0] = r0 * c + r1 * s
            out[i, 1] = r0 * -s + r1 * c
            out[i, 2] = r2


@nb.njit(cache=True, inline="always")
def _put(P, n, k, base, R, vx, vy, vz):  # type: ignore[no-untyped-def]
    """P[n, k] = base + R @ v."""
    for i in range(3):
        P[n, k, i] = base[i] + R[i, 0] * vx + R[i, 1] * vy + R[i, 2] * vz


@nb.njit(cache=True)
def _fk_range(Q, L, P, n0, n1):  # type: ignore[no-untyped-def]
    """Points P[n] of configurations Q[n] for n0 <= n < n1; one set of scratch matrices."""
    H, thigh, shank, ankle_h, heel_b, toe_f, hip_hw = L[0], L[1], L[2], L[3], L[4], L[5], L[6]
    trunk, tdo, n2h, sh_hw, sh_drop, ua, fa, hand = (
        L[7],
        L[8],
        L[9],
        L[10],
        L[11],
        L[12],
        L[13],
        L[14],
    )
    rh, rt = L[15], L[16]
    tmp = np.empty((3, 3))
    A = np.empty((3, 3))
    B = np.empty((3, 3))
    Rp = np.empty((3, 3))
    Rt = np.empty((3, 3))
    Rh = np.empty((3, 3))
    R1 = np.empty((3, 3))
    R2 = np.empty((3, 3))
    R3 = np.empty((3, 3))
    for n in range(n0, n1):
        q = Q[n]
        root = q[0:3]
        # pelvis: heading (z), obliquity (x), tilt (y)
        _rot(2, q[3], A)
        _chain(A, 0, q[5], tmp, B)
        _chain(B, 1, q[4], tmp, Rp)
        for i in range(3):
            P[n, 0, i] = root[i]
        # trunk and head
        _chain(Rp, 1, q[6], tmp, A)
        _chain(A, 0, q[7], tmp, B)
        _chain(B, 2, q[8], tmp, Rt)
        _put(P, n, 1, root, Rt, 0.0, 0.0, trunk)
        neck = P[n, 1]
        _chain(Rt, 1, q[9], tmp, A)
        _chain(A, 2, q[10], tmp, Rh)
        _put(P, n, 2, neck, Rh, 0.0, 0.0, n2h)
        # trunk cone ends: l bottom 19, l top 20, r bottom 21, r top 22
        _put(P, n, 19, root, Rp, 0.0, tdo, 0.04 * H)
        _put(P, n, 20, neck, Rt, 0.0, tdo, -0.06 * H)
        _put(P, n, 21, root, Rp, 0.0, -tdo, 0.04 * H)
        _put(P, n, 22, neck, Rt, 0.0, -tdo, -0.06 * H)
        for side in range(2):
            sign = 1.0 if side == 0 else -1.0
            # arms: shoulder 3/4, elbow 5/6, wrist 7/8, hand 23/24; DOFs 23.. / 27..
            a0 = 23 + 4 * side
            _put(P, n, 3 + side, neck, Rt, 0.0, sign * sh_hw, -sh_drop)
            _chain(Rt, 1, -q[a0], tmp, A)
            _chain(A, 0, sign * q[a0 + 1], tmp, B)
            _chain(B, 2, q[a0 + 2], tmp, R1)
            _put(P, n, 5 + side, P[n, 3 + side], R1, 0.0, 0.0, -ua)
            _chain(R1, 1, -q[a0 + 3], tmp, R2)
            _put(P, n, 7 + side, P[n, 5 + side], R2, 0.0, 0.0, -fa)
            _put(P, n, 23 + side, P[n, 7 + side], R2, 0.0, 0.0, -0.5 * hand)
            # legs: hip 9/10, knee 11/12, ankle 13/14, heel 15/16, toe 17/18; DOFs 11.. / 17..
            l0 = 11 + 6 * side
            _put(P, n, 9 + side, root, Rp, 0.0, sign * hip_hw, 0.0)
            _chain(Rp, 1, -q[l0], tmp, A)
            _chain(A, 0, sign * q[l0 + 1], tmp, B)
            _chain(B, 2, sign * q[l0 + 2], tmp, R1)
            _put(P, n, 11 + side, P[n, 9 + side], R1, 0.0, 0.0, -thigh)
            _chain(R1, 1, q[l0 + 3], tmp, R2)
            _put(P, n, 13 + side, P[n, 11 + side], R2, 0.0, 0.0, -shank)
            _chain(R2, 1, -q[l0 + 4], tmp, A)
            _chain(A, 0, -sign * q[l0 + 5], tmp, R3)
            _put(P, n, 15 + side, P[n, 13 + side], R3, -heel_b, 0.0, -ankle_h)
            _put(P, n, 17 + side, P[n, 13 + side], R3, toe_f, 0.0, -ankle_h)
            # foot cone centres one radius inside the sole points, so the flesh
            # ends at the heel, the toe tip and the sole (none below the floor)
            _put(P, n, 25 + side, P[n, 13 + side], R3, -heel_b + rh, 0.0, -ankle_h + rh)
            _put(P, n, 27 + side, P[n, 13 + side], R3, toe_f - rt, 0.0, -ankle_h + rt)


@nb.njit(cache=True)
def _fk_serial(Q, L):  # type: ignore[no-untyped-def]
    P = np.empty((Q.shape[0], 29, 3))
    _fk_range(Q, L, P, 0, Q.shape[0])
    return P


@nb.njit(cache=True, parallel=True)
def _fk_parallel(Q, L, chunks):  # type: ignore[no-untyped-def]
    N = Q.shape[0]
    P = np.empty((N, 29, 3))
    size = (N + chunks - 1) // chunks
    for c in nb.prange(chunks):
        _fk_range(Q, L, P, c * size, min(N, (c + 1) * size))
    return P


#: Batches of fewer configurations than this run on one thread: waking the second
#: costs more than it saves on a shared two-core machine (`render.PARALLEL_MIN`).
PARALLEL_MIN = 4096


def forward_kinematics(Q: NDArray[np.float64], L: NDArray[np.float64]) -> NDArray[np.float64]:
    """All 29 extended points (N, 29, 3) of configurations Q (N, 31); L the lengths vector."""
    Q = np.ascontiguousarray(Q, dtype=np.float64)
    threads = nb.get_num_threads()
    if threads > 1 and Q.shape[0] >= PARALLEL_MIN:
        return _fk_parallel(Q, L, threads)  # type: ignore[no-any-return]
    return _fk_serial(Q, L)  # type: ignore[no-any-return]


@nb.njit(cache=True, inline="always")
def clip(x, lo, hi):  # type: ignore[no-untyped-def]
    """``np.clip(x, lo, hi)`` of one float, bit for bit: min(max(x, lo), hi) with numpy's
    max(a, b) = a if a > b else b (so a tie, 0.0 against -0.0, gives b), NaN kept."""
    if x != x:
        return x
    t = x if x > lo else lo
    return t if t < hi else hi


@nb.njit(cache=True)
def _ground_range(Q, L, feet, z_lo, z_hi, P, n0, n1):  # type: ignore[no-untyped-def]
    """Points of Q[n0:n1] into P, then root_z set so the lowest of ``feet`` is at z = 0.

    `BodyModel.ground`'s numbers, computed in place: root_z = clip(z - lowest, z_lo,
    z_hi), and the points raised by the change (root_z only translates the body).
    """
    _fk_range(Q, L, P, n0, n1)
    K = P.shape[1]
    for n in range(n0, n1):
        low = P[n, feet[0], 2]
        for f in range(1, feet.shape[0]):
            low = min(low, P[n, feet[f], 2])
        z0 = Q[n, 2]
        z = clip(z0 - low, z_lo, z_hi)
        Q[n, 2] = z
        dz = z - z0
        for k in range(K):
            P[n, k, 2] += dz


@nb.njit(cache=True)
def _ground_serial(Q, L, feet, z_lo, z_hi):  # type: ignore[no-untyped-def]
    P = np.empty((Q.shape[0], 29, 3))
    _ground_range(Q, L, feet, z_lo, z_hi, P, 0, Q.shape[0])
    return P


@nb.njit(cache=True, parallel=True)
def _ground_parallel(Q, L, feet, z_lo, z_hi, chunks):  # type: ignore[no-untyped-def]
    N = Q.shape[0]
    P = np.empty((N, 29, 3))
    size = (N + chunks - 1) // chunks
    for c in nb.prange(chunks):
        _ground_range(Q, L, feet, z_lo, z_hi, P, c * size, min(N, (c + 1) * size))
    return P


def ground_points(
    Q: NDArray[np.float64],
    L: NDArray[np.float64],
    feet: NDArray[np.intp],
    z_lo: float,
    z_hi: float,
) -> NDArray[np.float64]:
    """Ground configurations Q (N, 31) in place and return their points (N, 29, 3).

    root_z is set so the lowest of the ``feet`` points touches z = 0, clipped to
    [z_lo, z_hi]; one compiled pass with the kinematics instead of four numpy passes
    over the points (`BodyModel.ground` is the caller and states the rule).
    """
    threads = nb.get_num_threads()
    if threads > 1 and Q.shape[0] >= PARALLEL_MIN:
        return _ground_parallel(Q, L, feet, z_lo, z_hi, threads)  # type: ignore[no-any-return]
    return _ground_serial(Q, L, feet, z_lo, z_hi)  # type: ignore[no-any-return]


def lengths_vector(shape: object) -> NDArray[np.float64]:
    """The kernel's lengths vector from a `BodyShape`."""
    return np.array([float(getattr(shape, k)) for k in LENGTH_KEYS])
