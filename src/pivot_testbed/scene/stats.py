"""Scene statistics: per-frame pose errors (measured vs optimized), per-trajectory and scene tables, and the
registration check. `process` fills them as its statistics stage, `compat.v1_import` after an import."""

from __future__ import annotations

import numpy as np

from pivot_testbed.geometry.arrays import aabb_diagonal_m
from pivot_testbed.geometry.errors import pose_errors, summarize
from pivot_testbed.scene.enums import IntrinsicsSource, PoseSource
from pivot_testbed.scene.model import (
    ErrorSummary,
    PoseErrors,
    RegistrationHealth,
    Scene,
    SceneStats,
    Trajectory,
    TrajectoryStats,
)


def _summary(values: list[float]) -> ErrorSummary | None:
    if not values:
        return None
    mean, median, rmse = summarize(values)
    return ErrorSummary(count=len(values), mean=mean, median=median, rmse=rmse)


def _frame_errors(trajectory: Trajectory) -> None:
    """Measured vs optimized errors on every registered frame that has both poses, and a measured rotation
    (a position-only frame's placeholder rotation has no error to state: such a frame gets none)."""
    frames = [
        f
        for f in trajectory.frames
        if f.registered and PoseSource.MEASURED in f.poses and not f.poses[PoseSource.MEASURED].rotation_unknown
    ]
    for frame in trajectory.frames:
        frame.errors = None
    if not frames:
        return
    errors = pose_errors(
        np.array([f.poses[PoseSource.MEASURED].matrix for f in frames]),
        np.array([f.poses[PoseSource.OPTIMIZED].matrix for f in frames]),
    )
    for i, frame in enumerate(frames):
        frame.errors = PoseErrors(
            reference=PoseSource.OPTIMIZED,
            compared=PoseSource.MEASURED,
            translation_m=float(errors.translation_m[i]),
            horizontal_m=float(errors.horizontal_m[i]),
            vertical_m=float(errors.vertical_m[i]),
            rotation_deg=float(errors.rotation_deg[i]),
            yaw_deg=float(errors.yaw_deg[i]),
            pitch_deg=float(errors.pitch_deg[i]),
            roll_deg=float(errors.roll_deg[i]),
            tilt_deg=float(errors.tilt_deg[i]),
            heading_deg=None if np.isnan(errors.heading_deg[i]) else float(errors.heading_deg[i]),
        )


def _trajectory_stats(trajectory: Trajectory) -> TrajectoryStats:
    registered = len(trajectory.registered_frames())
    intrinsics = trajectory.intrinsics.get(IntrinsicsSource.OPTIMIZED) or trajectory.intrinsics.get(
        IntrinsicsSource.CALIBRATED
    )
    with_errors = [f.errors for f in trajectory.frames if f.errors is not None]
    return TrajectoryStats(
        frames=len(trajectory.frames),
        registered=registered,
        registration_rate=registered / len(trajectory.frames) if trajectory.frames else 0.0,
        field_of_view_deg=None if intrinsics is None else intrinsics.field_of_view_deg(),
        translation_error_m=_summary([e.translation_m for e in with_errors]),
        rotation_error_deg=_summary([e.rotation_deg for e in with_errors]),
    )


def registration_health(scene: Scene, min_trajectory_rate: float, min_scene_rate: float) -> RegistrationHealth:
    """Which trajectories (and whether the scene) have fewer registered frames than the given shares."""
    below = {}
    for trajectory in scene.trajectories:
        rate = len(trajectory.registered_frames()) / len(trajectory.frames) if trajectory.frames else 0.0
        if rate < min_trajectory_rate:
            below[trajectory.name] = rate
    frames = sum(len(t.frames) for t in scene.trajectories)
    registered = sum(len(t.registered_frames()) for t in scene.trajectories)
    return RegistrationHealth(
        min_trajectory_rate=min_trajectory_rate,
        min_scene_rate=min_scene_rate,
        trajectories_below=below,
        scene_rate=registered / frames if frames else 0.0,
    )


def with_statistics(
    scene: Scene,
    min_trajectory_registration: float = 0.8,
    min_scene_registration: float = 0.9,
) -> Scene:
    """A copy of `scene` with its errors and statistics filled (the registration check at these shares).

    The copy is not validated again: `distance.scene_matrix.with_distances` adds the matrices and validates."""
    out = scene.model_copy(deep=True)
    for trajectory in out.trajectories:
        _frame_errors(trajectory)
        trajectory.stats = _trajectory_stats(trajectory)
    frames = sum(len(t.frames) for t in out.trajectories)
    registered_centres = np.array([f.poses[PoseSource.OPTIMIZED].position_m for f in out.frames() if f.registered])
    sfm = out.provenance.get("sfm", {})
    out.stats = SceneStats(
        frames=frames,
        registered=len(registered_centres),
        registration_rate=len(registered_centres) / frames if frames else 0.0,
        sparse_points=sfm.get("sparse_points"),
        aabb_diagonal_m=aabb_diagonal_m(registered_centres) if len(registered_centres) > 1 else None,
        mean_reprojection_error_px=sfm.get("mean_reprojection_error_px"),
        mean_track_length=sfm.get("mean_track_length"),
        registration_health=registration_health(out, min_trajectory_registration, min_scene_registration),
    )
    return out
