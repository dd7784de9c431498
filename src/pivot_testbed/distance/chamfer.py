"""Directed pose-space Chamfer distance between sets of camera poses.

    D(A -> B) = mean over a in A of the mean of the k smallest d(a, b), b in B

with, for camera-to-world poses a and b,

    d_t  = |t_a - t_b| / s_t                      (camera centres, metres / metres)
    d_r  = angle(R_a, R_b) / s_r                  (geodesic angle, degrees / degrees)
    d_tr = w_t d_t + w_r d_r

Each variant takes its own nearest neighbours (the k nearest in d_tr are not those in d_t). D says
how well the reference set B covers A: small when every evaluated pose has a close training pose.
The computation is exact, vectorized over chunks of A so that memory stays bounded
(`chunk_elements` distances at a time), and never loops over pairs in Python.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from enum import StrEnum
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
DEFAULT_CHUNK_ELEMENTS = 1 << 22
"""Pair distances held at once per variant (4 Mi doubles = 32 MiB)."""


def _skew_form(i: int, j: int) -> FloatArray:
    """W (9, 9) with vec(Ra) @ W @ vec(Rb) = (Ra^T Rb)[i, j] - (Ra^T Rb)[j, i], for row-major vec."""
    form = np.zeros((9, 9))
    for k in range(3):
        form[3 * k + i, 3 * k + j] += 1.0
        form[3 * k + j, 3 * k + i] -= 1.0
    return form


_SKEW_FORMS = tuple(_skew_form(i, j) for i, j in ((2, 1), (0, 2), (1, 0)))


class Variant(StrEnum):
    """Which pose distance d(a, b) the Chamfer distance averages."""

    T = "t"
    R = "r"
    TR = "tr"


@dataclass(frozen=True)
class ChamferParams:
    """Everything a Chamfer number depends on; stored and printed beside every value."""

    scale_t_m: float
    """s_t: translation normaliser (default: the scene's AABB diagonal of registered centres), metres."""
    scale_r_deg: float = 180.0
    """s_r: rotation normaliser, degrees."""
    k: int = 1
    """Nearest neighbours averaged per evaluated pose."""
    weight_t: float = 0.5
    weight_r: float = 0.5

    def __post_init__(self) -> None:
        if not (np.isfinite(self.scale_t_m) and self.scale_t_m > 0):
            raise ValueError(f"scale_t_m must be a positive number of metres, got {self.scale_t_m}")
        if not (np.isfinite(self.scale_r_deg) and self.scale_r_deg > 0):
            raise ValueError(f"scale_r_deg must be a positive number of degrees, got {self.scale_r_deg}")
        if self.k < 1:
            raise ValueError(f"k must be at least 1, got {self.k}")
        if self.weight_t < 0 or self.weight_r < 0 or self.weight_t + self.weight_r == 0:
            raise ValueError(f"weights must be non-negative and not both 0, got {self.weight_t}, {self.weight_r}")

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class PoseSet:
    """Camera centres (N, 3) in metres and flattened world-from-camera rotations (N, 9)."""

    centres_m: FloatArray
    rotations_flat: FloatArray

    @classmethod
    def from_poses(cls, world_from_cam: NDArray[np.floating[Any]]) -> PoseSet:
        poses = np.asarray(world_from_cam, dtype=np.float64)
        if poses.ndim != 3 or poses.shape[1:] != (4, 4):
            raise ValueError(f"expected poses of shape (N, 4, 4), got {poses.shape}")
        return cls(np.ascontiguousarray(poses[:, :3, 3]), np.ascontiguousarray(poses[:, :3, :3].reshape(-1, 9)))

    def __len__(self) -> int:
        return len(self.centres_m)

    def subset(self, index: NDArray[np.intp] | slice) -> PoseSet:
        return PoseSet(self.centres_m[index], self.rotations_flat[index])


def _euclidean(a: FloatArray, b: FloatArray) -> FloatArray:
    """|a_i - b_j| for all pairs, from each pair's difference: exact, unlike the |a|^2 + |b|^2 - 2ab expansion.

    Bit for bit scipy's `cdist` (the squares summed axis by axis, in order), without importing scipy.spatial
    (half a second of every `pivot distance`).
    """
    squared = np.zeros((len(a), len(b)))
    for axis in range(a.shape[1]):
        squared += np.subtract.outer(a[:, axis], b[:, axis]) ** 2
    return np.sqrt(squared)


def pair_distances(a: PoseSet, b: PoseSet, params: ChamferParams) -> dict[Variant, FloatArray]:
    """All pair distances d(a_i, b_j) for every variant, each (len(a), len(b)), normalised by the params."""
    d_t = _euclidean(a.centres_m, b.centres_m) / params.scale_t_m
    # With R = Ra^T Rb, trace R and the three entries of R - R^T are bilinear in the flattened rotations:
    # one matrix product each for all pairs. atan2 keeps full precision near 0 and 180 degrees.
    cos_angle = (a.rotations_flat @ b.rotations_flat.T - 1.0) / 2.0
    sin_sq = sum((a.rotations_flat @ (b.rotations_flat @ form.T).T) ** 2 for form in _SKEW_FORMS)
    d_r = np.degrees(np.arctan2(0.5 * np.sqrt(sin_sq), cos_angle)) / params.scale_r_deg
    return {Variant.T: d_t, Variant.R: d_r, Variant.TR: params.weight_t * d_t + params.weight_r * d_r}


def _mean_of_k_smallest(distances: FloatArray, k: int) -> FloatArray:
    if k == 1:
        return distances.min(axis=1)
    return np.partition(distances, k - 1, axis=1)[:, :k].mean(axis=1)


def _check_sets(a: PoseSet, b: PoseSet, k: int) -> None:
    if len(a) == 0:
        raise ValueError("directed Chamfer distance: the evaluated pose set A is empty")
    if len(b) == 0:
        raise ValueError("directed Chamfer distance: the reference pose set B is empty")
    if k > len(b):
        raise ValueError(f"directed Chamfer distance: k = {k} is larger than the reference set (|B| = {len(b)})")


def nearest_mean_distances(
    a: PoseSet, b: PoseSet, params: ChamferParams, chunk_elements: int = DEFAULT_CHUNK_ELEMENTS
) -> dict[Variant, FloatArray]:
    """Per evaluated pose a_i, the mean of its k smallest distances to B, for every variant: (len(a),)."""
    _check_sets(a, b, params.k)
    rows = max(1, chunk_elements // len(b))
    out = {variant: np.empty(len(a)) for variant in Variant}
    for start in range(0, len(a), rows):
        block = slice(start, start + rows)
        for variant, distances in pair_distances(a.subset(block), b, params).items():
            out[variant][block] = _mean_of_k_smallest(distances, params.k)
    return out


def directed_chamfer(
    poses_a: NDArray[np.floating[Any]],
    poses_b: NDArray[np.floating[Any]],
    params: ChamferParams,
    variant: Variant | str = Variant.TR,
) -> float:
    """D(A -> B) for (N, 4, 4) and (M, 4, 4) world-from-camera poses."""
    per_pose = nearest_mean_distances(PoseSet.from_poses(poses_a), PoseSet.from_poses(poses_b), params)
    return float(per_pose[Variant(variant)].mean())


def symmetric_chamfer(
    poses_a: NDArray[np.floating[Any]],
    poses_b: NDArray[np.floating[Any]],
    params: ChamferParams,
    variant: Variant | str = Variant.TR,
) -> float:
    """(D(A -> B) + D(B -> A)) / 2."""
    return 0.5 * (
        directed_chamfer(poses_a, poses_b, params, variant) + directed_chamfer(poses_b, poses_a, params, variant)
    )


def chamfer_matrices(
    groups: list[PoseSet], params: ChamferParams, chunk_elements: int = DEFAULT_CHUNK_ELEMENTS
) -> dict[Variant, FloatArray]:
    """Group-by-group directed Chamfer matrices: M[i, j] = D(groups[i] -> groups[j]) for every variant.

    All poses are stacked once; each chunk of evaluated poses is compared against every pose, and the
    k nearest are taken within each reference group's columns. Exact, and O(chunk x total) in memory.
    """
    if not groups:
        raise ValueError("chamfer_matrices: no pose groups given")
    for i, group in enumerate(groups):
        if len(group) == 0:
            raise ValueError(f"chamfer_matrices: group {i} has no poses")
        if len(group) < params.k:
            raise ValueError(f"chamfer_matrices: group {i} has {len(group)} poses, fewer than k = {params.k}")
    everything = PoseSet(
        np.concatenate([g.centres_m for g in groups]), np.concatenate([g.rotations_flat for g in groups])
    )
    bounds = np.cumsum([0] + [len(g) for g in groups])
    n_groups = len(groups)
    sums = {variant: np.zeros((n_groups, n_groups)) for variant in Variant}
    rows = max(1, chunk_elements // len(everything))
    for i in range(n_groups):
        for start in range(bounds[i], bounds[i + 1], rows):
            block = slice(start, min(start + rows, bounds[i + 1]))
            for variant, distances in pair_distances(everything.subset(block), everything, params).items():
                for j in range(n_groups):
                    nearest = _mean_of_k_smallest(distances[:, bounds[j] : bounds[j + 1]], params.k)
                    sums[variant][i, j] += nearest.sum()
    sizes = np.diff(bounds).astype(np.float64)[:, None]
    return {variant: total / sizes for variant, total in sums.items()}
