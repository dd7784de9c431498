"""The background map: learned where training images see past every point, shown only where renders do too."""

from __future__ import annotations

import numpy as np

from pivot_testbed.bench.methods.builtin.environment import (
    EnvironmentOptions,
    empty_mask,
    environment_layer,
    learn_environment,
)
from pivot_testbed.bench.methods.builtin.splat import SplatCloud, local_spacing, render_splats
from pivot_testbed.bench.methods.builtin.training_views import TrainingView
from pivot_testbed.geometry.frames import look_at
from pivot_testbed.scene.enums import CameraModel
from pivot_testbed.scene.model import Intrinsics

CAMERA = Intrinsics(model=CameraModel.PINHOLE, width=96, height=64, params=[60.0, 60.0, 48.0, 32.0], source="true")
SKY = np.array([90, 140, 230], np.uint8)
GROUND = np.array([60, 120, 40], np.uint8)


def _ground_points() -> np.ndarray:
    """Ground (z = 0) out to 3 km north of the origin, in a fan wider than the camera's view."""
    spread, y = np.meshgrid(np.linspace(-1.2, 1.2, 80), np.geomspace(3.0, 3000.0, 120))
    return np.column_stack([(spread * y).ravel(), y.ravel(), np.zeros(y.size)])


def _horizon_view() -> TrainingView:
    """Looking north at the horizon from 1.5 m up: ground below the image centre, sky above."""
    pose = look_at([0.0, 0.0, 1.5], [0.0, 10.0, 1.5])
    image = np.empty((CAMERA.height, CAMERA.width, 3), np.uint8)
    image[: CAMERA.height // 2], image[CAMERA.height // 2 :] = SKY, GROUND
    return TrainingView(1, "north.png", CAMERA, pose, image)


def test_learns_the_sky_where_no_point_lies_and_nothing_below() -> None:
    environment = learn_environment([_horizon_view()], _ground_points(), EnvironmentOptions(cell_px=8))
    known = environment.weight > 0
    rows = np.flatnonzero(known.any(axis=1))
    elevation_deg = (rows + 0.5) / known.shape[0] * 180.0 - 90.0
    assert known.any() and (elevation_deg > 0).all()
    np.testing.assert_allclose(environment.rgb[known], np.broadcast_to(SKY / 255.0, (known.sum(), 3)), atol=1e-6)


def test_a_render_shows_the_sky_above_the_points_and_the_pyramid_elsewhere() -> None:
    view = _horizon_view()
    points = _ground_points()
    environment = learn_environment([view], points, EnvironmentOptions(cell_px=8))
    cloud = SplatCloud(points, np.tile(GROUND, (len(points), 1)), local_spacing(points))
    image = render_splats(cloud, CAMERA, view.world_from_cam, np.full(3, 0.5, np.float32), environment=environment)
    assert np.abs(image[2].astype(int) - SKY).max() <= 2  # the top row: sky from the map
    assert np.abs(image[-2].astype(int) - GROUND).max() <= 2  # the bottom: the points
    # Looking south, a direction no training image saw: the map knows nothing there.
    south = look_at([0.0, 0.0, 1.5], [0.0, -10.0, 1.5])
    _, known = environment_layer(environment, CAMERA, south)
    assert known.shape == (CAMERA.height * CAMERA.width,) and known.max() == 0.0


def test_empty_mask_is_one_in_empty_cells_and_zero_on_splats() -> None:
    weight = np.zeros((40, 50), np.float32)
    weight[:, :20] = 1.0
    mask = empty_mask(weight, cell_px=10)
    assert (mask[:, :20] == 0).all()
    assert (mask[:, 35:] == 1).all()
    assert ((mask >= 0) & (mask <= 1)).all()
