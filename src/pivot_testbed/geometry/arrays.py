"""Input checks shared by the geometry functions, and the bounding-box size of a point set."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def finite_1d(name: str, values: ArrayLike) -> NDArray[np.float64]:
    """`values` as a 1-D float64 array (a scalar becomes one element); an error names `name` otherwise."""
    array = np.atleast_1d(np.asarray(values, dtype=np.float64))
    if array.ndim != 1:
        raise ValueError(f"{name} must be a scalar or a 1-D array, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} has a non-finite value")
    return array


def aabb_diagonal_m(centres_m: NDArray[np.float64]) -> float:
    """Diagonal of the axis-aligned bounding box of (N, 3) points, metres."""
    if len(centres_m) == 0:
        raise ValueError("cannot take the bounding box of no camera centres")
    return float(np.linalg.norm(centres_m.max(axis=0) - centres_m.min(axis=0)))
