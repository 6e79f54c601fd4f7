"""`gaitwatch calibrate`: print a board, then intrinsics, floor pose and a check of one camera."""

from __future__ import annotations

import argparse
import logging
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from gaitwatch.daemon.calibrate import calibfile, check, floor, intrinsics, walker
from gaitwatch.daemon.calibrate.board import (
    A4_MM,
    BoardDetector,
    BoardError,
    BoardSpec,
    page_mm,
    parse_board,
    parse_squares,
    write_board,
)
from gaitwatch.daemon.calibrate.frames import FrameSource, SourceError, auto_step
from gaitwatch.tracker.camera import Camera
from gaitwatch.tracker.floor_level import TILT_WARN_DEG

logger = logging.getLogger(__name__)

HELP = "calibrate a camera: ChArUco board, intrinsics, floor pose, check; or from a walker"

EXIT_ERROR = 1
EXIT_REFUSED = 3

EPILOG = """\
steps:
  1. gaitwatch calibrate board --out board.pdf          print it at 100 %, measure a square
  2. gaitwatch calibrate intrinsics 0 --out calib.toml --name hallway
                                                        wave the board in front of camera 0
  3. gaitwatch calibrate floor 0 --calib calib.toml --board 7x5:80:60
                                                        board flat on the floor (a larger one)
  4. gaitwatch calibrate check --calib calib.toml walk.mp4 --expect-height 1.72

no board: gaitwatch calibrate walker walk.mp4 --height 1.72 [--focal PX | --hfov DEG]
              --out calib.toml
  floor pose (and focal length) from a person of known height walking through the view

SOURCE is a video file, a camera index (0), a device (/dev/video0) or an
rtsp:// / http:// URL; frames are used in memory only, never written.
Exit status: 0 done, 1 bad input, 3 refused or doubtful (the message says why).
"""


def _board_options() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(add_help=False)
    g = p.add_argument_group("board (must match the printed board)")
    g.add_argument(
        "--board",
        metavar="SPEC",
        help="compact form ACROSSxDOWN:SQUARE_MM:MARKER_MM[:DICT][:legacy], as `board` prints "
        "it (default 7x5:40:30:DICT_5X5_100); the options below override its parts",
    )
    g.add_argument("--squares", metavar="AxD", help="squares across x down (default 7x5)")
    g.add_argument("--square-mm", type=float, help="side of a square, millimetres (default 40)")
    g.add_argument("--marker-mm", type=float, help="side of a marker, millimetres (default 30)")
    g.add_argument("--dict", dest="dictionary", help="ArUco dictionary (default DICT_5X5_100)")
    g.add_argument(
        "--legacy",
        action="store_true",
        default=None,
        help="board from OpenCV < 4.6 or calib.io (matters for an even number of rows)",
    )
    return p


def board_spec(args: argparse.Namespace) -> BoardSpec:
    """The board from ``--board`` and the single options."""
    spec = parse_board(args.board) if args.board else BoardSpec()
    changes: dict[str, object] = {}
    if args.squares:
        changes["squares"] = parse_squares(args.squares)
    if args.square_mm is not None:
        changes["square_m"] = args.square_mm / 1000.0
    if args.marker_mm is not None:
        changes["marker_m"] = args.marker_mm / 1000.0
    if args.dictionary:
        changes["dictionary"] = args.dictionary.upper()
    if args.legacy:
        changes["legacy"] = True
    if changes and not args.board and "square_m" in changes and "marker_m" not in changes:
        changes["marker_m"] = 0.75 * float(changes["square_m"])  # type: ignore[arg-type]
    return replace(spec, **changes) if changes else spec


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The four steps as sub-commands."""
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = EPILOG
    sub = parser.add_subparsers(dest="step", metavar="STEP", required=True)
    board = _board_options()

    p = sub.add_parser("board", parents=[board], help="write a printable board (PDF or PNG)")
    p.add_argument("--out", required=True, type=Path, help="board.pdf (A4) or board.png")
    p.add_argument("--dpi", type=float, default=300.0, help="image resolution (default 300)")
    p.add_argument(
        "--tile", action="store_true", help="PDF: a board larger than A4 on A4 sheets to tape"
    )
    p.set_defaults(_step=_run_board)

    p = sub.add_parser(
        "intrinsics", parents=[board], help="focal length, centre, distortion from a waved board"
    )
    p.add_argument("source", metavar="SOURCE", help="video file, camera index, device or URL")
    p.add_argument(
        "--out", required=True, type=Path, help="calibration TOML (updated if it exists)"
    )
    p.add_argument("--name", help="camera name, such as hallway (default: kept, or the table)")
    p.add_argument("--table", help="table to write (default: the one named --name, or a new cam_N)")
    p.add_argument("--max-error", type=float, default=1.0, help="refuse above this RMS px (1.0)")
    p.add_argument("--min-views", type=int, default=8, help="distinct views needed (default 8)")
    p.add_argument("--seconds", type=float, default=90.0, help="live source: look this long (90)")
    p.add_argument("--every", type=int, help="look at every N-th frame (default: 5 per second)")
    p.add_argument("--k3", action="store_true", help="also fit k3 (wide-angle lenses)")
    p.set_defaults(_step=_run_intrinsics)

    p = sub.add_parser("floor", parents=[board], help="world frame from a board flat on the floor")
    p.add_argument("source", metavar="SOURCE", help="video file, camera index, device or URL")
    p.add_argument("--calib", required=True, type=Path, help="calibration TOML with intrinsics")
    p.add_argument("--table", help="camera table (default: the first)")
    p.add_argument("--seconds", type=float, default=10.0, help="live source: look this long (10)")
    p.add_argument("--frames", type=int, default=30, help="board detections to average (30)")
    p.set_defaults(_step=_run_floor)

    p = sub.add_parser("check", help="camera height, tilt, field of view; a walker's height")
    p.add_argument("video", metavar="VIDEO", nargs="?", help="a person walking through (optional)")
    p.add_argument("--calib", required=True, type=Path, help="calibration TOML")
    p.add_argument("--table", help="camera table (default: all; with VIDEO: the first)")
    p.add_argument("--expect-height", type=float, metavar="M", help="the walker's real height")
    p.add_argument("--tolerance", type=float, default=0.05, help="allowed height error (0.05 m)")
    p.add_argument("--seconds", type=float, default=60.0, help="live source: look this long (60)")
    p.set_defaults(_step=_run_check)

    p = sub.add_parser(
        "walker", help="floor pose (and focal length) from a person of known height walking by"
    )
    p.add_argument("video", metavar="VIDEO", help="a video file of one person walking through")
    p.add_argument(
        "--height", required=True, type=float, metavar="M", help="their standing height, m"
    )
    lens = p.add_mutually_exclusive_group()
    lens.add_argument("--focal", type=float, metavar="PX", help="known focal length, pixels")
    lens.add_argument("--hfov", type=float, metavar="DEG", help="known horizontal field of view")
    p.add_argument("--background", type=Path, metavar="IMG", help="image of the empty scene")
    p.add_argument(
        "--distortions",
        "--dist",
        nargs="+",
        metavar="K",
        help="the lens's known distortion, k1 [k2 [p1 p2 [k3]]] in OpenCV's order as in the "
        "calibration TOML (from `calibrate intrinsics`), e.g. --distortions -0.12 0.03; it is "
        "written into the calibration. Default: none",
    )
    p.add_argument("--out", required=True, type=Path, help="calibration TOML to write")
    p.add_argument("--name", help="camera name (default: the video's name)")
    p.set_defaults(_step=_run_walker)

    p = sub.add_parser("convert", help="another tool's calibration (Qualisys .qca.txt) to TOML")
    p.add_argument("input", metavar="IN", type=Path, help="Pose2Sim TOML or Qualisys .qca.txt")
    p.add_argument("--out", required=True, type=Path, help="calibration TOML to write")
    p.add_argument("--binning", type=int, default=1, help="Qualisys pixel binning (default 1)")
    p.add_argument("--video", nargs="*", default=[], help="videos, in camera order, to check sizes")
    p.set_defaults(_step=_run_convert)


def run(args: argparse.Namespace) -> int:
    """Run one step; errors become one line on stderr and a non-zero status."""
    try:
        return int(args._step(args))
    except intrinsics.CalibrationRefused as exc:
        print(f"gaitwatch calibrate {args.step}: refused: {exc}", file=sys.stderr)
        return EXIT_REFUSED
    except (BoardError, SourceError, calibfile.CalibFileError, ValueError, OSError) as exc:
        print(f"gaitwatch calibrate {args.step}: {exc}", file=sys.stderr)
        return EXIT_ERROR


def _run_convert(args: argparse.Namespace) -> int:
    from gaitwatch.daemon.calibrate.formats import convert_file

    for line in convert_file(args.input, args.out, args.binning, args.video):
        print(line)
    return 0


def _run_board(args: argparse.Namespace) -> int:
    spec = board_spec(args)
    px, dpi, pages = write_board(spec, args.out, args.dpi, tile=args.tile)
    w, h = (v * 1000 for v in spec.size_m)
    if args.out.suffix.lower() != ".pdf":
        kind = "PNG with its DPI set"
    elif args.tile:
        kind = f"PDF, {pages} A4 sheets to trim and tape together"
    else:
        pw, ph = page_mm((w, h))
        kind = f"PDF, page {pw:g} x {ph:g} mm" + (" = A4" if {pw, ph} == set(A4_MM) else "")
    print(
        f"wrote {args.out} ({kind}): {spec.squares[0]}x{spec.squares[1]} squares, "
        f"{w:g} x {h:g} mm, {px} px per square at {dpi:.1f} dpi"
    )
    if args.out.suffix.lower() == ".pdf" and not args.tile and "A4" not in kind:
        print("the board is larger than A4: have it printed at that size, or add --tile")
    print(
        f"print at 100 % (no 'fit to page'), check that a square measures "
        f"{spec.square_m * 1000:g} mm, and give the other steps: --board {spec.text}"
    )
    print(
        "floor origin: the outer corner at the bottom left of the print; x along the bottom "
        "edge, y up the left edge, z up"
    )
    return 0


def _run_intrinsics(args: argparse.Namespace) -> int:
    spec = board_spec(args)
    settings = intrinsics.Settings(min_views=args.min_views, max_rms_px=args.max_error, k3=args.k3)
    existing: list[Camera] = []
    if args.out.exists():
        existing = calibfile.load(args.out)
    table = args.table
    if table is None:
        named = [c for c in existing if args.name and c.name == args.name]
        table = named[0].table if named else calibfile.next_table(existing)
    old = next((c for c in existing if c.table == table), None)
    detector = BoardDetector(spec)
    with FrameSource(args.source) as src:
        step = args.every or auto_step(src.info, 5.0)
        frames = src.frames(step=step, max_seconds=args.seconds if src.info.live else None)
        if src.info.live:
            print(
                f"looking at {args.source} for {args.seconds:g} s: move the board slowly "
                f"through the whole image, near and far, tilted",
                file=sys.stderr,
            )
        live = src.info.live

        def progress(frames_seen: int, n_views: int, distinct: int) -> None:
            if live:
                print(
                    f"  {frames_seen} frames: board in {n_views}, {distinct} distinct views "
                    f"(enough at {settings.max_views})",
                    file=sys.stderr,
                )

        views, size, n = intrinsics.collect_views(
            frames,
            detector,
            settings,
            progress=progress,
            stop_at_distinct=settings.max_views if live else None,
        )
    if size is None or not views:
        raise intrinsics.CalibrationRefused(
            f"the board ({spec.text}) was not found in any of {n} frames looked at. Check that "
            f"the board options match the printed board, light the board evenly and hold it "
            f"closer (it should fill a third of the image)."
        )
    res = intrinsics.calibrate(views, detector, size, settings)
    name = args.name or (old.name if old else table)
    zero = np.zeros(3)
    rvec, tvec = (old.rvec, old.tvec) if old is not None else (zero, zero)
    cam = Camera(name, size, res.K, res.dist, rvec, tvec, table)
    calibfile.save(args.out, calibfile.upsert(existing, cam))
    K, d = res.K, res.dist
    print(
        f"{name} [{table}]: {size[0]}x{size[1]}, {len(res.used)} distinct views used "
        f"({len(views)} frames with the board, {n} looked at"
        + (f", {len(res.rejected)} dropped as not fitting" if res.rejected else "")
        + ")"
    )
    print(
        f"  focal length     fx {K[0, 0]:.2f} px  fy {K[1, 1]:.2f} px  "
        f"(+- {res.std[0]:.2f}, {res.std[1]:.2f})"
    )
    print(
        f"  principal point  cx {K[0, 2]:.2f} px  cy {K[1, 2]:.2f} px  "
        f"(+- {res.std[2]:.2f}, {res.std[3]:.2f})"
    )
    print(
        "  distortion       "
        + "  ".join(f"{k} {v:.4f}" for k, v in zip(("k1", "k2", "p1", "p2", "k3"), d, strict=False))
    )
    print(
        f"  reprojection     {res.rms_px:.3f} px RMS (worst view "
        f"{res.view_errors_px.max():.3f} px); board seen over {100 * res.coverage:.0f} % "
        f"of the image"
    )
    if old is not None and calibfile.has_floor_pose(old):
        print(
            f"kept the floor pose of [{table}]; it was measured with the old intrinsics, "
            f"so re-run `gaitwatch calibrate floor`"
        )
        print(f"wrote {args.out} [{table}]")
    else:
        print(
            f"wrote {args.out} [{table}]; next: `gaitwatch calibrate floor SOURCE "
            f"--calib {args.out} --table {table}`"
        )
    return 0


def _run_floor(args: argparse.Namespace) -> int:
    spec = board_spec(args)
    cameras = calibfile.load(args.calib)
    cam = calibfile.pick(cameras, args.table, args.calib)
    detector = BoardDetector(spec)
    with FrameSource(args.source) as src:
        frames = src.frames(step=1, max_seconds=args.seconds if src.info.live else None)
        dets, size, n = floor.collect_detections(frames, detector, args.frames)
    if size is not None and size != cam.size:
        raise ValueError(
            f"{args.source}: frames are {size[0]}x{size[1]} but [{cam.table}] was calibrated "
            f"at {cam.size[0]}x{cam.size[1]}; use the same camera resolution"
        )
    pose = floor.floor_pose(dets, detector, cam.K, cam.dist)
    new = Camera(cam.name, cam.size, cam.K, cam.dist, pose.rvec, pose.tvec, cam.table)
    calibfile.save(args.calib, calibfile.upsert(cameras, new))
    s = check.summarize(new)
    print(
        f"{cam.name} [{cam.table}]: board found in {pose.n_frames} of {n} frames, "
        f"{pose.n_corners} corners, reprojection {pose.rms_px:.2f} px RMS"
    )
    c = pose.centre
    print(
        f"  camera at x {c[0]:.3f}  y {c[1]:.3f}  height {c[2]:.3f} m, looking "
        f"{s.tilt_deg:.1f} degrees down"
    )
    for w in check.summary_warnings(s):
        print(f"  warning: {w}")
    print(f"wrote rotation and translation of [{cam.table}] to {args.calib}")
    return 0


def _print_summary(cam: Camera) -> list[str]:
    s = check.summarize(cam)
    print(f"{cam.name} [{cam.table}] {cam.size[0]}x{cam.size[1]}")
    if not s.extrinsics_missing:
        print(f"  height above floor  {s.height_m:.3f} m")
        print(f"  tilt                {s.tilt_deg:.1f} degrees down, roll {s.roll_deg + 0.0:.1f}")
        if s.axis_floor_m is not None:
            print(f"  image centre meets the floor {s.axis_floor_m:.2f} m away")
    print(f"  field of view       {s.hfov_deg:.1f} x {s.vfov_deg:.1f} degrees (h x v)")
    warnings = check.summary_warnings(s)
    for w in warnings:
        print(f"  warning: {w}")
    return warnings


def _run_check(args: argparse.Namespace) -> int:
    cameras = calibfile.load(args.calib)
    chosen = (
        [calibfile.pick(cameras, args.table, args.calib)] if (args.table or args.video) else cameras
    )
    doubts = []
    for cam in chosen:
        doubts += _print_summary(cam)
    if args.video is None:
        return EXIT_REFUSED if doubts else 0
    cam = chosen[0]
    if not calibfile.has_floor_pose(cam):
        raise intrinsics.CalibrationRefused(
            f"[{cam.table}] has no floor pose, so no height can be measured: run "
            f"`gaitwatch calibrate floor` first"
        )
    with FrameSource(args.video) as src:
        w, h = src.info.size
        if (w, h) != cam.size:
            f = w / cam.size[0]
            if w <= 0 or abs(h - cam.size[1] * f) > 1.0:
                raise ValueError(
                    f"{args.video}: frames are {w}x{h}, calibration [{cam.table}] is "
                    f"{cam.size[0]}x{cam.size[1]} (another aspect ratio)"
                )
            cam = cam.scaled(f)
        step = auto_step(src.info, 10.0)
        frames = src.frames(step=step, max_seconds=args.seconds if src.info.live else None)
        floor = check.FloorLine(cam, args.expect_height)
        meas = check.measure_height(cam, floor.watch(check.person_masks(frames)))
    if meas.median_m is None:
        raise intrinsics.CalibrationRefused(
            f"{args.video}: no whole person was found (head to feet inside the image). Start "
            f"the video on the empty room, then walk through the view."
        )
    print(
        f"  walker's height     {meas.median_m:.3f} m (quartiles {meas.q25_m:.3f}-"
        f"{meas.q75_m:.3f}, {meas.n_frames} frames)"
    )
    if args.expect_height is not None:
        _print_floor_line(floor, len(cameras))
        err = meas.median_m - args.expect_height
        if abs(err) > args.tolerance:
            print(
                f"  warning: measured {meas.median_m:.2f} m but the person is "
                f"{args.expect_height:.2f} m ({err:+.2f} m): the calibration is probably "
                f"wrong (board size? floor pose? intrinsics of another resolution?)"
            )
            return EXIT_REFUSED
        print(f"  matches the expected {args.expect_height:.2f} m ({err:+.3f} m)")
    return EXIT_REFUSED if doubts else 0


def _print_floor_line(floor: check.FloorLine, n_cameras: int) -> None:
    """Where the walker's feet meet the floor against where the calibration puts it."""
    level = floor.result()
    if level is None:
        print("  floor line          too few whole frames of the walker to tell")
        return
    rows, degrees, n = level
    print(
        f"  floor line          the feet meet the floor {abs(rows):.1f} rows "
        f"{'below' if rows >= 0 else 'above'} where the calibration puts it "
        f"({degrees:+.2f} degrees of tilt, {n} frames)"
    )
    if abs(degrees) > TILT_WARN_DEG:
        alone = "this camera alone is levelled by the tracker, but " if n_cameras == 1 else ""
        print(
            f"  warning: {alone}a tilt error over {TILT_WARN_DEG} degrees sets "
            f"depths and step widths off: re-run `gaitwatch calibrate floor` with the board "
            f"flat on the floor"
        )


def _run_walker(args: argparse.Namespace) -> int:
    if not 0.5 <= args.height <= 2.5:
        raise ValueError(f"--height {args.height}: expected the walker's height in metres, 0.5-2.5")
    dist = walker.parse_distortions(args.distortions) if args.distortions else None
    background = walker.read_background(args.background) if args.background else None
    cameras, report = walker.calibrate_from_video(
        args.video, args.height, args.focal, args.hfov, background=background, name=args.name,
        dist=dist,
    )  # fmt: skip
    comments = [
        f"calibrated from a walker of {args.height:.2f} m in {args.video} "
        f"(gaitwatch calibrate walker)",
        report.text,
    ]
    calibfile.save(args.out, cameras, comments=comments, meta=walker.metadata(report, args.height))
    print(report.text)
    s = check.summarize(cameras[0])
    for w in check.summary_warnings(s):
        print(f"  warning: {w}")
    print(f"wrote {args.out} [{cameras[0].table}] (world: floor z = 0, z up, x along the walk)")
    return 0
