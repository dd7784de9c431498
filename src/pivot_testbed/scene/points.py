"""The scene's sparse point cloud as a binary PLY (x y z as float32 in the ENU world, red green blue)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from numpy.typing import NDArray

from pivot_testbed.fsutil import atomic_write_bytes


@dataclass(frozen=True)
class PointCloud:
    """Points in the scene's ENU world (metres, (N, 3)) with 8-bit colours ((N, 3))."""

    positions_m: NDArray[np.float64]
    colors_rgb: NDArray[np.uint8]

    def __post_init__(self) -> None:
        if self.positions_m.ndim != 2 or self.positions_m.shape[1] != 3:
            raise ValueError(f"point positions must be (N, 3), got {self.positions_m.shape}")
        if self.colors_rgb.shape != self.positions_m.shape:
            raise ValueError(f"point colours must be (N, 3) like the positions, got {self.colors_rgb.shape}")

    def __len__(self) -> int:
        return len(self.positions_m)


def write_points_ply(path: str | Path, cloud: PointCloud) -> None:
    """Write a binary little-endian PLY atomically."""
    alpha = np.full((len(cloud), 1), 255, dtype=np.uint8)
    data = trimesh.PointCloud(cloud.positions_m, colors=np.hstack([cloud.colors_rgb, alpha])).export(file_type="ply")
    atomic_write_bytes(path, data)


def read_points_ply(path: str | Path) -> PointCloud:
    """Read a PLY point cloud (any PLY trimesh reads; faces, if any, are ignored)."""
    if not Path(path).is_file():
        raise FileNotFoundError(f"{path}: point cloud not found")
    try:
        with open(path, "rb") as handle:
            loaded = trimesh.load(handle, file_type="ply", process=False)
    except Exception as error:  # trimesh raises assorted types for a malformed file
        raise ValueError(f"{path}: not a readable PLY point cloud ({error})") from error
    vertices = np.asarray(getattr(loaded, "vertices", np.zeros((0, 3))), dtype=np.float64)
    colors = getattr(loaded, "colors", None)
    if colors is None or len(colors) != len(vertices):
        visual = getattr(loaded, "visual", None)
        colors = getattr(visual, "vertex_colors", None)
    rgb = np.full((len(vertices), 3), 128, np.uint8) if colors is None else np.asarray(colors)[:, :3].astype(np.uint8)
    return PointCloud(vertices.reshape(-1, 3), rgb.reshape(-1, 3))
