"""Writing tracked points: the `analyze` JSON of the spec (section 4) and OpenSim .trc markers."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.joints import JOINTS


def _atomic_write(path: Path, text: str) -> None:
    """Write text so a reader never sees half a file (temp file in the same folder + rename)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent or ".")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_json(path: Path, result: Mapping[str, Any]) -> None:
    """The analyze result as JSON (NaN becomes null)."""

    def clean(v: Any) -> Any:
        if isinstance(v, float) and not np.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, list | tuple):
            return [clean(x) for x in v]
        if isinstance(v, np.generic):
            return clean(v.item())
        return v

    _atomic_write(path, json.dumps(clean(result), indent=1) + "\n")


def trc_text(
    points: Mapping[str, NDArray[np.float64]],
    frame_indices: Sequence[int],
    fps: float,
    names: Sequence[str] = JOINTS,
    file_name: str = "gaitwatch.trc",
) -> str:
    """An OpenSim .trc (version 4, metres) of trajectories (T, 3) keyed by point name.

    OpenSim's convention is Y up; the project's world is z up, so each point
    is written as (x, z, -y): X forward, Y up, Z to the right, still
    right-handed. Untracked frames (NaN) are written as empty fields, which
    OpenSim reads as missing markers.
    """
    T = len(frame_indices)
    start = (frame_indices[0] + 1) if T else 1
    head = [
        f"PathFileType\t4\t(X/Y/Z)\t{file_name}",
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame"
        "\tOrigNumFrames",
        f"{fps:g}\t{fps:g}\t{T}\t{len(names)}\tm\t{fps:g}\t{start}\t{T}",
        "Frame#\tTime\t" + "\t\t\t".join(names) + "\t\t\t",
        "\t\t" + "\t".join(f"X{i}\tY{i}\tZ{i}" for i in range(1, len(names) + 1)),
        "",
    ]
    rows = []
    for k, idx in enumerate(frame_indices):
        fields = [str(idx + 1), f"{idx / fps:.5f}"]
        for n in names:
            p = points[n][k]
            if np.all(np.isfinite(p)):
                fields += [f"{p[0]:.5f}", f"{p[2]:.5f}", f"{-p[1]:.5f}"]
            else:
                fields += ["", "", ""]
        rows.append("\t".join(fields))
    return "\n".join(head + rows) + "\n"


def write_trc(
    path: Path, points: Mapping[str, NDArray[np.float64]], frame_indices: Sequence[int], fps: float
) -> None:
    """Write `trc_text` atomically."""
    _atomic_write(path, trc_text(points, frame_indices, fps, file_name=Path(path).name))
