"""Least-squares alignment of corresponding point sets (camera centres): Umeyama (1991), SE(3) or Sim(3).

S. Umeyama, "Least-squares estimation of transformation parameters between two point patterns",
IEEE TPAMI 13(4), 1991. Given corresponding points x_i (source) and y_i (target), it finds the rotation
R, translation t and (optionally) scale s minimizing sum_i |y_i - (s R x_i + t)|^2.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pivot_testbed.geometry.frames import make_pose

FloatArray = NDArray[np.float64]

DEGENERATE_RTOL = 1e-10
"""Second singular value of the cross-covariance, relative to the first, below which the points are
taken as collinear (the rotation about their line is then undetermined)."""


@dataclass(frozen=True, eq=False)
class Similarity:
    """A similarity transform `target_from_source`: p -> scale * rotation @ p + translation.

    `rotation` is a proper (3, 3) rotation, `translation` (3,) in the target frame's unit, `scale` > 0
    (1 for a rigid SE(3) transform).
    """

    rotation: FloatArray
    translation: FloatArray
    scale: float = 1.0

    @property
    def matrix(self) -> FloatArray:
        """The (4, 4) homogeneous matrix [s R | t; 0 0 0 1]."""
        return make_pose(self.scale * self.rotation, self.translation)

    def apply_points(self, points: NDArray[np.floating[Any]]) -> FloatArray:
        """Map (N, 3) (or (3,)) source points into the target frame: s R p + t."""
        return self.scale * np.asarray(points, dtype=np.float64) @ self.rotation.T + self.translation

    def apply_poses(self, world_from_cam: NDArray[np.floating[Any]]) -> FloatArray:
        """Map (N, 4, 4) (or (4, 4)) camera-to-world poses of the source world into the target world.

        Orientations are rotated (target_from_cam = R @ source_from_cam, camera axes unchanged) and camera
        centres mapped as points (scaled, rotated, translated); the results stay rigid transforms.
        """
        poses = np.asarray(world_from_cam, dtype=np.float64)
        if poses.shape[-2:] != (4, 4):
            raise ValueError(f"expected poses of shape (N, 4, 4) or (4, 4), got {poses.shape}")
        return make_pose(self.rotation @ poses[..., :3, :3], self.apply_points(poses[..., :3, 3]))


def umeyama(
    source_points: NDArray[np.floating[Any]], target_points: NDArray[np.floating[Any]], with_scale: bool
) -> Similarity:
    """Least-squares `target_from_source` transform of corresponding points (Umeyama 1991).

    Args:
        source_points: (N, 3) points, N >= 3 (e.g. camera centres of one pose source).
        target_points: (N, 3) corresponding points in the target frame.
        with_scale: estimate a scale (Sim(3)); otherwise the scale is 1 (SE(3)).

    Returns:
        The `Similarity` minimizing sum_i |target_i - (s R source_i + t)|^2. The reflection case is
        corrected as Umeyama does: S = diag(1, 1, -1) when det(U) det(V) < 0 in the SVD of the
        cross-covariance, so the rotation is always proper.

    Raises:
        ValueError: fewer than 3 points, mismatched or wrong shapes, non-finite values, or a degenerate
            configuration (either point set collinear or coincident).
    """
    source = np.asarray(source_points, dtype=np.float64)
    target = np.asarray(target_points, dtype=np.float64)
    if source.ndim != 2 or source.shape[1] != 3:
        raise ValueError(f"source_points must have shape (N, 3), got {source.shape}")
    if target.shape != source.shape:
        raise ValueError(f"target_points {target.shape} and source_points {source.shape} differ in shape")
    if len(source) < 3:
        raise ValueError(f"alignment needs at least 3 corresponding points, got {len(source)}")
    if not (np.all(np.isfinite(source)) and np.all(np.isfinite(target))):
        raise ValueError("points contain a non-finite value (NaN or infinity)")

    source_mean = source.mean(axis=0)
    target_mean = target.mean(axis=0)
    source_centred = source - source_mean
    target_centred = target - target_mean
    covariance = target_centred.T @ source_centred / len(source)  # Sigma_xy of Umeyama (target x source)
    u, singular_values, vt = np.linalg.svd(covariance)
    if singular_values[0] == 0.0 or singular_values[1] <= DEGENERATE_RTOL * singular_values[0]:
        raise ValueError(
            "degenerate point sets: the source or target points are collinear or coincident, "
            "so the rotation is undetermined"
        )
    correction = np.ones(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0.0:
        correction[2] = -1.0
    rotation = (u * correction) @ vt
    if with_scale:
        source_variance = float(np.mean(np.sum(source_centred**2, axis=1)))
        scale = float(np.dot(singular_values, correction)) / source_variance
    else:
        scale = 1.0
    translation = target_mean - scale * rotation @ source_mean
    return Similarity(rotation=rotation, translation=translation, scale=scale)
