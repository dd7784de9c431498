"""Where in the image the detected corners fell: a 3x3 grid, so unconstrained edges can be flagged.

Lens distortion grows towards the edges; if no corner was ever seen near an edge or a corner of the
image, the model there is an extrapolation.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

CELL_NAMES = (
    ("top-left", "top", "top-right"),
    ("left", "centre", "right"),
    ("bottom-left", "bottom", "bottom-right"),
)


@dataclass(frozen=True)
class Coverage:
    """Corner counts in a 3x3 grid over the image (rows top to bottom, columns left to right)."""

    counts: tuple[tuple[int, ...], ...]
    """3 rows of 3 counts."""

    @property
    def empty_outer_cells(self) -> tuple[str, ...]:
        """Names of the outer cells (all but the centre) that no corner reached."""
        return tuple(
            CELL_NAMES[r][c] for r in range(3) for c in range(3) if (r, c) != (1, 1) and self.counts[r][c] == 0
        )

    @property
    def warning(self) -> str | None:
        """A sentence for the user when an outer cell is empty, else None."""
        empty = self.empty_outer_cells
        if not empty:
            return None
        return (
            f"detected corners never reached the {', '.join(empty)} of the image (3x3 grid): the distortion there "
            "is extrapolated; add views with the board near those edges"
        )


def corner_coverage(image_points: Sequence[NDArray[np.float64]], image_size: tuple[int, int]) -> Coverage:
    """Count corners (pixels, (N, 2) per view) per cell of a 3x3 grid over an image of `image_size` (W, H)."""
    width, height = image_size
    counts = np.zeros((3, 3), dtype=int)
    for points in image_points:
        xy = np.asarray(points, np.float64).reshape(-1, 2)
        col = np.clip((xy[:, 0] * 3 // width).astype(int), 0, 2)
        row = np.clip((xy[:, 1] * 3 // height).astype(int), 0, 2)
        np.add.at(counts, (row, col), 1)
    return Coverage(tuple(tuple(int(n) for n in row) for row in counts))
