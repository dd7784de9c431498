"""Synthetic calibration data shared by the tests, rendered once per session with fixed seeds."""

from __future__ import annotations

from pathlib import Path

import av
import cv2
import pytest

from .calib_cases import BLURRED_FRAMES, CHARUCO, CHESSBOARD, FISHEYE, PINHOLE, Images
from .calib_synth import Sheet, View, charuco_sheet, chessboard_sheet, random_views, render_views


@pytest.fixture(scope="session")
def chess_sheet() -> Sheet:
    return chessboard_sheet(CHESSBOARD.cols, CHESSBOARD.rows, CHESSBOARD.square_m)


@pytest.fixture(scope="session")
def pinhole_views(chess_sheet: Sheet) -> list[View]:
    return random_views(PINHOLE, chess_sheet, 18, seed=1)


@pytest.fixture(scope="session")
def pinhole_images(chess_sheet: Sheet, pinhole_views: list[View]) -> Images:
    return render_views(PINHOLE, chess_sheet, pinhole_views, seed=100)


@pytest.fixture(scope="session")
def fisheye_images(chess_sheet: Sheet) -> Images:
    views = random_views(FISHEYE, chess_sheet, 18, seed=2)
    return render_views(FISHEYE, chess_sheet, views, seed=200)


@pytest.fixture(scope="session")
def charuco_images() -> Images:
    sheet = charuco_sheet(CHARUCO.opencv_board())
    views = random_views(PINHOLE, sheet, 20, seed=3, fill=(0.5, 0.8))
    return render_views(PINHOLE, sheet, views, seed=300)


@pytest.fixture(scope="session")
def calibration_video(tmp_path_factory: pytest.TempPathFactory, pinhole_images: Images) -> Path:
    """An H.264 MP4 of the first 14 pinhole views, each shown for 2 frames, 3 sampled frames blurred."""
    frames = [image for image in pinhole_images[:14] for _ in range(2)]
    for number in BLURRED_FRAMES:
        frames[number] = cv2.GaussianBlur(frames[number], (0, 0), 3.0)
    path = tmp_path_factory.mktemp("video") / "calibration.mp4"
    with av.open(str(path), "w") as container:
        stream = container.add_stream("libx264", rate=10)
        stream.width, stream.height, stream.pix_fmt = PINHOLE.width, PINHOLE.height, "yuv420p"
        stream.options = {"crf": "16", "preset": "veryfast", "threads": "1"}
        for frame in frames:
            video_frame = av.VideoFrame.from_ndarray(cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR), format="bgr24")
            container.mux(stream.encode(video_frame))
        container.mux(stream.encode())
    return path
