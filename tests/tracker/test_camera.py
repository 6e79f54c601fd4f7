"""Camera model: projection against cv2.projectPoints, floor back-projection, scaling, TOML I/O."""

from __future__ import annotations

import tomllib
from pathlib import Path

import cv2
import numpy as np
import pytest

from gaitwatch.synth.scene_setups import look_at
from gaitwatch.tracker.camera import (
    CalibrationError,
    Camera,
    format_calibration,
    parse_calibration,
)

REPO_ROOT = Path(__file__).resolve().parents[2]
DATA = REPO_ROOT.parent / "shared" / "data"

# The example of INTERFACES.md section 2, verbatim.
SPEC_EXAMPLE = """\
[cam_1]
name = "hallway"
size = [640, 480]                  # width, height in pixels
matrix = [[600.0, 0.0, 320.0], [0.0, 600.0, 240.0], [0.0, 0.0, 1.0]]
distortions = [0.0, 0.0, 0.0, 0.0] # k1 k2 p1 p2 (OpenCV order)
rotation = [1.5708, 0.0, 0.0]      # Rodrigues vector, world -> camera
translation = [0.0, 1.0, 4.0]      # metres, world -> camera
"""

DISTORTIONS = [
    (-0.06, 0.012, 0.0, 0.0),
    (-0.21, 0.05, 0.0012, -0.0018, 0.011),
    (0.11, -0.045, -0.003, 0.002, -0.009),
]


def _random_camera(rng: np.random.Generator, dist: tuple[float, ...], skew: float = 0.0) -> Camera:
    """A camera with a random pose, non-square pixels and an off-centre principal point."""
    K = np.array(
        [
            [rng.uniform(450, 900), skew, rng.uniform(300, 340)],
            [0.0, rng.uniform(450, 900), rng.uniform(220, 260)],
            [0.0, 0.0, 1.0],
        ]
    )
    rvec = rng.normal(size=3)
    tvec = rng.normal(size=3) * 0.5 + np.array([0.0, 0.0, 5.0])
    return Camera("rand", (640, 480), K, np.asarray(dist, np.float64), rvec, tvec)


def _points_in_front(cam: Camera, rng: np.random.Generator, n: int) -> np.ndarray:
    """World points whose camera coordinates lie in a frustum in front of the camera."""
    z = rng.uniform(2.0, 8.0, n)
    x = rng.uniform(-0.45, 0.45, n) * z
    y = rng.uniform(-0.35, 0.35, n) * z
    Xc = np.stack([x, y, z], axis=1)
    return (Xc - cam.tvec) @ cam.R  # R' (Xc - t)


@pytest.mark.parametrize("dist", DISTORTIONS)
def test_project_matches_cv2_projectPoints(dist: tuple[float, ...]) -> None:
    rng = np.random.default_rng(11)
    for _ in range(5):
        cam = _random_camera(rng, dist)
        X = _points_in_front(cam, rng, 300)
        ref, _ = cv2.projectPoints(X.reshape(-1, 1, 3), cam.rvec, cam.tvec, cam.K, cam.dist)
        uv = cam.project(X)
        assert uv.shape == (300, 2)
        np.testing.assert_allclose(uv, ref.reshape(-1, 2), atol=1e-6, rtol=0)


def test_project_with_skew_matches_cv2_and_floor_point() -> None:
    rng = np.random.default_rng(17)
    try:
        cam = _random_camera(rng, DISTORTIONS[0], skew=1.5)
    except ValueError:  # refusing a skewed matrix (as OpenCV cannot model it) is a fix too
        return
    X = _points_in_front(cam, rng, 50)
    ref, _ = cv2.projectPoints(X.reshape(-1, 1, 3), cam.rvec, cam.tvec, cam.K, cam.dist)
    np.testing.assert_allclose(cam.project(X), ref.reshape(-1, 2), atol=1e-6, rtol=0)
    # and the ray back through the projected pixel goes through the point
    origin, dirs = cam.pixel_ray(cam.project(X))
    along = np.einsum("ij,ij->i", X - origin, dirs)
    np.testing.assert_allclose(origin + along[:, None] * dirs, X, atol=1e-6)


def test_eight_distortion_coefficients_project_like_cv2() -> None:
    text = SPEC_EXAMPLE.replace(
        "distortions = [0.0, 0.0, 0.0, 0.0]",
        "distortions = [-0.1, 0.02, 0.0, 0.0, 0.0, 0.05, 0.01, 0.0]",
    )
    try:
        cam = parse_calibration(tomllib.loads(text))[0]
    except CalibrationError as err:  # rejecting them is a fix too
        assert "cam_1" in str(err) and "distortions" in str(err)
        return
    rng = np.random.default_rng(18)
    X = _points_in_front(cam, rng, 50)
    ref, _ = cv2.projectPoints(X.reshape(-1, 1, 3), cam.rvec, cam.tvec, cam.K, cam.dist)
    np.testing.assert_allclose(cam.project(X), ref.reshape(-1, 2), atol=1e-6, rtol=0)


def test_project_is_vectorised_over_leading_shape_and_nans_points_behind() -> None:
    rng = np.random.default_rng(12)
    cam = _random_camera(rng, DISTORTIONS[1])
    X = _points_in_front(cam, rng, 24).reshape(2, 3, 4, 3)
    uv = cam.project(X)
    assert uv.shape == (2, 3, 4, 2)
    np.testing.assert_allclose(uv.reshape(-1, 2), cam.project(X.reshape(-1, 3)), atol=1e-12)
    # a point behind the camera (negative depth) never projects
    behind = (np.array([0.1, 0.2, -3.0]) - cam.tvec) @ cam.R
    assert np.all(np.isnan(cam.project(behind[None, :])))
    np.testing.assert_allclose(cam.depth(behind), -3.0, atol=1e-12)


def test_center_is_the_optical_centre() -> None:
    rng = np.random.default_rng(13)
    cam = _random_camera(rng, DISTORTIONS[0])
    np.testing.assert_allclose(cam.to_camera(cam.center), 0.0, atol=1e-12)


@pytest.mark.parametrize("dist", DISTORTIONS)
def test_floor_point_inverts_projection_on_the_floor(dist: tuple[float, ...]) -> None:
    rng = np.random.default_rng(14)
    cam = look_at((0.7, -4.0, 1.3), (0.0, 0.0, 0.8), dist=dist)
    X = np.stack([rng.uniform(-1.8, 1.8, 200), rng.uniform(-1.0, 1.5, 200), np.zeros(200)], 1)
    uv = cam.project(X)
    assert np.all(np.isfinite(uv))
    back = cam.floor_point(uv)
    assert back.shape == (200, 3)
    np.testing.assert_allclose(back[:, 2], 0.0, atol=1e-9)
    np.testing.assert_allclose(back, X, atol=1e-4)


def test_floor_point_other_height_and_sky_pixels() -> None:
    cam = look_at((0.0, -4.0, 1.2), (0.0, 0.0, 1.2), dist=(0.0, 0.0, 0.0, 0.0))
    X = np.array([[0.3, 0.5, 0.9], [-0.6, -0.2, 0.9]])
    back = cam.floor_point(cam.project(X), height=0.9)
    np.testing.assert_allclose(back, X, atol=1e-9)
    # a pixel above the horizon of a level camera looks up: no floor point
    sky = cam.floor_point(np.array([[320.0, 10.0]]))
    assert np.all(np.isnan(sky))


@pytest.mark.parametrize("factor", [0.5, 0.25, 0.15, 2.0])
def test_scaled_camera_projects_consistently(factor: float) -> None:
    """Pixel centres stay pixel centres: u_s = (u + 0.5) s - 0.5, and the size is scaled."""
    rng = np.random.default_rng(15)
    cam = _random_camera(rng, DISTORTIONS[1])
    X = _points_in_front(cam, rng, 100)
    small = cam.scaled(factor)
    np.testing.assert_allclose(small.project(X), (cam.project(X) + 0.5) * factor - 0.5, atol=1e-9)
    assert small.size == (round(640 * factor), round(480 * factor))
    # the full image maps onto the full image: corner (-0.5, -0.5) edges stay edges
    np.testing.assert_allclose(small.K[:2, 2], (cam.K[:2, 2] + 0.5) * factor - 0.5)
    np.testing.assert_allclose(small.center, cam.center)
    np.testing.assert_array_equal(small.dist, cam.dist)
    assert small.name == cam.name and small.table == cam.table


def test_parse_spec_example() -> None:
    cams = parse_calibration(tomllib.loads(SPEC_EXAMPLE))
    assert len(cams) == 1
    cam = cams[0]
    assert cam.name == "hallway" and cam.table == "cam_1"
    assert cam.size == (640, 480)
    np.testing.assert_array_equal(cam.K, [[600, 0, 320], [0, 600, 240], [0, 0, 1]])
    np.testing.assert_array_equal(cam.dist, [0, 0, 0, 0])
    # rotation of ~90 degrees about x: world z (up) becomes camera -y (image up)
    np.testing.assert_allclose(cam.R @ [0.0, 0.0, 1.0], [0.0, -1.0, 0.0], atol=1e-4)
    # a world point 4 m in front on the axis ... the camera centre is at (0, -4, 1)
    np.testing.assert_allclose(cam.center, [0.0, -4.0, 1.0], atol=1e-4)
    # the world point (0, 0, 1) is straight ahead, at the principal point
    np.testing.assert_allclose(cam.project(np.array([0.0, 0.0, 1.0])), [320.0, 240.0], atol=1e-3)


def test_parse_several_cameras_in_file_order_and_skip_metadata() -> None:
    text = (
        SPEC_EXAMPLE
        + SPEC_EXAMPLE.replace("cam_1", "cam_2").replace("hallway", "kitchen")
        + "[metadata]\nadjusted = false\nerror = 0.0\n"
    )
    cams = parse_calibration(tomllib.loads(text))
    assert [c.table for c in cams] == ["cam_1", "cam_2"]
    assert [c.name for c in cams] == ["hallway", "kitchen"]


def test_parse_pose2sim_demo_calibration() -> None:
    path = DATA / "video-sports2d-demo" / "Calib_demo.toml"
    if not path.is_file():
        pytest.skip(f"{path} absent (shared data not beside the checkout)")
    cams = parse_calibration(tomllib.loads(path.read_text()))
    assert len(cams) == 1  # [metadata] is not a camera
    cam = cams[0]
    assert cam.name == "demo" and cam.table == "demo"
    assert cam.size == (1768, 994)
    np.testing.assert_allclose(cam.K[0, 0], 2520.0897058227038)
    np.testing.assert_allclose(cam.K[:2, 2], [884.0, 497.0])
    np.testing.assert_allclose(cam.tvec, [-3.510103521992233, 1.7079310029359385, 10.0])
    ref, _ = cv2.projectPoints(np.array([[[0.5, 0.2, 0.3]]]), cam.rvec, cam.tvec, cam.K, cam.dist)
    np.testing.assert_allclose(cam.project(np.array([0.5, 0.2, 0.3])), ref.ravel(), atol=1e-6)


def _spec_table() -> dict:
    return tomllib.loads(SPEC_EXAMPLE)


@pytest.mark.parametrize(
    ("edit", "key"),
    [
        (lambda t: t.pop("matrix"), "matrix"),
        (lambda t: t.pop("size"), "size"),
        (lambda t: t.pop("rotation"), "rotation"),
        (lambda t: t.pop("translation"), "translation"),
        (lambda t: t.__setitem__("matrix", [[600.0, 0.0], [0.0, 600.0]]), "matrix"),
        (lambda t: t.__setitem__("rotation", [1.0, 2.0]), "rotation"),
        (lambda t: t.__setitem__("translation", [0.0, "one", 4.0]), "translation"),
        (lambda t: t.__setitem__("size", [640.5, 480]), "size"),
        (lambda t: t.__setitem__("size", [0, 480]), "size"),
        (lambda t: t.__setitem__("distortions", [0.1, 0.2, 0.3]), "distortions"),
        (lambda t: t.__setitem__("distortions", "none"), "distortions"),
        (lambda t: t.__setitem__("matrix", [[-600.0, 0, 320], [0, 600, 240], [0, 0, 1]]), "matrix"),
        (lambda t: t.__setitem__("name", 7), "name"),
    ],
)
def test_malformed_camera_names_table_and_key(edit, key: str) -> None:  # type: ignore[no-untyped-def]
    doc = _spec_table()
    edit(doc["cam_1"])
    with pytest.raises(CalibrationError) as err:
        parse_calibration(doc)
    msg = str(err.value)
    assert "cam_1" in msg and key in msg, msg


def test_non_finite_number_is_rejected() -> None:
    text = SPEC_EXAMPLE.replace("[0.0, 1.0, 4.0]", "[nan, 1.0, 4.0]")
    doc = tomllib.loads(text)
    with pytest.raises(CalibrationError, match=r"cam_1.*translation"):
        parse_calibration(doc)


def test_no_camera_table_is_an_error() -> None:
    with pytest.raises(CalibrationError, match="no camera table"):
        parse_calibration(tomllib.loads("[metadata]\nadjusted = false\n"))
    with pytest.raises(CalibrationError, match="no camera table"):
        parse_calibration({})


def test_camera_table_that_is_not_a_table() -> None:
    """A scalar at top level is not a camera; with nothing else there is no camera at all."""
    with pytest.raises(CalibrationError):
        parse_calibration(tomllib.loads('cam_1 = "oops"\n'))


def test_format_calibration_round_trips() -> None:
    rng = np.random.default_rng(16)
    cams = [
        Camera(
            'hall "east"',
            (1280, 720),
            np.array([[1001.123456789, 0.0, 640.5], [0.0, 999.987654321, 359.25], [0, 0, 1.0]]),
            np.array([-0.1234567891234, 0.0456, 1e-4, -2e-4, 0.00789]),
            rng.normal(size=3),
            rng.normal(size=3),
            "cam_1",
        ),
        Camera(
            "back",
            (640, 480),
            np.array([[600.0, 0.0, 319.5], [0.0, 600.0, 239.5], [0.0, 0.0, 1.0]]),
            np.zeros(4),
            rng.normal(size=3),
            rng.normal(size=3),
            "cam_2",
        ),
    ]
    text = format_calibration(cams)
    back = parse_calibration(tomllib.loads(text))
    assert len(back) == 2
    for a, b in zip(cams, back, strict=True):
        assert (a.name, a.table, a.size) == (b.name, b.table, b.size)
        for attr in ("K", "dist", "rvec", "tvec", "R"):
            np.testing.assert_array_equal(getattr(a, attr), getattr(b, attr))
    # and the text itself is stable
    assert format_calibration(back) == text
