"""The built-in method's trained model: coloured points with their disc radii, kept in the work folder.

`points.npz` holds everything rendering needs and what a reader may want to analyse (per point: position,
colour, splat radius, reprojection error and track length for COLMAP points, fused depth samples for
dense points, which stage made it) plus the background: a mean colour and the map by direction;
`points.ply` is the same cloud for viewers (MeshLab, CloudCompare, `pivot view`). Positions are in the
export's world (its units).
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from enum import IntEnum
from pathlib import Path
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from pivot_testbed.bench.methods.builtin.environment import EnvironmentMap
from pivot_testbed.fsutil import atomic_write_bytes

POINTS_NPZ = "points.npz"
POINTS_PLY = "points.ply"


class PointStage(IntEnum):
    """Which stage made a point."""

    SPARSE = 0
    """COLMAP triangulation of SIFT matches."""
    DENSE = 1
    """Plane-sweep stereo, fused."""


@dataclass(frozen=True)
class TrainedCloud:
    """The coloured points a render splats, with their provenance."""

    xyz: NDArray[np.float64] = field(repr=False)
    """(N, 3) export-world positions."""
    rgb: NDArray[np.uint8] = field(repr=False)
    radius: NDArray[np.float64] = field(repr=False)
    """(N,) splat disc radius, export-world units."""
    stage: NDArray[np.uint8] = field(repr=False)
    """(N,) `PointStage` values."""
    error_px: NDArray[np.float64] = field(repr=False)
    """(N,) COLMAP reprojection error (pixels); NaN for dense points."""
    track_length: NDArray[np.int64] = field(repr=False)
    """(N,) images in the COLMAP track, or depth samples fused into a dense point."""
    background_rgb: NDArray[np.float32] = field(repr=False)
    """(3,) mean colour of the training images in [0, 1]: the image of a camera no point projects into."""
    environment: EnvironmentMap | None = field(default=None, repr=False)
    """The background by direction (sky, far terrain), or None when not learned."""

    def __post_init__(self) -> None:
        n = len(self.xyz)
        shapes = {
            "xyz": (self.xyz.shape, (n, 3)),
            "rgb": (self.rgb.shape, (n, 3)),
            "radius": (self.radius.shape, (n,)),
            "stage": (self.stage.shape, (n,)),
            "error_px": (self.error_px.shape, (n,)),
            "track_length": (self.track_length.shape, (n,)),
            "background_rgb": (self.background_rgb.shape, (3,)),
        }
        wrong = [f"{name} {got} (expected {want})" for name, (got, want) in shapes.items() if got != want]
        if wrong:
            raise ValueError(f"trained cloud arrays disagree: {', '.join(wrong)}")

    def __len__(self) -> int:
        return len(self.xyz)


def save_cloud(folder: Path, cloud: TrainedCloud) -> None:
    """Write `points.npz` and `points.ply` into `folder` (atomically each)."""
    arrays: dict[str, NDArray[Any]] = {
        "xyz": cloud.xyz,
        "rgb": cloud.rgb,
        "radius": cloud.radius,
        "stage": cloud.stage,
        "error_px": cloud.error_px,
        "track_length": cloud.track_length,
        "background_rgb": cloud.background_rgb,
    }
    if cloud.environment is not None:
        arrays["environment_rgb"] = cloud.environment.rgb
        arrays["environment_weight"] = cloud.environment.weight
        arrays["environment_cell_px"] = np.array(cloud.environment.cell_px)
    buffer = io.BytesIO()
    # (cast: numpy's stubs type the keyword after `file` as allow_pickle, which numpy 1.26 lacks)
    np.savez_compressed(buffer, **cast(dict[str, Any], arrays))
    atomic_write_bytes(folder / POINTS_NPZ, buffer.getvalue())
    atomic_write_bytes(folder / POINTS_PLY, _ply_bytes(cloud.xyz, cloud.rgb))


def _ply_bytes(xyz: NDArray[np.float64], rgb: NDArray[np.uint8]) -> bytes:
    """A binary little-endian PLY of coloured vertices (float x y z, uchar red green blue); empty clouds too."""
    vertices = np.empty(len(xyz), dtype=[("xyz", "<f4", 3), ("rgb", "u1", 3)])
    vertices["xyz"], vertices["rgb"] = xyz, rgb
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(xyz)}\n"
        "property float x\nproperty float y\nproperty float z\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\n"
        "end_header\n"
    )
    return header.encode("ascii") + vertices.tobytes()


def load_cloud(folder: Path) -> TrainedCloud:
    """Read what `save_cloud` wrote; FileNotFoundError (train first) or ValueError for a broken file."""
    path = folder / POINTS_NPZ
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no trained points (run train with this work folder first)")
    try:
        with np.load(path, allow_pickle=False) as data:
            environment = None
            if "environment_rgb" in data:
                environment = EnvironmentMap(
                    rgb=np.asarray(data["environment_rgb"], np.float32),
                    weight=np.asarray(data["environment_weight"], np.float32),
                    cell_px=int(data["environment_cell_px"]),
                )
            return TrainedCloud(
                xyz=np.asarray(data["xyz"], np.float64),
                rgb=np.asarray(data["rgb"], np.uint8),
                radius=np.asarray(data["radius"], np.float64),
                stage=np.asarray(data["stage"], np.uint8),
                error_px=np.asarray(data["error_px"], np.float64),
                track_length=np.asarray(data["track_length"], np.int64),
                background_rgb=np.asarray(data["background_rgb"], np.float32),
                environment=environment,
            )
    except (KeyError, OSError, ValueError) as error:
        raise ValueError(f"{path}: not a trained point cloud ({error})") from None
