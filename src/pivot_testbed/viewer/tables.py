"""The numbers of the viewer's panels, as plain data: the scene table, per-trajectory rows, the Chamfer matrix.

Stored statistics (`Scene.stats`, `Trajectory.stats`, `Scene.distances`) are shown as stored; what a
scene does not store is computed here from its frames (and says so), so an unprocessed scene still
gets every panel.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from pivot_testbed.distance import SceneDistances, Variant, scene_distances
from pivot_testbed.distance.scene_matrix import aabb_diagonal_m
from pivot_testbed.geometry.errors import pose_errors
from pivot_testbed.scene.enums import IntrinsicsSource, PoseSource
from pivot_testbed.scene.model import DistanceMatrix, Scene, Trajectory
from pivot_testbed.viewer.layers import TrajectoryPoses

FOV_INTRINSICS = (IntrinsicsSource.OPTIMIZED, IntrinsicsSource.CALIBRATED, IntrinsicsSource.TRUE)
"""Whose intrinsics give a trajectory's field of view when its stats do not store one."""


@dataclass(frozen=True)
class SceneRow:
    """The PIVOT v1 scene-table columns; None where neither stored nor computable."""

    frames: int
    registered: int
    registration_rate: float
    sparse_points: int | None
    aabb_diagonal_m: float | None
    mean_reprojection_error_px: float | None
    stored: bool
    """Whether these come from the scene's stored statistics (else computed by the viewer)."""


@dataclass(frozen=True)
class TrajectoryRow:
    """One trajectory's line of the details table and its bubble in the error chart."""

    name: str
    frames: int
    registered: int
    registration_rate: float
    field_of_view_deg: tuple[float, float] | None
    """Horizontal and vertical field of view, degrees."""
    mean_translation_error_m: float | None
    mean_rotation_error_deg: float | None
    mean_tilt_error_deg: float | None = None
    """Mean angle between the measured and optimized optical axes (meaningful at nadir, unlike yaw / roll)."""
    mean_heading_error_deg: float | None = None
    """Mean absolute heading difference about the vertical (`geometry.errors`)."""


def scene_row(scene: Scene, trajectories: Sequence[TrajectoryPoses], cloud_points: int | None) -> SceneRow:
    """The scene table: the stored `SceneStats` if any, else computed (AABB of registered optimized centres)."""
    stats = scene.stats
    if stats is not None:
        return SceneRow(
            frames=stats.frames,
            registered=stats.registered,
            registration_rate=stats.registration_rate,
            sparse_points=stats.sparse_points if stats.sparse_points is not None else cloud_points,
            aabb_diagonal_m=stats.aabb_diagonal_m,
            mean_reprojection_error_px=stats.mean_reprojection_error_px,
            stored=True,
        )
    frames = sum(len(t) for t in trajectories)
    registered = sum(int(t.registered.sum()) for t in trajectories)
    centres = [t.world_from_cam[PoseSource.OPTIMIZED][t.registered, :3, 3] for t in trajectories]
    stacked = np.concatenate(centres) if centres else np.zeros((0, 3))
    return SceneRow(
        frames=frames,
        registered=registered,
        registration_rate=registered / frames if frames else 0.0,
        sparse_points=cloud_points,
        aabb_diagonal_m=aabb_diagonal_m(stacked) if len(stacked) else None,
        mean_reprojection_error_px=None,
        stored=False,
    )


def _finite_mean(values: np.ndarray) -> float | None:
    finite = values[np.isfinite(values)]
    return float(finite.mean()) if finite.size else None


def _field_of_view(trajectory: Trajectory) -> tuple[float, float] | None:
    for source in FOV_INTRINSICS:
        intrinsics = trajectory.intrinsics.get(source)
        if intrinsics is not None:
            return intrinsics.field_of_view_deg()
    return None


def _tilt_heading_deg(trajectory: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """Measured-vs-optimized tilt and absolute heading errors per frame (stored, else from the poses; NaN
    where a frame has neither)."""
    tilt, heading = np.full(len(trajectory.frames), np.nan), np.full(len(trajectory.frames), np.nan)
    for i, frame in enumerate(trajectory.frames):
        stored = frame.errors
        if (
            stored is not None
            and stored.reference is PoseSource.OPTIMIZED
            and stored.compared is PoseSource.MEASURED
            and stored.tilt_deg is not None
        ):
            tilt[i] = stored.tilt_deg
            heading[i] = np.nan if stored.heading_deg is None else abs(stored.heading_deg)
            continue
        measured, optimized = frame.pose(PoseSource.MEASURED), frame.pose(PoseSource.OPTIMIZED)
        position_only = measured is not None and measured.rotation_unknown
        if measured is not None and optimized is not None and not position_only:
            errors = pose_errors(measured.matrix, optimized.matrix)
            tilt[i], heading[i] = errors.tilt_deg[0], abs(errors.heading_deg[0])
    return tilt, heading


def trajectory_row(trajectory: Trajectory, poses: TrajectoryPoses) -> TrajectoryRow:
    """A trajectory's registration, field of view and mean errors: stored `TrajectoryStats` first, else computed."""
    stats = trajectory.stats
    frames = len(trajectory.frames)
    registered = int(poses.registered.sum())
    fov = stats.field_of_view_deg if stats is not None and stats.field_of_view_deg else _field_of_view(trajectory)
    translation = stats.translation_error_m if stats is not None else None
    rotation = stats.rotation_error_deg if stats is not None else None
    tilt, heading = _tilt_heading_deg(trajectory)
    return TrajectoryRow(
        name=trajectory.name,
        frames=stats.frames if stats is not None else frames,
        registered=stats.registered if stats is not None else registered,
        registration_rate=stats.registration_rate if stats is not None else (registered / frames if frames else 0.0),
        field_of_view_deg=fov,
        mean_translation_error_m=translation.mean if translation else _finite_mean(poses.translation_error_m),
        mean_rotation_error_deg=rotation.mean if rotation else _finite_mean(poses.rotation_error_deg),
        mean_tilt_error_deg=_finite_mean(tilt),
        mean_heading_error_deg=_finite_mean(heading),
    )


def _computed_distances(scene: Scene) -> SceneDistances:
    try:
        return scene_distances(scene, source=PoseSource.OPTIMIZED)
    except ValueError as error:
        measured = [f.poses[PoseSource.MEASURED].position_m for f in scene.frames() if PoseSource.MEASURED in f.poses]
        scale_t_m = aabb_diagonal_m(np.array(measured)) if measured else 0.0
        if scale_t_m <= 0:
            raise ValueError(f"no distance matrix: {error}") from None
        return scene_distances(scene, source=PoseSource.MEASURED, scale_t_m=scale_t_m)


def distance_matrices(scene: Scene) -> tuple[dict[Variant, DistanceMatrix], str | None]:
    """The directed Chamfer matrix of every variant, and why some are missing (None if none is).

    A stored matrix is used as stored (this package's before PIVOT v1's recorded ones, optimized poses
    preferred). Variants the scene does not store are computed, all at once, with the defaults of
    `pivot distance` (k = 1, the scene's s_t, s_r = 180 deg) on optimized poses; when no frame is
    registered, on measured poses with s_t = the AABB diagonal of the measured centres. Each record
    names the source and parameters it used.
    """
    matrices: dict[Variant, DistanceMatrix] = {}
    for variant in Variant:
        stored = [m for m in scene.distances if m.variant == variant.value]
        stored.sort(key=lambda m: (m.computed_by != "pivot_testbed", m.pose_source is not PoseSource.OPTIMIZED))
        if stored:
            matrices[variant] = stored[0]
    if len(matrices) == len(Variant):
        return matrices, None
    try:
        computed = _computed_distances(scene)
    except ValueError as error:
        return matrices, str(error)
    for record in computed.to_records():
        matrices.setdefault(Variant(record.variant), record)
    return matrices, None


def format_number(value: float | None, digits: int = 2, unit: str = "") -> str:
    """`value` with `digits` decimals and a unit, or an en dash where there is none."""
    if value is None or not math.isfinite(value):
        return "–"
    return f"{value:,.{digits}f}{' ' + unit if unit else ''}"
