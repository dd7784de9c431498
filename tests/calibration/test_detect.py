"""Board detection: sub-pixel corners where the true camera puts them, in board order."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from pivot_testbed.calibration import BoardDetection, board_detector

from .calib_cases import CHARUCO, CHESSBOARD, PINHOLE, Images
from .calib_synth import Sheet, View


def _error_px(detection: BoardDetection, view: View, scale: float = 1.0) -> float:
    """RMS distance of the detected corners from the true ones, in an image upscaled by `scale`.

    A detector may number a chessboard's corners from either end (a half turn of the board: a rigid
    motion, so calibration is unaffected); the better of the two orders is measured.
    """
    truth = (PINHOLE.project(view.to_cam(detection.object_points)) + 0.5) * scale - 0.5
    return min(
        float(np.sqrt(np.mean(np.sum((points - truth) ** 2, axis=1))))
        for points in (detection.image_points, detection.image_points[::-1])
    )


def test_chessboard_corners_are_sub_pixel(
    pinhole_images: Images, pinhole_views: list[View], chess_sheet: Sheet
) -> None:
    detect = board_detector(CHESSBOARD)
    for image, view in list(zip(pinhole_images, pinhole_views, strict=True))[:4]:
        detection = detect(image)
        assert detection is not None and detection.usable
        np.testing.assert_array_equal(detection.object_points, chess_sheet.points)
        assert _error_px(detection, view) < 0.1


@pytest.mark.parametrize("upscale", [1, 2])
def test_fallback_detector_with_downscaling(
    pinhole_images: Images, pinhole_views: list[View], monkeypatch: pytest.MonkeyPatch, upscale: int
) -> None:
    """When the classic detector fails, SB finds the board (on a copy at most 1280 px wide for big images)."""
    image = cv2.resize(pinhole_images[0], None, fx=upscale, fy=upscale, interpolation=cv2.INTER_CUBIC)
    monkeypatch.setattr(cv2, "findChessboardCorners", lambda *args, **kwargs: (False, None))
    detection = board_detector(CHESSBOARD)(image)
    assert detection is not None
    assert _error_px(detection, pinhole_views[0], scale=upscale) < 0.15 * upscale


def test_partial_charuco_views_are_not_usable() -> None:
    detection = BoardDetection(np.zeros((5, 2)), np.array([[i * 0.03, 0.0, 0.0] for i in range(5)]))
    assert not detection.usable  # too few corners
    line = BoardDetection(np.zeros((8, 2)), np.array([[i * 0.03, 0.06, 0.0] for i in range(8)]))
    assert not line.usable  # all on one row
    grid = BoardDetection(np.zeros((8, 2)), np.array([[i * 0.03, (i % 2) * 0.03, 0.0] for i in range(8)]))
    assert grid.usable


def test_charuco_detector_returns_board_coordinates(charuco_images: Images) -> None:
    detection = board_detector(CHARUCO)(charuco_images[0])
    assert detection is not None and detection.usable
    corners = np.asarray(CHARUCO.opencv_board().getChessboardCorners(), np.float64)
    assert all(any(np.allclose(p, c) for c in corners) for p in detection.object_points)
    assert board_detector(CHARUCO)(np.full((240, 320), 200, np.uint8)) is None
