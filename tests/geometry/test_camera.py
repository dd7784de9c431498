"""Camera models: round trips, agreement with OpenCV and pycolmap, the monotonic range, per-pixel rays."""

from __future__ import annotations

import cv2
import numpy as np
import pycolmap
import pytest

from pivot_testbed.geometry.camera import (
    distort_normalized,
    pixel_rays,
    project,
    scaled_intrinsics,
    undistort_normalized,
    unproject,
)
from pivot_testbed.scene.enums import CameraModel
from pivot_testbed.scene.model import Intrinsics

WIDTH, HEIGHT = 640, 480
CAMERAS: dict[CameraModel, list[float]] = {
    CameraModel.SIMPLE_PINHOLE: [500.0, 320.0, 240.0],
    CameraModel.PINHOLE: [500.0, 510.0, 321.5, 238.7],
    CameraModel.SIMPLE_RADIAL: [500.0, 320.0, 240.0, -0.08],
    CameraModel.RADIAL: [500.0, 320.0, 240.0, -0.1, 0.02],
    CameraModel.OPENCV: [500.0, 510.0, 321.5, 238.7, -0.12, 0.03, 0.001, -0.002],
    CameraModel.FULL_OPENCV: [500.0, 510.0, 321.5, 238.7, -0.12, 0.03, 0.001, -0.002, 0.01, 0.05, 0.01, 0.002],
    # About 190 degrees across the diagonal: the image corners lie beyond 90 degrees off-axis.
    CameraModel.OPENCV_FISHEYE: [200.0, 201.0, 320.5, 240.5, 0.03, -0.012, 0.002, -0.0003],
}


def camera(model: CameraModel, params: list[float] | None = None) -> Intrinsics:
    return Intrinsics(model=model, width=WIDTH, height=HEIGHT, params=params or CAMERAS[model], source="true")


def all_pixel_centres() -> np.ndarray:
    u, v = np.meshgrid(np.arange(WIDTH) + 0.5, np.arange(HEIGHT) + 0.5)
    return np.column_stack([u.ravel(), v.ravel()])


@pytest.mark.parametrize("model", list(CAMERAS))
def test_project_unproject_round_trip_over_the_whole_image(model: CameraModel) -> None:
    intrinsics = camera(model)
    pixels = all_pixel_centres()
    rays = unproject(intrinsics, pixels)
    has_ray = np.isfinite(rays[:, 0])
    if model.is_fisheye:
        # theta_d(90 deg) = 1.602: pixels within it have rays out to 90 degrees off-axis, those beyond none.
        theta_d = np.hypot((pixels[:, 0] - 320.5) / 200.0, (pixels[:, 1] - 240.5) / 201.0)
        assert has_ray[theta_d < 1.6].all() and not has_ray[theta_d > 1.605].any()
        assert np.degrees(np.arccos(rays[has_ray, 2].min())) > 89.5
    else:
        assert has_ray.all()
    np.testing.assert_allclose(np.linalg.norm(rays[has_ray], axis=1), 1.0, atol=1e-12)
    for depth in (0.5, 30.0):
        projected, valid = project(intrinsics, rays[has_ray] * depth)
        in_front = rays[has_ray, 2] > 1e-9
        assert valid[in_front].all()
        assert np.abs(projected[in_front] - pixels[has_ray][in_front]).max() < 1e-6


@pytest.mark.parametrize("model", list(CAMERAS))
def test_undistort_inverts_distort_within_the_monotonic_range(model: CameraModel) -> None:
    rng = np.random.default_rng(1)
    normalized = rng.uniform(-0.9, 0.9, size=(5000, 2))
    distorted = distort_normalized(camera(model), normalized)
    np.testing.assert_allclose(undistort_normalized(camera(model), distorted), normalized, atol=1e-10)


@pytest.mark.parametrize("model", list(CAMERAS))
def test_project_matches_pycolmap(model: CameraModel) -> None:
    intrinsics = camera(model)
    colmap_camera = pycolmap.Camera(model=model.value, width=WIDTH, height=HEIGHT, params=intrinsics.params)
    rays = pixel_rays(intrinsics)[::7, ::7].reshape(-1, 3)
    points = rays[np.isfinite(rays[:, 0]) & (rays[:, 2] > 0.05)] * 12.0
    ours, valid = project(intrinsics, points)
    assert valid.all()
    np.testing.assert_allclose(ours, colmap_camera.img_from_cam(points), atol=1e-8)
    # And the inverse: COLMAP's cam_from_img gives normalized coordinates of the same rays.
    np.testing.assert_allclose(colmap_camera.cam_from_img(ours), points[:, :2] / points[:, 2:], rtol=1e-6, atol=1e-8)


def opencv_matrix(intrinsics: Intrinsics) -> np.ndarray:
    """The OpenCV camera matrix of a COLMAP camera: OpenCV puts pixel centres at integers (half a pixel left/up)."""
    return np.array([[intrinsics.fx, 0.0, intrinsics.cx - 0.5], [0.0, intrinsics.fy, intrinsics.cy - 0.5], [0, 0, 1]])


@pytest.mark.parametrize("model", [CameraModel.OPENCV, CameraModel.FULL_OPENCV, CameraModel.OPENCV_FISHEYE])
def test_project_matches_opencv_half_a_pixel_apart(model: CameraModel) -> None:
    intrinsics = camera(model)
    rng = np.random.default_rng(2)
    normalized = rng.uniform(-1.0, 1.0, (400, 2)) * [0.55, 0.4]
    points = np.column_stack([normalized, np.ones(400)]) * rng.uniform(1.0, 50.0, (400, 1))
    ours, valid = project(intrinsics, points)
    assert valid.all()
    coefficients = np.array(list(intrinsics.distortion.values()))
    zero = np.zeros(3)
    if model.is_fisheye:
        theirs, _ = cv2.fisheye.projectPoints(points[:, None, :], zero, zero, opencv_matrix(intrinsics), coefficients)
    else:
        theirs, _ = cv2.projectPoints(points, zero, zero, opencv_matrix(intrinsics), coefficients)
    np.testing.assert_allclose(ours, theirs.reshape(-1, 2) + 0.5, atol=1e-6)


@pytest.mark.parametrize(
    ("model", "params"),
    [
        (CameraModel.OPENCV, [300.0, 300.0, 320.0, 240.0, -0.3, 0.0, 0.0, 0.0]),
        (CameraModel.SIMPLE_RADIAL, [300.0, 320.0, 240.0, -0.3]),
        (CameraModel.OPENCV_FISHEYE, [300.0, 300.0, 320.0, 240.0, -0.3, 0.0, 0.0, 0.0]),
    ],
)
def test_strong_distortion_never_folds_points_back_into_the_image(model: CameraModel, params: list[float]) -> None:
    """With k1 = -0.3 the distorted radius peaks (r = 1.054, or theta = 1.054 rad) and then shrinks again:
    points beyond that would land back inside the image, and must be invalid."""
    intrinsics = camera(model, params)
    angle = np.linspace(0.0, 2.0 * np.pi, 64, endpoint=False)
    off_axis = np.linspace(0.05, 1.45, 200)  # radians off the optical axis
    theta, phi = np.meshgrid(off_axis, angle)
    points = np.column_stack(
        [
            np.sin(theta).ravel() * np.cos(phi).ravel(),
            np.sin(theta).ravel() * np.sin(phi).ravel(),
            np.cos(theta).ravel(),
        ]
    )
    pixels, valid = project(intrinsics, points)
    inside = (pixels[:, 0] >= 0) & (pixels[:, 0] < WIDTH) & (pixels[:, 1] >= 0) & (pixels[:, 1] < HEIGHT)
    radius = theta.ravel() if model.is_fisheye else np.tan(theta.ravel())
    folded = radius > 1.0 / np.sqrt(0.9) + 1e-6
    assert (inside & folded).sum() > 100, "the test needs folded points that land inside the image"
    assert not valid[folded].any()
    assert valid[~folded & inside].all()


def test_points_behind_the_camera_are_invalid_and_nan() -> None:
    for model in CAMERAS:
        pixels, valid = project(camera(model), np.array([[0.1, 0.2, -1.0], [0.0, 0.0, 0.0], [0.1, 0.1, 1.0]]))
        assert valid.tolist() == [False, False, True]
        assert np.isnan(pixels[:2]).all()


def test_pixel_centre_convention_is_colmaps() -> None:
    """The principal point (cx, cy) = (W/2, H/2) is the image centre: the corner of four pixels, not a pixel."""
    intrinsics = camera(CameraModel.PINHOLE, [500.0, 500.0, 320.0, 240.0])
    rays = pixel_rays(intrinsics)
    # Pixels (319, 239) and (320, 240) straddle the axis symmetrically.
    np.testing.assert_allclose(rays[239, 319, :2], -rays[240, 320, :2])
    np.testing.assert_allclose(rays[239, 319, :2] / rays[239, 319, 2], [-0.5 / 500.0, -0.5 / 500.0])
    pixels, _ = project(intrinsics, np.array([[0.0, 0.0, 1.0]]))
    np.testing.assert_allclose(pixels, [[320.0, 240.0]])


def test_pixel_rays_are_cached_read_only_unit_vectors() -> None:
    intrinsics = camera(CameraModel.OPENCV)
    rays = pixel_rays(intrinsics)
    assert rays.shape == (HEIGHT, WIDTH, 3)
    assert pixel_rays(camera(CameraModel.OPENCV)) is rays
    assert not rays.flags.writeable
    np.testing.assert_allclose(np.linalg.norm(rays, axis=2), 1.0, atol=1e-12)
    # x grows to the right and y downwards (OpenCV axes).
    assert rays[0, 0, 0] < 0 < rays[0, -1, 0] and rays[0, 0, 1] < 0 < rays[-1, 0, 1]


def test_scaled_intrinsics_samples_sub_pixels() -> None:
    intrinsics = Intrinsics(
        model="OPENCV",
        width=160,
        height=120,
        params=[125.0, 127.0, 80.4, 59.7, -0.12, 0.03, 0.001, -0.002],
        source="true",
    )
    fine = scaled_intrinsics(intrinsics, 2)
    assert (fine.width, fine.height) == (320, 240)
    # Sub-pixel (2i + 1, 2j + 1) of the fine grid is centred at (i + 0.75, j + 0.75) of the original.
    expected = unproject(intrinsics, np.array([[10.75, 20.75], [100.75, 50.75]]))
    np.testing.assert_allclose(pixel_rays(fine)[[41, 101], [21, 201]], expected, atol=1e-12)
