"""Undistorting images to a PINHOLE camera with OpenCV (for `--mixed-models undistort`).

The new camera keeps the image size and holds only valid pixels (OpenCV `alpha = 0` /
`balance = 0`: no black borders for the method to learn). Pixel coordinates: COLMAP puts the centre of
the top-left pixel at (0.5, 0.5), OpenCV at (0, 0), so principal points move by 0.5 px at the boundary.
Undistorted images are extra copies for the method to read; the ground truth of every evaluation camera
stays the captured image with its own model.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from pivot_testbed.export.images import JPEG_QUALITY
from pivot_testbed.scene.enums import CameraModel
from pivot_testbed.scene.model import Intrinsics


def _opencv_matrix(intrinsics: Intrinsics) -> NDArray[np.float64]:
    """The calibration matrix with OpenCV's pixel origin (COLMAP cx, cy - 0.5)."""
    matrix = intrinsics.calibration_matrix.copy()
    matrix[0, 2] -= 0.5
    matrix[1, 2] -= 0.5
    return matrix


def _brown_coefficients(intrinsics: Intrinsics) -> NDArray[np.float64]:
    """OpenCV's (k1, k2, p1, p2, k3, k4, k5, k6) of a Brown-type COLMAP model."""
    d = intrinsics.distortion
    if intrinsics.model is CameraModel.SIMPLE_RADIAL:
        values = [d["k"], 0.0, 0.0, 0.0]
    elif intrinsics.model is CameraModel.RADIAL:
        values = [d["k1"], d["k2"], 0.0, 0.0]
    else:
        names = ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6")
        values = [d.get(name, 0.0) for name in names]
    return np.asarray(values + [0.0] * (8 - len(values)), dtype=np.float64)


@dataclass(frozen=True)
class Undistortion:
    """The PINHOLE camera an image is undistorted to, and OpenCV's remap tables for it."""

    source: Intrinsics
    pinhole: Intrinsics
    map_x: NDArray[np.float32] = field(repr=False, compare=False)
    map_y: NDArray[np.float32] = field(repr=False, compare=False)


def undistortion_for(intrinsics: Intrinsics) -> Undistortion:
    """Compute the PINHOLE camera (same size, valid pixels only) and the remap tables for `intrinsics`."""
    size = (intrinsics.width, intrinsics.height)
    matrix = _opencv_matrix(intrinsics)
    if intrinsics.model.is_fisheye:
        d = intrinsics.distortion
        coefficients = np.asarray([d["k1"], d["k2"], d["k3"], d["k4"]], dtype=np.float64)
        new_matrix = cv2.fisheye.estimateNewCameraMatrixForUndistortRectify(
            matrix, coefficients, size, np.eye(3), balance=0.0
        )
        map_x, map_y = cv2.fisheye.initUndistortRectifyMap(
            matrix, coefficients, np.eye(3), new_matrix, size, cv2.CV_32FC1
        )
    else:
        coefficients = _brown_coefficients(intrinsics)
        new_matrix, _ = cv2.getOptimalNewCameraMatrix(matrix, coefficients, size, 0.0, size)
        map_x, map_y = cv2.initUndistortRectifyMap(matrix, coefficients, None, new_matrix, size, cv2.CV_32FC1)
    pinhole = Intrinsics(
        model=CameraModel.PINHOLE,
        width=intrinsics.width,
        height=intrinsics.height,
        params=[
            float(new_matrix[0, 0]),
            float(new_matrix[1, 1]),
            float(new_matrix[0, 2]) + 0.5,
            float(new_matrix[1, 2]) + 0.5,
        ],
        source=intrinsics.source,
    )
    return Undistortion(
        source=intrinsics, pinhole=pinhole, map_x=np.asarray(map_x, np.float32), map_y=np.asarray(map_y, np.float32)
    )


def undistort_image(source: Path, target: Path, undistortion: Undistortion) -> None:
    """Write `source` undistorted (bilinear, as COLMAP's undistorter) to `target`."""
    image = cv2.imread(str(source), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise ValueError(f"{source}: not an image OpenCV can read")
    width, height = undistortion.source.width, undistortion.source.height
    if image.shape[:2] != (height, width):
        raise ValueError(f"{source}: image is {image.shape[1]}x{image.shape[0]}, its intrinsics say {width}x{height}")
    out = cv2.remap(image, undistortion.map_x, undistortion.map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    target.parent.mkdir(parents=True, exist_ok=True)
    params = [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY] if target.suffix.lower() in (".jpg", ".jpeg") else []
    if not cv2.imwrite(str(target), out, params):
        raise OSError(f"{target}: could not write the undistorted image")
