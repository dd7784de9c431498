"""The arrays the viewer draws: poses and errors, colours, budgets, segments, frustum geometry, frame details."""

from __future__ import annotations

import json

import matplotlib
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from pivot_testbed.geometry.errors import pose_errors
from pivot_testbed.scene.enums import IntrinsicsSource, PoseSource
from pivot_testbed.scene.example import example_scene
from pivot_testbed.scene.model import PoseErrors, Trajectory
from pivot_testbed.viewer.layers import (
    DEFAULT_VERTICAL_FOV_DEG,
    UNREGISTERED_RGB,
    ColorMode,
    ErrorScale,
    allocate_budget,
    camera_extent,
    correction_segments,
    default_trajectory_colors,
    error_scale,
    evenly_spaced,
    frame_colors,
    frame_details,
    frustum_instances,
    frustum_selection,
    frustum_shape,
    frustum_vertices,
    image_quads,
    pick_frustum,
    pick_quad,
    point_subset,
    trajectory_poses,
)


@pytest.fixture(scope="module")
def trajectory() -> Trajectory:
    """orbit_outward_low of the example scene: frames 0 and 1 are unregistered."""
    return example_scene(frames_per_trajectory=8).trajectory("orbit_outward_low")


def test_poses_are_stacked_by_source_with_nan_where_missing(trajectory: Trajectory) -> None:
    poses = trajectory_poses(trajectory)
    assert len(poses) == 8 and poses.frame_ids[0] == "orbit_outward_low/0000"
    assert poses.registered.tolist() == [False, False] + [True] * 6
    assert poses.has(PoseSource.MEASURED).all() and poses.has(PoseSource.TRUE).all()
    assert np.isnan(poses.world_from_cam[PoseSource.OPTIMIZED][:2]).all()
    np.testing.assert_array_equal(
        poses.world_from_cam[PoseSource.MEASURED][5], trajectory.frames[5].poses["measured"].matrix
    )


def test_errors_are_measured_against_optimized_and_nan_for_unregistered(trajectory: Trajectory) -> None:
    poses = trajectory_poses(trajectory)
    expected = pose_errors(
        poses.world_from_cam[PoseSource.MEASURED][2:], poses.world_from_cam[PoseSource.OPTIMIZED][2:]
    )
    assert np.isnan(poses.translation_error_m[:2]).all() and np.isnan(poses.rotation_error_deg[:2]).all()
    np.testing.assert_allclose(poses.translation_error_m[2:], expected.translation_m)
    np.testing.assert_allclose(poses.rotation_error_deg[2:], expected.rotation_deg)
    np.testing.assert_array_equal(poses.errors(ColorMode.ROTATION_ERROR), poses.rotation_error_deg)
    with pytest.raises(ValueError, match="not an error mode"):
        poses.errors(ColorMode.TRAJECTORY)


def test_stored_errors_take_precedence(trajectory: Trajectory) -> None:
    edited = trajectory.model_copy(deep=True)
    edited.frames[4].errors = PoseErrors(
        reference=PoseSource.OPTIMIZED, compared=PoseSource.MEASURED, translation_m=42.0, horizontal_m=1.0,
        vertical_m=1.0, rotation_deg=7.0, yaw_deg=0.0, pitch_deg=0.0, roll_deg=0.0,
    )  # fmt: skip
    poses = trajectory_poses(edited)
    assert poses.translation_error_m[4] == 42.0 and poses.rotation_error_deg[4] == 7.0


def test_trajectory_colours_are_distinct_and_deterministic() -> None:
    names = [f"t{i}" for i in range(30)]
    colors = default_trajectory_colors(names)
    assert colors["t0"] == (31, 119, 180) and colors["t1"] == (255, 127, 14)  # matplotlib tab10
    assert len(set(colors.values())) == 30
    assert default_trajectory_colors(names) == colors
    assert all(0 <= c <= 255 for rgb in colors.values() for c in rgb)


def test_error_colours_follow_the_colour_map_clip_and_mark_missing() -> None:
    scale = ErrorScale(ColorMode.TRANSLATION_ERROR, vmax=2.0, unit="m")
    colors = scale.colors(np.array([0.0, 1.0, 2.0, 5.0, np.nan]))
    viridis = matplotlib.colormaps["viridis"]
    for value, row in zip([0.0, 0.5, 1.0, 1.0], colors[:4], strict=True):
        np.testing.assert_array_equal(row, np.round(np.array(viridis(value)[:3]) * 255).astype(np.uint8))
    assert tuple(colors[4]) == UNREGISTERED_RGB
    assert colors.dtype == np.uint8 and colors.shape == (5, 3)


def test_error_scale_ends_at_the_95th_percentile_of_the_scene() -> None:
    scene = example_scene(frames_per_trajectory=8)
    poses = [trajectory_poses(t) for t in scene.trajectories]
    scale = error_scale(poses, ColorMode.ROTATION_ERROR)
    assert scale is not None and scale.unit == "deg"
    values = np.concatenate([p.rotation_error_deg for p in poses])
    assert scale.vmax == pytest.approx(np.percentile(values[np.isfinite(values)], 95.0))
    unregistered = [trajectory_poses(t.model_copy(update={"frames": t.frames[:2]})) for t in scene.trajectories[2:3]]
    assert error_scale(unregistered, ColorMode.TRANSLATION_ERROR) is None


def test_frame_colours_by_trajectory_and_by_error(trajectory: Trajectory) -> None:
    poses = trajectory_poses(trajectory)
    frames = np.arange(8)
    by_trajectory = frame_colors(poses, frames, ColorMode.TRAJECTORY, (1, 2, 3), None)
    assert (by_trajectory == [1, 2, 3]).all()
    scale = error_scale([poses], ColorMode.TRANSLATION_ERROR)
    by_error = frame_colors(poses, frames, ColorMode.TRANSLATION_ERROR, (1, 2, 3), scale)
    assert scale is not None
    np.testing.assert_array_equal(by_error, scale.colors(poses.translation_error_m))
    assert (by_error[:2] == UNREGISTERED_RGB).all()
    assert (frame_colors(poses, frames, ColorMode.ROTATION_ERROR, (1, 2, 3), None) == UNREGISTERED_RGB).all()


@given(
    counts=st.lists(st.integers(min_value=0, max_value=300), min_size=1, max_size=12),
    budget=st.integers(min_value=0, max_value=4000),
)
def test_budget_allocation_honours_the_budget_and_the_counts(counts: list[int], budget: int) -> None:
    shares = allocate_budget(counts, budget)
    assert sum(shares) == min(budget, sum(counts))
    assert all(0 <= s <= c for s, c in zip(shares, counts, strict=True))
    if budget >= sum(c > 0 for c in counts):
        assert all(s >= 1 for s, c in zip(shares, counts, strict=True) if c > 0)
    assert allocate_budget(counts, budget) == shares


def test_budget_allocation_is_proportional() -> None:
    assert allocate_budget([100, 300, 600], 100) == [10, 30, 60]
    assert allocate_budget([1000, 10], 10) == [9, 1]
    assert allocate_budget([5, 5], 0) == [0, 0]
    with pytest.raises(ValueError):
        allocate_budget([5], -1)


def test_evenly_spaced_frames_and_selection() -> None:
    np.testing.assert_array_equal(evenly_spaced(10, 5), [0, 2, 4, 6, 8])
    np.testing.assert_array_equal(evenly_spaced(3, 9), [0, 1, 2])
    assert len(evenly_spaced(7, 0)) == 0
    picked = evenly_spaced(1000, 333)
    assert len(np.unique(picked)) == 333 and picked.max() < 1000
    selection = frustum_selection([100, 50, 0], 30)
    assert [len(s) for s in selection] == [20, 10, 0]


def test_point_subset_is_deterministic_nested_and_within_budget() -> None:
    small, large = point_subset(100_000, 1_000), point_subset(100_000, 10_000)
    assert len(small) == 1_000 and len(large) == 10_000
    assert np.all(np.diff(small) > 0) and small.max() < 100_000
    np.testing.assert_array_equal(small, point_subset(100_000, 1_000))
    assert np.isin(small, large).all()
    np.testing.assert_array_equal(point_subset(50, 100), np.arange(50))
    assert len(point_subset(50, 0)) == 0


def test_segments_join_measured_to_optimized_for_registered_frames_only(trajectory: Trajectory) -> None:
    poses = trajectory_poses(trajectory)
    frames, segments = correction_segments(poses, np.arange(8))
    np.testing.assert_array_equal(frames, np.arange(2, 8))
    assert segments.shape == (6, 2, 3)
    for frame_index, (start, end) in zip(frames, segments, strict=True):
        frame = trajectory.frames[frame_index]
        np.testing.assert_allclose(start, frame.poses["measured"].position_m)
        np.testing.assert_allclose(end, frame.poses["optimized"].position_m)
    frames, segments = correction_segments(poses, np.array([0, 1, 5]))
    np.testing.assert_array_equal(frames, [5]) and segments.shape == (1, 2, 3)


def test_frustum_instances_skip_frames_without_the_source(trajectory: Trajectory) -> None:
    poses = trajectory_poses(trajectory)
    optimized = frustum_instances(poses, PoseSource.OPTIMIZED, np.arange(8))
    measured = frustum_instances(poses, PoseSource.MEASURED, np.arange(8))
    assert len(optimized) == 6 and len(measured) == 8
    np.testing.assert_array_equal(optimized.frame_indices, np.arange(2, 8))
    rotations = Rotation.from_quat(optimized.wxyz, scalar_first=True).as_matrix()
    np.testing.assert_allclose(rotations, poses.world_from_cam[PoseSource.OPTIMIZED][2:, :3, :3], atol=1e-12)
    np.testing.assert_allclose(optimized.positions_m, poses.world_from_cam[PoseSource.OPTIMIZED][2:, :3, 3])
    assert len(frustum_instances(poses, PoseSource.OPTIMIZED, np.array([0, 1]))) == 0


def test_frustum_shape_follows_the_intrinsics(trajectory: Trajectory) -> None:
    shape = frustum_shape(trajectory, PoseSource.OPTIMIZED)
    intrinsics = trajectory.intrinsics[IntrinsicsSource.OPTIMIZED]
    assert shape.intrinsics_source is IntrinsicsSource.OPTIMIZED
    pixels = (intrinsics.calibration_matrix @ shape.corners_cam.T).T
    np.testing.assert_allclose(pixels[:, :2], [[0, 0], [320, 0], [320, 180], [0, 180]], atol=1e-9)
    assert shape.aspect == pytest.approx(320 / 180)
    assert shape.vertical_fov_rad == pytest.approx(np.radians(intrinsics.field_of_view_deg()[1]))
    assert frustum_shape(trajectory, PoseSource.MEASURED).intrinsics_source is IntrinsicsSource.CALIBRATED
    vertices, faces = shape.mesh()
    assert vertices.shape == (5, 3) and faces.shape == (4, 3) and (faces[:, 0] == 0).all()


def test_frustum_shape_without_intrinsics_uses_the_default_fov(trajectory: Trajectory) -> None:
    shape = frustum_shape(trajectory.model_copy(update={"intrinsics": {}}), PoseSource.OPTIMIZED)
    assert shape.intrinsics_source is None
    assert shape.vertical_fov_rad == pytest.approx(np.radians(DEFAULT_VERTICAL_FOV_DEG))
    assert shape.aspect == pytest.approx(320 / 180)


def test_image_quads_and_picking(trajectory: Trajectory) -> None:
    poses = trajectory_poses(trajectory)
    instances = frustum_instances(poses, PoseSource.OPTIMIZED, np.arange(8))
    shape = frustum_shape(trajectory, PoseSource.OPTIMIZED)
    quads = image_quads(instances, shape, depth_m=2.0)
    assert quads.shape == (6, 4, 3)
    np.testing.assert_allclose(
        quads[0, 0], instances.rotations[0] @ (2.0 * shape.corners_cam[0]) + instances.positions_m[0]
    )
    for index in (0, 3, 5):
        centre = quads[index].mean(axis=0)
        origin = instances.positions_m[index]
        assert pick_quad(origin, centre - origin, quads) == index
    assert pick_quad(instances.positions_m[0], -(quads[0].mean(axis=0) - instances.positions_m[0]), quads[:1]) is None
    assert pick_quad((0, 0, 0), (1, 0, 0), np.zeros((0, 4, 3))) is None


def test_pick_quad_takes_the_nearest_hit() -> None:
    square = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]])
    quads = np.stack([square + np.array([0, 0, 5.0]), square + np.array([0, 0, 2.0])])
    assert pick_quad((0.2, 0.3, 0.0), (0, 0, 1.0), quads) == 1
    assert pick_quad((3.0, 0.0, 0.0), (0, 0, 1.0), quads) is None


def test_frustum_vertices_and_picking_a_frustum(trajectory: Trajectory) -> None:
    poses = trajectory_poses(trajectory)
    instances = frustum_instances(poses, PoseSource.OPTIMIZED, np.arange(8))
    shape = frustum_shape(trajectory, PoseSource.OPTIMIZED)
    vertices = frustum_vertices(instances, shape, depth_m=2.0)
    assert vertices.shape == (6, 5, 3)
    np.testing.assert_allclose(vertices[:, 0], instances.positions_m)
    np.testing.assert_allclose(vertices[:, 1:], image_quads(instances, shape, depth_m=2.0))
    depths = np.einsum("mki,mi->mk", vertices[:, 1:] - vertices[:, :1], instances.rotations[:, :, 2])
    np.testing.assert_allclose(depths, 2.0)  # the image plane lies 2 m along each optical axis
    for index in (0, 3, 5):
        apex, top_left, top_right = vertices[index, 0], vertices[index, 1], vertices[index, 2]
        side = (apex + top_left + top_right) / 3.0  # the centre of the top side
        normal = np.cross(top_left - apex, top_right - apex)
        origin = side + 0.5 * normal / np.linalg.norm(normal)
        assert pick_frustum(origin, side - origin, vertices) == index  # through the side
        below = vertices[index, 1:].mean(axis=0)  # the image centre, hit from behind the camera
        assert pick_frustum(2 * apex - below, below - apex, vertices) == index
    assert pick_frustum((0, 0, 0), (1, 0, 0), np.zeros((0, 5, 3))) is None


def test_a_ray_through_no_frustum_picks_the_nearest_edge() -> None:
    """A click on a wireframe, which the browser hits within a tolerance, passes beside the frustum."""
    unit = np.array([[0.0, 0, 0], [-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]])  # apex, image plane at z = 1
    vertices = np.stack([unit, unit + np.array([10.0, 0, 0])])
    assert pick_frustum((1.02, -5.0, 1.0), (0, 1.0, 0), vertices) == 0  # 2 cm right of frustum 0's image plane
    assert pick_frustum((8.9, -5.0, 1.0), (0, 1.0, 0), vertices) == 1  # 10 cm left of frustum 1's
    assert pick_frustum((0.5, -5.0, 0.6), (0, 1.0, 0), vertices) == 0  # through frustum 0's sides


def test_camera_extent() -> None:
    poses = [trajectory_poses(t) for t in example_scene(frames_per_trajectory=8).trajectories]
    centre, diagonal = camera_extent(poses)
    assert centre.shape == (3,) and 60.0 < diagonal < 120.0
    assert camera_extent([]) == (pytest.approx(np.zeros(3)), 0.0)


def test_frame_details_are_json_ready(trajectory: Trajectory) -> None:
    registered = frame_details(trajectory.frames[3])
    assert json.loads(json.dumps(registered)) == registered
    assert registered["id"] == "orbit_outward_low/0003" and registered["index"] == 3
    assert registered["registered"] and set(registered["poses"]) == {"measured", "optimized", "true"}
    assert registered["errors"]["compared"] == "measured" and registered["errors"]["reference"] == "optimized"
    expected = pose_errors(
        trajectory.frames[3].poses["measured"].matrix, trajectory.frames[3].poses["optimized"].matrix
    )
    assert registered["errors"]["translation_m"] == pytest.approx(float(expected.translation_m[0]))
    np.testing.assert_allclose(
        registered["poses"]["optimized"]["position_m"], trajectory.frames[3].poses["optimized"].position_m
    )
    unregistered = frame_details(trajectory.frames[0])
    assert not unregistered["registered"] and unregistered["errors"] is None
    assert "optimized" not in unregistered["poses"] and unregistered["raw"] == {}
