"""Intrinsics recovered from synthetic views of a waved board, and the refusals."""

from __future__ import annotations

import numpy as np
import pytest
from charuco_scene import K_TRUE, WAVE_BOARD, waving_frames

from gaitwatch.daemon.calibrate.board import BoardDetector
from gaitwatch.daemon.calibrate.intrinsics import (
    CalibrationRefused,
    Intrinsics,
    Settings,
    calibrate,
    check_intrinsics,
    collect_views,
    coverage,
    select_views,
)


def test_recovers_focal_length_and_principal_point() -> None:
    det = BoardDetector(WAVE_BOARD)
    views, size, n = collect_views(enumerate(waving_frames()), det)
    assert size == (960, 720) and n == 15
    assert len(views) == 15
    res = calibrate(views, det, size)
    f_err = np.abs(np.diag(res.K)[:2] / np.diag(K_TRUE)[:2] - 1)
    c_err = np.abs(res.K[:2, 2] - K_TRUE[:2, 2])
    assert f_err.max() < 0.01, f"focal length off by {100 * f_err.max():.2f} %"
    assert c_err.max() < 2.0, f"principal point off by {c_err.max():.2f} px"
    assert res.rms_px < 0.3
    assert res.dist.shape == (4,)
    assert res.dist[0] == pytest.approx(-0.12, abs=0.02)
    assert len(res.used) >= 12 and res.coverage >= 0.4


def test_repeated_view_counts_once_and_is_refused() -> None:
    det = BoardDetector(WAVE_BOARD)
    frame = waving_frames()[4]
    views, size, _ = collect_views(((i, frame) for i in range(20)), det)
    assert len(views) == 20
    assert len(select_views(views, det, size)) == 1
    with pytest.raises(CalibrationRefused, match="too few distinct views.*1 .*from 20 frames"):
        calibrate(views, det, size)


def test_too_few_views_are_refused_with_advice() -> None:
    det = BoardDetector(WAVE_BOARD)
    views, size, _ = collect_views(enumerate(waving_frames()[:5]), det)
    with pytest.raises(CalibrationRefused, match="need 8.*tilt"):
        calibrate(views, det, size)


def test_frames_without_board_give_no_views() -> None:
    rng = np.random.default_rng(7)
    frames = [(i, rng.integers(0, 255, (720, 960), dtype=np.uint8)) for i in range(3)]
    views, size, n = collect_views(frames, BoardDetector(WAVE_BOARD))
    assert views == [] and size == (960, 720) and n == 3


def test_refusal_thresholds() -> None:
    K = K_TRUE.copy()
    good = Intrinsics(
        K, np.zeros(4), (960, 720), 0.2, np.array([0.2]), [0], std=np.zeros(4), coverage=0.8
    )
    check_intrinsics(good)
    with pytest.raises(CalibrationRefused, match="reprojection error 1.50 px"):
        check_intrinsics(
            Intrinsics(
                K, np.zeros(4), (960, 720), 1.5, np.array([1.5]), [0], std=np.zeros(4), coverage=0.8
            )
        )
    with pytest.raises(CalibrationRefused, match="covered only 20 %"):
        check_intrinsics(
            Intrinsics(
                K, np.zeros(4), (960, 720), 0.2, np.array([0.2]), [0], std=np.zeros(4), coverage=0.2
            )
        )
    with pytest.raises(CalibrationRefused, match="face-on"):
        check_intrinsics(
            Intrinsics(
                K,
                np.zeros(4),
                (960, 720),
                0.2,
                np.array([0.2]),
                [0],
                std=np.array([20.0, 20.0, 1, 1]),
                coverage=0.8,
            )
        )
    with pytest.raises(CalibrationRefused, match="above 0.1 px"):
        check_intrinsics(good, Settings(max_rms_px=0.1))


def test_coverage_counts_grid_cells() -> None:
    from gaitwatch.daemon.calibrate.intrinsics import View

    corners = np.array([[10.0, 10.0], [950.0, 710.0], [15.0, 12.0]])
    v = View(0, np.arange(3, dtype=np.int32), corners)
    assert coverage([v], (960, 720), cells=6) == pytest.approx(2 / 36)
