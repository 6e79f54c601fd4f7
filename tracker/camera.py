"""Pinhole cameras with OpenCV conventions, and the calibration TOML of the spec.

Conventions (spec section 2): the world frame is metric, right-handed, z up,
floor z = 0. A world point X maps to camera coordinates ``R @ X + t`` with
``R = Rodrigues(rotation)``, then to pixels like ``cv2.projectPoints`` with
the distortion ``(k1, k2, p1, p2[, k3])``.

`Camera.project` is vectorised over any leading shape, so the tracker can
project the joints of thousands of particles in one call; it matches
``cv2.projectPoints`` (tested), which remains the reference.

Recommended use::

    from gaitwatch.tracker.camera import Camera, parse_calibration
    cams = parse_calibration(tomllib.loads(text))   # the daemon reads the file
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray


class CalibrationError(ValueError):
    """A calibration table or key is missing or malformed; the message names it."""


@dataclass(frozen=True)
class Camera:
    """One calibrated camera.

    Attributes
    ----------
    name : str
        Human name ("hallway").
    size : tuple[int, int]
        Image width and height in pixels.
    K : (3, 3) ndarray
        Intrinsic matrix.
    dist : (n,) ndarray
        Distortion coefficients in OpenCV order (k1, k2, p1, p2[, k3]).
    rvec, tvec : (3,) ndarray
        Rodrigues rotation and translation, world -> camera.
    table : str
        The calibration table it came from ("cam_1").
    """

    name: str
    size: tuple[int, int]
    K: NDArray[np.float64]
    dist: NDArray[np.float64]
    rvec: NDArray[np.float64]
    tvec: NDArray[np.float64]
    table: str = "cam_1"
    R: NDArray[np.float64] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "R", cv2.Rodrigues(np.asarray(self.rvec, np.float64))[0])

    @property
    def center(self) -> NDArray[np.float64]:
        """Optical centre in world coordinates, C = -R' t."""
        return -self.R.T @ self.tvec

    @property
    def dist5(self) -> NDArray[np.float64]:
        """The distortion as OpenCV's five (k1, k2, p1, p2, k3), zeros where not given."""
        d = np.zeros(5)
        d[: min(5, self.dist.size)] = self.dist[:5]
        return d

    def to_camera(self, X: NDArray[np.floating[Any]]) -> NDArray[np.float64]:
        """World points (..., 3) to camera coordinates (..., 3): Xc = R X + t."""
        return np.asarray(X, np.float64) @ self.R.T + self.tvec

    def project(self, X: NDArray[np.floating[Any]]) -> NDArray[np.float64]:
        """Project world points (..., 3) to pixels (..., 2), as cv2.projectPoints does.

        Points behind the camera get NaN, so a caller never draws them mirrored.
        """
        Xc = self.to_camera(X)
        z = Xc[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            x = Xc[..., 0] / z
            y = Xc[..., 1] / z
        k1, k2, p1, p2, k3 = self.dist5
        r2 = x * x + y * y
        radial = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        u = self.K[0, 0] * xd + self.K[0, 2]  # OpenCV has no skew term
        v = self.K[1, 1] * yd + self.K[1, 2]
        uv = np.stack([u, v], axis=-1)
        uv[z <= 1e-9] = np.nan
        return uv

    def depth(self, X: NDArray[np.floating[Any]]) -> NDArray[np.float64]:
        """Depth along the optical axis of world points (..., 3) -> (...)."""
        return self.to_camera(X)[..., 2]

    def pixel_ray(
        self, uv: NDArray[np.floating[Any]]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World ray through pixels (..., 2), undistorted: origin (3,), unit directions (..., 3)."""
        pts = np.asarray(uv, np.float64).reshape(-1, 1, 2)
        norm = cv2.undistortPoints(pts, self.K, self.dist).reshape(-1, 2)
        dirs_c = np.concatenate([norm, np.ones((norm.shape[0], 1))], axis=1)
        dirs_w = dirs_c @ self.R  # R' applied to row vectors
        dirs_w /= np.linalg.norm(dirs_w, axis=1, keepdims=True)
        return self.center, dirs_w.reshape(*np.shape(uv)[:-1], 3)

    def floor_point(
        self, uv: NDArray[np.floating[Any]], height: float = 0.0
    ) -> NDArray[np.float64]:
        """Intersect the rays through pixels (..., 2) with the plane z = height -> (..., 3).

        Rays parallel to or pointing away from the plane give NaN.
        """
        origin, dirs = self.pixel_ray(uv)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (height - origin[2]) / dirs[..., 2]
        s = np.where(s > 0, s, np.nan)
        return origin + s[..., None] * dirs

    def scaled(self, factor: float) -> Camera:
        """The same camera seen at another image resolution (working resolution)."""
        K = self.K.copy()
        K[:2] *= factor
        # pixel centres: keep the OpenCV convention (integer = pixel centre)
        K[0, 2] = (self.K[0, 2] + 0.5) * factor - 0.5
        K[1, 2] = (self.K[1, 2] + 0.5) * factor - 0.5
        size = (max(1, round(self.size[0] * factor)), max(1, round(self.size[1] * factor)))
        return Camera(
            self.name, size, K, self.dist.copy(), self.rvec.copy(), self.tvec.copy(), self.table
        )

    def shifted_rows(self, rows: float) -> Camera:
        """The same camera with its image moved down by ``rows`` pixels (principal point).

        For a few pixels this is the image of a camera tilted up by about
        ``rows / fy`` radians: how a small tilt error of a calibration is undone.
        """
        K = self.K.copy()
        K[1, 2] += rows
        return replace(self, K=K)

    def to_table(self) -> dict[str, Any]:
        """The TOML table of this camera (spec section 2)."""
        return {
            "name": self.name,
            "size": [int(self.size[0]), int(self.size[1])],
            "matrix": [[float(v) for v in row] for row in self.K],
            "distortions": [float(v) for v in self.dist],
            "rotation": [float(v) for v in self.rvec],
            "translation": [float(v) for v in self.tvec],
        }


def _numbers(
    table: str, key: str, value: Any, shape: tuple[int, ...] | None
) -> NDArray[np.float64]:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise CalibrationError(f"[{table}] {key}: expected numbers, got {value!r}") from None
    if shape is not None and arr.shape != shape:
        raise CalibrationError(
            f"[{table}] {key}: expected shape {list(shape)}, got {list(arr.shape)}"
        )
    if not np.all(np.isfinite(arr)):
        raise CalibrationError(f"[{table}] {key}: contains a non-finite number")
    return arr


def parse_camera(table: str, data: Mapping[str, Any]) -> Camera:
    """One camera from its TOML table; `CalibrationError` names the table and key."""
    if not isinstance(data, Mapping):
        raise CalibrationError(f"[{table}]: expected a table, got {type(data).__name__}")
    for key in ("size", "matrix", "rotation", "translation"):
        if key not in data:
            raise CalibrationError(f"[{table}] {key}: missing")
    size = _numbers(table, "size", data["size"], (2,))
    if np.any(size < 1) or np.any(size != np.round(size)):
        raise CalibrationError(f"[{table}] size: expected two positive integers [width, height]")
    K = _numbers(table, "matrix", data["matrix"], (3, 3))
    if K[0, 0] <= 0 or K[1, 1] <= 0:
        raise CalibrationError(f"[{table}] matrix: focal lengths must be positive")
    if K[0, 1] != 0 or np.any(K[2] != [0.0, 0.0, 1.0]) or K[1, 0] != 0:
        raise CalibrationError(
            f"[{table}] matrix: expected [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] "
            "(OpenCV cameras have no skew)"
        )
    dist = _numbers(table, "distortions", data.get("distortions", [0.0, 0.0, 0.0, 0.0]), None)
    if dist.ndim != 1 or dist.size not in (4, 5):
        raise CalibrationError(f"[{table}] distortions: expected 4 or 5 numbers (k1 k2 p1 p2 [k3])")
    rvec = _numbers(table, "rotation", data["rotation"], (3,))
    tvec = _numbers(table, "translation", data["translation"], (3,))
    name = data.get("name", table)
    if not isinstance(name, str) or not name:
        raise CalibrationError(f"[{table}] name: expected a non-empty string")
    return Camera(name, (int(size[0]), int(size[1])), K, dist, rvec, tvec, table)


def parse_calibration(doc: Mapping[str, Any]) -> list[Camera]:
    """All cameras of a parsed calibration TOML, in file order.

    Tables whose value is not a camera (Pose2Sim writes a ``[metadata]`` table)
    are skipped; a file with no camera table is an error.
    """
    cams = [
        parse_camera(name, table)
        for name, table in doc.items()
        if isinstance(table, Mapping) and name != "metadata"
    ]
    if not cams:
        raise CalibrationError("calibration: no camera table found (expected [cam_1] ...)")
    return cams


def format_calibration(cameras: list[Camera]) -> str:
    """TOML text for cameras, in the layout `parse_calibration` reads."""

    def fmt(v: Any) -> str:
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, list):
            return "[" + ", ".join(fmt(x) for x in v) + "]"
        return repr(v)

    out = []
    for i, cam in enumerate(cameras, start=1):
        table = cam.table if cam.table else f"cam_{i}"
        out.append(f"[{table}]")
        out.extend(f"{k} = {fmt(v)}" for k, v in cam.to_table().items())
        out.append("")
    return "\n".join(out)
