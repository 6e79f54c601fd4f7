"""Motion-capture trials as joint-centre trajectories in the project's world frame.

This is the one module of ``gaitwatch.tracker`` that reads files (agreed
exception): the renderer builds test scenes from these trials, the tests use
them as ground truth, and ``gaitwatch gait`` reads a lab's ``.trc`` with it.

Conventions of the result (spec section 2): metres, right-handed, **z up**.
A Y-up source (OpenSim ``.trc``, BVH, gaitkit) with axes ``(X, Y, Z)`` maps
to world ``(X, -Z, Y)``: X stays forward, up becomes z and the right-handed
third axis y points to the subject's left when X is forward. Every joint of
`gaitwatch.tracker.joints.JOINTS` that the source allows is a ``(T, 3)``
float array; a joint the source cannot give is a NaN array; NaN rows are
frames where a marker was missing.

Joint centres, not skin markers:

- hips: Harrington et al. (2007) regression from pelvis width and depth
  (ASIS and sacral/PSIS markers), `harrington_hip_centres`;
- knees / ankles: midpoint of the lateral and medial epicondyle / malleolus
  markers; with only the lateral one, the marker moved medially by
  `KNEE_HALF_WIDTH_M` / `ANKLE_HALF_WIDTH_M` along the pelvis' lateral axis;
  with neither (cluster-only walking trials such as OpenSim's Gait2354) the
  centres are calibrated on the static trial and carried by the shank
  cluster (CAST, Cappozzo et al. 1995, rigid fit of Söderkvist & Wedin 1993);
- sacrum: midpoint of the hip joint centres (as `joints.JOINTS` defines it).

Marker names are looked up in `MARKER_ALIASES` after normalising (lower
case, only letters and digits), so ``R.ASIS``, ``RASI`` and ``R_ASIS`` all
match; add a lab's names there. A missing marker raises `MocapError` naming
the joint, the markers it needs and the names that were tried.

Recommended use::

    from gaitwatch.synth.mocap import load_trial
    trial = load_trial("subject01_walk1.trc")
    trial.points["l_ankle"]          # (T, 3) metres, z up
"""

from __future__ import annotations

import json
import logging
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.joints import JOINTS

logger = logging.getLogger(__name__)

Array = NDArray[np.float64]


class MocapError(ValueError):
    """A mocap file is missing, unreadable or lacks a needed marker; the message says which."""


# ---------------------------------------------------------------------------
# Documented tables
# ---------------------------------------------------------------------------

#: Marker role -> accepted marker names (OpenSim Gait2354 and Rajagopal, Vicon
#: Plug-in Gait, CAST/IOR, common variants). Matching ignores case and every
#: character that is not a letter or a digit. ``L.Knee``/``L.Ankle`` alone
#: (Rajagopal) are taken as the *lateral* markers, as in that marker set.
MARKER_ALIASES: dict[str, tuple[str, ...]] = {
    "r_asis": ("R.ASIS", "RASI", "RASIS", "R_ASIS", "RIAS"),
    "l_asis": ("L.ASIS", "LASI", "LASIS", "L_ASIS", "LIAS"),
    "r_psis": ("R.PSIS", "RPSI", "RPSIS", "R_PSIS", "RIPS"),
    "l_psis": ("L.PSIS", "LPSI", "LPSIS", "L_PSIS", "LIPS"),
    "sacral": ("V.Sacral", "S2", "SACR", "Sacrum", "SACRUM", "MPSIS"),
    "r_knee_lat": ("R.Knee.Lat", "R.Knee", "RKNE", "R.LFE", "R_Knee_Lat", "RLFE", "R.LatKnee"),
    "l_knee_lat": ("L.Knee.Lat", "L.Knee", "LKNE", "L.LFE", "L_Knee_Lat", "LLFE", "L.LatKnee"),
    "r_knee_med": ("R.Knee.Med", "RKNM", "RMKNE", "R.MFE", "R_Knee_Med", "RMFE", "R.MedKnee"),
    "l_knee_med": ("L.Knee.Med", "LKNM", "LMKNE", "L.MFE", "L_Knee_Med", "LMFE", "L.MedKnee"),
    "r_ankle_lat": ("R.Ankle.Lat", "R.Ankle", "RANK", "R.LMAL", "R_Ankle_Lat", "RLMAL", "RLM"),
    "l_ankle_lat": ("L.Ankle.Lat", "L.Ankle", "LANK", "L.LMAL", "L_Ankle_Lat", "LLMAL", "LLM"),
    "r_ankle_med": ("R.Ankle.Med", "RMED", "RANM", "RMMA", "R.MMAL", "R_Ankle_Med", "RMMAL", "RMM"),
    "l_ankle_med": ("L.Ankle.Med", "LMED", "LANM", "LMMA", "L.MMAL", "L_Ankle_Med", "LMMAL", "LMM"),
    "r_heel": ("R.Heel", "RHEE", "RHEEL", "RCAL", "R.Calc", "R_Heel"),
    "l_heel": ("L.Heel", "LHEE", "LHEEL", "LCAL", "L.Calc", "L_Heel"),
    "r_toe": ("R.Toe.Tip", "R.Toe", "RTOE", "R_Toe", "R.Toe.Med", "RFM2", "R.MT2", "RD2M"),
    "l_toe": ("L.Toe.Tip", "L.Toe", "LTOE", "L_Toe", "L.Toe.Med", "LFM2", "L.MT2", "LD2M"),
    "r_mt5": ("R.MT5", "R.Toe.Lat", "RMT5", "RFM5", "R.Midfoot.Lat"),
    "l_mt5": ("L.MT5", "L.Toe.Lat", "LMT5", "LFM5", "L.Midfoot.Lat"),
    "r_shoulder": ("R.Acromium", "R.Acromion", "R.Shoulder", "RSHO", "RACR", "R_Shoulder"),
    "l_shoulder": ("L.Acromium", "L.Acromion", "L.Shoulder", "LSHO", "LACR", "L_Shoulder"),
    "r_elbow_lat": ("R.Elbow.Lat", "R.Elbow", "RELB", "RLEL", "R_Elbow"),
    "l_elbow_lat": ("L.Elbow.Lat", "L.Elbow", "LELB", "LLEL", "L_Elbow"),
    "r_elbow_med": ("R.Elbow.Med", "RMEL", "RELM", "RMELB"),
    "l_elbow_med": ("L.Elbow.Med", "LMEL", "LELM", "LMELB"),
    "r_wrist_lat": ("R.Wrist.Lat", "R.Wrist", "RWRA", "RRSP", "R_Wrist"),
    "l_wrist_lat": ("L.Wrist.Lat", "L.Wrist", "LWRA", "LRSP", "L_Wrist"),
    "r_wrist_med": ("R.Wrist.Med", "RWRB", "RUSP"),
    "l_wrist_med": ("L.Wrist.Med", "LWRB", "LUSP"),
    "c7": ("C7", "CV7", "C7.Spine"),
    "head": ("Top.Head", "R.Temple", "L.Temple", "LFHD", "RFHD", "LBHD", "RBHD", "Head", "HeadTop"),
}

#: Markers of rigid segment clusters, used to carry knee / ankle centres
#: calibrated on a static trial (CAST). The shank carries both the knee and
#: the ankle centre.
CLUSTER_ALIASES: dict[str, tuple[str, ...]] = {
    "r_shank": ("R.Shank.Upper", "R.Shank.Front", "R.Shank.Rear", "R.SH1", "R.SH2", "R.SH3",
                "R.SH4", "RTIB", "RTIA", "RTIB2"),
    "l_shank": ("L.Shank.Upper", "L.Shank.Front", "L.Shank.Rear", "L.SH1", "L.SH2", "L.SH3",
                "L.SH4", "LTIB", "LTIA", "LTIB2"),
}  # fmt: skip

#: Half of a typical adult knee width (distance between the epicondyles,
#: about 100 mm), used to move a lone lateral knee marker to the joint centre.
KNEE_HALF_WIDTH_M = 0.05
#: Half of a typical adult ankle width (between the malleoli, about 70 mm).
ANKLE_HALF_WIDTH_M = 0.035

#: BVH joint names -> project joint, first match wins (CMU/bvh11 and the
#: cgspeed/PyMO "UpLeg/Leg/Foot" conventions). ``*_End`` is the end site of
#: that joint (the toe tip).
BVH_JOINTS: dict[str, tuple[str, ...]] = {
    "l_hip": ("LeftUpLeg", "LeftHip", "LeftThigh", "LHip"),
    "r_hip": ("RightUpLeg", "RightHip", "RightThigh", "RHip"),
    "l_knee": ("LeftLeg", "LeftKnee", "LeftShin", "LKnee"),
    "r_knee": ("RightLeg", "RightKnee", "RightShin", "RKnee"),
    "l_ankle": ("LeftFoot", "LeftAnkle", "LAnkle"),
    "r_ankle": ("RightFoot", "RightAnkle", "RAnkle"),
    "l_toe": ("LeftToe_End", "LeftToeBase_End", "LeftToeBase", "LeftToe", "LeftFoot_End"),
    "r_toe": ("RightToe_End", "RightToeBase_End", "RightToeBase", "RightToe", "RightFoot_End"),
    "l_shoulder": ("LeftArm", "LeftShoulder", "LeftUpArm"),
    "r_shoulder": ("RightArm", "RightShoulder", "RightUpArm"),
    "l_elbow": ("LeftForeArm", "LeftElbow", "LeftLowArm"),
    "r_elbow": ("RightForeArm", "RightElbow", "RightLowArm"),
    "l_wrist": ("LeftHand", "LeftWrist"),
    "r_wrist": ("RightHand", "RightWrist"),
    "neck": ("lowerneck", "Neck", "Neck1"),
}

#: Metres per BVH unit for skeletons recognised by their joint names. CMU's
#: FAQ gives (1 / 0.45) * 2.54 cm per unit. Others are guessed from the leg
#: length (`_guess_bvh_unit`).
CMU_UNIT_M = (1.0 / 0.45) * 0.0254

#: gaitkit ``landmark_positions`` keys -> project joint (hip, knee, ankle are
#: joint centres in that data; heel, toe are foot points; shoulder as given).
GAITKIT_LANDMARKS: dict[str, str] = {
    "left_hip": "l_hip", "right_hip": "r_hip", "left_knee": "l_knee", "right_knee": "r_knee",
    "left_ankle": "l_ankle", "right_ankle": "r_ankle", "left_heel": "l_heel",
    "right_heel": "r_heel", "left_toe": "l_toe", "right_toe": "r_toe",
    "left_shoulder": "l_shoulder", "right_shoulder": "r_shoulder",
}  # fmt: skip

_UNITS_M = {"mm": 0.001, "cm": 0.01, "m": 1.0, "meters": 1.0, "metres": 1.0, "in": 0.0254}


@dataclass
class MocapTrial:
    """One motion-capture trial as joint-centre trajectories.

    Attributes
    ----------
    name : str
        File stem ("subject01_walk1").
    fps : float
        Frame rate in Hz.
    points : dict[str, (T, 3) ndarray]
        Every name of `JOINTS`, world metres, z up; NaN where unknown.
    treadmill : bool
        True when the pelvis does not travel although the feet step (treadmill
        walking): speed and lengths then need the belt speed.
    source : str
        The path read.
    markers : dict[str, (T, 3) ndarray]
        The raw markers (``.trc``) or BVH joints in the same world frame.
    weights : (T,) ndarray or None
        Per-frame tracker likelihoods (analyze JSON only).
    notes : list[str]
        How each joint was obtained (method and assumptions).
    """

    name: str
    fps: float
    points: dict[str, Array]
    treadmill: bool
    source: str = ""
    markers: dict[str, Array] = field(default_factory=dict, repr=False)
    weights: Array | None = field(default=None, repr=False)
    notes: list[str] = field(default_factory=list, repr=False)

    @property
    def n_frames(self) -> int:
        """Number of frames T."""
        return int(next(iter(self.points.values())).shape[0]) if self.points else 0

    @property
    def times(self) -> Array:
        """(T,) frame times in seconds, from 0."""
        return np.arange(self.n_frames) / self.fps


# ---------------------------------------------------------------------------
# Entry point
# ---------------------------------------------------------------------------


def load_trial(
    path: str | Path,
    *,
    static: str | Path | None = None,
    unit_m: float | None = None,
    up: str | None = None,
) -> MocapTrial:
    """Read a trial and return joint centres in the world frame.

    Parameters
    ----------
    path : str or Path
        ``.trc`` (OpenSim marker file, any lab), ``.bvh``, or ``.json``
        (gaitkit landmark file, or the output of ``gaitwatch analyze``).
    static : str or Path, optional
        Static standing ``.trc`` to calibrate knee and ankle centres when the
        walking trial has no epicondyle/malleolus markers. By default a
        sibling ``<prefix>_static.trc`` (prefix = the name before the first
        ``_``) is used when needed and present.
    unit_m : float, optional
        Metres per file unit, overriding the file's own (``.trc`` Units) or
        the guess (BVH).
    up : {"x", "y", "z"}, optional
        The file's vertical axis for ``.trc``; by default found from the
        markers (head above feet), Y (OpenSim) when that is undecidable.

    Returns
    -------
    MocapTrial

    Raises
    ------
    MocapError
        Missing file, unknown suffix, unreadable content, missing marker.
    """
    p = Path(path)
    if not p.is_file():
        raise MocapError(f"{p}: no such file; give the path of a .trc, .bvh or .json trial")
    suffix = p.suffix.lower()
    try:
        if suffix == ".trc":
            trial = _load_trc_trial(p, static=static, unit_m=unit_m, up=up)
        elif suffix == ".bvh":
            trial = _load_bvh_trial(p, unit_m=unit_m)
        elif suffix == ".json":
            trial = _load_json_trial(p)
        else:
            raise MocapError(
                f"{p}: unknown format {suffix!r}; use an OpenSim .trc, a .bvh, a gaitkit "
                "landmark .json or a gaitwatch analyze .json"
            )
    except MocapError as exc:
        if str(p) in str(exc):
            raise
        raise MocapError(f"{p}: {exc}") from exc
    except (ValueError, KeyError, IndexError, TypeError, UnicodeDecodeError) as exc:
        raise MocapError(
            f"{p}: cannot read it as {suffix} ({exc.__class__.__name__}: {exc})"
        ) from exc
    for name in JOINTS:
        trial.points.setdefault(name, np.full((trial.n_frames, 3), np.nan))
    return trial


# ---------------------------------------------------------------------------
# TRC
# ---------------------------------------------------------------------------


def _norm(name: str) -> str:
    return re.sub(r"[^a-z0-9]", "", name.lower())


def read_trc(path: str | Path) -> tuple[float, dict[str, Array], str]:
    """Parse an OpenSim ``.trc`` marker file as it is (file axes and units).

    Returns
    -------
    fps : float
    markers : dict[str, (T, 3) ndarray]
        NaN where a marker is blank, or where ``Frame#`` skips frames.
    units : str
        The ``Units`` header field ("mm", "m").
    """
    lines = Path(path).read_text(encoding="utf-8", errors="replace").splitlines()
    if len(lines) < 6 or not lines[0].startswith("PathFileType"):
        raise MocapError(f"{path}: not a .trc file (no 'PathFileType' header line)")
    keys = lines[1].split("\t")
    values = lines[2].split()
    header = dict(zip([k.strip() for k in keys if k.strip()], values, strict=False))
    fps = float(header.get("DataRate", header.get("CameraRate", "nan")))
    units = header.get("Units", "mm").strip()
    names_row = lines[3].split("\t")
    names = [n.strip() for n in names_row[2:] if n.strip()]
    rows = []
    frame_no: list[int] = []
    for line in lines[5:]:
        if not line.strip():
            continue
        cells = line.split("\t")
        vals = [float(c) if c.strip() else np.nan for c in cells[2 : 2 + 3 * len(names)]]
        vals += [np.nan] * (3 * len(names) - len(vals))
        rows.append(vals)
        try:
            frame_no.append(int(float(cells[0])))
        except ValueError:
            frame_no.append(len(frame_no) + 1)
    if not rows:
        raise MocapError(f"{path}: the .trc file has no data rows")
    packed = np.asarray(rows, dtype=float).reshape(len(rows), len(names), 3)
    # Rows are placed by their Frame# (a tracker's export skips frames with nobody).
    fn = np.asarray(frame_no)
    if np.all(np.diff(fn) > 0) and fn[-1] - fn[0] + 1 != len(fn) and fn[-1] - fn[0] < 10 * len(fn):
        data = np.full((fn[-1] - fn[0] + 1, len(names), 3), np.nan)
        data[fn - fn[0]] = packed
    else:
        data = packed
    if not np.isfinite(fps) or fps <= 0:
        raise MocapError(f"{path}: DataRate is missing or not positive in the .trc header")
    return fps, {n: data[:, i, :] for i, n in enumerate(names)}, units


def _to_world(xyz: Array, up: str) -> Array:
    """File axes -> world (z up, right-handed): a proper rotation for each `up`."""
    if up == "y":
        return np.stack([xyz[..., 0], -xyz[..., 2], xyz[..., 1]], axis=-1)
    if up == "x":
        return np.stack([xyz[..., 1], xyz[..., 2], xyz[..., 0]], axis=-1)
    return xyz.copy()


def _find(markers: Mapping[str, Array], role: str) -> Array | None:
    lookup = {_norm(k): v for k, v in markers.items()}
    for alias in MARKER_ALIASES.get(role, ()) + CLUSTER_ALIASES.get(role, ()):
        if _norm(alias) in lookup:
            return lookup[_norm(alias)]
    return None


def _missing(joint: str, needed: str, roles: Sequence[str]) -> MocapError:
    tried = "; ".join(f"{r}: {', '.join(MARKER_ALIASES.get(r, ()))}" for r in roles)
    return MocapError(
        f"cannot place {joint}: it needs {needed}. Names tried ({tried}). Rename the markers "
        "or add the lab's names to gaitwatch.synth.mocap.MARKER_ALIASES."
    )


def _guess_up(markers: Mapping[str, Array]) -> str:
    """The file's vertical axis: along which head/shoulder markers are far above the feet."""
    upper = [
        m
        for r in ("head", "c7", "r_shoulder", "l_shoulder")
        if (m := _find(markers, r)) is not None
    ]
    lower = [m for r in ("r_heel", "l_heel", "r_toe", "l_toe", "r_ankle_lat", "l_ankle_lat")
             if (m := _find(markers, r)) is not None]  # fmt: skip
    return _vertical_axis(upper, lower)


def _vertical_axis(upper: Sequence[Array], lower: Sequence[Array]) -> str:
    """The axis ("x", "y", "z") along which the ``upper`` points sit far from the ``lower`` ones."""
    if not upper or not lower:
        return "y"
    with np.errstate(all="ignore"):
        diff = np.nanmean(np.stack(upper), axis=(0, 1)) - np.nanmean(np.stack(lower), axis=(0, 1))
    if not np.isfinite(diff).any():
        return "y"
    return "xyz"[int(np.nanargmax(np.abs(diff)))]


def harrington_hip_centres(r_asis: Array, l_asis: Array, sacral: Array) -> tuple[Array, Array]:
    """Hip joint centres by the regression of Harrington et al. (2007).

    Harrington ME, Zavatsky AB, Lawson SEM, Yuan Z, Theologis TN. Prediction
    of the hip joint centre in adults, children, and patients with cerebral
    palsy based on magnetic resonance imaging. J Biomech 40:595-602, 2007.
    In the pelvis frame (origin mid-ASIS, x anterior, y superior, z right),
    with pelvis width PW (inter-ASIS distance) and depth PD (mid-ASIS to
    mid-PSIS / sacral marker, along x), in mm::

        x = -0.24 PD - 9.9     y = -0.30 PW - 10.9     z = +/-(0.33 PW + 7.3)

    Parameters
    ----------
    r_asis, l_asis, sacral : (T, 3) ndarray
        World metres, z up; ``sacral`` is V.Sacral / S2 or the PSIS midpoint.

    Returns
    -------
    r_hip, l_hip : (T, 3) ndarray
    """
    mid = 0.5 * (r_asis + l_asis)
    z = r_asis - l_asis
    pw = np.linalg.norm(z, axis=-1, keepdims=True)
    z = z / pw
    back = mid - sacral
    x = back - np.sum(back * z, axis=-1, keepdims=True) * z  # anterior, orthogonal to z
    pd = np.linalg.norm(x, axis=-1, keepdims=True)
    x = x / pd
    y = np.cross(z, x)  # superior: x (anterior) x y (superior) = z (right)
    pw_mm, pd_mm = 1000.0 * pw, 1000.0 * pd
    ax = (-0.24 * pd_mm - 9.9) / 1000.0
    ay = (-0.30 * pw_mm - 10.9) / 1000.0
    az = (0.33 * pw_mm + 7.3) / 1000.0
    r_hip = mid + ax * x + ay * y + az * z
    l_hip = mid + ax * x + ay * y - az * z
    return r_hip, l_hip


def _rigid_fit(src: Array, dst: Array) -> tuple[Array, Array]:
    """Least-squares rotation and translation mapping ``src`` (n, 3) onto ``dst`` (T, n, 3).

    Söderkvist & Wedin (1993) / Kabsch: ``dst_t ~ R_t @ src + t_t``.
    Returns R (T, 3, 3) and t (T, 3); NaN frames stay NaN.
    """
    sc = src.mean(axis=0)
    dc = dst.mean(axis=1)
    H = np.einsum("ni,tnj->tij", src - sc, dst - dc[:, None, :])  # (T, 3, 3)
    ok = np.all(np.isfinite(H), axis=(1, 2))
    R = np.full(H.shape, np.nan)
    if ok.any():
        U, _, Vt = np.linalg.svd(H[ok])
        d = np.sign(np.linalg.det(np.einsum("tji,tkj->tik", Vt, U)))
        D = np.zeros((len(d), 3, 3))
        D[:, 0, 0] = 1.0
        D[:, 1, 1] = 1.0
        D[:, 2, 2] = d
        # R = V D U^T
        R[ok] = np.einsum("tji,tjk,tlk->til", Vt, D, U)
    t = dc - np.einsum("tij,j->ti", R, sc)
    return R, t


def _rightward(pts: Mapping[str, Array]) -> Array:
    """Unit floor direction (T, 3) from the left to the right hip: the subject's right."""
    lateral = pts["r_hip"] - pts["l_hip"]
    lateral[..., 2] = 0.0
    return lateral / np.linalg.norm(lateral, axis=-1, keepdims=True)


def _load_trc_trial(
    p: Path, *, static: str | Path | None, unit_m: float | None, up: str | None
) -> MocapTrial:
    fps, raw, units = read_trc(p)
    scale = unit_m if unit_m is not None else _UNITS_M.get(units.lower())
    if scale is None:
        raise MocapError(f"{p}: unknown Units {units!r} in the .trc header; pass unit_m")
    axis = (up or _guess_up(raw)).lower()
    markers = {k: _to_world(v * scale, axis) for k, v in raw.items()}
    T = next(iter(markers.values())).shape[0]
    notes: list[str] = [f"axes: file {axis.upper()} up -> world z; units {units} x {scale}"]
    # 1. Joint centres given directly (e.g. a gaitwatch --trc export). Only a
    # file that names every joint is one: a marker set's ``L.Knee`` is the
    # lateral skin marker, five centimetres off the joint centre.
    lookup = {_norm(k): v for k, v in markers.items()}
    if all(_norm(j) in lookup for j in JOINTS):
        pts: dict[str, Array] = {j: lookup[_norm(j)] for j in JOINTS}
        notes.append("all joints given by name")
        return MocapTrial(p.stem, fps, pts, _is_treadmill(pts, fps), str(p), markers, None, notes)
    pts = {}
    m = {r: _find(markers, r) for r in MARKER_ALIASES}
    # 2. Pelvis: Harrington hip centres.
    if "l_hip" not in pts or "r_hip" not in pts:
        sacral = m["sacral"]
        if sacral is None and m["r_psis"] is not None and m["l_psis"] is not None:
            sacral = 0.5 * (m["r_psis"] + m["l_psis"])
        if m["r_asis"] is None or m["l_asis"] is None or sacral is None:
            miss = [r for r in ("r_asis", "l_asis") if m[r] is None]
            if sacral is None:
                miss += ["sacral", "r_psis", "l_psis"]
            raise _missing(
                "the hip joint centres", "R.ASIS, L.ASIS and V.Sacral (or R.PSIS + L.PSIS)", miss
            )
        pts["r_hip"], pts["l_hip"] = harrington_hip_centres(m["r_asis"], m["l_asis"], sacral)
        notes.append("hips: Harrington et al. 2007 regression from ASIS and sacral markers")
    pts.setdefault("sacrum", 0.5 * (pts["l_hip"] + pts["r_hip"]))
    lateral_r = _rightward(pts)
    # 3. Knees and ankles.
    static_markers: dict[str, Array] | None = None
    for side, sgn in (("r", 1.0), ("l", -1.0)):
        for joint, half in (("knee", KNEE_HALF_WIDTH_M), ("ankle", ANKLE_HALF_WIDTH_M)):
            name = f"{side}_{joint}"
            if name in pts:
                continue
            lat, med = m[f"{side}_{joint}_lat"], m[f"{side}_{joint}_med"]
            if lat is not None and med is not None:
                pts[name] = 0.5 * (lat + med)
                notes.append(f"{name}: midpoint of lateral and medial markers")
                continue
            if static_markers is None:
                static_markers = _static_markers(p, static, scale, axis)
            cast = _cast_centre(markers, static_markers, side, joint) if static_markers else None
            if cast is not None:
                pts[name] = cast
                notes.append(
                    f"{name}: calibrated on the static trial, carried by the shank cluster"
                )
            elif lat is not None:
                pts[name] = lat - sgn * half * lateral_r
                notes.append(f"{name}: lateral marker moved medially by {half * 1000:.0f} mm")
            elif med is not None:
                pts[name] = med + sgn * half * lateral_r
                notes.append(f"{name}: medial marker moved laterally by {half * 1000:.0f} mm")
            else:
                raise _missing(
                    name,
                    f"the lateral and/or medial {joint} markers, or shank-cluster markers with a "
                    f"static trial (<prefix>_static.trc) that has them",
                    [f"{side}_{joint}_lat", f"{side}_{joint}_med"],
                )
    # 4. Feet, arms, trunk: markers as they are (documented approximations).
    for side in ("r", "l"):
        heel = m[f"{side}_heel"]
        toe = m[f"{side}_toe"] if m[f"{side}_toe"] is not None else m[f"{side}_mt5"]
        if heel is not None:
            pts.setdefault(f"{side}_heel", heel)
        if toe is not None:
            pts.setdefault(f"{side}_toe", toe)
        shoulder = m[f"{side}_shoulder"]
        if shoulder is not None:
            pts.setdefault(f"{side}_shoulder", shoulder)
        for joint in ("elbow", "wrist"):
            lat, med = m[f"{side}_{joint}_lat"], m[f"{side}_{joint}_med"]
            if lat is not None and med is not None:
                pts.setdefault(f"{side}_{joint}", 0.5 * (lat + med))
            elif lat is not None:
                pts.setdefault(f"{side}_{joint}", lat)
            elif med is not None:
                pts.setdefault(f"{side}_{joint}", med)
    if "neck" not in pts:
        if m["c7"] is not None:
            pts["neck"] = m["c7"]
        elif "l_shoulder" in pts and "r_shoulder" in pts:
            pts["neck"] = 0.5 * (pts["l_shoulder"] + pts["r_shoulder"])
            notes.append("neck: midpoint of the shoulder markers")
    if "head" not in pts:
        heads = [
            v for k, v in markers.items() if _norm(k) in {_norm(a) for a in MARKER_ALIASES["head"]}
        ]
        if heads:
            pts["head"] = np.mean(np.stack(heads), axis=0)
            notes.append("head: mean of the head markers")
    for j in JOINTS:
        pts.setdefault(j, np.full((T, 3), np.nan))
    return MocapTrial(p.stem, fps, pts, _is_treadmill(pts, fps), str(p), markers, None, notes)


def _static_markers(
    p: Path, static: str | Path | None, scale: float, axis: str
) -> dict[str, Array] | None:
    if static is None:
        prefix = p.stem.split("_")[0]
        candidates = sorted(p.parent.glob(f"{prefix}_static*.trc")) if prefix else []
        candidates = [c for c in candidates if c.resolve() != p.resolve()]
        if not candidates:
            return None
        static = candidates[0]
    _, raw, units = read_trc(static)
    s = _UNITS_M.get(units.lower(), scale)
    logger.debug("calibrating knee/ankle centres on static trial %s", static)
    return {k: _to_world(v * s, axis) for k, v in raw.items()}


def _cast_centre(
    walk: Mapping[str, Array], static: Mapping[str, Array], side: str, joint: str
) -> Array | None:
    """Knee/ankle centre from the static trial, carried by the shank cluster (CAST)."""
    lat, med = _find(static, f"{side}_{joint}_lat"), _find(static, f"{side}_{joint}_med")
    if lat is None or med is None:
        return None
    centre = np.nanmean(0.5 * (lat + med), axis=0)
    walk_norm = {_norm(k): v for k, v in walk.items()}
    static_norm = {_norm(k): v for k, v in static.items()}
    names = [
        _norm(a) for a in CLUSTER_ALIASES[f"{side}_shank"]
        if _norm(a) in walk_norm and _norm(a) in static_norm
    ]  # fmt: skip
    if len(names) < 3:
        return None
    src = np.stack([np.nanmean(static_norm[n], axis=0) for n in names])  # (n, 3)
    dst = np.stack([walk_norm[n] for n in names], axis=1)  # (T, n, 3)
    R, t = _rigid_fit(src, dst)
    return np.einsum("tij,j->ti", R, centre) + t


# ---------------------------------------------------------------------------
# BVH
# ---------------------------------------------------------------------------


@dataclass
class _BvhNode:
    name: str
    parent: int
    offset: Array
    channels: list[str]


def _axis_rotation(axis: str, deg: Array) -> Array:
    """(T, 3, 3) rotation matrices about one axis by ``deg`` degrees."""
    a = np.deg2rad(deg)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    if axis == "x":
        rows = [[o, z, z], [z, c, -s], [z, s, c]]
    elif axis == "y":
        rows = [[c, z, s], [z, o, z], [-s, z, c]]
    else:
        rows = [[c, -s, z], [s, c, z], [z, z, o]]
    return np.moveaxis(np.array(rows), -1, 0)


def read_bvh(path: str | Path) -> tuple[float, dict[str, Array], list[_BvhNode]]:
    """Forward kinematics of a BVH file: global position of every joint and end site.

    Rotations compose in the order the ``CHANNELS`` line lists them
    (``R = R_c1 @ R_c2 @ R_c3``); a joint sits at
    ``p_parent + R_parent @ (offset + translation channels)``.

    Returns
    -------
    fps : float
    positions : dict[str, (T, 3) ndarray]
        File units and axes; end sites are named ``<joint>_End``.
    nodes : list
    """
    tokens = Path(path).read_text(encoding="utf-8", errors="replace").split()
    if not tokens or tokens[0] != "HIERARCHY":
        raise MocapError(f"{path}: not a BVH file (no HIERARCHY)")
    nodes: list[_BvhNode] = []
    stack: list[int] = []
    i = 1
    pending: str | None = None
    while tokens[i] != "MOTION":
        tok = tokens[i]
        if tok in ("ROOT", "JOINT"):
            pending = tokens[i + 1]
            i += 2
        elif tok == "End":
            parent_name = nodes[stack[-1]].name
            pending = f"{parent_name}_End"
            i += 2
        elif tok == "{":
            nodes.append(_BvhNode(pending or "?", stack[-1] if stack else -1, np.zeros(3), []))
            stack.append(len(nodes) - 1)
            i += 1
        elif tok == "}":
            stack.pop()
            i += 1
        elif tok == "OFFSET":
            nodes[stack[-1]].offset = np.array([float(t) for t in tokens[i + 1 : i + 4]])
            i += 4
        elif tok == "CHANNELS":
            n = int(tokens[i + 1])
            nodes[stack[-1]].channels = [c.lower() for c in tokens[i + 2 : i + 2 + n]]
            i += 2 + n
        else:
            raise MocapError(f"{path}: unexpected BVH token {tok!r} in the hierarchy")
    i += 1
    if tokens[i] != "Frames:":
        raise MocapError(f"{path}: BVH MOTION section lacks 'Frames:'")
    n_frames = int(tokens[i + 1])
    frame_time = float(tokens[i + 4])  # "Frame Time: dt"
    n_ch = sum(len(n.channels) for n in nodes)
    values = np.asarray(tokens[i + 5 : i + 5 + n_frames * n_ch], dtype=float)
    if values.size != n_frames * n_ch:
        raise MocapError(f"{path}: BVH has {values.size} motion values, expected {n_frames * n_ch}")
    motion = values.reshape(n_frames, n_ch)
    pos: list[Array] = []
    rot: list[Array] = []
    col = 0
    for node in nodes:
        trans = np.tile(node.offset, (n_frames, 1))
        R = np.broadcast_to(np.eye(3), (n_frames, 3, 3)).copy()
        for ch in node.channels:
            v = motion[:, col]
            col += 1
            if ch.endswith("position"):
                trans[:, "xyz".index(ch[0])] += v
            else:
                R = R @ _axis_rotation(ch[0], v)
        if node.parent < 0:
            pos.append(trans)
            rot.append(R)
        else:
            pp, pr = pos[node.parent], rot[node.parent]
            pos.append(pp + np.einsum("tij,tj->ti", pr, trans))
            rot.append(pr @ R)
    fps = 1.0 / frame_time
    if abs(fps - round(fps)) < 0.01:  # "Frame Time: .0083333" is 120 Hz, not 120.0005
        fps = float(round(fps))
    return fps, {n.name: pos[k] for k, n in enumerate(nodes)}, nodes


def _guess_bvh_unit(nodes: Sequence[_BvhNode], names: Mapping[str, str]) -> float:
    """Metres per unit: CMU skeletons by name, else the unit making thigh + shank ~0.85 m."""
    if any(n.name == "LHipJoint" for n in nodes):
        return CMU_UNIT_M
    by_name = {n.name: n for n in nodes}
    knee, ankle = by_name.get(names.get("l_knee", "")), by_name.get(names.get("l_ankle", ""))
    if knee is None or ankle is None:
        return 0.01
    leg = float(np.linalg.norm(knee.offset) + np.linalg.norm(ankle.offset))
    candidates = np.array([0.001, 0.01, 0.0254, CMU_UNIT_M, 1.0])
    return float(candidates[np.argmin(np.abs(np.log(candidates * leg / 0.85)))])


def _load_bvh_trial(p: Path, *, unit_m: float | None) -> MocapTrial:
    fps, raw, nodes = read_bvh(p)
    present = set(raw)
    chosen: dict[str, str] = {}
    for joint, aliases in BVH_JOINTS.items():
        for a in aliases:
            if a in present:
                chosen[joint] = a
                break
    for need in ("l_hip", "r_hip", "l_knee", "r_knee", "l_ankle", "r_ankle"):
        if need not in chosen:
            raise MocapError(
                f"{p}: no BVH joint for {need}; tried {', '.join(BVH_JOINTS[need])} "
                "(add the skeleton's name to gaitwatch.synth.mocap.BVH_JOINTS)"
            )
    scale = unit_m if unit_m is not None else _guess_bvh_unit(nodes, chosen)
    markers = {k: _to_world(v * scale, "y") for k, v in raw.items()}
    pts = {j: markers[n] for j, n in chosen.items()}
    notes = [f"BVH joints {chosen}; {scale:.5f} m per unit; Y up -> z"]
    pts["sacrum"] = 0.5 * (pts["l_hip"] + pts["r_hip"])
    head = next((h for h in ("Head",) if h in markers), None)
    if head is not None:
        end = markers.get(f"{head}_End")
        pts["head"] = 0.5 * (markers[head] + end) if end is not None else markers[head]
    if "neck" not in pts and "l_shoulder" in pts and "r_shoulder" in pts:
        pts["neck"] = 0.5 * (pts["l_shoulder"] + pts["r_shoulder"])
    # The floor: BVH has none; put the lowest toe/ankle height over the trial at z = 0.
    feet = [pts[k][:, 2] for k in ("l_toe", "r_toe", "l_ankle", "r_ankle") if k in pts]
    floor = float(np.nanpercentile(np.concatenate(feet), 1.0))
    for k in list(pts):
        pts[k] = pts[k] - np.array([0.0, 0.0, floor])
    markers = {k: v - np.array([0.0, 0.0, floor]) for k, v in markers.items()}
    notes.append(f"floor: lowest foot joint (1st percentile) moved to z = 0 ({floor:.3f} m)")
    T = next(iter(pts.values())).shape[0]
    for j in JOINTS:
        pts.setdefault(j, np.full((T, 3), np.nan))
    return MocapTrial(p.stem, fps, pts, _is_treadmill(pts, fps), str(p), markers, None, notes)


# ---------------------------------------------------------------------------
# JSON (gaitkit landmarks, gaitwatch analyze output)
# ---------------------------------------------------------------------------


def _load_json_trial(p: Path) -> MocapTrial:
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise MocapError(f"{p}: not valid JSON ({exc})") from exc
    if not isinstance(doc, dict):
        raise MocapError(f"{p}: expected a JSON object with 'frames' or 'angle_frames'")
    if "frames" in doc:
        return points_from_analyze_json(doc, name=p.stem, source=str(p))
    if "angle_frames" in doc:
        return _gaitkit_trial(doc, p)
    raise MocapError(
        f"{p}: JSON has neither 'frames' (gaitwatch analyze output) nor 'angle_frames' (gaitkit)"
    )


#: Adult hip joint centres lie 0.15-0.22 m apart (Harrington et al. 2007);
#: a landmark pair wider than this is on the greater trochanters.
MAX_HIP_CENTRE_WIDTH_M = 0.28
#: Greater trochanter to hip joint centre, medially: half the difference
#: between a typical adult bitrochanteric breadth (about 0.35 m) and
#: inter-centre width (about 0.17 m).
TROCHANTER_HALF_OFFSET_M = 0.09


def _gaitkit_surface_to_centres(pts: dict[str, Array]) -> list[str]:
    """Move gaitkit's lateral surface landmarks onto the joint centres, in place.

    The examples' knee and ankle landmarks are lateral (epicondyle,
    malleolus): left and right knees are 0.26-0.30 m apart and ankles
    0.18-0.20 m, against 0.08-0.10 m for the heels. Each is moved medially by
    `KNEE_HALF_WIDTH_M` / `ANKLE_HALF_WIDTH_M`, like a lone lateral marker of
    a ``.trc``. Hip landmarks wider than `MAX_HIP_CENTRE_WIDTH_M` (the healthy
    example: 0.36 m) are trochanters and move by `TROCHANTER_HALF_OFFSET_M`.
    Returns the notes saying what moved.
    """
    lateral_r = _rightward(pts)
    moves = {"knee": KNEE_HALF_WIDTH_M, "ankle": ANKLE_HALF_WIDTH_M}
    hip_width = float(np.nanmedian(np.linalg.norm(pts["r_hip"] - pts["l_hip"], axis=-1)))
    if hip_width > MAX_HIP_CENTRE_WIDTH_M:
        moves["hip"] = TROCHANTER_HALF_OFFSET_M
    for joint, half in moves.items():
        pts[f"r_{joint}"] = pts[f"r_{joint}"] - half * lateral_r
        pts[f"l_{joint}"] = pts[f"l_{joint}"] + half * lateral_r
    return [
        f"{joint}s: lateral landmarks moved medially by {half * 1000:.0f} mm"
        for joint, half in moves.items()
    ]


def _gaitkit_trial(doc: Mapping[str, Any], p: Path) -> MocapTrial:
    fps = float(doc["fps"])
    frames = doc["angle_frames"]
    T = len(frames)
    pts = {j: np.full((T, 3), np.nan) for j in JOINTS}
    for t, fr in enumerate(frames):
        if not fr.get("is_valid", 1):
            continue
        for key, xyz in (fr.get("landmark_positions") or {}).items():
            j = GAITKIT_LANDMARKS.get(key)
            if j is not None and xyz is not None and any(xyz):  # [0, 0, 0] means "absent"
                pts[j][t] = xyz
    # The README of these files says Y up, but the stroke example is Z up: decide from the data.
    up = _vertical_axis([pts["l_hip"], pts["r_hip"]], [pts["l_heel"], pts["r_heel"]])
    for j in pts:
        pts[j] = _to_world(pts[j] * 0.001, up)
    notes = [
        f"gaitkit landmark_positions (mm, {up.upper()} up); sacrum = mid hips; neck = mid shoulders"
    ]
    notes += _gaitkit_surface_to_centres(pts)
    pts["sacrum"] = 0.5 * (pts["l_hip"] + pts["r_hip"])
    pts["neck"] = 0.5 * (pts["l_shoulder"] + pts["r_shoulder"])
    return MocapTrial(
        str(doc.get("name", p.stem)), fps, pts, _is_treadmill(pts, fps), str(p), {}, None, notes
    )


def points_from_analyze_json(
    doc: Mapping[str, Any], *, name: str = "analyze", source: str = ""
) -> MocapTrial:
    """Dense trajectories from the ``gaitwatch analyze`` JSON (spec section 4).

    Frames are placed by their ``index``; frames that are absent (no person)
    and points that are absent become NaN rows. ``weight`` becomes
    `MocapTrial.weights` (NaN where absent; None when no frame has one).
    """
    fps = float(doc["fps"])
    if not np.isfinite(fps) or fps <= 0:
        raise MocapError(f"{source or name}: 'fps' must be a positive number")
    frames = doc["frames"]
    if not frames:
        raise MocapError(f"{source or name}: 'frames' is empty: no tracked person")
    idx = np.array([int(f.get("index", k)) for k, f in enumerate(frames)])
    i0 = int(idx.min())
    T = int(idx.max()) - i0 + 1
    pts = {j: np.full((T, 3), np.nan) for j in JOINTS}
    weights = np.full(T, np.nan)
    for k, fr in zip(idx - i0, frames, strict=True):
        for j, xyz in (fr.get("points") or {}).items():
            if j in pts and xyz is not None:
                pts[j][k] = xyz
        if fr.get("weight") is not None:
            weights[k] = float(fr["weight"])
    w = weights if np.isfinite(weights).any() else None  # a file without weights
    trial = MocapTrial(name, fps, pts, _is_treadmill(pts, fps), source, {}, w, [])
    trial.notes.append(f"analyze JSON, first frame index {i0}")
    return trial


# ---------------------------------------------------------------------------
# Force plates
# ---------------------------------------------------------------------------


def read_mot(path: str | Path) -> tuple[list[str], Array]:
    """Parse an OpenSim ``.mot``/``.sto`` table: column names and (N, C) values."""
    lines = Path(path).read_text(encoding="utf-8", errors="replace").splitlines()
    try:
        end = next(k for k, line in enumerate(lines) if line.strip().lower() == "endheader")
    except StopIteration as exc:
        raise MocapError(f"{path}: not an OpenSim .mot file (no 'endheader' line)") from exc
    names = lines[end + 1].split()
    rows = [[float(c) for c in line.split()] for line in lines[end + 2 :] if line.strip()]
    return names, np.asarray(rows, dtype=float)


def read_force_plate_events(
    mot_path: str | Path, *, threshold_n: float = 20.0, unsided: Sequence[str] = ("right", "left")
) -> dict[str, dict[str, list[float]]]:
    """Heel strikes and toe-offs per foot from ground reaction forces.

    A heel strike is an upward crossing of ``threshold_n`` by the vertical
    (OpenSim Y) force of that foot, a toe-off a downward crossing, both
    linearly interpolated between samples. Feet are found from the column
    names: ``ground_force_r_vy`` / ``ground_force_l_vy``; files without a side
    in the name (``ground_force_vy``, ``1_ground_force_vy``) take the sides in
    column order from ``unsided`` (OpenSim Gait2354: right, then left, per its
    ``subject01_walk1_grf.xml``).

    Returns
    -------
    dict
        ``{"left": {"heel_strike": [s, ...], "toe_off": [...]}, "right": {...}}``
    """
    names, data = read_mot(mot_path)
    if "time" not in names:
        raise MocapError(f"{mot_path}: .mot file has no 'time' column")
    t = data[:, names.index("time")]
    vy = [n for n in names if re.fullmatch(r"(\d+_)?ground_force(_[lr])?_vy", n)]
    if not vy:
        raise MocapError(f"{mot_path}: no vertical force column '*ground_force*_vy'")
    sides: dict[str, int] = {}
    unsided_cols = []
    for n in vy:
        mm = re.fullmatch(r"(\d+_)?ground_force_([lr])_vy", n)
        if mm:
            sides["right" if mm.group(2) == "r" else "left"] = names.index(n)
        else:
            unsided_cols.append(names.index(n))
    for side, col in zip(unsided, unsided_cols, strict=False):
        sides.setdefault(side, col)
    out: dict[str, dict[str, list[float]]] = {}
    for side, col in sides.items():
        f = data[:, col]
        above = f > threshold_n
        k = np.flatnonzero(above[1:] != above[:-1])  # crossing between k and k + 1
        frac = (threshold_n - f[k]) / (f[k + 1] - f[k])
        tc = t[k] + frac * (t[k + 1] - t[k])
        rising = above[k + 1]
        out[side] = {
            "heel_strike": [round(float(x), 4) for x in tc[rising]],
            "toe_off": [round(float(x), 4) for x in tc[~rising]],
        }
    return out


# ---------------------------------------------------------------------------


def _is_treadmill(pts: Mapping[str, Array], fps: float) -> bool:
    """True when the feet step but the pelvis stays put (treadmill walking).

    The pelvis path (smoothed over 0.5 s to remove the sway) must stay under
    0.2 m/s on average while a heel (or ankle) moves back and forth over more
    than 0.3 m relative to it.
    """
    sac = pts.get("sacrum")
    if sac is None or not np.isfinite(sac).any():
        return False
    ok = np.all(np.isfinite(sac[:, :2]), axis=1)
    s = sac[ok, :2]
    if len(s) < max(3, int(fps)):
        return False
    w = max(1, int(round(0.5 * fps)))
    kernel = np.ones(w) / w
    sm = np.stack([np.convolve(s[:, i], kernel, mode="valid") for i in range(2)], axis=1)
    path = float(np.sum(np.linalg.norm(np.diff(sm, axis=0), axis=1)))
    speed = path / (len(s) / fps)
    sweep = 0.0
    for foot in ("l_heel", "r_heel", "l_ankle", "r_ankle"):
        f = pts.get(foot)
        if f is None:
            continue
        rel = (f[:, :2] - sac[:, :2])[ok]
        rel = rel[np.all(np.isfinite(rel), axis=1)]
        if len(rel):
            sweep = max(sweep, float(np.max(np.ptp(rel, axis=0))))
    return speed < 0.2 and sweep > 0.3
