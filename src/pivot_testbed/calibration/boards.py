"""Calibration board descriptions: a chessboard or a ChArUco board, sizes in metres.

Board coordinates: the board plane is z = 0, x along a row of squares, y along a column, metres.
A chessboard's inner corner (i, j) (column i, row j) is at (i, j) * square; a ChArUco board follows
OpenCV (`cv2.aruco.CharucoBoard`: origin at the board's outer top-left corner, first inner corner at
(square, square)). Only the square size sets the scale of the board poses; the intrinsics do not
depend on it.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import cv2

_SIZE = re.compile(r"^\s*(\d+)\s*[xX]\s*(\d+)\s*$")


def parse_grid(text: str, what: str = "board size") -> tuple[int, int]:
    """Parse `COLSxROWS` (e.g. `9x6`) into two positive integers."""
    match = _SIZE.match(text)
    if not match:
        raise ValueError(f"{what} {text!r} is not of the form COLSxROWS (e.g. 9x6)")
    cols, rows = int(match.group(1)), int(match.group(2))
    if cols < 1 or rows < 1:
        raise ValueError(f"{what} {text!r} must have at least 1 column and 1 row")
    return cols, rows


@dataclass(frozen=True)
class ChessboardSpec:
    """A chessboard, counted by its inner corners (where four squares meet)."""

    cols: int
    """Inner corners along a row (squares per row minus one)."""
    rows: int
    """Inner corners along a column."""
    square_m: float
    """Side of one square, metres."""

    def __post_init__(self) -> None:
        if self.cols < 2 or self.rows < 2:
            raise ValueError(f"a chessboard needs at least 2x2 inner corners, got {self.cols}x{self.rows}")
        if self.cols == self.rows:
            raise ValueError(
                f"a {self.cols}x{self.rows} chessboard is symmetric under a quarter turn, so its corner order is "
                "ambiguous; use a board with different inner-corner counts (e.g. 9x6)"
            )
        if not self.square_m > 0:
            raise ValueError(f"square size must be positive (metres), got {self.square_m}")

    @property
    def label(self) -> str:
        return f"{self.cols}x{self.rows} chessboard (inner corners, {self.square_m:g} m squares)"

    @classmethod
    def parse(cls, size: str, square_m: float) -> ChessboardSpec:
        """From `COLSxROWS` inner corners and the square side in metres."""
        cols, rows = parse_grid(size, "chessboard size")
        return cls(cols, rows, square_m)


@dataclass(frozen=True)
class CharucoSpec:
    """A ChArUco board: a chessboard with ArUco markers in its white squares."""

    dictionary: str
    """OpenCV predefined ArUco dictionary, e.g. `DICT_5X5_100` (the `DICT_` prefix is optional)."""
    squares_x: int
    """Squares along a row."""
    squares_y: int
    """Squares along a column."""
    square_m: float
    """Side of one chessboard square, metres."""
    marker_m: float
    """Side of one marker, metres (smaller than the square)."""
    legacy_pattern: bool = False
    """Boards from OpenCV < 4.6 or calib.io with an even number of rows use the legacy layout."""

    def __post_init__(self) -> None:
        dictionary_id(self.dictionary)
        if self.squares_x < 2 or self.squares_y < 2:
            raise ValueError(f"a ChArUco board needs at least 2x2 squares, got {self.squares_x}x{self.squares_y}")
        if not 0 < self.marker_m < self.square_m:
            raise ValueError(
                f"marker side ({self.marker_m} m) must be positive and smaller than the square side ({self.square_m} m)"
            )

    @property
    def label(self) -> str:
        legacy = ", legacy pattern" if self.legacy_pattern else ""
        return f"{self.squares_x}x{self.squares_y} ChArUco board ({self.dictionary}{legacy})"

    @classmethod
    def parse(cls, text: str, legacy_pattern: bool = False) -> CharucoSpec:
        """From `DICT:SQUARESXxSQUARESY:SQUARE_M:MARKER_M`, e.g. `DICT_5X5_100:8x6:0.035:0.026`."""
        parts = text.split(":")
        if len(parts) != 4:
            raise ValueError(
                f"ChArUco board {text!r} is not of the form DICT:SQUARESXxSQUARESY:SQUARE_M:MARKER_M "
                "(e.g. DICT_5X5_100:8x6:0.035:0.026)"
            )
        squares_x, squares_y = parse_grid(parts[1], "ChArUco squares")
        try:
            square_m, marker_m = float(parts[2]), float(parts[3])
        except ValueError as error:
            raise ValueError(f"ChArUco board {text!r}: square and marker sizes must be numbers (metres)") from error
        return cls(parts[0], squares_x, squares_y, square_m, marker_m, legacy_pattern)

    def opencv_board(self) -> cv2.aruco.CharucoBoard:
        """The matching `cv2.aruco.CharucoBoard`."""
        dictionary = cv2.aruco.getPredefinedDictionary(dictionary_id(self.dictionary))
        board = cv2.aruco.CharucoBoard((self.squares_x, self.squares_y), self.square_m, self.marker_m, dictionary)
        board.setLegacyPattern(self.legacy_pattern)
        return board


BoardSpec = ChessboardSpec | CharucoSpec


def dictionary_id(name: str) -> int:
    """The OpenCV id of a predefined ArUco dictionary, by name (`DICT_5X5_100` or `5x5_100`)."""
    key = name.strip().upper()
    key = key if key.startswith("DICT_") else f"DICT_{key}"
    value = getattr(cv2.aruco, key, None)
    if not isinstance(value, int):
        known = ", ".join(sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_")))
        raise ValueError(f"unknown ArUco dictionary {name!r}; known: {known}")
    return value
