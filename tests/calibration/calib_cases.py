"""The synthetic calibration cases the tests share: true cameras, boards, and small helpers.

True cameras are 960x720 in OpenCV's pixel convention (see `calib_synth`); a calibrated `Intrinsics`
(COLMAP convention) should give cx - 0.5 = true cx.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from pivot_testbed.calibration import CalibrationResult, CharucoSpec, ChessboardSpec

from .calib_synth import SyntheticCamera

Images = list[NDArray[np.uint8]]

PINHOLE = SyntheticCamera("opencv", 960, 720, 820.0, 817.5, 483.2, 356.4, (-0.12, 0.05, 0.001, -0.0008))
FISHEYE = SyntheticCamera("fisheye", 960, 720, 430.0, 428.5, 477.6, 362.3, (0.04, -0.02, 0.01, -0.004))
CHESSBOARD = ChessboardSpec(9, 6, 0.03)
CHARUCO = CharucoSpec("DICT_5X5_100", 10, 7, 0.028, 0.021)
BLURRED_FRAMES = (4, 10, 16)
"""Video frames (of 2 per view) replaced by a blurred copy; with stride 2 each is sampled."""


def write_images(folder: Path, images: Images, prefix: str = "view") -> list[Path]:
    """Write `images` as PNG files `<prefix>_000.png`, ... in `folder`."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for i, image in enumerate(images):
        path = folder / f"{prefix}_{i:03d}.png"
        cv2.imwrite(str(path), image)
        paths.append(path)
    return paths


def intrinsics_errors(result: CalibrationResult, camera: SyntheticCamera) -> dict[str, float]:
    """Relative focal errors and principal point errors (pixels) of a result against the true camera.

    The result's intrinsics are in COLMAP's convention, the true camera in OpenCV's: cx_colmap - 0.5 = cx.
    """
    i = result.intrinsics
    return {
        "fx_rel": i.fx / camera.fx - 1.0,
        "fy_rel": i.fy / camera.fy - 1.0,
        "cx_px": i.cx - 0.5 - camera.cx,
        "cy_px": i.cy - 0.5 - camera.cy,
        "rms_px": result.rms_px,
    }


def assert_accurate(result: CalibrationResult, camera: SyntheticCamera) -> dict[str, float]:
    """Focal lengths within 0.5 %, principal point within 1 px, reprojection RMS under 0.5 px."""
    errors = intrinsics_errors(result, camera)
    assert abs(errors["fx_rel"]) < 0.005 and abs(errors["fy_rel"]) < 0.005, errors
    assert abs(errors["cx_px"]) < 1.0 and abs(errors["cy_px"]) < 1.0, errors
    assert errors["rms_px"] < 0.5, errors
    print(f"{camera.model}: " + ", ".join(f"{k}={v:+.5f}" for k, v in errors.items()))
    return errors
