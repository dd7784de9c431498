"""Matching plans: which image pairs COLMAP compares."""

from __future__ import annotations

import time
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

import pycolmap

from pivot_testbed.sfm.colmap_log import quiet_colmap

MATCHER_THREADS = 1
"""COLMAP's CPU matcher with several threads now and then returns fewer descriptor matches for a pair from
the same features (seen: 70 instead of 297 for the first image's pairs, in about 1 of 12 runs of the
built-in method's cache test on these 2 cores), so runs were not reproducible; one thread gave the same
matches in 70 of 70 runs, at about 1.6x the matching time."""


def feature_matching_options() -> pycolmap.FeatureMatchingOptions:
    """COLMAP's SIFT matching options with `MATCHER_THREADS`, for every matcher call of the package."""
    options = pycolmap.FeatureMatchingOptions()
    options.num_threads = MATCHER_THREADS
    return options


class MatchingPlan(StrEnum):
    EXHAUSTIVE = "exhaustive"
    """Every pair: quadratic, the reference."""
    SEQUENTIAL_SPATIAL = "sequential+spatial"
    """Sequential within each trajectory (images are named in capture order) plus spatial neighbours
    from the measured positions, across trajectories."""


@dataclass(frozen=True)
class MatchingOptions:
    sequential_overlap: int = 8
    """Neighbours in capture order matched with each image."""
    spatial_neighbors: int = 12
    """Nearest measured positions matched with each image (any trajectory)."""
    spatial_max_distance: float = 60.0
    """Farthest distance between two position priors at which their images count as spatial neighbours, in
    the priors' units (metres for `pivot process`, export units for the built-in method)."""

    def __post_init__(self) -> None:
        if self.sequential_overlap < 1:
            raise ValueError(f"MatchingOptions.sequential_overlap must be >= 1, got {self.sequential_overlap!r}")
        if self.spatial_neighbors < 0:
            raise ValueError(f"MatchingOptions.spatial_neighbors must be >= 0, got {self.spatial_neighbors!r}")
        if not self.spatial_max_distance > 0:
            raise ValueError(f"MatchingOptions.spatial_max_distance must be > 0, got {self.spatial_max_distance!r}")


def match(
    database_path: Path, plan: MatchingPlan, options: MatchingOptions = MatchingOptions(), seed: int = 0
) -> float:
    """Match features with `plan`, verifying with RANSAC seeded by `seed`; returns the time it took in seconds."""
    quiet_colmap()
    start = time.perf_counter()
    matching = feature_matching_options()
    verification = pycolmap.TwoViewGeometryOptions()
    verification.ransac.random_seed = seed
    cpu = pycolmap.Device.cpu
    if plan is MatchingPlan.EXHAUSTIVE:
        pycolmap.match_exhaustive(
            str(database_path), matching_options=matching, verification_options=verification, device=cpu
        )
    else:
        sequential = pycolmap.SequentialPairingOptions()
        sequential.overlap = options.sequential_overlap
        sequential.quadratic_overlap = False
        pycolmap.match_sequential(
            str(database_path),
            pairing_options=sequential,
            matching_options=matching,
            verification_options=verification,
            device=cpu,
        )
        if options.spatial_neighbors == 0:
            return time.perf_counter() - start
        spatial = pycolmap.SpatialPairingOptions()
        spatial.ignore_z = False  # drones fly at several altitudes: height separates views
        spatial.max_num_neighbors = options.spatial_neighbors
        spatial.max_distance = options.spatial_max_distance
        pycolmap.match_spatial(
            str(database_path),
            pairing_options=spatial,
            matching_options=matching,
            verification_options=verification,
            device=cpu,
        )
    return time.perf_counter() - start
