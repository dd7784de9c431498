"""Optimized poses refit with other intrinsics held fixed, on the tiny scene with a known intrinsics error.

The optimized poses were fitted with the optimized intrinsics (principal point held at the calibrated value),
which differ from the true ones: OO poses with the true intrinsics misplace the true scene's points. Refit with
the true intrinsics, the poses must place them about as well as the true poses do.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from pivot_testbed.geometry.alignment import umeyama
from pivot_testbed.geometry.camera import project, unproject
from pivot_testbed.geometry.frames import invert_pose
from pivot_testbed.geometry.geodesy import reexpress_poses
from pivot_testbed.scene.enums import IntrinsicsSource, PoseSource
from pivot_testbed.scene.io import load_scene
from pivot_testbed.scene.model import Scene
from pivot_testbed.sfm.refit import refit_scene_poses, with_refit_poses
from pivot_testbed.synth.ground_truth import GroundTruth
from pivot_testbed.synth.render import render_with_depth
from pivot_testbed.synth.world import make_world
from tests.miscalibrated import miscalibrated_copy

EVERY_NTH_FRAME = 5
GRID_PX = 12


@pytest.fixture(scope="module")
def scene_dir(tiny_scene: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny scene with its calibrated focal lengths 3% off (the benchmarks' miscalibrated copy)."""
    return miscalibrated_copy(tiny_scene, tmp_path_factory.mktemp("refit-scene") / "tiny", 1.03)


Observations = list[tuple[str, NDArray[np.float64], NDArray[np.float64]]]


@pytest.fixture(scope="module")
def true_points(scene_dir: Path, tiny_truth: GroundTruth) -> Observations:
    """Per sampled frame: true scene points (ENU, m) from its true depth on a pixel grid, and those pixels."""
    scene = load_scene(scene_dir)
    world = make_world(tiny_truth.document.world.seed, tiny_truth.document.world.size_m)
    out = []
    for frame in [f for f in scene.frames() if f.registered][::EVERY_NTH_FRAME]:
        intrinsics = scene.trajectory(frame.trajectory_name).intrinsics[IntrinsicsSource.TRUE]
        true_pose = frame.poses[PoseSource.TRUE].matrix
        _, depth = render_with_depth(
            world, reexpress_poses(true_pose[None], scene.origin, tiny_truth.origin)[0], intrinsics
        )
        v, u = np.mgrid[GRID_PX // 2 : intrinsics.height : GRID_PX, GRID_PX // 2 : intrinsics.width : GRID_PX]
        pixels = np.column_stack([u.ravel() + 0.5, v.ravel() + 0.5])
        z = depth[v.ravel(), u.ravel()].astype(np.float64)
        seen = np.isfinite(z)
        rays = unproject(intrinsics, pixels[seen])
        points_cam = rays * (z[seen] / rays[:, 2])[:, None]
        points_world = points_cam @ true_pose[:3, :3].T + true_pose[:3, 3]
        out.append((frame.id, points_world, pixels[seen]))
    return out


def misprojection_px(scene: Scene, source: PoseSource, intrinsics: IntrinsicsSource, points: Observations) -> float:
    """Median distance (pixels) of the true points' projections through the `source` poses (placed on the true
    centres by a similarity, as a reconstruction would be) and `intrinsics` from where the true camera saw them."""
    frames = [f for f in scene.frames() if f.registered]
    poses = np.array([f.poses[source].matrix for f in frames])
    true = np.array([f.poses[PoseSource.TRUE].matrix for f in frames])
    placed = dict(
        zip([f.id for f in frames], umeyama(poses[:, :3, 3], true[:, :3, 3], True).apply_poses(poses), strict=True)
    )
    errors = []
    for frame_id, points_world, pixels in points:
        camera = scene.trajectory(frame_id.rsplit("/", 1)[0]).intrinsics[intrinsics]
        cam_from_world = invert_pose(placed[frame_id])
        projected, _ = project(camera, points_world @ cam_from_world[:3, :3].T + cam_from_world[:3, 3])
        distances = np.linalg.norm(projected - pixels, axis=1)
        errors.append(distances[np.isfinite(distances)])
    return float(np.median(np.concatenate(errors)))


@pytest.mark.slow
def test_poses_refit_with_the_true_intrinsics_place_the_true_points_as_the_true_poses_do(
    scene_dir: Path, true_points: Observations, tmp_path: Path
) -> None:
    scene = load_scene(scene_dir)
    refit = refit_scene_poses(scene, scene_dir, IntrinsicsSource.TRUE, cache=tmp_path / "cache")
    assert not refit.cached and set(refit.world_from_cam) == {f.id for f in scene.frames() if f.registered}
    refit_scene = with_refit_poses(scene, refit)
    true_true = misprojection_px(scene, PoseSource.TRUE, IntrinsicsSource.TRUE, true_points)
    oo_optimized = misprojection_px(scene, PoseSource.OPTIMIZED, IntrinsicsSource.OPTIMIZED, true_points)
    oo_true = misprojection_px(scene, PoseSource.OPTIMIZED, IntrinsicsSource.TRUE, true_points)
    refit_true = misprojection_px(refit_scene, PoseSource.OPTIMIZED, IntrinsicsSource.TRUE, true_points)
    print({"TT+true": true_true, "OO+optimized": oo_optimized, "OO+true": oo_true, "refit+true": refit_true})
    assert true_true < 1e-6  # the measure itself: the true camera sees the points where it saw them
    assert oo_true > 1.5 * oo_optimized  # the mismatched pair: the rotations absorbed the optimized error
    assert refit_true < 0.5 * oo_true  # the matched pair recovers it...
    assert refit_true < oo_optimized  # ...as well as COLMAP's own pair does, or better
    assert refit.stats.reprojection_after_px < refit.stats.reprojection_before_px
    assert refit.stats.placement_rmse_m < 0.1  # back on the optimized model's geo-registration
    again = refit_scene_poses(scene, scene_dir, IntrinsicsSource.TRUE, cache=tmp_path / "cache")
    assert again.cached and again.cache_key == refit.cache_key
    for frame_id, pose in refit.world_from_cam.items():
        np.testing.assert_allclose(again.world_from_cam[frame_id], pose, atol=1e-9)
    assert len(again.points) == len(refit.points) == refit.stats.points


@pytest.mark.slow
def test_other_intrinsics_are_another_refit_and_the_optimized_ones_none(scene_dir: Path, tmp_path: Path) -> None:
    scene = load_scene(scene_dir)
    calibrated = refit_scene_poses(scene, scene_dir, IntrinsicsSource.CALIBRATED, cache=tmp_path)
    true = refit_scene_poses(scene, scene_dir, IntrinsicsSource.TRUE, cache=tmp_path)
    assert calibrated.cache_key != true.cache_key and calibrated.record()["intrinsics"] == "calibrated"
    with pytest.raises(ValueError, match="already belong with the optimized intrinsics"):
        refit_scene_poses(scene, scene_dir, IntrinsicsSource.OPTIMIZED, cache=tmp_path)
