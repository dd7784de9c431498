"""The SfM settings: validated, and passed to pycolmap under its own names."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pycolmap
import pytest
from scipy.spatial.transform import Rotation

from pivot_testbed.geometry.alignment import Similarity
from pivot_testbed.process.config import ProcessConfig
from pivot_testbed.sfm.georegister import GeoRegistrationOptions
from pivot_testbed.sfm.mapping import LARGE_SCENE_IMAGES, LARGE_SCENE_SCHEDULE, MappingOptions
from pivot_testbed.sfm.matching import MatchingOptions
from pivot_testbed.sfm.results import read_model, transform_model


def test_mapping_options_reach_colmap() -> None:
    options = MappingOptions(
        global_ba_ratio=1.6,
        global_ba_max_refinements=3,
        ignore_redundant_points=False,
        local_ba_images=5,
        multiple_models=False,
        extract_colors=False,
        num_threads=2,
        global_ba_max_iterations=20,
        global_ba_function_tolerance=1e-5,
    ).pipeline_options(use_priors=True, seed=7)
    assert options.ba_global_frames_ratio == options.ba_global_points_ratio == 1.6
    assert options.ba_global_max_refinements == 3
    global_ba = options.get_global_bundle_adjustment().ceres.solver_options
    assert global_ba.max_num_iterations == 20 and global_ba.function_tolerance == 1e-5
    assert options.mapper.ba_global_ignore_redundant_points3D is False
    assert options.mapper.ba_local_num_images == 5
    assert options.multiple_models is False and options.extract_colors is False
    assert options.num_threads == 2 and options.random_seed == 7
    assert options.use_prior_position and options.use_robust_loss_on_prior_position
    assert options.check()


def test_default_mapping_options() -> None:
    options = MappingOptions().pipeline_options(use_priors=False, seed=0)
    assert options.ba_global_frames_ratio == 1.4
    assert options.mapper.ba_global_ignore_redundant_points3D is True
    assert options.multiple_models is True  # a weak first model must not be all there is
    assert not options.use_prior_position
    global_ba = options.get_global_bundle_adjustment().ceres.solver_options
    assert global_ba.max_num_iterations == 50 and global_ba.function_tolerance == 0.0  # COLMAP's own


def test_later_mapping_settings_leave_the_fingerprint_at_their_defaults() -> None:
    """Scenes processed before `global_ba_max_iterations` / `global_ba_function_tolerance` existed resume."""
    assert set(MappingOptions().as_dict()) == {
        "global_ba_ratio", "global_ba_max_refinements", "ignore_redundant_points", "local_ba_images",
        "multiple_models", "extract_colors", "num_threads",
    }  # fmt: skip
    changed = MappingOptions(
        global_ba_max_iterations=20, global_ba_function_tolerance=1e-5, large_scene_images=None
    ).as_dict()
    assert changed["global_ba_max_iterations"] == 20 and changed["global_ba_function_tolerance"] == 1e-5
    assert changed["large_scene_images"] is None


def test_the_large_scene_schedule_applies_above_its_size_where_it_is_lighter() -> None:
    options = MappingOptions(global_ba_ratio=1.7)
    assert options.for_images(LARGE_SCENE_IMAGES) is options  # the demo and smaller scenes: as before
    large = options.for_images(LARGE_SCENE_IMAGES + 1)
    assert large.global_ba_ratio == LARGE_SCENE_SCHEDULE["global_ba_ratio"] == 3.0
    assert large.global_ba_function_tolerance == LARGE_SCENE_SCHEDULE["global_ba_function_tolerance"] == 1e-6
    assert large.global_ba_max_refinements == options.global_ba_max_refinements and large.num_threads == 1
    global_ba = large.pipeline_options(use_priors=True, seed=0).get_global_bundle_adjustment()
    assert global_ba.ceres.solver_options.function_tolerance == 1e-6
    lighter = MappingOptions(global_ba_ratio=4.0, global_ba_function_tolerance=1e-4).for_images(2000)
    assert lighter.global_ba_ratio == 4.0 and lighter.global_ba_function_tolerance == 1e-4  # the scene's own kept
    never = MappingOptions(large_scene_images=None)
    assert never.for_images(10**6) is never


@pytest.mark.parametrize(
    "kwargs",
    [
        {"global_ba_ratio": 1.0},
        {"global_ba_max_refinements": 0},
        {"local_ba_images": 1},
        {"num_threads": 0},
        {"global_ba_max_iterations": 0},
        {"global_ba_function_tolerance": -1e-6},
        {"global_ba_function_tolerance": 1.0},
        {"large_scene_images": 0},
    ],
)
def test_mapping_options_are_validated(kwargs: dict[str, float]) -> None:
    with pytest.raises(ValueError):
        MappingOptions(**kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "kwargs", [{"sequential_overlap": 0}, {"spatial_neighbors": -1}, {"spatial_max_distance": 0.0}]
)
def test_matching_options_are_validated(kwargs: dict[str, float]) -> None:
    with pytest.raises(ValueError):
        MatchingOptions(**kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize("kwargs", [{"max_image_size": 0}, {"max_num_features": 0}])
def test_process_config_is_validated(kwargs: dict[str, int]) -> None:
    with pytest.raises(ValueError):
        ProcessConfig(**kwargs)  # type: ignore[arg-type]


def test_process_config_records_every_sfm_setting() -> None:
    config = ProcessConfig(
        max_num_features=2048,
        mapping=MappingOptions(global_ba_ratio=1.5),
        georegistration=GeoRegistrationOptions(gps_correlation_time_s=45.0),
    )
    record = json.loads(json.dumps(config.as_dict()))
    assert record["max_num_features"] == 2048
    assert record["mapping"]["global_ba_ratio"] == 1.5
    assert record["matching_options"]["sequential_overlap"] == 8
    assert record["georegistration"]["gps_correlation_time_s"] == 45.0
    assert GeoRegistrationOptions(**record["georegistration"]) == config.georegistration
    assert ProcessConfig(georegistration=None).as_dict()["georegistration"] is None


def test_transform_model_moves_poses_and_points(tmp_path: Path) -> None:
    synthetic = pycolmap.SyntheticDatasetOptions()
    synthetic.num_rigs, synthetic.num_cameras_per_rig, synthetic.num_frames_per_rig = 1, 1, 6
    synthetic.num_points3D = 50
    pycolmap.synthesize_dataset(synthetic).write(str(tmp_path))
    before = read_model(tmp_path)
    move = Similarity(
        Rotation.from_euler("zyx", [30, 5, -3], degrees=True).as_matrix(), np.array([1.0, -2.0, 3.0]), 2.5
    )
    transform_model(tmp_path, move)
    after = read_model(tmp_path)
    for name, pose in before.world_from_cam.items():
        assert np.allclose(after.world_from_cam[name], move.apply_poses(pose), atol=1e-9)
    assert np.allclose(after.points.positions_m, move.apply_points(before.points.positions_m), atol=1e-9)
