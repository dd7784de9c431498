"""What a COLMAP model says, in the package's vocabulary: `world_from_cam` poses, intrinsics, points."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pycolmap
from numpy.typing import NDArray

from pivot_testbed.geometry.alignment import Similarity
from pivot_testbed.geometry.frames import invert_pose
from pivot_testbed.scene.enums import CameraModel, IntrinsicsSource
from pivot_testbed.scene.model import Intrinsics
from pivot_testbed.scene.points import PointCloud


@dataclass(frozen=True)
class SfmResult:
    """A COLMAP model read back: poses by image name, intrinsics by camera id, the sparse points."""

    world_from_cam: dict[str, NDArray[np.float64]]
    """Registered images (name below the image root) -> (4, 4) camera-to-world, OpenCV axes."""
    camera_of_image: dict[str, int]
    intrinsics: dict[int, Intrinsics]
    """COLMAP camera id -> refined intrinsics (source `optimized`)."""
    points: PointCloud
    point_errors_px: NDArray[np.float64]
    track_lengths: NDArray[np.int64]
    mean_reprojection_error_px: float
    mean_track_length: float


def read_model(model_dir: Path) -> SfmResult:
    """Read a binary (or text) COLMAP model folder."""
    reconstruction = pycolmap.Reconstruction(str(model_dir))
    poses: dict[str, NDArray[np.float64]] = {}
    cameras: dict[str, int] = {}
    for image in reconstruction.images.values():
        if not image.has_pose:
            continue
        cam_from_world = np.eye(4)
        cam_from_world[:3, :] = image.cam_from_world().matrix()
        poses[image.name] = invert_pose(cam_from_world)
        cameras[image.name] = image.camera_id
    intrinsics = {
        camera_id: Intrinsics(
            model=CameraModel(camera.model.name),
            width=camera.width,
            height=camera.height,
            params=[float(p) for p in camera.params],
            source=IntrinsicsSource.OPTIMIZED,
        )
        for camera_id, camera in reconstruction.cameras.items()
    }
    points = list(reconstruction.points3D.values())
    positions = np.array([p.xyz for p in points], dtype=np.float64).reshape(-1, 3)
    colors = np.array([p.color for p in points], dtype=np.uint8).reshape(-1, 3)
    errors = np.array([p.error for p in points], dtype=np.float64)
    tracks = np.array([p.track.length() for p in points], dtype=np.int64)
    return SfmResult(
        world_from_cam=poses,
        camera_of_image=cameras,
        intrinsics=intrinsics,
        points=PointCloud(positions, colors),
        point_errors_px=errors,
        track_lengths=tracks,
        mean_reprojection_error_px=float(reconstruction.compute_mean_reprojection_error()),
        mean_track_length=float(reconstruction.compute_mean_track_length()),
    )


def transform_model(model_dir: Path, world_from_model: Similarity) -> None:
    """Move a COLMAP model on disk (cameras' poses and points) by a similarity, in place."""
    reconstruction = pycolmap.Reconstruction(str(model_dir))
    reconstruction.transform(pycolmap.Sim3d(world_from_model.matrix[:3, :]))
    reconstruction.write(str(model_dir))
