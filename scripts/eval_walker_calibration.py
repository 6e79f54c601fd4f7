"""Measure `gaitwatch.tracker.walker_calibration` on rendered walks whose camera is known.

Each row renders the normative walk (`gaitwatch.synth`) through one camera
of a chosen height, tilt, roll, focal length and walking direction, segments
the frames with the project's background subtraction (learnt from a lead-in
of empty room, as `analyze` does) and calibrates from the silhouettes with a
stated height off the true one. It prints a table of the errors against the
true camera and the targets' verdict.

    .venv/bin/python scripts/eval_walker_calibration.py            # the table
    .venv/bin/python scripts/eval_walker_calibration.py --model    # the walker model's numbers
    .venv/bin/python scripts/eval_walker_calibration.py --video V --height 1.70 [--hfov 60]
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from gaitwatch.synth.normative_walk import simulate_walk
from gaitwatch.synth.scene import render_scene
from gaitwatch.synth.scene_setups import look_at
from gaitwatch.tracker.camera import Camera
from gaitwatch.tracker.silhouette import SilhouetteExtractor
from gaitwatch.tracker.walker_calibration import calibrate_walker, pose_angles


@dataclass(frozen=True)
class Case:
    """One rendered set-up: camera height, tilt (down), roll, focal, the walk's angle to the
    image plane (0: across), whether the focal length is given, the stated height's error."""

    cam_h: float
    tilt: float
    roll: float
    focal: float
    walk_deg: float
    focal_given: bool
    height_err: float
    size: tuple[int, int] = (640, 480)


CASES = (
    Case(0.8, 0.0, 0.0, 520.0, 0.0, True, 0.00),
    Case(1.1, 5.0, 1.0, 560.0, 0.0, True, 0.02),
    Case(1.5, 12.0, -1.5, 600.0, 0.0, True, -0.02),
    Case(2.2, 25.0, 0.5, 480.0, 0.0, True, 0.01),
    Case(1.0, 3.0, 0.0, 520.0, 40.0, False, 0.00),
    Case(1.3, 10.0, 1.0, 620.0, 35.0, False, -0.02),
    Case(1.8, 18.0, -1.0, 450.0, 45.0, False, 0.02),
    Case(2.2, 25.0, 0.0, 700.0, 30.0, False, -0.01),
)


def case_camera(case: Case, distance_m: float) -> Camera:
    """A camera ``distance_m`` from the walkway centre at -y, tilted and rolled as asked."""
    pos = np.array([0.0, -distance_m, case.cam_h])
    target = pos + np.array([0.0, 1.0, -np.tan(np.radians(case.tilt))])
    cam = look_at(pos, target, size=case.size, focal_px=case.focal, dist=(0.0, 0.0, 0.0, 0.0))
    c, s = np.cos(np.radians(case.roll)), np.sin(np.radians(case.roll))
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ cam.R
    return Camera(cam.name, cam.size, cam.K, cam.dist, cv2.Rodrigues(R)[0].ravel(),
                  -R @ cam.center, cam.table)  # fmt: skip


def render(case: Case, seconds: float, fps: float, seed: int, height_m: float = 1.72):
    """Frames, true masks and true camera of a case (distance picked to keep the person whole)."""
    rng = np.random.default_rng(seed)
    # far enough that head and feet stay in view at this tilt and focal length
    half_v = np.arctan(0.5 * case.size[1] / case.focal)
    t = np.radians(case.tilt)
    d = 2.6
    while True:
        low = np.arctan2(case.cam_h, d - 0.6) - t  # feet of the nearest point below the axis
        high = np.arctan2(height_m + 0.1 - case.cam_h, d + 0.6) + t
        if low < 0.9 * half_v and high < 0.9 * half_v:
            break
        d += 0.2
    cam = case_camera(case, d)
    heading = np.radians(case.walk_deg)
    speed = 1.2
    length = speed * seconds
    start = (-0.5 * length * np.cos(heading), -0.5 * length * np.sin(heading))
    walk = simulate_walk(seconds, fps, height_m=height_m, speed_mps=speed, start_xy=start,
                         heading_rad=heading, rng=rng)  # fmt: skip
    scene = render_scene(walk.points, [cam], rng=rng, lead_in_frames=round(fps))
    return scene, cam, d


def segment(frames: np.ndarray) -> list[np.ndarray]:
    ext = SilhouetteExtractor()
    return [ext.apply(f) for f in frames]


def evaluate(cases: tuple[Case, ...], seconds: float, fps: float, seed: int,
             true_masks: bool) -> bool:  # fmt: skip
    print(
        f"{'cam_h':>5} {'tilt':>5} {'roll':>5} {'focal':>6} {'walk':>4} {'f?':>5} {'dH':>5} | "
        f"{'h err cm':>8} {'tilt err':>8} {'roll err':>8} {'f err %':>8} | "
        f"{'sd h cm':>7} {'sd tilt':>7} {'sd f %':>6} {'n':>3} {'ok':>3}"
    )
    all_ok = True
    for i, case in enumerate(cases):
        scene, cam, _ = render(case, seconds, fps, seed + i)
        masks = list(scene.masks[0]) if true_masks else segment(scene.frames[0])
        masks = masks[scene.lead_in_frames :]
        t0 = time.time()
        res = calibrate_walker(
            masks,
            case.size,
            1.72 + case.height_err,
            focal_px=case.focal if case.focal_given else None,
        )
        took = time.time() - t0
        given = "given" if case.focal_given else "est"
        head = (
            f"{case.cam_h:5.2f} {case.tilt:5.1f} {case.roll:5.1f} {case.focal:6.0f} "
            f"{case.walk_deg:4.0f} {given:>5} {100 * case.height_err:+5.0f} | "
        )
        if res.camera is None:
            print(head + f"refused: {res.refusal}")
            all_ok = False
            continue
        tilt, roll = pose_angles(cam)
        eh = 100 * (res.height_m - cam.center[2])
        et, er = res.pitch_deg - tilt, res.roll_deg - roll
        ef = 100 * (res.focal_px / case.focal - 1)
        ok = abs(eh) <= 3 and abs(et) <= 1 and abs(er) <= 1 and abs(ef) <= 3
        all_ok &= ok
        print(
            head + f"{eh:+8.1f} {et:+8.2f} {er:+8.2f} {ef:+8.1f} | "
            f"{100 * res.sigma['height_m']:7.1f} {res.sigma['pitch_deg']:7.2f} "
            f"{100 * res.sigma['focal_px'] / res.focal_px:6.1f} {res.frames_used:3d} "
            f"{'yes' if ok else 'NO':>3}  ({took:.1f} s)"
        )
    print(f"targets (height 3 cm, tilt and roll 1 degree, focal 3 %): "
          f"{'all met' if all_ok else 'NOT all met'}")  # fmt: skip
    return all_ok


def model_numbers(seed: int) -> None:
    """The walker model's constants: the head top's height and the lowest point's near edge."""
    from gaitwatch.tracker.walker_calibration import ends_along, silhouette_outlines

    for walk_deg in (0.0, 30.0, 60.0):
        case = Case(1.3, 5.0, 0.0, 550.0, walk_deg, True, 0.0)
        scene, cam, _ = render(case, 5.0, 20.0, seed)
        outlines = silhouette_outlines(list(scene.masks[0]))
        head, foot = ends_along(outlines, np.tile([0.0, -1.0], (len(outlines.hulls), 1)))
        P = scene.points
        tops, edges = [], []
        for k, i in enumerate(outlines.frames):
            axis = P["head"][i]
            if not np.all(np.isfinite(axis)):
                continue
            n = axis[:2] - cam.center[:2]
            n /= np.linalg.norm(n)
            F = cam.floor_point(foot[k])
            edges.append(float(np.dot(axis[:2] - F[:2], n)))
            C, d = cam.pixel_ray(head[k])
            s = np.dot(axis[:2] - C[:2], d[:2]) / np.dot(d[:2], d[:2])
            tops.append(float(C[2] + s * d[2]))
        print(
            f"walk {walk_deg:4.0f} deg to the image: head top {np.median(tops):.3f} m "
            f"({np.median(tops) / 1.72:.3f} of 1.72 m), near edge {np.median(edges):.3f} m "
            f"({np.median(edges) / 1.72:.3f} H), {len(tops)} frames"
        )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--fps", type=float, default=20.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--true-masks", action="store_true", help="the renderer's masks, no segmentation"
    )
    ap.add_argument("--model", action="store_true", help="print the walker model's constants")
    ap.add_argument("--only", type=int, nargs="*", help="case numbers to run")
    args = ap.parse_args(argv)
    if args.model:
        model_numbers(args.seed)
        return 0
    cases = CASES if not args.only else tuple(CASES[i] for i in args.only)
    return 0 if evaluate(cases, args.seconds, args.fps, args.seed, args.true_masks) else 1


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    sys.exit(main())
