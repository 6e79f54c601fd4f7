"""The span rasteriser against the pixel-by-pixel reference, and the bit-packed overlap counts."""

from __future__ import annotations

import numpy as np
import pytest

from gaitwatch.synth.scene_setups import look_at, side_view
from gaitwatch.tracker import render
from gaitwatch.tracker.body_model import BodyModel
from gaitwatch.tracker.camera import Camera
from gaitwatch.tracker.render import (
    PackedSilhouette,
    PackedViews,
    overlap_counts,
    project_capsule_points,
    project_capsules,
    reference_mask,
    render_mask,
    weigh_counts,
)

W, H = 150, 110  # deliberately not a multiple of 64 wide: rows of 3 words, the last partial


def _random_capsules(
    rng: np.random.Generator, n: int, c: int, w: int = W, h: int = H
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """n particles of c capsules, some reaching outside the image. Shapes (n,c,2)x2, (n,c)x2."""
    a = np.stack([rng.uniform(-40, w + 40, (n, c)), rng.uniform(-40, h + 40, (n, c))], axis=-1)
    b = a + rng.normal(0.0, 30.0, (n, c, 2))
    ra = rng.uniform(0.3, 25.0, (n, c))
    rb = rng.uniform(0.3, 25.0, (n, c))
    return a, b, ra, rb


def _oracle(a: np.ndarray, b: np.ndarray, ra: float, rb: float, size: tuple[int, int]):  # type: ignore[no-untyped-def]
    """Signed margin of each pixel centre to the hull of two discs, as a union of swept discs.

    The convex hull of two discs is the union of the discs interpolated between
    them, c(t) = a + t (b - a), r(t) = ra + t (rb - ra); the margin is
    min_t |p - c(t)| - r(t), sampled densely in t (an independent construction).
    """
    w, h = size
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
    best = np.full((h, w), np.inf)
    for t in np.linspace(0.0, 1.0, 2001):
        cx, cy = a + t * (b - a)
        r = ra + t * (rb - ra)
        best = np.minimum(best, np.hypot(xs - cx, ys - cy) - r)
    return best


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4, 5])
def test_render_mask_equals_reference_on_random_capsules(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    a, b, ra, rb = _random_capsules(rng, 4, 12)
    for n in range(4):
        got = render_mask(a, b, ra, rb, (W, H), n=n)
        ref = reference_mask(a[n], b[n], ra[n], rb[n], (W, H))
        assert got.shape == (H, W) and got.dtype == np.bool_
        assert ref.any()
        np.testing.assert_array_equal(got, ref)


DEGENERATE = {
    # one disc inside the other (the hull is the larger disc), both ways round
    "nested": ([60.3, 50.2], [63.1, 52.7], 20.0, 5.0),
    "nested_reversed": ([60.3, 50.2], [63.1, 52.7], 5.0, 20.0),
    "internally_tangent": ([60.0, 50.0], [70.0, 50.0], 20.0, 10.0),
    "zero_length": ([60.3, 50.2], [60.3, 50.2], 12.5, 7.0),
    "zero_length_integer": ([60.0, 50.0], [60.0, 50.0], 10.0, 10.0),
    "horizontal_integer": ([20.0, 50.0], [100.0, 50.0], 8.0, 8.0),
    "vertical_integer": ([50.0, 10.0], [50.0, 80.0], 6.0, 3.0),
    "diagonal_integer": ([10.0, 10.0], [80.0, 80.0], 6.0, 6.0),
    "crossing_the_image": ([-30.0, -20.0], [200.0, 150.0], 9.0, 15.0),
    "covering_the_image": ([65.0, 48.0], [66.0, 49.0], 500.0, 400.0),
    "thin_across_word_boundary": ([63.5, 20.2], [64.5, 80.2], 0.6, 0.6),
    "sub_pixel": ([30.2, 48.3], [66.1, 49.9], 0.2, 0.3),
}


@pytest.mark.parametrize("case", sorted(DEGENERATE))
def test_render_mask_equals_reference_on_degenerate_capsules(case: str) -> None:
    pa, pb, r1, r2 = DEGENERATE[case]
    a, b = np.array([[pa]]), np.array([[pb]])
    ra, rb = np.array([[r1]]), np.array([[r2]])
    got = render_mask(a, b, ra, rb, (W, H))
    ref = reference_mask(a[0], b[0], ra[0], rb[0], (W, H))
    np.testing.assert_array_equal(got, ref)
    if case == "covering_the_image":
        assert got.all()
    if case.startswith("nested") or case.startswith("zero_length"):
        # the hull is the larger disc
        ys, xs = np.mgrid[0:H, 0:W]
        big = np.argmax([r1, r2])
        cx, cy = (pa, pb)[big]
        r = max(r1, r2)
        np.testing.assert_array_equal(got, (xs - cx) ** 2 + (ys - cy) ** 2 <= r * r)


def test_invisible_capsules_draw_nothing() -> None:
    a = np.array([[[np.nan, 40.0], [-300.0, -20.0], [30.0, 48.0], [30.0, 48.0]]])
    b = np.array([[[66.0, 49.0], [-200.0, -50.0], [66.0, 49.0], [66.0, 49.0]]])
    ra = np.array([[5.0, 9.0, 0.0, -3.0]])
    rb = np.array([[4.0, 15.0, 4.0, 4.0]])
    assert not render_mask(a, b, ra, rb, (W, H)).any()
    assert not reference_mask(a[0], b[0], ra[0], rb[0], (W, H)).any()


def test_reference_mask_is_the_hull_of_two_discs() -> None:
    """Check the reference itself against an independent construction (swept discs)."""
    rng = np.random.default_rng(7)
    size = (90, 70)
    for _ in range(6):
        a = rng.uniform(5, 85, 2)
        b = a + rng.normal(0, 25, 2)
        r1, r2 = rng.uniform(1.0, 15.0, 2)
        margin = _oracle(a, b, r1, r2, size)
        ref = reference_mask(a[None], b[None], np.array([r1]), np.array([r2]), size)
        sure = np.abs(margin) > 0.05  # sampling in t is exact to ~0.02 px here
        np.testing.assert_array_equal(ref[sure], margin[sure] <= 0)


def _silhouette(rng: np.random.Generator, w: int, h: int) -> np.ndarray:
    """A blobby person-sized mask: a few random capsules near the image centre, with holes."""
    a = np.stack([rng.uniform(0.3 * w, 0.7 * w, 6), rng.uniform(0.2 * h, 0.8 * h, 6)], 1)
    b = a + rng.normal(0, 12, (6, 2))
    mask = reference_mask(a, b, rng.uniform(3, 12, 6), rng.uniform(3, 12, 6), (w, h))
    mask &= rng.random((h, w)) > 0.05
    return mask


@pytest.mark.parametrize(("w", "h", "margin"), [(150, 110, 0.5), (333, 200, 0.3), (64, 64, 2.0)])
def test_overlap_counts_equal_numpy_counts_in_the_roi(w: int, h: int, margin: float) -> None:
    rng = np.random.default_rng(w + h)
    mask = _silhouette(rng, w, h)
    sil = PackedSilhouette(mask, margin)
    x0, y0, rw, rh = sil.roi
    assert sil.area == mask.sum()
    # the ROI holds the whole silhouette
    assert mask[y0 : y0 + rh, x0 : x0 + rw].sum() == mask.sum()
    a, b, ra, rb = _random_capsules(rng, 40, 17, w, h)
    nc, ns, nm = overlap_counts(sil, a, b, ra, rb)
    assert nc.shape == ns.shape == nm.shape == (40,)
    for n in range(40):
        model = reference_mask(a[n], b[n], ra[n], rb[n], (w, h))[y0 : y0 + rh, x0 : x0 + rw]
        sub = mask[y0 : y0 + rh, x0 : x0 + rw]
        exp_nc = int((model & sub).sum())
        assert nc[n] == exp_nc
        assert ns[n] == int(mask.sum()) - exp_nc
        assert nm[n] == int((model & ~sub).sum())
    # one by one gives the same as the batch
    for n in (0, 17, 39):
        one = overlap_counts(sil, a[n : n + 1], b[n : n + 1], ra[n : n + 1], rb[n : n + 1])
        assert (one[0][0], one[1][0], one[2][0]) == (nc[n], ns[n], nm[n])


def test_overlap_counts_of_a_silhouette_with_itself() -> None:
    """A mask made by the renderer and measured against its own particle: Ns = Nm = 0."""
    rng = np.random.default_rng(31)
    a, b, ra, rb = _random_capsules(rng, 3, 10)
    a = np.clip(a, 30, 120)  # keep them inside the image so nothing is cut off
    b = np.clip(b, 30, 80)
    mask = render_mask(a, b, ra, rb, (W, H), n=1)
    sil = PackedSilhouette(mask)
    nc, ns, nm = overlap_counts(sil, a, b, ra, rb)
    assert (nc[1], ns[1], nm[1]) == (mask.sum(), 0, 0)
    assert nc[0] < mask.sum() and nc[2] < mask.sum()


def test_packed_silhouette_bits_and_empty_mask() -> None:
    rng = np.random.default_rng(32)
    mask = _silhouette(rng, 200, 120)
    sil = PackedSilhouette(mask, margin=0.25)
    x0, y0, rw, rh = sil.roi
    ys, xs = np.nonzero(mask)
    pad = int(np.ceil(0.25 * (ys.max() - ys.min() + 1)))
    assert (x0, y0) == (max(0, xs.min() - pad), max(0, ys.min() - pad))
    assert x0 + rw - 1 == min(199, xs.max() + pad) and y0 + rh - 1 == min(119, ys.max() + pad)
    bits = np.unpackbits(sil.bits.view(np.uint8), axis=1, bitorder="little")
    np.testing.assert_array_equal(bits[:, :rw].astype(bool), mask[y0 : y0 + rh, x0 : x0 + rw])
    assert not bits[:, rw:].any()
    empty = PackedSilhouette(np.zeros((50, 70), bool))
    assert empty.roi == (0, 0, 70, 50) and empty.area == 0
    a, b, ra, rb = _random_capsules(rng, 5, 4, 70, 50)
    nc, ns, nm = overlap_counts(empty, a, b, ra, rb)
    assert np.all(nc == 0) and np.all(ns == 0)
    for n in range(5):
        assert nm[n] == reference_mask(a[n], b[n], ra[n], rb[n], (70, 50)).sum()


def test_project_capsules_radii_and_centres() -> None:
    model = BodyModel(1.72)
    cam = side_view()
    q = model.neutral()
    A, B, rA, rB = model.capsules(q[None, :])
    a, b, ra, rb = project_capsules(cam, A, B, rA, rB)
    assert a.shape == b.shape == (1, 17, 2) and ra.shape == rb.shape == (1, 17)
    np.testing.assert_allclose(a, cam.project(A))
    f = 0.5 * (cam.K[0, 0] + cam.K[1, 1])
    np.testing.assert_allclose(ra, f * rA / cam.depth(A))
    np.testing.assert_allclose(rb, f * rB / cam.depth(B))
    # the projected person is about 68 % of the image tall (side_view's design)
    mask = render_mask(a, b, ra, rb, cam.size)
    rows = np.flatnonzero(mask.any(axis=1))
    assert 0.6 * 480 < rows[-1] - rows[0] < 0.8 * 480
    # a capsule behind the camera gets NaN centres and is not drawn
    behind = np.repeat(cam.center[None, None, :] - 2.0 * cam.R[2], 17, axis=1)
    a2, _, _, _ = project_capsules(cam, behind, behind, rA, rB)
    assert np.all(np.isnan(a2))
    assert not render_mask(a2, a2, ra, rb, cam.size).any()


@pytest.mark.timeout(60)
def test_segments_at_the_lens_are_skipped_and_huge_coordinates_do_not_hang() -> None:
    """A particle placed on a camera (the other camera's body origin) must not stall the
    rasteriser: segments nearer than NEAR_M are skipped, far-out spans are clipped."""
    cam = side_view()
    eye = cam.center
    axis = cam.R[2]
    A = np.array([[eye + 0.01 * axis, eye + 3.0 * axis]])  # (1, 2, 3): at the lens, 3 m out
    B = np.array([[eye + 2.0 * axis, eye + 3.0 * axis + [0.0, 0.0, 0.5]]])
    r = np.array([0.1, 0.1])
    a, b, ra, rb = project_capsules(cam, A, B, r, r)
    assert np.isnan(a[0, 0]).all() and np.isfinite(a[0, 1]).all()
    sil = PackedSilhouette(np.zeros((cam.size[1], cam.size[0]), bool))
    nc, ns, nm = overlap_counts(sil, a, b, ra, rb)
    assert nc[0] == 0 and nm[0] > 0  # only the far segment is drawn
    # coordinates beyond int64 (what the lens segment gave before it was skipped)
    a[0, 0], b[0, 0], ra[0, 0], rb[0, 0] = (-1.6e23, 4e22), (4.3e22, -1e23), 1.7e5, 2.0e5
    nc, ns, nm = overlap_counts(sil, a, b, ra, rb)
    assert 0 < nm[0] <= cam.size[0] * cam.size[1]


def test_compiled_projection_matches_the_camera_model() -> None:
    """project_capsules (numba) gives Camera.project's pixels and f r / depth radii."""
    rng = np.random.default_rng(77)
    cam = side_view()
    cam = type(cam)(
        cam.name, cam.size, cam.K, np.array([-0.12, 0.03, 0.001, -0.002, 0.004]),
        cam.rvec, cam.tvec, cam.table,
    )  # fmt: skip
    A = rng.uniform([-1.5, -1.0, 0.0], [1.5, 1.0, 1.8], (50, 17, 3))
    B = A + rng.normal(0.0, 0.2, A.shape)
    rA, rB = rng.uniform(0.02, 0.1, 17), rng.uniform(0.02, 0.1, 17)
    a, b, ra, rb = project_capsules(cam, A, B, rA, rB)
    np.testing.assert_allclose(a, cam.project(A), rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(b, cam.project(B), rtol=1e-12, atol=1e-9)
    f = 0.5 * (cam.K[0, 0] + cam.K[1, 1])
    np.testing.assert_allclose(ra, f * rA / cam.depth(A), rtol=1e-12)
    np.testing.assert_allclose(rb, f * rB / cam.depth(B), rtol=1e-12)


def test_projecting_points_once_gives_the_capsules_projection_exactly() -> None:
    """project_capsule_points (29 points, ends gathered) equals project_capsules of the ends,
    bit for bit, a particle at the lens included."""
    rng = np.random.default_rng(78)
    model = BodyModel(1.72)
    cam = side_view()
    Q = np.repeat(model.neutral()[None, :], 40, axis=0)
    Q[:, :2] += rng.normal(0.0, 0.5, (40, 2))
    Q[:, 3] = rng.uniform(-180.0, 180.0, 40)
    Q[0, :3] = cam.center + [0.0, 0.0, -0.9]  # the sacrum 9 dm under the lens: some ends near
    P, ia, ib, rA, rB = model.capsule_points(Q)
    A, B, _, _ = model.capsules(Q)
    got = project_capsule_points(cam, P, ia, ib, rA, rB)
    want = project_capsules(cam, A, B, rA, rB)
    assert np.isnan(got[0][0]).any() and np.isfinite(got[0][1:]).all()
    for g, w in zip(got, want, strict=True):
        np.testing.assert_array_equal(g, w)


# ------------------------------------------------------------ the fused kernel


@pytest.fixture(params=["serial", "parallel"])
def kernel_path(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    """Run `weigh_counts` on one thread, or on all threads whatever the batch's size."""
    monkeypatch.setattr(render, "PARALLEL_MIN", 1 << 60 if request.param == "serial" else 1)
    return str(request.param)


def _flat_camera(w: int, h: int) -> Camera:
    """A camera whose pixels are the points' own x, y at depth 1 (radii in pixels unchanged)."""
    K = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    return Camera("flat", (w, h), K, np.zeros(5), np.zeros(3), np.zeros(3))


def _as_points(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Capsules (N, C, 2) x2 as points (N, 2C, 3) at depth 1: segment c runs from c to C + c."""
    n, c = a.shape[:2]
    P = np.ones((n, 2 * c, 3))
    P[:, :c, :2], P[:, c:, :2] = a, b
    return P, np.arange(c), np.arange(c) + c


def _numpy_counts(model: np.ndarray, mask: np.ndarray, roi: tuple[int, int, int, int]):  # type: ignore[no-untyped-def]
    """Nc, Ns, Nm of a boolean model image against a mask, model pixels counted in the ROI."""
    x0, y0, w, h = roi
    m, s = model[y0 : y0 + h, x0 : x0 + w], mask[y0 : y0 + h, x0 : x0 + w]
    nc = int((m & s).sum())
    return nc, int(mask.sum()) - nc, int((m & ~s).sum())


@pytest.mark.parametrize(("w", "h", "margin"), [(150, 110, 0.5), (333, 200, 0.3), (64, 64, 2.0)])
def test_fused_counts_equal_numpy_counts_of_the_reference(
    w: int, h: int, margin: float, kernel_path: str
) -> None:
    """`weigh_counts` (projection, two-pass drawing, popcount in one call) against the
    pixel-by-pixel reference counted with numpy, on random capsules some of which leave the
    image, with the per-particle radii of the reference given as the capsules' own."""
    rng = np.random.default_rng(w * h)
    mask = _silhouette(rng, w, h)
    sil = PackedSilhouette(mask, margin)
    a, b, ra, rb = _random_capsules(rng, 30, 17, w, h)
    views = PackedViews.of([(_flat_camera(w, h), sil)])
    for n in range(30):
        P, ia, ib = _as_points(a[n : n + 1], b[n : n + 1])
        nc, nm = weigh_counts(views, P, ia, ib, ra[n], rb[n])
        model = reference_mask(a[n], b[n], ra[n], rb[n], (w, h))
        exp_nc, exp_ns, exp_nm = _numpy_counts(model, mask, sil.roi)
        assert (nc[0, 0], views.areas[0] - nc[0, 0], nm[0, 0]) == (exp_nc, exp_ns, exp_nm)


@pytest.mark.parametrize("case", sorted(DEGENERATE))
def test_fused_counts_on_degenerate_capsules(case: str, kernel_path: str) -> None:
    pa, pb, r1, r2 = DEGENERATE[case]
    a, b = np.array([[pa]]), np.array([[pb]])
    mask = np.zeros((H, W), bool)
    mask[20:90, 40:110] = True  # a box: the model's pixels inside and outside it both count
    sil = PackedSilhouette(mask, margin=1.0)  # the ROI is the whole image
    assert sil.roi == (0, 0, W, H)
    P, ia, ib = _as_points(a, b)
    nc, nm = weigh_counts(PackedViews.of([(_flat_camera(W, H), sil)]), P, ia, ib, [r1], [r2])
    model = reference_mask(a[0], b[0], np.array([r1]), np.array([r2]), (W, H))
    exp_nc, _, exp_nm = _numpy_counts(model, mask, sil.roi)
    assert (nc[0, 0], nm[0, 0]) == (exp_nc, exp_nm)


def _random_particles(model: BodyModel, rng: np.random.Generator, n: int) -> np.ndarray:
    """Configurations spread over the joint ranges around a walker 0-2 m from the origin."""
    lo, hi = model.lower.copy(), model.upper.copy()
    lo[:2], hi[:2] = -1.0, 1.0
    lo[3], hi[3] = -180.0, 180.0
    return model.ground(rng.uniform(lo, hi, (n, lo.size)))


def test_fused_counts_equal_the_plain_path_on_random_particles(kernel_path: str) -> None:
    """The tracker's kernel against `project_capsule_points` + `overlap_counts`, a row at a
    time, camera by camera: the same Nc, Ns, Nm bit for bit on 3000 random particles seen by
    three cameras (one with lens distortion, ROIs of different sizes), one particle on a lens."""
    rng = np.random.default_rng(2007)
    model = BodyModel(1.72)
    Q = _random_particles(model, rng, 3000)
    distorted = side_view()
    distorted = type(distorted)(
        distorted.name, distorted.size, distorted.K, np.array([-0.12, 0.03, 0.001, -0.002, 0.004]),
        distorted.rvec, distorted.tvec, distorted.table,
    )  # fmt: skip
    cams = [
        distorted.scaled(0.2),
        look_at((2.5, -2.5, 1.2), (0.0, 0.0, 0.9), size=(160, 120), focal_px=150.0),
        look_at((-3.0, 2.0, 1.5), (0.0, 0.0, 0.9), size=(320, 240), focal_px=320.0),
    ]
    Q[0, :3] = cams[1].center + [0.0, 0.0, -0.9]  # some of its segments reach the lens
    P, ia, ib, rA, rB = model.capsule_points(Q)
    sils = []
    for k, cam in enumerate(cams):
        # each view's silhouette: a random particle's render, so the ROIs differ in size
        a, b, ra, rb = project_capsule_points(cam, P[10 + k : 11 + k], ia, ib, rA, rB)
        sils.append(PackedSilhouette(render_mask(a, b, ra, rb, cam.size), margin=0.3 + 0.2 * k))
    assert len({s.bits.shape for s in sils}) == 3
    nc, nm = weigh_counts(PackedViews.of(list(zip(cams, sils, strict=True))), P, ia, ib, rA, rB)
    assert nc.shape == nm.shape == (3, 3000)
    for v, (cam, sil) in enumerate(zip(cams, sils, strict=True)):
        a, b, ra, rb = project_capsule_points(cam, P, ia, ib, rA, rB)
        want_nc, want_ns, want_nm = overlap_counts(sil, a, b, ra, rb)
        np.testing.assert_array_equal(nc[v], want_nc)
        np.testing.assert_array_equal(sil.area - nc[v], want_ns)
        np.testing.assert_array_equal(nm[v], want_nm)
        assert (want_nc > 0).sum() > 100 and (want_nm > 0).sum() > 1000  # not all empty
    # the view's own particle matches itself
    assert nm[0, 10] == 0 and nc[0, 10] == sils[0].area


def test_packed_views_refuse_no_view() -> None:
    with pytest.raises(ValueError, match="at least one camera"):
        PackedViews.of([])
