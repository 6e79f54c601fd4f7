"""The walker's path on the floor, with one camera's depth uncertainty taken into account.

A lone camera measures where a person is *across* its view to a pixel, but
how far away only through the person's apparent size: a tracker's depth
wobbles along the viewing ray (issue 16: about +-0.3 m at 10 m on the Sports2D
clip) and can jump by metres where the silhouette is cut (sarwesh, the first
and last 10 frames). Read naively, such a wobble turns the heading of a side
walk by tens of degrees. So the floor velocity used for the heading and the
walking decision is split, frame by frame, into

- ``u``: across the viewing direction ``n`` (trusted), and
- ``w``: along ``n`` (depth), whose low-passed value is *shrunk* toward its
  slow trend ``w_L`` (`TRAVEL_SIGMA_S`) by its uncertainty,
  ``w' = w_L + sign(w - w_L) max(0, |w - w_L| - DEPTH_K sigma_w)`` with
  ``sigma_w = sqrt(2) sigma_n / HEADING_WINDOW_S`` (the error of a displacement
  over about one stride, divided by its time), ``sigma_n`` the depth noise;

and frames where the path moves along ``n`` faster than anyone walks
(`MAX_DEPTH_SPEED_MPS`) are *depth jumps*: their ``w`` is set to 0 (the
person went on across the view; the tracker's depth did not follow).

The weak direction ``n`` is the ray from the camera when one camera's
centre is given (``sigma_n`` = `DEPTH_NOISE_FRACTION` of the distance);
without one, it is across the local direction of travel, since only noise
across the travel turns the heading (noise along it changes the speed), and
``sigma_n`` is the robust spread (1.4826 MAD) of the path's deviation
across the travel from its own low-pass (`RESIDUAL_SIGMA_S`): a walk's sway
of a few centimetres shrinks nothing that matters, a side view's depth
wobble shrinks itself. Several cameras (triangulated depth) leave the
velocity as it is.

Recommended use::

    from gaitwatch.tracker.gait.floor_path import floor_velocity
    heading_v, travel_v, jumps = floor_velocity(sacrum, fps)   # (T, 2) m/s, (T, 2), (T,) bool
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.gait.signal import smooth

Array = NDArray[np.float64]

#: Low-pass of the floor velocity before its heading is read (about one stride).
HEADING_SIGMA_S = 0.4
#: The span a Gaussian of `HEADING_SIGMA_S` averages over (+-1.25 sigma).
HEADING_WINDOW_S = 1.0
#: The path's deviation from a low-pass of this sigma is its noise (periods under ~4 s).
RESIDUAL_SIGMA_S = 0.5
#: Low-pass of the local direction of travel (without a camera, noise is read across it).
TRAVEL_SIGMA_S = 1.0
#: Depth noise (1 sigma) of one camera, as a fraction of the distance: 0.3 m at 10 m.
DEPTH_NOISE_FRACTION = 0.03
#: Smallest depth noise assumed (m).
MIN_DEPTH_NOISE_M = 0.01
#: Shrink the depth velocity by this many of its standard deviations.
DEPTH_K = 2.5
#: Faster than this along the viewing ray is a tracker's depth jump, not walking.
MAX_DEPTH_SPEED_MPS = 3.0
#: A jump's velocity is read over this low-pass, and the jump widened by it on each side.
JUMP_SIGMA_S = 0.05


def _unit(v: Array) -> Array:
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / np.linalg.norm(v, axis=1, keepdims=True)


def depth_direction(
    p: Array, fps: float, camera_centers: Array | None = None
) -> tuple[Array | None, Array | None, NDArray[np.bool_]]:
    """Per-frame weak direction ``n`` (T, 2), its noise ``sigma_n`` (T,) and the depth jumps.

    One camera given: ``n`` is its viewing ray to the (low-passed) path and
    ``sigma_n`` `DEPTH_NOISE_FRACTION` of the distance. Without a camera,
    ``n`` is across the local direction of travel (noise along the travel
    changes the speed, not the heading) and ``sigma_n`` the robust spread
    of the path's deviation across it (`RESIDUAL_SIGMA_S`). The travel
    direction is read with the depth jumps left out, found first against
    the walk's median velocity.

    Parameters
    ----------
    p : (T, 2) ndarray
        Floor path (m), NaN where lost.
    fps : float
    camera_centers : (k, 3) ndarray, optional
        World centres of the cameras that tracked the path.

    Returns
    -------
    n, sigma_n : ndarrays, or (None, None) with several cameras (their depth
        is triangulated) or too short a path.
    jumps : (T,) bool ndarray
    """
    T = p.shape[0]
    none = np.zeros(T, dtype=bool)
    fin = np.all(np.isfinite(p), axis=1)
    if fin.sum() < 5:
        return None, None, none
    C = None if camera_centers is None else np.asarray(camera_centers, float).reshape(-1, 3)
    if C is not None and C.shape[0] != 1:
        return None, None, none
    raw = np.gradient(p, axis=0) * fps
    if C is not None:
        ray = smooth(p, RESIDUAL_SIGMA_S * fps) - C[0, :2]
        n = _unit(ray)
        sigma = np.maximum(MIN_DEPTH_NOISE_M, DEPTH_NOISE_FRACTION * np.linalg.norm(ray, axis=1))
        return n, sigma, _jumps(raw, n, fps)
    med = np.nanmedian(raw[fin], axis=0)
    if not np.all(np.isfinite(med)) or np.linalg.norm(med) < 1e-6:
        return None, None, none
    n0 = np.tile(np.array([-med[1], med[0]]) / np.linalg.norm(med), (T, 1))
    jumps = _jumps(raw, n0, fps)
    travel = smooth(np.where(jumps[:, None], np.nan, raw), TRAVEL_SIGMA_S * fps)
    travel = np.where(np.isfinite(travel), travel, med)
    f = _unit(travel)
    n = np.stack([-f[:, 1], f[:, 0]], axis=1)
    r = p - smooth(np.where(jumps[:, None], np.nan, p), RESIDUAL_SIGMA_S * fps)
    across = np.sum(r * n, axis=1)
    across = across[np.isfinite(across) & ~jumps]
    if across.size < 5:
        return None, None, jumps
    mad = 1.4826 * float(np.median(np.abs(across - np.median(across))))
    if not jumps.any():
        # Without a camera the across-travel deviation mixes real curvature (a BVH walk's
        # turns read 0.04-0.22 m) with depth noise: only a depth jump is acted upon.
        return None, None, jumps
    return n, np.full(T, max(MIN_DEPTH_NOISE_M, mad)), jumps


def _jumps(raw: Array, n: Array, fps: float) -> NDArray[np.bool_]:
    """Frames where the path moves along ``n`` faster than `MAX_DEPTH_SPEED_MPS`, widened."""
    vw = np.sum(raw * n, axis=1)
    fast = np.abs(smooth(vw, JUMP_SIGMA_S * fps)) > MAX_DEPTH_SPEED_MPS
    widen = max(1, int(round(JUMP_SIGMA_S * fps)))
    return np.convolve(fast.astype(float), np.ones(2 * widen + 1), mode="same") > 0


def floor_velocity(
    sacrum: Array, fps: float, camera_centers: Array | None = None
) -> tuple[Array, Array, NDArray[np.bool_]]:
    """Low-passed floor velocities (m/s) for the heading and for the travel, and the depth jumps.

    Parameters
    ----------
    sacrum : (T, 3) ndarray
        Gap-filled sacrum (or pelvis) trajectory, NaN where lost.
    fps : float
    camera_centers : (k, 3) ndarray, optional
        See `depth_direction`.

    Returns
    -------
    heading_v : (T, 2) ndarray
        Velocity with its depth shrunk by the noise, for the heading.
    travel_v : (T, 2) ndarray
        Velocity without the depth jumps (not shrunk), for speed and distance.
    jumps : (T,) bool ndarray
        Frames where the depth moved faster than `MAX_DEPTH_SPEED_MPS`.

    Examples
    --------
    A side walk at 1.2 m/s whose depth wobbles by 0.3 m keeps its heading:

    >>> t = np.arange(200) / 50.0
    >>> s = np.stack([1.2 * t, 0.3 * np.sin(2 * np.pi * 0.8 * t), 0.9 + 0 * t], axis=1)
    >>> v, _, _ = floor_velocity(s, 50.0, camera_centers=np.array([[2.4, -10.0, 1.0]]))
    >>> bool(np.degrees(np.abs(np.arctan2(v[20:-20, 1], v[20:-20, 0]))).max() < 10)
    True
    """
    p = np.asarray(sacrum, dtype=float)[:, :2]
    T = p.shape[0]
    raw = np.gradient(p, axis=0) * fps if T > 1 else np.zeros_like(p)
    n, sigma, jumps = depth_direction(p, fps, camera_centers)
    if n is None or sigma is None:
        v = smooth(raw, HEADING_SIGMA_S * fps)
        return v, v.copy(), np.zeros(T, dtype=bool)
    m = np.stack([-n[:, 1], n[:, 0]], axis=1)
    vu = np.sum(raw * m, axis=1)
    vw = np.sum(raw * n, axis=1)
    vw = np.where(jumps, 0.0, vw)
    sig = HEADING_SIGMA_S * fps
    vu_s, vw_s = smooth(vu, sig), smooth(vw, sig)
    sigma_w = np.sqrt(2.0) * sigma / HEADING_WINDOW_S
    # Shrink the depth velocity's departure from its slow trend (a straight walk that is
    # not square to the ray has a steady depth velocity; a wobble has none).
    vw_l = smooth(vw, TRAVEL_SIGMA_S * fps)
    dev = vw_s - vw_l
    vw_h = vw_l + np.sign(dev) * np.maximum(0.0, np.abs(dev) - DEPTH_K * sigma_w)
    lost = ~np.all(np.isfinite(p), axis=1)
    heading_v = vu_s[:, None] * m + vw_h[:, None] * n
    travel_v = vu_s[:, None] * m + vw_s[:, None] * n
    heading_v[lost] = np.nan
    travel_v[lost] = np.nan
    return heading_v, travel_v, jumps
