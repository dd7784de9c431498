"""Input the calibration cannot use fails with a CalibrationError that says why and names the file."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from pivot_testbed.calibration import CalibrationError, CharucoSpec, ChessboardSpec, calibrate

from .calib_cases import CHESSBOARD, Images, write_images


def _blank(count: int, shape: tuple[int, int] = (240, 320)) -> Images:
    """Noise images without a board."""
    rng = np.random.default_rng(0)
    return [np.clip(rng.normal(110, 20, shape), 0, 255).astype(np.uint8) for _ in range(count)]


def test_no_board_found() -> None:
    with pytest.raises(
        CalibrationError, match=r"no 9x6 chessboard \(inner corners, 0.03 m squares\) found in any of the 3"
    ):
        calibrate(_blank(3), CHESSBOARD)


def test_no_charuco_board_hints_at_the_legacy_pattern() -> None:
    board = CharucoSpec("DICT_4X4_50", 6, 4, 0.04, 0.03)
    with pytest.raises(CalibrationError, match=r"no 6x4 ChArUco board .* needs the legacy pattern"):
        calibrate(_blank(2), board)


def test_too_few_views(pinhole_images: Images) -> None:
    with pytest.raises(CalibrationError, match="found a usable board in 4 of 5 views; at least 8 are needed"):
        calibrate([*pinhole_images[:4], _blank(1, (720, 960))[0]], CHESSBOARD)
    with pytest.raises(ValueError, match="min_views must be at least 3"):
        calibrate(pinhole_images[:4], CHESSBOARD, min_views=2)
    with pytest.raises(ValueError, match="k3 applies to the opencv model only"):
        calibrate(pinhole_images[:4], CHESSBOARD, "fisheye", k3=True)


def test_mixed_image_sizes_name_the_file(pinhole_images: Images, tmp_path: Path) -> None:
    paths = write_images(tmp_path, pinhole_images[:4])
    cv2.imwrite(str(paths[2]), cv2.resize(pinhole_images[2], (640, 480)))
    with pytest.raises(CalibrationError, match=r"view_002\.png is 640x480 but view_000\.png is 960x720"):
        calibrate(tmp_path, CHESSBOARD)
    with pytest.raises(CalibrationError, match="image 1 is 320x240 but image 0 is 960x720"):
        calibrate([pinhole_images[0], _blank(1)[0]], CHESSBOARD)


def test_unreadable_inputs(tmp_path: Path) -> None:
    with pytest.raises(CalibrationError, match="does not exist"):
        calibrate(tmp_path / "missing", CHESSBOARD)
    with pytest.raises(CalibrationError, match="no images in"):
        calibrate(tmp_path, CHESSBOARD)
    (tmp_path / "broken.png").write_bytes(b"not a png")
    with pytest.raises(CalibrationError, match=r"broken\.png: not a readable image"):
        calibrate(tmp_path, CHESSBOARD)
    (tmp_path / "notes.txt").write_text("not a video")
    with pytest.raises(CalibrationError, match=r"notes\.txt: not a readable video"):
        calibrate(tmp_path / "notes.txt", CHESSBOARD)
    with pytest.raises(CalibrationError, match="no images to calibrate from"):
        calibrate([], CHESSBOARD)
    with pytest.raises(CalibrationError, match=r"image 0: expected 8-bit images \(uint8\), got float64"):
        calibrate([np.zeros((10, 10))], CHESSBOARD)
    with pytest.raises(CalibrationError, match=r"image 0: expected a grey .* got shape \(10, 10, 2\)"):
        calibrate([np.zeros((10, 10, 2), np.uint8)], CHESSBOARD)


def test_all_frames_blurred(calibration_video: Path) -> None:
    with pytest.raises(CalibrationError, match="all 14 sampled video frames are blurred"):
        calibrate(calibration_video, CHESSBOARD, stride=2, blur_threshold=1e6)


def test_board_specs() -> None:
    assert ChessboardSpec.parse("9x6", 0.025) == ChessboardSpec(9, 6, 0.025)
    assert ChessboardSpec.parse(" 7 X 5 ", 0.03) == ChessboardSpec(7, 5, 0.03)
    for size, message in (("9by6", "not of the form COLSxROWS"), ("1x6", "at least 2x2"), ("7x7", "symmetric")):
        with pytest.raises(ValueError, match=message):
            ChessboardSpec.parse(size, 0.03)
    with pytest.raises(ValueError, match="square size must be positive"):
        ChessboardSpec(9, 6, 0.0)
    spec = CharucoSpec.parse("5x5_100:10x7:0.028:0.021")
    assert spec == CharucoSpec("5x5_100", 10, 7, 0.028, 0.021)
    assert spec.opencv_board().getChessboardSize() == (10, 7)
    with pytest.raises(ValueError, match="unknown ArUco dictionary 'DICT_9X9_1'"):
        CharucoSpec("DICT_9X9_1", 10, 7, 0.028, 0.021)
    with pytest.raises(ValueError, match="must be positive and smaller than the square"):
        CharucoSpec("DICT_5X5_100", 10, 7, 0.028, 0.03)
    with pytest.raises(ValueError, match="not of the form DICT:SQUARESXxSQUARESY"):
        CharucoSpec.parse("DICT_5X5_100:10x7:0.028")
    with pytest.raises(ValueError, match="must be numbers"):
        CharucoSpec.parse("DICT_5X5_100:10x7:big:0.021")
