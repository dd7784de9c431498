"""Undistortion to PINHOLE: the undistorted pixel shows what the distorted camera saw along the same ray."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from pivot_testbed.export.nerfstudio import nerfstudio_camera
from pivot_testbed.export.undistort import undistort_image, undistortion_for
from pivot_testbed.scene.enums import CameraModel, IntrinsicsSource
from pivot_testbed.scene.model import Intrinsics

WIDTH, HEIGHT = 320, 240


def _ramp(path: Path) -> None:
    """A 16-bit image whose channels are the OpenCV pixel coordinates (x, y) times 100 (exact under bilinear)."""
    y, x = np.mgrid[0:HEIGHT, 0:WIDTH].astype(np.float64)
    cv2.imwrite(str(path), np.stack([x * 100, y * 100, np.zeros_like(x)], -1).astype(np.uint16))


@pytest.mark.parametrize(
    ("model", "params"),
    [
        (CameraModel.OPENCV, [260.0, 255.0, 161.0, 118.0, -0.12, 0.03, 0.001, -0.002]),
        (CameraModel.SIMPLE_RADIAL, [250.0, 160.0, 120.0, 0.08]),
        (CameraModel.OPENCV_FISHEYE, [200.0, 201.0, 158.5, 121.0, 0.05, -0.01, 0.002, 0.0]),
    ],
)
def test_undistorted_pixels_sample_the_distorted_image_along_the_same_ray(
    tmp_path: Path, model: CameraModel, params: list[float]
) -> None:
    intrinsics = Intrinsics(model=model, width=WIDTH, height=HEIGHT, params=params, source=IntrinsicsSource.CALIBRATED)
    undistortion = undistortion_for(intrinsics)
    pinhole = undistortion.pinhole
    assert pinhole.model is CameraModel.PINHOLE and (pinhole.width, pinhole.height) == (WIDTH, HEIGHT)
    _ramp(tmp_path / "in.png")
    undistort_image(tmp_path / "in.png", tmp_path / "out.png", undistortion)
    written = cv2.imread(str(tmp_path / "out.png"), cv2.IMREAD_UNCHANGED)
    assert written is not None
    out = written.astype(np.float64) / 100
    # Rays through interior pixel centres of the pinhole camera (COLMAP coordinates: centre = index + 0.5).
    rows, cols = np.mgrid[20:HEIGHT:40, 20:WIDTH:40]
    rays = np.stack(
        [(cols + 0.5 - pinhole.cx) / pinhole.fx, (rows + 0.5 - pinhole.cy) / pinhole.fy, np.ones(cols.shape)], -1
    ).reshape(-1, 1, 3)
    matrix = intrinsics.calibration_matrix - np.array([[0, 0, 0.5], [0, 0, 0.5], [0, 0, 0]])  # OpenCV origin
    zero = np.zeros(3)
    if model.is_fisheye:
        distorted, _ = cv2.fisheye.projectPoints(rays, zero, zero, matrix, np.asarray(params[4:]))
    else:
        coefficients = np.array([params[3], 0, 0, 0]) if model is CameraModel.SIMPLE_RADIAL else np.asarray(params[4:])
        distorted, _ = cv2.projectPoints(rays, zero, zero, matrix, coefficients)
    seen = out[rows.ravel(), cols.ravel(), :2]  # channels 0, 1 = x, y as written
    np.testing.assert_allclose(seen, distorted.reshape(-1, 2), atol=0.02)
    camera = nerfstudio_camera(pinhole)
    assert camera.camera_model == "PINHOLE" and camera.k1 == camera.p1 == 0.0


def test_nerfstudio_cannot_hold_rational_distortion() -> None:
    full = Intrinsics(
        model=CameraModel.FULL_OPENCV,
        width=WIDTH,
        height=HEIGHT,
        params=[250, 250, 160, 120, 0.1, 0.0, 0.0, 0.0, 0.01, 0.2, 0.0, 0.0],
        source=IntrinsicsSource.CALIBRATED,
    )
    with pytest.raises(ValueError, match="FULL_OPENCV with rational coefficients"):
        nerfstudio_camera(full)
    polynomial = full.model_copy(update={"params": [250, 250, 160, 120, 0.1, 0.02, 0.001, 0.0, 0.01, 0.0, 0.0, 0.0]})
    camera = nerfstudio_camera(polynomial)
    assert (camera.camera_model, camera.k1, camera.k2, camera.k3, camera.p1) == ("OPENCV", 0.1, 0.02, 0.01, 0.001)
