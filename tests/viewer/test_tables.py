"""The panels' numbers and text: the scene table, trajectory rows, Chamfer matrices, Markdown."""

from __future__ import annotations

from datetime import UTC, datetime

import numpy as np
import pytest

from pivot_testbed.distance import Variant, scene_distances, scene_translation_scale_m
from pivot_testbed.scene.enums import PoseSource
from pivot_testbed.scene.example import example_scene
from pivot_testbed.scene.model import ErrorSummary, RawReadings, Scene, SceneStats, TrajectoryStats
from pivot_testbed.viewer.layers import frame_details, trajectory_poses
from pivot_testbed.viewer.markdown import frame_markdown, problems_markdown, scene_table, trajectory_table
from pivot_testbed.viewer.tables import distance_matrices, format_number, scene_row, trajectory_row


@pytest.fixture(scope="module")
def scene() -> Scene:
    return example_scene(frames_per_trajectory=6)


def _unregistered(scene: Scene) -> Scene:
    """The scene with every optimized pose dropped."""
    copy = scene.model_copy(deep=True)
    for frame in copy.frames():
        frame.poses.pop(PoseSource.OPTIMIZED, None)
        frame.registered = False
    return copy


def test_scene_row_is_computed_when_not_stored(scene: Scene) -> None:
    row = scene_row(scene, [trajectory_poses(t) for t in scene.trajectories], cloud_points=1234)
    assert (row.frames, row.registered) == (24, 21) and row.registration_rate == pytest.approx(21 / 24)
    assert row.sparse_points == 1234 and not row.stored
    assert row.aabb_diagonal_m == pytest.approx(scene_translation_scale_m(scene))
    assert row.mean_reprojection_error_px is None


def test_scene_row_uses_stored_statistics(scene: Scene) -> None:
    stats = SceneStats(
        frames=24, registered=20, registration_rate=20 / 24, sparse_points=99, aabb_diagonal_m=12.5,
        mean_reprojection_error_px=0.7,
    )  # fmt: skip
    row = scene_row(scene.model_copy(update={"stats": stats}), [], cloud_points=5)
    assert row.stored and row.registered == 20 and row.sparse_points == 99
    assert row.aabb_diagonal_m == 12.5 and row.mean_reprojection_error_px == 0.7


def test_trajectory_rows_compute_fov_registration_and_mean_errors(scene: Scene) -> None:
    trajectory = scene.trajectory("orbit_outward_low")
    poses = trajectory_poses(trajectory)
    row = trajectory_row(trajectory, poses)
    assert (row.frames, row.registered) == (6, 4) and row.registration_rate == pytest.approx(4 / 6)
    assert row.field_of_view_deg == pytest.approx(trajectory.intrinsics["optimized"].field_of_view_deg())
    assert row.mean_translation_error_m == pytest.approx(np.nanmean(poses.translation_error_m))
    assert row.mean_rotation_error_deg == pytest.approx(np.nanmean(poses.rotation_error_deg))


def test_trajectory_rows_use_stored_statistics(scene: Scene) -> None:
    trajectory = scene.trajectory("orbit_inward_low")
    summary = ErrorSummary(count=6, mean=9.0, median=9.0, rmse=9.0)
    stats = TrajectoryStats(
        frames=6, registered=6, registration_rate=1.0, field_of_view_deg=(70.0, 40.0),
        translation_error_m=summary, rotation_error_deg=summary,
    )  # fmt: skip
    row = trajectory_row(trajectory.model_copy(update={"stats": stats}), trajectory_poses(trajectory))
    assert row.field_of_view_deg == (70.0, 40.0) and row.mean_translation_error_m == 9.0


def test_distance_matrices_are_computed_like_pivot_distance(scene: Scene) -> None:
    matrices, missing = distance_matrices(scene)
    assert missing is None and set(matrices) == set(Variant)
    expected = scene_distances(scene, source=PoseSource.OPTIMIZED)
    for variant in Variant:
        assert matrices[variant].pose_source is PoseSource.OPTIMIZED
        np.testing.assert_allclose(matrices[variant].values, expected.matrices[variant])


def test_stored_distance_matrices_are_preferred(scene: Scene) -> None:
    stored = scene_distances(scene, source=PoseSource.MEASURED, k=2).to_records()
    matrices, missing = distance_matrices(scene.model_copy(update={"distances": stored}))
    assert missing is None and all(m.k == 2 and m.pose_source is PoseSource.MEASURED for m in matrices.values())


def test_distance_matrices_fall_back_to_measured_poses(scene: Scene) -> None:
    matrices, missing = distance_matrices(_unregistered(scene))
    assert missing is None and matrices[Variant.T].pose_source is PoseSource.MEASURED
    no_poses = scene.model_copy(deep=True)
    for frame in no_poses.frames():
        frame.poses.clear()
        frame.registered = False
    matrices, missing = distance_matrices(no_poses)
    assert matrices == {} and missing is not None and "no distance matrix" in missing


def test_markdown_tables(scene: Scene) -> None:
    poses = [trajectory_poses(t) for t in scene.trajectories]
    text = scene_table("example", scene_row(scene, poses, cloud_points=5000))
    for label in ("frames", "registered %", "sparse points", "AABB diagonal", "mean reprojection error", "5,000"):
        assert label in text
    rows = [trajectory_row(t, p) for t, p in zip(scene.trajectories, poses, strict=True)]
    table = trajectory_table(rows)
    assert table.count("\n| orbit_") == 3 and "4 (67%)" in table
    assert "–" in format_number(None) and format_number(1234.5, 1, "m") == "1,234.5 m"
    assert problems_markdown([]) == "_no problems_" and "- a" in problems_markdown(["a"])


def test_frame_markdown(scene: Scene) -> None:
    frame = (
        scene.trajectory("orbit_inward_low")
        .frames[2]
        .model_copy(
            update={
                "timestamp": datetime(2025, 6, 1, 12, 30, tzinfo=UTC),
                "raw": RawReadings(latitude_deg=46.52, gimbal_pitch_deg=-45.0, position_source="xmp"),
                "source_file": "DJI_0001.MP4",
                "source_time_s": 1.25,
            }
        )
    )
    registered = frame_markdown(frame_details(frame))
    assert "orbit_inward_low/0002" in registered and "translation_m" in registered and "optimized" in registered
    assert "2025-06-01T12:30:00+00:00" in registered and "gimbal_pitch_deg | -45.0" in registered
    assert "DJI_0001.MP4" in registered and "1.250 s" in registered
    unregistered = frame_markdown(frame_details(scene.trajectory("orbit_outward_low").frames[0]))
    assert "not registered" in unregistered and "Errors" not in unregistered
