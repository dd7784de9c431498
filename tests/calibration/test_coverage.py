"""The coverage check warns when detected corners never reached parts of the image border."""

from __future__ import annotations

import numpy as np

from pivot_testbed.calibration import BoardDetection, DetectedView, calibrate_detections, corner_coverage

from .calib_cases import PINHOLE
from .calib_synth import Sheet, View


def test_grid_counts_and_empty_cells() -> None:
    points = np.array([[10.0, 10.0], [500.0, 10.0], [959.0, 719.0], [480.0, 360.0], [481.0, 361.0]])
    coverage = corner_coverage([points[:2], points[2:]], (960, 720))
    assert coverage.counts == ((1, 1, 0), (0, 2, 0), (0, 0, 1))
    assert coverage.empty_outer_cells == ("top-right", "left", "right", "bottom-left", "bottom")
    assert coverage.warning is not None and "top-right, left, right, bottom-left, bottom" in coverage.warning
    full = corner_coverage([np.array([[x, y] for x in (10, 480, 950) for y in (10, 360, 710)], float)], (960, 720))
    assert full.empty_outer_cells == () and full.warning is None


def test_calibration_warns_about_unreached_edges(pinhole_views: list[View], chess_sheet: Sheet) -> None:
    """Only corners in the left two thirds of the image: the right column is never reached."""
    views = []
    for i, view in enumerate(pinhole_views):
        pixels = PINHOLE.project(view.to_cam(chess_sheet.points))
        keep = pixels[:, 0] < PINHOLE.width * 0.6
        if keep.sum() >= 12:
            views.append(DetectedView(f"view {i}", i, BoardDetection(pixels[keep], chess_sheet.points[keep])))
    result = calibrate_detections(views, (PINHOLE.width, PINHOLE.height), "opencv")
    assert result.coverage.empty_outer_cells == ("top-right", "right", "bottom-right")
    assert result.warnings == (result.coverage.warning,)
