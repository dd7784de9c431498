"""Directed pose-space Chamfer distances between trajectories."""

from pivot_testbed.distance.chamfer import (
    ChamferParams,
    PoseSet,
    Variant,
    chamfer_matrices,
    directed_chamfer,
    nearest_mean_distances,
    symmetric_chamfer,
)
from pivot_testbed.distance.scene_matrix import SceneDistances, scene_distances, scene_translation_scale_m

__all__ = [
    "ChamferParams",
    "PoseSet",
    "SceneDistances",
    "Variant",
    "chamfer_matrices",
    "directed_chamfer",
    "nearest_mean_distances",
    "scene_distances",
    "scene_translation_scale_m",
    "symmetric_chamfer",
]
