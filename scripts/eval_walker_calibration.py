"""Measure `gaitwatch.tracker.walker_calibration` on rendered walks whose camera is known.

Each row renders a walk (the normative walk of `gaitwatch.synth`, or a
motion-capture trial with ``--trial``) through one camera of a chosen height,
tilt, roll, focal length and walking direction, with the body of ``--body``
(the default build, ``heavy``, ``thin`` or ``stooped``: bodies unlike the
walker model), segments the frames with the project's background subtraction
(learnt from a lead-in of empty room, as `analyze` does) and calibrates from
the silhouettes with a stated height off the true one. It prints a table of
the errors against the true camera, the worst errors over all rows, and the
targets' verdict (issue 17: height 3 cm, tilt and roll 1 degree, focal 3 %).

``--analyze`` measures the other target instead: the harness's side-view
scenes (`scripts/evaluate.py`, distortion included, which the walker
calibration does not know) are calibrated from their video as `analyze`
without ``--calib`` but with ``--focal`` does (a side view cannot tell the
focal length), then tracked with that calibration and with the true one; the
lower-body joint errors should agree within 0.01 m.

Seeds 0, 10 and 20 were tuned on (cases 0-7 render with seeds 0-27); report on others
(40 and 50). The `--analyze` scenes are the harness's seeds 6 and 7, never tuned on here.

    .venv/bin/python scripts/eval_walker_calibration.py --seeds 40 50        # the table
    .venv/bin/python scripts/eval_walker_calibration.py --seeds 40 --body heavy thin stooped
    .venv/bin/python scripts/eval_walker_calibration.py --seeds 40 --trial motion_capture_walk.trc
    .venv/bin/python scripts/eval_walker_calibration.py --seeds 40 50 --give-focal --only 4 5 6 7
    .venv/bin/python scripts/eval_walker_calibration.py --analyze --seeds 6 7 \
        --trials normative motion_capture_walk.trc --variants exact stooped-exact
    .venv/bin/python scripts/eval_walker_calibration.py --model    # the walker model's numbers
    .venv/bin/python scripts/eval_walker_calibration.py --cut --seeds 40 50 --seconds 4   # feet cut
    .venv/bin/python scripts/eval_walker_calibration.py --level-cuts 0.05 0.15 0.23 0.30 0.36 \
        --seeds 60 61     # a level phone moved nearer for more cut (seeds 4 and 5 tuned on)
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

from gaitwatch.daemon.calibrate.walker import calibration_extractor, frame_samples
from gaitwatch.synth.normative_walk import simulate_walk
from gaitwatch.synth.scene import BodyShape, render_scene
from gaitwatch.synth.scene_setups import look_at, stoop, walkway_walk
from gaitwatch.tracker.camera import Camera
from gaitwatch.tracker.silhouette import SilhouetteExtractor, estimate_background
from gaitwatch.tracker.walker_calibration import WalkerCalibration, calibrate_walker, pose_angles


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
    # (700 px, as before, cannot see a whole walker from 2.2 m at 25 degrees: no distance does)
    Case(2.2, 25.0, 0.0, 420.0, 30.0, False, -0.01),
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


BODIES = ("default", "heavy", "thin", "stooped")
STOOP_DEG = 20.0  # as the harness's stooped variant


def walk_points(
    trial: str | None, seconds: float, fps: float, heading: float, rng: np.random.Generator
) -> tuple[dict[str, np.ndarray], float]:
    """The walk's points along ``heading`` (radians from +x), centred on the origin, and the
    walker's standing height: the normative walk (1.72 m) or a motion-capture trial."""
    speed = 1.2
    if trial is None:
        length = speed * seconds
        start = (-0.5 * length * np.cos(heading), -0.5 * length * np.sin(heading))
        walk = simulate_walk(seconds, fps, height_m=1.72, speed_mps=speed, start_xy=start,
                             heading_rad=heading, rng=rng)  # fmt: skip
        return walk.points, 1.72
    from gaitwatch.synth.mocap import load_trial
    from gaitwatch.synth.scene_setups import estimate_height
    from tests.utils.scenes import MOCAP_DIR

    path = MOCAP_DIR / trial
    if not path.is_file():
        raise SystemExit(f"no trial {path} (needs ../shared/data beside the repository)")
    tr = load_trial(path)
    height = estimate_height(tr.points)
    P = walkway_walk(tr.points, tr.fps, treadmill=tr.treadmill, fps_out=fps, seconds=seconds,
                     height_m=height)  # fmt: skip
    c, s = np.cos(heading), np.sin(heading)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    # the figure's standing height as evaluate.py states it: head point to the lowest foot
    # point, plus the hair above the head point (1.1 head radii)
    feet = np.fmin.reduce([P[f"{side}_{p}"][:, 2] for side in "lr" for p in ("heel", "toe")])
    drawn = float(np.nanmedian(P["head"][:, 2] - feet) + 1.1 * BodyShape().scaled(height).head[2])
    return {k: v @ rz.T for k, v in P.items()}, drawn


def render(
    case: Case,
    seconds: float,
    fps: float,
    seed: int,
    height_m: float = 1.72,
    body: str = "default",
    trial: str | None = None,
):
    """Frames, true masks and true camera of a case (distance picked to keep the person whole),
    and the walker's standing height."""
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
        if d > 15.0:
            raise SystemExit(f"{case}: no distance keeps the whole walker in view")
    cam = case_camera(case, d)
    points, height = walk_points(trial, seconds, fps, np.radians(case.walk_deg), rng)
    shape = {"heavy": BodyShape.heavy, "thin": BodyShape.thin}.get(body)
    if body == "stooped":  # the person still states their standing height
        points = stoop(points, STOOP_DEG)
    scene = render_scene(points, [cam], rng=rng, body=None if shape is None else shape(height),
                         lead_in_frames=round(fps))  # fmt: skip
    return scene, cam, d, height


#: How the rendered frames are segmented: "product" as `calibrate walker` and `analyze` without
#: --calib do (`calibration_extractor`, primed with the clip's samples); "lead-in": a
#: learning extractor that sees the rendered empty room first (what this script measured before
#: round 3, while the product segmented in image mode at 640 px, which read 6.8 cm rms against
#: the lead-in's 2.5 cm, focal given, 24 walks of the tuning seeds, docs/tracker-decisions.md).
SEGMENTATIONS = ("product", "lead-in")


def segment(frames: np.ndarray, how: str = "product") -> list[np.ndarray]:
    """Masks of every frame (the lead-in's too), segmented as ``how`` says (`SEGMENTATIONS`)."""
    if how == "lead-in":
        ext = SilhouetteExtractor()
    elif how == "product":
        picked = frame_samples(frames)
        ext = calibration_extractor(estimate_background(picked), picked)
    else:
        raise ValueError(f"segmentation {how!r}: give one of {', '.join(SEGMENTATIONS)}")
    return [ext.apply(f) for f in frames]


def evaluate(
    cases: tuple[Case, ...],
    seconds: float,
    fps: float,
    seeds: list[int],
    true_masks: bool,
    bodies: list[str],
    trial: str | None = None,
    how: str = "product",
) -> bool:
    worst = {"h": 0.0, "tilt": 0.0, "roll": 0.0, "f": 0.0}
    counts = {"rows": 0, "ok": 0, "refused": 0}
    all_ok = True
    for body in bodies:
        for seed in seeds:
            print(f"-- body {body}, walk {trial or 'normative'}, seed {seed} (case i: seed + i)")
            ok = _evaluate(cases, seconds, fps, seed, true_masks, body, trial, worst, counts, how)
            all_ok &= ok
    print(
        f"over {counts['rows']} rows: {counts['ok']} within the targets, {counts['refused']} "
        f"refused; worst |error| of those calibrated: height {worst['h']:.1f} cm, tilt "
        f"{worst['tilt']:.2f} deg, roll {worst['roll']:.2f} deg, focal (estimated) "
        f"{worst['f']:.1f} %"
    )
    return all_ok


def _evaluate(
    cases: tuple[Case, ...],
    seconds: float,
    fps: float,
    seed: int,
    true_masks: bool,
    body: str,
    trial: str | None,
    worst: dict[str, float],
    counts: dict[str, int],
    how: str = "product",
) -> bool:
    print(
        f"{'cam_h':>5} {'tilt':>5} {'roll':>5} {'focal':>6} {'walk':>4} {'f?':>5} {'dH':>5} | "
        f"{'h err cm':>8} {'tilt err':>8} {'roll err':>8} {'f err %':>8} | "
        f"{'sd h cm':>7} {'sd tilt':>7} {'sd f %':>6} {'n':>3} {'lean':>6} {'ok':>3}"
    )
    all_ok = True
    for i, case in enumerate(cases):
        scene, cam, _, height = render(case, seconds, fps, seed + i, body=body, trial=trial)
        masks = list(scene.masks[0]) if true_masks else segment(scene.frames[0], how)
        masks = masks[scene.lead_in_frames :]
        t0 = time.time()
        counts["rows"] += 1
        res = calibrate_walker(
            masks,
            case.size,
            round(height, 2) + case.height_err,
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
            counts["refused"] += 1
            all_ok = False
            continue
        tilt, roll = pose_angles(cam)
        eh = 100 * (res.height_m - cam.center[2])
        et, er = res.pitch_deg - tilt, res.roll_deg - roll
        ef = 100 * (res.focal_px / case.focal - 1)
        ok = abs(eh) <= 3 and abs(et) <= 1 and abs(er) <= 1 and abs(ef) <= 3
        all_ok &= ok
        counts["ok"] += ok
        for key, e in (("h", eh), ("tilt", et), ("roll", er), ("f", ef)):
            worst[key] = max(worst[key], abs(e))
        print(
            head + f"{eh:+8.1f} {et:+8.2f} {er:+8.2f} {ef:+8.1f} | "
            f"{100 * res.sigma['height_m']:7.1f} {res.sigma['pitch_deg']:7.2f} "
            f"{100 * res.sigma['focal_px'] / res.focal_px:6.1f} {res.frames_used:3d} "
            f"{res.lean_rad:+6.3f} "
            f"{'yes' if ok else 'NO':>3}  ({took:.1f} s)"
        )
    print(f"targets (height 3 cm, tilt and roll 1 degree, focal 3 %): "
          f"{'all met' if all_ok else 'NOT all met'}")  # fmt: skip
    return all_ok


def analyze_compare(
    trials: list[str],
    variants: list[str],
    seeds: list[int],
    height_error_cm: float,
    give_dist: bool = False,
) -> bool:
    """The harness's side views tracked with the walker calibration and with the true one.

    The walker calibration's world (x along the walk) is mapped into the scene's by the
    horizontal rotation and shift that put its camera onto the true camera, so the joint error
    carries every error of the calibration (none of the person's truth is used to align)."""
    import evaluate as harness

    from gaitwatch.daemon.calibrate.walker import WalkerRefused, calibrate_from_video
    from gaitwatch.daemon.offline import load_calibration_file
    from gaitwatch.tracker import TrackerConfig

    config = TrackerConfig()
    all_ok = True
    print("| trial | variant | seed | height err cm | tilt err | roll err | error true calib (m) "
          "| error walker calib (m) | difference (m) | cadence err true / walker | "
          "speed err true / walker |\n|---|---|---|---|---|---|---|---|---|---|---|")  # fmt: skip
    for trial in trials:
        for variant in variants:
            if trial == "normative" and variant not in ("plain", "exact"):
                continue
            for seed in seeds:
                run = harness.Run(trial, "plain" if trial == "normative" else variant, "side",
                                  seed)  # fmt: skip
                paths, truth = harness.scene(run)
                true_cam = load_calibration_file(paths.calibration)[0]
                height = harness.stated_height(float(truth["height_m"]), seed, height_error_cm)
                focal = float(true_cam.K[0, 0])  # as the camera's data sheet would give it
                try:
                    # --give-dist: the lens's distortion known too (calibrate intrinsics)
                    dist = tuple(true_cam.dist) if give_dist else None
                    cams, report = calibrate_from_video(paths.videos[0], height, focal, dist=dist)
                except WalkerRefused as exc:
                    print(f"| {trial} | {variant} | {seed} | refused: {exc} |")
                    all_ok = False
                    continue
                est = cams[0]
                res = report.result
                t_tilt, t_roll = pose_angles(true_cam)
                to_scene = camera_alignment(est, true_cam)
                ref = harness.evaluate(run, config, height_error_cm)
                got = harness.evaluate(run, config, height_error_cm, cameras=cams,
                                       to_scene=to_scene)  # fmt: skip
                e0, e1 = ref["error_swap_m"], got["error_swap_m"]
                diff = None if e0 is None or e1 is None else e1 - e0
                all_ok &= diff is not None and diff <= 0.01
                g0, g1 = ref["gait_error"], got["gait_error"]
                print(
                    f"| {trial} | {variant} | {seed} | "
                    f"{100 * (res.height_m - true_cam.center[2]):+.1f} | "
                    f"{res.pitch_deg - t_tilt:+.2f} | {res.roll_deg - t_roll:+.2f} | "
                    f"{harness._fmt(e0)} | {harness._fmt(e1)} | "
                    f"{'-' if diff is None else f'{diff:+.3f}'} | "
                    f"{harness._fmt(g0['cadence_spm'], 1)} / "
                    f"{harness._fmt(g1['cadence_spm'], 1)} | "
                    f"{harness._fmt(g0['speed_mps'])} / {harness._fmt(g1['speed_mps'])} |",
                    flush=True,
                )
    print(f"target (joint error with the walker calibration within 0.01 m of the true one's): "
          f"{'met' if all_ok else 'NOT met'}")  # fmt: skip
    return all_ok


@dataclass(frozen=True)
class CutCase:
    """A camera whose image cuts the walker's feet: height, tilt (down), roll, focal, and the
    share of the standing walker's image below the bottom edge (at the walkway's centre)."""

    cam_h: float
    tilt: float
    roll: float
    focal: float
    cut: float
    size: tuple[int, int] = (640, 360)


#: Bottom-cut views (`--cut`): a level phone at hip height with the feet just out (sarwesh's
#: set-up, 16:9), more cut by webcams near the walker (4:3, 1.4 m away), a phone tilted up.
CUT_CASES = (
    CutCase(1.2, 0.0, 0.0, 500.0, 0.03),
    CutCase(1.0, 1.0, 0.5, 420.0, 0.08, (640, 480)),
    CutCase(1.5, 10.0, -1.0, 380.0, 0.10, (640, 480)),
    CutCase(0.9, -3.0, 0.0, 500.0, 0.05),
)


def cut_distance(case: CutCase, height_m: float) -> float:
    """The camera's distance from the walkway at which the standing walker's image has
    ``case.cut`` of itself below the bottom edge; SystemExit when the head is then cut too."""
    best, err = 0.0, np.inf
    for d in np.arange(1.2, 9.0, 0.01):
        cam = case_camera(Case(case.cam_h, case.tilt, case.roll, case.focal, 0.0, True, 0.0,
                               case.size), float(d))  # fmt: skip
        foot, head = cam.project(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, height_m]]))[:, 1]
        e = abs(foot - case.size[1] - case.cut * (foot - head))
        if e < err and head > 0.04 * case.size[1]:
            best, err = float(d), e
    if err > 2.0:
        raise SystemExit(f"{case}: no distance cuts {case.cut:.0%} of the walker, head in view")
    return best


def evaluate_cut(cases: tuple[CutCase, ...], seconds: float, fps: float, seeds: list[int],
                 assume_focal: bool) -> bool:  # fmt: skip
    """Bottom-cut views calibrated by `walker_cut.calibrate_cut_walker` (the focal length given,
    or with ``assume_focal`` the phone's default assumed), against the true camera."""
    from gaitwatch.synth.scene import render_scene
    from gaitwatch.tracker.walker_calibration import calibrate_walker
    from gaitwatch.tracker.walker_cut import calibrate_cut_walker

    all_ok = True
    print(f"{'seed':>4} {'cam_h':>5} {'tilt':>5} {'roll':>5} {'focal':>5} {'cut':>4} {'dist':>4} | "
          f"{'h err cm':>8} {'tilt err':>8} {'roll err':>8} | {'sd h cm':>7} {'sd tilt':>7} "
          f"{'sd roll':>7} {'n cut':>5} {'ok':>3}")  # fmt: skip
    for seed in seeds:
        for i, case in enumerate(cases):
            rng = np.random.default_rng(seed + i)
            points, height = walk_points(None, seconds, fps, 0.0, rng)
            d = cut_distance(case, height)
            cam = case_camera(Case(case.cam_h, case.tilt, case.roll, case.focal, 0.0, True, 0.0,
                                   case.size), d)  # fmt: skip
            scene = render_scene(points, [cam], rng=rng, lead_in_frames=round(fps))
            masks = segment(scene.frames[0])[scene.lead_in_frames :]
            stated = round(height, 2)
            focal = None if assume_focal else case.focal
            whole = calibrate_walker(masks, case.size, stated, focal_px=focal or 500.0)
            t0 = time.time()
            res = calibrate_cut_walker(lambda m=masks: iter(m), case.size, stated, fps=fps,
                                       focal_px=focal)  # fmt: skip
            head = (f"{seed + i:4d} {case.cam_h:5.2f} {case.tilt:5.1f} {case.roll:5.1f} "
                    f"{case.focal:5.0f} {case.cut:4.2f} {d:4.2f} | ")  # fmt: skip
            if res.camera is None:
                print(head + f"refused: {res.refusal}", flush=True)
                all_ok = False
                continue
            ok, errors = cut_errors(res, cam)
            all_ok &= ok
            print(head + errors + f"{'cut' if whole.feet_cut else 'whole':>5} "
                  f"{'yes' if ok else 'NO':>3} ({time.time() - t0:.0f} s)", flush=True)  # fmt: skip
    return all_ok


def evaluate_level_cuts(shares: list[float], seconds: float, fps: float,
                        seeds: list[int]) -> bool:  # fmt: skip
    """A level 16:9 phone 1.2 m up (320x180, focal 250 given) moved nearer until ``shares`` of
    the walker is below the bottom edge, the renderer's masks, 20 frames a height (the set-up
    of docs/tracker-decisions.md, walker calibration rounds 6 and 7); every share of a seed
    renders the same walk (``seed``)."""
    from gaitwatch.synth.scene import render_scene
    from gaitwatch.tracker.walker_cut import calibrate_cut_walker

    all_ok = True
    print(f"{'seed':>4} {'cut':>4} {'dist':>4} | {'h err cm':>8} {'tilt err':>8} {'roll err':>8} | "
          f"{'sd h cm':>7} {'sd tilt':>7} {'sd roll':>7} {'ok':>3}")  # fmt: skip
    for seed in seeds:
        for share in shares:
            case = CutCase(1.2, 0.0, 0.0, 250.0, share, (320, 180))
            rng = np.random.default_rng(seed)
            points, height = walk_points(None, seconds, fps, 0.0, rng)
            d = cut_distance(case, height)
            cam = case_camera(Case(case.cam_h, case.tilt, case.roll, case.focal, 0.0, True, 0.0,
                                   case.size), d)  # fmt: skip
            scene = render_scene(points, [cam], rng=rng, lead_in_frames=round(fps))
            masks = list(scene.masks[0])[scene.lead_in_frames :]
            res = calibrate_cut_walker(lambda m=masks: iter(m), case.size, round(height, 2),
                                       fps=fps, focal_px=case.focal, track_frames=20)  # fmt: skip
            head = f"{seed:4d} {share:4.2f} {d:4.2f} | "
            if res.camera is None:
                print(head + f"refused: {res.refusal}", flush=True)
                all_ok &= share > 0.33  # refusing more than a third is what it should do
                continue
            ok, errors = cut_errors(res, cam)
            all_ok &= ok
            print(head + errors + f"{'yes' if ok else 'NO':>3}", flush=True)
    return all_ok


def cut_errors(res: WalkerCalibration, cam: Camera) -> tuple[bool, str]:
    """Whether a feet-cut walk's calibration meets the targets (height 3 cm, tilt and roll 1
    degree) against the true ``cam``, and its errors and sigmas as a table row's columns."""
    tilt, roll = pose_angles(cam)
    eh = 100 * (res.height_m - cam.center[2])
    et, er = res.pitch_deg - tilt, res.roll_deg - roll
    ok = abs(eh) <= 3 and abs(et) <= 1 and abs(er) <= 1
    return ok, (f"{eh:+8.1f} {et:+8.2f} {er:+8.2f} | {100 * res.sigma['height_m']:7.1f} "
                f"{res.sigma['pitch_deg']:7.2f} {res.sigma['roll_deg']:7.2f} ")  # fmt: skip


def camera_alignment(est: Camera, true: Camera):
    """Points (N, 3) of ``est``'s world into ``true``'s: the rotation about the vertical and the
    horizontal shift that put ``est``'s centre and viewing direction onto ``true``'s."""

    def heading(cam: Camera) -> float:
        z = cam.R[2]  # the optical axis in the world
        return float(np.arctan2(z[1], z[0]))

    a = heading(true) - heading(est)
    c, s = np.cos(a), np.sin(a)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    shift = true.center - rz @ est.center
    shift[2] = 0.0  # the floor is z = 0 in both

    def to_scene(points: np.ndarray) -> np.ndarray:
        return points @ rz.T + shift

    return to_scene


def model_numbers(seed: int) -> None:
    """The walker model's constants: the head top's height and the lowest point's near edge."""
    from gaitwatch.tracker.walker_calibration import ends_along, silhouette_outlines

    for walk_deg in (0.0, 30.0, 60.0):
        case = Case(1.3, 5.0, 0.0, 550.0, walk_deg, True, 0.0)
        scene, cam, _, _ = render(case, 5.0, 20.0, seed)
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
    ap.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        default=[0],
        help="case i renders with seed + i; 0, 10 and 20 were tuned on",
    )
    ap.add_argument("--body", nargs="+", default=["default"], choices=BODIES)
    ap.add_argument(
        "--give-focal",
        action="store_true",
        help="give every case its focal length (the pose alone, on the oblique walks too)",
    )
    ap.add_argument(
        "--trial",
        help="a motion-capture trial in ../shared/data/mocap instead of the normative walk",
    )
    ap.add_argument(
        "--analyze",
        action="store_true",
        help="joint error of tracking with the walker calibration against the true",
    )
    ap.add_argument("--trials", nargs="+", default=["normative"], help="with --analyze")
    ap.add_argument(
        "--variants",
        nargs="+",
        default=["exact"],
        help="with --analyze (evaluate.py's: exact, heavy-exact, thin-exact, stooped-exact)",
    )
    ap.add_argument("--height-error-cm", type=float, default=2.0, help="with --analyze")
    ap.add_argument(
        "--give-dist",
        action="store_true",
        help="with --analyze: give the walker calibration the lens's true distortion too",
    )
    ap.add_argument(
        "--true-masks", action="store_true", help="the renderer's masks, no segmentation"
    )
    ap.add_argument(
        "--segmentation",
        choices=SEGMENTATIONS,
        default="product",
        help="product: as calibrate walker / analyze segment (default); lead-in: the old way",
    )
    ap.add_argument(
        "--cut",
        action="store_true",
        help="bottom-cut views (CUT_CASES), calibrated by the body model (tracker/walker_cut.py)",
    )
    ap.add_argument(
        "--assume-focal",
        action="store_true",
        help="with --cut: no focal length given (the phone's default is assumed)",
    )
    ap.add_argument(
        "--level-cuts",
        type=float,
        nargs="+",
        help="shares of the walker below the edge of a level phone (`evaluate_level_cuts`)",
    )
    ap.add_argument("--model", action="store_true", help="print the walker model's constants")
    ap.add_argument("--only", type=int, nargs="*", help="case numbers to run")
    args = ap.parse_args(argv)
    if args.model:
        model_numbers(args.seeds[0])
        return 0
    if args.analyze:
        ok = analyze_compare(
            args.trials, args.variants, args.seeds, args.height_error_cm, args.give_dist
        )
        return 0 if ok else 1
    if args.level_cuts:
        ok = evaluate_level_cuts(args.level_cuts, args.seconds, args.fps, args.seeds)
        return 0 if ok else 1
    if args.cut:
        cut = CUT_CASES if not args.only else tuple(CUT_CASES[i] for i in args.only)
        return 0 if evaluate_cut(cut, args.seconds, args.fps, args.seeds, args.assume_focal) else 1
    cases = CASES if not args.only else tuple(CASES[i] for i in args.only)
    if args.give_focal:
        cases = tuple(replace(c, focal_given=True) for c in cases)
    ok = evaluate(cases, args.seconds, args.fps, args.seeds, args.true_masks, args.body,
                  args.trial, args.segmentation)  # fmt: skip
    return 0 if ok else 1


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests.utils
    sys.path.insert(0, str(Path(__file__).resolve().parent))  # evaluate.py, the harness
    sys.exit(main())
