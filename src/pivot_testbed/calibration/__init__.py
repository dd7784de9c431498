"""OpenCV camera calibration from chessboard or ChArUco views (images, a folder, or a video).

`calibrate(source, board, model)` finds the board in every view, fits OpenCV's pinhole (`opencv`) or
fisheye (`fisheye`) model, drops views whose reprojection RMS is an outlier and refits, and returns a
`CalibrationResult`: COLMAP `Intrinsics` (source `calibrated`, COLMAP pixel convention, ready for
`compat.v1_calibration.write_v1_calibration`), per-view RMS, the rejected views and a coverage check.
"""

from pivot_testbed.calibration.boards import BoardSpec, CharucoSpec, ChessboardSpec
from pivot_testbed.calibration.coverage import Coverage, corner_coverage
from pivot_testbed.calibration.detect import BoardDetection, board_detector
from pivot_testbed.calibration.errors import CalibrationError
from pivot_testbed.calibration.fit import CalibrationModel, CameraFit, fit_camera
from pivot_testbed.calibration.pipeline import DetectedView, calibrate, calibrate_detections
from pivot_testbed.calibration.rejection import RejectionRule
from pivot_testbed.calibration.result import CalibrationResult, ViewReport, ViewStatus

__all__ = [
    "BoardDetection",
    "BoardSpec",
    "CalibrationError",
    "CalibrationModel",
    "CalibrationResult",
    "CameraFit",
    "CharucoSpec",
    "ChessboardSpec",
    "Coverage",
    "DetectedView",
    "RejectionRule",
    "ViewReport",
    "ViewStatus",
    "board_detector",
    "calibrate",
    "calibrate_detections",
    "corner_coverage",
    "fit_camera",
]
