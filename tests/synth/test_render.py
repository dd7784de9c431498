"""The renderer: determinism, geometry against the camera model, fisheye distortion, no periodicity, options."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from pivot_testbed.geometry.camera import pixel_rays, project
from pivot_testbed.geometry.frames import invert_pose, look_at
from pivot_testbed.scene.model import Intrinsics
from pivot_testbed.synth.render import RenderOptions, render, render_with_depth
from pivot_testbed.synth.world import Obstacle, ObstacleKind, World, make_world

from .test_textures import secondary_autocorrelation_peak

PINHOLE = Intrinsics(model="PINHOLE", width=320, height=240, params=[300.0, 300.0, 160.0, 120.0], source="true")
FISHEYE = Intrinsics(
    model="OPENCV_FISHEYE",
    width=320,
    height=240,
    params=[120.0, 120.0, 160.0, 120.0, 0.03, -0.012, 0.002, -0.0003],
    source="true",
)
ORBIT_POSE = look_at([40.0, 0.0, 40.0], [0.0, 0.0, 0.0])


def in_camera(world_from_cam: np.ndarray, points: np.ndarray) -> np.ndarray:
    cam_from_world = invert_pose(world_from_cam)
    return np.asarray(points @ cam_from_world[:3, :3].T + cam_from_world[:3, 3])


def depth_at(depth: np.ndarray, pixels: np.ndarray) -> np.ndarray:
    """Depth of the pixels containing COLMAP pixel coordinates (N, 2)."""
    cols = np.clip(np.floor(pixels[:, 0]).astype(int), 0, depth.shape[1] - 1)
    rows = np.clip(np.floor(pixels[:, 1]).astype(int), 0, depth.shape[0] - 1)
    return np.asarray(depth[rows, cols])


def clear_sight(world: World, start: np.ndarray, end: np.ndarray, clearance_m: float = 0.3) -> bool:
    """Whether the straight segment start -> end stays clear of every obstacle and the ground."""
    samples = start + np.linspace(0.0, 1.0, 200)[:, None] * (end - start)
    return bool(world.is_free(samples, clearance_m).all())


def wall_views(world: World) -> list[tuple[Obstacle, np.ndarray, np.ndarray, np.ndarray]]:
    """(building, corner c, next corner, outward normal of the wall c -> next) for every building wall."""
    views = []
    for building in world.buildings:
        if building.kind is not ObstacleKind.BUILDING:
            continue
        footprint = building.footprint_xy
        for k in range(len(footprint)):
            corner, following = footprint[k], footprint[(k + 1) % len(footprint)]
            edge = (following - corner) / np.linalg.norm(following - corner)
            views.append((building, corner, following, np.array([edge[1], -edge[0]])))
    return views


def test_same_inputs_give_identical_bytes(world: World) -> None:
    first = render(world, ORBIT_POSE, PINHOLE)
    assert first.dtype == np.uint8 and first.shape == (240, 320, 3)
    assert render(world, ORBIT_POSE, PINHOLE).tobytes() == first.tobytes()
    assert render(make_world(0), ORBIT_POSE, PINHOLE).tobytes() == first.tobytes()


def test_different_seeds_render_differently(world: World) -> None:
    difference = np.abs(render(world, ORBIT_POSE, PINHOLE).astype(int) - render(make_world(1), ORBIT_POSE, PINHOLE))
    assert difference.mean() > 20


def test_building_corner_appears_at_its_projected_pixel(world: World) -> None:
    """Seen from beside one wall, a building's vertical corner edge is a depth silhouette; it must lie where
    `project` puts the corner, to within a pixel, and the wall next to it at the depth the model says."""
    for _, corner_xy, following_xy, normal in wall_views(world):
        along = (following_xy - corner_xy) / np.linalg.norm(following_xy - corner_xy)
        corner = np.append(corner_xy, world.height_at(*corner_xy) + 2.5)
        eye = np.append(corner_xy + 12.0 * normal + 3.0 * along, corner[2] + 1.0)
        ahead = (corner - eye) / np.linalg.norm(corner - eye)
        on_wall = corner + np.append(0.8 * along, 0.0)
        past = corner - np.append(0.8 * along, 0.0)
        if clear_sight(world, eye, corner - 0.5 * ahead) and clear_sight(
            world, corner + 2.0 * ahead, corner + 8.0 * ahead
        ):
            break
    else:
        pytest.fail("no building corner with a clear view in this world")
    pose = look_at(eye, corner)
    image, depth = render_with_depth(world, pose, PINHOLE)
    (corner_px, wall_px, past_px), valid = project(PINHOLE, in_camera(pose, np.stack([corner, on_wall, past])))
    assert valid.all()
    wall_depth = in_camera(pose, on_wall[None])[0, 2]
    assert depth_at(depth, wall_px[None])[0] == pytest.approx(wall_depth, rel=0.01)
    samples = wall_px + np.linspace(0.0, 1.0, 400)[:, None] * (past_px - wall_px)
    edge = int(np.argmax(depth_at(depth, samples) > in_camera(pose, corner[None])[0, 2] + 2.0))
    assert edge > 0
    assert np.linalg.norm(samples[edge] - corner_px) < 1.0
    # The colour changes there too: wall on one side, the background on the other.
    assert (
        np.abs(image[int(wall_px[1]), int(wall_px[0])].astype(int) - image[int(past_px[1]), int(past_px[0])]).sum() > 0
    )


def test_fisheye_renders_straight_lines_curved_as_the_model_says(world: World) -> None:
    """A horizontal line across a wall, 2.2 m above a fisheye camera's axis: the image shows the wall along
    the curve that the fisheye model projects the line to, and that curve is far from straight."""
    for building, corner_xy, following_xy, normal in wall_views(world):
        length = np.linalg.norm(following_xy - corner_xy)
        middle_xy = (corner_xy + following_xy) / 2.0
        ground = float(world.height_at(*middle_xy))
        eye = np.append(middle_xy + 5.0 * normal, ground + 1.2)
        t = np.linspace(0.3, length - 0.3, 40) / length
        line = np.column_stack([corner_xy + t[:, None] * (following_xy - corner_xy), np.full(40, ground + 3.4)])
        if (
            length > 6.0
            and building.top_z > ground + 5.0
            and all(clear_sight(world, eye, eye + 0.9 * (p - eye)) for p in line)
        ):
            break
    else:
        pytest.fail("no building wall with a clear frontal view in this world")
    pose = look_at(eye, np.append(middle_xy, eye[2]))
    _, depth = render_with_depth(world, pose, FISHEYE)
    points = in_camera(pose, line)
    pixels, valid = project(FISHEYE, points)
    assert valid.all()
    matches = np.abs(depth_at(depth, pixels) / points[:, 2] - 1.0) < 0.02
    assert matches.mean() > 0.9
    chord = pixels[-1] - pixels[0]
    offset = pixels - pixels[0]
    sagitta = np.abs(chord[0] * offset[:, 1] - chord[1] * offset[:, 0]) / np.linalg.norm(chord)
    assert sagitta.max() > 8.0
    straight, _ = project(PINHOLE, points)
    chord = straight[-1] - straight[0]
    offset = straight - straight[0]
    assert (np.abs(chord[0] * offset[:, 1] - chord[1] * offset[:, 0]) / np.linalg.norm(chord)).max() < 1e-6


def test_fisheye_pixels_beyond_ninety_degrees_are_black_without_depth(world: World) -> None:
    image, depth = render_with_depth(world, ORBIT_POSE, FISHEYE)
    missing = np.isnan(pixel_rays(FISHEYE)[..., 0])
    assert missing[0, 0] and not missing[120, 160]
    assert (image[missing] == 0).all() and np.isnan(depth[missing]).all()
    assert np.isfinite(depth[~missing]).any()


def test_depth_puts_ground_pixels_on_the_terrain(world: World) -> None:
    pose = look_at([10.0, -5.0, 45.0], [10.0, -4.99, 0.0])
    _, depth = render_with_depth(world, pose, PINHOLE)
    rays = pixel_rays(PINHOLE).reshape(-1, 3)
    points = (rays * (depth.reshape(-1) / rays[:, 2])[:, None]) @ pose[:3, :3].T + pose[:3, 3]
    clear = np.ones(len(points), dtype=bool)
    for obstacle in world.obstacles:
        clear &= obstacle.outside_distance_m(points[:, :2]) > 0.5
    assert clear.mean() > 0.5
    np.testing.assert_allclose(points[clear, 2], world.height_at(points[clear, 0], points[clear, 1]), atol=2e-3)


def test_sky_is_a_gradient_at_infinite_depth(world: World) -> None:
    pose = look_at([0.0, 0.0, 30.0], [0.0, 50.0, 70.0])
    image, depth = render_with_depth(world, pose, PINHOLE)
    assert np.isinf(depth).all()
    blue = image[..., 2].astype(int)
    assert (image[..., 2] >= image[..., 0]).all() and blue[0].mean() < blue[-1].mean()


def test_nadir_image_has_no_periodic_texture(world: World) -> None:
    nadir = Intrinsics(model="PINHOLE", width=640, height=360, params=[441.6, 441.6, 320.0, 180.0], source="true")
    image = render(world, look_at([15.0, 12.0, 35.0], [15.0, 12.01, 0.0]), nadir).astype(float).mean(axis=2)
    assert secondary_autocorrelation_peak(image) < 0.25


@pytest.mark.parametrize(("width", "height", "minimum"), [(320, 180, 400), (640, 360, 1200)])
def test_sift_finds_many_features(world: World, width: int, height: int, minimum: int) -> None:
    f = 0.69 * width
    camera = Intrinsics(
        model="PINHOLE", width=width, height=height, params=[f, f, width / 2, height / 2], source="true"
    )
    grey = cv2.cvtColor(render(world, ORBIT_POSE, camera), cv2.COLOR_RGB2GRAY)
    assert len(cv2.SIFT_create().detect(grey, None)) >= minimum


def test_shadows_only_darken(world: World) -> None:
    lit = render(world, ORBIT_POSE, PINHOLE, RenderOptions(shadows=False)).astype(int)
    shadowed = render(world, ORBIT_POSE, PINHOLE).astype(int)
    assert (shadowed <= lit).all()
    assert ((lit - shadowed).sum(axis=2) > 30).mean() > 0.02


def test_exposure_gain_scales_brightness(world: World) -> None:
    nominal = render(world, ORBIT_POSE, PINHOLE).astype(float)
    darker = render(world, ORBIT_POSE, PINHOLE, RenderOptions(exposure_gain=0.5)).astype(float)
    assert darker.mean() == pytest.approx(0.5 * nominal.mean(), rel=0.02)


def test_sensor_noise_is_seeded(world: World) -> None:
    clean = render(world, ORBIT_POSE, PINHOLE).astype(float)
    noisy = render(world, ORBIT_POSE, PINHOLE, RenderOptions(noise_std_dn=4.0, noise_seed=3))
    again = render(world, ORBIT_POSE, PINHOLE, RenderOptions(noise_std_dn=4.0, noise_seed=3))
    other = render(world, ORBIT_POSE, PINHOLE, RenderOptions(noise_std_dn=4.0, noise_seed=4))
    assert noisy.tobytes() == again.tobytes() != other.tobytes()
    assert 2.0 < float(np.std(noisy - clean)) < 6.0


def test_motion_blur_averages_sub_poses(world: World) -> None:
    options = RenderOptions(motion_blur_samples=5)
    with pytest.raises(ValueError, match="world_from_cam_end"):
        render(world, ORBIT_POSE, PINHOLE, options)
    end = look_at([40.0, 2.0, 40.0], [0.0, 0.0, 0.0])
    blurred = render(world, ORBIT_POSE, PINHOLE, options, world_from_cam_end=end).astype(float)
    sharp = render(world, ORBIT_POSE, PINHOLE).astype(float)
    assert np.abs(np.diff(blurred, axis=1)).mean() < 0.8 * np.abs(np.diff(sharp, axis=1)).mean()
    still = render(world, ORBIT_POSE, PINHOLE, options, world_from_cam_end=ORBIT_POSE)
    assert np.abs(still - sharp).max() <= 1.0


def test_supersampling_keeps_the_image_and_smooths_edges(world: World) -> None:
    sharp, depth = render_with_depth(world, ORBIT_POSE, PINHOLE)
    smooth, smooth_depth = render_with_depth(world, ORBIT_POSE, PINHOLE, RenderOptions(supersampling=2))
    assert smooth.shape == sharp.shape and smooth_depth.shape == depth.shape
    assert np.abs(smooth.astype(float) - sharp).mean() < 6.0
    assert (smooth_depth <= depth + 0.5).mean() > 0.99
