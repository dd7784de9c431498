"""Calibrate a camera from board views: read the input, find the board, fit, reject outliers, report.

`calibrate` takes images (arrays, a folder, or a video), `calibrate_detections` takes corners already
found; both return a `CalibrationResult` whose `intrinsics` are in COLMAP's conventions, ready for
`compat.v1_calibration.write_v1_calibration`.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pivot_testbed.calibration.boards import BoardSpec, CharucoSpec
from pivot_testbed.calibration.coverage import corner_coverage
from pivot_testbed.calibration.detect import BoardDetection, board_detector
from pivot_testbed.calibration.errors import CalibrationError
from pivot_testbed.calibration.fit import CalibrationModel, CameraFit, fit_camera
from pivot_testbed.calibration.rejection import RejectionRule
from pivot_testbed.calibration.result import CalibrationResult, ViewReport, ViewStatus, fit_to_intrinsics
from pivot_testbed.calibration.sources import is_video, iter_source, sharpness

DEFAULT_REJECTION = RejectionRule()
DEFAULT_MIN_VIEWS = 8
DEFAULT_STRIDE = 10
DEFAULT_BLUR_THRESHOLD = 50.0
"""Variance of the Laplacian (grey levels^2) under which a video frame counts as blurred."""


@dataclass(frozen=True)
class DetectedView:
    """A view in which a usable board was found."""

    name: str
    index: int
    detection: BoardDetection
    sharpness: float | None = None


def calibrate(
    source: str | os.PathLike[str] | Sequence[NDArray[np.generic]],
    board: BoardSpec,
    model: CalibrationModel | str = CalibrationModel.OPENCV,
    *,
    k3: bool = False,
    stride: int = DEFAULT_STRIDE,
    blur_threshold: float = DEFAULT_BLUR_THRESHOLD,
    min_views: int = DEFAULT_MIN_VIEWS,
    rejection: RejectionRule = DEFAULT_REJECTION,
) -> CalibrationResult:
    """Calibrate one camera from views of `board`.

    `source` is a sequence of images (grey, BGR or BGRA uint8 arrays, all one size), a folder of images
    (read in name order) or a video file (every `stride`-th frame; frames whose variance of the
    Laplacian is below `blur_threshold` are skipped as blurred). `model` is `opencv` (pinhole; k3 fitted
    only with `k3=True`) or `fisheye`. Views whose reprojection RMS is an outlier by `rejection` are
    dropped and the camera refitted. Raises `CalibrationError` on mixed image sizes (naming the file),
    when no board is found, or when fewer than `min_views` usable views remain.
    """
    model = CalibrationModel(model)
    _check_options(model, k3, min_views)
    detector = board_detector(board)
    video = isinstance(source, str | os.PathLike) and is_video(source)
    size: tuple[int, int] | None = None
    first = ""
    skipped: list[ViewReport] = []
    detected: list[DetectedView] = []
    sharpest = 0.0
    for image in iter_source(source, stride):
        height, width = image.gray.shape
        if size is None:
            size, first = (width, height), image.name
        elif (width, height) != size:
            raise CalibrationError(
                f"{image.name} is {width}x{height} but {first} is {size[0]}x{size[1]}: "
                "calibrate one camera mode at one image size at a time"
            )
        score = sharpness(image.gray) if video else None
        if score is not None:
            sharpest = max(sharpest, score)
            if score < blur_threshold:
                skipped.append(ViewReport(image.name, image.index, ViewStatus.BLURRED, sharpness=score))
                continue
        detection = detector(image.gray)
        if detection is None:
            skipped.append(ViewReport(image.name, image.index, ViewStatus.NO_BOARD, sharpness=score))
        elif not detection.usable:
            count = len(detection.object_points)
            skipped.append(ViewReport(image.name, image.index, ViewStatus.TOO_FEW_CORNERS, count, sharpness=score))
        else:
            detected.append(DetectedView(image.name, image.index, detection, score))
    if size is None:
        raise CalibrationError(
            f"calibration input {source} holds no frames" if video else "no images to calibrate from"
        )
    if not detected:
        raise CalibrationError(_nothing_found(board, skipped, video, blur_threshold, sharpest))
    return calibrate_detections(detected, size, model, k3=k3, min_views=min_views, rejection=rejection, skipped=skipped)


def _nothing_found(
    board: BoardSpec, skipped: Sequence[ViewReport], video: bool, blur_threshold: float, sharpest: float
) -> str:
    """Why no view had a usable board, for the error message."""
    blurred = sum(v.status is ViewStatus.BLURRED for v in skipped)
    if blurred == len(skipped):
        return (
            f"all {blurred} sampled video frames are blurred (variance of the Laplacian below {blur_threshold:g}; "
            f"the sharpest was {sharpest:.1f}); lower the blur threshold or use a sharper video"
        )
    noun = "sharp sampled video frames" if video else "images"
    message = f"no {board.label} found in any of the {len(skipped) - blurred} {noun}"
    partial = sum(v.status is ViewStatus.TOO_FEW_CORNERS for v in skipped)
    if partial:
        message += f" ({partial} showed only part of it, too few corners to use)"
    if blurred:
        message += f"; {blurred} more frames were skipped as blurred"
    if isinstance(board, CharucoSpec) and board.squares_y % 2 == 0 and not board.legacy_pattern:
        message += (
            "; a board with an even number of rows printed before OpenCV 4.6 or by calib.io needs the legacy pattern"
        )
    return message


def calibrate_detections(
    views: Sequence[DetectedView],
    image_size: tuple[int, int],
    model: CalibrationModel | str = CalibrationModel.OPENCV,
    *,
    k3: bool = False,
    min_views: int = DEFAULT_MIN_VIEWS,
    rejection: RejectionRule = DEFAULT_REJECTION,
    skipped: Sequence[ViewReport] = (),
) -> CalibrationResult:
    """Fit the camera to detected boards in images of `image_size` (W, H), rejecting outlier views.

    Each round fits all remaining views, rejects those above `rejection.threshold_px` of their RMS and
    refits, up to `rejection.max_rounds` rounds. `skipped` (views without a usable board) are only carried
    into the report.
    """
    model = CalibrationModel(model)
    _check_options(model, k3, min_views)
    if len(views) < min_views:
        raise CalibrationError(
            f"found a usable board in {len(views)} of {len(views) + len(skipped)} views; "
            f"at least {min_views} are needed"
        )
    active = list(views)
    reports: list[ViewReport] = list(skipped)
    fit = _fit(active, image_size, model, k3)
    for round_number in range(1, rejection.max_rounds + 1):
        outliers = rejection.outliers(fit.view_rms_px)
        if not outliers:
            break
        left = len(active) - len(outliers)
        if left < min_views:
            rejected_before = sum(r.status is ViewStatus.REJECTED for r in reports)
            threshold = rejection.threshold_px(fit.view_rms_px)
            raise CalibrationError(
                f"{len(views)} views had a usable board; rejecting {rejected_before + len(outliers)} as outliers "
                f"(reprojection RMS above {threshold:.2f} px) leaves {left}, and at least {min_views} are needed"
            )
        for i in outliers:
            reports.append(_report(active[i], ViewStatus.REJECTED, fit.view_rms_px[i], round_number))
        dropped = set(outliers)
        active = [view for i, view in enumerate(active) if i not in dropped]
        fit = _fit(active, image_size, model, k3)
    reports.extend(_report(view, ViewStatus.USED, rms) for view, rms in zip(active, fit.view_rms_px, strict=True))
    coverage = corner_coverage([view.detection.image_points for view in active], image_size)
    return CalibrationResult(
        intrinsics=fit_to_intrinsics(fit, image_size, model, k3),
        model=model,
        camera_matrix=fit.camera_matrix,
        dist_coeffs=fit.dist,
        rms_px=fit.rms_px,
        views=tuple(sorted(reports, key=lambda r: r.index)),
        coverage=coverage,
        warnings=() if coverage.warning is None else (coverage.warning,),
    )


def _check_options(model: CalibrationModel, k3: bool, min_views: int) -> None:
    if min_views < 3:
        raise ValueError(
            f"min_views must be at least 3 (a planar board needs 3 views to fix the intrinsics), got {min_views}"
        )
    if k3 and model is CalibrationModel.FISHEYE:
        raise ValueError("k3 applies to the opencv model only (the fisheye model always fits k1..k4)")


def _fit(views: Sequence[DetectedView], image_size: tuple[int, int], model: CalibrationModel, k3: bool) -> CameraFit:
    return fit_camera(
        [v.detection.object_points for v in views], [v.detection.image_points for v in views], image_size, model, k3
    )


def _report(view: DetectedView, status: ViewStatus, rms: float, round_number: int | None = None) -> ViewReport:
    return ViewReport(
        view.name, view.index, status, len(view.detection.object_points), rms, round_number, view.sharpness
    )
