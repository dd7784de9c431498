"""The centre distances of the Chamfer distance are scipy's cdist bit for bit (computed without scipy.spatial)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.distance import cdist

from pivot_testbed.distance.chamfer import _euclidean


@pytest.mark.parametrize(("rows", "columns", "scale_m"), [(1, 1, 1.0), (50, 70, 1.0), (300, 200, 1e4), (9, 11, 1e-7)])
def test_centre_distances_equal_cdist_exactly(rows: int, columns: int, scale_m: float) -> None:
    rng = np.random.default_rng(7)
    a = rng.normal(size=(rows, 3)) * scale_m + 3.0 * scale_m  # offset: differences of nearby large numbers
    b = rng.normal(size=(columns, 3)) * scale_m
    assert np.array_equal(_euclidean(a, b), cdist(a, b))
