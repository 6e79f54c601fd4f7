"""Reading, merging and writing the calibration TOML (spec section 2) for the calibrate steps.

The text itself comes from `gaitwatch.tracker.camera.format_calibration`; this
module adds what a step-by-step calibration needs around it: a clear error for
a missing or malformed file, putting one camera's table into an existing file
without touching the others, an atomic replace (a crash never leaves half a
file) and a comment on tables whose floor pose is still the zero placeholder.
Tables that are not cameras (Pose2Sim's ``[metadata]``) are not kept.
"""

from __future__ import annotations

import os
import tempfile
import tomllib
from pathlib import Path

import numpy as np

from gaitwatch.tracker.camera import CalibrationError, Camera, format_calibration, parse_calibration


class CalibFileError(ValueError):
    """The calibration file is missing, unreadable or malformed; the message names it."""


def load(path: Path) -> list[Camera]:
    """All cameras of a calibration file, in file order."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise CalibFileError(
            f"{path}: no such calibration file (create it with `gaitwatch calibrate intrinsics`)"
        ) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CalibFileError(f"{path}: cannot read it ({exc})") from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CalibFileError(f"{path}: not valid TOML ({exc})") from None
    try:
        return parse_calibration(doc)
    except CalibrationError as exc:
        raise CalibFileError(f"{path}: {exc}") from None


def pick(cameras: list[Camera], table: str | None, path: Path) -> Camera:
    """The camera of ``table``, or the first one when ``table`` is None."""
    if table is None:
        return cameras[0]
    for cam in cameras:
        if cam.table == table:
            return cam
    have = ", ".join(c.table for c in cameras)
    raise CalibFileError(f"{path}: no table [{table}] (it has {have}); use --table")


def next_table(cameras: list[Camera]) -> str:
    """The first free ``cam_N`` name."""
    used = {c.table for c in cameras}
    n = 1
    while f"cam_{n}" in used:
        n += 1
    return f"cam_{n}"


def upsert(cameras: list[Camera], cam: Camera) -> list[Camera]:
    """``cameras`` with ``cam`` replacing the camera of the same table, or appended."""
    out = [cam if c.table == cam.table else c for c in cameras]
    if not any(c.table == cam.table for c in cameras):
        out.append(cam)
    return out


def has_floor_pose(cam: Camera) -> bool:
    """False for the zero placeholder rotation and translation."""
    return bool(np.any(cam.rvec) or np.any(cam.tvec))


def _toml_value(v: str | float | int | bool) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(v)


def save(
    path: Path,
    cameras: list[Camera],
    *,
    comments: list[str] | None = None,
    meta: dict[str, str | float | int | bool] | None = None,
) -> None:
    """Write ``cameras`` to ``path`` atomically (temporary file, then rename).

    ``comments`` become header comment lines; ``meta`` a ``[metadata]`` table
    after the cameras (which `parse_calibration` skips, as Pose2Sim's).
    """
    missing = [c.table for c in cameras if not has_floor_pose(c)]
    head = ["# gaitwatch camera calibration (world: metres, z up, floor z = 0)"]
    head += [f"# {line}" for line in comments or []]
    head += [
        f"# [{t}]: rotation/translation are placeholders; run `gaitwatch calibrate floor`"
        for t in missing
    ]
    text = "\n".join(head) + "\n\n" + format_calibration(cameras)
    if meta:
        text += "[metadata]\n" + "".join(f"{k} = {_toml_value(v)}\n" for k, v in meta.items())
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent or Path("."))
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; the daemon may run as another user
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
