"""Reading motion-capture trials into joint centres (real files from ../shared/data/mocap)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gaitwatch.synth.mocap import (
    MocapError,
    harrington_hip_centres,
    load_trial,
    points_from_analyze_json,
    read_force_plate_events,
)
from gaitwatch.tracker.joints import JOINTS

REPO_ROOT = Path(__file__).resolve().parents[2]
MOCAP = REPO_ROOT.parent / "shared" / "data" / "mocap"


def mocap_file(name: str) -> Path:
    path = MOCAP / name
    if not path.is_file():
        pytest.skip(f"shared mocap data not found at {path} (needs ../shared/data beside the repo)")
    return path


def _side_width(trial, joint: str) -> float:
    """Median left-right distance of a joint pair across the walking direction."""
    walk = np.nanmean(np.diff(trial.points["sacrum"], axis=0), axis=0)
    across = np.array([-walk[1], walk[0], 0.0]) / np.hypot(walk[0], walk[1])
    gap = trial.points[f"l_{joint}"] - trial.points[f"r_{joint}"]
    return float(abs(np.nanmedian(gap @ across)))


def _bone(trial, a: str, b: str) -> np.ndarray:
    return np.linalg.norm(trial.points[a] - trial.points[b], axis=1)


def test_harrington_on_a_symmetric_pelvis() -> None:
    # Pelvis facing +x, z up: ASIS 0.24 m apart, sacral marker 0.16 m behind.
    r_asis = np.array([[0.0, -0.12, 1.0]])
    l_asis = np.array([[0.0, 0.12, 1.0]])
    sacral = np.array([[-0.16, 0.0, 1.0]])
    r_hip, l_hip = harrington_hip_centres(r_asis, l_asis, sacral)
    pw, pd = 240.0, 160.0
    expect_x = (-0.24 * pd - 9.9) / 1000
    expect_z = 1.0 + (-0.30 * pw - 10.9) / 1000
    expect_y = (0.33 * pw + 7.3) / 1000
    np.testing.assert_allclose(r_hip[0], [expect_x, -expect_y, expect_z], atol=1e-12)
    np.testing.assert_allclose(l_hip[0], [expect_x, expect_y, expect_z], atol=1e-12)


def _write_trc(path: Path, names: list[str], data: np.ndarray, fps: float = 100.0) -> None:
    T = data.shape[0]
    head = [
        f"PathFileType\t4\t(X/Y/Z)\t{path.name}",
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
        f"{fps}\t{fps}\t{T}\t{len(names)}\tmm\t{fps}\t1\t{T}",
        "Frame#\tTime\t" + "\t\t\t".join(names),
        "\t\t" + "\t".join(f"X{i + 1}\tY{i + 1}\tZ{i + 1}" for i in range(len(names))),
        "",
    ]
    rows = [
        f"{t + 1}\t{t / fps:.5f}\t" + "\t".join(f"{v:.3f}" for v in data[t].ravel())
        for t in range(T)
    ]
    path.write_text("\n".join(head + rows) + "\n")


def test_trc_axes_units_and_epicondyle_midpoints(tmp_path: Path) -> None:
    # One standing frame in OpenSim axes (Y up, X forward, Z right), mm.
    markers = {
        "RASI": [0, 1000, 120], "LASI": [0, 1000, -120], "SACR": [-160, 1000, 0],
        "RKNE": [0, 500, 150], "RKNM": [0, 500, 50], "LKNE": [0, 500, -150], "LKNM": [0, 500, -50],
        "RANK": [0, 80, 140], "RMED": [0, 80, 70], "LANK": [0, 80, -140], "LMED": [0, 80, -70],
        "RHEE": [-60, 40, 100], "LHEE": [-60, 40, -100],
        "RTOE": [150, 30, 100], "LTOE": [150, 30, -100],
    }  # fmt: skip
    names = list(markers)
    data = np.array([[markers[n] for n in names]] * 5, dtype=float)
    path = tmp_path / "lab.trc"
    _write_trc(path, names, data)
    trial = load_trial(path)
    assert set(JOINTS) <= set(trial.points)
    assert trial.fps == 100.0 and trial.n_frames == 5
    # World: x forward, y = -Z (left), z = Y (up), metres.
    np.testing.assert_allclose(trial.points["r_knee"][0], [0.0, -0.10, 0.50])
    np.testing.assert_allclose(trial.points["l_ankle"][0], [0.0, 0.105, 0.08])
    np.testing.assert_allclose(trial.points["l_heel"][0], [-0.06, 0.10, 0.04])
    assert trial.points["l_hip"][0, 1] > 0 > trial.points["r_hip"][0, 1]
    np.testing.assert_allclose(
        trial.points["sacrum"], 0.5 * (trial.points["l_hip"] + trial.points["r_hip"])
    )
    assert np.isnan(trial.points["head"]).all()


def test_missing_marker_names_what_is_needed(tmp_path: Path) -> None:
    names = ["RASI", "LASI", "RKNE", "LKNE"]
    data = np.zeros((3, len(names), 3))
    path = tmp_path / "nosacrum.trc"
    _write_trc(path, names, data)
    with pytest.raises(MocapError, match=r"V\.Sacral"):
        load_trial(path)


def test_bad_files(tmp_path: Path) -> None:
    with pytest.raises(MocapError, match="no such file"):
        load_trial(tmp_path / "absent.trc")
    (tmp_path / "x.c3d").write_bytes(b"\x00\x01")
    with pytest.raises(MocapError, match="unknown format"):
        load_trial(tmp_path / "x.c3d")
    (tmp_path / "broken.trc").write_text("hello\n")
    with pytest.raises(MocapError, match="not a .trc"):
        load_trial(tmp_path / "broken.trc")
    (tmp_path / "broken.json").write_text("{")
    with pytest.raises(MocapError, match="not valid JSON"):
        load_trial(tmp_path / "broken.json")


def test_analyze_json_frames_by_index() -> None:
    doc = {
        "fps": 20.0,
        "frames": [
            {"index": 4, "t": 0.2, "weight": 0.5, "points": {"sacrum": [0, 0, 1]}},
            {"index": 6, "t": 0.3, "weight": 0.7, "points": {"sacrum": [0.1, 0, 1]}},
        ],
    }
    trial = points_from_analyze_json(doc)
    assert trial.n_frames == 3
    assert np.isnan(trial.points["sacrum"][1]).all()
    np.testing.assert_allclose(trial.points["sacrum"][2], [0.1, 0, 1])
    np.testing.assert_allclose(trial.weights, [0.5, np.nan, 0.7])
    for fr in doc["frames"]:
        del fr["weight"]
    assert points_from_analyze_json(doc).weights is None


@pytest.mark.shared_data
def test_gait2354_treadmill_with_static_calibration() -> None:
    trial = load_trial(mocap_file("subject01_walk1.trc"))
    assert trial.treadmill
    assert trial.fps == 60.0 and trial.n_frames == 151
    for j in (
        "l_hip",
        "r_hip",
        "l_knee",
        "r_knee",
        "l_ankle",
        "r_ankle",
        "l_heel",
        "r_toe",
        "head",
    ):
        assert np.isfinite(trial.points[j]).all(), j
    # Rigid segments: the CAST knee and ankle centres keep the shank length.
    shank = _bone(trial, "l_knee", "l_ankle")
    assert 0.35 < shank.mean() < 0.5 and shank.std() < 0.002
    thigh = _bone(trial, "l_hip", "l_knee")
    assert 0.35 < thigh.mean() < 0.5 and thigh.std() < 0.02
    # z up: the head is above the sacrum, above the knees, above the ankles.
    z = {j: np.nanmean(trial.points[j][:, 2]) for j in ("head", "sacrum", "l_knee", "l_ankle")}
    assert z["head"] > z["sacrum"] > z["l_knee"] > z["l_ankle"] > 0
    # Person's left is +y when walking along +x.
    assert np.nanmean(trial.points["l_hip"][:, 1] - trial.points["r_hip"][:, 1]) > 0.1


@pytest.mark.shared_data
def test_rajagopal_overground() -> None:
    trial = load_trial(mocap_file("motion_capture_walk.trc"))
    assert not trial.treadmill
    heel = trial.points["r_heel"]
    assert 3.0 < heel[-1, 0] - heel[0, 0] < 3.4  # README: +3.17 m
    assert np.isnan(trial.points["head"]).all()  # no head markers in this set
    # L.Knee / L.Ankle are lateral skin markers: the centres lie medially of them
    for side, sgn in (("l", 1.0), ("r", -1.0)):
        lateral = sgn * (trial.points["l_hip"] - trial.points["r_hip"])
        lateral /= np.linalg.norm(lateral, axis=1, keepdims=True)
        for joint, half in (("knee", 0.05), ("ankle", 0.035)):
            marker = trial.markers[f"{side.upper()}.{joint.capitalize()}"]
            out = np.einsum("ij,ij->i", marker - trial.points[f"{side}_{joint}"], lateral)
            assert abs(np.nanmedian(out) - half) < 0.005
    assert 0.12 < _side_width(trial, "knee") < 0.22  # centres, not the 0.29 m of the markers


@pytest.mark.shared_data
@pytest.mark.parametrize(
    ("name", "hip_height"), [("131_01.bvh", 0.80), ("AV_8Walk_Meredith_HVHA_Rep1.bvh", 0.83)]
)
def test_bvh_units_and_floor(name: str, hip_height: float) -> None:
    trial = load_trial(mocap_file(name))
    assert trial.fps == 120.0
    assert not trial.treadmill
    sac = trial.points["sacrum"]
    assert abs(np.median(sac[:, 2]) - hip_height) < 0.1
    assert np.nanpercentile(trial.points["l_toe"][:, 2], 1) > -0.02
    legs = _bone(trial, "l_hip", "l_knee") + _bone(trial, "l_knee", "l_ankle")
    assert 0.7 < legs.mean() < 0.95


@pytest.mark.shared_data
@pytest.mark.parametrize("name", ["parkinson", "stroke", "healthy"])
def test_gaitkit_json_is_z_up(name: str) -> None:
    trial = load_trial(mocap_file(f"gaitkit_example_{name}.json"))
    z = {j: np.nanmean(trial.points[j][:, 2]) for j in ("sacrum", "l_knee", "l_heel")}
    assert z["sacrum"] > z["l_knee"] > z["l_heel"]
    assert 0.7 < z["sacrum"] < 1.1
    if np.isfinite(trial.points["l_shoulder"]).any():
        assert np.nanmean(trial.points["l_shoulder"][:, 2]) > z["sacrum"]
    # joint centres, not the lateral landmarks (hips of 'healthy' were 0.36 m apart)
    for joint, lo, hi in (("hip", 0.12, 0.24), ("knee", 0.12, 0.22), ("ankle", 0.08, 0.16)):
        assert lo < _side_width(trial, joint) < hi, joint


@pytest.mark.shared_data
def test_force_plate_events_match_readme() -> None:
    ev = read_force_plate_events(mocap_file("subject01_walk1_grf.mot"))
    np.testing.assert_allclose(ev["right"]["heel_strike"], [0.618, 1.853], atol=0.002)
    np.testing.assert_allclose(ev["left"]["toe_off"], [0.788, 2.018], atol=0.002)
    ev = read_force_plate_events(mocap_file("grf_walk.mot"))
    np.testing.assert_allclose(ev["right"]["heel_strike"], [0.268, 1.412], atol=0.002)
    np.testing.assert_allclose(ev["left"]["heel_strike"], [0.837], atol=0.002)
    np.testing.assert_allclose(ev["left"]["toe_off"], [1.589], atol=0.002)


def test_reads_a_gaitwatch_trc_export_with_skipped_frames(tmp_path: Path) -> None:
    """Our own `analyze --trc` export (joint names, metres, Y up, frames with nobody left out)."""
    from gaitwatch.daemon.points_export import trc_text

    rng = np.random.default_rng(3)
    T = 30
    pts = {j: rng.normal(0.0, 0.2, (T, 3)) + [0.0, 0.0, 1.0] for j in JOINTS}
    for j in ("l_heel", "r_heel", "l_toe", "r_toe", "l_ankle", "r_ankle"):
        pts[j][:, 2] = 0.05
    pts["head"][:, 2] = 1.7
    keep = [i for i in range(T) if not 10 <= i < 14]
    text = trc_text({j: v[keep] for j, v in pts.items()}, [5 + i for i in keep], 20.0)
    path = tmp_path / "export.trc"
    path.write_text(text)
    trial = load_trial(path)
    assert trial.n_frames == T and trial.fps == 20.0
    for j in ("sacrum", "l_ankle", "head"):
        np.testing.assert_allclose(trial.points[j][keep], pts[j][keep], atol=2e-5)
        assert np.isnan(trial.points[j][10:14]).all()
