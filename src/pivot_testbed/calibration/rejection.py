"""Which views to drop as outliers: per-view reprojection RMS far above the others'."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

MAD_TO_SIGMA = 1.4826
"""Median absolute deviation to standard deviation, for normally distributed values."""


@dataclass(frozen=True)
class RejectionRule:
    """Reject views whose RMS is far above the median, recalibrating after each round.

    A view is an outlier when its RMS exceeds both median + `mad_factor` robust sigmas (1.4826 x the
    median absolute deviation) and `min_ratio` x the median. The second test keeps a very uniform set
    (MAD near zero) from losing good views to detection noise; both are scale-free, so the rule works
    the same for a 960-pixel test image and a 4K photo.
    """

    mad_factor: float = 3.0
    """Threshold in robust standard deviations above the median."""
    min_ratio: float = 2.0
    """A view is never rejected unless its RMS is also more than this many times the median."""
    max_rounds: int = 2
    """Reject-and-recalibrate rounds at most (0 disables rejection)."""

    def __post_init__(self) -> None:
        if self.mad_factor <= 0 or self.min_ratio < 1 or self.max_rounds < 0:
            raise ValueError(f"invalid {self}: need mad_factor > 0, min_ratio >= 1, max_rounds >= 0")

    def threshold_px(self, view_rms_px: Sequence[float]) -> float:
        """The RMS (pixels) above which a view is an outlier among `view_rms_px`."""
        values = np.asarray(view_rms_px, np.float64)
        median = float(np.median(values))
        mad = float(np.median(np.abs(values - median)))
        return max(median + self.mad_factor * MAD_TO_SIGMA * mad, self.min_ratio * median)

    def outliers(self, view_rms_px: Sequence[float]) -> list[int]:
        """Indices of the views above the threshold."""
        threshold = self.threshold_px(view_rms_px)
        return [i for i, rms in enumerate(view_rms_px) if rms > threshold]
