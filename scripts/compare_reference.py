#!/usr/bin/env python3
"""Tracked hips, knees and ankles against a 2D landmark reference of the same video (issue 16).

Reads a reference made by ``scripts/mediapipe_reference.py`` (in its own
venv), an ``analyze --json`` output of the same video and the calibration
given to ``analyze``; projects the tracked l/r hip, knee and ankle of every
tracked frame into the image (`Camera.project`, with the floor levelling's
row shift when ``analyze`` applied one) and scores them against the
reference's hips, knees and ankles. Runs with the project's .venv; MediaPipe
is not needed here.

- Errors are pixel distances divided by the person's pixel height: the
  median over the reference frames of the vertical extent from the nose to
  the lower heel (``--person-px`` overrides it). Nose-to-heel is shorter than
  the stature, so the percentages are a little stricter than per-stature ones.
- Swap-tolerant per frame: the reference's left/right labels flip in side
  views, so each frame is scored with the tracked legs as labelled and with
  l_/r_ exchanged (hips, knees and ankles together), and keeps the better.
- Reference joints below ``--min-visibility`` are left out of that frame.
- Coverage: frames with a reference pose, tracked frames, frames with both.
- Diagnostics: the median signed offset (du, dv) per joint, and the tracked
  hips-to-ankles vertical span over the reference's (above 1: the tracked body
  projects too tall, so too near the camera or too big).

Usage::

    .venv/bin/python scripts/compare_reference.py REF.json ANALYZE.json CALIB.toml \
        [--camera 0] [--frames A-B] [--min-visibility 0.5] [--person-px PX] \
        [--worst 8] [--target-pct 8] [--json OUT]

Prints a table per joint and overall, the worst frames, and one JSON line.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from gaitwatch.daemon.offline import AnalyzeError, load_calibration_file
from gaitwatch.tracker.camera import Camera

# The scored joints, in the order of the (T, 6, 2) arrays; SWAP exchanges l_ and r_.
JOINTS: tuple[str, ...] = ("l_hip", "r_hip", "l_knee", "r_knee", "l_ankle", "r_ankle")
SWAP: tuple[int, ...] = (1, 0, 3, 2, 5, 4)
HEELS: tuple[str, ...] = ("l_heel", "r_heel")


@dataclass(frozen=True)
class Scores:
    """Per-frame, per-joint errors after the swap-tolerant labelling.

    Attributes
    ----------
    errors : (T, 6) ndarray
        Pixel distance of each tracked joint (named by JOINTS, as tracked) to the
        reference joint it was matched with; NaN where the reference joint is
        missing or below the visibility threshold, or the frame is untracked.
    swapped : (T,) bool ndarray
        Frames scored with the tracked l_/r_ exchanged.
    as_labelled : (T, 6) ndarray
        The same distances with the labels taken as they are (no swap).
    delta : (T, 6, 2) ndarray
        Tracked minus matched reference position (du, dv) in pixels, NaN like ``errors``:
        a bias here (hips always above the reference, say) is a difference of
        joint definitions or of the calibration, not noise.
    """

    errors: NDArray[np.float64]
    swapped: NDArray[np.bool_]
    as_labelled: NDArray[np.float64]
    delta: NDArray[np.float64]


def swap_tolerant_errors(
    tracked: NDArray[np.float64], reference: NDArray[np.float64], valid: NDArray[np.bool_]
) -> Scores:
    """Score each frame with the tracked legs as labelled and exchanged; keep the better.

    Parameters
    ----------
    tracked, reference : (T, 6, 2) ndarray
        Pixel positions in JOINTS order; NaN where absent.
    valid : (T, 6) bool ndarray
        Reference joints to score (visible enough).

    The frame's score is the mean distance over its valid joints; a swap is taken
    only when it lowers that mean (ties keep the labels).

    >>> t = np.zeros((1, 6, 2)); r = t.copy(); r[0, 0] = [3.0, 4.0]
    >>> float(swap_tolerant_errors(t, r, np.ones((1, 6), bool)).errors[0, 0])
    5.0
    """
    tracked = np.asarray(tracked, np.float64)
    reference = np.asarray(reference, np.float64)
    ok = np.asarray(valid, bool) & np.isfinite(reference).all(axis=2)
    own = np.linalg.norm(tracked - reference, axis=2)
    # tracked joint SWAP[j] against reference joint j, reported under the tracked name
    other_by_ref = np.linalg.norm(tracked[:, SWAP] - reference, axis=2)
    own = np.where(ok, own, np.nan)
    other_by_ref = np.where(ok, other_by_ref, np.nan)
    with _quiet():
        m_own = np.nanmean(own, axis=1)
        m_other = np.nanmean(other_by_ref, axis=1)
    swapped = np.isfinite(m_other) & (m_other < m_own)
    errors = np.where(swapped[:, None], other_by_ref[:, SWAP], own)
    # signed: tracked joint j against the reference joint it was matched with
    matched_ref = np.where(swapped[:, None, None], reference[:, SWAP], reference)
    delta = np.where(np.isfinite(errors)[..., None], tracked - matched_ref, np.nan)
    return Scores(errors=errors, swapped=swapped, as_labelled=own, delta=delta)


def _quiet() -> warnings.catch_warnings:
    """Silences numpy's 'mean of empty slice' for frames with no valid joint (they stay NaN)."""
    return warnings.catch_warnings(action="ignore", category=RuntimeWarning)


def person_height_px(nose_v: NDArray[np.float64], heels_v: NDArray[np.float64]) -> float | None:
    """Median over frames of the vertical extent nose -> lower heel, in pixels.

    Parameters
    ----------
    nose_v : (T,) ndarray
        The nose's image row per frame (NaN: absent).
    heels_v : (T, 2) ndarray
        Both heels' rows (NaN: absent); the lower one (larger row) is the foot on the floor.

    >>> person_height_px(np.array([100.0, 110.0]), np.array([[800.0, 760.0], [790.0, 810.0]]))
    700.0
    """
    with _quiet():
        low = np.nanmax(np.asarray(heels_v, np.float64), axis=1)
    ext = low - np.asarray(nose_v, np.float64)
    ext = ext[np.isfinite(ext) & (ext > 0)]
    return float(np.median(ext)) if ext.size else None


def leg_span_ratio(
    tracked: NDArray[np.float64], reference: NDArray[np.float64], valid: NDArray[np.bool_]
) -> float | None:
    """Median over frames of the tracked hips-to-ankles vertical span over the reference's.

    Left and right are averaged, so the labels do not matter. Above 1: the tracked
    body projects taller than the reference (too near the camera, or too big).

    >>> t = np.array([[[0, 100], [0, 100], [0, 0], [0, 0], [0, 300], [0, 300]]], float)
    >>> r = t.copy(); r[0, 4:, 1] = 250.0
    >>> leg_span_ratio(t, r, np.ones((1, 6), bool))
    1.3333333333333333
    """
    hips, ankles = [0, 1], [4, 5]
    ok = np.asarray(valid, bool)[:, hips + ankles].all(axis=1)
    span_t = tracked[:, ankles, 1].mean(axis=1) - tracked[:, hips, 1].mean(axis=1)
    span_r = reference[:, ankles, 1].mean(axis=1) - reference[:, hips, 1].mean(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = span_t / span_r
    ratio = ratio[ok & np.isfinite(ratio) & (span_r > 0)]
    return float(np.median(ratio)) if ratio.size else None


def summarize(
    scores: Scores,
    frames: NDArray[np.int64],
    person_px: float,
    worst: int = 8,
    target_pct: float = 8.0,
) -> dict:
    """Medians per joint, per joint kind and overall (as % of ``person_px`` and pixels).

    Parameters
    ----------
    scores : Scores
        From `swap_tolerant_errors`, on the frames where both exist.
    frames : (T,) int ndarray
        Video frame index of each row.
    person_px : float
        The person's pixel height.
    worst : int
        How many of the worst frames (largest mean error) to list.
    target_pct : float
        The share of frames whose mean error is within this % is reported too.
    """
    e = scores.errors

    def stats(x: NDArray[np.float64]) -> dict:
        x = x[np.isfinite(x)]
        if not x.size:
            return {"n": 0, "median_pct": None, "median_px": None, "p90_pct": None}
        return {
            "n": int(x.size),
            "median_pct": round(100 * float(np.median(x)) / person_px, 2),
            "median_px": round(float(np.median(x)), 1),
            "p90_pct": round(100 * float(np.percentile(x, 90)) / person_px, 2),
        }

    def bias(d: NDArray[np.float64]) -> list[float | None]:
        d = d.reshape(-1, 2)
        d = d[np.isfinite(d).all(axis=1)]
        return [round(float(v), 1) for v in np.median(d, axis=0)] if d.size else [None, None]

    per_joint = {
        name: {**stats(e[:, j]), "bias_px": bias(scores.delta[:, j])}
        for j, name in enumerate(JOINTS)
    }
    kinds = {}
    for k in ("hip", "knee", "ankle"):
        cols = [j for j, n in enumerate(JOINTS) if n.endswith(k)]
        kinds[k] = {**stats(e[:, cols].ravel()), "bias_px": bias(scores.delta[:, cols])}
    with _quiet():
        frame_mean = np.nanmean(e, axis=1)
    order = [
        i for i in np.argsort(-np.nan_to_num(frame_mean, nan=-1.0)) if np.isfinite(frame_mean[i])
    ][:worst]
    worst_frames = []
    for i in order:
        j = int(np.nanargmax(e[i]))
        worst_frames.append(
            {
                "frame": int(frames[i]),
                "mean_pct": round(100 * float(frame_mean[i]) / person_px, 2),
                "worst_joint": JOINTS[j],
                "worst_joint_pct": round(100 * float(e[i, j]) / person_px, 2),
                "swapped": bool(scores.swapped[i]),
            }
        )
    scored = np.isfinite(frame_mean)
    return {
        "person_px": round(person_px, 1),
        "overall": stats(e.ravel()),
        "overall_frame_mean": stats(frame_mean),
        "as_labelled": stats(scores.as_labelled.ravel()),
        "per_kind": kinds,
        "per_joint": per_joint,
        "frames_scored": int(scored.sum()),
        "frames_swapped": int((scores.swapped & scored).sum()),
        "target_pct": target_pct,
        "frames_within_target_pct": round(
            100 * float((frame_mean[scored] <= target_pct * person_px / 100).mean()), 1
        )
        if scored.any()
        else None,
        "worst_frames": worst_frames,
    }


def reference_arrays(
    ref: dict, min_visibility: float
) -> tuple[dict[int, NDArray[np.float64]], dict[int, NDArray[np.bool_]], float | None]:
    """Per frame index: (6, 2) joints, (6,) visible enough; and the person's pixel height."""
    pts: dict[int, NDArray[np.float64]] = {}
    vis: dict[int, NDArray[np.bool_]] = {}
    nose, heels = [], []
    for f in ref["frames"]:
        p = f["points"]
        a = np.array([p[n] for n in JOINTS], np.float64)
        pts[int(f["index"])] = a[:, :2]
        vis[int(f["index"])] = a[:, 2] >= min_visibility
        nose.append(p["nose"][1])
        heels.append([p[h][1] for h in HEELS])
    heels_v = np.array(heels, np.float64).reshape(-1, 2)
    height = person_height_px(np.array(nose, np.float64), heels_v)
    return pts, vis, height


def tracked_camera(cams: list[Camera], analysis: dict, which: int) -> Camera:
    """The camera the tracker used: the calibration's, row-shifted where analyze levelled it."""
    if not 0 <= which < len(cams):
        raise SystemExit(f"--camera {which}: the calibration has {len(cams)} camera(s)")
    cam = cams[which]
    lev = analysis.get("floor_level") or {}
    if lev.get("applied") and lev.get("offset_rows") is not None:
        cam = cam.shifted_rows(float(lev["offset_rows"]))
    return cam


def parse_frames(text: str | None) -> tuple[int, int] | None:
    """``A-B`` (inclusive video frame indices) or None."""
    if text is None:
        return None
    try:
        a, b = (int(x) for x in text.split("-"))
    except ValueError:
        raise SystemExit(f"--frames {text!r}: expected A-B, two frame indices") from None
    return a, b


def compare(
    ref: dict,
    analysis: dict,
    cam: Camera,
    *,
    min_visibility: float,
    person_px: float | None,
    frame_range: tuple[int, int] | None,
    worst: int,
    target_pct: float = 8.0,
) -> dict:
    """The whole comparison; the report document."""
    if tuple(ref["size"]) != tuple(cam.size):
        raise SystemExit(
            f"the reference is of a {ref['size'][0]}x{ref['size'][1]} video but camera "
            f"{cam.table} is {cam.size[0]}x{cam.size[1]}: give the video's own calibration"
        )
    ref_pts, ref_vis, ref_height = reference_arrays(ref, min_visibility)
    height = person_px if person_px is not None else ref_height
    if not height:
        raise SystemExit("no person height from the reference (no nose and heel): give --person-px")
    tracked = {
        int(f["index"]): cam.project(np.array([f["points"][n] for n in JOINTS], np.float64))
        for f in analysis["frames"]
        if all(n in f["points"] for n in JOINTS)
    }
    n_read = int(analysis.get("frames_read") or ref.get("frames_read") or 0)
    universe = range(n_read) if frame_range is None else range(frame_range[0], frame_range[1] + 1)
    in_range = set(universe)
    ref_frames = sorted(set(ref_pts) & in_range)
    trk_frames = sorted(set(tracked) & in_range)
    both = sorted(set(ref_frames) & set(trk_frames))
    if not both:
        raise SystemExit("no frame has both a reference pose and a tracked pose")
    trk = np.stack([tracked[i] for i in both])
    rp = np.stack([ref_pts[i] for i in both])
    rv = np.stack([ref_vis[i] for i in both])
    scores = swap_tolerant_errors(trk, rp, rv)
    report = summarize(scores, np.array(both), height, worst, target_pct)
    span = leg_span_ratio(trk, rp, rv)
    report["leg_span_ratio"] = None if span is None else round(span, 3)
    report["coverage"] = {
        "frames": len(in_range),
        "reference": len(ref_frames),
        "tracked": len(trk_frames),
        "both": len(both),
        "tracked_of_reference_pct": round(100 * len(both) / max(1, len(ref_frames)), 1),
        "range": [min(in_range), max(in_range)] if in_range else None,
    }
    report["min_visibility"] = min_visibility
    report["person_px_source"] = "--person-px" if person_px is not None else "nose-to-lower-heel"
    return report


def print_report(r: dict) -> None:
    """The human-readable table."""
    c = r["coverage"]
    print(
        f"frames {c['range'][0]}-{c['range'][1]}: reference {c['reference']}, tracked "
        f"{c['tracked']}, both {c['both']} ({c['tracked_of_reference_pct']} % of reference)"
    )
    print(
        f"person height {r['person_px']} px ({r['person_px_source']}); frames swapped "
        f"{r['frames_swapped']}/{r['frames_scored']}; hips-to-ankles span tracked/reference "
        f"{r['leg_span_ratio']}"
    )
    print(
        f"{'joint':10s} {'n':>5s} {'median %':>9s} {'median px':>10s} {'p90 %':>7s} "
        f"{'bias du,dv px':>14s}"
    )
    rows = [
        *r["per_joint"].items(),
        *r["per_kind"].items(),
        ("ALL", r["overall"]),
        ("frame-mean", r["overall_frame_mean"]),
        ("as-label", r["as_labelled"]),
    ]
    for name, s in rows:
        if s["n"]:
            b = s.get("bias_px")
            bias_txt = f"{b[0]:6.1f},{b[1]:6.1f}" if b and b[0] is not None else ""
            print(
                f"{name:10s} {s['n']:5d} {s['median_pct']:9.2f} {s['median_px']:10.1f} "
                f"{s['p90_pct']:7.2f} {bias_txt:>14s}"
            )
        else:
            print(f"{name:10s} {0:5d} {'-':>9s}")
    print(
        f"frames whose mean error is within {r['target_pct']:g} %: "
        f"{r['frames_within_target_pct']} %"
    )
    print("worst frames:")
    for w in r["worst_frames"]:
        print(
            f"  {w['frame']:5d} mean {w['mean_pct']:6.2f} %  worst {w['worst_joint']} "
            f"{w['worst_joint_pct']:6.2f} %{'  (swapped)' if w['swapped'] else ''}"
        )


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("reference", type=Path, help="JSON of scripts/mediapipe_reference.py")
    ap.add_argument("analysis", type=Path, help="JSON of gaitwatch analyze --json")
    ap.add_argument("calibration", type=Path, help="the calibration given to analyze")
    ap.add_argument("--camera", type=int, default=0, help="which camera of the calibration")
    ap.add_argument("--frames", help="A-B: score only these video frames (inclusive)")
    ap.add_argument("--min-visibility", type=float, default=0.5)
    ap.add_argument("--person-px", type=float, help="the person's pixel height (overrides)")
    ap.add_argument("--worst", type=int, default=8)
    ap.add_argument(
        "--target-pct",
        type=float,
        default=8.0,
        help="also report the share of frames within this %% (default 8, issue 16)",
    )
    ap.add_argument("--json", type=Path, help="also write the report here")
    args = ap.parse_args(argv)
    docs = []
    for p in (args.reference, args.analysis):
        try:
            docs.append(json.loads(p.read_text()))
        except (OSError, json.JSONDecodeError) as exc:
            raise SystemExit(f"{p}: cannot read it as JSON ({exc})") from None
    ref, analysis = docs
    try:
        cams = load_calibration_file(args.calibration)
    except AnalyzeError as exc:
        raise SystemExit(str(exc)) from None
    cam = tracked_camera(cams, analysis, args.camera)
    report = compare(
        ref,
        analysis,
        cam,
        min_visibility=args.min_visibility,
        person_px=args.person_px,
        frame_range=parse_frames(args.frames),
        worst=args.worst,
        target_pct=args.target_pct,
    )
    print_report(report)
    line = json.dumps(report)
    if args.json:
        args.json.write_text(line + "\n")
    print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
