"""Scene builders for the export tests: the example scene with real JPEG images and a sparse point cloud."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from pivot_testbed.scene.enums import CameraModel, IntrinsicsSource
from pivot_testbed.scene.io import save_scene
from pivot_testbed.scene.model import Intrinsics, Scene
from pivot_testbed.scene.points import PointCloud, write_points_ply

POINTS = "sfm/points.ply"
FRAMES = 8


def write_scene(folder: Path, scene: Scene, with_points: bool = True) -> Path:
    """Write `scene` with one real JPEG per frame (a smooth pattern plus noise, distinct per frame)."""
    rng = np.random.default_rng(7)
    for number, frame in enumerate(scene.frames()):
        trajectory = scene.trajectory(frame.trajectory_name)
        intrinsics = next(iter(trajectory.intrinsics.values()))
        v, u = np.mgrid[0 : intrinsics.height, 0 : intrinsics.width]
        shade = np.full_like(u, number * 7 % 255)
        base = np.stack([u * 255 / intrinsics.width, v * 255 / intrinsics.height, shade], axis=-1)
        pixels = np.clip(base + rng.normal(0, 8, base.shape), 0, 255).astype(np.uint8)
        path = folder / frame.image
        path.parent.mkdir(parents=True, exist_ok=True)
        Image.fromarray(pixels).save(path, quality=90)
    if with_points:
        positions = rng.normal(0.0, 10.0, (64, 3))
        write_points_ply(folder / POINTS, PointCloud(positions, rng.integers(0, 255, (64, 3), dtype=np.uint8)))
        scene = scene.model_copy(update={"points": POINTS})
    save_scene(scene, folder)
    return folder


def with_fisheye(scene: Scene, trajectory: str) -> Scene:
    """`scene` with every intrinsics record of `trajectory` replaced by an OPENCV_FISHEYE camera."""
    trajectories = []
    for t in scene.trajectories:
        if t.name == trajectory:
            fisheye = {
                source: Intrinsics(
                    model=CameraModel.OPENCV_FISHEYE,
                    width=i.width,
                    height=i.height,
                    params=[i.fx, i.fy, i.cx, i.cy, 0.05, -0.01, 0.002, 0.0],
                    source=source,
                )
                for source, i in t.intrinsics.items()
            }
            t = t.model_copy(update={"intrinsics": fisheye})
        trajectories.append(t)
    return scene.model_copy(update={"trajectories": trajectories})


def without(scene: Scene, *, pose_source: str | None = None, intrinsics: IntrinsicsSource | None = None) -> Scene:
    """`scene` without one pose source (every frame) or one intrinsics source (every trajectory)."""
    trajectories = []
    for t in scene.trajectories:
        update: dict[str, object] = {}
        if intrinsics is not None:
            update["intrinsics"] = {s: i for s, i in t.intrinsics.items() if s is not intrinsics}
        if pose_source is not None:
            update["frames"] = [
                f.model_copy(
                    update={
                        "poses": {s: p for s, p in f.poses.items() if s.value != pose_source},
                        "registered": f.registered and pose_source != "optimized",
                    }
                )
                for f in t.frames
            ]
        trajectories.append(t.model_copy(update=update))
    return scene.model_copy(update={"trajectories": trajectories})
