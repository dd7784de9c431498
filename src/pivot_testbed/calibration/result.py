"""What a calibration returns: the intrinsics (COLMAP conventions) and a report on every view."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray

from pivot_testbed.calibration.coverage import Coverage
from pivot_testbed.calibration.fit import CalibrationModel, CameraFit
from pivot_testbed.geometry.camera_models import PIXEL_CENTRE_OFFSET
from pivot_testbed.scene.enums import CameraModel, IntrinsicsSource
from pivot_testbed.scene.model import Intrinsics


class ViewStatus(StrEnum):
    """What became of one candidate view."""

    USED = "used"
    """In the final calibration."""
    REJECTED = "rejected"
    """Board found, but its reprojection RMS made it an outlier; left out of the final calibration."""
    NO_BOARD = "no board"
    """No board found in the image."""
    TOO_FEW_CORNERS = "too few corners"
    """A partial (ChArUco) board with too few, or only collinear, corners."""
    BLURRED = "blurred"
    """A video frame skipped because its sharpness was below the threshold."""


@dataclass(frozen=True)
class ViewReport:
    """One candidate view and what became of it."""

    name: str
    """File name, `frame N` (video) or `image N` (arrays)."""
    index: int
    """Position in the input (video frame number, or position in name order)."""
    status: ViewStatus
    corners: int = 0
    """Corners detected (0 when no board was found)."""
    rms_px: float | None = None
    """Reprojection RMS of this view (pixels): in the final calibration if used, in the calibration that
    rejected it if rejected; None for views without a board."""
    rejection_round: int | None = None
    """For rejected views: the round (1, 2, ...) that rejected it."""
    sharpness: float | None = None
    """Variance of the Laplacian (grey levels^2), for video frames."""


@dataclass(frozen=True)
class CalibrationResult:
    """A calibrated camera, with how it was obtained."""

    intrinsics: Intrinsics
    """COLMAP model and parameter order, COLMAP pixel convention (top-left pixel centre at (0.5, 0.5)),
    source `calibrated`, `rms_px` = the overall RMS."""
    model: CalibrationModel
    camera_matrix: NDArray[np.float64]
    """(3, 3) K in OpenCV's pixel convention (top-left pixel centre at (0, 0)), for use with OpenCV."""
    dist_coeffs: NDArray[np.float64]
    """OpenCV distortion vector: pinhole (5,) k1 k2 p1 p2 k3, fisheye (4,) k1 k2 k3 k4."""
    rms_px: float
    """Reprojection RMS over every corner of the used views, pixels."""
    views: tuple[ViewReport, ...]
    """Every candidate view, in input order."""
    coverage: Coverage
    """Where the corners of the used views fell."""
    warnings: tuple[str, ...]

    @property
    def used_views(self) -> tuple[ViewReport, ...]:
        return tuple(v for v in self.views if v.status is ViewStatus.USED)

    @property
    def rejected_views(self) -> tuple[ViewReport, ...]:
        return tuple(v for v in self.views if v.status is ViewStatus.REJECTED)


def fit_to_intrinsics(fit: CameraFit, image_size: tuple[int, int], model: CalibrationModel, k3: bool) -> Intrinsics:
    """The COLMAP intrinsics of an OpenCV fit: principal point moved by +0.5 px to COLMAP's convention.

    Pinhole without k3 gives `OPENCV` (k1 k2 p1 p2); with k3, `FULL_OPENCV` (k1 k2 p1 p2 k3 0 0 0);
    fisheye gives `OPENCV_FISHEYE` (k1 k2 k3 k4).
    """
    K = fit.camera_matrix
    pinhole = [
        float(K[0, 0]),
        float(K[1, 1]),
        float(K[0, 2]) + PIXEL_CENTRE_OFFSET,
        float(K[1, 2]) + PIXEL_CENTRE_OFFSET,
    ]
    dist = [float(d) for d in fit.dist]
    if model is CalibrationModel.FISHEYE:
        camera_model, params = CameraModel.OPENCV_FISHEYE, pinhole + dist[:4]
    elif k3:
        camera_model, params = CameraModel.FULL_OPENCV, pinhole + dist[:5] + [0.0, 0.0, 0.0]
    else:
        camera_model, params = CameraModel.OPENCV, pinhole + dist[:4]
    width, height = image_size
    return Intrinsics(
        model=camera_model,
        width=width,
        height=height,
        params=params,
        source=IntrinsicsSource.CALIBRATED,
        rms_px=fit.rms_px,
    )
