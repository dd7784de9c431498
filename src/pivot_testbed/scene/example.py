"""A tiny pose-only scene (no images): three trajectories with true, measured and optimized poses.

Fast to build, for quick looks (`pivot demo --poses-only`) and for tests of everything that needs
poses but no pixels (distances, conditions, info).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from pivot_testbed.geometry.frames import look_at, make_pose
from pivot_testbed.scene.enums import (
    AltitudeBand,
    CameraDirection,
    CameraModel,
    CaptureMode,
    IntrinsicsSource,
    LensType,
    MandatoryLevel,
    MotionType,
    PoseSource,
)
from pivot_testbed.scene.model import (
    Frame,
    GeodeticOrigin,
    Intrinsics,
    Pose,
    Scene,
    Trajectory,
    TrajectoryMetadata,
)


def _metadata(motion: MotionType, band: AltitudeBand, closed: bool, direction: CameraDirection) -> TrajectoryMetadata:
    return TrajectoryMetadata(
        mandatory_level=MandatoryLevel.CORE,
        motion_type=motion,
        altitude_band=band,
        path_closed=closed,
        camera_direction=direction,
        lens_type=LensType.STANDARD_FOV,
        resolution=(320, 180),
        aspect_ratio="16:9",
        capture_mode=CaptureMode.VIDEO_FRAMES,
    )


def _intrinsics(source: IntrinsicsSource, focal_px: float) -> Intrinsics:
    return Intrinsics(
        model=CameraModel.OPENCV,
        width=320,
        height=180,
        params=[focal_px, focal_px, 160.0, 90.0, 0.01, 0.0, 0.0, 0.0],
        source=source,
    )


def _trajectory(
    name: str,
    metadata: TrajectoryMetadata,
    true_poses: np.ndarray,
    rng: np.random.Generator,
    unregistered: set[int],
) -> Trajectory:
    frames = []
    for index, world_from_cam in enumerate(true_poses):
        noisy_rotation = Rotation.from_rotvec(rng.normal(scale=np.radians(2.0), size=3)).as_matrix()
        measured = make_pose(world_from_cam[:3, :3] @ noisy_rotation, world_from_cam[:3, 3] + rng.normal(0, 1.5, 3))
        poses = {
            PoseSource.TRUE: Pose.from_matrix(world_from_cam),
            PoseSource.MEASURED: Pose.from_matrix(measured, np.diag([1.5**2, 1.5**2, 2.5**2])),
        }
        registered = index not in unregistered
        if registered:
            small_rotation = Rotation.from_rotvec(rng.normal(scale=np.radians(0.1), size=3)).as_matrix()
            optimized = make_pose(
                world_from_cam[:3, :3] @ small_rotation, world_from_cam[:3, 3] + rng.normal(0, 0.05, 3)
            )
            poses[PoseSource.OPTIMIZED] = Pose.from_matrix(optimized)
        frames.append(
            Frame(
                id=f"{name}/{index:04d}",
                image=f"images/{name}/{index:04d}.jpg",
                source_index=index,
                poses=poses,
                registered=registered,
            )
        )
    return Trajectory(
        name=name,
        metadata=metadata,
        intrinsics={
            IntrinsicsSource.TRUE: _intrinsics(IntrinsicsSource.TRUE, 250.0),
            IntrinsicsSource.CALIBRATED: _intrinsics(IntrinsicsSource.CALIBRATED, 246.0),
            IntrinsicsSource.OPTIMIZED: _intrinsics(IntrinsicsSource.OPTIMIZED, 249.6),
        },
        frames=frames,
    )


def example_scene(seed: int = 0, frames_per_trajectory: int = 24) -> Scene:
    """Inward orbits at 20 m and 35 m, an outward orbit and a traversal around a 60 m scene."""
    rng = np.random.default_rng(seed)
    n = frames_per_trajectory
    angles = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    target = np.zeros(3)

    def orbit(radius_m: float, height_m: float, outward: bool) -> np.ndarray:
        eyes = np.stack([radius_m * np.cos(angles), radius_m * np.sin(angles), np.full(n, height_m)], axis=1)
        looks = [2.0 * eye - np.array([0, 0, eye[2]]) if outward else target for eye in eyes]
        return np.array([look_at(eye, look) for eye, look in zip(eyes, looks, strict=True)])

    line = np.linspace(-25.0, 25.0, n)
    traversal = np.array([look_at([x, -20.0, 10.0], [x + 5.0, -20.0, 8.0]) for x in line])
    trajectories = [
        _trajectory(
            "orbit_inward_low",
            _metadata(MotionType.ORBIT, AltitudeBand.LOW, True, CameraDirection.SCENE_INWARD),
            orbit(30.0, 20.0, outward=False),
            rng,
            unregistered=set(),
        ),
        _trajectory(
            "orbit_inward_mid",
            _metadata(MotionType.ORBIT, AltitudeBand.MID, True, CameraDirection.SCENE_INWARD),
            orbit(30.0, 35.0, outward=False),
            rng,
            unregistered={3},
        ),
        _trajectory(
            "orbit_outward_low",
            _metadata(MotionType.ORBIT, AltitudeBand.LOW, True, CameraDirection.SCENE_OUTWARD),
            orbit(15.0, 15.0, outward=True),
            rng,
            unregistered={0, 1},
        ),
        _trajectory(
            "traversal_forward_low",
            _metadata(MotionType.TRAVERSAL, AltitudeBand.LOW, False, CameraDirection.ALONG_TRACK),
            traversal,
            rng,
            unregistered=set(),
        ),
    ]
    return Scene(
        name="example",
        origin=GeodeticOrigin(latitude_deg=46.5197, longitude_deg=6.5668, height_m=420.0),
        trajectories=trajectories,
        provenance={"generator": "pivot_testbed.scene.example", "seed": seed},
    )
