"""Calibration recovers known intrinsics from rendered board views: pinhole, fisheye, ChArUco."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pivot_testbed.calibration import (
    BoardDetection,
    CalibrationModel,
    DetectedView,
    ViewStatus,
    calibrate,
    calibrate_detections,
)
from pivot_testbed.compat.v1_calibration import read_v1_calibration, write_v1_calibration
from pivot_testbed.scene.enums import CameraModel, IntrinsicsSource

from .calib_cases import CHARUCO, CHESSBOARD, FISHEYE, PINHOLE, Images, assert_accurate
from .calib_synth import View


def test_pinhole_chessboard(pinhole_images: Images, tmp_path: Path) -> None:
    result = calibrate(pinhole_images, CHESSBOARD, "opencv")
    assert_accurate(result, PINHOLE)
    intrinsics = result.intrinsics
    assert intrinsics.model is CameraModel.OPENCV
    assert intrinsics.source is IntrinsicsSource.CALIBRATED
    assert (intrinsics.width, intrinsics.height) == (PINHOLE.width, PINHOLE.height)
    assert intrinsics.rms_px == result.rms_px
    # COLMAP pixel convention: half a pixel more than OpenCV's camera matrix.
    assert intrinsics.cx == result.camera_matrix[0, 2] + 0.5 and intrinsics.cy == result.camera_matrix[1, 2] + 0.5
    assert len(result.used_views) >= 16 and not result.rejected_views
    assert [v.name for v in result.views] == [f"image {i}" for i in range(len(pinhole_images))]
    used = result.used_views
    overall = np.sqrt(sum(v.rms_px**2 * v.corners for v in used if v.rms_px) / sum(v.corners for v in used))
    assert abs(overall - result.rms_px) < 1e-9
    # The result goes straight into a v1 file that `pivot process` reads back unchanged.
    write_v1_calibration(tmp_path / "video_camera_4_3_calibration.json", intrinsics)
    assert read_v1_calibration(tmp_path / "video_camera_4_3_calibration.json") == intrinsics


def test_pinhole_with_k3_gives_full_opencv(pinhole_views: list[View], chess_sheet) -> None:
    rng = np.random.default_rng(7)
    views = []
    for i, view in enumerate(pinhole_views):
        pixels = PINHOLE.project(view.to_cam(chess_sheet.points))
        views.append(
            DetectedView(f"v{i}", i, BoardDetection(pixels + rng.normal(0, 0.05, pixels.shape), chess_sheet.points))
        )
    result = calibrate_detections(views, (PINHOLE.width, PINHOLE.height), "opencv", k3=True)
    assert result.intrinsics.model is CameraModel.FULL_OPENCV
    assert result.intrinsics.params[-3:] == [0.0, 0.0, 0.0]
    assert abs(result.intrinsics.param("k3")) < 0.02
    assert_accurate(result, PINHOLE)


def test_fisheye_chessboard(fisheye_images: Images) -> None:
    result = calibrate(fisheye_images, CHESSBOARD, CalibrationModel.FISHEYE)
    assert_accurate(result, FISHEYE)
    assert result.intrinsics.model is CameraModel.OPENCV_FISHEYE
    assert list(result.intrinsics.distortion) == ["k1", "k2", "k3", "k4"]
    assert len(result.used_views) >= 12
    # Boards far out in the fisheye's periphery may go undetected; they are reported, not fatal.
    assert all(v.status in (ViewStatus.USED, ViewStatus.NO_BOARD) for v in result.views)


def test_charuco_pinhole(charuco_images: Images) -> None:
    result = calibrate(charuco_images, CHARUCO, "opencv")
    assert_accurate(result, PINHOLE)
    assert result.intrinsics.model is CameraModel.OPENCV
    assert len(result.used_views) >= 18
    assert max(v.corners for v in result.used_views) == (CHARUCO.squares_x - 1) * (CHARUCO.squares_y - 1)
