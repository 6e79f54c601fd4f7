"""Calibration files that other tools write, read into `Camera` objects.

Two formats are read, told apart by their content (not their name):

- **TOML** (the spec's, which is Pose2Sim's and Sports2D's layout): one
  table per camera with ``size``, ``matrix``, ``distortions``, ``rotation``
  (Rodrigues) and ``translation`` (metres), read by
  `gaitwatch.tracker.camera.parse_calibration`.
- **Qualisys** ``.qca.txt`` (the XML that QTM exports), converted as Pose2Sim's
  ``calib_qca_fun`` converts it: the image size is the ``fov_video`` window
  (right - left + 1, bottom - top + 1, divided by the binning factor); the
  intrinsics are in 1/64 pixel (``focalLengthU / 64``, the principal point
  shifted by the window's left and top), and Pose2Sim divides the
  distortion coefficients by 64 as well; ``transform`` gives the camera's
  position (mm) and the rotation ``r11..r33``, so the OpenCV extrinsics are
  ``R = Rx(pi) M`` and ``t = -R C`` with ``M`` the matrix ``r_ij`` (row i,
  column j) and ``C`` the position in metres (QTM's camera looks down its -z
  with y up, OpenCV's along +z with y down). Cameras are ordered by the
  natural order of their serial (cam01, cam02, ... cam10) and tabled
  ``cam_1``, ``cam_2``, ...

Recommended use::

    from gaitwatch.daemon.calibrate.formats import read_calibration
    cameras = read_calibration(Path("Calib.qca.txt"))
"""

from __future__ import annotations

import re
import tomllib
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.camera import CalibrationError, Camera, parse_calibration

__all__ = [
    "FORMATS",
    "check_sizes",
    "convert_file",
    "detect_format",
    "read_calibration",
    "read_calibration_text",
    "read_qualisys",
]

FORMATS = ("toml", "qualisys")
# QTM's camera frame (looking down -z, y up) to OpenCV's (looking down +z, y down)
_FLIP = np.diag([1.0, -1.0, -1.0])


def detect_format(text: str) -> str:
    """ "qualisys" for a QTM XML export, else "toml"."""
    head = text.lstrip()[:400]
    if head.startswith("<?xml") or head.startswith("<calibration"):
        return "qualisys"
    return "toml"


def _natural(s: str) -> list[int | str]:
    return [int(c) if c.isdigit() else c.lower() for c in re.split(r"(\d+)", s)]


def _attr(el: ET.Element, key: str, where: str) -> float:
    value = el.get(key)
    if value is None:
        raise CalibrationError(f"{where}: attribute {key} missing")
    try:
        out = float(value)
    except ValueError:
        raise CalibrationError(f"{where}: attribute {key}={value!r} is not a number") from None
    if not np.isfinite(out):
        raise CalibrationError(f"{where}: attribute {key} is not finite")
    return out


def _child(el: ET.Element, tag: str, where: str) -> ET.Element:
    found = el.find(tag)
    if found is None:
        raise CalibrationError(f"{where}: no <{tag}> element")
    return found


def read_qualisys(text: str, binning_factor: int = 1) -> list[Camera]:
    """The cameras of a Qualisys ``.qca.txt`` calibration (see the module docstring).

    Parameters
    ----------
    text : str
        The file's XML.
    binning_factor : int
        QTM's pixel binning when the video was filmed binned (1: none).

    Raises
    ------
    CalibrationError
        Not QTM XML, no camera, or a camera element without its window,
        intrinsics or transform; the message names the camera.

    Examples
    --------
    >>> xml = '''<calibration><cameras><camera serial="c1" model="none">
    ...   <fov_video left="0" top="0" right="639" bottom="479"/>
    ...   <transform x="0" y="-4000" z="1000" r11="1" r12="0" r13="0"
    ...              r21="0" r22="0" r23="1" r31="0" r32="-1" r33="0"/>
    ...   <intrinsic focalLengthU="32000" focalLengthV="32000" centerPointU="20480"
    ...              centerPointV="15360" radialDistortion1="0" radialDistortion2="0"
    ...              tangentalDistortion1="0" tangentalDistortion2="0"/>
    ... </camera></cameras></calibration>'''
    >>> cam = read_qualisys(xml)[0]
    >>> cam.size, float(cam.K[0, 0]), [round(float(v), 3) for v in cam.center]
    ((640, 480), 500.0, [0.0, -4.0, 1.0])
    >>> [round(float(v), 1) for v in cam.project(np.array([0.0, 0.0, 1.0]))]  # straight ahead
    [320.0, 240.0]
    """
    if binning_factor < 1:
        raise CalibrationError(f"binning factor must be >= 1, got {binning_factor}")
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise CalibrationError(f"not a Qualisys calibration (XML: {exc})") from None
    found = root.findall("cameras/camera")
    if not found:
        raise CalibrationError("Qualisys calibration: no <cameras><camera> element")
    # video cameras only, as Pose2Sim (marker-only cameras have no video to segment)
    video = [
        el
        for el in found
        if any(m in (el.get("model") or "none").lower() for m in ("video", "hybrid", "none"))
    ]
    video.sort(key=lambda el: _natural(el.get("serial") or ""))
    cameras = []
    for i, el in enumerate(video, start=1):
        serial = el.get("serial") or f"cam_{i}"
        where = f"Qualisys camera {serial}"
        fov = _child(el, "fov_video", where)
        left, top = _attr(fov, "left", where), _attr(fov, "top", where)
        w = (_attr(fov, "right", where) - left + 1) / binning_factor
        h = (_attr(fov, "bottom", where) - top + 1) / binning_factor
        if w < 1 or h < 1 or w != round(w) or h != round(h):
            raise CalibrationError(f"{where}: <fov_video> gives a size of {w}x{h} pixels")
        intr = _child(el, "intrinsic", where)

        def sub(key: str, _intr: ET.Element = intr, _where: str = where) -> float:
            return _attr(_intr, key, _where) / 64.0 / binning_factor

        fx, fy = sub("focalLengthU"), sub("focalLengthV")
        if fx <= 0 or fy <= 0:
            raise CalibrationError(f"{where}: focal lengths must be positive")
        cx, cy = sub("centerPointU") - left, sub("centerPointV") - top
        K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
        dist = np.array(
            [sub(k) for k in ("radialDistortion1", "radialDistortion2")]
            + [sub(k) for k in ("tangentalDistortion1", "tangentalDistortion2")]
        )
        tr = _child(el, "transform", where)
        M = np.array([[_attr(tr, f"r{r}{c}", where) for c in (1, 2, 3)] for r in (1, 2, 3)])
        if abs(np.linalg.det(M) - 1.0) > 1e-3:
            raise CalibrationError(f"{where}: <transform> r11..r33 is not a rotation")
        centre = np.array([_attr(tr, k, where) for k in ("x", "y", "z")]) / 1000.0
        # M is world -> QTM camera (as Pose2Sim reads it: transposed by column, then
        # inverted); QTM camera -> OpenCV camera flips y and z
        R = _FLIP @ M
        t = -R @ centre
        rvec = np.asarray(cv2.Rodrigues(R)[0], np.float64).ravel()
        cameras.append(Camera(serial, (int(w), int(h)), K, dist, rvec, t, f"cam_{i}"))
    if not cameras:
        raise CalibrationError("Qualisys calibration: no video camera in it")
    return cameras


def read_calibration_text(text: str, binning_factor: int = 1) -> list[Camera]:
    """Cameras of a calibration file's text, whichever of `FORMATS` it is in."""
    if detect_format(text) == "qualisys":
        return read_qualisys(text, binning_factor)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CalibrationError(
            f"neither valid TOML ({exc}) nor a Qualisys .qca.txt export; the formats read "
            f"are: {', '.join(FORMATS)}"
        ) from None
    return parse_calibration(doc)


def read_calibration(path: Path, binning_factor: int = 1) -> list[Camera]:
    """Cameras of a calibration file; `CalibrationError` names the file and what is wrong."""
    try:
        text = Path(path).read_text(encoding="utf-8", errors="strict")
    except FileNotFoundError:
        raise CalibrationError(f"calibration {path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CalibrationError(f"calibration {path}: cannot read it ({exc})") from None
    try:
        return read_calibration_text(text, binning_factor)
    except CalibrationError as exc:
        raise CalibrationError(f"calibration {path}: {exc}") from None


def check_sizes(
    cameras: Sequence[Camera], sizes: Sequence[tuple[int, int]], sources: Sequence[str]
) -> None:
    """Refuse videos whose size is not their camera's calibrated size, saying what to do."""
    for cam, (w, h), source in zip(cameras, sizes, sources, strict=True):
        if (w, h) == tuple(cam.size):
            continue
        cw, ch = cam.size
        if (w, h) == (ch, cw):
            hint = "the video is rotated against the calibration: rotate it back"
        elif w * ch == h * cw:
            hint = (
                f"the video is scaled by {w / cw:g}: give the binning factor (--binning) or "
                "calibrate at the video's resolution"
            )
        else:
            hint = (
                "the video was cropped or padded (an encoder rounding to 16 pixels does "
                "this): re-export the calibration for the video's own window, or calibrate "
                "at the video's resolution"
            )
        raise CalibrationError(
            f"video {source} is {w}x{h} but calibration table [{cam.table}] ({cam.name}) is "
            f"{cw}x{ch}: {hint}"
        )


def centre_and_axis(cam: Camera) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The camera's centre and its optical axis (unit) in world coordinates."""
    return cam.center, cam.R.T @ np.array([0.0, 0.0, 1.0])


def convert_file(
    source: Path, out: Path, binning_factor: int = 1, videos: Sequence[str] = ()
) -> list[str]:
    """Read ``source`` in any of `FORMATS`, check it against ``videos`` (their sizes, in
    camera order) and write it to ``out`` as the spec's TOML; returns lines to print."""
    from gaitwatch.daemon.calibrate import calibfile

    cameras = read_calibration(source, binning_factor)
    if videos:
        if len(videos) != len(cameras):
            raise CalibrationError(
                f"{len(videos)} --video for {len(cameras)} camera(s) "
                f"({', '.join(c.name for c in cameras)}): give one per camera, in this order"
            )
        sizes = []
        for v in videos:
            cap = cv2.VideoCapture(str(v))
            if not cap.isOpened():
                raise CalibrationError(f"video {v}: OpenCV cannot open it")
            sizes.append(
                (int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)))
            )
            cap.release()
        check_sizes(cameras, sizes, [str(v) for v in videos])
    calibfile.save(out, cameras)
    lines = [f"{source}: {len(cameras)} camera(s), written to {out}"]
    for cam in cameras:
        c = cam.center
        lines.append(
            f"  [{cam.table}] {cam.name}: {cam.size[0]}x{cam.size[1]}, f = {cam.K[0, 0]:.0f} px, "
            f"centre ({c[0]:.2f}, {c[1]:.2f}, {c[2]:.2f}) m, floor origin "
            f"{cam.depth(np.zeros(3)):.2f} m ahead"
        )
    return lines
