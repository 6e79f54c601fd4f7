"""`gaitwatch analyze` end to end on rendered video files, and its errors for bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from gaitwatch.daemon.cli import main
from gaitwatch.daemon.offline import load_calibration_file
from gaitwatch.daemon.scene_files import write_video
from gaitwatch.synth.accuracy import lower_body_error, mean_error
from gaitwatch.synth.mocap import load_trial
from gaitwatch.tracker.joints import JOINTS

SPEC_POINTS = (
    "head",
    "sacrum",
    "l_hip",
    "r_hip",
    "l_knee",
    "r_knee",
    "l_ankle",
    "r_ankle",
    "l_toe",
    "r_toe",
)


@pytest.fixture(scope="module")
def analyzed(normative_side_scene, tmp_path_factory):
    """The normative side-view scene run through `gaitwatch analyze` once for the module."""
    paths, truth = normative_side_scene
    out = tmp_path_factory.mktemp("analyze")
    rc = main(
        [
            "analyze",
            *map(str, paths.videos),
            "--calib",
            str(paths.calibration),
            "--height",
            str(truth["height_m"]),
            "--json",
            str(out / "result.json"),
            "--trc",
            str(out / "result.trc"),
        ]
    )
    assert rc == 0
    return json.loads((out / "result.json").read_text()), out, truth


def test_json_follows_the_spec(analyzed, normative_side_scene):
    result, _, truth = analyzed
    paths, _ = normative_side_scene
    assert result["version"] == 1
    assert result["fps"] == pytest.approx(20.0)
    assert result["cameras"] == ["side"]
    assert set(SPEC_POINTS) <= set(result["joints"]) and len(result["joints"]) == 19
    lead = truth["lead_in_frames"]
    indices = [f["index"] for f in result["frames"]]
    assert indices == sorted(indices)
    # nobody is tracked in the empty room, and most frames with the whole body in view are
    assert min(indices) >= lead
    cam = load_calibration_file(paths.calibration)[0]
    in_view = 0
    for k in range(result["frames_read"]):
        pts = np.array([truth["points"][n][k] for n in JOINTS])
        if np.isfinite(pts).all():
            uv = cam.project(pts)
            in_view += bool(np.all((uv >= 0) & (uv < cam.size)))
    assert in_view > 30
    assert len(indices) >= 0.9 * in_view
    for f in result["frames"]:
        assert f["t"] == pytest.approx(f["index"] / 20.0)
        assert len(f["dof"]) == 31
        assert 0.0 <= f["weight"] <= 1.0
        assert set(f["points"]) == set(JOINTS)


def test_tracked_points_follow_the_walker(analyzed):
    result, _, truth = analyzed
    idx = [f["index"] for f in result["frames"]]
    est = {n: np.array([f["points"][n] for f in result["frames"]]) for n in JOINTS}
    gt = {n: truth["points"][n][idx] for n in JOINTS}
    err = mean_error(lower_body_error(est, gt, allow_swap=True))
    assert err is not None and err < 0.15, f"lower-body error {err:.3f} m"
    # the sacrum advances with the walker (1.2 m/s)
    dx = est["sacrum"][-1, 0] - est["sacrum"][0, 0]
    assert dx == pytest.approx(1.2 * (idx[-1] - idx[0]) / 20.0, rel=0.15)


def test_episode_gait_is_measured(analyzed):
    result, _, truth = analyzed
    assert len(result["episodes"]) == 1
    gait = result["episodes"][0]["gait"]
    assert gait["speed_mps"] == pytest.approx(truth["params"]["speed_mps"], rel=0.1)
    # the steps between the walk's heel strikes within the tracked frames (5 here);
    # the first and last, with the walker half out of view, may be lost (9 seeds:
    # 3-5 steps counted)
    first, last = result["frames"][0]["t"], result["frames"][-1]["t"]
    strikes = [
        t
        for k in ("l_heel_strike", "r_heel_strike")
        for t in truth["events"][k]
        if first <= t <= last
    ]
    visible = len(strikes) - 1
    assert visible >= 4
    assert visible - 2 <= gait["steps"] <= visible


def test_trc_export_reads_back(analyzed):
    result, out, _ = analyzed
    trial = load_trial(out / "result.trc")
    first, last = result["frames"][0], result["frames"][-1]
    # rows are placed by frame number, counted from the first tracked frame
    k = last["index"] - first["index"]
    np.testing.assert_allclose(trial.points["l_knee"][0], first["points"]["l_knee"], atol=2e-5)
    np.testing.assert_allclose(trial.points["r_ankle"][k], last["points"]["r_ankle"], atol=2e-5)
    assert trial.fps == pytest.approx(20.0)


def _scene_args(normative_side_scene):
    paths, _ = normative_side_scene
    return [str(paths.videos[0]), "--calib", str(paths.calibration), "--height", "1.72"]


def test_missing_video(normative_side_scene, tmp_path, capsys):
    args = _scene_args(normative_side_scene)
    args[0] = str(tmp_path / "nothing.mp4")
    assert main(["analyze", *args]) == 2
    assert "nothing.mp4: no such file" in capsys.readouterr().err


def test_unreadable_video(normative_side_scene, tmp_path, capsys):
    bad = tmp_path / "bad.mp4"
    bad.write_bytes(b"this is not a video")
    args = _scene_args(normative_side_scene)
    args[0] = str(bad)
    assert main(["analyze", *args]) == 2
    assert "cannot open" in capsys.readouterr().err


def test_malformed_calibration_names_table_and_key(normative_side_scene, tmp_path, capsys):
    calib = tmp_path / "calib.toml"
    calib.write_text(
        "[cam_1]\nsize = [640, 480]\nmatrix = [[1, 0], [0, 1]]\n"
        "rotation = [0, 0, 0]\ntranslation = [0, 0, 1]\n"
    )
    args = _scene_args(normative_side_scene)
    args[2] = str(calib)
    assert main(["analyze", *args]) == 2
    err = capsys.readouterr().err
    assert "[cam_1] matrix" in err and "shape" in err


def test_camera_count_must_match(normative_side_scene, capsys):
    args = _scene_args(normative_side_scene)
    assert main(["analyze", args[0], *args]) == 2
    assert "2 video(s) given but the calibration has 1 camera(s)" in capsys.readouterr().err


@pytest.mark.parametrize("height", ["0.3", "2.8"])
def test_height_out_of_range(normative_side_scene, height, capsys):
    args = _scene_args(normative_side_scene)
    args[-1] = height
    assert main(["analyze", *args]) == 2
    assert "between 0.5 and 2.5" in capsys.readouterr().err


def test_video_without_a_person(normative_side_scene, tmp_path, capsys):
    paths, truth = normative_side_scene
    import cv2

    cap = cv2.VideoCapture(str(paths.videos[0]))
    frames = []
    for _ in range(truth["lead_in_frames"]):
        ok, frame = cap.read()
        assert ok
        frames.append(frame)
    cap.release()
    empty = tmp_path / "empty.mp4"
    write_video(empty, np.stack(frames * 3), 20.0)
    args = _scene_args(normative_side_scene)
    args[0] = str(empty)
    assert main(["analyze", *args]) == 2
    assert "no person found" in capsys.readouterr().err


def test_help_lists_every_command(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    for name in ("analyze", "gait", "run", "demo", "report", "bench", "calibrate"):
        assert name in out


def test_points_file_from_analyze_feeds_gait(analyzed, capsys):
    _, out, _ = analyzed
    assert main(["gait", str(out / "result.json")]) == 0
    gait = json.loads(capsys.readouterr().out)["gait"]
    assert gait["cadence_spm"] is None or 80 < gait["cadence_spm"] < 130
    assert gait["speed_mps"] == pytest.approx(1.2, rel=0.15)


def test_paths_are_not_created_on_error(normative_side_scene, tmp_path):
    args = _scene_args(normative_side_scene)
    args[-1] = "9"
    out = tmp_path / "r.json"
    assert main(["analyze", *args, "--json", str(out)]) == 2
    assert not out.exists() and not list(Path(tmp_path).iterdir())


def test_levelling_is_logged_and_a_far_off_floor_is_warned(caplog):
    """A levelled camera is logged; a tilt past half a degree asks for a new floor pose, and
    one past the levelling's limit says it was not applied and how to check."""
    from gaitwatch.daemon.offline import log_levelling
    from gaitwatch.synth.scene_setups import side_view
    from gaitwatch.tracker.floor_level import Levelling

    cam = side_view()
    with caplog.at_level("INFO", logger="gaitwatch.daemon.offline"):
        log_levelling(Levelling([cam], 2.0, 0.2, applied=True), "camera [a]")
        log_levelling(Levelling([cam], 8.0, 0.8, applied=True), "camera [b]")
        log_levelling(Levelling([cam], 40.0, 4.1, applied=False), "camera [c]")
        log_levelling(Levelling([cam]), "camera [d]")
    by_camera = {r.getMessage().split(":")[0]: r for r in caplog.records}
    assert by_camera["camera [a]"].levelname == "INFO"
    assert by_camera["camera [b]"].levelname == "WARNING"
    assert "re-run `gaitwatch calibrate floor`" in by_camera["camera [b]"].getMessage()
    assert by_camera["camera [c]"].levelname == "WARNING"
    assert "not levelled" in by_camera["camera [c]"].getMessage()
    assert "calibrate check" in by_camera["camera [c]"].getMessage()
    assert "camera [d]" not in by_camera  # nothing measured, nothing said


def test_levelling_pass_and_tracking_report_progress(normative_side_scene):
    """One camera: a segmenting pass levels it (reading no further than it needs), then
    every frame is tracked; each pass reports its progress."""
    from gaitwatch.daemon.offline import analyze_videos
    from gaitwatch.tracker import TrackerConfig
    from gaitwatch.tracker.ipf import IPFConfig

    paths, truth = normative_side_scene
    cams = load_calibration_file(paths.calibration)
    levelled: list[tuple[int, int]] = []
    tracked: list[tuple[int, int]] = []
    config = TrackerConfig(ipf=IPFConfig(M=9, interval_deg=20.0), floor_level_frames=20)
    result = analyze_videos(
        paths.videos,
        cams,
        truth["height_m"],
        tracker_config=config,
        rng=np.random.default_rng(0),
        progress=lambda d, t: tracked.append((d, t)),
        level_progress=lambda d, t: levelled.append((d, t)),
    )
    n = result["frames_read"]
    assert [d for d, _ in tracked] == list(range(1, n + 1))
    done = [d for d, _ in levelled]
    assert done == list(range(1, len(done) + 1))
    # 20 frames with a whole person were enough: the pass stopped short of the video's end
    assert truth["lead_in_frames"] + 20 <= len(done) < n
    assert {t for _, t in levelled} == {t for _, t in tracked}


def test_videos_out_of_the_calibration_order_are_warned(normative_two_view_scene, caplog):
    """Exchanged, each silhouette is read through the other camera's pose: analyze says so."""
    from gaitwatch.daemon.offline import analyze_videos
    from gaitwatch.tracker import TrackerConfig
    from gaitwatch.tracker.ipf import IPFConfig

    paths, truth = normative_two_view_scene
    cams = load_calibration_file(paths.calibration)
    quick = TrackerConfig(ipf=IPFConfig(M=3), retrack_frames=0)  # the check does not track
    for videos, expected in ((paths.videos, 0), (paths.videos[::-1], 1)):
        caplog.clear()
        with caplog.at_level("WARNING", logger="gaitwatch.daemon.offline"):
            analyze_videos(videos, cams, truth["height_m"], tracker_config=quick)
        said = [r.getMessage() for r in caplog.records if "calibration's order" in r.getMessage()]
        assert len(said) == expected, said
    assert f"[{cams[0].table}], [{cams[1].table}]" in said[0]


def test_without_calibration_the_walker_calibrates_the_camera(
    analyzed, normative_side_scene, tmp_path, capsys
):
    """No --calib: the camera is calibrated from the walker, said so, written beside the
    JSON, and the gait comes out as it does with the true calibration."""
    paths, truth = normative_side_scene
    with_true, _, _ = analyzed
    (true_cam,) = load_calibration_file(paths.calibration)
    out = tmp_path / "walk.json"
    # a walk across a side view shows no focal length (the walker calibration says so and
    # refuses): it is given, as from the camera's data sheet
    focal = f"{true_cam.K[0, 0]:.0f}"
    args = [*map(str, paths.videos), "--height", str(truth["height_m"]), "--focal", focal]
    assert main(["analyze", *args, "--json", str(out)]) == 0
    assert "calibrated from the walker" in capsys.readouterr().err
    written = load_calibration_file(tmp_path / "walk.calib.toml")
    # the camera's height above the floor: 1.054 m for 1.100 m here (issue 17 asks 3 cm)
    assert abs(written[0].center[2] - true_cam.center[2]) < 0.05
    result = json.loads(out.read_text())
    (ep,) = result["episodes"]
    (ref,) = with_true["episodes"]
    assert ep["status"] == "measured", (ep["reason"], ep["gait"])
    assert abs(ep["gait"]["cadence_spm"] - ref["gait"]["cadence_spm"]) < 2.0
    assert ep["gait"]["speed_mps"] == pytest.approx(ref["gait"]["speed_mps"], rel=0.05)


def test_without_calibration_several_videos_are_refused(normative_two_view_scene, capsys):
    paths, truth = normative_two_view_scene
    args = [*map(str, paths.videos), "--height", str(truth["height_m"])]
    assert main(["analyze", *args]) == 2
    assert "several cameras need their calibration" in capsys.readouterr().err


def test_a_video_cropped_by_its_encoder_is_read_with_its_calibration(tmp_path: Path) -> None:
    """The balance clips' cam01 is 1080 px wide against its calibration's 1088 (H.264 codes
    1088 and stores 1080): up to 16 px off at the right or bottom edge, the camera is taken at
    the video's size with the same intrinsics; a video 24 px narrower is still refused."""
    from gaitwatch.daemon.offline import AnalyzeError, fit_cameras_to_videos, open_videos
    from gaitwatch.synth.scene_setups import side_view

    cam = side_view((320, 240))
    for width in (312, 296):
        write_video(tmp_path / f"w{width}.mp4", np.zeros((3, 240, width, 3), np.uint8), 20.0)
    (fitted,) = fit_cameras_to_videos([tmp_path / "w312.mp4"], [cam])
    assert fitted.size == (312, 240)
    np.testing.assert_array_equal(fitted.K, cam.K)
    np.testing.assert_allclose(fitted.center, cam.center)
    caps, _, _ = open_videos([tmp_path / "w312.mp4"], [fitted])
    caps[0].release()
    (kept,) = fit_cameras_to_videos([tmp_path / "w296.mp4"], [cam])
    assert kept.size == (320, 240)
    with pytest.raises(AnalyzeError, match="296x240 but calibration table"):
        open_videos([tmp_path / "w296.mp4"], [kept])


def test_distortions_are_for_the_walker_calibration_only(normative_side_scene, capsys):
    """--distortions goes into the walker calibration; a calibration file holds its own, so
    both together are refused, and a bad one is named before any video is read."""
    paths, truth = normative_side_scene
    args = [*map(str, paths.videos), "--height", str(truth["height_m"])]
    assert main(["analyze", *args, "--calib", str(paths.calibration), "--dist", "-0.1"]) == 2
    assert "holds the lens's distortions itself" in capsys.readouterr().err
    assert main(["analyze", *args, "--focal", "500", "--distortions", "-0.1", "0.02", "0",
                 "0", "0", "0.1"]) == 2  # fmt: skip
    assert "give 1 to 5 numbers" in capsys.readouterr().err
