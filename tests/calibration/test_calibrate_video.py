"""Video input: frames sampled with a stride, blurred frames skipped and reported."""

from __future__ import annotations

from pathlib import Path

from pivot_testbed.calibration import ViewStatus, calibrate

from .calib_cases import BLURRED_FRAMES, CHESSBOARD, PINHOLE, assert_accurate


def test_video_stride_and_blur(calibration_video: Path) -> None:
    result = calibrate(calibration_video, CHESSBOARD, "opencv", stride=2)
    assert [v.index for v in result.views] == list(range(0, 28, 2))
    assert [v.name for v in result.views][:3] == ["frame 0", "frame 2", "frame 4"]
    blurred = [v for v in result.views if v.status is ViewStatus.BLURRED]
    assert [v.index for v in blurred] == list(BLURRED_FRAMES)
    assert all(v.sharpness is not None for v in result.views)
    sharp = [v.sharpness for v in result.views if v.status is not ViewStatus.BLURRED and v.sharpness is not None]
    assert max(v.sharpness or 0.0 for v in blurred) < 50.0 < min(sharp)
    assert len(result.used_views) >= 9
    assert all(v.index % 2 == 0 and v.index not in BLURRED_FRAMES for v in result.used_views)
    assert_accurate(result, PINHOLE)


def test_blur_threshold_zero_keeps_every_frame(calibration_video: Path) -> None:
    result = calibrate(calibration_video, CHESSBOARD, "opencv", stride=2, blur_threshold=0.0)
    assert not [v for v in result.views if v.status is ViewStatus.BLURRED]
    assert len(result.views) == 14
