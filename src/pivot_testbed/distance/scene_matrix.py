"""Trajectory-by-trajectory Chamfer matrices of a scene, with the scene's own normalisation."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pivot_testbed.distance.chamfer import ChamferParams, FloatArray, PoseSet, Variant, chamfer_matrices
from pivot_testbed.geometry.arrays import aabb_diagonal_m as aabb_diagonal_m  # the scene's s_t is one
from pivot_testbed.scene.enums import PoseSource
from pivot_testbed.scene.model import DistanceMatrix, Scene, Trajectory


def scene_translation_scale_m(scene: Scene) -> float:
    """The scene's s_t: its stored AABB diagonal, else that of its registered (optimized) camera centres."""
    if scene.stats is not None and scene.stats.aabb_diagonal_m is not None:
        return scene.stats.aabb_diagonal_m
    centres = [f.poses[PoseSource.OPTIMIZED].position_m for f in scene.frames() if f.registered]
    if not centres:
        raise ValueError(
            f"scene {scene.name!r} has no registered frames and no stored translation scale: give one explicitly"
        )
    scale = aabb_diagonal_m(np.array(centres))
    if scale <= 0:
        raise ValueError(f"scene {scene.name!r}: all registered camera centres coincide; give a translation scale")
    return scale


def trajectory_pose_set(trajectory: Trajectory, source: PoseSource) -> PoseSet:
    """The trajectory's poses of `source`, in frame order (frames without that source are left out, and so are
    position-only measured poses, `Pose.rotation_unknown`: their placeholder rotation would enter r and tr)."""
    poses = [
        f.poses[source].matrix for f in trajectory.frames if source in f.poses and not f.poses[source].rotation_unknown
    ]
    return PoseSet.from_poses(np.array(poses).reshape(-1, 4, 4))


@dataclass(frozen=True)
class SceneDistances:
    """D(row -> column) for every pair of trajectories of a scene, every variant, one pose source."""

    pose_source: PoseSource
    params: ChamferParams
    trajectories: list[str]
    matrices: dict[Variant, FloatArray]
    skipped: dict[str, str]

    def to_records(self) -> list[DistanceMatrix]:
        return [
            DistanceMatrix(
                variant=variant.value,
                pose_source=self.pose_source,
                k=self.params.k,
                scale_t_m=self.params.scale_t_m,
                scale_r_deg=self.params.scale_r_deg,
                weight_t=self.params.weight_t,
                weight_r=self.params.weight_r,
                rows=self.trajectories,
                columns=self.trajectories,
                values=matrix.tolist(),
                skipped=self.skipped,
            )
            for variant, matrix in self.matrices.items()
        ]


def scene_distances(
    scene: Scene,
    source: PoseSource = PoseSource.OPTIMIZED,
    k: int = 1,
    scale_t_m: float | None = None,
    scale_r_deg: float = 180.0,
    weights: tuple[float, float] = (0.5, 0.5),
) -> SceneDistances:
    """Chamfer matrices between the scene's trajectories; trajectories with fewer than k poses are skipped."""
    params = ChamferParams(
        scale_t_m=scene_translation_scale_m(scene) if scale_t_m is None else scale_t_m,
        scale_r_deg=scale_r_deg,
        k=k,
        weight_t=weights[0],
        weight_r=weights[1],
    )
    names: list[str] = []
    groups: list[PoseSet] = []
    skipped: dict[str, str] = {}
    for trajectory in scene.trajectories:
        group = trajectory_pose_set(trajectory, source)
        if len(group) < k:
            skipped[trajectory.name] = f"{len(group)} frames with a {source.value} pose, fewer than k = {k}"
            continue
        names.append(trajectory.name)
        groups.append(group)
    if not groups:
        raise ValueError(f"scene {scene.name!r}: no trajectory has at least k = {k} frames with a {source.value} pose")
    return SceneDistances(source, params, names, chamfer_matrices(groups, params), skipped)


def with_distances(scene: Scene) -> Scene:
    """A validated copy of `scene` whose stored `distances` are its t / r / tr matrices for optimized and
    measured poses, at the default parameters (k = 1, the scene's s_t, s_r = 180 degrees, weights 0.5 / 0.5)."""
    out = scene.model_copy(deep=True)
    out.distances = []
    for source in (PoseSource.OPTIMIZED, PoseSource.MEASURED):
        out.distances.extend(scene_distances(out, source=source).to_records())
    return Scene.model_validate(out.model_dump())
