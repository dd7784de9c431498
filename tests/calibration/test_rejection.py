"""Outlier views are rejected, reported by name, and the camera refitted without them."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from pivot_testbed.calibration import (
    BoardDetection,
    CalibrationError,
    DetectedView,
    RejectionRule,
    ViewStatus,
    calibrate,
    calibrate_detections,
)

from .calib_cases import CHESSBOARD, PINHOLE, Images, assert_accurate, write_images
from .calib_synth import BACKGROUND, Sheet, View

SIZE = (PINHOLE.width, PINHOLE.height)


def test_wrong_image_is_rejected_by_file_name(pinhole_images: Images, tmp_path: Path) -> None:
    """A board photographed by another camera (here: zoomed 1.25x) fits no pose well and is dropped."""
    write_images(tmp_path, pinhole_images[:12])
    zoom = cv2.getRotationMatrix2D((PINHOLE.width / 2, PINHOLE.height / 2), 0.0, 1.25)
    wrong = cv2.warpAffine(pinhole_images[3], zoom, SIZE, flags=cv2.INTER_LINEAR, borderValue=BACKGROUND)
    cv2.imwrite(str(tmp_path / "wrong_zoom.png"), wrong)
    result = calibrate(tmp_path, CHESSBOARD, "opencv")
    rejected = result.rejected_views
    assert [(v.name, v.rejection_round) for v in rejected] == [("wrong_zoom.png", 1)]
    assert rejected[0].rms_px is not None and rejected[0].rms_px > 10 * result.rms_px
    assert len(result.used_views) == 12 and result.views[-1].name == "wrong_zoom.png"
    assert_accurate(result, PINHOLE)


def _projected(views: list[View], sheet: Sheet, noise_px: float, seed: int) -> list[DetectedView]:
    rng = np.random.default_rng(seed)
    detected = []
    for i, view in enumerate(views):
        pixels = PINHOLE.project(view.to_cam(sheet.points))
        detection = BoardDetection(pixels + rng.normal(0.0, noise_px, pixels.shape), sheet.points)
        detected.append(DetectedView(f"view {i}", i, detection))
    return detected


def _perturbed(view: DetectedView, sigma_px: float, seed: int) -> DetectedView:
    """The same view with Gaussian noise of `sigma_px` added to every corner."""
    points = view.detection.image_points
    noisy = points + np.random.default_rng(seed).normal(0.0, sigma_px, points.shape)
    return DetectedView(view.name, view.index, BoardDetection(noisy, view.detection.object_points))


def test_perturbed_corners_are_rejected(pinhole_views: list[View], chess_sheet: Sheet) -> None:
    views = _projected(pinhole_views, chess_sheet, 0.05, seed=11)
    views[5] = _perturbed(views[5], 1.5, seed=12)
    result = calibrate_detections(views, SIZE, "opencv")
    assert [v.name for v in result.rejected_views] == ["view 5"]
    assert [v.status for v in result.views].count(ViewStatus.USED) == len(views) - 1
    assert result.rms_px < 0.1
    assert_accurate(result, PINHOLE)
    kept = calibrate_detections(views, SIZE, "opencv", rejection=RejectionRule(max_rounds=0))
    assert not kept.rejected_views and kept.rms_px > 3 * result.rms_px


def test_rejection_that_leaves_too_few_views_is_an_error(pinhole_views: list[View], chess_sheet: Sheet) -> None:
    views = _projected(pinhole_views[:9], chess_sheet, 0.05, seed=13)
    views[0] = _perturbed(views[0], 1.5, seed=14)
    message = r"9 views had a usable board; rejecting 1 as outliers .* leaves 8, and at least 9 are needed"
    with pytest.raises(CalibrationError, match=message):
        calibrate_detections(views, SIZE, "opencv", min_views=9)


def test_rule_threshold() -> None:
    rule = RejectionRule()
    rms = [0.10, 0.11, 0.09, 0.10, 0.12, 0.08, 0.95]
    # median 0.10, MAD 0.01: median + 3 * 1.4826 * MAD = 0.1445, below 2 x median = 0.2.
    assert rule.threshold_px(rms) == pytest.approx(0.2)
    assert rule.outliers(rms) == [6]
    spread = [0.1, 0.3, 0.5, 0.7, 0.9, 1.9]
    assert rule.threshold_px(spread) == pytest.approx(0.6 + 3 * 1.4826 * 0.3)
    assert rule.outliers(spread) == []
    assert RejectionRule(mad_factor=1.0, min_ratio=1.0).outliers(spread) == [5]
    with pytest.raises(ValueError, match="min_ratio"):
        RejectionRule(min_ratio=0.5)
