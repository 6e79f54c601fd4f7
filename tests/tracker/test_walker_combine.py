"""Combining the body-model calibrations of several walks of one camera whose image cuts the
feet (`gaitwatch.tracker.walker_cut.combine_walks`): exact answers on made-up walks."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from gaitwatch.tracker.camera import Camera
from gaitwatch.tracker.walker_calibration import WalkerCalibration, pose_angles
from gaitwatch.tracker.walker_cut import angles_rotation, combine_walks

SIZE = (320, 180)
K = np.array([[250.0, 0.0, 159.5], [0.0, 250.0, 89.5], [0.0, 0.0, 1.0]])


def walk(h: float, tilt: float, roll: float, sd_h: float, shared_h: float,
         yaw_deg: float = 0.0) -> WalkerCalibration:  # fmt: skip
    """A walk's calibration: the camera at (0, -3, h) in a floor frame turned by ``yaw_deg``."""
    a = np.radians(yaw_deg)
    Rw = np.array([[np.cos(a), np.sin(a), 0.0], [-np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    R = angles_rotation(tilt, roll) @ Rw.T
    C = Rw @ np.array([0.0, -3.0, h])
    cam = Camera("cam", SIZE, K, np.zeros(4), cv2.Rodrigues(R)[0].ravel(), -R @ C, "cam_1")
    t, r = pose_angles(cam)
    return WalkerCalibration(
        camera=cam, refusal=None, height_m=float(cam.center[2]), pitch_deg=t, roll_deg=r,
        focal_px=250.0, sigma={"height_m": sd_h, "pitch_deg": 0.5, "roll_deg": 0.4,
                               "focal_px": 0.0},
        sigma_shared={"height_m": shared_h, "pitch_deg": 0.0, "roll_deg": 0.0, "focal_px": 0.0},
        focal_given=True, frames_used=40, feet_cut=True, method="body model",
        focal_source="given", detail="one walk",
    )  # fmt: skip


def test_angles_rotation_inverts_pose_angles() -> None:
    cam = walk(1.3, 17.0, 2.5, 0.04, 0.025).camera
    assert cam is not None
    assert pose_angles(cam) == pytest.approx((17.0, 2.5), abs=1e-9)


def test_walks_are_weighted_by_their_own_sigma_and_the_shared_part_stays() -> None:
    # own shares 3 cm and 4 cm (5 cm total less 4 cm shared; 4.0 / 5.66 less 4): weights 16:9
    a = walk(1.20, 2.0, 0.5, 0.05, 0.04, yaw_deg=40.0)
    b = walk(1.30, 4.0, -0.5, float(np.hypot(0.04, 0.04)), 0.04, yaw_deg=-25.0)
    res = combine_walks([a, b])
    w = np.array([1 / 0.03**2, 1 / 0.04**2])
    h = float(np.sum(w * [1.20, 1.30]) / w.sum())
    assert res.height_m == pytest.approx(h, abs=1e-9)
    # the walks disagree by more than their own sigmas say (chi^2 = 4 over 1): widened
    chi2 = float(np.sum(w * (np.array([1.20, 1.30]) - h) ** 2))
    assert chi2 == pytest.approx(4.0)
    assert res.sigma["height_m"] == pytest.approx(np.sqrt(chi2 / w.sum() + 0.04**2), abs=1e-9)
    # equal angle sigmas, nothing shared: the plain mean; 2 and 4 degrees at +-0.5 each give
    # chi^2 = 8 over 1, so 0.5 / sqrt(2) widened by sqrt(8): 1 degree
    assert res.pitch_deg == pytest.approx(3.0, abs=1e-9)
    assert res.sigma["pitch_deg"] == pytest.approx(1.0, abs=1e-9)
    assert res.roll_deg == pytest.approx(0.0, abs=1e-9)
    # the camera is the tightest walk's (a: its floor frame), at the combined height and angles
    assert res.camera is not None and a.camera is not None
    assert pose_angles(res.camera) == pytest.approx((3.0, 0.0), abs=1e-9)
    assert res.camera.center[2] == pytest.approx(h)
    assert res.camera.center[:2] == pytest.approx(a.camera.center[:2])
    look, was = res.camera.R[2, :2], a.camera.R[2, :2]  # the view's floor direction: a's
    assert look / np.linalg.norm(look) == pytest.approx(was / np.linalg.norm(was), abs=1e-9)
    assert res.frames_used == 80 and res.method == "body model" and "2 walks" in res.detail


def test_walks_that_agree_tighten_only_their_own_share() -> None:
    walks = [walk(1.25, 3.0, 0.0, 0.05, 0.03) for _ in range(4)]
    res = combine_walks(walks)
    # own share 4 cm over 4 walks: 2 cm; the shared 3 cm stays: 3.6 cm, not 2.5
    assert res.sigma["height_m"] == pytest.approx(np.hypot(0.02, 0.03), abs=1e-9)
    assert res.height_m == pytest.approx(1.25)
    assert combine_walks(walks[:1]).sigma["height_m"] == pytest.approx(0.05)


def test_bad_walks_are_refused_naming_the_problem() -> None:
    with pytest.raises(ValueError, match="no walks"):
        combine_walks([])
    refused = WalkerCalibration(camera=None, refusal="flat")
    with pytest.raises(ValueError, match="camera not None"):
        combine_walks([walk(1.2, 0.0, 0.0, 0.05, 0.03), refused])
