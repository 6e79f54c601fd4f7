"""Rasterising the fleshed model and counting its overlap with a silhouette: the hot loop.

Each fleshed segment, a truncated cone between two 3D centres with two
radii, projects to (approximately) the convex hull of two discs: the discs
of the projected end centres with radii ``f r / depth``. That hull is convex,
so every image row crosses it in one interval; the union of the 17 segments
of a particle is drawn row by row into a bit-packed mask (64 pixels a word)
and compared with the bit-packed silhouette by popcount:

    Nc = popcount(model & silhouette)          common pixels
    Nm = popcount(model) - Nc                  model outside the silhouette
    Ns = popcount(silhouette) - Nc             silhouette outside the model

Only a region of interest is observed: the silhouette's box grown by a
margin (half its height by default, further than any limb of the model can
reach from a well-placed trunk). Model pixels outside it are not counted,
which keeps the counts exact and the cost independent of the image size.

`weigh_counts` is the tracker's path: one compiled call projects the
points of every particle into every camera, draws each capsule in two
passes (the rows' spans in a branch-free loop that the compiler vectorises,
then their bits) and counts with the popcnt instruction, particle after
particle in one scratch buffer whose drawn rows it clears as it counts. It
runs on both cores only for batches large enough to pay for waking the
second thread (`PARALLEL_MIN`: the IPF layer's 6561 particles and the initial
grid, not the refinement's 972 or the searches' few): on a shared two-core
machine a parallel call waits for both threads to be scheduled, and a call
of 12 particles took a median 10.7 ms in parallel against 0.044 ms on one
thread at a load average of 16 (`scripts/profile_kernel.py --calls`). On
one thread the fused kernel took 3.32 us a particle against the plain
path's 4.62 us on the bench walk's particles (`NUMBA_NUM_THREADS=1
scripts/profile_kernel.py`, medians of 9 alternating rounds).

`project_capsule_points` + `overlap_counts` is the plain path, a row at a
time: it gives the same counts bit for bit (tests compare them on random
particles). `render_mask` draws one particle as a boolean image with the
plain span code, and `reference_mask` draws it pixel by pixel with numpy
point-in-shape tests: tests compare all of them.

Recommended use::

    views = PackedViews.of([(camera, packed_silhouette), ...])
    nc, nm = weigh_counts(views, *model.capsule_points(Q))     # (V, N) each
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np
from numba.core import types
from numba.extending import intrinsic
from numpy.typing import NDArray

from gaitwatch.tracker.camera import Camera

# ----------------------------------------------------------------- projection


def project_capsules(
    cam: Camera,
    A: NDArray[np.float64],
    B: NDArray[np.float64],
    rA: NDArray[np.float64],
    rB: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Project capsules (N, C, 3) with radii (C,) into a camera.

    Returns pixel centres ``a, b`` (N, C, 2) and pixel radii ``ra, rb`` (N, C):
    r_px = f * r / depth (f the mean focal length). The projection is
    `Camera.project`'s (OpenCV's model, up to five distortion coefficients),
    compiled: in numpy it cost a quarter of a frame. A segment reaching
    nearer than `NEAR_M` to the lens (a particle placed on or behind a
    camera) gets NaN centres and is skipped by the rasteriser: it would
    project to 1e20 pixels.
    """
    A = np.asarray(A, dtype=np.float64)
    C = A.shape[1]
    # the ends as 2 C points per particle: segment c runs from point c to point C + c
    P = np.concatenate([A, np.asarray(B, dtype=np.float64)], axis=1)
    ends = np.arange(C, dtype=np.intp)
    return project_capsule_points(cam, P, ends, ends + C, rA, rB)


def project_capsule_points(
    cam: Camera,
    P: NDArray[np.float64],
    ia: NDArray[np.intp],
    ib: NDArray[np.intp],
    rA: NDArray[np.float64],
    rB: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """`project_capsules` of segments given as points P (N, K, 3) and end indices (C,).

    Each point is projected once (29 per particle rather than 34 segment
    ends), and no (N, C, 3) copy of the ends is made; the result is
    `project_capsules`' exactly, NaN radii included.
    """
    return _project_ends(
        np.ascontiguousarray(P, dtype=np.float64),
        np.asarray(ia, dtype=np.intp),
        np.asarray(ib, dtype=np.intp),
        np.asarray(rA, dtype=np.float64),
        np.asarray(rB, dtype=np.float64),
        *_camera_args(cam),
    )


def _camera_args(cam: Camera) -> tuple[object, ...]:
    """The compiled projections' camera arguments: R, t, fx, fy, cx, cy, distortion, near plane."""
    K = cam.K
    return (cam.R, cam.tvec, K[0, 0], K[1, 1], K[0, 2], K[1, 2], cam.dist5, NEAR_M)


@nb.njit(cache=True, inline="always")
def _project_one(x0, y0, z0, R, t, fx, fy, cx, cy, d):  # type: ignore[no-untyped-def]
    """Pixel (u, v) and camera depth of one world point (OpenCV's model)."""
    xc = R[0, 0] * x0 + R[0, 1] * y0 + R[0, 2] * z0 + t[0]
    yc = R[1, 0] * x0 + R[1, 1] * y0 + R[1, 2] * z0 + t[1]
    zc = R[2, 0] * x0 + R[2, 1] * y0 + R[2, 2] * z0 + t[2]
    x = xc / zc
    y = yc / zc
    k1, k2, p1, p2, k3 = d[0], d[1], d[2], d[3], d[4]
    r2 = x * x + y * y
    radial = 1.0 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    return fx * xd + cx, fy * yd + cy, zc


@nb.njit(cache=True, parallel=True)
def _project_ends(P, ia, ib, rA, rB, R, t, fx, fy, cx, cy, d, near):  # type: ignore[no-untyped-def]
    """Segment ends (N, C, 2) and pixel radii (N, C) of points P (N, K, 3), each projected once.

    A segment with an end nearer than ``near`` gets NaN ends (skipped when drawn).
    """
    N, K, C = P.shape[0], P.shape[1], ia.shape[0]
    a = np.empty((N, C, 2))
    b = np.empty((N, C, 2))
    ra = np.empty((N, C))
    rb = np.empty((N, C))
    f = 0.5 * (fx + fy)
    for n in nb.prange(N):
        uv = np.empty((K, 2))
        z = np.empty(K)
        for k in range(K):
            uv[k, 0], uv[k, 1], z[k] = _project_one(
                P[n, k, 0], P[n, k, 1], P[n, k, 2], R, t, fx, fy, cx, cy, d
            )
        for c in range(C):
            i, j = ia[c], ib[c]
            ra[n, c] = f * rA[c] / z[i] if z[i] >= near else np.nan
            rb[n, c] = f * rB[c] / z[j] if z[j] >= near else np.nan
            if z[i] >= near and z[j] >= near:
                a[n, c, 0] = uv[i, 0]
                a[n, c, 1] = uv[i, 1]
                b[n, c, 0] = uv[j, 0]
                b[n, c, 1] = uv[j, 1]
            else:
                a[n, c, 0] = a[n, c, 1] = b[n, c, 0] = b[n, c, 1] = np.nan
    return a, b, ra, rb


#: Segments nearer than this to a camera (metres along its axis) are not drawn.
NEAR_M = 0.1


# ------------------------------------------------------------- span geometry


@nb.njit(cache=True, inline="always")
def _hull_tangents(ax, ay, ar, bx, by, br):  # type: ignore[no-untyped-def]
    """Tangent points of the convex hull of discs (a, ar) and (b, br).

    Returns (ok, p1x, p1y, p2x, p2y, q1x, q1y, q2x, q2y): the quad p1 q1 q2 p2
    joins the outer tangent points; ok is False when one disc holds the other
    (then the hull is the larger disc alone).
    """
    dx = bx - ax
    dy = by - ay
    d = np.sqrt(dx * dx + dy * dy)
    if d <= abs(ar - br) or d < 1e-9:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    ux = dx / d
    uy = dy / d
    nx = -uy
    ny = ux
    c = (ar - br) / d  # cos of the angle between u and the tangent-point radius
    s = np.sqrt(max(0.0, 1.0 - c * c))
    e1x = c * ux + s * nx
    e1y = c * uy + s * ny
    e2x = c * ux - s * nx
    e2y = c * uy - s * ny
    return (
        True,
        ax + ar * e1x,
        ay + ar * e1y,
        ax + ar * e2x,
        ay + ar * e2y,
        bx + br * e1x,
        by + br * e1y,
        bx + br * e2x,
        by + br * e2y,
    )


@nb.njit(cache=True, inline="always")
def _edge(x0, y0, x1, y1):  # type: ignore[no-untyped-def]
    """A tangent edge as (ylo, yhi, x at ylo, dx/dy, horizontal); a row cuts it at one x."""
    if y0 > y1:
        x0, y0, x1, y1 = x1, y1, x0, y0
    if y1 == y0:
        return y0, y1, min(x0, x1), max(x0, x1), True
    return y0, y1, x0, (x1 - x0) / (y1 - y0), False


@nb.njit(cache=True, inline="always")
def _edge_x(y, e, lo, hi):  # type: ignore[no-untyped-def]
    """Extend [lo, hi] with where the edge ``e`` (from `_edge`) crosses row y."""
    ylo, yhi, x, slope, flat = e
    if ylo <= y <= yhi:
        if flat:
            lo = min(lo, x)
            hi = max(hi, slope)  # a flat edge keeps its two ends' x in (x, slope)
        else:
            xe = x + (y - ylo) * slope
            lo = min(lo, xe)
            hi = max(hi, xe)
    return lo, hi


@nb.njit(cache=True, inline="always")
def _row_span(y, ax, ay, ar, bx, by, br, ok, e1, e2):  # type: ignore[no-untyped-def]
    """Interval [lo, hi] of row y inside the hull of two discs (lo > hi when empty).

    The row's interval is convex, and its ends lie on the hull's boundary: an
    arc of a disc (a disc's own span ends there) or one of the two outer
    tangent edges ``e1, e2``. The quad's other two edges are chords of the
    discs, inside their spans, so they are not tested.
    """
    lo = np.inf
    hi = -np.inf
    dy = y - ay
    if abs(dy) <= ar:
        h = np.sqrt(ar * ar - dy * dy)
        lo = ax - h
        hi = ax + h
    dy = y - by
    if abs(dy) <= br:
        h = np.sqrt(br * br - dy * dy)
        lo = min(lo, bx - h)
        hi = max(hi, bx + h)
    if ok:
        lo, hi = _edge_x(y, e1, lo, hi)
        lo, hi = _edge_x(y, e2, lo, hi)
    return lo, hi


@nb.njit(cache=True, inline="always")
def _popcount(x):  # type: ignore[no-untyped-def]
    """Bits set in a uint64 (SWAR; LLVM turns it into one popcnt)."""
    x = x - ((x >> np.uint64(1)) & np.uint64(0x5555555555555555))
    x = (x & np.uint64(0x3333333333333333)) + ((x >> np.uint64(2)) & np.uint64(0x3333333333333333))
    x = (x + (x >> np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
    return (x * np.uint64(0x0101010101010101)) >> np.uint64(56)


@nb.njit(cache=True, inline="always")
def _set_bits(row, x0, x1):  # type: ignore[no-untyped-def]
    """Set bits x0..x1 (inclusive) of a bit-packed row."""
    w0 = x0 >> 6
    w1 = x1 >> 6
    full = np.uint64(0xFFFFFFFFFFFFFFFF)
    lo_mask = full << np.uint64(x0 & 63)
    hi_mask = full >> np.uint64(63 - (x1 & 63))
    if w0 == w1:
        row[w0] |= lo_mask & hi_mask
    else:
        row[w0] |= lo_mask
        for w in range(w0 + 1, w1):
            row[w] = full
        row[w1] |= hi_mask


@nb.njit(cache=True)
def _draw_particle(a, b, ra, rb, n, buf, roi_x0, roi_y0, roi_w, roi_h):  # type: ignore[no-untyped-def]
    """Draw particle n's capsules, clipped to the ROI, into buf (roi_h, words).

    Returns the first and last buffer rows drawn (first > last when none), so
    the caller counts only those (the model covers about half the ROI's rows).
    """
    C = a.shape[1]
    first = roi_h
    last = -1
    for c in range(C):
        ax = a[n, c, 0]
        ay = a[n, c, 1]
        bx = b[n, c, 0]
        by = b[n, c, 1]
        ar = ra[n, c]
        br = rb[n, c]
        if not (
            np.isfinite(ax)
            and np.isfinite(ay)
            and np.isfinite(bx)
            and np.isfinite(by)
            and ar > 0
            and br > 0
        ):
            continue
        ok, p1x, p1y, p2x, p2y, q1x, q1y, q2x, q2y = _hull_tangents(ax, ay, ar, bx, by, br)
        e1 = _edge(p1x, p1y, q1x, q1y)
        e2 = _edge(p2x, p2y, q2x, q2y)
        # clip in floating point first: a float beyond int64 has no integer value
        ylo = int(np.ceil(max(min(ay - ar, by - br), roi_y0 - 1.0)))
        yhi = int(np.floor(min(max(ay + ar, by + br), roi_y0 + roi_h)))
        ylo = max(ylo, roi_y0)
        yhi = min(yhi, roi_y0 + roi_h - 1)
        if ylo <= yhi:
            first = min(first, ylo - roi_y0)
            last = max(last, yhi - roi_y0)
        for y in range(ylo, yhi + 1):
            lo, hi = _row_span(float(y), ax, ay, ar, bx, by, br, ok, e1, e2)
            if lo > hi:
                continue
            x0 = max(int(np.ceil(max(lo, roi_x0 - 1.0))), roi_x0)
            x1 = min(int(np.floor(min(hi, roi_x0 + roi_w))), roi_x0 + roi_w - 1)
            if x0 <= x1:
                _set_bits(buf[y - roi_y0], x0 - roi_x0, x1 - roi_x0)
    return first, last


@nb.njit(cache=True, parallel=True)
def _overlap_counts(a, b, ra, rb, sil, roi_x0, roi_y0, roi_w):  # type: ignore[no-untyped-def]
    N = a.shape[0]
    roi_h, words = sil.shape
    nc = np.zeros(N, np.int64)
    nm = np.zeros(N, np.int64)
    for n in nb.prange(N):
        buf = np.zeros((roi_h, words), np.uint64)
        first, last = _draw_particle(a, b, ra, rb, n, buf, roi_x0, roi_y0, roi_w, roi_h)
        common = 0
        model = 0
        for y in range(first, last + 1):
            for w in range(words):
                m = buf[y, w]
                if m:
                    model += _popcount(m)
                    common += _popcount(m & sil[y, w])
        nc[n] = common
        nm[n] = model - common
    return nc, nm


# ------------------------------------------------- the tracker's fused kernel


@intrinsic
def _ctpop(typingctx, x):  # type: ignore[no-untyped-def]
    """Bits set in a uint64, as LLVM's ctpop (one popcnt instruction)."""
    if not isinstance(x, types.Integer):
        return None
    sig = types.uint64(types.uint64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        fn = builder.module.declare_intrinsic("llvm.ctpop", [args[0].type])
        return builder.call(fn, args)

    return sig, codegen


_FULL = np.uint64(0xFFFFFFFFFFFFFFFF)
# _LOW[k]: the k lowest bits set, k = 0..64 (a shift by 64 would be undefined)
_LOW = np.array([(1 << k) - 1 for k in range(65)], dtype=np.uint64)


@nb.njit(cache=True, inline="always")
def _edge_parts(x0, y0, x1, y1):  # type: ignore[no-untyped-def]
    """A tangent edge as (ylo, yhi, xlo, xhi, dx/dy): row y in [ylo, yhi] meets it in
    [xlo + (y - ylo) dx/dy, xhi + (y - ylo) dx/dy], one point but for a flat edge
    (`_edge`'s numbers, arranged for a loop without branches)."""
    if y0 > y1:
        x0, y0, x1, y1 = x1, y1, x0, y0
    if y1 == y0:
        return y0, y1, min(x0, x1), max(x0, x1), 0.0
    return y0, y1, x0, x0, (x1 - x0) / (y1 - y0)


@nb.njit(cache=True, inline="always")
def _draw_capsule(ax, ay, ar, bx, by, br, buf, roi, first, last, xs0, xs1):  # type: ignore[no-untyped-def]
    """Draw one capsule, clipped to the ROI (x0, y0, w, h), into buf; extend [first, last].

    The same spans as `_row_span` bit for bit (the same operations in the same
    order; a candidate that does not reach a row enters the min / max as an
    infinity instead of being skipped), computed for all rows in a loop
    without branches, then set row by row.
    """
    roi_x0, roi_y0, roi_w, roi_h = roi[0], roi[1], roi[2], roi[3]
    # clip in floating point first: a float beyond int64 has no integer value
    ylo = int(np.ceil(max(min(ay - ar, by - br), roi_y0 - 1.0)))
    yhi = int(np.floor(min(max(ay + ar, by + br), roi_y0 + roi_h)))
    ylo = max(ylo, roi_y0)
    yhi = min(yhi, roi_y0 + roi_h - 1)
    if ylo > yhi:
        return first, last
    first = min(first, ylo - roi_y0)
    last = max(last, yhi - roi_y0)
    ok, p1x, p1y, p2x, p2y, q1x, q1y, q2x, q2y = _hull_tangents(ax, ay, ar, bx, by, br)
    inf = np.inf
    if ok:
        e1y0, e1y1, e1l, e1h, e1s = _edge_parts(p1x, p1y, q1x, q1y)
        e2y0, e2y1, e2l, e2h, e2s = _edge_parts(p2x, p2y, q2x, q2y)
    else:  # one disc holds the other: no edge reaches any row
        e1y0, e1y1, e1l, e1h, e1s = inf, -inf, 0.0, 0.0, 0.0
        e2y0, e2y1, e2l, e2h, e2s = inf, -inf, 0.0, 0.0, 0.0
    xl = roi_x0 - 1.0
    xr = float(roi_x0 + roi_w)
    xmin = float(roi_x0)
    xmax = float(roi_x0 + roi_w - 1)
    ar2 = ar * ar
    br2 = br * br
    n = yhi - ylo + 1
    for k in range(n):
        y = float(ylo + k)
        dy = y - ay
        h = np.sqrt(max(ar2 - dy * dy, 0.0))  # |dy| <= ar implies ar2 - dy * dy >= 0
        inside = abs(dy) <= ar
        lo = ax - h if inside else inf
        hi = ax + h if inside else -inf
        dy = y - by
        h = np.sqrt(max(br2 - dy * dy, 0.0))
        inside = abs(dy) <= br
        lo = min(lo, bx - h if inside else inf)
        hi = max(hi, bx + h if inside else -inf)
        inside = (e1y0 <= y) and (y <= e1y1)
        t = (y - e1y0) * e1s
        lo = min(lo, e1l + t if inside else inf)
        hi = max(hi, e1h + t if inside else -inf)
        inside = (e2y0 <= y) and (y <= e2y1)
        t = (y - e2y0) * e2s
        lo = min(lo, e2l + t if inside else inf)
        hi = max(hi, e2h + t if inside else -inf)
        # clipped to the ROI in floats (an empty row ends with x0 > x1), then made integers
        x0 = min(max(np.ceil(max(lo, xl)), xmin), xr)
        x1 = max(min(np.floor(min(hi, xr)), xmax), xl)
        # int32, not int64: AVX2 converts four doubles to int32 at once (the loop runs
        # on 256-bit vectors then), and the integers are ROI columns, exact in both
        xs0[k] = np.int32(x0 - xmin)
        xs1[k] = np.int32(x1 - xmin)
    for k in range(n):
        x0 = xs0[k]
        x1 = xs1[k]
        if x0 > x1:
            continue
        r = ylo - roi_y0 + k  # indexed, not sliced: a row view would be made per row
        w0 = x0 >> 6
        w1 = x1 >> 6
        lo_mask = ~_LOW[x0 & 63]
        hi_mask = _LOW[(x1 & 63) + 1]
        if w0 == w1:
            buf[r, w0] |= lo_mask & hi_mask
        else:
            buf[r, w0] |= lo_mask
            for w in range(w0 + 1, w1):
                buf[r, w] = _FULL
            buf[r, w1] |= hi_mask
    return first, last


@nb.njit(cache=True)
def _weigh_range(P, n0, n1, ia, ib, rA, rB, cams, rois, sils, near, nc, nm):  # type: ignore[no-untyped-def]
    """Counts of particles n0..n1-1 in every view into nc, nm (V, N); one scratch buffer."""
    V = cams.shape[0]
    K = P.shape[1]
    C = ia.shape[0]
    buf = np.zeros((sils.shape[1], sils.shape[2]), np.uint64)
    xs0 = np.empty(sils.shape[1], np.int32)
    xs1 = np.empty(sils.shape[1], np.int32)
    uv = np.empty((K, 2))
    z = np.empty(K)
    for n in range(n0, n1):
        for v in range(V):
            cam = cams[v]
            R = cam[0:9].reshape((3, 3))
            t = cam[9:12]
            fx, fy, cx, cy = cam[12], cam[13], cam[14], cam[15]
            d = cam[16:21]
            f = 0.5 * (fx + fy)
            for k in range(K):
                uv[k, 0], uv[k, 1], z[k] = _project_one(
                    P[n, k, 0], P[n, k, 1], P[n, k, 2], R, t, fx, fy, cx, cy, d
                )
            roi = rois[v]
            first = roi[3]
            last = -1
            for c in range(C):
                i = ia[c]
                j = ib[c]
                # an end nearer than the near plane (or NaN) hides the segment, as in _project_ends
                if not (z[i] >= near and z[j] >= near):
                    continue
                ar = f * rA[c] / z[i]
                br = f * rB[c] / z[j]
                ax, ay, bx, by = uv[i, 0], uv[i, 1], uv[j, 0], uv[j, 1]
                if not (
                    np.isfinite(ax)
                    and np.isfinite(ay)
                    and np.isfinite(bx)
                    and np.isfinite(by)
                    and ar > 0
                    and br > 0
                ):
                    continue
                first, last = _draw_capsule(ax, ay, ar, bx, by, br, buf, roi, first, last, xs0, xs1)
            sil = sils[v]
            words = (roi[2] + 63) >> 6
            common = 0
            model = 0
            for y in range(first, last + 1):
                for w in range(words):
                    m = buf[y, w]
                    model += _ctpop(m)
                    common += _ctpop(m & sil[y, w])
                    buf[y, w] = 0  # the buffer is clean again for the next particle
            nc[v, n] = common
            nm[v, n] = model - common


@nb.njit(cache=True)
def _weigh_serial(P, ia, ib, rA, rB, cams, rois, sils, near):  # type: ignore[no-untyped-def]
    N = P.shape[0]
    nc = np.empty((cams.shape[0], N), np.int64)
    nm = np.empty((cams.shape[0], N), np.int64)
    _weigh_range(P, 0, N, ia, ib, rA, rB, cams, rois, sils, near, nc, nm)
    return nc, nm


@nb.njit(cache=True, parallel=True)
def _weigh_parallel(P, ia, ib, rA, rB, cams, rois, sils, near, chunks):  # type: ignore[no-untyped-def]
    N = P.shape[0]
    nc = np.empty((cams.shape[0], N), np.int64)
    nm = np.empty((cams.shape[0], N), np.int64)
    size = (N + chunks - 1) // chunks
    for c in nb.prange(chunks):
        _weigh_range(
            P, c * size, min(N, (c + 1) * size), ia, ib, rA, rB, cams, rois, sils, near, nc, nm
        )
    return nc, nm


# ------------------------------------------------------------------ public API


class PackedSilhouette:
    """A silhouette bit-packed over a region of interest, ready for `overlap_counts`.

    Parameters
    ----------
    mask : (H, W) bool ndarray
        The silhouette at working resolution.
    margin : float
        Extra border around the silhouette's box, as a fraction of its height:
        the observed region. An empty mask observes the whole image.
    """

    def __init__(self, mask: NDArray[np.bool_], margin: float = 0.5) -> None:
        mask = np.asarray(mask, dtype=bool)
        self.img_h, self.img_w = mask.shape
        self.area = int(mask.sum())
        ys, xs = np.nonzero(mask)
        if ys.size == 0:
            x0 = y0 = 0
            x1, y1 = self.img_w - 1, self.img_h - 1
        else:
            pad = int(np.ceil(margin * (ys.max() - ys.min() + 1)))
            x0 = max(0, int(xs.min()) - pad)
            x1 = min(self.img_w - 1, int(xs.max()) + pad)
            y0 = max(0, int(ys.min()) - pad)
            y1 = min(self.img_h - 1, int(ys.max()) + pad)
        self.roi = (x0, y0, x1 - x0 + 1, y1 - y0 + 1)
        sub = mask[y0 : y1 + 1, x0 : x1 + 1]
        words = (sub.shape[1] + 63) // 64
        padded = np.zeros((sub.shape[0], words * 64), dtype=bool)
        padded[:, : sub.shape[1]] = sub
        # bit i of word w holds pixel 64 w + i (little-endian bit order)
        self.bits = np.packbits(padded, axis=1, bitorder="little").view(np.uint64).copy()


def overlap_counts(
    sil: PackedSilhouette,
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    ra: NDArray[np.float64],
    rb: NDArray[np.float64],
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """Nc, Ns, Nm (each (N,)) of N particles' projected capsules against a silhouette."""
    x0, y0, w, _ = sil.roi
    nc, nm = _overlap_counts(
        np.ascontiguousarray(a, np.float64),
        np.ascontiguousarray(b, np.float64),
        np.ascontiguousarray(ra, np.float64),
        np.ascontiguousarray(rb, np.float64),
        sil.bits,
        x0,
        y0,
        w,
    )
    return nc, sil.area - nc, nm


#: Batches of fewer particles than this are weighed on one thread (see the module's doc).
PARALLEL_MIN = 2048


@dataclass(frozen=True)
class PackedViews:
    """Every camera of a frame with its packed silhouette, as the fused kernel takes them.

    ``cams`` (V, 21): R row-major, t, fx, fy, cx, cy, five distortion
    coefficients; ``rois`` (V, 4): x0, y0, w, h; ``sils`` (V, H, words): the
    silhouettes' bits, zero-padded to the largest ROI; ``areas`` (V,).
    """

    cams: NDArray[np.float64]
    rois: NDArray[np.int64]
    sils: NDArray[np.uint64]
    areas: NDArray[np.int64]

    @classmethod
    def of(cls, views: list[tuple[Camera, PackedSilhouette]]) -> PackedViews:
        if not views:
            raise ValueError("need at least one camera view")
        cams = np.array(
            [
                np.concatenate(
                    [
                        np.asarray(cam.R, np.float64).ravel(),
                        np.asarray(cam.tvec, np.float64).ravel(),
                        [cam.K[0, 0], cam.K[1, 1], cam.K[0, 2], cam.K[1, 2]],
                        np.asarray(cam.dist5, np.float64).ravel(),
                    ]
                )
                for cam, _ in views
            ]
        )
        h = max(sil.bits.shape[0] for _, sil in views)
        words = max(sil.bits.shape[1] for _, sil in views)
        sils = np.zeros((len(views), h, words), np.uint64)
        for v, (_, sil) in enumerate(views):
            sils[v, : sil.bits.shape[0], : sil.bits.shape[1]] = sil.bits
        rois = np.array([sil.roi for _, sil in views], np.int64)
        areas = np.array([sil.area for _, sil in views], np.int64)
        return cls(cams, rois, sils, areas)


def weigh_counts(
    views: PackedViews,
    P: NDArray[np.float64],
    ia: NDArray[np.intp],
    ib: NDArray[np.intp],
    rA: NDArray[np.float64],
    rB: NDArray[np.float64],
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Nc and Nm (V, N) of segments given as points P (N, K, 3) and end indices (C,), per view.

    The counts of `project_capsule_points` followed by `overlap_counts` in each
    camera, in one compiled call; Ns is ``views.areas[:, None] - Nc``.
    """
    args = (
        np.ascontiguousarray(P, dtype=np.float64),
        np.asarray(ia, dtype=np.intp),
        np.asarray(ib, dtype=np.intp),
        np.asarray(rA, dtype=np.float64),
        np.asarray(rB, dtype=np.float64),
        views.cams,
        views.rois,
        views.sils,
        NEAR_M,
    )
    threads = nb.get_num_threads()
    if threads > 1 and P.shape[0] >= PARALLEL_MIN:
        return _weigh_parallel(*args, threads)  # type: ignore[no-any-return]
    return _weigh_serial(*args)  # type: ignore[no-any-return]


@nb.njit(cache=True)
def _render_one(a, b, ra, rb, n, img_w, img_h):  # type: ignore[no-untyped-def]
    words = (img_w + 63) // 64
    buf = np.zeros((img_h, words), np.uint64)
    _draw_particle(a, b, ra, rb, n, buf, 0, 0, img_w, img_h)
    return buf


def render_mask(
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    ra: NDArray[np.float64],
    rb: NDArray[np.float64],
    size: tuple[int, int],
    n: int = 0,
) -> NDArray[np.bool_]:
    """Particle n drawn as a boolean image of ``size = (width, height)`` by the span code."""
    w, h = size
    buf = _render_one(
        np.ascontiguousarray(a, np.float64),
        np.ascontiguousarray(b, np.float64),
        np.ascontiguousarray(ra, np.float64),
        np.ascontiguousarray(rb, np.float64),
        n,
        w,
        h,
    )
    bits = np.unpackbits(buf.view(np.uint8), axis=1, bitorder="little")
    return bits[:, :w].astype(bool)


def reference_mask(
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    ra: NDArray[np.float64],
    rb: NDArray[np.float64],
    size: tuple[int, int],
) -> NDArray[np.bool_]:
    """One particle's capsules (C, 2), (C,) drawn pixel by pixel: the plain reference.

    A pixel centre is inside a segment when it is in either end disc or in
    the quadrilateral of the outer tangent points (the convex hull of the
    two discs). Slow and obvious on purpose.
    """
    w, h = size
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
    out = np.zeros((h, w), dtype=bool)
    for (ax, ay), (bx, by), r1, r2 in zip(a, b, ra, rb, strict=True):
        if not np.all(np.isfinite([ax, ay, bx, by])) or r1 <= 0 or r2 <= 0:
            continue
        out |= (xs - ax) ** 2 + (ys - ay) ** 2 <= r1 * r1
        out |= (xs - bx) ** 2 + (ys - by) ** 2 <= r2 * r2
        d = np.hypot(bx - ax, by - ay)
        if d <= abs(r1 - r2) or d < 1e-9:
            continue
        u = np.array([bx - ax, by - ay]) / d
        nrm = np.array([-u[1], u[0]])
        c = (r1 - r2) / d
        s = np.sqrt(max(0.0, 1 - c * c))
        e1, e2 = c * u + s * nrm, c * u - s * nrm
        quad = np.array(
            [
                [ax, ay] + r1 * e1,
                [bx, by] + r1 * 0 + r2 * e1,
                [bx, by] + r2 * e2,
                [ax, ay] + r1 * e2,
            ]
        )
        inside = np.ones((h, w), dtype=bool)
        sign = None
        for k in range(4):
            p, q = quad[k], quad[(k + 1) % 4]
            cross = (q[0] - p[0]) * (ys - p[1]) - (q[1] - p[1]) * (xs - p[0])
            if sign is None:
                # orientation from the quad's centre
                cen = quad.mean(axis=0)
                sign = np.sign((q[0] - p[0]) * (cen[1] - p[1]) - (q[1] - p[1]) * (cen[0] - p[0]))
            inside &= cross * sign >= 0
        out |= inside
    return out
