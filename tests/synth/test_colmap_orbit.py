"""Real COLMAP on rendered images: a 16-view orbit registers and lands where the true cameras are."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pycolmap
import pytest
from PIL import Image

from pivot_testbed.geometry.frames import look_at
from pivot_testbed.scene.model import Intrinsics
from pivot_testbed.synth.render import render
from pivot_testbed.synth.world import World

VIEWS = 16
ORBIT_RADIUS_M = 40.0
ORBIT_HEIGHT_M = 40.0
CAMERA = Intrinsics(model="PINHOLE", width=320, height=180, params=[220.8, 220.8, 160.0, 90.0], source="true")
"""The Mini 4 Pro's 24 mm-equivalent lens (about 72 degrees across) at 320x180."""


def umeyama(source: np.ndarray, target: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Similarity (scale, rotation, translation) minimizing |target - (s R source + t)|² over (N, 3) points."""
    mu_s, mu_t = source.mean(axis=0), target.mean(axis=0)
    a, b = source - mu_s, target - mu_t
    u, sigma, vt = np.linalg.svd(b.T @ a / len(a))
    d = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))])
    rotation = u @ d @ vt
    scale = float(np.trace(np.diag(sigma) @ d) / a.var(axis=0).sum())
    return scale, rotation, mu_t - scale * rotation @ mu_s


@pytest.mark.slow
@pytest.mark.usefixtures("colmap")
def test_colmap_registers_an_orbit_and_recovers_the_true_centres(world: World, tmp_path: Path) -> None:
    images = tmp_path / "images"
    images.mkdir()
    true_centres = {}
    for i in range(VIEWS):
        angle = 2.0 * np.pi * i / VIEWS
        eye = np.array([ORBIT_RADIUS_M * np.cos(angle), ORBIT_RADIUS_M * np.sin(angle), ORBIT_HEIGHT_M])
        Image.fromarray(render(world, look_at(eye, [0.0, 0.0, 0.0]), CAMERA)).save(images / f"{i:02d}.png")
        true_centres[f"{i:02d}.png"] = eye

    start = time.perf_counter()
    database = tmp_path / "database.db"
    # COLMAP is told nothing but the camera model: it estimates the focal length itself.
    reader = pycolmap.ImageReaderOptions(camera_model="SIMPLE_PINHOLE")
    pycolmap.extract_features(database, images, camera_mode=pycolmap.CameraMode.SINGLE, reader_options=reader)
    pycolmap.match_exhaustive(database)
    models = pycolmap.incremental_mapping(database, images, tmp_path / "sparse")
    elapsed = time.perf_counter() - start
    assert models, "COLMAP built no model"
    model = max(models.values(), key=lambda r: r.num_reg_images())

    names = sorted(image.name for image in model.images.values())
    estimated = np.array(
        [image.cam_from_world().inverse().translation for image in sorted(model.images.values(), key=lambda i: i.name)]
    )
    truth = np.array([true_centres[name] for name in names])
    scale, rotation, translation = umeyama(estimated, truth)
    errors = np.linalg.norm(estimated @ rotation.T * scale + translation - truth, axis=1)
    focal = model.cameras[next(iter(model.cameras))].params[0]
    print(
        f"COLMAP: {len(names)}/{VIEWS} registered, {model.num_points3D()} points, centre error after Sim3 "
        f"max {errors.max():.3f} m / mean {errors.mean():.3f} m (world {world.size_m:.0f} m), "
        f"focal {focal:.1f} px (true {CAMERA.fx:.1f}), {elapsed:.1f} s"
    )
    assert len(names) >= VIEWS - 1
    assert errors.max() < 0.01 * world.size_m
    assert focal == pytest.approx(CAMERA.fx, rel=0.02)
