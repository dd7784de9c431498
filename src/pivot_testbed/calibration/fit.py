"""Fit camera intrinsics to board views with OpenCV: the pinhole or the fisheye model.

All quantities here are in OpenCV's conventions: the camera matrix K puts the centre of the top-left
pixel at (0, 0); `dist` is OpenCV's coefficient vector (pinhole: k1 k2 p1 p2 k3; fisheye: k1 k2 k3 k4).
A view's pose maps board coordinates (metres) into the camera frame (x right, y down, z forward).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum

import cv2
import numpy as np
from numpy.typing import NDArray

from pivot_testbed.calibration.errors import CalibrationError

_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-10)


class CalibrationModel(StrEnum):
    """Which OpenCV lens model to fit."""

    OPENCV = "opencv"
    """Pinhole with radial-tangential distortion (k1 k2 p1 p2, optionally k3); COLMAP `OPENCV`/`FULL_OPENCV`."""
    FISHEYE = "fisheye"
    """OpenCV's fisheye (equidistant polynomial, k1..k4); COLMAP `OPENCV_FISHEYE`."""


@dataclass(frozen=True)
class CameraFit:
    """Intrinsics fitted to a set of views, with each view's board pose and reprojection RMS."""

    camera_matrix: NDArray[np.float64]
    """(3, 3) K, OpenCV pixel convention."""
    dist: NDArray[np.float64]
    """Pinhole: (5,) k1 k2 p1 p2 k3 (k3 = 0 unless fitted). Fisheye: (4,) k1 k2 k3 k4."""
    rvecs: tuple[NDArray[np.float64], ...]
    """Per view: cam_from_board rotation as a Rodrigues vector (3,), radians."""
    tvecs: tuple[NDArray[np.float64], ...]
    """Per view: cam_from_board translation (3,), metres."""
    view_rms_px: tuple[float, ...]
    """Per view: sqrt(mean over its corners of the squared reprojection distance), pixels."""
    rms_px: float
    """sqrt(mean over all corners of the squared reprojection distance), pixels."""


def fit_camera(
    object_points: Sequence[NDArray[np.float64]],
    image_points: Sequence[NDArray[np.float64]],
    image_size: tuple[int, int],
    model: CalibrationModel,
    k3: bool = False,
) -> CameraFit:
    """Calibrate from per-view board points (N_i, 3) metres and their pixels (N_i, 2); `image_size` is (W, H).

    Pinhole: `cv2.calibrateCamera`, k3 fixed at 0 unless `k3`. Fisheye: `cv2.fisheye.calibrate` with
    `CALIB_RECOMPUTE_EXTRINSIC | CALIB_FIX_SKEW` (all four k fitted; `k3` does not apply).
    """
    try:
        if model is CalibrationModel.FISHEYE:
            obj64 = [np.asarray(o, np.float64).reshape(-1, 1, 3) for o in object_points]
            img64 = [np.asarray(p, np.float64).reshape(-1, 1, 2) for p in image_points]
            flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
            _, K, D, rvecs, tvecs = cv2.fisheye.calibrate(
                obj64, img64, image_size, np.zeros((3, 3)), np.zeros((4, 1)), flags=flags, criteria=_CRITERIA
            )
        else:
            obj32 = [np.asarray(o, np.float32).reshape(-1, 1, 3) for o in object_points]
            img32 = [np.asarray(p, np.float32).reshape(-1, 1, 2) for p in image_points]
            flags = 0 if k3 else cv2.CALIB_FIX_K3
            _, K, D, rvecs, tvecs = cv2.calibrateCamera(
                obj32, img32, image_size, None, None, flags=flags, criteria=_CRITERIA
            )
    except cv2.error as error:
        raise CalibrationError(f"OpenCV could not fit the {model.value} model to these views: {error}") from error
    camera_matrix = np.asarray(K, np.float64)
    dist = np.asarray(D, np.float64).ravel()[: 4 if model is CalibrationModel.FISHEYE else 5]
    rotations = tuple(np.asarray(r, np.float64).ravel() for r in rvecs)
    translations = tuple(np.asarray(t, np.float64).ravel() for t in tvecs)
    squared = [
        np.sum((project(o, r, t, camera_matrix, dist, model) - np.asarray(p, np.float64).reshape(-1, 2)) ** 2, axis=1)
        for o, p, r, t in zip(object_points, image_points, rotations, translations, strict=True)
    ]
    view_rms = tuple(float(np.sqrt(s.mean())) for s in squared)
    total = np.concatenate(squared)
    if not np.all(np.isfinite(camera_matrix)) or not np.all(np.isfinite(total)):
        raise CalibrationError(f"the {model.value} calibration diverged (non-finite parameters or residuals)")
    return CameraFit(camera_matrix, dist, rotations, translations, view_rms, float(np.sqrt(total.mean())))


def project(
    object_points: NDArray[np.float64],
    rvec: NDArray[np.float64],
    tvec: NDArray[np.float64],
    camera_matrix: NDArray[np.float64],
    dist: NDArray[np.float64],
    model: CalibrationModel,
) -> NDArray[np.float64]:
    """Pixels (N, 2) of board points (N, 3) in a view with pose (rvec, tvec), OpenCV conventions."""
    points = np.asarray(object_points, np.float64).reshape(-1, 1, 3)
    if model is CalibrationModel.FISHEYE:
        pixels, _ = cv2.fisheye.projectPoints(points, rvec.reshape(3, 1), tvec.reshape(3, 1), camera_matrix, dist)
    else:
        pixels, _ = cv2.projectPoints(points, rvec, tvec, camera_matrix, dist)
    return np.asarray(pixels, np.float64).reshape(-1, 2)
