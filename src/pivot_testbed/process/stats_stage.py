"""Stage 4, statistics: the scene's errors and tables (`scene.stats`), then its stored Chamfer matrices."""

from __future__ import annotations

from pivot_testbed.distance.scene_matrix import with_distances
from pivot_testbed.scene.model import Scene
from pivot_testbed.scene.stats import with_statistics


def run_stats_stage(
    scene: Scene,
    min_trajectory_registration: float = 0.8,
    min_scene_registration: float = 0.9,
) -> Scene:
    """Fill errors and statistics (with the registration check at these shares), and store the t / r / tr
    matrices for optimized and measured poses."""
    return with_distances(with_statistics(scene, min_trajectory_registration, min_scene_registration))
