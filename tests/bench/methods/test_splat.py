"""The splatting renderer: discs at the right place and size, nearest surface wins, every pixel filled."""

from __future__ import annotations

import numpy as np
import pytest

from pivot_testbed.bench.methods.builtin.splat import SplatCloud, local_spacing, push_pull, render_splats, splat
from pivot_testbed.geometry.camera import project
from pivot_testbed.scene.enums import CameraModel
from pivot_testbed.scene.model import Intrinsics

PINHOLE = Intrinsics(model=CameraModel.PINHOLE, width=64, height=48, params=[50.0, 50.0, 32.0, 24.0], source="true")
FISHEYE = Intrinsics(
    model=CameraModel.OPENCV_FISHEYE,
    width=64,
    height=48,
    params=[30.0, 30.0, 32.0, 24.0, 0.05, -0.01, 0.002, 0.0],
    source="calibrated",
)
GREY = np.full(3, 0.5, np.float32)


def _cloud(xyz: list[list[float]], rgb: list[list[int]], radius: float) -> SplatCloud:
    points = np.asarray(xyz, np.float64)
    return SplatCloud(points, np.asarray(rgb, np.uint8), np.full(len(points), radius))


def test_local_spacing_of_a_grid_is_its_step() -> None:
    u, v = np.meshgrid(np.arange(10.0), np.arange(10.0))
    grid = 0.25 * np.stack([u.ravel(), v.ravel(), np.zeros(100)], axis=1)
    spacing = local_spacing(grid, neighbours=4)
    assert np.median(spacing) == pytest.approx(0.25)
    assert local_spacing(grid[:1]).tolist() == [0.0]


def test_a_disc_lands_where_the_point_projects_with_radius_f_r_over_z() -> None:
    cloud = _cloud([[0.2, -0.1, 5.0]], [[255, 0, 0]], radius=0.3)  # 50 * 0.3 / 5 = 3 px
    colour, weight = splat(cloud, PINHOLE, np.eye(4))
    pixel, _ = project(PINHOLE, cloud.xyz)
    covered = np.argwhere(weight > 0)
    centre = covered.mean(axis=0)[::-1] + 0.5
    np.testing.assert_allclose(centre, pixel[0], atol=0.5)
    assert 2.0 <= np.abs(covered - covered.mean(axis=0)).max() <= 3.0
    assert np.allclose(colour[weight > 0], [1.0, 0.0, 0.0])


def test_the_nearest_surface_hides_the_one_behind() -> None:
    near_red = [[0.0, 0.0, 2.0], [255, 0, 0]]
    far_blue = [[0.0, 0.0, 4.0], [0, 0, 255]]
    cloud = _cloud([near_red[0], far_blue[0]], [near_red[1], far_blue[1]], radius=0.1)
    colour, _ = splat(cloud, PINHOLE, np.eye(4))
    assert np.allclose(colour[24, 32], [1.0, 0.0, 0.0])
    # Behind the camera: nothing.
    assert splat(_cloud([[0.0, 0.0, -2.0]], [[0, 255, 0]], 0.1), PINHOLE, np.eye(4))[1].sum() == 0


def test_push_pull_fills_every_pixel_and_keeps_covered_ones() -> None:
    rng = np.random.default_rng(0)
    colour = rng.random((37, 51, 3)).astype(np.float32)
    alpha = (rng.random((37, 51)) < 0.05).astype(np.float32)
    filled = push_pull(colour, alpha, GREY)
    assert filled.shape == colour.shape and np.isfinite(filled).all()
    np.testing.assert_allclose(filled[alpha == 1], colour[alpha == 1], atol=1e-6)
    assert (filled.min(), filled.max()) >= (0.0, 0.0) and filled.max() <= 1.0
    np.testing.assert_allclose(push_pull(colour, np.zeros_like(alpha), GREY), np.broadcast_to(GREY, colour.shape))


def test_render_fills_the_image_for_any_camera_model() -> None:
    rng = np.random.default_rng(1)
    xyz = np.column_stack([rng.uniform(-2, 2, 500), rng.uniform(-1.5, 1.5, 500), rng.uniform(4, 6, 500)])
    cloud = SplatCloud(xyz, rng.integers(0, 255, (500, 3), dtype=np.uint8), local_spacing(xyz))
    for intrinsics in (PINHOLE, FISHEYE):
        image = render_splats(cloud, intrinsics, np.eye(4), GREY)
        assert image.shape == (48, 64, 3) and image.dtype == np.uint8
        assert image.std() > 10  # points, not the background
    empty = SplatCloud(np.zeros((0, 3)), np.zeros((0, 3), np.uint8), np.zeros(0))
    assert (render_splats(empty, PINHOLE, np.eye(4), GREY) == 128).all()


def _reference_splat(cloud: SplatCloud, intrinsics: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """The renderer's definition evaluated densely, every pixel against every point (tiny images only)."""
    pixels, valid = project(intrinsics, cloud.xyz)
    z, radius, rgb = cloud.xyz[valid, 2], cloud.radius[valid], cloud.rgb[valid] / 255.0
    column, row = np.floor(pixels[valid, 0]), np.floor(pixels[valid, 1])
    radius_px = np.clip(intrinsics.fx * radius / z, 0.5, 6)
    band = 3.0 * radius
    own = row * intrinsics.width + column
    nearest_own = {p: z[own == p].min() for p in np.unique(own)}
    front = np.array([z[i] <= nearest_own[own[i]] + band[i] for i in range(len(z))], dtype=bool)
    v, u = np.mgrid[0 : intrinsics.height, 0 : intrinsics.width]
    d2 = (u.ravel()[:, None] + 0.5 - pixels[valid, 0][None]) ** 2 + (
        v.ravel()[:, None] + 0.5 - pixels[valid, 1][None]
    ) ** 2
    covers = (d2 <= np.maximum(radius_px**2, 0.5)[None]) & front[None]
    nearest = np.where(covers, z[None], np.inf).min(axis=1)
    shown = covers & (z[None] <= nearest[:, None] + band[None])
    weight = np.where(shown, np.exp(-0.5 * d2 / np.maximum(0.25 * radius_px**2, 0.25)[None]), 0.0)
    total = weight.sum(axis=1)
    colour = np.divide(weight @ rgb, total[:, None], out=np.zeros((len(total), 3)), where=total[:, None] > 0)
    shape = (intrinsics.height, intrinsics.width)
    return colour.reshape(*shape, 3), total.reshape(shape)


def test_the_compiled_discs_match_the_definition_evaluated_densely() -> None:
    rng = np.random.default_rng(2)
    # Two overlapping layers (a near one hiding parts of a far one) and points straddling the borders.
    xyz = np.column_stack([rng.uniform(-3, 3, 300), rng.uniform(-2.2, 2.2, 300), rng.choice([3.0, 3.1, 6.0], 300)])
    radius = rng.uniform(0.005, 0.4, 300)
    cloud = SplatCloud(xyz, rng.integers(0, 255, (300, 3), dtype=np.uint8), radius)
    colour, weight = splat(cloud, PINHOLE, np.eye(4))
    expected_colour, expected_weight = _reference_splat(cloud, PINHOLE)
    assert (weight > 0).sum() > 1000
    np.testing.assert_allclose(weight, expected_weight, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(colour, expected_colour, atol=1e-5)
