"""Find a calibration board in a grey image: sub-pixel corner positions and their board coordinates.

Image points use OpenCV's pixel convention (the centre of the top-left pixel is (0, 0)); object points
are board coordinates in metres (see `boards`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from pivot_testbed.calibration.boards import BoardSpec, CharucoSpec, ChessboardSpec

MIN_CORNERS_PER_VIEW = 6
"""Fewest corners (not all on one line) that a view needs to constrain its own pose."""

_CLASSIC_FLAGS = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_FAST_CHECK
_SB_FLAGS = cv2.CALIB_CB_ACCURACY | cv2.CALIB_CB_NORMALIZE_IMAGE
SB_MAX_SIDE_PX = 1280
"""The fallback detector runs on a copy downscaled to at most this side (its cost grows steeply with size:
about 17 s on a 4K frame without a board); its corners are then refined at full resolution."""
_SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 50, 1e-4)


@dataclass(frozen=True)
class BoardDetection:
    """The board corners found in one image."""

    image_points: NDArray[np.float64]
    """(N, 2) pixels, OpenCV convention."""
    object_points: NDArray[np.float64]
    """(N, 3) board coordinates, metres (z = 0)."""

    @property
    def usable(self) -> bool:
        """Enough corners, spanning both board directions, to constrain a view."""
        if len(self.object_points) < MIN_CORNERS_PER_VIEW:
            return False
        centred = self.object_points[:, :2] - self.object_points[:, :2].mean(axis=0)
        singular = np.linalg.svd(centred, compute_uv=False)
        return bool(singular[1] > 1e-6 * singular[0])


Detector = Callable[[NDArray[np.uint8]], BoardDetection | None]
"""Finds a board in a grey (H, W) uint8 image, or returns None."""


def board_detector(board: BoardSpec) -> Detector:
    """A detector for `board` (built once, used on every image)."""
    if isinstance(board, ChessboardSpec):
        return _chessboard_detector(board)
    return _charuco_detector(board)


def _chessboard_detector(board: ChessboardSpec) -> Detector:
    pattern = (board.cols, board.rows)
    object_points = np.zeros((board.rows * board.cols, 3))
    grid = np.mgrid[0 : board.cols, 0 : board.rows].T.reshape(-1, 2)
    object_points[:, :2] = grid * board.square_m

    def detect(gray: NDArray[np.uint8]) -> BoardDetection | None:
        corners = _find_chessboard(gray, pattern)
        if corners is None:
            return None
        half = _subpix_half_window(corners.reshape(board.rows, board.cols, 2))
        refined = cv2.cornerSubPix(gray, corners.reshape(-1, 1, 2), (half, half), (-1, -1), _SUBPIX_CRITERIA)
        return BoardDetection(np.asarray(refined, np.float64).reshape(-1, 2), object_points.copy())

    return detect


def _find_chessboard(gray: NDArray[np.uint8], pattern: tuple[int, int]) -> NDArray[np.float32] | None:
    """Rough corners (N, 2), row by row: OpenCV's classic detector, else the sector-based one (SB).

    The classic detector is fast and, refined with cornerSubPix, the more accurate; SB finds boards it
    misses (blur, strong distortion, uneven light).
    """
    found, corners = cv2.findChessboardCorners(gray, pattern, flags=_CLASSIC_FLAGS)
    if found:
        return np.asarray(corners, np.float32).reshape(-1, 2)
    height, width = gray.shape
    scale = min(1.0, SB_MAX_SIDE_PX / max(height, width))
    small_size = (max(1, round(width * scale)), max(1, round(height * scale)))
    small = gray if scale == 1.0 else cv2.resize(gray, small_size, interpolation=cv2.INTER_AREA)
    found, corners = cv2.findChessboardCornersSB(small, pattern, flags=_SB_FLAGS)
    if not found:
        return None
    # Pixel centres sit at integers in both images: x_full + 0.5 = (x_small + 0.5) * width / small_width.
    factor = np.array([width / small.shape[1], height / small.shape[0]], np.float32)
    return ((np.asarray(corners, np.float32).reshape(-1, 2) + 0.5) * factor - 0.5).astype(np.float32)


def _subpix_half_window(grid: NDArray[np.float32]) -> int:
    """Half-size of the cornerSubPix window: about a third of the smallest corner spacing, 2 to 10 px.

    The window must stay inside the squares around a corner, so it shrinks for small or foreshortened boards.
    """
    along_rows = np.linalg.norm(np.diff(grid, axis=1), axis=-1).min()
    along_cols = np.linalg.norm(np.diff(grid, axis=0), axis=-1).min()
    return int(np.clip(round(min(along_rows, along_cols) / 3.0), 2, 10))


def _charuco_detector(board: CharucoSpec) -> Detector:
    opencv_board = board.opencv_board()
    detector = cv2.aruco.CharucoDetector(opencv_board)
    board_corners = np.asarray(opencv_board.getChessboardCorners(), np.float64).reshape(-1, 3)

    def detect(gray: NDArray[np.uint8]) -> BoardDetection | None:
        corners, ids, _, _ = detector.detectBoard(gray)
        if corners is None or ids is None or len(ids) == 0:
            return None
        image_points = np.asarray(corners, np.float64).reshape(-1, 2)
        return BoardDetection(image_points, board_corners[np.asarray(ids, int).ravel()])

    return detect
