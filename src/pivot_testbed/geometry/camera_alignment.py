"""The similarity of one set of camera centres onto another, the same whichever way it is fitted.

Why not Umeyama's scale alone: with noise in the points, its least-squares scale is shrunk (the fit of B onto A
and the fit of A onto B multiply to the squared correlation, below 1). The benchmarks fit in both directions:
the oracle places the true world by the condition's training cameras (condition -> truth), and BM2's decoupled
evaluation brings the reference cameras into the condition's frame (truth -> condition). With Umeyama's scale
those two do not undo each other, and an evaluation camera would land off the reference by the measured
poses' noise (0.15% of the scale on the tiny scene's measured poses: 4 dB of the oracle's PSNR). Here the
rotation is Umeyama's (the same in both directions), the scale is the ratio of the RMS spreads about the
centroids (Horn's symmetric scale), and the translation matches the centroids, so the fit of A onto B is exactly
the inverse of the fit of B onto A.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from pivot_testbed.geometry.alignment import Similarity, umeyama


def align_centres(source_m: NDArray[np.floating[Any]], target_m: NDArray[np.floating[Any]]) -> Similarity:
    """`target_from_source` of (N, 3) corresponding camera centres, with the symmetric scale (module docstring).

    Raises ValueError as `umeyama` does (fewer than 3 points, non-finite, collinear or coincident)."""
    source = np.asarray(source_m, dtype=np.float64)
    target = np.asarray(target_m, dtype=np.float64)
    rotation = umeyama(source, target, with_scale=False).rotation
    source_mean, target_mean = source.mean(axis=0), target.mean(axis=0)
    spread_source = float(np.sqrt(np.mean(np.sum((source - source_mean) ** 2, axis=1))))
    spread_target = float(np.sqrt(np.mean(np.sum((target - target_mean) ** 2, axis=1))))
    scale = spread_target / spread_source
    return Similarity(rotation=rotation, translation=target_mean - scale * rotation @ source_mean, scale=scale)


def residual_rms_m(
    target_from_source: Similarity, source_m: NDArray[np.floating[Any]], target_m: NDArray[np.floating[Any]]
) -> float:
    """RMS distance of the mapped (N, 3) `source_m` centres from their `target_m` centres (metres): what a
    fitted similarity leaves."""
    residuals = target_from_source.apply_points(np.asarray(source_m, dtype=np.float64)) - np.asarray(target_m)
    return float(np.sqrt(np.mean(np.sum(residuals**2, axis=1))))
