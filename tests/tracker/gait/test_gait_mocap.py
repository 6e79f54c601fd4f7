"""analyze_gait on real motion capture (../shared/data/mocap), against force plates and identities.

Timing errors of our events against the force plates are printed (run with
``-s`` to see them) and bounded.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gaitwatch.synth.mocap import load_trial, read_force_plate_events, read_mot
from gaitwatch.tracker.gait import analyze_gait
from gaitwatch.tracker.gait.parameters import sagittal_angles

pytestmark = pytest.mark.shared_data

REPO_ROOT = Path(__file__).resolve().parents[3]
MOCAP = REPO_ROOT.parent / "shared" / "data" / "mocap"


def mocap_file(name: str) -> Path:
    path = MOCAP / name
    if not path.is_file():
        pytest.skip(f"shared mocap data not found at {path} (needs ../shared/data beside the repo)")
    return path


_cache: dict[str, tuple] = {}


def analysed(name: str):
    if name not in _cache:
        trial = load_trial(mocap_file(name))
        _cache[name] = (trial, analyze_gait(trial.points, trial.fps))
    return _cache[name]


def timing_errors_ms(result, truth: dict[str, dict[str, list[float]]]) -> dict[str, np.ndarray]:
    """Our event minus the nearest true event of the same foot and type, in ms (per type)."""
    out: dict[str, list[float]] = {"heel_strike": [], "toe_off": []}
    for foot, kinds in truth.items():
        for kind, times in kinds.items():
            mine = np.array(
                [e["t"] for e in result.events if e["foot"] == foot and e["type"] == kind]
            )
            for t in times:
                assert mine.size, f"no {foot} {kind} detected"
                d = mine - t
                j = int(np.argmin(np.abs(d)))
                assert abs(d[j]) < 0.1, f"{foot} {kind} at {t} s not found (nearest {mine[j]})"
                out[kind].append(1000.0 * d[j])
    return {k: np.array(v) for k, v in out.items()}


def test_overground_rajagopal_against_force_plates() -> None:
    _, r = analysed("motion_capture_walk.trc")
    p = r.parameters
    assert not r.treadmill
    err = timing_errors_ms(r, read_force_plate_events(mocap_file("grf_walk.mot")))
    print(f"\nRajagopal overground, event - force plate (ms): {err}")
    assert np.all(np.abs(err["heel_strike"]) < 15) and abs(err["heel_strike"].mean()) < 10
    assert np.all(np.abs(err["toe_off"]) < 15) and abs(err["toe_off"].mean()) < 10
    # Identity: speed = stride length / stride time.
    assert p["speed_mps"] == pytest.approx(p["stride_length_m"] / p["stride_time_s"], rel=0.02)
    # The visible steps: heel strikes R 0.27, L 0.84, R 1.41, L 1.98 s -> 3 steps, 2 strides.
    assert p["steps"] == 3 and p["strides"] == 2
    assert p["stride_length_m"] == pytest.approx(
        p["step_length_l_m"] + p["step_length_r_m"], rel=0.03
    )
    # A normal walk is symmetric.
    assert p["step_asymmetry_pct"] < 5.0
    assert abs(p["knee_rom_l_deg"] - p["knee_rom_r_deg"]) < 5.0
    assert abs(p["hip_rom_l_deg"] - p["hip_rom_r_deg"]) < 5.0
    # Force plates: right stride 0.268 -> 1.412 s; double support about 0.18 s per step.
    assert p["stride_time_s"] == pytest.approx(1.144, abs=0.02)
    fp_ds = 100 * ((1.0234 - 0.8363) + (1.5892 - 1.412)) / 1.144
    assert p["double_support_pct"] == pytest.approx(fp_ds, abs=3.0)
    assert 1.1 < p["speed_mps"] < 1.45


def test_treadmill_gait2354_against_force_plates() -> None:
    _, r = analysed("subject01_walk1.trc")
    p = r.parameters
    assert r.treadmill
    fp = read_force_plate_events(mocap_file("subject01_walk1_grf.mot"))
    err = timing_errors_ms(r, fp)
    print(f"\nGait2354 treadmill, event - force plate (ms): {err}")
    assert np.all(np.abs(err["heel_strike"]) < 30) and abs(err["heel_strike"].mean()) < 15
    assert np.all(np.abs(err["toe_off"]) < 15)
    for k in ("speed_mps", "step_length_m", "stride_length_m", "distance_m"):
        assert p[k] is None, k
    assert any("belt_speed_mps" in n for n in r.notes)
    # Force plates: strides R 1.234 s, L 1.214 s -> cadence 98 steps/min; DS 27 %.
    assert p["cadence_spm"] == pytest.approx(98.0, abs=3.0)
    fp_ds = 100 * ((0.7882 - 0.6182) + (1.4086 - 1.2452)) / (1.8522 - 0.6182)
    assert p["double_support_pct"] == pytest.approx(fp_ds, abs=3.0)
    assert p["steps"] == 3 and p["strides"] == 2


def test_joint_angles_against_opensim_inverse_kinematics() -> None:
    trial, r = analysed("subject01_walk1.trc")
    names, ik = read_mot(mocap_file("subject01_walk1_ik.mot"))
    idx = np.round(ik[:, names.index("time")] * trial.fps).astype(int)
    f = np.array(r.bouts[0]["direction"] + [0.0])
    lat = np.array([-f[1], f[0], 0.0])
    for side in ("l", "r"):
        P = trial.points
        knee, hip = sagittal_angles(P[f"{side}_hip"], P[f"{side}_knee"], P[f"{side}_ankle"], f, lat)
        ik_knee = -ik[:, names.index(f"knee_angle_{side}")]
        ik_hip = ik[:, names.index(f"hip_flexion_{side}")]
        # Hip: thigh-to-vertical vs OpenSim's thigh-to-pelvis, within the pelvis tilt.
        assert np.sqrt(np.mean((hip[idx] - ik_hip) ** 2)) < 4.0
        assert np.ptp(hip[idx]) == pytest.approx(np.ptp(ik_hip), abs=3.0)
        # Knee: our joint centres are not OpenSim's scaled model; same shape, range within 10 deg.
        assert np.corrcoef(knee[idx], ik_knee)[0, 1] > 0.98
        assert np.ptp(knee[idx]) == pytest.approx(np.ptp(ik_knee), abs=10.0)


def test_parkinson_gaitkit_against_annotations() -> None:
    import json

    doc = json.loads(mocap_file("gaitkit_example_parkinson.json").read_text())
    _, r = analysed("gaitkit_example_parkinson.json")
    gt = doc["ground_truth"]
    fps = doc["fps"]
    truth = {
        foot: {"heel_strike": [f / fps for f in gt["hs_frames"][foot]],
               "toe_off": [f / fps for f in gt["to_frames"][foot]]}
        for foot in ("left", "right")
    }  # fmt: skip
    # The first right toe-off (frame 31) precedes our first straight-walking frame data.
    truth["right"]["toe_off"] = [t for t in truth["right"]["toe_off"] if t > 0.5]
    err = timing_errors_ms(r, truth)
    print(f"\ngaitkit Parkinson, event - annotation (ms): {err}")
    assert np.mean(np.abs(err["heel_strike"])) < 45
    assert np.mean(np.abs(err["toe_off"])) < 20
    p = r.parameters
    assert p["cadence_spm"] == pytest.approx(gt["cadence"], abs=4.0)
    assert p["speed_mps"] < 0.8  # slow gait
    # The flexed, festinating trunk runs ahead of the feet by 1-4 % per stride here,
    # so the sacrum speed and the footprints agree only within 3 %.
    assert p["speed_mps"] == pytest.approx(p["stride_length_m"] / p["stride_time_s"], rel=0.03)
    assert p["stride_time_cv_pct"] is not None


def test_pathological_examples_are_slower_and_less_symmetric() -> None:
    healthy = analysed("gaitkit_example_healthy.json")[1].parameters
    for name in ("gaitkit_example_parkinson.json", "gaitkit_example_stroke.json"):
        p = analysed(name)[1].parameters
        assert p["speed_mps"] < healthy["speed_mps"] - 0.3, name
        assert p["step_asymmetry_pct"] > 2 * healthy["step_asymmetry_pct"], name
    for p in (healthy, analysed("gaitkit_example_stroke.json")[1].parameters):
        assert p["speed_mps"] == pytest.approx(p["stride_length_m"] / p["stride_time_s"], rel=0.02)


@pytest.mark.parametrize("name", ["131_01.bvh", "AV_8Walk_Meredith_HVHA_Rep1.bvh"])
def test_bvh_walks_with_turns(name: str) -> None:
    trial, r = analysed(name)
    p = r.parameters
    assert not r.treadmill
    assert any("turning" in n for n in r.notes)  # both paths turn
    assert len(r.bouts) >= 2
    assert p["steps"] >= 1
    for s in r.steps:
        assert 0.3 < s["length_m"] < 1.1, s
        assert s["width_m"] < 0.3, s
    assert p["distance_m"] > 3.0


@pytest.mark.parametrize(
    "name",
    ["motion_capture_walk.trc", "gaitkit_example_parkinson.json", "gaitkit_example_stroke.json",
     "gaitkit_example_healthy.json"],
)  # fmt: skip
def test_real_walks_pass_the_consistency_gates(name: str) -> None:
    from gaitwatch.tracker.gait.analysis import _step_mismatch

    _, r = analysed(name)
    assert _step_mismatch(r.parameters) < 0.06
    assert not any("left out" in n or "withheld" in n for n in r.notes)
