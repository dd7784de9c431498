"""The running viewer without a browser: its scene graph, and what driving its controls does to it."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import viser

from pivot_testbed.scene.enums import PoseSource
from pivot_testbed.scene.example import example_scene
from pivot_testbed.scene.io import save_scene
from pivot_testbed.viewer import ColorMode, Layer, SceneViewer, ViewerConfig, load_viewer_scene, start_viewer
from pivot_testbed.viewer.app import half_precision_ok
from pivot_testbed.viewer.controls import set_value
from pivot_testbed.viewer.frame_nodes import FrustumLayer, clicked_frame
from pivot_testbed.viewer.glb import srgb_to_linear
from pivot_testbed.viewer.layers import UNREGISTERED_RGB, error_scale, frustum_instances, trajectory_poses
from tests.viewer.conftest import read_colored_glb, write_images, write_points

MID = "orbit_inward_mid"  # 6 frames, frame 3 unregistered
OUTWARD = "orbit_outward_low"  # 6 frames, frames 0 and 1 unregistered


def _node(viewer: SceneViewer, trajectory: str, layer: Layer) -> viser.SceneNodeHandle:
    node = viewer.layer_node(trajectory, layer)
    assert node is not None
    return node


def _frustums(viewer: SceneViewer, trajectory: str, layer: Layer) -> FrustumLayer:
    """A drawn pose layer, checked against what its scene node (one GLB) carries to the browser."""
    drawn = viewer.frustum_layer(trajectory, layer)
    assert drawn is not None and isinstance(drawn.node, viser.GlbHandle)
    assert drawn.node is viewer.layer_node(trajectory, layer)
    mesh = read_colored_glb(drawn.node.glb_data)
    assert mesh.mode == ("triangles" if drawn.filled else "lines")
    np.testing.assert_allclose(mesh.positions.reshape(-1, 5, 3), drawn.vertices_m, atol=1e-4)
    np.testing.assert_allclose(mesh.colors[::5], srgb_to_linear(drawn.colors), atol=1e-6)
    return drawn


def test_layers_hold_every_frame_by_source(viewer: SceneViewer) -> None:
    assert viewer.layers == [Layer.OPTIMIZED, Layer.MEASURED, Layer.ERRORS, Layer.TRUE]
    assert len(_frustums(viewer, OUTWARD, Layer.OPTIMIZED)) == 4
    assert len(_frustums(viewer, OUTWARD, Layer.MEASURED)) == 6
    assert len(_frustums(viewer, OUTWARD, Layer.TRUE)) == 6
    segments = viewer.layer_node(OUTWARD, Layer.ERRORS)
    assert isinstance(segments, viser.LineSegmentsHandle) and segments.points.shape == (4, 2, 3)
    assert not _frustums(viewer, OUTWARD, Layer.MEASURED).filled  # wireframe
    assert _frustums(viewer, OUTWARD, Layer.OPTIMIZED).filled
    assert not _frustums(viewer, OUTWARD, Layer.TRUE).filled
    assert not _node(viewer, OUTWARD, Layer.TRUE).visible  # true poses start hidden
    points = viewer.points_node
    assert points is not None and points.points.shape == (5_000, 3)
    assert "showing 5,000 of 5,000 points" in viewer.controls.points_status.content
    assert "3 unregistered" in viewer.controls.frames_status.content
    assert [len(viewer.thumbnail_nodes(name)) for name in viewer.data.scene.trajectory_names] == [1, 1, 1, 1]


def test_toggling_a_layer_hides_its_node(viewer: SceneViewer) -> None:
    toggle = viewer.controls.trajectories[MID].toggles[Layer.MEASURED]
    assert _node(viewer, MID, Layer.MEASURED).visible
    set_value(toggle, False)
    assert not _node(viewer, MID, Layer.MEASURED).visible
    assert _node(viewer, OUTWARD, Layer.MEASURED).visible
    set_value(viewer.controls.trajectories[MID].toggles[Layer.OPTIMIZED], False)
    assert not any(node.visible for node in viewer.thumbnail_nodes(MID))


def test_global_buttons_show_one_layer_or_none(viewer: SceneViewer) -> None:
    viewer.show_only(Layer.ERRORS)
    for name in viewer.data.scene.trajectory_names:
        assert viewer.controls.trajectories[name].toggles[Layer.ERRORS].value
        node = viewer.layer_node(name, Layer.ERRORS)
        assert node is not None and node.visible
        assert not _node(viewer, name, Layer.OPTIMIZED).visible
    viewer.show_only(None)
    assert not any(
        node.visible for name in viewer.data.scene.trajectory_names for layer in Layer
        if (node := viewer.layer_node(name, layer)) is not None
    )  # fmt: skip


def test_colour_mode_switch_recolours_frames_by_error(viewer: SceneViewer) -> None:
    optimized = _frustums(viewer, OUTWARD, Layer.OPTIMIZED)
    trajectory_rgb = viewer.trajectory_colors()[OUTWARD]
    assert (optimized.colors == trajectory_rgb).all()
    assert not viewer.controls.colorbar.visible
    set_value(viewer.controls.color_mode, ColorMode.TRANSLATION_ERROR.value)
    poses = [trajectory_poses(t) for t in viewer.data.scene.trajectories]
    scale = error_scale(poses, ColorMode.TRANSLATION_ERROR)
    outward = trajectory_poses(viewer.data.scene.trajectory(OUTWARD))
    assert scale is not None and viewer.controls.colorbar.visible
    _frustums(viewer, OUTWARD, Layer.OPTIMIZED)  # the GLB sent carries the new colours
    np.testing.assert_array_equal(optimized.colors, scale.colors(outward.translation_error_m[2:]))
    measured = _frustums(viewer, OUTWARD, Layer.MEASURED).colors
    assert (measured[:2] == UNREGISTERED_RGB).all()  # unregistered: no error to show
    segments = viewer.layer_node(OUTWARD, Layer.ERRORS)
    assert isinstance(segments, viser.LineSegmentsHandle)
    np.testing.assert_array_equal(segments.colors[:, 0], optimized.colors)
    viewer.set_color_mode(ColorMode.TRAJECTORY)
    assert viewer.controls.color_mode.value == "trajectory" and (optimized.colors == trajectory_rgb).all()


def test_trajectory_colour_edit_and_reset(viewer: SceneViewer) -> None:
    set_value(viewer.controls.trajectories[MID].color, (10, 20, 30))
    assert (_frustums(viewer, MID, Layer.OPTIMIZED).colors == (10, 20, 30)).all()
    assert (_frustums(viewer, MID, Layer.MEASURED).colors == (10, 20, 30)).all()
    viewer.reset_colors()
    assert viewer.trajectory_colors() == viewer.default_colors
    assert (_frustums(viewer, MID, Layer.OPTIMIZED).colors == viewer.default_colors[MID]).all()


def test_frustum_budget_and_size(viewer: SceneViewer) -> None:
    set_value(viewer.controls.frustum_budget, 8)
    counts = [len(_frustums(viewer, name, Layer.MEASURED)) for name in viewer.data.scene.trajectory_names]
    assert counts == [2, 2, 2, 2]
    assert "frustums for 8 of 24 frames" in viewer.controls.frames_status.content
    viewer.wait_until_complete(timeout_s=30)
    assert all(len(viewer.thumbnail_nodes(name)) == 1 for name in viewer.data.scene.trajectory_names)
    set_value(viewer.controls.frustum_size_m, 1.5)
    measured = _frustums(viewer, MID, Layer.MEASURED)  # the GLB sent holds the new vertices
    assert measured.size_m == pytest.approx(1.5)
    axes = measured.instances.rotations[:, :, 2]
    depths = np.einsum("mki,mi->mk", measured.vertices_m[:, 1:] - measured.vertices_m[:, :1], axes)
    np.testing.assert_allclose(depths, 1.5)
    set_value(viewer.controls.frustum_budget, 0)
    assert viewer.layer_node(MID, Layer.MEASURED) is None and viewer.thumbnail_nodes(MID) == []


def test_point_budget_and_size(viewer: SceneViewer) -> None:
    set_value(viewer.controls.point_budget, 1_000)
    points = viewer.points_node
    assert points is not None and points.points.shape == (1_000, 3)
    assert "showing 1,000 of 5,000 points" in viewer.controls.points_status.content
    set_value(viewer.controls.point_size_m, 0.5)
    assert points.point_size == pytest.approx(0.5)
    set_value(viewer.controls.show_points, False)
    assert not points.visible


def _click(node: viser.SceneNodeHandle, origin: np.ndarray, direction: np.ndarray) -> None:
    """What viser does when the browser reports a click on `node`: its click callbacks get the ray."""
    event = SimpleNamespace(ray_origin=tuple(origin), ray_direction=tuple(direction), client=None, instance_index=None)
    for entry in node._impl.click_cb:
        entry.callback(event)


def test_clicking_a_frustum_or_a_wireframe_selects_its_frame(viewer: SceneViewer) -> None:
    optimized = _frustums(viewer, MID, Layer.OPTIMIZED)  # frames 0, 1, 2, 4, 5 (3 is unregistered)
    apex, top_left, top_right = optimized.vertices_m[3, :3]
    side = (apex + top_left + top_right) / 3.0
    normal = np.cross(top_left - apex, top_right - apex)
    assert optimized.node is not None
    _click(optimized.node, side + normal, -normal)
    assert "orbit_inward_mid/0004" in viewer.frame_panel.details.content
    measured = _frustums(viewer, MID, Layer.MEASURED)
    assert measured.node is not None
    corner = measured.vertices_m[3, 2]  # frame 3: a measured pose only
    beside = corner + 0.01 * (corner - measured.vertices_m[3, 1])  # just past the image plane's corner
    _click(measured.node, beside - 20 * normal, normal)
    assert "orbit_inward_mid/0003" in viewer.frame_panel.details.content
    thumbnails = viewer.thumbnail_nodes(MID)[0]
    image_centre = optimized.vertices_m[1, 1:].mean(axis=0)
    _click(thumbnails, 2 * optimized.vertices_m[1, 0] - image_centre, image_centre - optimized.vertices_m[1, 0])
    assert "orbit_inward_mid/0001" in viewer.frame_panel.details.content


def test_points_are_sent_as_float16_offsets_when_that_is_precise_enough(viewer: SceneViewer) -> None:
    points = viewer.points_node
    cloud = viewer.data.cloud
    assert points is not None and cloud is not None
    assert viewer.point_precision == "float16" and points.points.dtype == np.float16
    np.testing.assert_allclose(points.position, viewer.point_centre_m)
    restored = points.points.astype(np.float64) + viewer.point_centre_m
    np.testing.assert_allclose(restored, cloud.positions_m, atol=viewer.point_size_m / 4)
    assert ViewerConfig().point_budget == 300_000  # the first view of a large cloud
    rng = np.random.default_rng(0)
    offsets = rng.normal(size=(1000, 3)) * 50.0
    largest = np.abs(offsets).max()  # in [128, 256): float16 rounds it by up to 1/16 m
    assert 128 <= largest < 256
    assert half_precision_ok(offsets, point_size_m=0.25) and not half_precision_ok(offsets, point_size_m=0.24)
    assert not half_precision_ok(np.array([[7e4, 0.0, 0.0]]), point_size_m=1e3)  # beyond float16's range
    assert half_precision_ok(np.zeros((0, 3)), 0.1) and half_precision_ok(np.zeros((5, 3)), 0.1)


def test_float32_points_on_request(scene_folder: Path) -> None:
    viewer = start_viewer(scene_folder, ViewerConfig(port=0, point_budget=100, point_precision="float32"))
    try:
        points = viewer.points_node
        assert points is not None and points.points.dtype == np.float32 and points.points.shape == (100, 3)
        assert "showing 100 of 5,000 points" in viewer.controls.points_status.content
    finally:
        viewer.stop()


def test_a_clicked_instance_names_its_frame() -> None:
    poses = trajectory_poses(example_scene(frames_per_trajectory=6).trajectory(OUTWARD))
    instances = frustum_instances(poses, PoseSource.OPTIMIZED, np.arange(6))  # frames 2..5
    assert [clicked_frame(instances, i) for i in (0, 3, 4, None, -1)] == [2, 5, None, None, None]


def test_selecting_a_frame_fills_the_frame_panel(viewer: SceneViewer) -> None:
    viewer.select_frame(MID, 2)
    text = viewer.frame_panel.details.content
    assert "orbit_inward_mid/0002" in text and "translation_m" in text and "optimized" in text
    assert viewer.frame_panel.image.visible and viewer.frame_panel.image.image.shape[2] == 3
    viewer.select_frame(MID, 3)
    assert "not registered" in viewer.frame_panel.details.content


def test_panels_hold_the_scene_tables_and_charts(viewer: SceneViewer) -> None:
    assert viewer.charts.heatmap.visible and viewer.charts.heatmap.image.shape[0] > 100
    assert viewer.charts.bubbles.image.shape[0] > 100
    set_value(viewer.charts.variant, "tr")
    assert "d_tr" not in viewer.charts.note.content and viewer.charts.heatmap.visible


def test_viewer_opens_a_broken_scene_without_crashing(tmp_path: Path) -> None:
    """Missing point cloud and images, a trajectory without frames or intrinsics, nothing registered."""
    scene = example_scene(frames_per_trajectory=4)
    for frame in scene.frames():
        frame.poses.pop(PoseSource.OPTIMIZED, None)
        frame.registered = False
    scene.trajectories[1].frames = []
    scene.trajectories[2].intrinsics = {}
    scene = scene.model_copy(update={"points": "sparse/missing.ply"})
    write_images(scene, tmp_path, skip={"orbit_inward_low/0001"})
    save_scene(scene, tmp_path)
    viewer = start_viewer(tmp_path, ViewerConfig(port=0))
    try:
        viewer.wait_until_complete(timeout_s=30)
        assert viewer.points_node is None and "no point cloud" in viewer.controls.points_status.content
        assert viewer.layer_node("orbit_inward_low", Layer.OPTIMIZED) is None
        assert viewer.layer_node("orbit_inward_low", Layer.ERRORS) is None
        assert len(_frustums(viewer, "orbit_inward_low", Layer.MEASURED)) == 4
        assert "12 unregistered" in viewer.controls.frames_status.content
        set_value(viewer.controls.color_mode, ColorMode.ROTATION_ERROR.value)
        assert (_frustums(viewer, "orbit_inward_low", Layer.MEASURED).colors == UNREGISTERED_RGB).all()
        assert not viewer.controls.colorbar.visible  # no error anywhere, so no scale
        assert viewer.charts.heatmap.visible  # measured-pose Chamfer matrix
        viewer.select_frame("orbit_inward_low", 1)
        assert "image not readable" in viewer.frame_panel.details.content
    finally:
        viewer.stop()
    assert any("missing.ply" in p for p in load_viewer_scene(tmp_path).problems)


def test_viewer_binds_localhost_by_default(viewer: SceneViewer) -> None:
    assert viewer.server.get_host() == "127.0.0.1" and viewer.url.startswith("http://127.0.0.1:")


def test_scene_without_points_file_is_named_as_a_problem(tmp_path: Path) -> None:
    scene = example_scene(frames_per_trajectory=2)
    save_scene(scene, tmp_path)
    assert load_viewer_scene(tmp_path).problems == ["points: the scene names no point cloud"]
    write_points(tmp_path)
    save_scene(scene.model_copy(update={"points": "sparse/points.ply"}), tmp_path)
    loaded = load_viewer_scene(tmp_path)
    assert loaded.problems == [] and loaded.cloud is not None and len(loaded.cloud) == 5_000
